//! End-to-end tests of the `tacood` binary, one test binary.

// The library tests' scenes (the render and training tests write datasets with them).
#[path = "../../sim/tests/integration/support.rs"]
mod support;

mod acc_loop;
mod closed_loop;
mod eval_cli;
mod external_detector;
mod highway_run;
mod lidar_generate;
mod reliability;
mod render;
mod scenario_errors;
mod suite_cli;
mod sweep_cli;
mod train_cli;
