//! `tacood run`: simulate a scenario's traffic and write its trajectories and a summary.

use super::ScenarioArgs;
use anyhow::Context;
use std::path::PathBuf;

/// Simulate a scenario with SUMO (libsumo, in process) and write into the output folder:
/// `trajectories.csv` (t,id,class,x,y,z,yaw,l,w,h,speed; box centres), `summary.json`,
/// `events.jsonl` (departures, arrivals, teleports, collisions), the resolved `scenario.yaml`
/// and SUMO's logs.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output folder (default: the scenario's `output.dir`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let sc = a.scenario.load()?;
    let out = a.out.clone().unwrap_or_else(|| sc.output.dir.clone());
    std::fs::create_dir_all(&out).with_context(|| format!("creating output folder {}", out.display()))?;
    let (store, summary) = sim::traffic::simulate(&sc, Some(&out), !a.quiet)
        .with_context(|| format!("simulating {}", a.scenario.scenario.display()))?;
    let write = |name: &str, bytes: &[u8]| {
        sim::export::atomic_write(&out.join(name), bytes).with_context(|| format!("writing {}", out.join(name).display()))
    };
    write("scenario.yaml", sc.resolved_yaml().as_bytes())?;
    write("trajectories.csv", sim::export::trajectories_csv(&store).as_bytes())?;
    let mut events = String::new();
    for e in &store.events {
        events.push_str(&serde_json::to_string(e)?);
        events.push('\n');
    }
    write("events.jsonl", events.as_bytes())?;
    write("summary.json", serde_json::to_string_pretty(&summary)?.as_bytes())?;
    println!(
        "{}: {} s simulated in {:.2} s wall, {} objects (max {} at once), {} teleports, {} collisions -> {}",
        sc.name, sc.duration, summary.wall_seconds, summary.objects, summary.max_concurrent, summary.teleports,
        summary.collisions, out.display()
    );
    Ok(())
}
