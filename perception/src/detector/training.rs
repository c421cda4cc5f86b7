//! Train the first detector from a config file into an output folder, resumably, then score it
//! on the held-out frames: what `tacood train` runs.

use super::config::{ConfigError, DetectorConfig};
use super::model::Detector;
use super::objective::{detect_held_out, score, DetectorObjective, Frames};
use crate::eval::{write_detections, EvalRange, Metrics};
use crate::train::dataset::DatasetError;
use crate::train::log::plot_losses;
use crate::train::memory::peak_rss_bytes;
use crate::train::{ParamStore, TrainError, Trainer};
use candle_core::Device;
use sim::export::atomic_write;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct TrainOptions {
    pub config: PathBuf,
    pub out: PathBuf,
    /// Overrides `train.steps` (the run length the schedule spans).
    pub steps: Option<u64>,
    /// Continue from the latest checkpoint under `out`.
    pub resume: bool,
    pub progress: bool,
}

#[derive(Debug)]
pub struct TrainReport {
    pub resumed_from: Option<u64>,
    pub steps_done: u64,
    /// Total loss of the first and the last step run by this call (None when none ran).
    pub first_loss: Option<f32>,
    pub last_loss: Option<f32>,
    /// Mean wall time of this call's steps.
    pub seconds_per_step: Option<f64>,
    pub peak_rss_bytes: Option<u64>,
    pub num_parameters: usize,
    pub metrics: Metrics,
    pub log: PathBuf,
    pub plot: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum DetectorError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error(transparent)]
    Data(#[from] DatasetError),
    #[error("i/o on {path}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0} already holds checkpoints of a run: pass --resume to continue it, or choose another output folder")]
    OutputInUse(PathBuf),
}

impl From<candle_core::Error> for DetectorError {
    fn from(e: candle_core::Error) -> Self {
        DetectorError::Train(TrainError::Candle(e))
    }
}

/// Create the run folder `out` and keep a copy of the run's `config` in it (`config.yaml`);
/// an error names the path it failed on.
pub fn prepare_run_folder(config: &Path, out: &Path) -> Result<(), (PathBuf, std::io::Error)> {
    std::fs::create_dir_all(out).map_err(|e| (out.to_path_buf(), e))?;
    let text = std::fs::read(config).map_err(|e| (config.to_path_buf(), e))?;
    let copy = out.join("config.yaml");
    atomic_write(&copy, &text).map_err(|e| (copy, e))
}

impl TrainReport {
    /// The report of a run whose call logged `rows` (none when it resumed a finished run).
    pub fn of_run(
        resumed_from: Option<u64>,
        trainer: &Trainer,
        rows: &[crate::train::log::LogRow],
        num_parameters: usize,
        metrics: Metrics,
        plot: PathBuf,
    ) -> TrainReport {
        TrainReport {
            resumed_from,
            steps_done: trainer.step(),
            first_loss: rows.first().map(|r| r.total),
            last_loss: rows.last().map(|r| r.total),
            seconds_per_step: (!rows.is_empty())
                .then(|| rows.iter().map(|r| r.seconds).sum::<f64>() / rows.len() as f64),
            peak_rss_bytes: peak_rss_bytes(),
            num_parameters,
            metrics,
            log: trainer.log_path(),
            plot,
        }
    }
}

