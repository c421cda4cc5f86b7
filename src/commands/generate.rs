//! `tacood generate`: simulate a scenario and write its LiDAR dataset.

use super::{BadInput, ScenarioArgs};
use anyhow::Context;
use sim::dataset::{self, DatasetError};
use tacood::pipeline::sinks::Disk;
use tacood::pipeline::{LoopError, Pipeline};

/// Simulate a scenario (SUMO traffic, then every agent's rotating LiDAR cast column by column
/// at each column's own firing time) and write the dataset of conventions.md:
/// `<out>/<split>/<scenario>/{scenario.yaml, trajectories.csv, frames.jsonl, <agent>/<frame>.pcd}`.
/// An existing complete dataset is refused; an interrupted one (no frames.jsonl yet) of the
/// same resolved scenario is resumed.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Dataset split folder.
    #[arg(long, default_value = "train")]
    pub split: String,
    /// Also write bird's-eye-view PNGs of every frame (one per agent and one fused) under `render/`.
    #[arg(long)]
    pub render: bool,
    /// Also write compatibility exports of the dataset: `opv2v` (OpenCOOD's layout, CARLA
    /// frame, under `<out>/opv2v/<split>/<scenario>/`) and/or `cosense3d` (meta JSON under
    /// `<out>/cosense3d/<split>/<scenario>.json`). Repeatable.
    #[arg(long = "format", value_enum)]
    pub formats: Vec<Format>,
    /// The reference batch path: the whole traffic first, then every frame (the online
    /// pipeline's outputs are byte-identical; kept to check that).
    #[arg(long)]
    pub batch: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq)]
pub enum Format {
    Opv2v,
    Cosense3d,
}

fn user_error(e: DatasetError) -> anyhow::Error {
    match e {
        DatasetError::AlreadyComplete(_)
        | DatasetError::Locked { .. }
        | DatasetError::Mismatch { .. }
        | DatasetError::BadName(_)
        | DatasetError::Rig(_) => BadInput(e.to_string()).into(),
        other => other.into(),
    }
}

fn loop_error(e: LoopError) -> anyhow::Error {
    match e {
        LoopError::Dataset(d) => user_error(d),
        LoopError::Rig(r) => BadInput(r.to_string()).into(),
        other => other.into(),
    }
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let sc = a.scenario.load()?;
    let out = a.scenario.out_dir(&sc);
    // Refuse before the traffic runs, not after.
    let dir = dataset::scenario_dir(&sc, &out, &a.split).map_err(user_error)?;
    if dir.join("frames.jsonl").exists() {
        return Err(user_error(DatasetError::AlreadyComplete(dir)));
    }
    let opts = dataset::Options {
        split: a.split.clone(),
        progress: !a.quiet,
        render: a.render,
        points: true,
    };
    let (s, buildings, spent) = if a.batch {
        let (s, b) = batch(&a, &sc, &out, &opts)?;
        (s, b, None)
    } else {
        let (s, b, spent) = online(&a, &sc, &out, &opts)?;
        (s, b, Some(spent))
    };
    for f in &a.formats {
        let written = match f {
            Format::Opv2v => sim::export::opv2v::export(&s.dir, &out.join("opv2v").join(&a.split)),
            Format::Cosense3d => {
                sim::export::cosense3d::export(&s.dir, &out.join("cosense3d").join(&a.split))
            }
        }
        .with_context(|| format!("exporting {} as {f:?}", s.dir.display()))?;
        println!("{f:?} export: {}", written.display());
    }
    let wall = started.elapsed().as_secs_f64();
    println!(
        "{}: {} frames, {} points, {} revolutions cast ({} resumed), {:.1} M rays/s, {} buildings; {:.1} s simulated in {:.1} s wall (real-time factor {:.3}), peak memory {} -> {}",
        sc.name,
        s.frames,
        s.points,
        s.revolutions_cast,
        s.revolutions_resumed,
        if s.cast_seconds > 0.0 { s.rays as f64 / s.cast_seconds / 1e6 } else { 0.0 },
        buildings,
        sc.duration,
        wall,
        sc.duration / wall,
        peak_memory().unwrap_or_else(|| "unknown".into()),
        s.dir.display()
    );
    if let Some(t) = spent {
        let other = wall - t.start_up - t.traffic - s.cast_seconds - t.write - t.drain;
        println!(
            "wall time: start-up {:.2} s (world, demand, SUMO's load), traffic {:.2} s, casting {:.2} s, encoding and queueing the point clouds {:.2} s (waits for the disk included), last writes and sync {:.2} s, the rest {:.2} s",
            t.start_up, t.traffic, s.cast_seconds, t.write, t.drain, other
        );
    }
    Ok(())
}

