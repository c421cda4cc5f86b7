//! The native dataset (conventions.md, "Dataset layout"):
//! `<out>/<split>/<scenario_id>/{scenario.yaml, trajectories.csv, frames.jsonl, <agent>/<frame>.pcd}`.
//!
//! Every file is written atomically. frames.jsonl is written last, so its presence marks a
//! complete dataset; a run over an incomplete one resumes: a PCD already there is read back, not
//! cast again, when its size and checksum are those `manifest.jsonl` recorded as it was written
//! (then it is the same by determinism); any other is cast again.
//!
//! The PCDs are written by a thread of their own (`background`; direct I/O where the
//! filesystem takes it, see `export::write_unsynced`), each renamed into place without an
//! fsync of its own; `DiskWriter::finish` syncs the filesystem once, after the last
//! PCD and before frames.jsonl, so frames.jsonl only exists when every file it names is on the
//! disk. (A crash before that leaves no frames.jsonl, and the resume verifies each PCD.)

mod background;
pub mod manifest;
pub mod pcd;
pub mod render;

use crate::export::{atomic_write, BatchSync};
use crate::frames::{self, FrameRecord, ScanStats};
use crate::lidar::{self, rig::SensorRig};
use crate::scenario::Scenario;
use crate::trajectory::TrajectoryStore;
use crate::world::World;
pub use manifest::{Manifest, Recorded};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{0} already holds a complete dataset (frames.jsonl exists); remove it or choose another --out")]
    AlreadyComplete(PathBuf),
    #[error("{dir} holds a partial dataset of a different scenario (its scenario.yaml differs); remove it or choose another --out")]
    Mismatch { dir: PathBuf },
    #[error("{dir} is being written by another tacood (it holds {dir}/.lock); wait for it or choose another --out")]
    Locked { dir: PathBuf },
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
    /// Write the point clouds (PCDs); without them the folder holds the ground truth only
    /// (`tacood run` unless `output.points`).
    pub points: bool,
}

