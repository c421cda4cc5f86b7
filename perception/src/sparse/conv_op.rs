//! The fused sparse convolution: one candle op, `y = sum_k scatter(gather(x, in_k) W[k], out_k)`,
//! with a hand-written backward (same gather-GEMM-scatter per offset). The forward pass runs over
//! blocks of output rows (the map's `by_output` buckets), the backward over blocks of input rows
//! (`by_input`): each task owns its rows and sums into them in offset order, so nothing is
//! reduced across threads except small per-task weight-gradient partials, added in task order.
//! Results are bit-identical whatever the thread count.

use super::maps::KernelMap;
use crate::nn::cpu::{slice, with_slices};
use crate::nn::matmul::transpose;
use candle_core::{CpuStorage, CustomOp2, DType, Layout, Result, Shape, Tensor, WithDType};
use rayon::prelude::*;
use sim::isa::Isa;
use std::sync::Arc;

/// The op's name in errors.
const OP: &str = "sparse-conv";

/// Element types the kernels run on (f32 for training, f64 for gradient checks).
pub(crate) trait Elem: WithDType + Send + Sync {
    /// `dst[i] = src[rows[i]]` row by row.
    fn gather(src: &[Self], width: usize, rows: &[u32], dst: &mut [Self]) {
        gather_generic(src, width, rows, dst)
    }

    /// Whether `row_gemm` runs for output rows of `cout` values (a fused kernel for this type,
    /// width and CPU).
    fn row_gemm_ok(_cout: usize) -> bool {
        false
    }

    /// Whether `outer_sum` runs for `[cin, cout]` weights.
    fn outer_ok(_cin: usize, _cout: usize) -> bool {
        false
    }

    /// `y[outs[i] - base] += x[ins[i]] w` (`w` = `[cin, cout]`) in one pass over the indexed
    /// rows (`sparse::row_gemm`); only called where `row_gemm_ok(cout)`.
    #[allow(clippy::too_many_arguments)]
    fn row_gemm(
        _x: &[Self],
        _cin: usize,
        _w: &[Self],
        _cout: usize,
        _ins: &[u32],
        _outs: &[u32],
        _base: usize,
        _y: &mut [Self],
    ) {
        unreachable!("row_gemm without a fused kernel")
    }

    /// `dw += x[ins]^T dy[outs]` over the indexed rows (`sparse::row_gemm::outer_sum`); only
    /// called where `outer_ok(cin, cout)`.
    #[allow(clippy::too_many_arguments)]
    fn outer_sum(
        _x: &[Self],
        _cin: usize,
        _dy: &[Self],
        _cout: usize,
        _ins: &[u32],
        _outs: &[u32],
        _dw: &mut [Self],
    ) {
        unreachable!("outer_sum without a fused kernel")
    }
}
impl Elem for f32 {
    fn gather(src: &[f32], width: usize, rows: &[u32], dst: &mut [f32]) {
        gather_f32(Isa::best(), src, width, rows, dst)
    }

    fn row_gemm_ok(cout: usize) -> bool {
        super::row_gemm::available(Isa::best(), cout)
    }

    fn outer_ok(cin: usize, cout: usize) -> bool {
        super::row_gemm::outer_available(Isa::best(), cin, cout)
    }

    fn row_gemm(
        x: &[f32],
        cin: usize,
        w: &[f32],
        cout: usize,
        ins: &[u32],
        outs: &[u32],
        base: usize,
        y: &mut [f32],
    ) {
        super::row_gemm::row_gemm(Isa::best(), x, cin, w, cout, ins, outs, base, y)
    }

    fn outer_sum(
        x: &[f32],
        cin: usize,
        dy: &[f32],
        cout: usize,
        ins: &[u32],
        outs: &[u32],
        dw: &mut [f32],
    ) {
        super::row_gemm::outer_sum(Isa::best(), x, cin, dy, cout, ins, outs, dw)
    }
}

/// `f32::gather` with the kernel of `isa` (512-bit row moves from V4, for widths of a
/// multiple of 16).
fn gather_f32(isa: Isa, src: &[f32], width: usize, rows: &[u32], dst: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::V4 && isa.is_available() && width.is_multiple_of(16) {
        // SAFETY: V4 is available, so the CPU has AVX-512F.
        return unsafe { gather_avx512(src, width, rows, dst) };
    }
    let _ = isa;
    gather_generic(src, width, rows, dst)
}
impl Elem for f64 {}

