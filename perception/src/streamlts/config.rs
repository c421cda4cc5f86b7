//! The sizes and ablation switches of StreamLTS's temporal and spatial parts (the `streamlts:`
//! section of `perception/config/streamlts_*.yaml`).

use super::memory::AgeMode;
use crate::heads::center_head::CenterHeadConfig;
use serde::{Deserialize, Serialize};

/// TempFusion sizes (streamlts.md "Sizes").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TempFusionConfig {
    pub d_model: usize,
    pub heads: usize,
    /// Hidden width of the decoder's feed-forward block.
    pub ffn: usize,
    /// Current queries per frame (top-K_roi of the RoI head).
    pub k_roi: usize,
    /// Global tokens per frame (top-K_g cells of P^g).
    pub k_g: usize,
    /// Queries pushed into the memory per frame.
    pub k_q: usize,
    /// Memory frames T.
    pub frames: usize,
    /// Frequencies of the NeRF-style motion encoding.
    #[serde(default = "default_freqs")]
    pub motion_freqs: usize,
    /// Shortest period of the sine position embedding, metres (its longest is 10000 times).
    pub position_period: f64,
    /// The query detection heads (LQDet and GQDet share the RoI head's structure).
    pub qdet: CenterHeadConfig,
}

fn default_freqs() -> usize {
    4
}

/// The paper's Table 2 ablations, each a real switch of the code path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ablations {
    /// Point-wise (default) or frame-wise ages ("no point time").
    pub time: AgeMode,
    /// Current queries get their own tau (ours) instead of the frame time (the reference
    /// code's constant); only meaningful with point-wise time.
    pub current_query_time: bool,
    /// false: LQDet reads the RoI features directly (no memory, no decoder).
    pub temp_fusion: bool,
    /// false: the decoder skips the cross-attention to the global tokens.
    pub global_attention: bool,
    /// false: queries sit at their cell centres instead of the RoI head's predicted centres.
    pub roi_regression: bool,
    /// false: the backbone runs without its DilationConv blocks.
    pub dilation_conv: bool,
    /// false: TempFusion without its relative-motion attention (`motion_match`; ours, not the
    /// paper's).
    pub relative_motion: bool,
}

impl Default for Ablations {
    fn default() -> Self {
        Ablations {
            time: AgeMode::PointWise,
            current_query_time: true,
            temp_fusion: true,
            global_attention: true,
            roi_regression: true,
            dilation_conv: true,
            relative_motion: true,
        }
    }
}

impl TempFusionConfig {
    pub fn validate(&self) -> Result<(), String> {
        if self.heads == 0 || !self.d_model.is_multiple_of(self.heads) {
            return Err(format!(
                "d_model {} is not divisible by {} heads",
                self.d_model, self.heads
            ));
        }
        if !self.d_model.is_multiple_of(4) {
            return Err("d_model must be a multiple of 4 (sine embeddings)".into());
        }
        if [self.k_roi, self.k_q, self.frames, self.ffn].contains(&0) {
            return Err("k_roi, k_q, frames and ffn must be positive".into());
        }
        if self.position_period.is_nan() || self.position_period <= 0.0 {
            return Err("position_period must be positive".into());
        }
        Ok(())
    }
}

/// The `streamlts:` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreamSection {
    pub temp_fusion: TempFusionConfig,
    #[serde(default)]
    pub ablations: Ablations,
    /// Memory embeddings pushed without their graph (streamlts.md "Training": the default).
    #[serde(default = "yes")]
    pub detach_memory: bool,
    /// Side of the SpatialFusion union's cells, metres (the P^l stride: 2 voxels).
    #[serde(default = "default_cell")]
    pub union_cell: f64,
    /// Which agents SpatialFusion's attention reads at a location (`masked`, the default).
    #[serde(default)]
    pub spatial_keys: SpatialKeys,
    /// How SpatialFusion combines the agents at a location (`attention`, StreamLTS's; `maxout`
    /// is Fcooper's, the Table 1 baseline).
    #[serde(default)]
    pub spatial_fusion: SpatialFusionKind,
    /// What LQDet's and GQDet's yaw codes are relative to (`absolute`, the default).
    #[serde(default)]
    pub yaw_reference: YawReference,
    /// Whether TempFusion adds an embedding of each query's heading (`[cos, sin]` of its RoI
    /// box's yaw; a memory row's pushed box's, re-projected) to its content (ours; the codes
    /// stay as `yaw_reference` says). Its layer starts at zero, so weights trained without it
    /// give the same outputs until it trains (`false`, the default).
    #[serde(default)]
    pub heading_embedding: bool,
    /// A fused box whose own predicted speed is below this (m/s) keeps the position of the
    /// query its location is anchored at (the ego's RoI or memory query there, else the
    /// cooperator's) instead of GQDet's regressed centre; 0 (the default) turns it off. Ours:
    /// on held-out frames the regressed centre of standing cars lies 0.32 to 0.37 m from the
    /// truth where the anchoring query lies 0.20 to 0.24 m from it (results/streamlts/README.md,
    /// session 14). Applies wherever fused detections are made (the loop, `tacood detect`,
    /// training's held-out score); the memory is not changed.
    #[serde(default)]
    pub standing_speed: f64,
}

