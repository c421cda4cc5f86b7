//! AttnFusion's VoxelNet front end (the paper's Table 1 baseline), sparse as the paper runs it:
//! VoxelNet's middle layers as sparse 3-D convs at strides 1 and 2 (enc channels; StreamLTS's
//! first two encoder stages), the height compression of stride 2 onto the BEV grid (2 enc), then
//! the 2-D BEV network of `bev_rpn.rs` (VoxelNet's region-proposal network). Unlike the MinkUnet
//! there are no 3-D convs below stride 2 and no 3-D decoder.

use super::bev_rpn::BevRpn;
use super::block::ConvBlock;
use super::config::Config;
use crate::sparse::{CoordKey, MapKind, SparseTensor};
use candle_core::Result;
use candle_nn::VarBuilder;

#[derive(Debug, Clone)]
pub struct VoxelNet {
    /// Per stride (1, 2): the entry conv (the stem at stride 1) and the submanifold blocks.
    stages: Vec<(ConvBlock, Vec<ConvBlock>)>,
    to_bev: ConvBlock,
    rpn: BevRpn,
}

impl VoxelNet {
    pub fn new(vb: VarBuilder, cfg: &Config) -> Result<Self> {
        let (e, s) = (cfg.enc_channels, cfg.leaky_slope);
        let subm = MapKind::Submanifold { kernel: 3 };
        let down = MapKind::Down { kernel: cfg.down_kernel };
        let mut stages = Vec::with_capacity(2);
        for (k, (c_in, kind)) in [(cfg.point_channels, subm), (e, down)].into_iter().enumerate() {
            let vb = vb.pp(format!("stage{}", 1 << k));
            let entry = ConvBlock::new(vb.pp("entry"), c_in, e, kind, 3, s)?;
            let blocks = (0..cfg.blocks_per_stage)
                .map(|i| ConvBlock::new(vb.pp(format!("subm{i}")), e, e, subm, 3, s))
                .collect::<Result<_>>()?;
            stages.push((entry, blocks));
        }
        let levels = MapKind::HeightCompress { levels: cfg.z_levels(2) as u8 };
        Ok(Self {
            stages,
            to_bev: ConvBlock::new(vb.pp("to_bev"), e, 2 * e, levels, 3, s)?,
            rpn: BevRpn::new(vb.pp("rpn"), 2 * e, cfg)?,
        })
    }

    /// `x`: stride-1 voxel features. Returns `(P~l, P~g)`.
    pub fn forward(&self, x: &SparseTensor, train: bool) -> Result<(SparseTensor, SparseTensor)> {
        if x.key() != CoordKey::voxel(1) {
            candle_core::bail!("the VoxelNet encoder reads the stride-1 voxels, got {:?}", x.key());
        }
        let mut h = x.clone();
        for (entry, blocks) in &self.stages {
            h = entry.forward(&h, train)?;
            for b in blocks {
                h = b.forward(&h, train)?;
            }
        }
        self.rpn.forward(&self.to_bev.forward(&h, train)?, train)
    }
}
