//! Backbone sizes, read from the `backbone:` section of a model YAML (`perception/config/`).

use crate::sparse::voxelize::VoxelGrid;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Which front end encodes the voxels (`minkunet`, the default: StreamLTS's).
    #[serde(default)]
    pub kind: Kind,
    /// Range and voxel size (0.4 m in the paper; z range [-3, 1] m).
    pub grid: VoxelGrid,
    /// Output channels of the point MLP (the voxel features the encoder reads).
    pub point_channels: usize,
    /// `enc`: encoder channels at strides 1 and 2 (then 2 enc at 4, 4 enc at 8).
    pub enc_channels: usize,
    /// Submanifold blocks after each stride change (>= 1).
    pub blocks_per_stage: usize,
    /// Kernel of the stride-2 down-sampling convs and of their transposes (2 or 3).
    pub down_kernel: u8,
    /// Channels of the local BEV map P~l (stride 2) and of P^l after DilationConv.
    pub local_channels: usize,
    /// Channels of the global BEV map P~g (stride 8).
    pub global_channels: usize,
    /// Number of coordinate-dilating 3x3 convs (3 in the paper; 0 = the "no DilationConv" ablation).
    pub dilation_convs: usize,
    /// Negative slope of every LeakyReLU.
    pub leaky_slope: f64,
}

/// The front end between the point MLP and DilationConv. The paper's Table 1 compares StreamLTS
/// with other frameworks' front ends under the same TempFusion: these are ours of theirs, sparse.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// StreamLTS: the MinkUnet-like sparse 3-D encoder-decoder (`minkunet.rs`).
    #[default]
    Minkunet,
    /// Fcooper's PointPillars front end: one z level (`grid.voxel_size` z spans the height
    /// range), sparse 2-D convs at strides 1 to 8 (`pillars.rs`).
    Pillars,
    /// AttnFusion's VoxelNet front end: the sparse 3-D encoder without decoder or skips
    /// (`voxelnet.rs`).
    Voxelnet,
}

#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("cannot read model config {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("model config {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("model config {path}: backbone.{field}: {message}")]
    Invalid { path: PathBuf, field: &'static str, message: String },
}

impl Config {
    /// The `backbone:` section of the YAML file at `path` (other sections are other modules').
    pub fn from_yaml_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.into(), source })?;
        let parse = |message: String| ConfigError::Parse { path: path.into(), message };
        let doc: serde_norway::Value =
            serde_norway::from_str(&text).map_err(|e| parse(e.to_string()))?;
        let section =
            doc.get("backbone").ok_or_else(|| parse("missing the `backbone:` section".into()))?;
        let cfg: Config = serde_path_to_error::deserialize(section.clone())
            .map_err(|e| parse(format!("backbone.{}: {}", e.path(), e.inner())))?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let bad = |field, message: &str| {
            Err(ConfigError::Invalid { path: path.into(), field, message: message.into() })
        };
        if !matches!(self.down_kernel, 2 | 3) {
            return bad("down_kernel", "must be 2 or 3");
        }
        if self.blocks_per_stage == 0 {
            return bad("blocks_per_stage", "must be at least 1");
        }
        if [self.point_channels, self.enc_channels, self.local_channels, self.global_channels]
            .contains(&0)
        {
            return bad("channels", "every channel count must be positive");
        }
        let g = &self.grid;
        if g.voxel_size.iter().any(|v| *v <= 0.0) || (0..3).any(|a| g.range[a + 3] <= g.range[a]) {
            return bad("grid", "voxel sizes must be positive and each range max above its min");
        }
        if self.z_levels(8) > 255 {
            return bad("grid", "too many z levels");
        }
        if self.kind == Kind::Pillars && self.z_levels(1) != 1 {
            return bad(
                "grid",
                "kind: pillars needs one z level: voxel_size z at least the z range's height",
            );
        }
        Ok(())
    }

    /// Number of z levels at `stride` (the height-compression kernel size there).
    pub fn z_levels(&self, stride: u32) -> usize {
        let nz = self.grid.dims()[2].max(1) as usize;
        nz.div_ceil(stride as usize)
    }
}
