//! The point MLP (streamlts.md step 2): per point `Linear -> norm -> ReLU` on the 7 input
//! features, then the mean over the points of each voxel.

use super::config::Config;
use crate::nn::{linear_no_bias, BatchNorm, Linear};
use crate::sparse::scatter_mean::scatter_mean;
use crate::sparse::voxelize::{Voxelized, POINT_FEATURES};
use crate::sparse::SparseTensor;
use candle_core::{Device, Result, Tensor};
use candle_nn::{Module, VarBuilder};

#[derive(Debug, Clone)]
pub struct PointMlp {
    linear: Linear,
    norm: BatchNorm,
}

impl PointMlp {
    pub fn new(vb: VarBuilder, cfg: &Config) -> Result<Self> {
        Ok(Self {
            linear: linear_no_bias(POINT_FEATURES, cfg.point_channels, vb.pp("linear"))?,
            norm: BatchNorm::new(vb.pp("norm"), cfg.point_channels)?,
        })
    }

    /// Stride-1 voxel features `[V, point_channels]`.
    pub fn forward(
        &self,
        voxels: &Voxelized,
        device: &Device,
        train: bool,
    ) -> Result<SparseTensor> {
        if !train {
            return self.forward_inference(voxels, device);
        }
        let p = Tensor::from_slice(
            &voxels.point_features,
            (voxels.num_points(), POINT_FEATURES),
            device,
        )?;
        let h = self.norm.forward(&self.linear.forward(&p)?, train)?.relu()?;
        let v = scatter_mean(&h, voxels.assignment.clone())?;
        Ok(SparseTensor::new(v, voxels.key(), voxels.cache.clone())?)
    }

    /// Evaluation: `Linear -> norm -> ReLU -> mean` fused, one pass over the points and no
    /// `[P, C]` intermediate (it was most of the point MLP's time: five passes over 8 MB).
    fn forward_inference(&self, voxels: &Voxelized, device: &Device) -> Result<SparseTensor> {
        let w: Vec<f32> =
            self.linear.weight().to_dtype(candle_core::DType::F32)?.flatten_all()?.to_vec1()?;
        let (scale, shift) = self.norm.eval_affine()?;
        let c = scale.len();
        let a = &voxels.assignment;
        let mut sums = vec![0f32; a.counts.len() * c];
        let mut h = vec![0f32; c];
        for (x, &v) in voxels.point_features.chunks_exact(POINT_FEATURES).zip(&a.point_voxel) {
            for (o, hk) in h.iter_mut().enumerate() {
                let row = &w[o * POINT_FEATURES..(o + 1) * POINT_FEATURES];
                let dot: f32 = row.iter().zip(x).map(|(w, x)| w * x).sum();
                *hk = (dot * scale[o] + shift[o]).max(0.0);
            }
            let v = v as usize;
            for (s, hk) in sums[v * c..(v + 1) * c].iter_mut().zip(&h) {
                *s += hk;
            }
        }
        for (row, &n) in sums.chunks_exact_mut(c).zip(&a.counts) {
            if n > 0 {
                let inv = (1.0 / f64::from(n)) as f32;
                row.iter_mut().for_each(|o| *o *= inv);
            }
        }
        let v = Tensor::from_vec(sums, (a.counts.len(), c), device)?;
        Ok(SparseTensor::new(v, voxels.key(), voxels.cache.clone())?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::seeded::randn;
    use crate::sparse::voxelize::{voxelize, VoxelGrid};
    use candle_core::DType;
    use std::collections::HashMap;

    /// The fused evaluation pass equals the composed ops (`Linear`, evaluation norm, ReLU,
    /// scatter-mean) up to the summation order of the 7-term dot products.
    #[test]
    fn fused_inference_equals_the_composed_evaluation_forward() {
        let grid = VoxelGrid { range: [-8.0, -8.0, -2.0, 8.0, 8.0, 2.0], voxel_size: [0.4; 3] };
        let points: Vec<[f32; 4]> = (0..5000)
            .map(|i| {
                let t = i as f32 * 0.113;
                [7.5 * t.sin(), 7.5 * (1.3 * t).cos(), 1.9 * (0.7 * t).sin(), (0.3 * t).cos()]
            })
            .collect();
        let vox = voxelize(&grid, &[&points]);
        assert!(vox.num_voxels() < vox.num_points(), "voxels hold several points");
        let c = 16;
        let mut t = HashMap::new();
        t.insert("linear.weight".into(), randn(1, 0.0, 0.5, (c, POINT_FEATURES), DType::F32));
        t.insert("norm.weight".into(), randn(2, 1.0, 0.3, c, DType::F32));
        t.insert("norm.bias".into(), randn(3, 0.0, 0.5, c, DType::F32));
        t.insert("norm.running_mean".into(), randn(4, 0.0, 0.5, c, DType::F32));
        let var = (randn(5, 0.0, 1.0, c, DType::F32).abs().unwrap() + 0.1).unwrap();
        t.insert("norm.running_var".into(), var);
        let vb = VarBuilder::from_tensors(t, DType::F32, &Device::Cpu);
        let mut cfg = crate::backbone::Config::from_yaml_file(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cpu.yaml"),
        )
        .unwrap();
        cfg.point_channels = c;
        let mlp = PointMlp::new(vb, &cfg).unwrap();
        let fused = mlp.forward(&vox, &Device::Cpu, false).unwrap();
        let p = Tensor::from_slice(
            &vox.point_features,
            (vox.num_points(), POINT_FEATURES),
            &Device::Cpu,
        )
        .unwrap();
        let h = mlp.norm.forward(&mlp.linear.forward(&p).unwrap(), false).unwrap().relu().unwrap();
        let composed = scatter_mean(&h, vox.assignment.clone()).unwrap();
        let (a, b): (Vec<f32>, Vec<f32>) = (
            fused.features().flatten_all().unwrap().to_vec1().unwrap(),
            composed.flatten_all().unwrap().to_vec1().unwrap(),
        );
        assert_eq!(a.len(), b.len());
        assert!(a.iter().filter(|v| **v > 0.0).count() > a.len() / 4, "ReLU passes a share");
        let err = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0f32, f32::max);
        assert!(err <= 1e-5, "fused and composed differ by {err}");
    }
}
