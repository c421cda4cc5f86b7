//! `SparseConv`: a weight `[K, C_in, C_out]` applied along one kind of kernel map.

use super::cache::out_key;
use super::conv_op::{sparse_conv, sparse_conv_inference, Epilogue};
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
        self.run(x, None, None)
    }

    /// `Up` only: from `x` (the stride-2 coarse set of `target`) back onto `target`.
    pub fn forward_to(&self, x: &SparseTensor, target: CoordKey) -> Result<SparseTensor> {
        self.run(x, Some(target), None)
    }

    /// Inference: `forward` (or `forward_to` with `target`) with `epilogue` applied in the
    /// same pass; no backward.
    pub fn forward_inference(
        &self,
        x: &SparseTensor,
        target: Option<CoordKey>,
        epilogue: Epilogue,
    ) -> Result<SparseTensor> {
        self.run(x, target, Some(epilogue))
    }

    fn run(
        &self,
        x: &SparseTensor,
        target: Option<CoordKey>,
        epilogue: Option<Epilogue>,
    ) -> Result<SparseTensor> {
        let set = match (self.kind, target) {
            (MapKind::Up { kernel }, Some(target)) => {
                let coarse = out_key(target, MapKind::Down { kernel });
                if x.key() != coarse {
                    return Err(SparseError::Input {
                        expected: format!("the coarse set {coarse:?} of {target:?}"),
                        got: x.key(),
                    }
                    .into());
                }
                target
            }
            (MapKind::Up { .. }, None) => {
                candle_core::bail!("a transposed conv needs its target set: use forward_to")
            }
            (_, Some(_)) => candle_core::bail!("forward_to is for transposed convs; use forward"),
            (kind, None) => {
                let input_dim = match kind {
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
                x.key()
            }
        };
        let r = x.cache().resolve(set, self.kind)?;
        let f = match epilogue {
            None => sparse_conv(x.features(), &self.weight, r.map)?,
            Some(e) => sparse_conv_inference(x.features(), &self.weight, r.map, e)?,
        };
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
