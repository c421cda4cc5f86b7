//! `perception`'s integration tests, one binary: the library on datasets written by `sim`.

// `sim`'s test scenes (a dataset written without SUMO).
#[path = "../../../sim/tests/integration/support.rs"]
mod support;

mod frame_dataset;
mod fuzz_seeded;
mod streamlts_physical;
