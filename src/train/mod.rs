//! Training (section IV-B): augmentation, a prefetching loader, Adam, the loop with the
//! plateau schedule, checkpoints with exact resume, metrics and the loss plot.

mod adam;
mod augment;
mod commit;
mod config;
mod loader;
mod metrics;
mod plot;
mod soup;
mod trainer;

pub use adam::Adam;
pub use augment::{augment, center_view, AugmentConfig};
pub use commit::CheckpointFiles;
pub use config::{LossConfig, OptimConfig, Schedule, TrainConfig, ValueTarget};
pub use loader::{
    aux_position_unit, aux_targets, image_permutation, is_eval_scene, neighbour_distance,
    spawn as spawn_loader, Batch, LoaderSpec, Split, AUX_TARGETS, NO_NEIGHBOUR,
};
pub use metrics::{AuxMetrics, EpochMetrics, EvalMetrics, SubsetMetrics};
pub use plot::loss_plot;
pub use soup::average_checkpoints;
pub use trainer::{
    evaluate, export_checkpoint, label_stats, load_pretrained_trunk, load_weights, meta_path,
    train, CheckpointMeta, EvalPass, TrainOptions, TrainReport, TrainState, CHECKPOINT_FORMAT,
};
