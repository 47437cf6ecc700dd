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
    onnxruntime_default(&lib);
    if lib.join("libtorch_cuda.so").exists() {
        // Not for the `clf` front binary, which must not load libtorch at all.
        let flag = "-Wl,--no-as-needed,-ltorch_cuda,--as-needed";
        println!("cargo:rustc-link-arg-bin=clf-torch={flag}");
        for kind in ["tests", "benches", "examples"] {
            println!("cargo:rustc-link-arg-{kind}={flag}");
        }
    }
}

/// Records the ONNX Runtime library of the wheel scripts/setup installs in the same venv as
/// libtorch (site-packages/onnxruntime/capi/libonnxruntime.so.*) as `CLF_ONNXRUNTIME_DEFAULT`,
/// the path `clf::infer` loads at run time unless CLF_ONNXRUNTIME names another.
fn onnxruntime_default(torch_lib: &std::path::Path) {
    let Some(site) = torch_lib.parent().and_then(|torch| torch.parent()) else {
        return;
    };
    let capi = site.join("onnxruntime").join("capi");
    // Watch the wheel's folder once it exists, site-packages until then (a path that does not
    // exist would rerun this script on every build).
    let watch = if capi.exists() { &capi } else { site };
    println!("cargo:rerun-if-changed={}", watch.display());
    let Ok(entries) = std::fs::read_dir(&capi) else {
        return;
    };
    let mut found: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("libonnxruntime.so"))
        })
        .collect();
    found.sort();
    if let Some(lib) = found.last() {
        println!("cargo:rustc-env=CLF_ONNXRUNTIME_DEFAULT={}", lib.display());
    }
}
