//! Fcooper's front end (the paper's Table 1 baseline), sparse: pillars, i.e. the voxel grid with
//! one z level, whose point-MLP features a 1x1 conv lifts onto the BEV grid, a block at stride 1
//! (enc channels), a down-sampling conv to stride 2 (2 enc), then the BEV network of `bev_rpn.rs`.
//! There is no 3-D conv: height reaches the network only through the point features. Fcooper
//! runs dense 2-D convs on a pseudo-image and max-pools its points per pillar; ours are sparse,
//! so empty cells stay empty until DilationConv grows them, and the point MLP averages as
//! StreamLTS's does.

use super::bev_rpn::BevRpn;
use super::block::ConvBlock;
use super::config::Config;
use crate::sparse::{CoordKey, MapKind, SparseTensor};
use candle_core::Result;
use candle_nn::VarBuilder;

#[derive(Debug, Clone)]
pub struct Pillars {
    to_bev: ConvBlock,
    stride1: Vec<ConvBlock>,
    down2: ConvBlock,
    rpn: BevRpn,
}

impl Pillars {
    pub fn new(vb: VarBuilder, cfg: &Config) -> Result<Self> {
        let (e, s) = (cfg.enc_channels, cfg.leaky_slope);
        let subm = MapKind::Submanifold { kernel: 3 };
        let one_level = MapKind::HeightCompress { levels: 1 };
        Ok(Self {
            to_bev: ConvBlock::new(vb.pp("to_bev"), cfg.point_channels, e, one_level, 3, s)?,
            stride1: (0..cfg.blocks_per_stage)
                .map(|i| ConvBlock::new(vb.pp(format!("stage1.subm{i}")), e, e, subm, 2, s))
                .collect::<Result<_>>()?,
            down2: ConvBlock::new(
                vb.pp("down2"),
                e,
                2 * e,
                MapKind::Down { kernel: cfg.down_kernel },
                2,
                s,
            )?,
            rpn: BevRpn::new(vb.pp("rpn"), 2 * e, cfg)?,
        })
    }

    /// `x`: the pillars' stride-1 features (a voxel set with one z level). Returns `(P~l, P~g)`.
    pub fn forward(&self, x: &SparseTensor, train: bool) -> Result<(SparseTensor, SparseTensor)> {
        if x.key() != CoordKey::voxel(1) {
            candle_core::bail!("the pillar encoder reads the stride-1 pillars, got {:?}", x.key());
        }
        let mut h = self.to_bev.forward(x, train)?;
        for b in &self.stride1 {
            h = b.forward(&h, train)?;
        }
        self.rpn.forward(&self.down2.forward(&h, train)?, train)
    }
}
