//! Training (section IV-B): augmentation, a prefetching loader, Adam, the loop with the
//! plateau schedule, checkpoints with exact resume (the format is [`crate::checkpoint`]'s),
//! metrics and the loss plot.

mod adam;
mod augment;
mod commit;
mod loader;
mod plot;
mod soup;
mod sums;
mod trainer;

pub use adam::Adam;
pub use augment::augment;
pub use loader::{
    aux_position_unit, aux_targets, image_permutation, is_eval_scene, neighbour_distance,
    spawn as spawn_loader, Batch, LoaderSpec, Split, AUX_TARGETS, NO_NEIGHBOUR,
};
pub use plot::loss_plot;
pub use soup::average_checkpoints;
pub use trainer::{evaluate, label_stats, train, EvalPass, TrainOptions, TrainReport};
