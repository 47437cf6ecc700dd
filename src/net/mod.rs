//! The cLf regression network (section III) on libtorch: ResNet18 trunk, joint-angle decoder
//! g(θ), FC regressor, and the Siamese loss.

mod loss;
mod model;
mod resnet;

pub use loss::{clf_loss, LossParts, LossWeights};
pub use model::{joint_descriptors, siamese_descriptors, ClfNet, ModelConfig};
pub use resnet::{resnet18_trunk, stage_channels};
