//! Traffic sources. A `TrafficSource` steps a traffic simulation and reports every road user in
//! the source's own terms (SUMO's front bumper and compass angle, highway-env's y-down plane);
//! `convert` turns that into boxes, and `simulate` fills the trajectory store from any source.
//!
//! - `sumo`: SUMO through libsumo; `demand`: its seeded random demand.
//! - `highway`: highway-env (Farama), one simulation frame per step.
//! - `embed`: the embedded interpreter both bridges run in.

pub mod convert;
pub mod demand;
#[cfg(feature = "sumo")]
pub mod embed;
#[cfg(feature = "sumo")]
pub mod highway;
#[cfg(feature = "sumo")]
pub mod sumo;

use crate::scenario::Scenario;
use crate::trajectory::{Event, EventKind, ObjectClass, ObjectInfo, TrajectoryStore};
use std::path::{Path, PathBuf};

/// Where a source puts an object, in its own terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RawPose {
    /// SUMO: the front-bumper centre at ground level, degrees clockwise from north.
    Sumo { front: [f64; 3], angle_deg: f64 },
    /// highway-env: the box centre in its plane (y pointing down), its heading in radians.
    HighwayEnv { position: [f64; 2], heading: f64 },
}

/// One road user as a traffic source reports it (before conversion).
#[derive(Debug, Clone, PartialEq)]
pub struct RawObject {
    pub name: String,
    pub vclass: String,
    pub type_id: String,
    pub length: f64,
    pub width: f64,
    pub height: f64,
    pub pose: RawPose,
    pub speed: f64,
}

/// What one step produced.
#[derive(Debug, Clone, Default)]
pub struct StepResult {
    pub t: f64,
    pub objects: Vec<RawObject>,
    pub events: Vec<(String, EventKind)>,
    /// Warnings the source emitted during the step.
    pub warnings: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum TrafficError {
    #[error("SUMO: {0}")]
    Sumo(String),
    #[error(transparent)]
    PythonEnv(#[from] crate::python_env::PythonEnvError),
    #[error("Python: {0}")]
    Python(String),
    /// A scenario's highway-env environment that cannot run (the message names the field).
    #[error("{file}: {message}")]
    HighwayEnv { file: PathBuf, message: String },
    #[error("{0}")]
    Demand(String),
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// A command to a vehicle, taking effect at the next step.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Drive at exactly this speed (m/s) from the next step on (a controlled vehicle).
    Speed { vehicle: String, speed: f64 },
    /// Slow to `speed` over `duration` seconds (a scripted event, e.g. a lead braking hard).
    SlowDown { vehicle: String, speed: f64, duration: f64 },
}

/// What a controller may know about its own vehicle besides its detections.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleView {
    pub speed: f64,
    /// The speed limit of its lane for its type (m/s).
    pub allowed_speed: f64,
    /// Distance driven since departure (m).
    pub driven: f64,
    /// Length of its whole route (m), where the source knows it.
    pub route_length: Option<f64>,
    /// The next traffic light on its route: distance (m) and state (`r`, `y`, `g`, `G`, ...).
    pub signal: Option<(f64, char)>,
}

pub trait TrafficSource {
    /// Advance by one step.
    fn step(&mut self) -> Result<StepResult, TrafficError>;
    fn step_length(&self) -> f64;
    /// Simulation time of the next step's state.
    fn time(&self) -> f64;
    /// Hand `vehicle` to the caller's controller: the source applies its commands as given,
    /// without its own car-following or lane changes.
    fn take_control(&mut self, vehicle: &str) -> Result<(), TrafficError>;
    fn apply(&mut self, command: &Command) -> Result<(), TrafficError>;
    /// The vehicle's own state, None when it is not (or no longer) in the network.
    fn view(&self, vehicle: &str) -> Result<Option<VehicleView>, TrafficError>;
}

/// Summary of a simulated run, written as `summary.json` by `tacood run`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunSummary {
    pub scenario: String,
    pub seed: u64,
    pub duration: f64,
    pub step_length: f64,
    pub steps: usize,
    pub objects: usize,
    pub by_class: std::collections::BTreeMap<String, usize>,
    pub max_concurrent: usize,
    pub teleports: usize,
    pub collisions: usize,
    pub warnings: usize,
    pub wall_seconds: f64,
}

/// Fills a trajectory store from a traffic source's steps and counts what `RunSummary` reports.
/// `simulate` (batch) and the online pipeline both record through it, so both build the same
/// store from the same steps.
#[derive(Debug)]
pub struct Recorder {
    pub store: TrajectoryStore,
    pub steps: usize,
    pub max_concurrent: usize,
    pub warnings: usize,
}