/// `features [N_in, C_in]` x `weight [K, C_in, C_out]` -> `[N_out, C_out]` along `map`.
pub fn sparse_conv(features: &Tensor, weight: &Tensor, map: Arc<KernelMap>) -> Result<Tensor> {
    features.contiguous()?.apply_op2(&weight.contiguous()?, SparseConvOp { map, epilogue: None })
}

/// What inference applies to every output value while its block is still in cache: LeakyReLU,
/// then the per-channel affine map of an evaluation-mode batch norm (`v * scale + shift`, the
/// same two roundings as the composed ops). The conv block `conv -> LeakyReLU -> norm` becomes
/// one pass; no backward.
#[derive(Debug, Clone, PartialEq)]
pub struct Epilogue {
    pub slope: f32,
    pub scale: Vec<f32>,
    pub shift: Vec<f32>,
}

impl Epilogue {
    #[inline]
    fn apply(&self, block: &mut [f32]) {
        let c = self.scale.len();
        for row in block.chunks_exact_mut(c) {
            for ((v, &a), &b) in row.iter_mut().zip(&self.scale).zip(&self.shift) {
                let r = if *v > 0.0 { *v } else { *v * self.slope };
                *v = r * a + b;
            }
        }
    }
}

/// `sparse_conv` followed by `epilogue` in the same pass, for inference (f32 only; the op has
/// no backward).
pub fn sparse_conv_inference(
    features: &Tensor,
    weight: &Tensor,
    map: Arc<KernelMap>,
    epilogue: Epilogue,
) -> Result<Tensor> {
    let cout = weight.dim(2)?;
    if epilogue.scale.len() != cout || epilogue.shift.len() != cout {
        candle_core::bail!(
            "sparse-conv epilogue of {}/{} channels for a conv of {cout}",
            epilogue.scale.len(),
            epilogue.shift.len()
        );
    }
    features
        .contiguous()?
        .apply_op2_no_bwd(&weight.contiguous()?, &SparseConvOp { map, epilogue: Some(epilogue) })
}

struct SparseConvOp {
    map: Arc<KernelMap>,
    epilogue: Option<Epilogue>,
}

