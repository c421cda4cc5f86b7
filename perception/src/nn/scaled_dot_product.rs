//! Scaled dot-product attention `softmax(q k^T / sqrt(d) + bias) v` as one op: query blocks of
//! 64 rows keep their score block in cache. When the inputs track gradients, the forward keeps
//! the `[B, H, Lq, Lk]` probabilities for the backward (up to [`SAVE_BUDGET`] values; above it
//! the backward recomputes them block by block, the same bits). candle-nn's `sdpa` has no
//! backward.

use super::fast_exp::FastExp;
use super::matmul::{gemm, transpose};
use crate::nn::cpu::{slice, with_slices};
use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor, WithDType};
use rayon::prelude::*;
use std::any::Any;
use std::sync::{Arc, Mutex};

/// The op's name in errors.
const OP: &str = "attention";

/// Query rows per block.
const BLOCK: usize = 64;

/// At most this many probabilities (`B * H * Lq * Lk`) are kept from the forward for the
/// backward (256 MB in f32); a larger attention recomputes them in the backward.
pub const SAVE_BUDGET: usize = 1 << 26;

/// `q [B, H, Lq, D]`, `k`/`v [B, H, Lk, D]` -> `[B, H, Lq, D]`. `key_bias` (`[B, Lk]`, e.g. 0 or
/// -inf for padded keys) is added to every score of its batch entry; it gets no gradient.
pub fn scaled_dot_product_attention(
    q: &Tensor,
    k: &Tensor,
    v: &Tensor,
    key_bias: Option<&Tensor>,
) -> Result<Tensor> {
    attention_with_budget(q, k, v, key_bias, SAVE_BUDGET)
}

/// `scaled_dot_product_attention` keeping the probabilities for the backward only up to
/// `budget` values.
fn attention_with_budget(
    q: &Tensor,
    k: &Tensor,
    v: &Tensor,
    key_bias: Option<&Tensor>,
    budget: usize,
) -> Result<Tensor> {
    let (b, h, lq, _) = q.dims4()?;
    let lk = k.dim(2)?;
    let tracked = q.track_op() || k.track_op() || v.track_op();
    let save = tracked && b * h * lq * lk <= budget;
    let bias = match key_bias {
        Some(t) => {
            if t.dims() != [b, lk] {
                candle_core::bail!("attention key bias must be [{b}, {lk}], got {:?}", t.dims());
            }
            Some(Arc::new(t.to_dtype(candle_core::DType::F64)?.flatten_all()?.to_vec1::<f64>()?))
        }
        None => None,
    };
    let op = Sdpa { bias, save, saved: Mutex::new(None) };
    q.contiguous()?.apply_op3(&k.contiguous()?, &v.contiguous()?, op)
}

struct Sdpa {
    bias: Option<Arc<Vec<f64>>>,
    /// Whether the forward keeps its probabilities for the backward.
    save: bool,
    /// The forward's probabilities, `Vec<T>` of `[B, H, Lq, Lk]`, when `save`.
    saved: Mutex<Option<Box<dyn Any + Send + Sync>>>,
}

#[derive(Clone, Copy)]
struct Dims {
    b: usize,
    h: usize,
    lq: usize,
    lk: usize,
    d: usize,
}

impl Sdpa {
    fn dims(&self, q: &[usize], k: &[usize], v: &[usize]) -> Result<Dims> {
        let ok =
            q.len() == 4 && k.len() == 4 && k == v && q[0] == k[0] && q[1] == k[1] && q[3] == k[3];
        if !ok {
            candle_core::bail!(
                "attention: q {q:?}, k {k:?}, v {v:?} must be [B, H, L, D] with equal B, H, D"
            );
        }
        Ok(Dims { b: q[0], h: q[1], lq: q[2], lk: k[2], d: q[3] })
    }

    /// Probabilities `p [rows, Lk]` of query rows `q_rows` of head `bh` (scores, bias, softmax);
    /// `kt` is the head's keys transposed, `[D, Lk]`.
    fn probabilities<T: WithDType + num_traits::Float + FastExp>(
        &self,
        dm: Dims,
        bh: usize,
        q_rows: &[T],
        kt: &[T],
        p: &mut [T],
    ) {
        let (lk, d) = (dm.lk, dm.d);
        let rows = q_rows.len() / d;
        let scale = T::from_f64(1.0 / (d as f64).sqrt());
        gemm(rows, lk, d, p, q_rows, (d as isize, 1), kt, (lk as isize, 1), false, scale);
        let bias = self.bias.as_ref().map(|b| &b[(bh / dm.h) * lk..(bh / dm.h + 1) * lk]);
        for row in p[..rows * lk].chunks_exact_mut(lk) {
            if let Some(bias) = bias {
                row.iter_mut().zip(bias).for_each(|(s, &b)| *s += T::from_f64(b));
            }
            T::softmax_row(row);
        }
    }