impl Recorder {
    pub fn new(step_length: f64) -> Recorder {
        Recorder {
            store: TrajectoryStore::new(step_length),
            steps: 0,
            max_concurrent: 0,
            warnings: 0,
        }
    }

    /// Append one step's objects and events to the store.
    pub fn record(&mut self, r: StepResult) {
        self.steps += 1;
        self.max_concurrent = self.max_concurrent.max(r.objects.len());
        // SUMO prints its warnings to stderr itself; they are counted and kept in its log.
        for w in &r.warnings {
            tracing::debug!("traffic: {w}");
        }
        self.warnings += r.warnings.len();
        for o in &r.objects {
            let sample = convert::sample(r.t, o);
            self.store.record(
                r.t,
                |id| ObjectInfo {
                    id,
                    name: o.name.clone(),
                    class: ObjectClass::from_vclass(&o.vclass),
                    vclass: o.vclass.clone(),
                    type_id: o.type_id.clone(),
                    length: o.length,
                    width: o.width,
                    height: o.height,
                },
                &o.name,
                sample,
            );
        }
        for (name, kind) in r.events {
            self.store.events.push(Event { t: r.t, name, kind });
        }
    }

    /// The run's summary, `wall_seconds` since `started`.
    pub fn summary(&self, sc: &Scenario, started: std::time::Instant) -> RunSummary {
        let store = &self.store;
        let mut by_class = std::collections::BTreeMap::new();
        for tr in &store.tracks {
            *by_class.entry(tr.info.class.as_str().to_string()).or_insert(0) += 1;
        }
        let count = |k: EventKind| store.events.iter().filter(|e| e.kind == k).count();
        RunSummary {
            scenario: sc.name.clone(),
            seed: sc.seed,
            duration: sc.duration,
            step_length: sc.traffic.step_length,
            steps: self.steps,
            objects: store.tracks.len(),
            by_class,
            max_concurrent: self.max_concurrent,
            teleports: count(EventKind::TeleportStart),
            collisions: count(EventKind::Collision),
            warnings: self.warnings,
            wall_seconds: started.elapsed().as_secs_f64(),
        }
    }
}

/// The number of traffic steps of a scenario.
pub fn step_count(sc: &Scenario) -> usize {
    (sc.duration / sc.traffic.step_length).round() as usize
}

/// A progress bar over traffic steps (hidden unless `progress`).
pub fn step_bar(steps: usize, progress: bool, unit: &str) -> indicatif::ProgressBar {
    let bar = if progress {
        indicatif::ProgressBar::new(steps as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{msg:10}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{per_sec}}, eta {{eta}}"
        ))
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}

/// A folder for SUMO's logs and generated demand: `work_dir`, or a fresh temporary folder that
/// is removed when the returned guard drops.
pub fn work_folder(
    sc: &Scenario,
    work_dir: Option<&Path>,
) -> Result<(PathBuf, Option<tempfile::TempDir>), TrafficError> {
    match work_dir {
        Some(d) => {
            std::fs::create_dir_all(d)?;
            Ok((d.to_path_buf(), None))
        }
        None => {
            let tmp = crate::cleanup::temp_folder(&sc.name)?;
            Ok((tmp.path().to_path_buf(), Some(tmp)))
        }
    }
}

/// Start the scenario's traffic source (`traffic.engine`); SUMO's logs and generated demand go
/// to `work_dir`.
#[cfg(feature = "sumo")]
pub fn start(sc: &Scenario, work_dir: &Path) -> Result<Box<dyn TrafficSource>, TrafficError> {
    Ok(match sc.traffic.engine {
        crate::scenario::Engine::Sumo => Box::new(sumo::SumoSource::start(sc, work_dir)?),
        crate::scenario::Engine::HighwayEnv => Box::new(highway::HighwaySource::start(sc)?),
    })
}

/// Run the scenario's traffic from t = 0 to `duration` and return the filled store.
/// `work_dir` receives SUMO's logs and generated demand (a temporary folder when None, removed
/// on every exit path).
#[cfg(feature = "sumo")]
pub fn simulate(
    sc: &Scenario,
    work_dir: Option<&Path>,
    progress: bool,
) -> Result<(TrajectoryStore, RunSummary), TrafficError> {
    // A first-use set-up of the Python environment is not part of the run's wall time.
    crate::python_env::PythonEnv::ensure()?;
    let started = std::time::Instant::now();
    let (dir, _tmp) = work_folder(sc, work_dir)?;
    let mut source = start(sc, &dir)?;
    let mut rec = Recorder::new(source.step_length());
    let steps = step_count(sc);
    let bar = step_bar(steps, progress, "steps");
    bar.set_message("traffic");
    for _ in 0..steps {
        rec.record(source.step()?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    drop(source);
    let summary = rec.summary(sc, started);
    Ok((rec.store, summary))
}
