//! Batch norm over the rows of `[N, C]` (every voxel or cell is a sample). Training mode is one
//! fused op with a hand-written backward (composed, its per-channel reductions over dim 0 and
//! broadcast gradients dominated the backbone's time); running statistics are variables without
//! gradient, so they are saved with the model and left alone by the optimiser.

use crate::nn::cpu::{slice, with_slices};
use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor, Var, WithDType};
use candle_nn::{Init, VarBuilder};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// The op's name in errors.
const OP: &str = "batch-norm";

#[derive(Debug, Clone)]
pub struct BatchNorm {
    weight: Tensor,
    bias: Tensor,
    running_mean: Var,
    running_var: Var,
    momentum: f64,
    eps: f64,
}

impl BatchNorm {
    /// Parameters `weight` (1), `bias` (0); statistics `running_mean` (0), `running_var` (1).
    pub fn new(vb: VarBuilder, channels: usize) -> Result<Self> {
        Ok(Self {
            weight: vb.get_with_hints(channels, "weight", Init::Const(1.0))?,
            bias: vb.get_with_hints(channels, "bias", Init::Const(0.0))?,
            running_mean: Var::from_tensor(&vb.get_with_hints(
                channels,
                "running_mean",
                Init::Const(0.0),
            )?)?,
            running_var: Var::from_tensor(&vb.get_with_hints(
                channels,
                "running_var",
                Init::Const(1.0),
            )?)?,
            momentum: 0.1,
            eps: 1e-5,
        })
    }

    /// The evaluation-mode map `x * scale + shift` per channel as plain numbers (f32, the
    /// roundings of `forward`'s composed ops), for a conv's inference epilogue.
    pub fn eval_affine(&self) -> Result<(Vec<f32>, Vec<f32>)> {
        let f = |t: &Tensor| t.to_dtype(candle_core::DType::F32)?.to_vec1::<f32>();
        let (w, b) = (f(&self.weight)?, f(&self.bias)?);
        let (m, v) = (f(self.running_mean.as_tensor())?, f(self.running_var.as_tensor())?);
        let eps = self.eps as f32;
        let scale: Vec<f32> = w.iter().zip(&v).map(|(w, v)| w / (v + eps).sqrt()).collect();
        let shift = b.iter().zip(&m).zip(&scale).map(|((b, m), s)| b - m * s).collect();
        Ok((scale, shift))
    }

    /// Training: batch statistics (and an update of the running ones); evaluation: running ones.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let n = x.dim(0)?;
        if train && n > 1 {
            let stats = Arc::new(Mutex::new(None));
            let op = BatchNormTrain { eps: self.eps, stats: stats.clone() };
            let y = x.contiguous()?.apply_op3(
                &self.weight.contiguous()?,
                &self.bias.contiguous()?,
                op,
            )?;
            let (mean, var) =
                stats.lock().expect("batch-norm statistics").take().expect("forward ran");
            let dev = x.device();
            let c = mean.len();
            let mean = Tensor::from_vec(mean, c, dev)?.to_dtype(x.dtype())?;
            let unbiased = (Tensor::from_vec(var, c, dev)?.to_dtype(x.dtype())?
                * (n as f64 / (n as f64 - 1.0)))?;
            let m = self.momentum;
            self.running_mean
                .set(&((self.running_mean.as_tensor() * (1.0 - m))? + (mean * m)?)?)?;
            self.running_var
                .set(&((self.running_var.as_tensor() * (1.0 - m))? + (unbiased * m)?)?)?;
            Ok(y)
        } else {
            // One per-channel affine map, `x * scale + shift`; the running statistics are
            // constants (detached), so with constant weights no autograd graph is kept.
            let sd = (self.running_var.as_tensor().detach() + self.eps)?.sqrt()?;
            let scale = self.weight.broadcast_div(&sd)?;
            let shift = (&self.bias - (self.running_mean.as_tensor().detach() * &scale)?)?;
            x.broadcast_mul(&scale)?.broadcast_add(&shift)
        }
    }
}

