//! The StreamLTS front end (streamlts.md steps 2-4), in the paper's order:
//! `point_mlp` (points -> voxel features), `minkunet` (sparse 3-D encoder-decoder and the height
//! compressions to the local and global BEV maps), `dilation_conv` (growing the local map);
//! `block` is the shared `conv -> LeakyReLU -> norm` unit, `config` the sizes from YAML.

pub mod block;
pub mod config;
pub mod dilation_conv;
pub mod minkunet;
pub mod point_mlp;

#[cfg(test)]
mod tests;

pub use block::ConvBlock;
pub use config::Config;
pub use dilation_conv::DilationConv;
pub use minkunet::{MinkUnet, UnetOutput};
pub use point_mlp::PointMlp;

use crate::sparse::voxelize::Voxelized;
use crate::sparse::SparseTensor;
use candle_core::{Device, Result};
use candle_nn::VarBuilder;

/// Point MLP + MinkUnet + DilationConv.
#[derive(Debug, Clone)]
pub struct Backbone {
    point_mlp: PointMlp,
    unet: MinkUnet,
    dilation: DilationConv,
}

/// The BEV maps the heads read: `local` = P^l (stride 2, after DilationConv), `global` = P~g
/// (stride 8).
#[derive(Debug, Clone)]
pub struct BackboneOutput {
    pub local: SparseTensor,
    pub global: SparseTensor,
}

impl Backbone {
    pub fn new(vb: VarBuilder, cfg: &Config) -> Result<Self> {
        Ok(Self {
            point_mlp: PointMlp::new(vb.pp("point_mlp"), cfg)?,
            unet: MinkUnet::new(vb.pp("minkunet"), cfg)?,
            dilation: DilationConv::new(vb.pp("dilation_conv"), cfg)?,
        })
    }

    pub fn forward(
        &self,
        voxels: &Voxelized,
        device: &Device,
        train: bool,
    ) -> Result<BackboneOutput> {
        let x = self.point_mlp.forward(voxels, device, train)?;
        let u = self.unet.forward(&x, train)?;
        let local = self.dilation.forward(&u.local, train)?;
        Ok(BackboneOutput { local, global: u.global })
    }
}
