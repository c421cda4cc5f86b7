//! The online loop. `Pipeline::step` advances the traffic by one step, records it, places the
//! sensors whose vehicles have appeared, and assembles every frame whose revolutions are
//! complete: frame k (the ego's revolution k) is assembled one traffic step after its end, so
//! every column of it, and every cooperator revolution it uses (ended by `t_aligned -
//! latency`), was fired before the store's newest sample, and each column is posed exactly as
//! the batch path (`sim::traffic::simulate`, then `sim::dataset::write`) poses it: the same
//! frames, byte for byte. The caller handles each frame (detector, sinks) and then commands the
//! traffic (`source_mut`) before the next step.

pub mod acc;
pub mod external;
pub mod run;
pub mod safety;
pub mod sinks;

use sim::dataset::{DatasetError, FrameScans};
use sim::frames::{FramePlan, FrameRecord};
use sim::lidar::rig::SensorRig;
use sim::lidar::scan::Point;
use sim::scenario::Scenario;
use sim::traffic::{Recorder, TrafficSource};
use sim::trajectory::TrajectoryStore;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error(transparent)]
    Traffic(#[from] sim::traffic::TrafficError),
    #[error(transparent)]
    World(#[from] sim::world::WorldError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Rig(#[from] sim::lidar::rig::RigError),
    #[error(transparent)]
    Frame(#[from] sim::frames::FrameError),
    #[error(transparent)]
    Input(#[from] perception::eval::InputError),
    #[error(transparent)]
    Detect(#[from] perception::frame_detector::DetectError),
    #[error(transparent)]
    Detector(#[from] perception::detector::training::DetectorError),
    #[error(transparent)]
    StreamLts(#[from] perception::streamlts::model::StreamLtsError),
    #[error(transparent)]
    Render(#[from] sim::dataset::render::RenderError),
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
    #[error("writing {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Plot(String),
}

/// One assembled frame, as the caller's handler sees it.
pub struct Frame<'a> {
    pub plan: &'a FramePlan,
    pub scans: &'a FrameScans,
    pub record: &'a FrameRecord,
    pub rigs: &'a [SensorRig],
    pub store: &'a TrajectoryStore,
    /// `store` as the run's trajectories.csv holds it (its values rounded as the file writes
    /// them): what the detectors pose their points with, so the loop's detections are those
    /// `tacood detect` computes from the dataset, byte for byte.
    pub served: &'a TrajectoryStore,
}

impl Frame<'_> {
    /// The view a detector gets.
    pub fn loop_frame(&self) -> perception::frame_detector::LoopFrame<'_> {
        perception::frame_detector::LoopFrame {
            record: self.record,
            clouds: &self.scans.clouds,
            store: self.served,
        }
    }
}

/// Each frame's point clouds an interrupted writer recorded (the disk sink's resume), by plan.
pub type OnDisk<'a> = &'a dyn Fn(&[SensorRig], &FramePlan) -> Vec<Option<sim::dataset::Recorded>>;

pub struct Pipeline<'s> {
    pub sc: &'s Scenario,
    source: Box<dyn TrafficSource>,
    pub recorder: Recorder,
    /// The recorder's store as trajectories.csv serves it, kept up after every step.
    served: sim::export::AsWritten,
    world: sim::world::World,
    /// Sensors placed so far, in the order their vehicles appeared (RSUs from the start).
    rigs: Vec<SensorRig>,
    placed: Vec<bool>,
    ego: Option<usize>,
    /// The ego revolution of the next frame to assemble.
    next_frame: Option<i64>,
    steps: usize,
    spare: Vec<Vec<Point>>,
    _work: Option<tempfile::TempDir>,
    /// Wall seconds spent casting.
    pub cast_seconds: f64,
    /// Wall seconds spent stepping the traffic and recording it (the sensors placed).
    pub traffic_seconds: f64,
    pub rays: u64,
    pub frames: usize,
}

impl<'s> Pipeline<'s> {
    /// Start the traffic (SUMO's logs and demand into `work_dir`, else a temporary folder
    /// removed with the pipeline) and build the world.
    pub fn start(sc: &'s Scenario, work_dir: Option<&Path>) -> Result<Pipeline<'s>, LoopError> {
        let env = sim::python_env::PythonEnv::ensure().map_err(sim::traffic::TrafficError::from)?;
        let (dir, tmp) = sim::traffic::work_folder(sc, work_dir)?;
        // Every agent's sensor specification is checked before the traffic runs.
        for a in &sc.agents {
            sim::lidar::preset::agent_spec(sc, a).map_err(|source| {
                sim::lidar::rig::RigError::Spec { agent: a.id.clone(), source }
            })?;
        }
        // The world (meshes, buildings) is built while the traffic starts (random demand,
        // SUMO loading the network): neither needs the other. A broken world is reported
        // before a traffic error, as when they ran one after the other.
        let mesh_dir = env.mesh_dir();
        let (world, source) = std::thread::scope(|s| {
            let world = s.spawn(|| sim::world::World::build(sc, Some(&mesh_dir)));
            let source = sim::traffic::start(sc, &dir);
            (world.join(), source)
        });
        let world = world.unwrap_or_else(|panic| std::panic::resume_unwind(panic))?;
        let source = source?;
        Ok(Pipeline {
            sc,
            recorder: Recorder::new(source.step_length()),
            served: Default::default(),
            source,
            world,
            rigs: Vec::new(),
            placed: vec![false; sc.agents.len()],
            ego: None,
            next_frame: None,
            steps: sim::traffic::step_count(sc),
            spare: Vec::new(),
            _work: tmp,
            cast_seconds: 0.0,
            traffic_seconds: 0.0,
            rays: 0,
            frames: 0,
        })
    }

    pub fn world(&self) -> &sim::world::World {
        &self.world
    }

    pub fn store(&self) -> &TrajectoryStore {
        &self.recorder.store
    }

    pub fn source_mut(&mut self) -> &mut dyn TrafficSource {
        self.source.as_mut()
    }

    pub fn total_steps(&self) -> usize {
        self.steps
    }

    /// Simulation time of the newest step.
    pub fn time(&self) -> f64 {
        self.source.time()
    }

    /// Whether every step of the scenario has run.
    pub fn done(&self) -> bool {
        self.recorder.steps >= self.steps
    }

    /// One traffic step, then every frame it completes, each passed to `handle`.
    pub fn step(
        &mut self,
        on_disk: Option<OnDisk<'_>>,
        handle: &mut dyn FnMut(Frame<'_>) -> Result<(), LoopError>,
    ) -> Result<(), LoopError> {
        let started = std::time::Instant::now();
        let r = self.source.step()?;
        self.recorder.record(r);
        self.served.extend(&self.recorder.store);
        self.place_rigs()?;
        self.traffic_seconds += started.elapsed().as_secs_f64();
        let t_now = self.recorder.store.t_end;
        let step = self.recorder.store.step_length;
        // A frame is complete one step after its revolution's end.
        self.assemble(|end| end + step <= t_now + 1e-9, on_disk, handle)
    }

    /// After the last step: the frames that end by the last step (batch: by the duration and
    /// the store's end), then the checks the batch path makes once.
    pub fn finish(
        &mut self,
        on_disk: Option<OnDisk<'_>>,
        handle: &mut dyn FnMut(Frame<'_>) -> Result<(), LoopError>,
    ) -> Result<(), LoopError> {
        let t_end = self.recorder.store.t_end;
        self.assemble(|end| end <= t_end + 1e-9, on_disk, handle)?;
        if self.sc.agents.is_empty() {
            return Ok(());
        }
        let ego = self.sc.ego_agent().ok_or(sim::frames::FrameError::NoAgents)?;
        if self.ego.is_none() {
            return Err(sim::lidar::rig::RigError::NoCarrier {
                agent: ego.id.clone(),
                vehicle: ego.vehicle.clone().unwrap_or_default(),
            }
            .into());
        }
        for (a, placed) in self.sc.agents.iter().zip(&self.placed) {
            if !placed {
                tracing::warn!(
                    "agent `{}`: vehicle `{}` never appears in the traffic; it contributes nothing",
                    a.id,
                    a.vehicle.as_deref().unwrap_or("")
                );
            }
        }
        Ok(())
    }

    fn place_rigs(&mut self) -> Result<(), LoopError> {
        let ego_id = self.sc.ego_agent().map(|a| a.id.clone());
        for i in 0..self.sc.agents.len() {
            if self.placed[i] {
                continue;
            }
            if let Some(rig) = SensorRig::for_agent(self.sc, i, &self.recorder.store)? {
                self.placed[i] = true;
                if Some(&rig.agent) == ego_id.as_ref() {
                    self.ego = Some(self.rigs.len());
                    self.next_frame =
                        Some(sim::frames::first_frame(self.sc, &rig, self.recorder.store.t_start));
                }
                self.rigs.push(rig);
            }
        }
        Ok(())
    }

    fn assemble(
        &mut self,
        complete: impl Fn(f64) -> bool,
        on_disk: Option<OnDisk<'_>>,
        handle: &mut dyn FnMut(Frame<'_>) -> Result<(), LoopError>,
    ) -> Result<(), LoopError> {
        let (Some(e), Some(mut k)) = (self.ego, self.next_frame) else { return Ok(()) };
        let store = &self.recorder.store;
        loop {
            let end = self.rigs[e].revolution_end(k);
            if end > self.sc.duration + 1e-9 || !complete(end) {
                break;
            }
            if let Some(plan) = sim::frames::plan_frame(self.sc, &self.rigs, e, store, k)? {
                let disk = match on_disk {
                    Some(f) => f(&self.rigs, &plan),
                    None => vec![None; plan.contributions.len()],
                };
                let scans = sim::dataset::scan_frame(
                    self.sc,
                    &self.world,
                    store,
                    &self.rigs,
                    &plan,
                    &disk,
                    &mut self.spare,
                )?;
                self.cast_seconds += scans.cast_seconds;
                self.rays += scans.rays;
                let record = sim::frames::ground_truth(&self.rigs, store, &plan, &scans.stats)?;
                handle(Frame {
                    plan: &plan,
                    scans: &scans,
                    record: &record,
                    rigs: &self.rigs,
                    store,
                    served: self.served.store(),
                })?;
                self.frames += 1;
                self.spare.extend(scans.clouds);
            }
            k += 1;
        }
        self.next_frame = Some(k);
        Ok(())
    }
}
