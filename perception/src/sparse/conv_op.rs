//! The fused sparse convolution: one candle op, `y = sum_k scatter(gather(x, in_k) W[k], out_k)`,
//! with a hand-written backward (same gather-GEMM-scatter per offset). Offsets are dealt to a
//! fixed number of groups that run in parallel, each summing into its own buffer; the buffers are
//! added in group order, so results are bit-identical whatever the thread count. The weight
//! gradient of an offset is computed whole by its group.

use super::maps::KernelMap;
use candle_core::{CpuStorage, CustomOp2, DType, Layout, Result, Shape, Tensor, WithDType};
use rayon::prelude::*;
use std::sync::Arc;

/// Rows gathered per GEMM: the gather and product blocks (2 x 1024 x 64 x 4 B) stay in L2.
const CHUNK: usize = 1024;

/// Element types the kernels run on (f32 for training, f64 for gradient checks).
pub(crate) trait Elem: WithDType + Send + Sync {}
impl Elem for f32 {}
impl Elem for f64 {}

/// `features [N_in, C_in]` x `weight [K, C_in, C_out]` -> `[N_out, C_out]` along `map`.
pub fn sparse_conv(features: &Tensor, weight: &Tensor, map: Arc<KernelMap>) -> Result<Tensor> {
    features.contiguous()?.apply_op2(&weight.contiguous()?, SparseConvOp { map })
}

struct SparseConvOp {
    map: Arc<KernelMap>,
}

impl SparseConvOp {
    fn check(&self, x: &[usize], w: &[usize]) -> Result<(usize, usize)> {
        let ok = x.len() == 2 && w.len() == 3 && x[0] == self.map.n_in && w[0] == self.map.volume() && w[1] == x[1];
        if !ok {
            candle_core::bail!(
                "sparse-conv: features {x:?} and weight {w:?} do not fit a map of {} inputs and {} offsets",
                self.map.n_in,
                self.map.volume()
            );
        }
        Ok((w[1], w[2]))
    }
}

fn contiguous_slice<'a, T: WithDType>(s: &'a CpuStorage, l: &Layout) -> Result<&'a [T]> {
    let (a, b) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::msg("sparse-conv needs contiguous inputs"))?;
    Ok(&s.as_slice::<T>()?[a..b])
}

impl CustomOp2 for SparseConvOp {
    fn name(&self) -> &'static str {
        "sparse-conv"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (cin, cout) = self.check(l1.dims(), l2.dims())?;
        let shape = Shape::from((self.map.n_out, cout));
        let out = match (s1, s2) {
            (CpuStorage::F32(_), CpuStorage::F32(_)) => CpuStorage::F32(forward::<f32>(
                &self.map,
                contiguous_slice(s1, l1)?,
                contiguous_slice(s2, l2)?,
                cin,
                cout,
            )),
            (CpuStorage::F64(_), CpuStorage::F64(_)) => CpuStorage::F64(forward::<f64>(
                &self.map,
                contiguous_slice(s1, l1)?,
                contiguous_slice(s2, l2)?,
                cin,
                cout,
            )),
            _ => candle_core::bail!("sparse-conv supports f32 and f64 of one dtype, got {:?}/{:?}", candle_core::backend::BackendStorage::dtype(s1), candle_core::backend::BackendStorage::dtype(s2)),
        };
        Ok((out, shape))
    }

    fn bwd(&self, x: &Tensor, w: &Tensor, _res: &Tensor, dy: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (cin, cout) = self.check(x.dims(), w.dims())?;
        let dy = dy.contiguous()?;
        let (dx, dw) = match x.dtype() {
            DType::F32 => {
                let (dx, dw) = with_slices::<f32, _>(x, w, &dy, |x, w, dy| backward(&self.map, x, w, dy, cin, cout))?;
                (Tensor::from_vec(dx, x.shape(), x.device())?, Tensor::from_vec(dw, w.shape(), w.device())?)
            }
            DType::F64 => {
                let (dx, dw) = with_slices::<f64, _>(x, w, &dy, |x, w, dy| backward(&self.map, x, w, dy, cin, cout))?;
                (Tensor::from_vec(dx, x.shape(), x.device())?, Tensor::from_vec(dw, w.shape(), w.device())?)
            }
            d => candle_core::bail!("sparse-conv backward supports f32 and f64, got {d:?}"),
        };
        Ok((Some(dx), Some(dw)))
    }
}