impl SparseConvOp {
    fn check(&self, x: &[usize], w: &[usize]) -> Result<(usize, usize)> {
        let ok = x.len() == 2
            && w.len() == 3
            && x[0] == self.map.n_in
            && w[0] == self.map.volume()
            && w[1] == x[1];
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

impl CustomOp2 for SparseConvOp {
    fn name(&self) -> &'static str {
        "sparse-conv"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (cin, cout) = self.check(l1.dims(), l2.dims())?;
        let shape = Shape::from((self.map.n_out, cout));
        let out = match (s1, s2) {
            (CpuStorage::F32(_), CpuStorage::F32(_)) => CpuStorage::F32(forward_with::<f32>(
                &self.map,
                slice(OP, s1, l1)?,
                slice(OP, s2, l2)?,
                cin,
                cout,
                |yb| {
                    if let Some(e) = &self.epilogue {
                        e.apply(yb)
                    }
                },
            )),
            (CpuStorage::F64(_), CpuStorage::F64(_)) if self.epilogue.is_none() => CpuStorage::F64(
                forward::<f64>(&self.map, slice(OP, s1, l1)?, slice(OP, s2, l2)?, cin, cout),
            ),
            (CpuStorage::F64(_), CpuStorage::F64(_)) => {
                candle_core::bail!("sparse-conv's inference epilogue is f32 only")
            }
            _ => candle_core::bail!(
                "sparse-conv supports f32 and f64 of one dtype, got {:?}/{:?}",
                candle_core::backend::BackendStorage::dtype(s1),
                candle_core::backend::BackendStorage::dtype(s2)
            ),
        };
        Ok((out, shape))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _res: &Tensor,
        dy: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (cin, cout) = self.check(x.dims(), w.dims())?;
        let dy = dy.contiguous()?;
        let (dx, dw) = match x.dtype() {
            DType::F32 => {
                let (dx, dw) = with_slices::<f32, _, 3>(OP, [x, w, &dy], |[x, w, dy]| {
                    backward(&self.map, x, w, dy, cin, cout)
                })?;
                (
                    Tensor::from_vec(dx, x.shape(), x.device())?,
                    Tensor::from_vec(dw, w.shape(), w.device())?,
                )
            }
            DType::F64 => {
                let (dx, dw) = with_slices::<f64, _, 3>(OP, [x, w, &dy], |[x, w, dy]| {
                    backward(&self.map, x, w, dy, cin, cout)
                })?;
                (
                    Tensor::from_vec(dx, x.shape(), x.device())?,
                    Tensor::from_vec(dw, w.shape(), w.device())?,
                )
            }
            d => candle_core::bail!("sparse-conv backward supports f32 and f64, got {d:?}"),
        };
        Ok((Some(dx), Some(dw)))
    }
}

fn gather<T: Elem>(src: &[T], width: usize, rows: &[u32], dst: &mut [T]) {
    T::gather(src, width, rows, dst)
}

fn gather_generic<T: Copy>(src: &[T], width: usize, rows: &[u32], dst: &mut [T]) {
    for (d, &r) in dst.chunks_exact_mut(width).zip(rows) {
        let r = r as usize;
        d.copy_from_slice(&src[r * width..(r + 1) * width]);
    }
}

/// Rows of a multiple of 16 floats copied with 512-bit moves (a `memcpy` call per row of 32 or
/// 64 floats cost more than the copy).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn gather_avx512(src: &[f32], width: usize, rows: &[u32], dst: &mut [f32]) {
    use std::arch::x86_64::{_mm512_loadu_ps, _mm512_storeu_ps};
    assert!(dst.len() >= rows.len() * width && width.is_multiple_of(16));
    for (i, &r) in rows.iter().enumerate() {
        let s = &src[r as usize * width..(r as usize + 1) * width];
        let d = &mut dst[i * width..(i + 1) * width];
        for c in (0..width).step_by(16) {
            // SAFETY: `c + 16 <= width` = the length of both row slices.
            unsafe { _mm512_storeu_ps(d.as_mut_ptr().add(c), _mm512_loadu_ps(s.as_ptr().add(c))) };
        }
    }
}

/// `dst[rows[i] - base] += src[i]` row by row (the generic loop compiled with AVX-512 or AVX2
/// where this process may use them: the same additions, so the same bits).
fn scatter_add<T: Elem>(dst: &mut [T], width: usize, rows: &[u32], base: usize, src: &[T]) {
    scatter_add_with(Isa::best(), dst, width, rows, base, src)
}

fn scatter_add_with<T: Elem>(
    isa: Isa,
    dst: &mut [T],
    width: usize,
    rows: &[u32],
    base: usize,
    src: &[T],
) {
    assert!(isa.is_available(), "{isa:?} is not available in this process");
    #[cfg(target_arch = "x86_64")]
    match isa {
        // SAFETY: V4 is available, so the CPU has AVX-512F.
        Isa::V4 => return unsafe { scatter_add_avx512(dst, width, rows, base, src) },
        // SAFETY: V3 is available, so the CPU has AVX2.
        Isa::V3 => return unsafe { scatter_add_avx2(dst, width, rows, base, src) },
        Isa::Base => {}
    }
    scatter_add_generic(dst, width, rows, base, src)
}

/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn scatter_add_avx512<T: Elem>(
    dst: &mut [T],
    width: usize,
    rows: &[u32],
    base: usize,
    src: &[T],
) {
    scatter_add_generic(dst, width, rows, base, src)
}

/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scatter_add_avx2<T: Elem>(
    dst: &mut [T],
    width: usize,
    rows: &[u32],
    base: usize,
    src: &[T],
) {
    scatter_add_generic(dst, width, rows, base, src)
}

