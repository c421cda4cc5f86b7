//! Training machinery, model-agnostic.
//!
//! - `params`: seeded parameter store (a `VarBuilder` backend), the trainable variables.
//! - `losses`: named loss terms of one step.
//! - `adamw`: AdamW with saveable state, gradient-norm clipping.
//! - `schedule`: warm-up then cosine/step learning-rate decay.
//! - `data_order`: seeded epoch shuffles and per-step random streams.
//! - `checkpoint`: parameters + optimizer + position, atomic, resumable.
//! - `log`: the CSV training log and its loss plot.
//! - `trainer`: the loop tying these together around an `Objective`.
//! - `synthetic`: seeded synthetic LiDAR-like scenes of boxes on a ground plane.
//! - `dataset`: frames of a generated dataset (`tacood generate`) as training samples.
//! - `augment`: rotation / flip / scale augmentation of points and boxes.
//! - `memory`: peak resident memory.

pub mod adamw;
pub mod augment;
pub mod checkpoint;
pub mod data_order;
pub mod dataset;
pub mod error;
pub mod log;
pub mod losses;
pub mod memory;
pub mod params;
pub mod schedule;
pub mod synthetic;
pub mod trainer;

pub use error::TrainError;
pub use losses::Losses;
pub use params::ParamStore;
pub use trainer::{Objective, TrainConfig, Trainer};