impl Options {
    /// A dataset split with its point clouds, no renders.
    pub fn split(split: &str, progress: bool) -> Options {
        Options { split: split.into(), progress, render: false, points: true }
    }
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

/// One frame's revolutions, in the order of its plan's contributions.
#[derive(Debug)]
pub struct FrameScans {
    pub clouds: Vec<Vec<lidar::scan::Point>>,
    /// Whether each was cast now (false: read back from a PCD already written).
    pub cast: Vec<bool>,
    pub stats: Vec<ScanStats>,
    /// Rays cast and the wall seconds it took (0 when nothing was cast).
    pub rays: u64,
    pub cast_seconds: f64,
}

/// Cast the revolutions of frame `plan` (each agent's side by side; each also splits its
/// columns over idle threads), reading back instead those `on_disk[i]` recorded, when the file
/// still has the recorded size and checksum and decodes (else it is cast again).
/// `spare` holds finished point buffers to reuse (no fresh pages for every revolution).
pub fn scan_frame(
    sc: &Scenario,
    world: &World,
    store: &TrajectoryStore,
    rigs: &[SensorRig],
    plan: &frames::FramePlan,
    on_disk: &[Option<Recorded>],
    spare: &mut Vec<Vec<lidar::scan::Point>>,
) -> Result<FrameScans, DatasetError> {
    let jobs: Vec<(&frames::Contribution, Result<&Recorded, Vec<lidar::scan::Point>>)> = plan
        .contributions
        .iter()
        .zip(on_disk)
        .map(|(c, p)| (c, p.as_ref().ok_or_else(|| spare.pop().unwrap_or_default())))
        .collect();
    let started = std::time::Instant::now();
    let cast = |c: &frames::Contribution, buffer| -> Result<_, DatasetError> {
        let rig = &rigs[c.rig];
        let scan =
            lidar::cast_into(world, store, rig, c.revolution, sc.lidar.timing, sc.seed, buffer)?;
        Ok((scan.points, true))
    };
    let done: Vec<Result<(Vec<lidar::scan::Point>, bool), DatasetError>> = jobs
        .into_par_iter()
        .map(|(c, job)| match job {
            Err(buffer) => cast(c, buffer),
            Ok(recorded) => match recorded.read_back() {
                Some(points) => Ok((points, false)),
                None => cast(c, Vec::new()),
            },
        })
        .collect();
    let elapsed = started.elapsed().as_secs_f64();
    let mut scans = FrameScans {
        clouds: Vec::new(),
        cast: Vec::new(),
        stats: Vec::new(),
        rays: 0,
        cast_seconds: 0.0,
    };
    for (c, r) in plan.contributions.iter().zip(done) {
        let (points, cast) = r?;
        if cast {
            scans.rays +=
                rigs[c.rig].spec.azimuth_steps as u64 * rigs[c.rig].spec.channels() as u64;
        }
        scans.stats.push(ScanStats::of(&points));
        scans.clouds.push(points);
        scans.cast.push(cast);
    }
    if scans.rays > 0 {
        scans.cast_seconds = elapsed;
    }
    Ok(scans)
}

/// Writes one scenario's dataset frame by frame (the batch `write` and the online loop's disk
/// sink): `open` checks the folder and writes scenario.yaml, `frame` writes a frame's new PCDs
/// (and renders), `finish` writes trajectories.csv and, last, frames.jsonl.
#[derive(Debug)]
pub struct DiskWriter {
    opts: Options,
    /// The PCD writer thread (with points only): it appends manifest.jsonl as each frame's
    /// PCDs are written and returns every entry in frame order (manifest.jsonl's final lines).
    /// Declared before the lock, so that a writer dropped part way drains its queue first.
    pcds: Option<background::Background>,
    /// Held while writing: a second writer into the folder is refused.
    _lock: std::fs::File,
    lines: String,
    /// What an interrupted writer recorded (the PCDs a resume may read back).
    recorded: Manifest,
    /// The scenario folder's handle, taken before any PCD is written, for the one sync.
    sync: BatchSync,
    summary: Summary,
}

impl DiskWriter {
    pub fn open(sc: &Scenario, out: &Path, opts: &Options) -> Result<DiskWriter, DatasetError> {
        let dir = scenario_dir(sc, out, &opts.split)?;
        if dir.join("frames.jsonl").exists() {
            return Err(DatasetError::AlreadyComplete(dir));
        }
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let lock_path = dir.join(".lock");
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(io(&lock_path))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => return Err(DatasetError::Locked { dir }),
            Err(std::fs::TryLockError::Error(e)) => return Err(io(&lock_path)(e)),
        }
        // An interrupted writer's temporaries (`.<name>.tmp<pid>-<n>`) are never reused.
        remove_stale_temporaries(&dir).map_err(io(&dir))?;
        let yaml = sc.resolved_yaml();
        let yaml_path = dir.join("scenario.yaml");
        if yaml_path.exists() {
            let old = std::fs::read_to_string(&yaml_path).map_err(io(&yaml_path))?;
            if old != yaml {
                return Err(DatasetError::Mismatch { dir });
            }
        }
        atomic_write(&yaml_path, yaml.as_bytes()).map_err(io(&yaml_path))?;
        let recorded = Manifest::load(&dir);
        let sync = BatchSync::open(&dir).map_err(io(&dir))?;
        let pcds = if opts.points {
            let path = dir.join(manifest::FILE);
            let f = std::fs::OpenOptions::new().create(true).append(true).open(&path);
            let log = f.map_err(io(&path))?;
            Some(background::Background::start(&dir, log).map_err(io(&dir))?)
        } else {
            None
        };
        Ok(DiskWriter {
            _lock: lock,
            opts: opts.clone(),
            lines: String::new(),
            recorded,
            pcds,
            sync,
            summary: Summary {
                dir,
                frames: 0,
                points: 0,
                revolutions_cast: 0,
                revolutions_resumed: 0,
                rays: 0,
                cast_seconds: 0.0,
            },
        })
    }

