//! Softmax over the last dim as one op with backward (candle-nn's fused one has no backward).

use super::fast_exp::FastExp;
use crate::nn::cpu::slice;
use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Result, Shape, Tensor, WithDType};
use rayon::prelude::*;

/// The op's name in errors.
const OP: &str = "softmax";

/// `exp(x - max) / sum exp(x - max)` along the last dim.
pub fn softmax_last_dim(x: &Tensor) -> Result<Tensor> {
    x.contiguous()?.apply_op1(Softmax)
}

struct Softmax;
struct SoftmaxGrad;

fn fwd<T: WithDType + num_traits::Float + FastExp>(x: &[T], n: usize) -> Vec<T> {
    let mut y = vec![T::zero(); x.len()];
    y.par_chunks_mut(n).zip(x.par_chunks(n)).for_each(|(y, x)| {
        y.copy_from_slice(x);
        T::softmax_row(y);
    });
    y
}

/// `dx = y * (g - sum(g * y))` per row.
fn bwd<T: WithDType>(y: &[T], g: &[T], n: usize) -> Vec<T> {
    let mut dx = vec![T::zero(); y.len()];
    dx.par_chunks_mut(n).zip(y.par_chunks(n).zip(g.par_chunks(n))).for_each(|(dx, (y, g))| {
        let dot = y.iter().zip(g).fold(T::zero(), |a, (&y, &g)| a + y * g);
        for ((d, &y), &g) in dx.iter_mut().zip(y).zip(g) {
            *d = y * (g - dot);
        }
    });
    dx
}

impl CustomOp1 for Softmax {
    fn name(&self) -> &'static str {
        "softmax-last-dim"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let n = l.dims().last().copied().unwrap_or(1).max(1);
        let out = match s {
            CpuStorage::F32(_) => CpuStorage::F32(fwd(slice::<f32>(OP, s, l)?, n)),
            CpuStorage::F64(_) => CpuStorage::F64(fwd(slice::<f64>(OP, s, l)?, n)),
            _ => candle_core::bail!(
                "softmax supports f32 and f64, got {:?}",
                candle_core::backend::BackendStorage::dtype(s)
            ),
        };
        Ok((out, l.shape().clone()))
    }

    fn bwd(&self, _arg: &Tensor, res: &Tensor, g: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(res.apply_op2_no_bwd(&g.contiguous()?, &SoftmaxGrad)?))
    }
}

impl CustomOp2 for SoftmaxGrad {
    fn name(&self) -> &'static str {
        "softmax-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let n = l1.dims().last().copied().unwrap_or(1).max(1);
        let out = match (s1, s2) {
            (CpuStorage::F32(_), CpuStorage::F32(_)) => {
                CpuStorage::F32(bwd(slice::<f32>(OP, s1, l1)?, slice(OP, s2, l2)?, n))
            }
            (CpuStorage::F64(_), CpuStorage::F64(_)) => {
                CpuStorage::F64(bwd(slice::<f64>(OP, s1, l1)?, slice(OP, s2, l2)?, n))
            }
            _ => candle_core::bail!("softmax backward supports f32 and f64"),
        };
        Ok((out, l1.shape().clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::check_gradient;

    #[test]
    fn matches_composed_softmax_and_has_gradient() {
        let x = crate::nn::seeded::randn(107, 0.0, 3.0, (5, 7), candle_core::DType::F64);
        let a = softmax_last_dim(&x).unwrap();
        let b = candle_nn::ops::softmax(&x, 1).unwrap();
        let err: f64 = (a - b).unwrap().abs().unwrap().max_all().unwrap().to_scalar().unwrap();
        assert!(err < 1e-12);
        check_gradient(&[(3, 6)], |v| softmax_last_dim(&v[0]), 2);
    }
}