fn with_slices<T: WithDType, R>(a: &Tensor, b: &Tensor, c: &Tensor, f: impl FnOnce(&[T], &[T], &[T]) -> R) -> Result<R> {
    let (sa, la) = a.storage_and_layout();
    let (sb, lb) = b.storage_and_layout();
    let (sc, lc) = c.storage_and_layout();
    match (&*sa, &*sb, &*sc) {
        (candle_core::Storage::Cpu(sa), candle_core::Storage::Cpu(sb), candle_core::Storage::Cpu(sc)) => {
            Ok(f(contiguous_slice(sa, la)?, contiguous_slice(sb, lb)?, contiguous_slice(sc, lc)?))
        }
        _ => candle_core::bail!("sparse-conv runs on the CPU only"),
    }
}

/// Partial sums per conv: a fixed number, so the summation order (and the result, to the bit)
/// does not depend on the thread count or on scheduling.
const GROUPS: usize = 4;

/// Offsets split into `GROUPS` lists of similar pair counts (largest first, each to the lightest
/// group), in a fixed order.
fn schedule(map: &KernelMap) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..map.volume()).filter(|&k| !map.pairs(k).0.is_empty()).collect();
    order.sort_by_key(|&k| (std::cmp::Reverse(map.pairs(k).0.len()), k));
    let mut groups = vec![(0usize, Vec::new()); GROUPS];
    for k in order {
        let g = (0..GROUPS).min_by_key(|&g| (groups[g].0, g)).expect("GROUPS > 0");
        groups[g].0 += map.pairs(k).0.len();
        groups[g].1.push(k);
    }
    groups.into_iter().map(|(_, ks)| ks).filter(|ks| !ks.is_empty()).collect()
}

/// Runs `work(k, state)` for the offsets of each group in order, one state per group (groups
/// run in parallel); returns the states in group order.
fn per_group<S: Send>(groups: &[Vec<usize>], init: impl Fn() -> S + Sync, work: impl Fn(usize, &mut S) + Sync) -> Vec<S> {
    groups
        .par_iter()
        .map(|ks| {
            let mut state = init();
            for &k in ks {
                work(k, &mut state);
            }
            state
        })
        .collect()
}

/// Sums the partial results in a fixed order.
fn reduce<T: Elem>(mut parts: Vec<Vec<T>>, len: usize) -> Vec<T> {
    if parts.is_empty() {
        return vec![T::zero(); len];
    }
    let mut total = parts.remove(0);
    total.par_chunks_mut(4096).enumerate().for_each(|(c, dst)| {
        for p in &parts {
            let n = dst.len();
            for (d, s) in dst.iter_mut().zip(&p[c * 4096..c * 4096 + n]) {
                *d += *s;
            }
        }
    });
    total
}

fn gather<T: Copy>(src: &[T], width: usize, rows: &[u32], dst: &mut [T]) {
    for (d, &r) in dst.chunks_exact_mut(width).zip(rows) {
        let r = r as usize;
        d.copy_from_slice(&src[r * width..(r + 1) * width]);
    }
}

/// `dst[rows[i]] += src[i]` row by row, with AVX2 when the CPU has it.
fn scatter_add<T: Elem>(dst: &mut [T], width: usize, rows: &[u32], src: &[T]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports the feature the function is compiled for.
        return unsafe { scatter_add_avx2(dst, width, rows, src) };
    }
    scatter_add_generic(dst, width, rows, src)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scatter_add_avx2<T: Elem>(dst: &mut [T], width: usize, rows: &[u32], src: &[T]) {
    scatter_add_generic(dst, width, rows, src)
}

