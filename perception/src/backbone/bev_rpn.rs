//! The 2-D multi-scale BEV network of the Table 1 baselines' front ends (PointPillars' and
//! VoxelNet's region-proposal network, `BaseBEVBackbone` in their code), sparse: from a stride-2
//! BEV map, blocks at strides 2, 4 and 8 (channels 2 enc, 4 enc, 4 enc), then a top-down path
//! (transposed conv onto the finer set, concatenation, a block) back to stride 2, so the deep
//! stages shape the local map as the originals' up-sampled concatenation does. P~l is a conv on
//! the stride-2 result, P~g a conv on stride 8.

use super::block::ConvBlock;
use super::config::Config;
use super::minkunet::UpStage;
use crate::sparse::{MapKind, SparseTensor};
use candle_core::Result;
use candle_nn::VarBuilder;

#[derive(Debug, Clone)]
pub struct BevRpn {
    /// Per stride (2, 4, 8): the entry conv (a 1x1-neighbourhood block at stride 2, down-sampling
    /// after) and the submanifold blocks.
    stages: Vec<(ConvBlock, Vec<ConvBlock>)>,
    up4: UpStage,
    up2: UpStage,
    to_local: ConvBlock,
    to_global: ConvBlock,
}

impl BevRpn {
    /// `c_in`: channels of the stride-2 BEV map it reads.
    pub fn new(vb: VarBuilder, c_in: usize, cfg: &Config) -> Result<Self> {
        let (e, s) = (cfg.enc_channels, cfg.leaky_slope);
        let subm = MapKind::Submanifold { kernel: 3 };
        let down = MapKind::Down { kernel: cfg.down_kernel };
        let up = MapKind::Up { kernel: cfg.down_kernel };
        let channels = [2 * e, 4 * e, 4 * e];
        let mut stages = Vec::with_capacity(3);
        for (k, &c) in channels.iter().enumerate() {
            let vb = vb.pp(format!("stage{}", 2 << k));
            let (c_prev, kind) = if k == 0 { (c_in, subm) } else { (channels[k - 1], down) };
            let entry = ConvBlock::new(vb.pp("entry"), c_prev, c, kind, 2, s)?;
            let blocks = (0..cfg.blocks_per_stage)
                .map(|i| ConvBlock::new(vb.pp(format!("subm{i}")), c, c, subm, 2, s))
                .collect::<Result<_>>()?;
            stages.push((entry, blocks));
        }
        let up4 = UpStage {
            up: ConvBlock::new(vb.pp("up4.up"), 4 * e, 2 * e, up, 2, s)?,
            fuse: ConvBlock::new(vb.pp("up4.fuse"), 6 * e, 4 * e, subm, 2, s)?,
        };
        let up2 = UpStage {
            up: ConvBlock::new(vb.pp("up2.up"), 4 * e, 2 * e, up, 2, s)?,
            fuse: ConvBlock::new(vb.pp("up2.fuse"), 4 * e, 2 * e, subm, 2, s)?,
        };
        Ok(Self {
            stages,
            up4,
            up2,
            to_local: ConvBlock::new(vb.pp("to_local"), 2 * e, cfg.local_channels, subm, 2, s)?,
            to_global: ConvBlock::new(vb.pp("to_global"), 4 * e, cfg.global_channels, subm, 2, s)?,
        })
    }

    /// `x`: a stride-2 BEV map. Returns `(P~l, P~g)`.
    pub fn forward(&self, x: &SparseTensor, train: bool) -> Result<(SparseTensor, SparseTensor)> {
        let mut h = x.clone();
        let mut by_stride = Vec::with_capacity(3);
        for (entry, blocks) in &self.stages {
            h = entry.forward(&h, train)?;
            for b in blocks {
                h = b.forward(&h, train)?;
            }
            by_stride.push(h.clone());
        }
        let d4 = self.up4.forward(&by_stride[2], &by_stride[1], train)?;
        let d2 = self.up2.forward(&d4, &by_stride[0], train)?;
        Ok((self.to_local.forward(&d2, train)?, self.to_global.forward(&by_stride[2], train)?))
    }
}
