//! `clf info`: what libtorch this build links, and which devices it sees.

use anyhow::Result;

use super::print_json;

pub fn run() -> Result<()> {
    print_json(&serde_json::to_value(clf::torch_info::torch_info())?);
    Ok(())
}
