#![doc = include_str!("lib.md")]

pub mod bench;
pub mod chart;
pub mod checkpoint;
pub mod dataset;
pub mod device;
pub mod estimator;
pub mod eval;
pub mod hw;
pub mod infer;
pub mod interrupt;
pub mod net;
pub mod servo;
pub mod torch_info;
pub mod train;

pub use clf_core::{alloc, clf, io, render, robot, scene, se3};
pub use clf_core::{Error, Result, HOME_THETA};