/// The heading LQDet and GQDet regress from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum YawReference {
    /// The box's yaw in the model frame (streamlts.md: QDet codes as the RoI head's): the
    /// fused feature must carry the heading, and the sine position embedding lets the heads
    /// learn a heading per place instead.
    #[default]
    Absolute,
    /// The yaw relative to each query's reference heading: a current query's RoI box, a memory
    /// query's box when it was pushed (re-projected), a fused location's row's (ours). Untrained
    /// codes keep the RoI head's heading.
    Query,
}

/// SpatialFusion's per-location combination of the agents' features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SpatialFusionKind {
    /// The ego's feature attends to the agents' there (streamlts.md step 7).
    #[default]
    Attention,
    /// Fcooper's max-out: the element-wise maximum over the agents present there, with no
    /// parameters and no preference for the ego (`spatial_keys` does not apply).
    Maxout,
}

/// The keys of SpatialFusion's per-location attention.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SpatialKeys {
    /// Only the agents with a query at the location (ours): where the ego has none, its zero
    /// query weighs the cooperators that see the object equally, and a single cooperator's
    /// feature passes whole.
    #[default]
    Masked,
    /// Every agent, absent ones as zero rows (streamlts.md step 7 as written): where only one of
    /// N agents sees an object its feature arrives divided by N.
    ZeroPadded,
}

fn yes() -> bool {
    true
}
fn default_cell() -> f64 {
    0.8
}

/// A StreamLTS model file: the single-frame detector's `backbone:` and `head:` (the RoI head,
/// same names, so its weights load), the `streamlts:` section and `inference:`.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamLtsConfig {
    pub backbone: crate::backbone::Config,
    pub head: CenterHeadConfig,
    /// The single-frame detector's head on P~g, when it has one: the global tokens are then
    /// its top-K_g cells by score (else by feature norm).
    pub global_head: Option<CenterHeadConfig>,
    pub streamlts: StreamSection,
    pub inference: crate::detector::config::InferenceConfig,
}

#[derive(Deserialize)]
struct Sections {
    #[serde(rename = "backbone")]
    _backbone: serde_norway::Value,
    head: CenterHeadConfig,
    #[serde(default)]
    global_head: Option<CenterHeadConfig>,
    streamlts: StreamSection,
    #[serde(default)]
    inference: crate::detector::config::InferenceConfig,
}

