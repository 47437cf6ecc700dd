//! The one place the compute device is chosen: `clf --device auto|cpu|cuda|cuda:N` (a global
//! flag of every command) sets it once, and training, Table I, the servo's networks and the
//! benchmarks all take it from [`device`].

use std::sync::RwLock;

use crate::{Error, Result};

pub use clf_core::choices::DeviceChoice;

static CHOICE: RwLock<DeviceChoice> = RwLock::new(DeviceChoice::Auto);

/// Sets the process's device. A CUDA device libtorch does not see is refused, naming the
/// flag and how many devices there are.
pub fn set(choice: DeviceChoice) -> Result<()> {
    if let DeviceChoice::Cuda(n) = choice {
        let count = tch::Cuda::device_count().max(0) as usize;
        if n >= count {
            return Err(Error::InvalidArgument {
                flag: "--device".into(),
                field: choice.to_string(),
                message: if count == 0 {
                    "libtorch sees no CUDA device (`clf info` says what it sees); use cpu or auto"
                        .into()
                } else {
                    format!(
                        "libtorch sees {count} CUDA device(s): cuda:0 to cuda:{}",
                        count - 1
                    )
                },
            });
        }
    }
    *CHOICE.write().unwrap_or_else(|e| e.into_inner()) = choice;
    Ok(())
}

/// The chosen choice ([`set`]; `Auto` until then).
pub fn choice() -> DeviceChoice {
    *CHOICE.read().unwrap_or_else(|e| e.into_inner())
}

/// The libtorch device networks run on.
pub fn device() -> tch::Device {
    match choice() {
        DeviceChoice::Auto => tch::Device::cuda_if_available(),
        DeviceChoice::Cpu => tch::Device::Cpu,
        DeviceChoice::Cuda(n) => tch::Device::Cuda(n),
    }
}
