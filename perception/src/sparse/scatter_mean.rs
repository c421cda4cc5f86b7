//! Mean of point features per voxel, as one candle op with backward.

use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape, Tensor, WithDType};
use std::sync::Arc;

/// Which voxel each point falls in, and how many points each voxel holds.
#[derive(Debug, Clone)]
pub struct Assignment {
    pub point_voxel: Vec<u32>,
    pub counts: Vec<u32>,
}

impl Assignment {
    pub fn new(point_voxel: Vec<u32>, num_voxels: usize) -> Self {
        let mut counts = vec![0u32; num_voxels];
        for &v in &point_voxel {
            counts[v as usize] += 1;
        }
        Self { point_voxel, counts }
    }
}

/// `points [P, C]` -> `[V, C]`, row `v` the mean of the points assigned to voxel `v`.
pub fn scatter_mean(points: &Tensor, assignment: Arc<Assignment>) -> Result<Tensor> {
    points.contiguous()?.apply_op1(ScatterMean { a: assignment })
}

struct ScatterMean {
    a: Arc<Assignment>,
}

fn mean<T: WithDType>(a: &Assignment, x: &[T], c: usize) -> Vec<T> {
    let mut out = vec![T::zero(); a.counts.len() * c];
    for (row, &v) in x.chunks_exact(c).zip(&a.point_voxel) {
        let v = v as usize;
        for (o, x) in out[v * c..(v + 1) * c].iter_mut().zip(row) {
            *o += *x;
        }
    }
    for (row, &n) in out.chunks_exact_mut(c).zip(&a.counts) {
        if n > 0 {
            let inv = T::from_f64(1.0 / f64::from(n));
            row.iter_mut().for_each(|o| *o *= inv);
        }
    }
    out
}

impl CustomOp1 for ScatterMean {
    fn name(&self) -> &'static str {
        "scatter-mean"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let dims = l.dims();
        if dims.len() != 2 || dims[0] != self.a.point_voxel.len() {
            candle_core::bail!(
                "scatter-mean: expected [{}, C] point features, got {dims:?}",
                self.a.point_voxel.len()
            );
        }
        let c = dims[1];
        let (start, end) = l
            .contiguous_offsets()
            .ok_or_else(|| candle_core::Error::msg("scatter-mean needs contiguous input"))?;
        let out = match s {
            CpuStorage::F32(v) => CpuStorage::F32(mean(&self.a, &v[start..end], c)),
            CpuStorage::F64(v) => CpuStorage::F64(mean(&self.a, &v[start..end], c)),
            _ => candle_core::bail!(
                "scatter-mean supports f32 and f64, got {:?}",
                candle_core::backend::BackendStorage::dtype(s)
            ),
        };
        Ok((out, Shape::from((self.a.counts.len(), c))))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        // d point_i = d voxel_v(i) / count_v(i)
        let inv: Vec<f64> =
            self.a.counts.iter().map(|&n| if n > 0 { 1.0 / f64::from(n) } else { 0.0 }).collect();
        let inv =
            Tensor::from_vec(inv, (self.a.counts.len(), 1), arg.device())?.to_dtype(arg.dtype())?;
        let idx = Tensor::from_slice(&self.a.point_voxel, self.a.point_voxel.len(), arg.device())?;
        let g = grad.broadcast_mul(&inv)?.index_select(&idx, 0)?;
        Ok(Some(g))
    }
}
