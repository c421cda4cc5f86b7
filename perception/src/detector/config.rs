//! The first detector's YAML: the engine's `backbone:` section plus `head`, `loss`, `train`,
//! `data` and `inference` (see `perception/config/first_detector.yaml`).

use crate::backbone;
use crate::boxes::{postprocess, NmsConfig};
use crate::heads::center_head::{CenterHeadConfig, CenterLossConfig};
use crate::train::synthetic::SyntheticConfig;
use crate::train::TrainConfig;
use serde::{Deserialize, Serialize};
use sim::geometry::Box3;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq)]
pub struct DetectorConfig {
    pub backbone: backbone::Config,
    pub head: CenterHeadConfig,
    /// A second head on the global map P~g (stride 8), trained against the same boxes: the
    /// paper's RoI head on P^g. It trains the `to_global` conv and gives StreamLTS a score that
    /// trains to rank its global tokens by (none: P~g untrained, tokens ranked by feature norm).
    pub global_head: Option<CenterHeadConfig>,
    pub loss: CenterLossConfig,
    pub train: TrainConfig,
    pub data: DataConfig,
    pub inference: InferenceConfig,
}

/// Where training and held-out frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "source")]
pub enum DataConfig {
    /// Seeded synthetic scenes (`train::synthetic`), with or without augmentation.
    Synthetic {
        scenes: SyntheticConfig,
        #[serde(default = "yes")]
        augment: bool,
    },
    /// Frames of generated datasets (`tacood generate`): scenario folders holding frames.jsonl,
    /// relative to the working directory. Trained on the ego's observed boxes, scored on the
    /// aligned ones.
    Generated {
        train: Vec<PathBuf>,
        val: Vec<PathBuf>,
        #[serde(default = "yes")]
        augment: bool,
        /// `compensate` (default, streamlts.md step 1) or `none` (points as fired, labels in the
        /// sensor frame at their observation times: the ablation).
        #[serde(default)]
        ego_motion: EgoMotion,
        /// Whose revolutions train: `all` (default: every CAV's and RSU's, each in its own
        /// sensor frame) or `ego`. The held-out frames are always the ego's.
        #[serde(default = "all_agents")]
        train_agents: Agents,
    },
}

pub use crate::train::dataset::{Agents, EgoMotion};

fn all_agents() -> Agents {
    Agents::All
}

impl DataConfig {
    pub fn augment(&self) -> bool {
        match self {
            DataConfig::Synthetic { augment, .. } | DataConfig::Generated { augment, .. } => {
                *augment
            }
        }
    }
}

fn yes() -> bool {
    true
}

/// Post-processing at inference (conventions.md: score > 0.5, NMS IoU 0.1, at most 500).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InferenceConfig {
    pub score_threshold: f64,
    pub iou_threshold: f64,
    pub max_boxes: usize,
    /// Weighted box merging (ours; absent: plain NMS): each kept box becomes the score-weighted
    /// mean centre and size of the confident boxes overlapping it with BEV IoU >= this
    /// ([`crate::boxes::merge_kept`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub merge_iou: Option<f64>,
}

impl Default for InferenceConfig {
    fn default() -> Self {
        let n = NmsConfig::default();
        InferenceConfig {
            score_threshold: n.score_threshold,
            iou_threshold: n.iou_threshold,
            max_boxes: n.max_boxes,
            merge_iou: None,
        }
    }
}

impl InferenceConfig {
    /// `inference.merge_iou` must lie in [iou_threshold, 1] (a box overlapping a kept one by
    /// less than the NMS threshold is a detection of its own).
    pub fn validate(&self) -> Result<(), String> {
        match self.merge_iou {
            Some(m) if !(m >= self.iou_threshold && m <= 1.0) => Err(format!(
                "inference.merge_iou: expected an IoU in [inference.iou_threshold = {}, 1], got {m}",
                self.iou_threshold
            )),
            _ => Ok(()),
        }
    }

    /// Post-processing of decoded boxes: [`postprocess`] (score filter, NMS, cap), then
    /// [`crate::boxes::merge_kept`] where `merge_iou` is set. Kept boxes in descending score.
    pub fn apply(&self, boxes: &[Box3], scores: &[f32]) -> Vec<(Box3, f64)> {
        let nms = self.nms();
        let kept = postprocess(boxes, scores, &nms);
        let merged = match self.merge_iou {
            Some(m) => crate::boxes::merge_kept(boxes, scores, &kept, nms.score_threshold, m),
            None => kept.iter().map(|&k| boxes[k]).collect(),
        };
        merged.into_iter().zip(&kept).map(|(b, &k)| (b, scores[k] as f64)).collect()
    }

    pub fn nms(&self) -> NmsConfig {
        NmsConfig {
            score_threshold: self.score_threshold,
            iou_threshold: self.iou_threshold,
            max_boxes: self.max_boxes,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error(transparent)]
    Backbone(#[from] backbone::config::ConfigError),
    #[error("model config {path}: {message}")]
    Section { path: PathBuf, message: String },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Sections {
    #[serde(rename = "backbone")]
    _backbone: serde_norway::Value,
    head: CenterHeadConfig,
    #[serde(default)]
    global_head: Option<CenterHeadConfig>,
    #[serde(default)]
    loss: CenterLossConfig,
    train: TrainConfig,
    data: DataConfig,
    #[serde(default)]
    inference: InferenceConfig,
}

impl DetectorConfig {
    pub fn from_yaml_file(path: &Path) -> Result<Self, ConfigError> {
        let backbone = backbone::Config::from_yaml_file(path)?;
        let err = |message: String| ConfigError::Section { path: path.to_path_buf(), message };
        // The backbone reader has already read the file once; reading it again cannot fail differently.
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let de = serde_norway::Deserializer::from_str(&text);
        let s: Sections = serde_path_to_error::deserialize(de).map_err(|e| {
            let (path, inner) = (e.path().to_string(), e.inner().to_string());
            err(if inner.starts_with(&path) { inner } else { format!("{path}: {inner}") })
        })?;
        let cfg = DetectorConfig {
            backbone,
            head: s.head,
            global_head: s.global_head,
            loss: s.loss,
            train: s.train,
            data: s.data,
            inference: s.inference,
        };
        cfg.validate().map_err(err)?;
        Ok(cfg)
    }

    fn validate(&self) -> Result<(), String> {
        let t = &self.train;
        if t.batch_size == 0 || t.checkpoint_every == 0 || t.steps == 0 {
            return Err(
                "train.batch_size, train.steps and train.checkpoint_every must be positive".into(),
            );
        }
        let lr = t.schedule.peak_lr;
        if lr.is_nan() || lr <= 0.0 {
            return Err("train.schedule.peak_lr must be positive".into());
        }
        self.loss.group_weights.validate()?;
        self.inference.validate()?;
        for (name, h) in [("head", Some(&self.head)), ("global_head", self.global_head.as_ref())] {
            let Some(h) = h else { continue };
            if h.hidden == 0 || h.prior.is_nan() || h.prior <= 0.0 || h.prior >= 1.0 {
                return Err(format!("{name}.hidden must be positive and {name}.prior in (0, 1)"));
            }
        }
        match &self.data {
            DataConfig::Synthetic { scenes, .. }
                if scenes.train_scenes == 0 || scenes.boxes[0] > scenes.boxes[1] =>
            {
                Err("data.scenes: train_scenes must be positive and boxes [min, max] ordered"
                    .into())
            }
            DataConfig::Generated { train, .. } if train.is_empty() => {
                Err("data.train: list at least one scenario folder".into())
            }
            _ => Ok(()),
        }
    }
}
