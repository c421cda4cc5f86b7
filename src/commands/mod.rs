//! One module per subcommand, plus the arguments they share.

pub mod bench;
pub mod check;
pub mod detect;
pub mod eval;
pub mod generate;
pub mod render;
pub mod run;
pub mod sweep;
pub mod test;
pub mod train;

use std::path::PathBuf;

/// Arguments of every command that takes a scenario.
#[derive(clap::Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Scenario YAML file (see scenarios/).
    pub scenario: PathBuf,
    /// Override a scenario field, e.g. `--set traffic.step_length=0.1` or
    /// `--set agents.0.sensor=hdl-32e`; typed and validated like the file. Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Output folder (default: the scenario's `output.dir`; `check` writes only when given).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

impl ScenarioArgs {
    pub fn load(&self) -> anyhow::Result<sim::scenario::Scenario> {
        Ok(sim::scenario::Scenario::load(&self.scenario, &self.overrides)?)
    }

    /// `--out`, else the scenario's `output.dir`.
    pub fn out_dir(&self, sc: &sim::scenario::Scenario) -> PathBuf {
        self.out.clone().unwrap_or_else(|| sc.output.dir.clone())
    }
}

/// Bad input exits with 2, anything else with 1.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    let bad_input = e.chain().any(|c| {
        c.downcast_ref::<sim::scenario::ScenarioError>().is_some()
            || c.downcast_ref::<BadInput>().is_some()
            || refused_python_env(c)
    });
    if bad_input {
        2
    } else {
        1
    }
}

/// A `TACOOD_PYTHON_ENV` that is no environment (bad input), however deep in the error: the
/// errors around it are transparent, so it is matched through them.
fn refused_python_env(c: &(dyn std::error::Error + 'static)) -> bool {
    use sim::python_env::PythonEnvError::NotAnEnvironment as Refused;
    use sim::traffic::TrafficError::PythonEnv;
    use tacood::pipeline::LoopError::Traffic;
    matches!(c.downcast_ref(), Some(Traffic(PythonEnv(Refused { .. }))))
        || matches!(c.downcast_ref(), Some(PythonEnv(Refused { .. })))
        || matches!(c.downcast_ref(), Some(Refused { .. }))
}

/// Marks an error as the user's input being wrong (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);
