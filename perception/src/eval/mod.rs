//! Scoring detections against ground truth, as conventions.md "Detection scoring" defines it.
//!
//! - `dataset`: ground truth from a generated dataset's `frames.jsonl`.
//! - `detections`: the `detections.jsonl` format (reader, atomic writer).
//! - `range`: the evaluation range on box centres (x, y, z).
//! - `matching`: per-frame greedy matching by rotated BEV IoU (`crate::boxes`).
//! - `ap`: precision/recall and VOC all-point AP.
//! - `speed`: speed bins for split AP.
//! - `tp_errors`: true positives' longitudinal, lateral, size and yaw errors.
//! - `score`: the protocol end to end (class groups, speed bins), `evaluate` -> `Metrics`
//!   (-> `metrics.json`).
//! - `plot`: the precision-recall PNG; `report`: the console summary.

pub mod ap;
pub mod dataset;
pub mod detections;
mod error;
pub mod matching;
pub mod plot;
pub mod range;
pub mod report;
pub mod score;
pub mod speed;
pub mod tp_errors;

pub use dataset::{gt_frame, load_ground_truth, load_truth, GtFrame, GtObject, Truth};
pub use detections::{read_detections, write_detections, FrameDetections};
pub use error::InputError;
pub use range::EvalRange;
pub use score::{evaluate, pair_frames, ClassGroup, EvalConfig, FramePair, Metrics};
pub use speed::SpeedBin;
