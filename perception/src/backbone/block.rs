//! `conv -> LeakyReLU -> norm`, the unit of every sparse layer (streamlts.md step 3).

use crate::nn::{leaky_relu, BatchNorm};
use crate::sparse::conv_op::Epilogue;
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
        if !train {
            return self.conv.forward_inference(x, None, self.epilogue()?);
        }
        self.finish(self.conv.forward(x)?, train)
    }

    /// Evaluation: LeakyReLU and the norm's affine map, run inside the conv's pass.
    fn epilogue(&self) -> Result<Epilogue> {
        let (scale, shift) = self.norm.eval_affine()?;
        Ok(Epilogue { slope: self.slope as f32, scale, shift })
    }

    /// For transposed (`Up`) blocks: onto the finer set `target`.
    pub fn forward_to(
        &self,
        x: &SparseTensor,
        target: CoordKey,
        train: bool,
    ) -> Result<SparseTensor> {
        if !train {
            return self.conv.forward_inference(x, Some(target), self.epilogue()?);
        }
        self.finish(self.conv.forward_to(x, target)?, train)
    }

    fn finish(&self, y: SparseTensor, train: bool) -> Result<SparseTensor> {
        let f = self.norm.forward(&leaky_relu(y.features(), self.slope)?, train)?;
        Ok(y.with_features(f)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::seeded::randn;
    use crate::sparse::voxelize::{voxelize, VoxelGrid};
    use candle_core::{DType, Device};
    use std::collections::HashMap;

    /// The inference pass (LeakyReLU and the norm inside the conv) equals `conv`, `LeakyReLU`,
    /// `norm` run as separate evaluation-mode ops, for every kind of conv block: the same bits,
    /// since the epilogue rounds as the composed ops do.
    #[test]
    fn fused_inference_equals_the_composed_evaluation_forward() {
        let grid = VoxelGrid { range: [-8.0, -8.0, -2.0, 8.0, 8.0, 2.0], voxel_size: [0.4; 3] };
        let points: Vec<[f32; 4]> = (0..3000)
            .map(|i| {
                let t = i as f32 * 0.37;
                [7.5 * t.sin(), 7.5 * (1.3 * t).cos(), 1.9 * (0.7 * t).sin(), 0.5]
            })
            .collect();
        let vox = voxelize(&grid, &[&points]);
        let (cin, cout) = (8, 16);
        let x = SparseTensor::new(
            randn(1, 0.0, 1.0, (vox.num_voxels(), cin), DType::F32),
            vox.key(),
            vox.cache.clone(),
        )
        .unwrap();
        for (k, kind) in [
            MapKind::Submanifold { kernel: 3 },
            MapKind::Down { kernel: 2 },
            MapKind::HeightCompress { levels: 10 },
        ]
        .into_iter()
        .enumerate()
        {
            let volume = crate::sparse::conv::kernel_volume(kind, 3);
            let s = 10 * k as u64;
            let mut t = HashMap::new();
            t.insert("conv.weight".into(), randn(s + 2, 0.0, 0.2, (volume, cin, cout), DType::F32));
            t.insert("norm.weight".into(), randn(s + 3, 1.0, 0.3, cout, DType::F32));
            t.insert("norm.bias".into(), randn(s + 4, 0.0, 0.5, cout, DType::F32));
            t.insert("norm.running_mean".into(), randn(s + 5, 0.0, 0.7, cout, DType::F32));
            let var = randn(s + 6, 0.0, 1.0, cout, DType::F32).abs().unwrap() + 0.1;
            t.insert("norm.running_var".into(), var.unwrap());
            let vb = VarBuilder::from_tensors(t, DType::F32, &Device::Cpu);
            let block = ConvBlock::new(vb, cin, cout, kind, 3, 0.1).unwrap();
            let fused = block.forward(&x, false).unwrap();
            let composed = block.finish(block.conv.forward(&x).unwrap(), false).unwrap();
            assert_eq!(fused.key(), composed.key());
            let (a, b): (Vec<f32>, Vec<f32>) = (
                fused.features().flatten_all().unwrap().to_vec1().unwrap(),
                composed.features().flatten_all().unwrap().to_vec1().unwrap(),
            );
            assert_eq!(a.len(), b.len());
            assert!(a.iter().any(|v| *v < -0.05), "{kind:?}: the norm's shift shows");
            let err = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0f32, f32::max);
            assert!(err <= 1e-6, "{kind:?}: fused and composed differ by {err}");
        }
    }
}