/// `y = (x - mean) / sqrt(var + eps) * weight + bias` with the batch's statistics; the forward
/// leaves `(mean, var)` in `stats` for the running averages.
struct BatchNormTrain {
    eps: f64,
    stats: Arc<Mutex<Option<MeanVar>>>,
}

/// Per-channel batch mean and (biased) variance.
type MeanVar = (Vec<f64>, Vec<f64>);

/// Rows per parallel block; partial sums are added in block order (deterministic).
const ROWS: usize = 2048;

/// Per-channel sums of `f(row)` over all rows, in f64, in a fixed order.
fn channel_sums<T: WithDType>(x: &[T], c: usize, f: impl Fn(&[T], &mut [f64]) + Sync) -> Vec<f64> {
    let parts: Vec<Vec<f64>> = x
        .par_chunks(ROWS * c)
        .map(|block| {
            let mut acc = vec![0.0; c];
            for row in block.chunks_exact(c) {
                f(row, &mut acc);
            }
            acc
        })
        .collect();
    let mut total = vec![0.0; c];
    for p in parts {
        total.iter_mut().zip(p).for_each(|(t, v)| *t += v);
    }
    total
}

fn mean_var<T: WithDType>(x: &[T], c: usize) -> (Vec<f64>, Vec<f64>) {
    let n = (x.len() / c) as f64;
    let mean: Vec<f64> =
        channel_sums(x, c, |r, a| a.iter_mut().zip(r).for_each(|(a, v)| *a += v.to_f64()))
            .iter()
            .map(|s| s / n)
            .collect();
    let var = channel_sums(x, c, |r, a| {
        a.iter_mut().zip(r).zip(&mean).for_each(|((a, v), m)| {
            let d = v.to_f64() - m;
            *a += d * d
        })
    })
    .iter()
    .map(|s| s / n)
    .collect();
    (mean, var)
}

fn forward<T: WithDType>(
    x: &[T],
    w: &[T],
    b: &[T],
    c: usize,
    eps: f64,
) -> (Vec<T>, Vec<f64>, Vec<f64>) {
    let (mean, var) = mean_var(x, c);
    // y = x * scale + shift per channel.
    let scale: Vec<f64> = var.iter().zip(w).map(|(v, w)| w.to_f64() / (v + eps).sqrt()).collect();
    let shift: Vec<f64> =
        mean.iter().zip(&scale).zip(b).map(|((m, s), b)| b.to_f64() - m * s).collect();
    let (scale, shift): (Vec<T>, Vec<T>) = (
        scale.iter().map(|&v| T::from_f64(v)).collect(),
        shift.iter().map(|&v| T::from_f64(v)).collect(),
    );
    let mut y = vec![T::zero(); x.len()];
    y.par_chunks_mut(ROWS * c).zip(x.par_chunks(ROWS * c)).for_each(|(yb, xb)| {
        for (yr, xr) in yb.chunks_exact_mut(c).zip(xb.chunks_exact(c)) {
            for (((y, &x), &s), &t) in yr.iter_mut().zip(xr).zip(&scale).zip(&shift) {
                *y = x * s + t;
            }
        }
    });
    (y, mean, var)
}

