//! `tacood check`: validate a scenario without running it.

use super::ScenarioArgs;

/// Validate a scenario file (syntax, types, unknown keys, referenced files) without running it.
/// Prints the resolved scenario (all defaults filled) with --print.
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
    if a.print {
        print!("{}", sc.resolved_yaml());
    } else {
        println!("{}: ok ({} agents, {} s)", a.scenario.scenario.display(), sc.agents.len(), sc.duration);
    }
    Ok(())
}
