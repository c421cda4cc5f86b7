//! `y = x W^T + b` as one op with a hand-written backward. candle-nn's `Linear` runs as a
//! broadcast matmul plus a broadcast add whose backward passes (transposed batched matmuls and
//! reductions) took ten times the forward's time; here forward, `dx`, `dW` and `db` are each one
//! GEMM pass over row blocks. Weights are created by candle-nn (same names `weight`/`bias`, same
//! initialisation), so checkpoints are unchanged.

use super::matmul::{gemm, transpose};
use crate::nn::cpu::{slice, with_slices};
use candle_core::{CpuStorage, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor, WithDType};
use candle_nn::{Module, VarBuilder};
use rayon::prelude::*;

/// The op's name in errors.
const OP: &str = "linear";

/// A fully connected layer over the last dim; weight `[out, in]`, optional bias `[out]`.
#[derive(Debug, Clone)]
pub struct Linear {
    weight: Tensor,
    bias: Option<Tensor>,
}

/// `in_dim -> out_dim` with bias (candle-nn's initialisation and variable names).
pub fn linear(in_dim: usize, out_dim: usize, vb: VarBuilder) -> Result<Linear> {
    let l = candle_nn::linear(in_dim, out_dim, vb)?;
    Ok(Linear::new(l.weight().clone(), l.bias().cloned()))
}

/// `in_dim -> out_dim` without bias.
pub fn linear_no_bias(in_dim: usize, out_dim: usize, vb: VarBuilder) -> Result<Linear> {
    let l = candle_nn::linear_no_bias(in_dim, out_dim, vb)?;
    Ok(Linear::new(l.weight().clone(), None))
}

impl Linear {
    pub fn new(weight: Tensor, bias: Option<Tensor>) -> Self {
        Self { weight, bias }
    }

    pub fn weight(&self) -> &Tensor {
        &self.weight
    }

    pub fn bias(&self) -> Option<&Tensor> {
        self.bias.as_ref()
    }
}

impl Module for Linear {
    /// `x [..., in]` -> `[..., out]`.
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let dims = x.dims();
        let (&i, lead) = dims
            .split_last()
            .ok_or_else(|| candle_core::Error::msg("linear: input has no dims"))?;
        let (o, wi) = self.weight.dims2()?;
        if wi != i {
            candle_core::bail!("linear: input {dims:?} does not fit weight [{o}, {wi}]");
        }
        let x2 = x.reshape((lead.iter().product::<usize>(), i))?.contiguous()?;
        let w = self.weight.contiguous()?;
        let y = match &self.bias {
            Some(b) => x2.apply_op3(&w, &b.contiguous()?, LinearOp)?,
            None => x2.apply_op2(&w, LinearOp)?,
        };
        let mut out: Vec<usize> = lead.to_vec();
        out.push(o);
        y.reshape(out)
    }
}

struct LinearOp;

/// Rows per task: fixed by the sizes alone, so sums never depend on the thread count.
const ROWS: usize = 256;

fn forward<T: WithDType>(
    x: &[T],
    w: &[T],
    b: Option<&[T]>,
    n: usize,
    i: usize,
    o: usize,
) -> Vec<T> {
    let wt = transpose(w, o, i);
    let mut y = vec![T::zero(); n * o];
    y.par_chunks_mut(ROWS * o).zip(x.par_chunks(ROWS * i)).for_each(|(yb, xb)| {
        let rows = xb.len() / i;
        if let Some(b) = b {
            yb.chunks_exact_mut(o).for_each(|r| r.copy_from_slice(b));
        }
        gemm(rows, o, i, yb, xb, (i as isize, 1), &wt, (o as isize, 1), b.is_some(), T::one());
    });
    y
}

/// `(dx, dW, db)` for `dy [n, o]`.
fn backward<T: WithDType>(
    x: &[T],
    w: &[T],
    dy: &[T],
    n: usize,
    i: usize,
    o: usize,
) -> (Vec<T>, Vec<T>, Vec<T>) {
    let mut dx = vec![T::zero(); n * i];
    dx.par_chunks_mut(ROWS * i).zip(dy.par_chunks(ROWS * o)).for_each(|(dxb, gb)| {
        gemm(gb.len() / o, i, o, dxb, gb, (o as isize, 1), w, (i as isize, 1), false, T::one());
    });
    // dW = dy^T x and db = column sums of dy, as partial sums over fixed row chunks added in order.
    let chunk = n.div_ceil(16).max(ROWS);
    let parts: Vec<(Vec<T>, Vec<T>)> = dy
        .par_chunks(chunk * o)
        .zip(x.par_chunks(chunk * i))
        .map(|(gb, xb)| {
            let rows = gb.len() / o;
            let mut dw = vec![T::zero(); o * i];
            gemm(o, i, rows, &mut dw, gb, (1, o as isize), xb, (i as isize, 1), false, T::one());
            let mut db = vec![T::zero(); o];
            for r in gb.chunks_exact(o) {
                db.iter_mut().zip(r).for_each(|(d, &g)| *d += g);
            }
            (dw, db)
        })
        .collect();
    let (mut dw, mut db) = (vec![T::zero(); o * i], vec![T::zero(); o]);
    for (pw, pb) in parts {
        dw.iter_mut().zip(pw).for_each(|(d, s)| *d += s);
        db.iter_mut().zip(pb).for_each(|(d, s)| *d += s);
    }
    (dx, dw, db)
}

