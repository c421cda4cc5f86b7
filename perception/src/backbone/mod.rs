//! The StreamLTS front end (streamlts.md steps 2-4), in the paper's order:
//! `point_mlp` (points -> voxel features), `minkunet` (sparse 3-D encoder-decoder and the height
//! compressions to the local and global BEV maps), `dilation_conv` (growing the local map);
//! `block` is the shared `conv -> LeakyReLU -> norm` unit, `config` the sizes from YAML.
//! `pillars` and `voxelnet` are the Table 1 baselines' encoders in the MinkUnet's place
//! (`backbone.kind`), both ending in the 2-D multi-scale BEV network of `bev_rpn`.

pub mod bev_rpn;
pub mod block;
pub mod config;
pub mod dilation_conv;
pub mod minkunet;
pub mod pillars;
pub mod point_mlp;
pub mod voxelnet;

#[cfg(test)]
mod tests;

pub use block::ConvBlock;
pub use config::{Config, Kind};
pub use dilation_conv::DilationConv;
pub use minkunet::{MinkUnet, UnetOutput};
pub use pillars::Pillars;
pub use point_mlp::PointMlp;
pub use voxelnet::VoxelNet;

use crate::sparse::voxelize::Voxelized;
use crate::sparse::SparseTensor;
use candle_core::{Device, Result};
use candle_nn::VarBuilder;

/// Point MLP + encoder (the MinkUnet unless `backbone.kind` names a baseline's) + DilationConv.
#[derive(Debug, Clone)]
pub struct Backbone {
    point_mlp: PointMlp,
    encoder: Encoder,
    dilation: DilationConv,
}

/// The encoders `backbone.kind` chooses from; parameters under `minkunet.`, `pillars.` or
/// `voxelnet.`.
#[derive(Debug, Clone)]
enum Encoder {
    MinkUnet(Box<MinkUnet>),
    Pillars(Box<Pillars>),
    VoxelNet(Box<VoxelNet>),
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
            encoder: match cfg.kind {
                Kind::Minkunet => {
                    Encoder::MinkUnet(Box::new(MinkUnet::new(vb.pp("minkunet"), cfg)?))
                }
                Kind::Pillars => Encoder::Pillars(Box::new(Pillars::new(vb.pp("pillars"), cfg)?)),
                Kind::Voxelnet => {
                    Encoder::VoxelNet(Box::new(VoxelNet::new(vb.pp("voxelnet"), cfg)?))
                }
            },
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
        let (local, global) = match &self.encoder {
            Encoder::MinkUnet(e) => {
                let u = e.forward(&x, train)?;
                (u.local, u.global)
            }
            Encoder::Pillars(e) => e.forward(&x, train)?,
            Encoder::VoxelNet(e) => e.forward(&x, train)?,
        };
        let local = self.dilation.forward(&local, train)?;
        Ok(BackboneOutput { local, global })
    }
}
