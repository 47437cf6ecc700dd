//! What libtorch this build links and which devices it sees.

use serde::Serialize;

/// Facts about the linked libtorch, for `clf info`.
#[derive(Debug, Serialize)]
pub struct TorchInfo {
    /// The PyTorch version tch was built for.
    pub torch_version: &'static str,
    pub cuda_available: bool,
    pub cuda_devices: i64,
    pub cudnn_available: bool,
    /// Intra-op threads libtorch uses on the CPU.
    pub cpu_threads: i32,
    /// The device networks run on (`--device`, [`crate::device`]).
    pub device: String,
    /// Sum of a small tensor computed by libtorch (proves the library loads and runs).
    pub smoke_sum: f64,
}

/// Queries libtorch.
pub fn torch_info() -> TorchInfo {
    let t = tch::Tensor::from_slice(&[1.0f32, 2.0, 3.5]);
    TorchInfo {
        torch_version: "2.13.0",
        cuda_available: tch::Cuda::is_available(),
        cuda_devices: tch::Cuda::device_count(),
        cudnn_available: tch::Cuda::cudnn_is_available(),
        cpu_threads: tch::get_num_threads(),
        device: format!("{:?}", crate::device::device()),
        smoke_sum: t.sum(tch::Kind::Double).double_value(&[]),
    }
}