#[inline(always)]
fn scatter_add_generic<T: Elem>(dst: &mut [T], width: usize, rows: &[u32], src: &[T]) {
    for (s, &r) in src.chunks_exact(width).zip(rows) {
        let r = r as usize;
        for (d, v) in dst[r * width..(r + 1) * width].iter_mut().zip(s) {
            *d += *v;
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn gemm<T: Elem>(m: usize, n: usize, k: usize, c: &mut [T], a: &[T], sa: (isize, isize), b: &[T], sb: (isize, isize), acc: bool) {
    crate::nn::matmul::gemm(m, n, k, c, a, sa, b, sb, acc, T::one());
}

pub(crate) fn forward<T: Elem>(map: &KernelMap, x: &[T], w: &[T], cin: usize, cout: usize) -> Vec<T> {
    let len = map.n_out * cout;
    let parts = per_group(
        &schedule(map),
        || (vec![T::zero(); len], vec![T::zero(); CHUNK * cin], vec![T::zero(); CHUNK * cout]),
        |k, (acc, g, o)| {
            let wk = &w[k * cin * cout..(k + 1) * cin * cout];
            let row = (cin as isize, 1);
            if map.is_identity(k) {
                gemm(map.n_out, cout, cin, acc, x, row, wk, (cout as isize, 1), true);
                return;
            }
            let (ins, outs) = map.pairs(k);
            for (ic, oc) in ins.chunks(CHUNK).zip(outs.chunks(CHUNK)) {
                let m = ic.len();
                gather(x, cin, ic, &mut g[..m * cin]);
                gemm(m, cout, cin, o, g, row, wk, (cout as isize, 1), false);
                scatter_add(acc, cout, oc, &o[..m * cout]);
            }
        },
    );
    reduce(parts.into_iter().map(|p| p.0).collect(), len)
}

pub(crate) fn backward<T: Elem>(map: &KernelMap, x: &[T], w: &[T], dy: &[T], cin: usize, cout: usize) -> (Vec<T>, Vec<T>) {
    let len = map.n_in * cin;
    let ksize = cin * cout;
    struct State<T> {
        dx: Vec<T>,
        dw: Vec<(usize, Vec<T>)>,
        gx: Vec<T>,
        gy: Vec<T>,
        gdx: Vec<T>,
    }
    let parts = per_group(
        &schedule(map),
        || State {
            dx: vec![T::zero(); len],
            dw: Vec::new(),
            gx: vec![T::zero(); CHUNK * cin],
            gy: vec![T::zero(); CHUNK * cout],
            gdx: vec![T::zero(); CHUNK * cin],
        },
        |k, s| {
            let wk = &w[k * ksize..(k + 1) * ksize];
            // W^T copied row-major (gemm runs at half speed on a column-major rhs here); X^T as
            // (cin x m) by swapped strides.
            let mut wtk = vec![T::zero(); ksize];
            for (a, row) in wk.chunks_exact(cout).enumerate() {
                for (b, &v) in row.iter().enumerate() {
                    wtk[b * cin + a] = v;
                }
            }
            let wt = (cin as isize, 1);
            let mut dwk = vec![T::zero(); ksize];
            if map.is_identity(k) {
                let n = map.n_in;
                gemm(cin, cout, n, &mut dwk, x, (1, cin as isize), dy, (cout as isize, 1), false);
                gemm(n, cin, cout, &mut s.dx, dy, (cout as isize, 1), &wtk, wt, true);
            } else {
                let (ins, outs) = map.pairs(k);
                for (c, (ic, oc)) in ins.chunks(CHUNK).zip(outs.chunks(CHUNK)).enumerate() {
                    let m = ic.len();
                    gather(x, cin, ic, &mut s.gx[..m * cin]);
                    gather(dy, cout, oc, &mut s.gy[..m * cout]);
                    gemm(cin, cout, m, &mut dwk, &s.gx, (1, cin as isize), &s.gy, (cout as isize, 1), c > 0);
                    gemm(m, cin, cout, &mut s.gdx, &s.gy, (cout as isize, 1), &wtk, wt, false);
                    scatter_add(&mut s.dx, cin, ic, &s.gdx[..m * cin]);
                }
            }
            s.dw.push((k, dwk));
        },
    );
    let mut dw = vec![T::zero(); map.volume() * ksize];
    let mut dxs = Vec::with_capacity(parts.len());
    for p in parts {
        for (k, dwk) in p.dw {
            dw[k * ksize..(k + 1) * ksize].copy_from_slice(&dwk);
        }
        dxs.push(p.dx);
    }
    (reduce(dxs, len), dw)
}