pub fn train(opts: &TrainOptions) -> Result<TrainReport, DetectorError> {
    let mut cfg = DetectorConfig::from_yaml_file(&opts.config)?;
    if let Some(n) = opts.steps {
        cfg.train.steps = n;
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| DetectorError::Io { path, source }
    };
    prepare_run_folder(&opts.config, &opts.out)
        .map_err(|(path, source)| DetectorError::Io { path, source })?;

    let device = Device::Cpu;
    let store = ParamStore::new(cfg.train.seed);
    let detector = Detector::new(&cfg, store.var_builder(&device))?;
    let mut trainer = Trainer::new(cfg.train.clone(), store.clone(), &opts.out, &device).map_err(
        |e| match e {
            TrainError::Config(message) => {
                DetectorError::Config(ConfigError::Section { path: opts.config.clone(), message })
            }
            e => e.into(),
        },
    )?;
    if !opts.resume && crate::train::checkpoint::latest(&trainer.checkpoint_dir())?.is_some() {
        return Err(DetectorError::OutputInUse(opts.out.clone()));
    }
    let resumed_from = if opts.resume { trainer.resume()? } else { None };
    if resumed_from.is_none() {
        trainer.init_from_weights()?;
    }
    let frames = Frames::open(&cfg.data)?;
    let objective = DetectorObjective {
        detector: &detector,
        frames: &frames,
        loss: &cfg.loss,
        augment: cfg.data.augment(),
    };
    let rows = trainer.train_until(&objective, cfg.train.steps, opts.progress)?;

    let plot = opts.out.join("loss.png");
    plot_losses(&trainer.log_path(), &plot)?;
    let nms = cfg.inference.nms();
    let (gts, dets) = detect_held_out(&detector, &frames, &cfg.inference)?;
    // One detections file per held-out folder, in its own frame numbers: `detections.jsonl`
    // for one folder (or synthetic scenes), `detections/<k>_<scenario>.jsonl` for several.
    let folders = frames.val_folders();
    if folders.len() <= 1 {
        let dets_path = opts.out.join("detections.jsonl");
        write_detections(&dets_path, &dets).map_err(io(&dets_path))?;
    } else {
        let dir = opts.out.join("detections");
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        for (k, folder) in folders.iter().enumerate() {
            let name = folder.file_name().map_or("scenario".into(), |n| n.to_string_lossy());
            let path = dir.join(format!("{k}_{name}.jsonl"));
            let mine: Vec<_> = (0..dets.len())
                .filter(|&i| frames.val_origin(i).0 == k)
                .map(|i| dets[i].clone())
                .collect();
            write_detections(&path, &mine).map_err(io(&path))?;
        }
    }
    let g = cfg.backbone.grid.range.map(f64::from);
    let metrics =
        score(&gts, &dets, &nms, EvalRange { min: [g[0], g[1], g[2]], max: [g[3], g[4], g[5]] });
    let metrics_path = opts.out.join("metrics.json");
    metrics.write_json(&metrics_path, &[]).map_err(io(&metrics_path))?;

    Ok(TrainReport::of_run(resumed_from, &trainer, &rows, store.num_parameters(), metrics, plot))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config/first_detector_tiny.yaml")
    }

    fn again_opts(out: &Path) -> TrainOptions {
        TrainOptions { config: tiny(), out: out.into(), steps: None, resume: true, progress: false }
    }

    #[test]
    fn tiny_run_lowers_the_loss_and_writes_its_outputs() {
        let out = tempfile::tempdir().unwrap();
        let opts = TrainOptions {
            config: tiny(),
            out: out.path().into(),
            steps: None,
            resume: false,
            progress: false,
        };
        let r = train(&opts).unwrap();
        assert_eq!(r.steps_done, 12);
        let (_, rows) = crate::train::log::TrainLog::read(&r.log).unwrap();
        let mean = |s: &[Vec<f64>]| s.iter().map(|r| r[1]).sum::<f64>() / s.len() as f64;
        // 4 scenes, no augmentation: the last epoch's mean loss is below the first's.
        assert!(mean(&rows[8..12]) < mean(&rows[0..4]), "{rows:?}");
        for f in [
            "loss.png",
            "metrics.json",
            "detections.jsonl",
            "config.yaml",
            "checkpoints/step-000012/state.json",
        ] {
            assert!(out.path().join(f).exists(), "{f} missing");
        }
        // Resuming a finished run trains nothing more and keeps the log.
        let again = train(&TrainOptions { resume: true, ..opts.clone() }).unwrap();
        assert_eq!((again.resumed_from, again.steps_done, again.first_loss), (Some(12), 12, None));
        assert_eq!(crate::train::log::TrainLog::read(&r.log).unwrap().1.len(), 12);
        // Starting afresh over a run's checkpoints is refused.
        assert!(matches!(
            train(&TrainOptions { resume: false, ..again_opts(out.path()) }),
            Err(DetectorError::OutputInUse(_))
        ));
    }
}

#[cfg(test)]
mod resume_tests {
    use super::*;
    use crate::detector::objective::{DetectorObjective, Frames};