#[inline(always)]
fn scatter_add_generic<T: Elem>(dst: &mut [T], width: usize, rows: &[u32], base: usize, src: &[T]) {
    for (s, &r) in src.chunks_exact(width).zip(rows) {
        let r = r as usize - base;
        for (d, v) in dst[r * width..(r + 1) * width].iter_mut().zip(s) {
            *d += *v;
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn gemm<T: Elem>(
    m: usize,
    n: usize,
    k: usize,
    c: &mut [T],
    a: &[T],
    sa: (isize, isize),
    b: &[T],
    sb: (isize, isize),
    acc: bool,
) {
    crate::nn::matmul::gemm(m, n, k, c, a, sa, b, sb, acc, T::one());
}

pub(crate) fn forward<T: Elem>(
    map: &KernelMap,
    x: &[T],
    w: &[T],
    cin: usize,
    cout: usize,
) -> Vec<T> {
    forward_with(map, x, w, cin, cout, |_| {})
}

/// `forward`, with `finish` run on each block of output rows once its sums are complete.
fn forward_with<T: Elem>(
    map: &KernelMap,
    x: &[T],
    w: &[T],
    cin: usize,
    cout: usize,
    finish: impl Fn(&mut [T]) + Sync,
) -> Vec<T> {
    let bk = map.by_output();
    let identity = (0..map.volume()).find(|&k| map.is_identity(k));
    let mut y = vec![T::zero(); map.n_out * cout];
    let row = (cin as isize, 1);
    let wrow = (cout as isize, 1);
    let fused = T::row_gemm_ok(cout);
    // The gather and product buffers of the GEMM path (none where the fused kernel runs).
    let buf = if fused { 0 } else { bk.block };
    y.par_chunks_mut(bk.block * cout).enumerate().for_each_init(
        || (vec![T::zero(); buf * cin], vec![T::zero(); buf * cout]),
        |(g, o), (b, yb)| {
            let r0 = b * bk.block;
            let rows = yb.len() / cout;
            if let Some(k) = identity {
                gemm(rows, cout, cin, yb, &x[r0 * cin..], row, &w[k * cin * cout..], wrow, false);
            }
            for k in (0..map.volume()).filter(|&k| Some(k) != identity) {
                let (outs, ins) = bk.bucket(b, k);
                let m = ins.len();
                if m == 0 {
                    continue;
                }
                let wk = &w[k * cin * cout..(k + 1) * cin * cout];
                if fused {
                    T::row_gemm(x, cin, wk, cout, ins, outs, r0, yb);
                    continue;
                }
                gather(x, cin, ins, &mut g[..m * cin]);
                gemm(m, cout, cin, o, g, row, wk, wrow, false);
                scatter_add(yb, cout, outs, r0, &o[..m * cout]);
            }
            finish(yb);
        },
    );
    y
}

/// At most this many weight-gradient elements in per-task partial sums (64 MB in f32).
const PARTIAL_BUDGET: usize = 1 << 24;

/// `dx = sum_k scatter_in(gather_out(dy) W_k^T)` and `dW_k = X[in_k]^T dY[out_k]`, in one pass
/// over input-row blocks: a task owns its blocks' rows of `dx` and sums its own partial `dW`;
/// the partials are added in task order. Tasks are a fixed partition of the blocks, so the
/// result is the same on any number of threads.
pub(crate) fn backward<T: Elem>(
    map: &KernelMap,
    x: &[T],
    w: &[T],
    dy: &[T],
    cin: usize,
    cout: usize,
) -> (Vec<T>, Vec<T>) {
    let bk = map.by_input();
    let volume = map.volume();
    let ksize = cin * cout;
    let identity = (0..volume).find(|&k| map.is_identity(k));
    let fused = T::outer_ok(cin, cout) && T::row_gemm_ok(cin);
    // The gather buffers of the GEMM path (none where the fused kernels run).
    let buf = if fused { 0 } else { bk.block };
    // W_k^T row-major, `[K, cout, cin]`.
    let wt: Vec<T> = w.chunks_exact(ksize.max(1)).flat_map(|wk| transpose(wk, cin, cout)).collect();
    let n_blocks = bk.n_blocks();
    let max_tasks = (PARTIAL_BUDGET / (volume * ksize).max(1)).clamp(2, 32);
    let per_task = n_blocks.div_ceil(max_tasks).max(1);
    let mut dx = vec![T::zero(); map.n_in * cin];
    let partials: Vec<Vec<T>> = dx
        .par_chunks_mut(per_task * bk.block * cin)
        .enumerate()
        .map(|(t, dxt)| {
            let mut dw = vec![T::zero(); volume * ksize];
            let (mut gx, mut gy, mut gdx) = (
                vec![T::zero(); buf * cin],
                vec![T::zero(); buf * cout],
                vec![T::zero(); buf * cin],
            );
            let t0 = t * per_task * bk.block;
            for (bl, dxb) in dxt.chunks_mut(bk.block * cin).enumerate() {
                let b = t * per_task + bl;
                let r0 = b * bk.block;
                let rows = dxb.len() / cin;
                debug_assert_eq!(r0, t0 + bl * bk.block);
                if let Some(k) = identity {
                    let (xb, dyb) =
                        (&x[r0 * cin..(r0 + rows) * cin], &dy[r0 * cout..(r0 + rows) * cout]);
                    gemm(
                        rows,
                        cin,
                        cout,
                        dxb,
                        dyb,
                        (cout as isize, 1),
                        &wt[k * ksize..],
                        (cin as isize, 1),
                        false,
                    );
                    gemm(
                        cin,
                        cout,
                        rows,
                        &mut dw[k * ksize..],
                        xb,
                        (1, cin as isize),
                        dyb,
                        (cout as isize, 1),
                        true,
                    );
                }
                for k in (0..volume).filter(|&k| Some(k) != identity) {
                    let (ins, outs) = bk.bucket(b, k);
                    let m = ins.len();
                    if m == 0 {
                        continue;
                    }
                    let wtk = &wt[k * ksize..(k + 1) * ksize];
                    if fused {
                        T::outer_sum(x, cin, dy, cout, ins, outs, &mut dw[k * ksize..][..ksize]);
                        T::row_gemm(dy, cout, wtk, cin, outs, ins, r0, dxb);
                        continue;
                    }
                    gather(x, cin, ins, &mut gx[..m * cin]);
                    gather(dy, cout, outs, &mut gy[..m * cout]);
                    gemm(
                        cin,
                        cout,
                        m,
                        &mut dw[k * ksize..],
                        &gx,
                        (1, cin as isize),
                        &gy,
                        (cout as isize, 1),
                        true,
                    );
                    gemm(
                        m,
                        cin,
                        cout,
                        &mut gdx,
                        &gy,
                        (cout as isize, 1),
                        wtk,
                        (cin as isize, 1),
                        false,
                    );
                    scatter_add(dxb, cin, ins, r0, &gdx[..m * cin]);
                }
            }
            dw
        })
        .collect();
    let mut dw = vec![T::zero(); volume * ksize];
    for p in &partials {
        dw.par_chunks_mut(4096).zip(p.par_chunks(4096)).for_each(|(d, s)| {
            for (d, s) in d.iter_mut().zip(s) {
                *d += *s;
            }
        });
    }
    (dx, dw)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of `width` floats from a fixed hash (no unseeded randomness).
    fn rows_of(n: usize, width: usize, salt: u32) -> Vec<f32> {
        (0..n * width)
            .map(|i| {
                let h = (i as u32 ^ salt).wrapping_mul(0x9E37_79B9).rotate_left(13);
                (h % 20_011) as f32 / 997.0 - 10.0
            })
            .collect()
    }

    #[test]
    fn every_variant_gathers_and_scatters_the_same_bits() {
        let isas = sim::isa::variants_for_test("conv_op::every_variant_gathers_and_scatters");
        for width in [5usize, 16, 48] {
            let src = rows_of(40, width, 7);
            let rows: Vec<u32> = (0..97).map(|i| (i * 13 % 40) as u32).collect();
            let mut want = vec![0.0f32; rows.len() * width];
            gather_generic(&src, width, &rows, &mut want);
            let mut sums = rows_of(40, width, 3);
            let add = rows_of(rows.len(), width, 11);
            let mut want_sums = sums.clone();
            scatter_add_generic(&mut want_sums, width, &rows, 0, &add);
            for &isa in isas {
                let mut got = vec![0.0f32; rows.len() * width];
                gather_f32(isa, &src, width, &rows, &mut got);
                assert!(got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "{isa:?}");
                let mut got_sums = sums.clone();
                scatter_add_with(isa, &mut got_sums, width, &rows, 0, &add);
                let same = got_sums.iter().zip(&want_sums).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{isa:?} width {width}");
            }
            // The sums changed at all (so equality above is not of untouched buffers).
            sums.iter_mut().zip(&want_sums).for_each(|(a, b)| *a -= b);
            assert!(sums.iter().any(|d| *d != 0.0));
        }
    }
}
