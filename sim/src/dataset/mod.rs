//! The native dataset (conventions.md, "Dataset layout"):
//! `<out>/<split>/<scenario_id>/{scenario.yaml, trajectories.csv, frames.jsonl, <agent>/<frame>.pcd}`.
//!
//! Every file is written atomically. frames.jsonl is written last, so its presence marks a
//! complete dataset; a run over an incomplete one resumes (PCDs already there are read back,
//! not cast again: they are complete by atomicity and identical by determinism).

pub mod pcd;
pub mod render;

use crate::export::atomic_write;
use crate::frames::{self, FrameRecord, ScanStats};
use crate::lidar::{self, rig::SensorRig};
use crate::scenario::Scenario;
use crate::trajectory::TrajectoryStore;
use crate::world::World;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{0} already holds a complete dataset (frames.jsonl exists); remove it or choose another --out")]
    AlreadyComplete(PathBuf),
    #[error("{dir} holds a partial dataset of a different scenario (its scenario.yaml differs); remove it or choose another --out")]
    Mismatch { dir: PathBuf },
    #[error("scenario name `{0}` cannot name a folder (use letters, digits, `-`, `_`, `.`)")]
    BadName(String),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Pcd { path: PathBuf, source: pcd::PcdError },
    #[error(transparent)]
    Rig(#[from] lidar::rig::RigError),
    #[error(transparent)]
    Cast(#[from] lidar::CastError),
    #[error(transparent)]
    Frame(#[from] frames::FrameError),
}

#[derive(Debug, Clone)]
pub struct Options {
    pub split: String,
    pub progress: bool,
    /// Also write BEV renders under `render/`.
    pub render: bool,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    pub dir: PathBuf,
    pub frames: usize,
    pub points: usize,
    pub revolutions_cast: usize,
    pub revolutions_resumed: usize,
    pub rays: u64,
    /// Wall seconds spent casting (each frame's agents side by side), without the writes.
    pub cast_seconds: f64,
}

/// The folder a scenario's dataset goes to.
pub fn scenario_dir(sc: &Scenario, out: &Path, split: &str) -> Result<PathBuf, DatasetError> {
    let ok = |s: &str| {
        !s.is_empty()
            && s != "."
            && s != ".."
            && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
    };
    for n in [sc.name.as_str(), split] {
        if !ok(n) {
            return Err(DatasetError::BadName(n.to_string()));
        }
    }
    Ok(out.join(split).join(&sc.name))
}

pub fn write(
    sc: &Scenario,
    store: &TrajectoryStore,
    world: &World,
    out: &Path,
    opts: &Options,
) -> Result<Summary, DatasetError> {
    let dir = scenario_dir(sc, out, &opts.split)?;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| DatasetError::Io { path, source }
    };
    if dir.join("frames.jsonl").exists() {
        return Err(DatasetError::AlreadyComplete(dir));
    }
    let yaml = sc.resolved_yaml();
    let yaml_path = dir.join("scenario.yaml");
    if yaml_path.exists() {
        let old = std::fs::read_to_string(&yaml_path).map_err(io(&yaml_path))?;
        if old != yaml {
            return Err(DatasetError::Mismatch { dir });
        }
    }
    atomic_write(&yaml_path, yaml.as_bytes()).map_err(io(&yaml_path))?;
    let csv = dir.join("trajectories.csv");
    crate::export::write_trajectories_csv(store, &csv).map_err(io(&csv))?;

    let rigs = SensorRig::from_scenario(sc, store)?;
    let plans = frames::plan_frames(sc, &rigs, store)?;
    let bar = if opts.progress {
        indicatif::ProgressBar::new(plans.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:10} [{bar:40}] {pos}/{len} frames, {per_sec}, eta {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message("lidar");
    let mut summary = Summary {
        dir: dir.clone(),
        frames: 0,
        points: 0,
        revolutions_cast: 0,
        revolutions_resumed: 0,
        rays: 0,
        cast_seconds: 0.0,
    };
    let mut lines = String::new();
    // The previous frame's point buffers, reused by this frame's casts (no fresh pages).
    let mut spare: Vec<Vec<lidar::scan::Point>> = Vec::new();
    for plan in &plans {
        // The frame's revolutions, one per agent, cast side by side (each also splits its
        // columns over idle threads); a revolution already on disk is read back instead.
        let paths: Vec<PathBuf> = plan
            .contributions
            .iter()
            .map(|c| dir.join(frames::truth::pcd_path(&rigs[c.rig].agent, plan.frame)))
            .collect();
        // A spare buffer for each revolution to cast; None for one already on disk.
        let jobs: Vec<(&frames::Contribution, Option<Vec<lidar::scan::Point>>)> = plan
            .contributions
            .iter()
            .zip(&paths)
            .map(|(c, p)| (c, (!p.is_file()).then(|| spare.pop().unwrap_or_default())))
            .collect();
        let started = std::time::Instant::now();
        let cast: Vec<Result<Option<Vec<lidar::scan::Point>>, DatasetError>> = jobs
            .into_par_iter()
            .map(|(c, buffer)| {
                let Some(buffer) = buffer else { return Ok(None) };
                Ok(Some(
                    lidar::cast_into(
                        world,
                        store,
                        &rigs[c.rig],
                        c.revolution,
                        sc.lidar.timing,
                        sc.seed,
                        buffer,
                    )?
                    .points,
                ))
            })
            .collect();
        let cast_time = started.elapsed().as_secs_f64();
        // Written (or, where already on disk, read back) side by side too.
        let done: Vec<Result<(Vec<lidar::scan::Point>, bool), DatasetError>> = cast
            .into_par_iter()
            .zip(&paths)
            .map(|(r, path)| match r? {
                Some(points) => {
                    atomic_write(path, &pcd::encode(&points)).map_err(io(path))?;
                    Ok((points, true))
                }
                None => {
                    let bytes = std::fs::read(path).map_err(io(path))?;
                    let points = pcd::decode(&bytes)
                        .map_err(|source| DatasetError::Pcd { path: path.clone(), source })?;
                    Ok((points, false))
                }
            })
            .collect();
        let mut stats = Vec::new();
        let mut clouds = Vec::new();
        let mut cast_any = false;
        for (c, r) in plan.contributions.iter().zip(done) {
            let (points, cast) = r?;
            if cast {
                cast_any = true;
                summary.revolutions_cast += 1;
                summary.rays +=
                    rigs[c.rig].spec.azimuth_steps as u64 * rigs[c.rig].spec.channels() as u64;
            } else {
                summary.revolutions_resumed += 1;
            }
            summary.points += points.len();
            stats.push(ScanStats::of(&points));
            clouds.push(points);
        }
        if cast_any {
            summary.cast_seconds += cast_time;
        }
        let record = frames::ground_truth(&rigs, store, plan, &stats)?;
        if opts.render {
            render_frame(&dir, &record, &rigs, plan, &clouds, store)?;
        }
        lines.push_str(&serde_json::to_string(&record).expect("frame record serialises"));
        lines.push('\n');
        summary.frames += 1;
        spare.extend(clouds);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let fj = dir.join("frames.jsonl");
    atomic_write(&fj, lines.as_bytes()).map_err(io(&fj))?;
    Ok(summary)
}

fn render_frame(
    dir: &Path,
    record: &FrameRecord,
    rigs: &[SensorRig],
    plan: &frames::FramePlan,
    clouds: &[Vec<lidar::scan::Point>],
    store: &TrajectoryStore,
) -> Result<(), DatasetError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| DatasetError::Io { path, source }
    };
    let mut layers = Vec::new();
    for (c, pts) in plan.contributions.iter().zip(clouds) {
        let rig = &rigs[c.rig];
        layers.push(
            crate::render::Layer::new(&rig.agent, pts, |t| rig.pose_at(store, t))
                .map_err(lidar::CastError::from)?,
        );
    }
    for (name, png) in crate::render::frame_pngs(record, &layers, None) {
        let path = dir.join("render").join(format!("{:06}_{name}.png", record.frame));
        atomic_write(&path, &png).map_err(io(&path))?;
    }
    Ok(())
}
