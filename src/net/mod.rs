//! The cLf regression network (section III) on libtorch: ResNet18 trunk, joint-angle decoder
//! g(θ), FC regressor, and the Siamese loss.

mod loss;
mod model;
pub mod onnx;
mod onnx_proto;
pub mod preprocess;
mod resnet;

pub use loss::{clf_loss, default_near_goal_scale, LossParts, LossWeights, SlotLoss};
pub use model::{
    joint_descriptor_f32, joint_descriptors, select_slot, siamese_descriptors, ClfNet, InitChange,
    ModelConfig, TrunkPrecision, IMAGE_MEAN, IMAGE_STD,
};
pub use preprocess::{center_view, CenterCrop, Normaliser};
pub use resnet::{resnet18_trunk, stage_channels};

/// Runs `f` with libtorch's global random generator seeded with `seed`, holding a process-wide
/// lock so that no other thread draws from it meanwhile (weight initialisation is then
/// reproducible even when several trainings or tests run in parallel threads).
pub fn with_torch_seed<T>(seed: u64, f: impl FnOnce() -> T) -> T {
    let _guard = torch_rng_lock();
    tch::manual_seed(seed as i64);
    f()
}

/// The lock around libtorch's global random generator (see [`with_torch_seed`]).
pub(crate) fn torch_rng_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}
