//! What libtorch this build links, which devices it sees, and what runs the networks.

use serde::Serialize;

/// Facts about the linked libtorch, for `clf info`.
#[derive(Debug, Serialize)]
pub struct TorchInfo {
    /// The version of the libtorch this process loaded (its wheel's `version.py`, beside the
    /// `lib/` folder the library was mapped from), or "unknown".
    pub torch_version: String,
    /// The folder of the loaded `libtorch_cpu.so`.
    pub libtorch_lib: Option<String>,
    pub cuda_available: bool,
    pub cuda_devices: i64,
    pub cudnn_available: bool,
    /// Intra-op threads libtorch uses on the CPU.
    pub cpu_threads: i32,
    /// The device networks run on (`--device`, [`crate::device`]).
    pub device: String,
    /// Sum of a small tensor computed by libtorch (proves the library loads and runs).
    pub smoke_sum: f64,
    /// What runs trained networks on that device (`--backend`, [`crate::infer`]):
    /// "onnxruntime" or "torch".
    pub inference_backend: String,
    /// The ONNX Runtime library clf loads, and why not when it does not.
    pub onnxruntime_library: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub onnxruntime_error: Option<String>,
}

/// Queries libtorch.
pub fn torch_info() -> TorchInfo {
    let lib = libtorch_lib();
    let t = tch::Tensor::from_slice(&[1.0f32, 2.0, 3.5]);
    TorchInfo {
        torch_version: lib
            .as_deref()
            .and_then(wheel_version)
            .unwrap_or_else(|| "unknown".into()),
        libtorch_lib: lib.map(|p| p.display().to_string()),
        cuda_available: tch::Cuda::is_available(),
        cuda_devices: tch::Cuda::device_count(),
        cudnn_available: tch::Cuda::cudnn_is_available(),
        cpu_threads: tch::get_num_threads(),
        device: format!("{:?}", crate::device::device()),
        smoke_sum: t.sum(tch::Kind::Double).double_value(&[]),
        inference_backend: crate::infer::backend_name(crate::device::device()).into(),
        onnxruntime_library: crate::infer::runtime_library().map(|p| p.display().to_string()),
        onnxruntime_error: crate::infer::runtime().err(),
    }
}

/// The folder of the `libtorch_cpu.so` mapped into this process (Linux: /proc/self/maps).
fn libtorch_lib() -> Option<std::path::PathBuf> {
    let maps = std::fs::read_to_string("/proc/self/maps").ok()?;
    let path = maps
        .lines()
        .filter_map(|l| l.split_whitespace().nth(5))
        .find(|p| p.ends_with("/libtorch_cpu.so"))?;
    std::path::Path::new(path).parent().map(|p| p.to_path_buf())
}

/// `__version__` of the torch wheel whose `lib/` folder is `lib`.
fn wheel_version(lib: &std::path::Path) -> Option<String> {
    let text = std::fs::read_to_string(lib.parent()?.join("version.py")).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("__version__ = "))
        .map(|v| v.trim().trim_matches('\'').to_string())
}
