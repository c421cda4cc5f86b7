//! `conv -> LeakyReLU -> norm`, the unit of every sparse layer (streamlts.md step 3).

use crate::nn::{leaky_relu, BatchNorm};
use crate::sparse::{CoordKey, MapKind, SparseConv, SparseTensor};
use candle_core::Result;
use candle_nn::VarBuilder;

#[derive(Debug, Clone)]
pub struct ConvBlock {
    conv: SparseConv,
    norm: BatchNorm,
    slope: f64,
}

impl ConvBlock {
    /// Parameters under `conv.weight` and `norm.*`.
    pub fn new(
        vb: VarBuilder,
        c_in: usize,
        c_out: usize,
        kind: MapKind,
        dim: usize,
        slope: f64,
    ) -> Result<Self> {
        Ok(Self {
            conv: SparseConv::new(vb.pp("conv"), c_in, c_out, kind, dim)?,
            norm: BatchNorm::new(vb.pp("norm"), c_out)?,
            slope,
        })
    }

    pub fn forward(&self, x: &SparseTensor, train: bool) -> Result<SparseTensor> {
        self.finish(self.conv.forward(x)?, train)
    }

    /// For transposed (`Up`) blocks: onto the finer set `target`.
    pub fn forward_to(
        &self,
        x: &SparseTensor,
        target: CoordKey,
        train: bool,
    ) -> Result<SparseTensor> {
        self.finish(self.conv.forward_to(x, target)?, train)
    }

    fn finish(&self, y: SparseTensor, train: bool) -> Result<SparseTensor> {
        let f = self.norm.forward(&leaky_relu(y.features(), self.slope)?, train)?;
        Ok(y.with_features(f)?)
    }
}