    pub fn dir(&self) -> &Path {
        &self.summary.dir
    }

    /// What an interrupted writer recorded (empty without points): `Manifest::reusable` gives
    /// the PCDs of a frame to read back rather than cast.
    pub fn resume(&self) -> Manifest {
        if self.opts.points {
            self.recorded.clone()
        } else {
            Manifest::default()
        }
    }

    pub fn frame(
        &mut self,
        rigs: &[SensorRig],
        store: &TrajectoryStore,
        plan: &frames::FramePlan,
        scans: &FrameScans,
        record: &FrameRecord,
    ) -> Result<(), DatasetError> {
        if let Some(pcds) = &mut self.pcds {
            // Each new PCD is encoded here (side by side, into buffers the writer has finished
            // with), then checksummed and written by the writer thread.
            // (file, points, the recorded entry or a buffer to encode into)
            let files: Vec<_> = plan
                .contributions
                .iter()
                .zip(&scans.clouds)
                .zip(&scans.cast)
                .map(|((c, pts), cast)| {
                    let file = frames::truth::pcd_path(&rigs[c.rig].agent, plan.frame);
                    let kept = match self.recorded.get(&file) {
                        Some(e) if !cast => Ok(e.clone()),
                        _ => Err(pcds.buffer()),
                    };
                    (file, pts, kept)
                })
                .collect();
            let items: Vec<background::Item> = files
                .into_par_iter()
                .map(|(file, pts, kept)| match kept {
                    Ok(e) => background::Item::Keep(e),
                    Err(mut bytes) => {
                        pcd::encode_pages(pts, &mut bytes);
                        background::Item::Write { file, bytes }
                    }
                })
                .collect();
            pcds.send(items).map_err(|(path, source)| DatasetError::Io { path, source })?;
        }
        let s = &mut self.summary;
        for (pts, cast) in scans.clouds.iter().zip(&scans.cast) {
            if *cast {
                s.revolutions_cast += 1;
            } else {
                s.revolutions_resumed += 1;
            }
            s.points += pts.len();
        }
        s.rays += scans.rays;
        s.cast_seconds += scans.cast_seconds;
        if self.opts.render {
            render_frame(&s.dir, record, rigs, plan, &scans.clouds, store)?;
        }
        self.lines.push_str(&crate::jsonl::to_string([record]));
        s.frames += 1;
        Ok(())
    }

    /// trajectories.csv, then frames.jsonl (last: its presence marks a complete dataset).
    /// Every PCD is on the disk (one sync of the filesystem) before frames.jsonl is written.
    pub fn finish(mut self, store: &TrajectoryStore) -> Result<Summary, DatasetError> {
        let dir = &self.summary.dir;
        let csv = dir.join("trajectories.csv");
        crate::export::write_trajectories_csv(store, &csv).map_err(io(&csv))?;
        if let Some(pcds) = &mut self.pcds {
            let entries =
                pcds.finish().map_err(|(path, source)| DatasetError::Io { path, source })?;
            let files: Vec<PathBuf> = entries.iter().map(|e| dir.join(&e.file)).collect();
            self.sync.sync(&files).map_err(io(dir))?;
            // In frame order, whatever was resumed: the same bytes as an uninterrupted run's.
            let path = dir.join(manifest::FILE);
            crate::jsonl::write(&path, &entries).map_err(io(&path))?;
        }
        let fj = dir.join("frames.jsonl");
        atomic_write(&fj, self.lines.as_bytes()).map_err(io(&fj))?;
        // Complete: a later writer is refused by frames.jsonl itself.
        let _ = std::fs::remove_file(dir.join(".lock"));
        Ok(self.summary)
    }
}

