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
        let w = self.linear.weight().to_dtype(candle_core::DType::F32)?;
        // `[C, 7]` -> `[7, C]`: the inner loop runs over the output channels (one SIMD row).
        let wt: Vec<f32> = w.t()?.contiguous()?.flatten_all()?.to_vec1()?;
        let (scale, shift) = self.norm.eval_affine()?;
        let a = &voxels.assignment;
        let sums = fused_point_mlp(
            sim::isa::Isa::best(),
            &voxels.point_features,
            &a.point_voxel,
            &a.counts,
            &wt,
            &scale,
            &shift,
        );
        let v = Tensor::from_vec(sums, (a.counts.len(), scale.len()), device)?;
        Ok(SparseTensor::new(v, voxels.key(), voxels.cache.clone())?)
    }
}

/// Voxel means of `relu((x W^T) * scale + shift)` over each voxel's points, with the kernel of
/// `isa` (the same operations in the same order on every ISA, so the same bits).
fn fused_point_mlp(
    isa: sim::isa::Isa,
    x: &[f32],
    point_voxel: &[u32],
    counts: &[u32],
    wt: &[f32],
    scale: &[f32],
    shift: &[f32],
) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    {
        use sim::isa::Isa;
        assert!(isa.is_available(), "{isa:?} is not available in this process");
        match isa {
            Isa::V4 => {
                // SAFETY: V4 is available, so the CPU has AVX-512F.
                return unsafe { point_mlp_avx512(x, point_voxel, counts, wt, scale, shift) };
            }
            // SAFETY: V3 is available, so the CPU has AVX2.
            Isa::V3 => return unsafe { point_mlp_avx2(x, point_voxel, counts, wt, scale, shift) },
            Isa::Base => {}
        }
    }
    let _ = isa;
    point_mlp_generic(x, point_voxel, counts, wt, scale, shift)
}

/// `point_mlp_generic`'s loop for `C` channels: the same operations in the same order.
#[inline(always)]
fn accumulate<const C: usize>(
    x: &[f32],
    point_voxel: &[u32],
    wt: &[f32],
    scale: &[f32],
    shift: &[f32],
    sums: &mut [f32],
) {
    let wt: [[f32; C]; POINT_FEATURES] =
        std::array::from_fn(|i| std::array::from_fn(|o| wt[i * C + o]));
    let scale: [f32; C] = std::array::from_fn(|o| scale[o]);
    let shift: [f32; C] = std::array::from_fn(|o| shift[o]);
    for (xp, &v) in x.chunks_exact(POINT_FEATURES).zip(point_voxel) {
        let mut h = [0f32; C];
        for (xi, wi) in xp.iter().zip(&wt) {
            for (hk, w) in h.iter_mut().zip(wi) {
                *hk += w * xi;
            }
        }
        let v = v as usize;
        let row: &mut [f32; C] = (&mut sums[v * C..(v + 1) * C]).try_into().expect("C wide");
        for o in 0..C {
            row[o] += (h[o] * scale[o] + shift[o]).max(0.0);
        }
    }
}

/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn point_mlp_avx512(
    x: &[f32],
    pv: &[u32],
    counts: &[u32],
    wt: &[f32],
    scale: &[f32],
    shift: &[f32],
) -> Vec<f32> {
    point_mlp_generic(x, pv, counts, wt, scale, shift)
}

/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn point_mlp_avx2(
    x: &[f32],
    pv: &[u32],
    counts: &[u32],
    wt: &[f32],
    scale: &[f32],
    shift: &[f32],
) -> Vec<f32> {
    point_mlp_generic(x, pv, counts, wt, scale, shift)
}

#[inline(always)]
fn point_mlp_generic(
    x: &[f32],
    point_voxel: &[u32],
    counts: &[u32],
    wt: &[f32],
    scale: &[f32],
    shift: &[f32],
) -> Vec<f32> {
    let c = scale.len();
    let mut sums = vec![0f32; counts.len() * c];
    match c {
        // Fixed widths unroll into whole SIMD registers; any other width takes the loop.
        16 => accumulate::<16>(x, point_voxel, wt, scale, shift, &mut sums),
        32 => accumulate::<32>(x, point_voxel, wt, scale, shift, &mut sums),
        _ => {
            let mut h = vec![0f32; c];
            for (xp, &v) in x.chunks_exact(POINT_FEATURES).zip(point_voxel) {
                h.iter_mut().for_each(|hk| *hk = 0.0);
                for (xi, wi) in xp.iter().zip(wt.chunks_exact(c)) {
                    for (hk, w) in h.iter_mut().zip(wi) {
                        *hk += w * xi;
                    }
                }
                let v = v as usize;
                let row = &mut sums[v * c..(v + 1) * c];
                for (((s, hk), a), b) in row.iter_mut().zip(&h).zip(scale).zip(shift) {
                    *s += (hk * a + b).max(0.0);
                }
            }
        }
    }
    for (row, &n) in sums.chunks_exact_mut(c).zip(counts) {
        if n > 0 {
            let inv = (1.0 / f64::from(n)) as f32;
            row.iter_mut().for_each(|o| *o *= inv);
        }
    }
    sums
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
        // Every instruction set this CPU has gives the same bits.
        let wt: Vec<f32> = mlp
            .linear
            .weight()
            .t()
            .unwrap()
            .contiguous()
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let (scale, shift) = mlp.norm.eval_affine().unwrap();
        let asg = &vox.assignment;
        for &isa in sim::isa::Isa::available() {
            let x = &vox.point_features;
            let got = fused_point_mlp(isa, x, &asg.point_voxel, &asg.counts, &wt, &scale, &shift);
            assert_eq!(got, a, "{isa:?}");
        }
    }
}
