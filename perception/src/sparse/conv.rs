//! `SparseConv`: a weight `[K, C_in, C_out]` applied along one kind of kernel map.

use super::cache::out_key;
use super::conv_op::sparse_conv;
use super::coords::CoordKey;
use super::maps::MapKind;
use super::tensor::SparseTensor;
use super::SparseError;
use candle_core::{Result, Tensor};
use candle_nn::{Init, VarBuilder};

/// A sparse convolution without bias (a norm follows every conv).
#[derive(Debug, Clone)]
pub struct SparseConv {
    weight: Tensor,
    kind: MapKind,
    dim: usize,
}

impl SparseConv {
    /// `dim` is 3 for voxel convs and 2 for BEV convs (dilating convs are 2-D, height compression
    /// reads 3-D). Weights are Kaiming-uniform for LeakyReLU over the kernel's fan-in.
    pub fn new(
        vb: VarBuilder,
        c_in: usize,
        c_out: usize,
        kind: MapKind,
        dim: usize,
    ) -> Result<Self> {
        let volume = kernel_volume(kind, dim);
        let bound = (6.0 / (volume * c_in) as f64).sqrt();
        let weight = vb.get_with_hints(
            (volume, c_in, c_out),
            "weight",
            Init::Uniform { lo: -bound, up: bound },
        )?;
        Ok(Self { weight, kind, dim })
    }

    pub fn weight(&self) -> &Tensor {
        &self.weight
    }

    pub fn kind(&self) -> MapKind {
        self.kind
    }

    /// Every kind but `Up`: the output set follows from the input's (same, coarser, grown, BEV).
    pub fn forward(&self, x: &SparseTensor) -> Result<SparseTensor> {
        if matches!(self.kind, MapKind::Up { .. }) {
            candle_core::bail!("a transposed conv needs its target set: use forward_to");
        }
        let input_dim = match self.kind {
            MapKind::HeightCompress { .. } => 3,
            _ => self.dim,
        };
        if x.key().dim() != input_dim {
            return Err(SparseError::Input {
                expected: format!("{input_dim}-D input"),
                got: x.key(),
            }
            .into());
        }
        let r = x.cache().resolve(x.key(), self.kind)?;
        let f = sparse_conv(x.features(), &self.weight, r.map)?;
        Ok(SparseTensor::new(f, r.out_key, x.cache().clone())?)
    }

    /// `Up` only: from `x` (the stride-2 coarse set of `target`) back onto `target`.
    pub fn forward_to(&self, x: &SparseTensor, target: CoordKey) -> Result<SparseTensor> {
        let MapKind::Up { kernel } = self.kind else {
            candle_core::bail!("forward_to is for transposed convs; use forward");
        };
        let coarse = out_key(target, MapKind::Down { kernel });
        if x.key() != coarse {
            return Err(SparseError::Input {
                expected: format!("the coarse set {coarse:?} of {target:?}"),
                got: x.key(),
            }
            .into());
        }
        let r = x.cache().resolve(target, self.kind)?;
        let f = sparse_conv(x.features(), &self.weight, r.map)?;
        Ok(SparseTensor::new(f, r.out_key, x.cache().clone())?)
    }
}

/// Number of kernel offsets of `kind` in `dim` dimensions.
pub fn kernel_volume(kind: MapKind, dim: usize) -> usize {
    match kind {
        MapKind::Submanifold { kernel } | MapKind::Down { kernel } | MapKind::Up { kernel } => {
            usize::from(kernel).pow(dim as u32)
        }
        MapKind::Dilate { kernel } => usize::from(kernel).pow(2),
        MapKind::HeightCompress { levels } => usize::from(levels),
    }
}
