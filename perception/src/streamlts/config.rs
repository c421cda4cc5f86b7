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
    /// BEV range `[x_min, y_min, x_max, y_max]` (metres, model frame) the position embedding
    /// normalises by.
    pub range: [f64; 4],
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
        if self.range[2] <= self.range[0] || self.range[3] <= self.range[1] {
            return Err("range must be [x_min, y_min, x_max, y_max] with max above min".into());
        }
        Ok(())
    }
}
