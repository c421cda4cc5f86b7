//! DilationConv (streamlts.md step 4): 3x3 BEV convs, each growing the occupied cells by one
//! cell, so object centres (often empty in a LiDAR scan) get features.

use super::block::ConvBlock;
use super::config::Config;
use crate::sparse::{MapKind, SparseTensor};
use candle_core::Result;
use candle_nn::VarBuilder;

#[derive(Debug, Clone)]
pub struct DilationConv {
    blocks: Vec<ConvBlock>,
}

impl DilationConv {
    /// `cfg.dilation_convs` blocks `local -> local` channels (none: identity).
    pub fn new(vb: VarBuilder, cfg: &Config) -> Result<Self> {
        let c = cfg.local_channels;
        let blocks = (0..cfg.dilation_convs)
            .map(|i| {
                ConvBlock::new(
                    vb.pp(i.to_string()),
                    c,
                    c,
                    MapKind::Dilate { kernel: 3 },
                    2,
                    cfg.leaky_slope,
                )
            })
            .collect::<Result<_>>()?;
        Ok(Self { blocks })
    }

    pub fn forward(&self, x: &SparseTensor, train: bool) -> Result<SparseTensor> {
        let mut x = x.clone();
        for b in &self.blocks {
            x = b.forward(&x, train)?;
        }
        Ok(x)
    }
}
