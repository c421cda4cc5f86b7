//! The trained single-frame detector as `tacood run` uses it: weights (safetensors) and their
//! config (`<same stem>.yaml`) loaded once, then every ego frame of a dataset detected.

use super::config::DetectorConfig;
use super::model::Detector;
use super::training::DetectorError;
use crate::eval::FrameDetections;
use crate::train::dataset::{Agents, EgoMotion, FrameDataset};
use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use std::path::{Path, PathBuf};

/// A detector with its trained weights.
pub struct TrainedDetector {
    pub detector: Detector,
    pub config: DetectorConfig,
    pub weights: PathBuf,
}

impl TrainedDetector {
    /// `weights` (`X.safetensors`) and the config `X.yaml` beside them. The parameters are
    /// plain tensors, not variables, so inference keeps no autograd graph.
    pub fn load(weights: &Path) -> Result<TrainedDetector, DetectorError> {
        Self::load_with_config(weights, &weights.with_extension("yaml"))
    }

    /// `weights` with the model config `config` (e.g. a training checkpoint's parameters and
    /// the run's config.yaml).
    pub fn load_with_config(
        weights: &Path,
        config_file: &Path,
    ) -> Result<TrainedDetector, DetectorError> {
        let config = DetectorConfig::from_yaml_file(config_file)?;
        let device = Device::Cpu;
        let bad = |what: String| {
            DetectorError::Train(crate::train::TrainError::BadCheckpoint {
                path: weights.to_path_buf(),
                what,
            })
        };
        let params =
            candle_core::safetensors::load(weights, &device).map_err(|e| bad(e.to_string()))?;
        let vb = VarBuilder::from_tensors(params, DType::F32, &device);
        let detector = Detector::new(&config, vb)
            .map_err(|e| bad(format!("does not fit {}: {e}", config_file.display())))?;
        Ok(TrainedDetector { detector, config, weights: weights.to_path_buf() })
    }

    /// The stage times of the median (by total) of `reps` detections of `points`, after one
    /// warm-up.
    pub fn time_detect(
        &self,
        points: &[[f32; 4]],
        reps: usize,
    ) -> Result<super::model::StageTimes, DetectorError> {
        let inference = &self.config.inference;
        self.detector.detect_timed(points, inference)?;
        let mut runs = (0..reps.max(1))
            .map(|_| Ok(self.detector.detect_timed(points, inference)?.1))
            .collect::<Result<Vec<_>, DetectorError>>()?;
        runs.sort_by(|a, b| a.total_ms().total_cmp(&b.total_ms()));
        Ok(runs[runs.len() / 2])
    }

    /// Detections of every frame of the scenario folder `dir` (the ego's points, ego-motion
    /// compensated into its sensor frame at `t_aligned`), numbered as the dataset numbers them.
    pub fn detect_dataset(&self, dir: &Path) -> Result<Vec<FrameDetections>, DetectorError> {
        let ds = FrameDataset::open(&[dir.to_path_buf()], EgoMotion::Compensate, Agents::Ego)?;
        (0..ds.len())
            .map(|i| {
                let sample = ds.load(i)?;
                let found = self.detector.detect(&sample.points, &self.config.inference)?;
                let frame = ds.origin(i).1;
                Ok(FrameDetections::new(
                    frame,
                    found.iter().map(|d| d.0).collect(),
                    found.iter().map(|d| d.1).collect(),
                ))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::synthetic::scene;
    use crate::train::ParamStore;

    /// Weights written as a checkpoint writes them load into a detector that keeps no graph and
    /// detects exactly what the trained one (eval mode) detects.
    #[test]
    fn loaded_weights_detect_what_the_trained_detector_detects() {
        let cfg_path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("config/first_detector_tiny.yaml");
        let cfg = DetectorConfig::from_yaml_file(&cfg_path).unwrap();
        let store = ParamStore::new(4);
        let trained = Detector::new(&cfg, store.var_builder(&Device::Cpu)).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let weights = dir.path().join("tiny.safetensors");
        candle_core::safetensors::save(&store.tensors(), &weights).unwrap();
        std::fs::copy(&cfg_path, weights.with_extension("yaml")).unwrap();
        let loaded = TrainedDetector::load(&weights).unwrap();
        let super::super::config::DataConfig::Synthetic { scenes, .. } = &cfg.data else {
            panic!("synthetic config")
        };
        let points = scene(scenes, 0).points;
        let a = trained.forward(&points, false).unwrap();
        let b = loaded.detector.forward(&points, false).unwrap();
        assert!(!b.head.cls.track_op(), "inference keeps an autograd graph");
        let diff = |x: &candle_core::Tensor, y: &candle_core::Tensor| -> f32 {
            (x - y).unwrap().abs().unwrap().max_all().unwrap().to_scalar().unwrap()
        };
        assert!(diff(&a.head.cls, &b.head.cls) <= 1e-5 && diff(&a.head.reg, &b.head.reg) <= 1e-5);
        assert!(a.head.cls.track_op());
        // A config that does not fit the weights is refused naming both files.
        let other = dir.path().join("other.safetensors");
        std::fs::copy(&weights, &other).unwrap();
        let text = std::fs::read_to_string(&cfg_path).unwrap().replace("hidden: 16", "hidden: 24");
        std::fs::write(other.with_extension("yaml"), text).unwrap();
        let e = TrainedDetector::load(&other).err().unwrap().to_string();
        assert!(e.contains("other.safetensors") && e.contains("other.yaml"), "{e}");
    }
}
