//! Traffic sources. A `TrafficSource` steps a traffic simulation and reports every road user in
//! SUMO's own terms (front bumper, compass angle); `convert` turns that into boxes, and
//! `simulate` fills the trajectory store from any source.

pub mod convert;
pub mod demand;
pub mod sumo;

use crate::scenario::Scenario;
use crate::trajectory::{Event, EventKind, ObjectClass, ObjectInfo, TrajectoryStore};
use std::path::Path;

/// One road user as a traffic source reports it (SUMO conventions, before conversion).
#[derive(Debug, Clone, PartialEq)]
pub struct RawObject {
    pub name: String,
    pub vclass: String,
    pub type_id: String,
    pub length: f64,
    pub width: f64,
    pub height: f64,
    /// Front-bumper centre, at ground level.
    pub front: [f64; 3],
    /// Degrees clockwise from north.
    pub angle_deg: f64,
    pub speed: f64,
    pub slope_deg: f64,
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
    #[error("{0}")]
    Demand(String),
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

pub trait TrafficSource {
    /// Advance by one step.
    fn step(&mut self) -> Result<StepResult, TrafficError>;
    fn step_length(&self) -> f64;
    /// Simulation time of the next step's state.
    fn time(&self) -> f64;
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

/// Run the scenario's traffic from t = 0 to `duration` and return the filled store.
/// `work_dir` receives SUMO's logs and generated demand (a temporary folder when None).
pub fn simulate(
    sc: &Scenario,
    work_dir: Option<&Path>,
    progress: bool,
) -> Result<(TrajectoryStore, RunSummary), TrafficError> {
    // A first-use set-up of the Python environment is not part of the run's wall time.
    crate::python_env::PythonEnv::ensure()?;
    let started = std::time::Instant::now();
    let tmp;
    let dir = match work_dir {
        Some(d) => {
            std::fs::create_dir_all(d)?;
            d.to_path_buf()
        }
        None => {
            tmp = std::env::temp_dir().join(format!("tacood-{}-{}", sc.name, std::process::id()));
            std::fs::create_dir_all(&tmp)?;
            tmp
        }
    };
    let mut source = sumo::SumoSource::start(sc, &dir)?;
    let mut store = TrajectoryStore::new(source.step_length());
    let steps = (sc.duration / sc.traffic.step_length).round() as usize;
    let bar = if progress {
        indicatif::ProgressBar::new(steps as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:10} [{bar:40}] {pos}/{len} steps, {per_sec}, eta {eta}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    bar.set_message("traffic");
    let (mut max_concurrent, mut warnings) = (0, 0);
    for _ in 0..steps {
        let r = source.step()?;
        max_concurrent = max_concurrent.max(r.objects.len());
        // SUMO prints its warnings to stderr itself; they are counted and kept in its log.
        for w in &r.warnings {
            tracing::debug!("SUMO: {w}");
        }
        warnings += r.warnings.len();
        for o in &r.objects {
            let sample = convert::sample_from_sumo(r.t, o);
            store.record(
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
            store.events.push(Event { t: r.t, name, kind });
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    drop(source);
    let mut by_class = std::collections::BTreeMap::new();
    for tr in &store.tracks {
        *by_class.entry(tr.info.class.as_str().to_string()).or_insert(0) += 1;
    }
    let count = |k: EventKind| store.events.iter().filter(|e| e.kind == k).count();
    let summary = RunSummary {
        scenario: sc.name.clone(),
        seed: sc.seed,
        duration: sc.duration,
        step_length: sc.traffic.step_length,
        steps,
        objects: store.tracks.len(),
        by_class,
        max_concurrent,
        teleports: count(EventKind::TeleportStart),
        collisions: count(EventKind::Collision),
        warnings,
        wall_seconds: started.elapsed().as_secs_f64(),
    };
    if work_dir.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok((store, summary))
}