    fn forward<T: WithDType + num_traits::Float + FastExp>(
        &self,
        dm: Dims,
        q: &[T],
        k: &[T],
        v: &[T],
    ) -> Vec<T> {
        let Dims { lq, lk, d, .. } = dm;
        let nh = dm.b * dm.h;
        let mut out = vec![T::zero(); nh * lq * d];
        let mut saved = vec![T::zero(); if self.save { nh * lq * lk } else { 0 }];
        let p_heads: Vec<Option<&mut [T]>> = if self.save {
            saved.chunks_mut(lq * lk).map(Some).collect()
        } else {
            (0..nh).map(|_| None).collect()
        };
        // Each head's query rows are split into blocks; every block writes its own output rows
        // (and its own rows of the kept probabilities).
        let heads: Vec<_> = out.chunks_mut(lq * d).zip(p_heads).enumerate().collect();
        heads.into_par_iter().for_each(|(bh, (o_head, p_head))| {
            let (qh, kh, vh) = (
                &q[bh * lq * d..(bh + 1) * lq * d],
                &k[bh * lk * d..(bh + 1) * lk * d],
                &v[bh * lk * d..(bh + 1) * lk * d],
            );
            let kt = transpose(kh, lk, d);
            let block = |p: &mut [T], o: &mut [T], qb: &[T]| {
                let rows = qb.len() / d;
                self.probabilities(dm, bh, qb, &kt, p);
                gemm(rows, d, lk, o, p, (lk as isize, 1), vh, (d as isize, 1), false, T::one());
            };
            let blocks = o_head.par_chunks_mut(BLOCK * d).zip(qh.par_chunks(BLOCK * d));
            match p_head {
                Some(ph) => blocks
                    .zip(ph.par_chunks_mut(BLOCK * lk))
                    .for_each(|((o, qb), p)| block(p, o, qb)),
                None => blocks
                    .for_each_init(|| vec![T::zero(); BLOCK * lk], |p, (o, qb)| block(p, o, qb)),
            }
        });
        if self.save {
            *self.saved.lock().expect("attention's saved probabilities") = Some(Box::new(saved));
        }
        out
    }

    /// `(dq, dk, dv)`; heads run in parallel, query blocks of a head in order (dk, dv sum over them).
    fn backward<T: WithDType + num_traits::Float + FastExp>(
        &self,
        dm: Dims,
        q: &[T],
        k: &[T],
        v: &[T],
        go: &[T],
    ) -> (Vec<T>, Vec<T>, Vec<T>) {
        let Dims { lq, lk, d, .. } = dm;
        let scale = T::from_f64(1.0 / (d as f64).sqrt());
        let nh = dm.b * dm.h;
        let mut dq = vec![T::zero(); nh * lq * d];
        let mut dk = vec![T::zero(); nh * lk * d];
        let mut dv = vec![T::zero(); nh * lk * d];
        let guard = self.saved.lock().expect("attention's saved probabilities");
        let saved: Option<&[T]> =
            guard.as_ref().and_then(|s| s.downcast_ref::<Vec<T>>()).map(|v| v.as_slice());
        dq.par_chunks_mut(lq * d)
            .zip(dk.par_chunks_mut(lk * d).zip(dv.par_chunks_mut(lk * d)))
            .enumerate()
            .for_each(|(bh, (dqh, (dkh, dvh)))| {
                let (qh, kh, vh, gh) = (
                    &q[bh * lq * d..(bh + 1) * lq * d],
                    &k[bh * lk * d..(bh + 1) * lk * d],
                    &v[bh * lk * d..(bh + 1) * lk * d],
                    &go[bh * lq * d..(bh + 1) * lq * d],
                );
                let kt = if saved.is_some() { Vec::new() } else { transpose(kh, lk, d) };
                let vt = transpose(vh, lk, d);
                let mut scratch = vec![T::zero(); if saved.is_some() { 0 } else { BLOCK * lk }];
                let mut dp = vec![T::zero(); BLOCK * lk];
                for (blk, ((qb, gb), dqb)) in qh
                    .chunks(BLOCK * d)
                    .zip(gh.chunks(BLOCK * d))
                    .zip(dqh.chunks_mut(BLOCK * d))
                    .enumerate()
                {
                    let rows = qb.len() / d;
                    let p: &[T] = match saved {
                        Some(s) => {
                            let at = bh * lq * lk + blk * BLOCK * lk;
                            &s[at..at + rows * lk]
                        }
                        None => {
                            self.probabilities(dm, bh, qb, &kt, &mut scratch);
                            &scratch[..rows * lk]
                        }
                    };
                    // dP = dO V^T; dS = P * (dP - rowsum(P * dP)).
                    gemm(
                        rows,
                        lk,
                        d,
                        &mut dp,
                        gb,
                        (d as isize, 1),
                        &vt,
                        (lk as isize, 1),
                        false,
                        T::one(),
                    );
                    for (pr, dr) in p.chunks_exact(lk).zip(dp[..rows * lk].chunks_exact_mut(lk)) {
                        let dot = pr.iter().zip(dr.iter()).fold(T::zero(), |a, (&p, &g)| a + p * g);
                        dr.iter_mut().zip(pr).for_each(|(g, &p)| *g = p * (*g - dot));
                    }
                    let first = blk == 0;
                    // dV += P^T dO, dQ = scale dS K, dK += scale dS^T Q.
                    gemm(
                        lk,
                        d,
                        rows,
                        dvh,
                        p,
                        (1, lk as isize),
                        gb,
                        (d as isize, 1),
                        !first,
                        T::one(),
                    );
                    gemm(
                        rows,
                        d,
                        lk,
                        dqb,
                        &dp,
                        (lk as isize, 1),
                        kh,
                        (d as isize, 1),
                        false,
                        scale,
                    );
                    gemm(
                        lk,
                        d,
                        rows,
                        dkh,
                        &dp,
                        (1, lk as isize),
                        qb,
                        (d as isize, 1),
                        !first,
                        scale,
                    );
                }
            });
        (dq, dk, dv)
    }
}

