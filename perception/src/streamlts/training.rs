//! Sequence training of StreamLTS on generated scenarios (what `tacood train` runs for a
//! config with a `streamlts:` section), and its held-out detection and scoring.
//!
//! The backbone and RoI head are the single-frame detector's, frozen: every frame's front end
//! runs once (`sequence_data`), then TempFusion and SpatialFusion train on windows of
//! consecutive frames (memory carried and detached, loss on the newest frame: LQDet of every
//! agent and GQDet against the frame's time-aligned vehicles), each window with a latency drawn
//! from `sequence.latency_frames` (cooperators from t, t-1, t-2, ...). The optimizer holds only
//! the fusion's parameters; checkpoints resume exactly. Held out: every frame of the `val`
//! folders in order, memory carried, scored at each `sequence.eval_latency_frames`.
//! No geometric augmentation: the cached features are not rotation-equivariant, so rotating
//! their positions would not be the rotated scene (said in the README).

use super::config::StreamLtsConfig;
use super::frame_step::{frame_losses, StreamFusion};
use super::memory::MemoryState;
use super::model::{StreamLts, StreamLtsError};
use super::sequence_data::{
    cache_scenario, count_frames, detect_scenario, CachedScenario, SequenceDataError,
};
use crate::detector::{TrainOptions, TrainReport};
use crate::eval::{write_detections, EvalRange, FrameDetections, GtFrame, Metrics};
use crate::heads::center_head::CenterLossConfig;
use crate::train::log::plot_losses;
use crate::train::{Losses, Objective, TrainConfig, TrainError, Trainer};
use candle_core::Device;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Seconds between revolutions of the generated datasets (10 Hz): a latency of `d` frames is
/// `d * FRAME_SECONDS`.
pub const FRAME_SECONDS: f64 = 0.1;

/// The `sequence:` section of a StreamLTS training config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceSection {
    /// The single-frame detector whose backbone and RoI head StreamLTS uses (frozen).
    pub single_frame_weights: PathBuf,
    /// Frames per training window (the loss is on the newest).
    #[serde(default = "default_window")]
    pub window: usize,
    /// Cooperator delays in frames, one drawn per window (latency augmentation).
    #[serde(default = "default_delays")]
    pub latency_frames: Vec<usize>,
    /// Delays at which the held-out frames are scored (`metrics.json` is the first's).
    #[serde(default = "default_delays")]
    pub eval_latency_frames: Vec<usize>,
    pub train: Vec<PathBuf>,
    pub val: Vec<PathBuf>,
}

fn default_window() -> usize {
    4
}
fn default_delays() -> Vec<usize> {
    vec![0]
}

#[derive(Deserialize)]
struct Sections {
    #[serde(default)]
    loss: CenterLossConfig,
    train: TrainConfig,
    sequence: SequenceSection,
}

/// A StreamLTS training config: the model (`StreamLtsConfig`) and the `loss:`, `train:` and
/// `sequence:` sections.
#[derive(Debug, Clone)]
pub struct SequenceConfig {
    pub model: StreamLtsConfig,
    pub loss: CenterLossConfig,
    pub train: TrainConfig,
    pub sequence: SequenceSection,
}

#[derive(Debug, thiserror::Error)]
pub enum SequenceError {
    #[error(transparent)]
    Model(#[from] StreamLtsError),
    #[error("StreamLTS training config {path}: {message}")]
    Config { path: PathBuf, message: String },
    #[error(transparent)]
    Data(#[from] SequenceDataError),
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error("i/o on {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0} already holds checkpoints of a run: pass --resume to continue it, or choose another output folder")]
    OutputInUse(PathBuf),
    #[error("no training window: no {window} consecutive frames with ego points in {folders}")]
    NoWindow { window: usize, folders: String },
}

impl From<candle_core::Error> for SequenceError {
    fn from(e: candle_core::Error) -> Self {
        SequenceError::Train(TrainError::Candle(e))
    }
}

/// Whether the YAML file at `path` is a StreamLTS config (it has a top-level `streamlts:`
/// section); false when it cannot be read (the reader that follows names the problem).
pub fn is_streamlts_config(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_norway::from_str::<serde_norway::Value>(&t).ok())
        .is_some_and(|v| v.get("streamlts").is_some())
}

