//! StreamLTS (streamlts.md): the temporal and spatial parts of the fully sparse, query-based
//! TA-COOD model, in the paper's order.
//!
//! - `time_table`: per-query timestamps from an azimuth table of the observing agent's points.
//! - `frame_map`: affine maps between world, ego and augmented model frames.
//! - `memory`: the per-agent memory queue, its re-projection and ages (point- or frame-wise).
//! - `encoding`: the fixed sinusoidal encodings (motion vector, positions, ages).
//! - `mln`: the motion-aware layer norm.
//! - `motion_match`: relative-motion attention of current queries over the memory (ours).
//! - `decoder`: the hybrid self-attention / cross-attention / FFN decoder layer.
//! - `temp_fusion`: TempFusion of one agent's frame (MTA, decoder, LQDet, memory push).
//! - `spatial_fusion`: union of the agents' query cells, per-cell attention across agents, GQDet,
//!   bytes shared.
//! - `frame_step`: one frame of every agent (TempFusion each, SpatialFusion at the ego) and its
//!   losses.
//! - `config`: TempFusion sizes, the ablation switches and the model YAML.
//! - `model`: `StreamLts` = backbone + RoI head per agent, TempFusion, SpatialFusion; `detect`.
//! - `bench`: frames of an ego and cooperators timed (`tacood bench streamlts`).
//! - `online`: the model in the loop (`perception.model: streamlts`), memory carried by it.
//! - `sequence_data`: generated scenarios through the frozen front end once (queries and global
//!   tokens per agent and frame, targets, ground truth); delayed cooperators; detection in order.
//! - `training`: sequence training of the fusion on those frames and held-out scoring per
//!   latency (`tacood train` with a StreamLTS config).
//! - `synthetic_sequences`, `time_experiment`: moving boxes with per-point times and the
//!   experiment testing whether TempFusion uses them (results/streamlts_synthetic).

pub mod bench;
pub mod config;
pub mod decoder;
pub mod encoding;
pub mod frame_map;
pub mod frame_step;
pub mod memory;
pub mod mln;
pub mod model;
pub mod motion_match;
pub mod online;
pub mod sequence_data;
pub mod spatial_fusion;
pub mod synthetic_sequences;
pub mod temp_fusion;
pub mod time_experiment;
pub mod time_table;
pub mod training;