impl LinearOp {
    fn dims(x: &[usize], w: &[usize]) -> Result<(usize, usize, usize)> {
        match (x, w) {
            ([n, i], [o, wi]) if i == wi => Ok((*n, *i, *o)),
            _ => candle_core::bail!("linear: input {x:?} does not fit weight {w:?}"),
        }
    }

    fn fwd(
        &self,
        x: (&CpuStorage, &Layout),
        w: (&CpuStorage, &Layout),
        b: Option<(&CpuStorage, &Layout)>,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, i, o) = Self::dims(x.1.dims(), w.1.dims())?;
        if let Some((_, lb)) = b {
            if lb.dims() != [o] {
                candle_core::bail!("linear: bias {:?} must be [{o}]", lb.dims());
            }
        }
        let y = match (x.0, w.0) {
            (CpuStorage::F32(_), CpuStorage::F32(_)) => {
                let b = b.map(|(s, l)| slice::<f32>(OP, s, l)).transpose()?;
                CpuStorage::F32(forward(slice(OP, x.0, x.1)?, slice(OP, w.0, w.1)?, b, n, i, o))
            }
            (CpuStorage::F64(_), CpuStorage::F64(_)) => {
                let b = b.map(|(s, l)| slice::<f64>(OP, s, l)).transpose()?;
                CpuStorage::F64(forward(slice(OP, x.0, x.1)?, slice(OP, w.0, w.1)?, b, n, i, o))
            }
            _ => candle_core::bail!("linear supports f32 and f64 of one dtype"),
        };
        Ok((y, Shape::from((n, o))))
    }

    fn bwd(&self, x: &Tensor, w: &Tensor, dy: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        let (n, i, o) = Self::dims(x.dims(), w.dims())?;
        let dy = dy.contiguous()?;
        let dev = x.device();
        macro_rules! run {
            ($t:ty) => {{
                let (dx, dw, db) = with_slices::<$t, _, 3>(OP, [x, w, &dy], |[x, w, dy]| {
                    backward::<$t>(x, w, dy, n, i, o)
                })?;
                (
                    Tensor::from_vec(dx, (n, i), dev)?,
                    Tensor::from_vec(dw, (o, i), dev)?,
                    Tensor::from_vec(db, o, dev)?,
                )
            }};
        }
        Ok(match x.dtype() {
            candle_core::DType::F32 => run!(f32),
            candle_core::DType::F64 => run!(f64),
            d => candle_core::bail!("linear backward supports f32 and f64, got {d:?}"),
        })
    }
}

impl CustomOp2 for LinearOp {
    fn name(&self) -> &'static str {
        "linear"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        self.fwd((s1, l1), (s2, l2), None)
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (dx, dw, _) = LinearOp::bwd(self, x, w, dy)?;
        Ok((Some(dx), Some(dw)))
    }
}

impl CustomOp3 for LinearOp {
    fn name(&self) -> &'static str {
        "linear"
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
        self.fwd((s1, l1), (s2, l2), Some((s3, l3)))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _b: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (dx, dw, db) = LinearOp::bwd(self, x, w, dy)?;
        Ok((Some(dx), Some(dw), Some(db)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::check_gradient;
    use candle_core::{DType, Device, Var};
    use candle_nn::VarMap;

    #[test]
    fn matches_candle_nn_linear_forward_and_gradients() {
        // 700 rows: several row blocks and gradient chunks; 3-D input.
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let vb = VarBuilder::from_varmap(&vm, DType::F64, &dev);
        let ours = linear(6, 5, vb.pp("l")).unwrap();
        let theirs = candle_nn::Linear::new(ours.weight().clone(), ours.bias().cloned());
        let x = Var::randn(0f64, 1.0, (2, 350, 6), &dev).unwrap();
        let r = crate::nn::seeded::randn(104, 0.0, 1.0, (2, 350, 5), candle_core::DType::F64);
        let run = |m: &dyn Module| {
            let y = m.forward(x.as_tensor()).unwrap();
            let g = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
            let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f64>().unwrap();
            let mut out = vec![flat(&y), flat(g.get(x.as_tensor()).unwrap())];
            for var in vm.all_vars() {
                out.push(flat(g.get(var.as_tensor()).expect("every parameter gets a gradient")));
            }
            out
        };
        let (a, b) = (run(&ours), run(&theirs));
        for (u, v) in a.iter().zip(&b) {
            let e = u.iter().zip(v).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
            assert!(e < 1e-10, "difference {e}");
        }
    }

    #[test]
    fn gradients_match_finite_differences_with_and_without_bias() {
        let shapes = [Shape::from((9, 4)), Shape::from((3, 4)), Shape::from(3)];
        check_gradient(
            &shapes,
            |t| Linear::new(t[1].clone(), Some(t[2].clone())).forward(&t[0]),
            7,
        );
        check_gradient(&shapes[..2], |t| Linear::new(t[1].clone(), None).forward(&t[0]), 8);
    }
}
