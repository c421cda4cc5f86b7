//! `tacood` (library): the online loop above `sim` and `perception`; the command line
//! (`src/main.rs`, `src/commands/`) only parses arguments and calls into it.
//!
//! - `pipeline`: the loop stepped like a physics pipeline: traffic step -> trajectory store ->
//!   revolutions cast once their columns' times have passed -> frames assembled -> handed on
//!   (detector, sinks) -> the controller's commands back to the traffic.
//! - `pipeline::sinks`: what observes frames (the dataset writer, the scorer, the BEV render).
//! - `pipeline::acc`: the ego's adaptive cruise control acting on its own detections.
//! - `pipeline::safety`: safety metrics of the ego from exact ground truth, `loop.csv`.
//! - `pipeline::run`: `tacood run`, the closed loop with every output it writes.
//! - `sweep`: sweeps from YAML (grid, zip, random axes, seeds): the run list, its table.
//! - `suite`: regression suites: cases, expectations, verdicts, JUnit XML.

pub mod pipeline;
pub mod suite;
pub mod sweep;
