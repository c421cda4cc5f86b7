//! `tacood run`: the closed loop on one scenario.

use super::{BadInput, ScenarioArgs};
use anyhow::Context;
use tacood::pipeline::LoopError;

/// Run the closed loop on a scenario, online: SUMO traffic (libsumo, in process), each
/// agent's LiDAR cast as its revolutions complete, the `perception.model` detector on every
/// frame, scoring against time-aligned ground truth, and with `control.ego: acc` the ego driving
/// on its own detections.
///
/// Writes into the output folder: `trajectories.csv` (t,id,class,x,y,z,yaw,l,w,h,speed; box
/// centres), `summary.json`, `events.jsonl` (departures, arrivals, teleports, collisions),
/// SUMO's logs under `sumo/`, the frames' ground truth under `run/<name>/` (dataset layout; the
/// point clouds too with `output.points: true`), and, when the scenario has agents,
/// `detections.jsonl`, `metrics.json` (AP, `frames_per_second`, `realtime_factor`, the ego's
/// safety), `pr_curve.png`, `bev.png`, `loop.csv` and `loop.png`. A folder holding another
/// scenario's run is refused.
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
    let report = tacood::pipeline::run::run(&sc, &out, !a.quiet)
        .map_err(|e| match e {
            LoopError::Output { .. }
            | LoopError::Dataset(sim::dataset::DatasetError::Locked { .. }) => {
                BadInput(e.to_string()).into()
            }
            other => anyhow::Error::from(other),
        })
        .with_context(|| format!("running {}", a.scenario.scenario.display()))?;
    let t = &report.traffic;
    println!(
        "traffic: {} s simulated, {} objects (max {} at once), {} teleports, {} collisions",
        sc.duration, t.objects, t.max_concurrent, t.teleports, t.collisions
    );
    let g = &report.generated;
    let sp = &report.speed;
    println!(
        "loop: {} frames, {} revolutions, {} points; {:.1} s wall ({:.2} s casting, {:.2} s detecting): {:.1} frames/s, real-time factor {:.2}",
        g.frames, g.revolutions_cast, g.points, sp.wall_seconds, sp.cast_seconds, sp.detect_seconds, sp.frames_per_second, sp.realtime_factor
    );
    if let Some(s) = &report.safety {
        println!(
            "ego ({:?}): {} collisions ({} by SUMO), min TTC {}, {:.2} s below 1 s TTC, {} hard brakes, max jerk {:.1} m/s^3, progress {}",
            sc.control.ego,
            s.collisions,
            s.sumo_collisions,
            s.min_ttc.map_or("none".into(), |v| format!("{v:.1} s")),
            s.ttc_below_1s,
            s.hard_brakes,
            s.max_jerk,
            s.progress.map_or("unknown".into(), |p| format!("{:.0} %", 100.0 * p)),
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
