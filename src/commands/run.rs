//! `tacood run`: the closed loop on one scenario.

use super::ScenarioArgs;
use anyhow::Context;

/// Run the closed loop on a scenario: SUMO traffic (libsumo, in process), LiDAR frames for its
/// agents, the `perception.model` detector, scoring against time-aligned ground truth.
///
/// Writes into the output folder: `trajectories.csv` (t,id,class,x,y,z,yaw,l,w,h,speed; box
/// centres), `summary.json`, `events.jsonl` (departures, arrivals, teleports, collisions),
/// SUMO's logs under `sumo/`, the frames under `run/<name>/` (dataset layout), and, when the
/// scenario has agents, `detections.jsonl`, `metrics.json` and `pr_curve.png`. A re-run of the
/// identical scenario into the same folder reuses its frames and re-scores.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let sc = a.scenario.load()?;
    let out = a.scenario.out_dir(&sc);
    std::fs::create_dir_all(&out)
        .with_context(|| format!("creating output folder {}", out.display()))?;
    let started = std::time::Instant::now();
    let report = perception::closed_loop::run(&sc, &out, !a.quiet)
        .with_context(|| format!("running {}", a.scenario.scenario.display()))?;
    if let Some(t) = &report.traffic {
        println!(
            "traffic: {} s simulated in {:.2} s, {} objects (max {} at once), {} teleports, {} collisions",
            sc.duration, t.wall_seconds, t.objects, t.max_concurrent, t.teleports, t.collisions
        );
    } else {
        println!("frames: reused from {} (identical scenario)", report.dataset.display());
    }
    if let Some(g) = &report.generated {
        println!(
            "lidar: {} frames, {} revolutions, {} points in {:.2} s of casting",
            g.frames, g.revolutions_cast, g.points, g.cast_seconds
        );
    }
    if let Some(m) = &report.metrics {
        println!("{:?} at latency {} s:", sc.perception.model, sc.communication.latency);
        print!("{}", perception::eval::report::summary(m));
    }
    sim::export::atomic_write(&out.join("scenario.yaml"), sc.resolved_yaml().as_bytes())?;
    println!("{} done in {:.1} s -> {}", sc.name, started.elapsed().as_secs_f64(), out.display());
    Ok(())
}