/// `(dx, dweight, dbias)` of the training-mode batch norm.
fn backward<T: WithDType>(
    x: &[T],
    w: &[T],
    dy: &[T],
    c: usize,
    eps: f64,
) -> (Vec<T>, Vec<T>, Vec<T>) {
    let n = (x.len() / c) as f64;
    let (mean, var) = mean_var(x, c);
    let inv: Vec<f64> = var.iter().map(|v| 1.0 / (v + eps).sqrt()).collect();
    // sum(dy) and sum(dy * xhat) per channel, over row blocks of x and dy together.
    let parts: Vec<(Vec<f64>, Vec<f64>)> = x
        .par_chunks(ROWS * c)
        .zip(dy.par_chunks(ROWS * c))
        .map(|(xb, gb)| {
            let (mut sg, mut sgx) = (vec![0.0; c], vec![0.0; c]);
            for (xr, gr) in xb.chunks_exact(c).zip(gb.chunks_exact(c)) {
                for j in 0..c {
                    let g = gr[j].to_f64();
                    sg[j] += g;
                    sgx[j] += g * (xr[j].to_f64() - mean[j]) * inv[j];
                }
            }
            (sg, sgx)
        })
        .collect();
    let (mut sg, mut sgx) = (vec![0.0; c], vec![0.0; c]);
    for (a, b) in parts {
        sg.iter_mut().zip(a).for_each(|(s, v)| *s += v);
        sgx.iter_mut().zip(b).for_each(|(s, v)| *s += v);
    }
    // dx = w * inv * (dy - mean(dy) - xhat * mean(dy * xhat)), written as dy * a + x * b + c.
    let coef: Vec<[T; 3]> = (0..c)
        .map(|j| {
            let k = w[j].to_f64() * inv[j];
            let bx = -k * inv[j] * sgx[j] / n;
            [T::from_f64(k), T::from_f64(bx), T::from_f64(-k * sg[j] / n - bx * mean[j])]
        })
        .collect();
    let mut dx = vec![T::zero(); x.len()];
    dx.par_chunks_mut(ROWS * c).zip(x.par_chunks(ROWS * c).zip(dy.par_chunks(ROWS * c))).for_each(
        |(db, (xb, gb))| {
            for ((dr, xr), gr) in
                db.chunks_exact_mut(c).zip(xb.chunks_exact(c)).zip(gb.chunks_exact(c))
            {
                for j in 0..c {
                    let [a, b, k] = coef[j];
                    dr[j] = gr[j] * a + xr[j] * b + k;
                }
            }
        },
    );
    (
        dx,
        sgx.iter().map(|&v| T::from_f64(v)).collect(),
        sg.iter().map(|&v| T::from_f64(v)).collect(),
    )
}