#[derive(Debug, thiserror::Error)]
pub enum StreamLtsConfigError {
    #[error(transparent)]
    Backbone(#[from] crate::backbone::config::ConfigError),
    #[error("StreamLTS config {path}: {message}")]
    Section { path: std::path::PathBuf, message: String },
}

impl StreamLtsConfig {
    /// Unknown sections (`train:`, `data:`, ... of other tools) are ignored; the ones read are
    /// checked field by field.
    pub fn from_yaml_file(path: &std::path::Path) -> Result<Self, StreamLtsConfigError> {
        let mut backbone = crate::backbone::Config::from_yaml_file(path)?;
        let err = |message: String| StreamLtsConfigError::Section { path: path.into(), message };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let doc: serde_norway::Value =
            serde_norway::from_str(&text).map_err(|e| err(e.to_string()))?;
        let pick = |k: &str| doc.get(k).cloned().unwrap_or(serde_norway::Value::Null);
        let mut map = serde_norway::Mapping::new();
        for k in ["backbone", "head", "global_head", "streamlts", "inference"] {
            if doc.get(k).is_some() {
                map.insert(k.into(), pick(k));
            }
        }
        let s: Sections = serde_path_to_error::deserialize(serde_norway::Value::Mapping(map))
            .map_err(|e| err(format!("{}: {}", e.path(), e.inner())))?;
        s.streamlts
            .temp_fusion
            .validate()
            .map_err(|m| err(format!("streamlts.temp_fusion: {m}")))?;
        let v = s.streamlts.standing_speed;
        if !v.is_finite() || v < 0.0 {
            return Err(err(format!(
                "streamlts.standing_speed: expected a speed >= 0 m/s (0: off), got {v}"
            )));
        }
        s.inference.validate().map_err(err)?;
        if !s.streamlts.ablations.dilation_conv {
            backbone.dilation_convs = 0;
        }
        Ok(StreamLtsConfig {
            backbone,
            head: s.head,
            global_head: s.global_head,
            streamlts: s.streamlts,
            inference: s.inference,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_negative_standing_speed_is_refused_naming_the_field() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let text = std::fs::read_to_string(dir.join("streamlts_cpu.yaml")).unwrap();
        assert!(text.contains("\n  union_cell: 0.8\n"));
        let tmp = tempfile::tempdir().unwrap();
        let bad = tmp.path().join("bad.yaml");
        std::fs::write(
            &bad,
            text.replace("\n  union_cell: 0.8\n", "\n  union_cell: 0.8\n  standing_speed: -1.0\n"),
        )
        .unwrap();
        let e = StreamLtsConfig::from_yaml_file(&bad).unwrap_err().to_string();
        assert!(e.contains("bad.yaml") && e.contains("streamlts.standing_speed"), "{e}");
        std::fs::write(
            &bad,
            text.replace("\n  union_cell: 0.8\n", "\n  union_cell: 0.8\n  standing_speed: 2.0\n"),
        )
        .unwrap();
        assert_eq!(StreamLtsConfig::from_yaml_file(&bad).unwrap().streamlts.standing_speed, 2.0);
    }

    #[test]
    fn a_merge_iou_below_the_nms_threshold_is_refused_naming_the_field() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let text = std::fs::read_to_string(dir.join("streamlts_cpu.yaml")).unwrap();
        let at = "\n  max_boxes: 500\n";
        assert!(text.contains(at));
        let tmp = tempfile::tempdir().unwrap();
        let bad = tmp.path().join("bad.yaml");
        for (merge, ok) in [("0.05", false), ("1.5", false), ("0.1", true), ("0.5", true)] {
            let with = format!("{at}  merge_iou: {merge}\n");
            std::fs::write(&bad, text.replace(at, &with)).unwrap();
            match StreamLtsConfig::from_yaml_file(&bad) {
                Ok(c) => {
                    assert!(ok, "merge_iou {merge} accepted");
                    assert_eq!(c.inference.merge_iou, Some(merge.parse().unwrap()));
                }
                Err(e) => {
                    let e = e.to_string();
                    assert!(!ok, "merge_iou {merge} refused: {e}");
                    assert!(e.contains("bad.yaml") && e.contains("inference.merge_iou"), "{e}");
                }
            }
        }
    }

    #[test]
    fn shipped_configs_read_and_switch_dilation_off() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let cpu = StreamLtsConfig::from_yaml_file(&dir.join("streamlts_cpu.yaml")).unwrap();
        let paper = StreamLtsConfig::from_yaml_file(&dir.join("streamlts_paper.yaml")).unwrap();
        assert_eq!(paper.streamlts.temp_fusion.d_model, 256);
        assert_eq!(
            (paper.streamlts.temp_fusion.k_roi, paper.streamlts.temp_fusion.k_q),
            (1024, 256)
        );
        assert!(cpu.streamlts.temp_fusion.d_model < 256 && cpu.backbone.dilation_convs == 3);
        let text = std::fs::read_to_string(dir.join("streamlts_cpu.yaml"))
            .unwrap()
            .replace("dilation_conv: true", "dilation_conv: false");
        let t = tempfile::tempdir().unwrap();
        std::fs::write(t.path().join("x.yaml"), text).unwrap();
        let off = StreamLtsConfig::from_yaml_file(&t.path().join("x.yaml")).unwrap();
        assert_eq!(off.backbone.dilation_convs, 0);
        let bad = std::fs::read_to_string(dir.join("streamlts_cpu.yaml"))
            .unwrap()
            .replace("heads: 4", "heads: 5");
        std::fs::write(t.path().join("bad.yaml"), bad).unwrap();
        let e =
            StreamLtsConfig::from_yaml_file(&t.path().join("bad.yaml")).unwrap_err().to_string();
        assert!(e.contains("heads"), "{e}");
    }
}
