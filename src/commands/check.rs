//! `tacood check`: validate a scenario without running it.

use super::ScenarioArgs;
use anyhow::Context;

/// Validate a scenario file (syntax, types, unknown keys, referenced files) without running it.
/// Prints the resolved scenario (all defaults filled) with --print; writes it as
/// `DIR/scenario.yaml` with --out DIR.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Print the resolved scenario as YAML.
    #[arg(long)]
    pub print: bool,
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let sc = a.scenario.load()?;
    if let Some(dir) = &a.scenario.out {
        let path = dir.join("scenario.yaml");
        sim::export::atomic_write(&path, sc.resolved_yaml().as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if a.print {
        print!("{}", sc.resolved_yaml());
    } else {
        println!(
            "{}: ok ({} agents, {} s)",
            a.scenario.scenario.display(),
            sc.agents.len(),
            sc.duration
        );
    }
    Ok(())
}