impl CustomOp3 for BatchNormTrain {
    fn name(&self) -> &'static str {
        "batch-norm-train"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let dims = l1.dims();
        if dims.len() != 2 || l2.dims() != [dims[1]] || l3.dims() != [dims[1]] {
            candle_core::bail!(
                "batch-norm: x {dims:?}, weight {:?}, bias {:?}",
                l2.dims(),
                l3.dims()
            );
        }
        let c = dims[1];
        let (out, mean, var) = match (s1, s2, s3) {
            (CpuStorage::F32(_), CpuStorage::F32(_), CpuStorage::F32(_)) => {
                let (y, m, v) = forward::<f32>(
                    slice(OP, s1, l1)?,
                    slice(OP, s2, l2)?,
                    slice(OP, s3, l3)?,
                    c,
                    self.eps,
                );
                (CpuStorage::F32(y), m, v)
            }
            (CpuStorage::F64(_), CpuStorage::F64(_), CpuStorage::F64(_)) => {
                let (y, m, v) = forward::<f64>(
                    slice(OP, s1, l1)?,
                    slice(OP, s2, l2)?,
                    slice(OP, s3, l3)?,
                    c,
                    self.eps,
                );
                (CpuStorage::F64(y), m, v)
            }
            _ => candle_core::bail!("batch-norm supports f32 and f64 of one dtype"),
        };
        *self.stats.lock().expect("batch-norm statistics") = Some((mean, var));
        Ok((out, l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let dy = dy.contiguous()?;
        let c = w.elem_count();
        let dev = x.device();
        macro_rules! run {
            ($t:ty) => {{
                let (dx, dw, db) = with_slices::<$t, _, 3>(OP, [x, w, &dy], |[x, w, dy]| {
                    backward(x, w, dy, c, self.eps)
                })?;
                (
                    Tensor::from_vec(dx, x.shape(), dev)?,
                    Tensor::from_vec(dw, c, dev)?,
                    Tensor::from_vec(db, b.shape(), dev)?,
                )
            }};
        }
        let (dx, dw, db) = match x.dtype() {
            candle_core::DType::F32 => run!(f32),
            candle_core::DType::F64 => run!(f64),
            d => candle_core::bail!("batch-norm backward supports f32 and f64, got {d:?}"),
        };
        Ok((Some(dx), Some(dw), Some(db)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::check_gradient;
    use candle_core::{DType, Device, Tensor};
    use candle_nn::VarMap;

    fn composed(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
        let mean = x.mean_keepdim(0)?;
        let xc = x.broadcast_sub(&mean)?;
        let var = xc.sqr()?.mean_keepdim(0)?;
        xc.broadcast_div(&(var + 1e-5)?.sqrt()?)?.broadcast_mul(w)?.broadcast_add(b)
    }

    fn fused(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
        let op = BatchNormTrain { eps: 1e-5, stats: Arc::default() };
        x.apply_op3(w, b, op)
    }

    #[test]
    fn fused_matches_composed_forward_and_gradients() {
        let dev = Device::Cpu;
        // More rows than one parallel block, so the block partial sums are exercised.
        let x = Var::randn(1f64, 2.0, (5000, 3), &dev).unwrap();
        let w = Var::randn(1f64, 0.5, 3, &dev).unwrap();
        let b = Var::randn(0f64, 0.5, 3, &dev).unwrap();
        let r = crate::nn::seeded::randn(102, 0.0, 1.0, (5000, 3), candle_core::DType::F64);
        let run = |f: fn(&Tensor, &Tensor, &Tensor) -> Result<Tensor>| {
            let y = f(x.as_tensor(), w.as_tensor(), b.as_tensor()).unwrap();
            let g = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
            let v = |t: &Tensor| -> Vec<f64> { t.flatten_all().unwrap().to_vec1().unwrap() };
            (
                v(&y),
                v(g.get(x.as_tensor()).unwrap()),
                v(g.get(w.as_tensor()).unwrap()),
                v(g.get(b.as_tensor()).unwrap()),
            )
        };
        let (a, c) = (run(fused), run(composed));
        let close = |p: &[f64], q: &[f64], what: &str| {
            let e = p.iter().zip(q).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
            assert!(e < 1e-9, "{what}: max difference {e}");
        };
        close(&a.0, &c.0, "y");
        close(&a.1, &c.1, "dx");
        close(&a.2, &c.2, "dweight");
        close(&a.3, &c.3, "dbias");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        check_gradient(
            &[Shape::from((7, 3)), Shape::from(3), Shape::from(3)],
            |v| fused(&v[0], &v[1], &v[2]),
            4,
        );
        let vm = VarMap::new();
        let bn = BatchNorm::new(VarBuilder::from_varmap(&vm, DType::F64, &Device::Cpu), 3).unwrap();
        check_gradient(&[(7, 3)], |v| bn.forward(&v[0], true), 5);
    }

    #[test]
    fn train_normalises_and_updates_running_stats() {
        let vm = VarMap::new();
        let bn = BatchNorm::new(VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu), 4).unwrap();
        let x = crate::nn::seeded::randn(103, 0.0, 1.0, (500, 4), candle_core::DType::F32)
            .affine(3.0, 5.0)
            .unwrap();
        let y = bn.forward(&x, true).unwrap();
        let m: Vec<f32> = y.mean(0).unwrap().to_vec1().unwrap();
        assert!(m.iter().all(|m| m.abs() < 1e-4));
        let rm: Vec<f32> = bn.running_mean.as_tensor().to_vec1().unwrap();
        assert!(
            rm.iter().all(|v| (v - 0.5).abs() < 0.1),
            "running mean moved by momentum 0.1 towards 5: {rm:?}"
        );
        let rv: Vec<f32> = bn.running_var.as_tensor().to_vec1().unwrap();
        assert!(rv.iter().all(|v| (v - 1.8).abs() < 0.25), "running var moved towards 9: {rv:?}");
        // Evaluation uses the running statistics, so it does not centre the batch.
        let e: Vec<f32> = bn.forward(&x, false).unwrap().mean(0).unwrap().to_vec1().unwrap();
        assert!(e.iter().all(|v| *v > 1.0));
        // The training graph reaches weight and bias, and not the running statistics.
        let g = y.sqr().unwrap().sum_all().unwrap().backward().unwrap();
        assert!(g.get(&bn.weight).is_some() && g.get(&bn.bias).is_some());
        assert!(g.get(bn.running_mean.as_tensor()).is_none());
    }
}
