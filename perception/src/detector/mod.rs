//! The first trainable detector (single agent, single frame), from config to scored detections.
//!
//! - `config`: the YAML (backbone + head, loss, train, data, inference sections).
//! - `model`: `Detector` = voxelise -> backbone -> stride-2 BEV -> center head -> decode -> NMS.
//! - `objective`: its frames (synthetic or generated), training objective, held-out scoring.
//! - `training`: config file -> trained checkpoints, log, loss plot, detections, metrics.
//! - `inference`: trained weights -> detections of a dataset's ego frames (`tacood run`).

pub mod config;
pub mod inference;
pub mod model;
pub mod objective;
pub mod training;

pub use config::DetectorConfig;
pub use model::Detector;
pub use training::{train, TrainOptions, TrainReport};
