//! The closed loop of `tacood run`: traffic -> frames (points + ground truth) -> the scenario's
//! model -> detections -> scores, all written into one output folder.

use crate::eval::{self, EvalConfig, EvalRange, FrameDetections, Metrics};
use sim::dataset::{self, Options};
use sim::scenario::{ModelKind, Scenario};
use sim::traffic::RunSummary;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error(transparent)]
    Traffic(#[from] sim::traffic::TrafficError),
    #[error(transparent)]
    World(#[from] sim::world::WorldError),
    #[error(transparent)]
    Dataset(#[from] dataset::DatasetError),
    #[error(transparent)]
    Input(#[from] eval::InputError),
    #[error(transparent)]
    Export(#[from] sim::export::ExportError),
    #[error(transparent)]
    Render(#[from] sim::dataset::render::RenderError),
    #[error("{path}: {message}")]
    Frames { path: PathBuf, message: String },
    #[error("writing {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Plot(String),
    #[error(transparent)]
    Detector(#[from] crate::detector::training::DetectorError),
}

/// What one loop produced.
#[derive(Debug)]
pub struct LoopReport {
    /// The scenario folder of the generated frames.
    pub dataset: PathBuf,
    /// None when the frames of an identical earlier run were reused.
    pub traffic: Option<RunSummary>,
    pub generated: Option<dataset::Summary>,
    pub frames: usize,
    pub metrics: Option<Metrics>,
}

/// Simulate, generate frames into `<out>/run/<name>/`, detect with `perception.model`, and write
/// `detections.jsonl`, `metrics.json` and `pr_curve.png` into `out`. Frames of an earlier run of
/// the identical resolved scenario are reused (they are deterministic), so a re-run re-scores.
pub fn run(sc: &Scenario, out: &Path, progress: bool) -> Result<LoopReport, LoopError> {
    // The frames depend on everything but the perception section: another model or range
    // re-scores the same frames.
    let sim_sc = Scenario { perception: Default::default(), ..sc.clone() };
    let dir = dataset::scenario_dir(sc, out, "run")?;
    let reuse = dir.join("frames.jsonl").is_file()
        && std::fs::read_to_string(dir.join("scenario.yaml"))
            .is_ok_and(|y| y == sim_sc.resolved_yaml());
    let (mut traffic, mut generated, mut store) = (None, None, None);
    if !reuse {
        let (st, summary) = sim::traffic::simulate(sc, Some(&out.join("sumo")), progress)?;
        let store = store.insert(st);
        write(out, "trajectories.csv", sim::export::trajectories_csv(store).as_bytes())?;
        write(
            out,
            "summary.json",
            serde_json::to_string_pretty(&summary).expect("summary serialises").as_bytes(),
        )?;
        let events: String = store
            .events
            .iter()
            .map(|e| serde_json::to_string(e).expect("event serialises") + "\n")
            .collect();
        write(out, "events.jsonl", events.as_bytes())?;
        traffic = Some(summary);
        if sc.agents.is_empty() {
            return Ok(LoopReport { dataset: dir, traffic, generated, frames: 0, metrics: None });
        }
        let env = sim::python_env::PythonEnv::ensure().map_err(sim::traffic::TrafficError::from)?;
        let world = sim::world::World::build(sc, Some(&env.mesh_dir()))?;
        let opts = Options { split: "run".into(), progress, render: false };
        generated = Some(dataset::write(&sim_sc, store, &world, out, &opts)?);
    }
    let records = sim::export::read_frames(&dir)?;
    let detections: Vec<FrameDetections> = match sc.perception.model {
        ModelKind::SingleFrame => {
            let weights = sc.perception.weights_file(sc);
            crate::detector::inference::TrainedDetector::load(&weights)?.detect_dataset(&dir)?
        }
        model => records.iter().map(|f| crate::oracle::detect(model, f)).collect(),
    };
    let dets_path = out.join("detections.jsonl");
    eval::write_detections(&dets_path, &detections)
        .map_err(|source| LoopError::Io { path: dets_path, source })?;
    let gt = eval::load_ground_truth(&dir)?;
    let pairs = eval::pair_frames(&gt, &detections).map_err(|k| LoopError::Frames {
        path: dir.join("frames.jsonl"),
        message: format!("frame {k} has no ground truth"),
    })?;
    let r = sc.perception.eval_range;
    let mut cfg = EvalConfig {
        range: EvalRange { min: [r[0], r[1], r[2]], max: [r[3], r[4], r[5]] },
        classes: sc.perception.classes,
        ..EvalConfig::default()
    };
    cfg.nms.score_threshold = sc.perception.score_threshold;
    let metrics = eval::evaluate(&pairs, &cfg);
    let mut json = serde_json::to_value(metrics.to_json()).expect("metrics serialise");
    json["model"] = serde_json::json!(sc.perception.model);
    json["latency"] = serde_json::json!(sc.communication.latency);
    json["scenario"] = serde_json::json!(sc.name);
    write(
        out,
        "metrics.json",
        (serde_json::to_string_pretty(&json).expect("json") + "\n").as_bytes(),
    )?;
    let png = eval::plot::pr_plot_png(&metrics).map_err(|e| LoopError::Plot(e.to_string()))?;
    write(out, "pr_curve.png", &png)?;
    if let Some(store) = &store {
        render_busiest(store, &dir, &records, &detections, out)?;
    }
    Ok(LoopReport {
        dataset: dir,
        traffic,
        generated,
        frames: records.len(),
        metrics: Some(metrics),
    })
}

/// `bev.png`: the fused bird's-eye view (paper Figure 1 style) of the frame with the most
/// objects, with the model's detections in red.
fn render_busiest(
    store: &sim::trajectory::TrajectoryStore,
    dir: &Path,
    records: &[sim::frames::FrameRecord],
    detections: &[FrameDetections],
    out: &Path,
) -> Result<(), LoopError> {
    let Some((f, dets)) = records.iter().zip(detections).max_by_key(|(f, _)| f.objects.len())
    else {
        return Ok(());
    };
    let world_dets: Vec<_> = dets.boxes.iter().map(|b| b.from_frame(&f.ego_pose_aligned)).collect();
    let pngs = sim::dataset::render::render_saved(dir, store, f, Some(&world_dets))?;
    if let Some((_, png)) = pngs.into_iter().find(|(n, _)| n == "fused") {
        write(out, "bev.png", &png)?;
    }
    Ok(())
}

fn write(out: &Path, name: &str, bytes: &[u8]) -> Result<(), LoopError> {
    let path = out.join(name);
    sim::export::atomic_write(&path, bytes).map_err(|source| LoopError::Io { path, source })
}