/// Remove the temporaries of `export::atomic_write` (`.<name>.tmp<pid>-<n>`) that an interrupted
/// run left in `dir` and its agent folders (the caller holds the folder's lock).
fn remove_stale_temporaries(dir: &Path) -> std::io::Result<()> {
    let is_temp = |n: &str| n.starts_with('.') && n.contains(".tmp");
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        if e.file_type()?.is_dir() {
            for f in std::fs::read_dir(e.path())? {
                let f = f?;
                if is_temp(&f.file_name().to_string_lossy()) {
                    std::fs::remove_file(f.path())?;
                }
            }
        } else if is_temp(&name) {
            std::fs::remove_file(e.path())?;
        }
    }
    Ok(())
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError {
    let path = path.to_path_buf();
    move |source| DatasetError::Io { path, source }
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

/// The whole dataset of a simulated run (the batch path: the store holds the whole run).
pub fn write(
    sc: &Scenario,
    store: &TrajectoryStore,
    world: &World,
    out: &Path,
    opts: &Options,
) -> Result<Summary, DatasetError> {
    let mut writer = DiskWriter::open(sc, out, opts)?;
    let rigs = SensorRig::from_scenario(sc, store)?;
    let plans = frames::plan_frames(sc, &rigs, store)?;
    let bar = crate::traffic::step_bar(plans.len(), opts.progress, "frames");
    bar.set_message("lidar");
    let mut spare = Vec::new();
    let resume = writer.resume();
    for plan in &plans {
        let on_disk = resume.reusable(&rigs, plan);
        let scans = scan_frame(sc, world, store, &rigs, plan, &on_disk, &mut spare)?;
        let record = frames::ground_truth(&rigs, store, plan, &scans.stats)?;
        writer.frame(&rigs, store, plan, &scans, &record)?;
        spare.extend(scans.clouds);
        bar.inc(1);
    }
    bar.finish_and_clear();
    writer.finish(store)
}

fn render_frame(
    dir: &Path,
    record: &FrameRecord,
    rigs: &[SensorRig],
    plan: &frames::FramePlan,
    clouds: &[Vec<lidar::scan::Point>],
    store: &TrajectoryStore,
) -> Result<(), DatasetError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(dir: &Path) -> Scenario {
        let net = dir.join("n.net.xml");
        std::fs::write(&net, "<net/>").unwrap();
        let yaml = "name: s\nduration: 2\nwarmup: 1\ntraffic: {engine: sumo, net: n.net.xml}\n";
        Scenario::from_str(yaml, &dir.join("s.yaml"), &[]).unwrap()
    }

    /// A second writer into a folder being written is refused; once the first is gone (its
    /// process ended, here its writer dropped) the folder opens again, without the first one's
    /// temporaries.
    #[test]
    fn one_writer_at_a_time_and_no_stale_temporaries() {
        let tmp = tempfile::tempdir().unwrap();
        let sc = scenario(tmp.path());
        let out = tmp.path().join("out");
        let opts = Options::split("train", false);
        let first = DiskWriter::open(&sc, &out, &opts).unwrap();
        let stale = first.dir().join("cav1/.000007.pcd.tmp4242-0");
        std::fs::create_dir_all(stale.parent().unwrap()).unwrap();
        std::fs::write(&stale, b"half").unwrap();
        let err = DiskWriter::open(&sc, &out, &opts).unwrap_err();
        assert!(matches!(err, DatasetError::Locked { .. }), "{err}");
        assert!(err.to_string().contains(".lock"), "{err}");
        drop(first);
        let again = DiskWriter::open(&sc, &out, &opts).unwrap();
        assert!(!stale.exists(), "a stale temporary survived the resume");
        let store = TrajectoryStore::new(0.05);
        let dir = again.dir().to_path_buf();
        again.finish(&store).unwrap();
        assert!(dir.join("frames.jsonl").is_file() && !dir.join(".lock").exists());
    }
}