    /// Parameters and batch-norm statistics after training the tiny detector to step 10,
    /// optionally stopping at `stop` and resuming from that checkpoint in a fresh trainer.
    fn train_tiny(out: &Path, stop: Option<u64>) -> Vec<(String, Vec<f32>)> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/first_detector_tiny.yaml");
        let mut cfg = DetectorConfig::from_yaml_file(&path).unwrap();
        cfg.train.steps = 10;
        cfg.train.checkpoint_every = 3;
        // Augmentation on, so the per-step random streams must be restored too.
        if let super::super::config::DataConfig::Synthetic { augment, .. } = &mut cfg.data {
            *augment = true;
        }
        let frames = Frames::open(&cfg.data).unwrap();
        let run = |resume: bool, until: u64| {
            let store = ParamStore::new(cfg.train.seed);
            let det = Detector::new(&cfg, store.var_builder(&Device::Cpu)).unwrap();
            let mut t = Trainer::new(cfg.train.clone(), store.clone(), out, &Device::Cpu).unwrap();
            if resume {
                assert_eq!(t.resume().unwrap(), Some(6));
            }
            let obj = DetectorObjective {
                detector: &det,
                frames: &frames,
                loss: &cfg.loss,
                augment: true,
            };
            t.train_until(&obj, until, false).unwrap();
            store
        };
        let store = match stop {
            None => run(false, 10),
            Some(k) => {
                run(false, k);
                // Interrupted after step k: only the periodic checkpoints (3, 6) survive.
                std::fs::remove_dir_all(out.join(format!("checkpoints/step-{k:06}"))).unwrap();
                run(true, 10)
            }
        };
        store
            .vars()
            .into_iter()
            .map(|(n, v)| (n, v.as_tensor().flatten_all().unwrap().to_vec1().unwrap()))
            .collect()
    }

    #[test]
    fn interrupted_and_resumed_training_matches_an_uninterrupted_run() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let full = train_tiny(a.path(), None);
        let resumed = train_tiny(b.path(), Some(8));
        assert_eq!(full.len(), resumed.len());
        for ((name, x), (_, y)) in full.iter().zip(&resumed) {
            let d = x.iter().zip(y).map(|(p, q)| (p - q).abs()).fold(0f32, f32::max);
            assert!(d <= 1e-6, "{name} differs by {d}");
        }
    }

    /// `train.trainable` trains the named parameters alone: everything else (running statistics
    /// included) stays bit for bit, so the frozen P^l computes what it computed before.
    #[test]
    fn a_trainable_subset_trains_alone_and_keeps_the_rest_bit_for_bit() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/first_detector_tiny.yaml");
        let mut cfg = DetectorConfig::from_yaml_file(&path).unwrap();
        cfg.global_head = Some(cfg.head.clone());
        cfg.train.steps = 4;
        cfg.train.trainable = vec!["global_head.".into(), "backbone.minkunet.to_global.".into()];
        let frames = Frames::open(&cfg.data).unwrap();
        let values = |store: &ParamStore| -> Vec<(String, Vec<f32>)> {
            store
                .vars()
                .into_iter()
                .map(|(n, v)| (n, v.as_tensor().flatten_all().unwrap().to_vec1().unwrap()))
                .collect()
        };
        let store = ParamStore::new(cfg.train.seed);
        let det = Detector::new(&cfg, store.var_builder(&Device::Cpu)).unwrap();
        let before = values(&store);
        let s = frames.val_frame(0).unwrap();
        let local_before = det.forward(&s.0, false).unwrap().head.cls.to_vec1::<f32>().unwrap();
        let out = tempfile::tempdir().unwrap();
        let mut t =
            Trainer::new(cfg.train.clone(), store.clone(), out.path(), &Device::Cpu).unwrap();
        let obj =
            DetectorObjective { detector: &det, frames: &frames, loss: &cfg.loss, augment: false };
        t.train_until(&obj, 4, false).unwrap();
        let after = values(&store);
        let mut moved = Vec::new();
        for ((name, x), (_, y)) in before.iter().zip(&after) {
            let trains = cfg.train.trainable.iter().any(|p| name.starts_with(p.as_str()));
            if x != y {
                assert!(trains, "{name} is frozen but changed");
                moved.push(name.clone());
            }
        }
        assert!(moved.iter().any(|n| n.starts_with("global_head.")), "{moved:?}");
        assert!(moved.iter().any(|n| n.contains("to_global.conv")), "{moved:?}");
        let local_after = det.forward(&s.0, false).unwrap().head.cls.to_vec1::<f32>().unwrap();
        assert_eq!(local_before, local_after, "the frozen local head's scores moved");
        // A prefix that names nothing is a config error that says which.
        let mut bad = cfg.train.clone();
        bad.trainable = vec!["global_haed.".into()];
        let e = Trainer::new(bad, store.clone(), out.path(), &Device::Cpu).err().unwrap();
        assert!(e.to_string().contains("global_haed."), "{e}");
    }
}
