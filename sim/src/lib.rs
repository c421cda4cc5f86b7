//! `sim`: everything before perception, in data-flow order.
//!
//! - `scenario`: YAML scenarios (typed, validated, `--set` overrides).
//! - `process`: child processes that die with tacood.
//! - `cleanup`: temporary paths removed however tacood ends (signals included).
//! - `python_env`: the project-local Python environment that holds libsumo and highway-env.
//! - `traffic`: traffic sources (`TrafficSource`: SUMO through libsumo, highway-env) filling the
//!   store, and the one conversion of each source's terms to the conventions.
//! - `trajectory`: the trajectory store and the one pose interpolation rule.
//! - `geometry`: boxes, poses, angle wrapping.
//! - `jsonl`: JSON lines (the one reader and writer of every `.jsonl` file).
//! - `isa`: the instruction set of both crates' hand-written kernels, chosen once per process.
//! - `world`: static geometry (ground, buildings as blocks or extruded polygon outlines, poles)
//!   and object shapes (meshes indexed by the planes that cut them, boxes).
//! - `lidar`: rotating LiDARs cast column by column at each column's own firing time.
//! - `frames`: which revolutions make a frame, and its ground truth.
//! - `dataset`: the native dataset writer (PCD, frames.jsonl, manifest.jsonl), resumable where
//!   what it reuses still matches its recorded checksum; renders of a saved one.
//! - `render`: bird's-eye-view PNGs of a frame.
//! - `fuzzing`: the readers' fuzz harnesses (`fuzz/` runs them under libFuzzer; the tests briefly).
//! - `export`: atomic writes, trajectories.csv (written and read back), and the OPV2V / CoSense3D
//!   exports.

pub mod cleanup;
pub mod dataset;
pub mod export;
pub mod frames;
pub mod fuzzing;
pub mod geometry;
pub mod isa;
pub mod jsonl;
pub mod lidar;
pub mod process;
pub mod python_env;
pub mod render;
pub mod scenario;
pub mod traffic;
pub mod trajectory;
pub mod world;