/// Where the online path's wall time went (seconds), besides casting (the summary's).
struct Spent {
    start_up: f64,
    traffic: f64,
    /// The disk sink's frame calls: encoding, and waiting while the writers' queue is full.
    write: f64,
    /// trajectories.csv, the last PCDs, the sync and frames.jsonl.
    drain: f64,
}

/// The online pipeline with the disk sink: each frame is cast and written once its
/// revolutions are complete, while the traffic runs.
fn online(
    a: &Args,
    sc: &sim::scenario::Scenario,
    out: &std::path::Path,
    opts: &dataset::Options,
) -> anyhow::Result<(dataset::Summary, usize, Spent)> {
    let started = std::time::Instant::now();
    let mut disk = Disk::open(sc, out, opts).map_err(loop_error)?;
    let mut pipe = Pipeline::start(sc, None)
        .map_err(loop_error)
        .with_context(|| format!("starting {}", a.scenario.scenario.display()))?;
    let recorded = disk.writer.resume();
    let resume = |rigs: &[sim::lidar::rig::SensorRig], plan: &sim::frames::FramePlan| {
        recorded.reusable(rigs, plan)
    };
    let start_up = started.elapsed().as_secs_f64();
    let bar = sim::traffic::step_bar(pipe.total_steps(), !a.quiet, "steps");
    bar.set_message("generate");
    let mut write = 0.0;
    let mut frame = |f: tacood::pipeline::Frame<'_>| {
        let t = std::time::Instant::now();
        let r = disk.frame(&f);
        write += t.elapsed().as_secs_f64();
        r
    };
    while !pipe.done() {
        pipe.step(Some(&resume), &mut frame)
            .map_err(loop_error)
            .with_context(|| format!("simulating {}", a.scenario.scenario.display()))?;
        bar.inc(1);
    }
    pipe.finish(Some(&resume), &mut frame).map_err(loop_error)?;
    bar.finish_and_clear();
    let t = std::time::Instant::now();
    let s = disk.finish(pipe.store()).map_err(loop_error)?;
    let spent =
        Spent { start_up, traffic: pipe.traffic_seconds, write, drain: t.elapsed().as_secs_f64() };
    let buildings = pipe.world().statics.len();
    drop(pipe);
    Ok((s, buildings, spent))
}

/// The batch path: `sim::traffic::simulate`, then `sim::dataset::write`.
fn batch(
    a: &Args,
    sc: &sim::scenario::Scenario,
    out: &std::path::Path,
    opts: &dataset::Options,
) -> anyhow::Result<(dataset::Summary, usize)> {
    let (store, _) = sim::traffic::simulate(sc, None, !a.quiet)
        .with_context(|| format!("simulating {}", a.scenario.scenario.display()))?;
    let env = sim::python_env::PythonEnv::ensure().context("locating the SUMO meshes")?;
    let world = sim::world::World::build(sc, Some(&env.mesh_dir()))
        .with_context(|| format!("building the world of {}", sc.name))?;
    let s = dataset::write(sc, &store, &world, out, opts).map_err(user_error)?;
    Ok((s, world.statics.len()))
}

/// The process's peak resident set size (Linux: VmHWM).
fn peak_memory() -> Option<String> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status.lines().find_map(|l| l.strip_prefix("VmHWM:")).map(|v| v.trim().to_string())
}
