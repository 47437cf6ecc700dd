//! Records libtorch's library folder as an rpath of every binary, test and bench, so `clf`
//! runs without LD_LIBRARY_PATH. LIBTORCH comes from .cargo/config.toml ([env]), pointing at
//! the wheel that scripts/setup installs.
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    println!("cargo:rerun-if-changed=build.rs");
    let Some(libtorch) = std::env::var_os("LIBTORCH") else {
        println!("cargo:warning=LIBTORCH is not set; run scripts/setup (binaries will need LD_LIBRARY_PATH)");
        return;
    };
    let lib = PathBuf::from(libtorch).join("lib");
    // Canonical path: the venv link may be relative to the repo, the rpath must not be.
    let lib = lib.canonicalize().unwrap_or(lib);
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    // Keep libtorch_cuda as a dependency even though no symbol of it is referenced directly;
    // otherwise --as-needed drops it and CUDA is never registered (tch::Cuda::is_available()
    // would be false on GPU machines).
    if lib.join("libtorch_cuda.so").exists() {
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-ltorch_cuda,--as-needed");
    }
}
