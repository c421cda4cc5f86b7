//! The MinkUnet-like sparse 3-D encoder (streamlts.md step 3): stages at strides 1, 2, 4, 8 with
//! channels enc, enc, 2 enc, 4 enc; transposed convs back up to stride 2 with skip concatenation;
//! height compression to the local BEV map P~l (stride 2) and the global one P~g (stride 8).

use super::block::ConvBlock;
use super::config::Config;
use crate::sparse::{CoordKey, MapKind, SparseTensor};
use candle_core::{Result, Tensor};
use candle_nn::VarBuilder;

/// One resolution: an entry block (a down-sampling conv, or the stem) then submanifold blocks.
#[derive(Debug, Clone)]
struct Stage {
    entry: ConvBlock,
    blocks: Vec<ConvBlock>,
}

impl Stage {
    fn new(
        vb: VarBuilder,
        c_in: usize,
        c_out: usize,
        entry: MapKind,
        cfg: &Config,
    ) -> Result<Self> {
        let s = cfg.leaky_slope;
        let blocks = (0..cfg.blocks_per_stage)
            .map(|i| {
                ConvBlock::new(
                    vb.pp(format!("subm{i}")),
                    c_out,
                    c_out,
                    MapKind::Submanifold { kernel: 3 },
                    3,
                    s,
                )
            })
            .collect::<Result<_>>()?;
        Ok(Self { entry: ConvBlock::new(vb.pp("entry"), c_in, c_out, entry, 3, s)?, blocks })
    }

    fn run(&self, mut x: SparseTensor, train: bool) -> Result<SparseTensor> {
        for b in &self.blocks {
            x = b.forward(&x, train)?;
        }
        Ok(x)
    }
}

/// A decoder step: transposed conv onto the skip's set, concatenation, a submanifold block
/// (also the top-down steps of the baselines' BEV network, `bev_rpn.rs`, in 2-D).
#[derive(Debug, Clone)]
pub(super) struct UpStage {
    pub(super) up: ConvBlock,
    pub(super) fuse: ConvBlock,
}

impl UpStage {
    pub(super) fn forward(
        &self,
        x: &SparseTensor,
        skip: &SparseTensor,
        train: bool,
    ) -> Result<SparseTensor> {
        let u = self.up.forward_to(x, skip.key(), train)?;
        let cat = Tensor::cat(&[u.features(), skip.features()], 1)?;
        self.fuse.forward(&u.with_features(cat)?, train)
    }
}

#[derive(Debug, Clone)]
pub struct MinkUnet {
    stages: [Stage; 4],
    up4: UpStage,
    up2: UpStage,
    to_local: ConvBlock,
    to_global: ConvBlock,
}

/// The encoder's BEV maps: `local` P~l at stride 2, `global` P~g at stride 8.
#[derive(Debug, Clone)]
pub struct UnetOutput {
    pub local: SparseTensor,
    pub global: SparseTensor,
}

impl MinkUnet {
    pub fn new(vb: VarBuilder, cfg: &Config) -> Result<Self> {
        let e = cfg.enc_channels;
        let s = cfg.leaky_slope;
        let down = MapKind::Down { kernel: cfg.down_kernel };
        let up = MapKind::Up { kernel: cfg.down_kernel };
        let subm = MapKind::Submanifold { kernel: 3 };
        let stages = [
            Stage::new(vb.pp("stage1"), cfg.point_channels, e, subm, cfg)?,
            Stage::new(vb.pp("stage2"), e, e, down, cfg)?,
            Stage::new(vb.pp("stage4"), e, 2 * e, down, cfg)?,
            Stage::new(vb.pp("stage8"), 2 * e, 4 * e, down, cfg)?,
        ];
        let up4 = UpStage {
            up: ConvBlock::new(vb.pp("up4.up"), 4 * e, 2 * e, up, 3, s)?,
            fuse: ConvBlock::new(vb.pp("up4.fuse"), 4 * e, 2 * e, subm, 3, s)?,
        };
        let up2 = UpStage {
            up: ConvBlock::new(vb.pp("up2.up"), 2 * e, e, up, 3, s)?,
            fuse: ConvBlock::new(vb.pp("up2.fuse"), 2 * e, 2 * e, subm, 3, s)?,
        };
        let levels = |stride| MapKind::HeightCompress { levels: cfg.z_levels(stride) as u8 };
        Ok(Self {
            stages,
            up4,
            up2,
            to_local: ConvBlock::new(
                vb.pp("to_local"),
                2 * e,
                cfg.local_channels,
                levels(2),
                3,
                s,
            )?,
            to_global: ConvBlock::new(
                vb.pp("to_global"),
                4 * e,
                cfg.global_channels,
                levels(8),
                3,
                s,
            )?,
        })
    }

    /// `x`: stride-1 voxel features.
    pub fn forward(&self, x: &SparseTensor, train: bool) -> Result<UnetOutput> {
        if x.key() != CoordKey::voxel(1) {
            candle_core::bail!("MinkUnet reads the stride-1 voxels, got {:?}", x.key());
        }
        let mut skips = Vec::with_capacity(4);
        let mut h = x.clone();
        for st in &self.stages {
            h = st.run(st.entry.forward(&h, train)?, train)?;
            skips.push(h.clone());
        }
        let d4 = self.up4.forward(&skips[3], &skips[2], train)?;
        let d2 = self.up2.forward(&d4, &skips[1], train)?;
        Ok(UnetOutput {
            local: self.to_local.forward(&d2, train)?,
            global: self.to_global.forward(&skips[3], train)?,
        })
    }
}