impl CustomOp3 for Sdpa {
    fn name(&self) -> &'static str {
        "scaled-dot-product-attention"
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
        let dm = self.dims(l1.dims(), l2.dims(), l3.dims())?;
        let out = match (s1, s2, s3) {
            (CpuStorage::F32(_), CpuStorage::F32(_), CpuStorage::F32(_)) => CpuStorage::F32(
                self.forward::<f32>(dm, slice(OP, s1, l1)?, slice(OP, s2, l2)?, slice(OP, s3, l3)?),
            ),
            (CpuStorage::F64(_), CpuStorage::F64(_), CpuStorage::F64(_)) => CpuStorage::F64(
                self.forward::<f64>(dm, slice(OP, s1, l1)?, slice(OP, s2, l2)?, slice(OP, s3, l3)?),
            ),
            _ => candle_core::bail!("attention supports f32 and f64 of one dtype"),
        };
        Ok((out, l1.shape().clone()))
    }

    fn bwd(
        &self,
        q: &Tensor,
        k: &Tensor,
        v: &Tensor,
        _res: &Tensor,
        g: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let dm = self.dims(q.dims(), k.dims(), v.dims())?;
        let g = g.contiguous()?;
        let dev = q.device();
        macro_rules! run {
            ($t:ty) => {{
                let (dq, dk, dv) = with_slices::<$t, _, 4>(OP, [q, k, v, &g], |[q, k, v, g]| {
                    self.backward::<$t>(dm, q, k, v, g)
                })?;
                (
                    Tensor::from_vec(dq, q.shape(), dev)?,
                    Tensor::from_vec(dk, k.shape(), dev)?,
                    Tensor::from_vec(dv, v.shape(), dev)?,
                )
            }};
        }
        let (dq, dk, dv) = match q.dtype() {
            candle_core::DType::F32 => run!(f32),
            candle_core::DType::F64 => run!(f64),
            d => candle_core::bail!("attention backward supports f32 and f64, got {d:?}"),
        };
        Ok((Some(dq), Some(dk), Some(dv)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::check_gradient;
    use crate::nn::softmax_last_dim;
    use candle_core::{Device, Shape};

    fn composed(q: &Tensor, k: &Tensor, v: &Tensor, bias: Option<&Tensor>) -> Result<Tensor> {
        let d = q.dim(3)? as f64;
        let mut s = (q.matmul(&k.transpose(2, 3)?.contiguous()?)? / d.sqrt())?;
        if let Some(b) = bias {
            s = s.broadcast_add(&b.unsqueeze(1)?.unsqueeze(1)?)?;
        }
        softmax_last_dim(&s)?.matmul(v)
    }

    #[test]
    fn matches_composed_attention_with_bias_and_blocks() {
        let dev = Device::Cpu;
        // 150 queries: two full blocks and a partial one.
        let q = crate::nn::seeded::randn(108, 0.0, 1.0, (2, 3, 150, 8), candle_core::DType::F64);
        let k = crate::nn::seeded::randn(109, 0.0, 1.0, (2, 3, 40, 8), candle_core::DType::F64);
        let v = crate::nn::seeded::randn(110, 0.0, 1.0, (2, 3, 40, 8), candle_core::DType::F64);
        let mut b = vec![0f64; 80];
        b[70..].iter_mut().for_each(|x| *x = f64::NEG_INFINITY);
        let bias = Tensor::from_vec(b, (2, 40), &dev).unwrap();
        for bias in [None, Some(&bias)] {
            let a = scaled_dot_product_attention(&q, &k, &v, bias).unwrap();
            let c = composed(&q, &k, &v, bias).unwrap();
            let e: f64 = (a - c)
                .unwrap()
                .abs()
                .unwrap()
                .flatten_all()
                .unwrap()
                .max(0)
                .unwrap()
                .to_scalar()
                .unwrap();
            assert!(e < 1e-12, "max difference {e}");
        }
    }

    #[test]
    fn gradients_match_finite_differences_and_the_composed_graph() {
        let shapes =
            [Shape::from((1, 2, 70, 4)), Shape::from((1, 2, 9, 4)), Shape::from((1, 2, 9, 4))];
        check_gradient(&shapes, |t| scaled_dot_product_attention(&t[0], &t[1], &t[2], None), 6);
        let dev = Device::Cpu;
        let vars: Vec<candle_core::Var> =
            shapes.iter().map(|s| candle_core::Var::randn(0f64, 1.0, s, &dev).unwrap()).collect();
        let r = crate::nn::seeded::randn(111, 0.0, 1.0, (1, 2, 70, 4), candle_core::DType::F64);
        let grads = |f: &dyn Fn(&Tensor, &Tensor, &Tensor) -> Result<Tensor>| {
            let y = f(vars[0].as_tensor(), vars[1].as_tensor(), vars[2].as_tensor()).unwrap();
            let g = (y * &r).unwrap().sum_all().unwrap().backward().unwrap();
            vars.iter()
                .map(|v| {
                    g.get(v.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f64>().unwrap()
                })
                .collect::<Vec<_>>()
        };
        let a = grads(&|q, k, v| scaled_dot_product_attention(q, k, v, None));
        let c = grads(&|q, k, v| composed(q, k, v, None));
        for (x, y) in a.iter().zip(&c) {
            let e = x.iter().zip(y).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            assert!(e < 1e-10, "gradient difference {e}");
        }
    }

    /// The backward on the forward's kept probabilities gives the bits of the backward that
    /// recomputes them (a budget of 0 keeps none), with a key bias and a partial block.
    #[test]
    fn kept_and_recomputed_probabilities_give_the_same_gradients() {
        let dev = Device::Cpu;
        let var = |seed, shape: (usize, usize, usize, usize)| {
            let t = crate::nn::seeded::randn(seed, 0.0, 1.0, shape, candle_core::DType::F32);
            candle_core::Var::from_tensor(&t).unwrap()
        };
        let (q, k, v) =
            (var(112, (1, 2, 100, 8)), var(113, (1, 2, 30, 8)), var(114, (1, 2, 30, 8)));
        let mut b = vec![0f32; 30];
        b[25..].iter_mut().for_each(|x| *x = f32::NEG_INFINITY);
        let bias = Tensor::from_vec(b, (1, 30), &dev).unwrap();
        let r = crate::nn::seeded::randn(115, 0.0, 1.0, (1, 2, 100, 8), candle_core::DType::F32);
        let bits = |budget| {
            let y = attention_with_budget(
                q.as_tensor(),
                k.as_tensor(),
                v.as_tensor(),
                Some(&bias),
                budget,
            )
            .unwrap();
            let g = (y * &r).unwrap().sum_all().unwrap().backward().unwrap();
            [&q, &k, &v]
                .iter()
                .flat_map(|x| {
                    let t = g.get(x.as_tensor()).unwrap().flatten_all().unwrap();
                    t.to_vec1::<f32>().unwrap().into_iter().map(f32::to_bits)
                })
                .collect::<Vec<u32>>()
        };
        let (kept, recomputed) = (bits(SAVE_BUDGET), bits(0));
        assert!(kept.iter().any(|&b| b != 0));
        assert_eq!(kept, recomputed);
        // What the forward keeps are the probabilities: each row sums to 1 over the keys the
        // bias leaves (none without `save`).
        let dm = Dims { b: 1, h: 2, lq: 100, lk: 30, d: 8 };
        let raw = |x: &candle_core::Var| x.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let (qs, ks, vs) = (raw(&q), raw(&k), raw(&v));
        for save in [true, false] {
            let bias = Some(Arc::new([vec![0.0; 25], vec![f64::NEG_INFINITY; 5]].concat()));
            let op = Sdpa { bias, save, saved: Mutex::new(None) };
            op.forward::<f32>(dm, &qs, &ks, &vs);
            let saved = op.saved.lock().unwrap();
            let Some(p) = saved.as_ref().and_then(|s| s.downcast_ref::<Vec<f32>>()) else {
                assert!(!save, "nothing kept");
                continue;
            };
            assert!(save && p.len() == 2 * 100 * 30);
            for row in p.chunks_exact(30) {
                assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-5);
                assert!(row[25..].iter().all(|&x| x < 1e-6), "{:?}", &row[25..]);
            }
        }
    }
}