impl SequenceConfig {
    pub fn from_yaml_file(path: &Path) -> Result<Self, SequenceError> {
        let model = StreamLtsConfig::from_yaml_file(path).map_err(StreamLtsError::from)?;
        let err = |message: String| SequenceError::Config { path: path.into(), message };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let doc: serde_norway::Value =
            serde_norway::from_str(&text).map_err(|e| err(e.to_string()))?;
        let mut map = serde_norway::Mapping::new();
        for k in ["loss", "train", "sequence"] {
            if let Some(v) = doc.get(k) {
                map.insert(k.into(), v.clone());
            }
        }
        let s: Sections = serde_path_to_error::deserialize(serde_norway::Value::Mapping(map))
            .map_err(|e| err(format!("{}: {}", e.path(), e.inner())))?;
        let t = &s.train;
        if t.batch_size == 0 || t.checkpoint_every == 0 || t.steps == 0 {
            return Err(err(
                "train.batch_size, train.steps and train.checkpoint_every must be positive".into(),
            ));
        }
        s.loss.group_weights.validate().map_err(err)?;
        let q = &s.sequence;
        if q.window == 0 || q.latency_frames.is_empty() || q.eval_latency_frames.is_empty() {
            return Err(err(
                "sequence.window must be positive and sequence.latency_frames / eval_latency_frames non-empty"
                    .into(),
            ));
        }
        if q.train.is_empty() || q.val.is_empty() {
            return Err(err(
                "sequence.train and sequence.val: list at least one scenario folder each".into(),
            ));
        }
        Ok(SequenceConfig { model, loss: s.loss, train: s.train, sequence: s.sequence })
    }
}

/// Training windows over cached scenarios: (scenario, newest frame) of every run of `window`
/// consecutive frames that all have ego points.
pub fn windows(scenarios: &[CachedScenario], window: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (s, scn) in scenarios.iter().enumerate() {
        for k in 0..scn.frames.len() {
            if scn.consecutive(k, window) && (k + 1 - window..=k).all(|j| scn.frames[j].has_ego) {
                out.push((s, k));
            }
        }
    }
    out
}

/// The sequence objective: one window per sample.
pub struct SequenceObjective<'a> {
    pub fusion: &'a StreamFusion,
    pub scenarios: &'a [CachedScenario],
    pub windows: Vec<(usize, usize)>,
    pub window: usize,
    pub delays: &'a [usize],
    pub loss: &'a CenterLossConfig,
    pub memory_frames: usize,
}

impl Objective for SequenceObjective<'_> {
    fn num_samples(&self) -> usize {
        self.windows.len()
    }

    fn loss(&self, index: usize, rng: &mut ChaCha8Rng) -> candle_core::Result<Losses> {
        let (s, k) = self.windows[index];
        let delay = self.delays[rng.random_range(0..self.delays.len())];
        let scn = &self.scenarios[s];
        let mut memory = MemoryState::new(self.memory_frames);
        let mut last = None;
        for j in k + 1 - self.window..=k {
            let queries = scn.frame_queries(j, Some(delay), &Device::Cpu)?;
            last = Some(self.fusion.step(&queries, scn.frames[j].t_aligned, &mut memory, true)?);
        }
        let out = last.expect("window >= 1");
        frame_losses(&out, &scn.frames[k].targets, self.loss, out.local.len())
    }
}

/// Every folder through the model's front end, with one progress bar.
pub fn cache_folders(
    model: &StreamLts,
    dirs: &[PathBuf],
    what: &str,
    progress: bool,
) -> Result<Vec<CachedScenario>, SequenceError> {
    let bar = if progress {
        indicatif::ProgressBar::new(count_frames(dirs)?)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{what} front ends {{bar:30}} {{pos}}/{{len}} frames [{{elapsed}} < {{eta}}]"
        ))
        .expect("static template"),
    );
    let out = dirs.iter().map(|d| cache_scenario(model, d, &bar)).collect::<Result<_, _>>()?;
    bar.finish();
    Ok(out)
}

/// Scores of held-out detections over the grid's range (vehicles, AP@0.3/0.5/0.7).
pub fn score_scenarios(model: &StreamLts, gts: &[GtFrame], dets: &[FrameDetections]) -> Metrics {
    let g = model.config.backbone.grid.range.map(f64::from);
    crate::detector::objective::score(
        gts,
        dets,
        &model.config.inference.nms(),
        EvalRange { min: [g[0], g[1], g[2]], max: [g[3], g[4], g[5]] },
    )
}

