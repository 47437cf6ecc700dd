//! Datasets (section IV-A): the paper's sampling of scenarios and end-effector poses, labels
//! from the exact cLf, images from the renderer, sharded safetensors files with a manifest.

mod config;
mod generate;
mod inspect;
mod reader;
mod sampling;
mod shard;
mod visits;

pub use config::{ClfSection, DatasetConfig, DatasetSection, PoseSampling};
pub use generate::{
    config_hash, generate, merge_slices, GenerateOptions, GenerateReport, SampleContext,
};
pub use inspect::{inspect, InspectReport};
pub use reader::Dataset;
pub use sampling::{
    arm_above_table, between_centre, distractor_centre, draw_far_pose, draw_pose, draw_tool_pose,
    loop_command, sample_motion, scenario, scene_distractors, stream_rng, PoseDraw, Scenario,
};
pub use shard::{
    decode_shard, encode_shard, read_shard, shard_file_name, write_dataset, Manifest, Sample,
    ShardData, ShardEntry, FORMAT,
};
pub use visits::{Visit, Visits};