/// Train StreamLTS as the config says into `opts.out`, then detect and score the held-out
/// folders. Writes checkpoints/, train_log.csv, loss.png, `streamlts.safetensors` with its
/// `streamlts.yaml` (the config) for `perception.weights`, and per held-out latency
/// `detections_latency<ms>.jsonl` and `metrics_latency<ms>.json` (the first also as
/// `detections.jsonl` / `metrics.json`), and `*_ego_only.*` without the cooperators.
pub fn train(opts: &TrainOptions) -> Result<TrainReport, SequenceError> {
    let mut cfg = SequenceConfig::from_yaml_file(&opts.config)?;
    if let Some(n) = opts.steps {
        cfg.train.steps = n;
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SequenceError::Io { path, source }
    };
    crate::detector::training::prepare_run_folder(&opts.config, &opts.out)
        .map_err(|(path, source)| SequenceError::Io { path, source })?;

    let device = Device::Cpu;
    let (model, store) = StreamLts::from_single_frame(
        &opts.config,
        &cfg.sequence.single_frame_weights,
        cfg.train.seed,
    )?;
    let trainable = store.subset(&["temp_fusion.", "spatial_fusion."]);
    let mut trainer = Trainer::new(cfg.train.clone(), trainable.clone(), &opts.out, &device)
        .map_err(|e| match e {
            TrainError::Config(message) => {
                SequenceError::Config { path: opts.config.clone(), message }
            }
            e => e.into(),
        })?;
    if !opts.resume && crate::train::checkpoint::latest(&trainer.checkpoint_dir())?.is_some() {
        return Err(SequenceError::OutputInUse(opts.out.clone()));
    }
    let resumed_from = if opts.resume { trainer.resume()? } else { None };
    if resumed_from.is_none() {
        trainer.init_from_weights()?;
    }
    let seq = &cfg.sequence;
    // A finished run (resumed to redo its scoring) needs no training frames.
    let rows = if trainer.step() < cfg.train.steps {
        let train_scenarios = cache_folders(&model, &seq.train, "training", opts.progress)?;
        let wins = windows(&train_scenarios, seq.window);
        if wins.is_empty() {
            let folders = seq.train.iter().map(|p| p.display().to_string()).collect::<Vec<_>>();
            return Err(SequenceError::NoWindow {
                window: seq.window,
                folders: folders.join(", "),
            });
        }
        let objective = SequenceObjective {
            fusion: &model.fusion,
            scenarios: &train_scenarios,
            windows: wins,
            window: seq.window,
            delays: &seq.latency_frames,
            loss: &cfg.loss,
            memory_frames: model.config.streamlts.temp_fusion.frames,
        };
        trainer.train_until(&objective, cfg.train.steps, opts.progress)?
    } else {
        Vec::new()
    };
    let plot = opts.out.join("loss.png");
    plot_losses(&trainer.log_path(), &plot)?;
    let weights = opts.out.join("streamlts.safetensors");
    super::online::save(&store, &opts.config, &weights)?;

    let val = cache_folders(&model, &seq.val, "held-out", opts.progress)?;
    let gts: Vec<GtFrame> =
        val.iter().flat_map(|s| s.frames.iter().map(|f| f.gt.clone())).collect();
    // Each held-out latency, then the ego alone (what the cooperators add).
    let mut headline = None;
    let runs = seq.eval_latency_frames.iter().map(|&d| Some(d)).chain([None]);
    for delay in runs {
        let mut dets = Vec::new();
        for scn in &val {
            dets.extend(detect_scenario(&model, scn, delay)?);
        }
        let metrics = score_scenarios(&model, &gts, &dets);
        let (name, extra) = match delay {
            Some(d) => {
                let ms = (d as f64 * FRAME_SECONDS * 1e3).round() as u64;
                (format!("latency{ms}"), ("latency_ms", serde_json::json!(ms)))
            }
            None => ("ego_only".to_string(), ("cooperators", serde_json::json!(false))),
        };
        let extra = [extra, ("model", "streamlts".into())];
        let mut names = vec![name];
        if headline.is_none() {
            names.push(String::new());
        }
        for n in names {
            let suffix = if n.is_empty() { String::new() } else { format!("_{n}") };
            let dp = opts.out.join(format!("detections{suffix}.jsonl"));
            write_detections(&dp, &dets).map_err(io(&dp))?;
            let mp = opts.out.join(format!("metrics{suffix}.json"));
            metrics.write_json(&mp, &extra).map_err(io(&mp))?;
        }
        headline.get_or_insert(metrics);
    }
    let metrics = headline.expect("eval_latency_frames is not empty");
    Ok(TrainReport::of_run(
        resumed_from,
        &trainer,
        &rows,
        trainable.num_parameters(),
        metrics,
        plot,
    ))
}
