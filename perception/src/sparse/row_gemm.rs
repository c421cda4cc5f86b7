//! The sparse conv's per-offset step without its copies: `y[outs[i] - base] += x[ins[i]] W`
//! straight from and into the indexed rows (f32, AVX2 + FMA, output widths of a multiple of 16).
//! The generic path gathers the rows, runs a GEMM on them and scatter-adds the product; here the
//! rows are read through their indices and each product row is added to its output row while it
//! is still in registers. Each output value is the same FMA chain over the input channels in
//! order, started from zero, then added to the output: the sums the GEMM path makes.
//!
//! `outer_sum` is the weight gradient's step, `dW += x[ins]^T dy[outs]`, the same way: the rows
//! read through their indices, 32 pairs at a time (their rows stay in L1 across the tiles).

use sim::isa::Isa;

/// Whether `row_gemm` runs on this process for widths `cout` (AVX2 and FMA, `cout % 16 == 0`).
/// Only the V3 build takes it: the AVX-512 build keeps the GEMM path its figures were measured
/// with (session 17 had no AVX-512 CPU to compare the two on).
pub(crate) fn available(isa: Isa, cout: usize) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        isa == Isa::V3 && isa.is_available() && cout.is_multiple_of(16) && cout > 0
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (isa, cout);
        false
    }
}

/// `y[(outs[i] - base) * cout ..][..cout] += x[ins[i] * cin ..][..cin] · w` for every pair `i`,
/// `w` = `[cin, cout]` row-major. Panics unless `available(isa, cout)` and every index is in
/// range. A repeated output row gets each of its products added in pair order (the four rows of a
/// group are added to memory one after the other), as the scatter-add does.
#[allow(clippy::too_many_arguments)]
pub(crate) fn row_gemm(
    isa: Isa,
    x: &[f32],
    cin: usize,
    w: &[f32],
    cout: usize,
    ins: &[u32],
    outs: &[u32],
    base: usize,
    y: &mut [f32],
) {
    assert!(available(isa, cout), "row_gemm needs V3 and a width of a multiple of 16");
    assert_eq!(ins.len(), outs.len());
    assert!(w.len() >= cin * cout);
    let n_in = x.len() / cin.max(1);
    let n_out = y.len() / cout;
    assert!(ins.iter().all(|&r| (r as usize) < n_in), "row_gemm: input row out of range");
    assert!(
        outs.iter().all(|&r| (r as usize) >= base && (r as usize - base) < n_out),
        "row_gemm: output row out of range"
    );
    #[cfg(target_arch = "x86_64")]
    // SAFETY: V3 is available (AVX2 and FMA), and every row the kernel touches is in range
    // (asserted above).
    unsafe {
        row_gemm_avx2(x, cin, w, cout, ins, outs, base, y)
    }
}

/// # Safety
/// The CPU must have AVX2 and FMA; every `ins` row of `x` and every `outs - base` row of `y` must
/// be in range; `cout % 16 == 0`; `w` holds `cin * cout` values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn row_gemm_avx2(
    x: &[f32],
    cin: usize,
    w: &[f32],
    cout: usize,
    ins: &[u32],
    outs: &[u32],
    base: usize,
    y: &mut [f32],
) {
    use std::arch::x86_64::*;
    // SAFETY: the caller guarantees the CPU features and that every pointer formed below
    // (rows of `x` and `y` through the indices, `w` up to `cin * cout`) is in range.
    unsafe {
        let (xp, wp, yp) = (x.as_ptr(), w.as_ptr(), y.as_mut_ptr());
        let src = |i: usize| xp.add(ins[i] as usize * cin);
        let dst = |i: usize| yp.add((outs[i] as usize - base) * cout);
        let n = ins.len();
        let mut i = 0;
        // Four rows at a time: 4 x 16 outputs in eight registers, two weight loads and four
        // broadcasts per input channel.
        while i + 4 <= n {
            let (a0, a1, a2, a3) = (src(i), src(i + 1), src(i + 2), src(i + 3));
            let (d0, d1, d2, d3) = (dst(i), dst(i + 1), dst(i + 2), dst(i + 3));
            for j in (0..cout).step_by(16) {
                let mut c00 = _mm256_setzero_ps();
                let mut c01 = _mm256_setzero_ps();
                let mut c10 = _mm256_setzero_ps();
                let mut c11 = _mm256_setzero_ps();
                let mut c20 = _mm256_setzero_ps();
                let mut c21 = _mm256_setzero_ps();
                let mut c30 = _mm256_setzero_ps();
                let mut c31 = _mm256_setzero_ps();
                let mut wr = wp.add(j);
                for c in 0..cin {
                    let w0 = _mm256_loadu_ps(wr);
                    let w1 = _mm256_loadu_ps(wr.add(8));
                    let b = _mm256_broadcast_ss(&*a0.add(c));
                    c00 = _mm256_fmadd_ps(b, w0, c00);
                    c01 = _mm256_fmadd_ps(b, w1, c01);
                    let b = _mm256_broadcast_ss(&*a1.add(c));
                    c10 = _mm256_fmadd_ps(b, w0, c10);
                    c11 = _mm256_fmadd_ps(b, w1, c11);
                    let b = _mm256_broadcast_ss(&*a2.add(c));
                    c20 = _mm256_fmadd_ps(b, w0, c20);
                    c21 = _mm256_fmadd_ps(b, w1, c21);
                    let b = _mm256_broadcast_ss(&*a3.add(c));
                    c30 = _mm256_fmadd_ps(b, w0, c30);
                    c31 = _mm256_fmadd_ps(b, w1, c31);
                    wr = wr.add(cout);
                }
                for (d, lo, hi) in [(d0, c00, c01), (d1, c10, c11), (d2, c20, c21), (d3, c30, c31)]
                {
                    let p = d.add(j);
                    _mm256_storeu_ps(p, _mm256_add_ps(_mm256_loadu_ps(p), lo));
                    _mm256_storeu_ps(p.add(8), _mm256_add_ps(_mm256_loadu_ps(p.add(8)), hi));
                }
            }
            i += 4;
        }
        // The last rows one at a time.
        while i < n {
            let (a, d) = (src(i), dst(i));
            for j in (0..cout).step_by(16) {
                let mut lo = _mm256_setzero_ps();
                let mut hi = _mm256_setzero_ps();
                let mut wr = wp.add(j);
                for c in 0..cin {
                    let b = _mm256_broadcast_ss(&*a.add(c));
                    lo = _mm256_fmadd_ps(b, _mm256_loadu_ps(wr), lo);
                    hi = _mm256_fmadd_ps(b, _mm256_loadu_ps(wr.add(8)), hi);
                    wr = wr.add(cout);
                }
                let p = d.add(j);
                _mm256_storeu_ps(p, _mm256_add_ps(_mm256_loadu_ps(p), lo));
                _mm256_storeu_ps(p.add(8), _mm256_add_ps(_mm256_loadu_ps(p.add(8)), hi));
            }
            i += 1;
        }
    }
}

/// Whether `outer_sum` runs on this process for `[cin, cout]` weights (V3, `cin % 4 == 0`,
/// `cout % 16 == 0`).
pub(crate) fn outer_available(isa: Isa, cin: usize, cout: usize) -> bool {
    available(isa, cout) && cin.is_multiple_of(4) && cin > 0
}

/// Pairs per pass of `outer_sum`: their input and output rows (64 floats each at most in the
/// model) stay in L1 while every 4 x 16 tile of the weight gradient reads them.
const OUTER_CHUNK: usize = 32;

/// `dw[c * cout + j] += sum_i x[ins[i] * cin + c] * dy[outs[i] * cout + j]` (`dw` = `[cin,
/// cout]` row-major). Each chunk of `OUTER_CHUNK` pairs is summed by one FMA chain per value,
/// from zero in pair order, then added to `dw`. Panics unless `outer_available(isa, cin, cout)`
/// and every index is in range.
#[allow(clippy::too_many_arguments)]
pub(crate) fn outer_sum(
    isa: Isa,
    x: &[f32],
    cin: usize,
    dy: &[f32],
    cout: usize,
    ins: &[u32],
    outs: &[u32],
    dw: &mut [f32],
) {
    assert!(outer_available(isa, cin, cout), "outer_sum needs V3, cin % 4 == 0, cout % 16 == 0");
    assert_eq!(ins.len(), outs.len());
    assert!(dw.len() >= cin * cout);
    let (n_in, n_out) = (x.len() / cin, dy.len() / cout);
    assert!(ins.iter().all(|&r| (r as usize) < n_in), "outer_sum: input row out of range");
    assert!(outs.iter().all(|&r| (r as usize) < n_out), "outer_sum: output row out of range");
    #[cfg(target_arch = "x86_64")]
    // SAFETY: V3 is available (AVX2 and FMA), and every row the kernel touches is in range
    // (asserted above).
    unsafe {
        outer_sum_avx2(x, cin, dy, cout, ins, outs, dw)
    }
}

/// # Safety
/// The CPU must have AVX2 and FMA; every `ins` row of `x` and `outs` row of `dy` must be in
/// range; `cin % 4 == 0`, `cout % 16 == 0`; `dw` holds `cin * cout` values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn outer_sum_avx2(
    x: &[f32],
    cin: usize,
    dy: &[f32],
    cout: usize,
    ins: &[u32],
    outs: &[u32],
    dw: &mut [f32],
) {
    use std::arch::x86_64::*;
    // SAFETY: the caller guarantees the CPU features and that every pointer formed below
    // (rows of `x` and `dy` through the indices, `dw` up to `cin * cout`) is in range.
    unsafe {
        let (xp, gp, wp) = (x.as_ptr(), dy.as_ptr(), dw.as_mut_ptr());
        for (ci, co) in ins.chunks(OUTER_CHUNK).zip(outs.chunks(OUTER_CHUNK)) {
            for c0 in (0..cin).step_by(4) {
                for j in (0..cout).step_by(16) {
                    let mut c00 = _mm256_setzero_ps();
                    let mut c01 = _mm256_setzero_ps();
                    let mut c10 = _mm256_setzero_ps();
                    let mut c11 = _mm256_setzero_ps();
                    let mut c20 = _mm256_setzero_ps();
                    let mut c21 = _mm256_setzero_ps();
                    let mut c30 = _mm256_setzero_ps();
                    let mut c31 = _mm256_setzero_ps();
                    for (&r, &o) in ci.iter().zip(co) {
                        let a = xp.add(r as usize * cin + c0);
                        let g = gp.add(o as usize * cout + j);
                        let (g0, g1) = (_mm256_loadu_ps(g), _mm256_loadu_ps(g.add(8)));
                        let b = _mm256_broadcast_ss(&*a);
                        c00 = _mm256_fmadd_ps(b, g0, c00);
                        c01 = _mm256_fmadd_ps(b, g1, c01);
                        let b = _mm256_broadcast_ss(&*a.add(1));
                        c10 = _mm256_fmadd_ps(b, g0, c10);
                        c11 = _mm256_fmadd_ps(b, g1, c11);
                        let b = _mm256_broadcast_ss(&*a.add(2));
                        c20 = _mm256_fmadd_ps(b, g0, c20);
                        c21 = _mm256_fmadd_ps(b, g1, c21);
                        let b = _mm256_broadcast_ss(&*a.add(3));
                        c30 = _mm256_fmadd_ps(b, g0, c30);
                        c31 = _mm256_fmadd_ps(b, g1, c31);
                    }
                    for (r, lo, hi) in [(0, c00, c01), (1, c10, c11), (2, c20, c21), (3, c30, c31)]
                    {
                        let p = wp.add((c0 + r) * cout + j);
                        _mm256_storeu_ps(p, _mm256_add_ps(_mm256_loadu_ps(p), lo));
                        _mm256_storeu_ps(p.add(8), _mm256_add_ps(_mm256_loadu_ps(p.add(8)), hi));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize, salt: u32) -> Vec<f32> {
        (0..n)
            .map(|i| {
                let h = (i as u32 ^ salt).wrapping_mul(0x9E37_79B9).rotate_left(11);
                (h % 4_001) as f32 / 2_000.0 - 1.0
            })
            .collect()
    }

    /// The fused kernel against the gather-GEMM-scatter it replaces, bit for bit, on widths of
    /// the model (16, 32, 64 in and out), pair counts with every remainder of four, and output
    /// rows distinct (as an offset's are) or each repeated by adjacent pairs (so within a group).
    #[test]
    fn row_gemm_equals_gather_gemm_scatter_bit_for_bit() {
        if !sim::isa::variants_for_test("row_gemm::row_gemm_equals_gather_gemm_scatter")
            .contains(&Isa::V3)
        {
            return;
        }
        for (cin, cout) in [(16usize, 16usize), (32, 32), (64, 64), (16, 32), (64, 16)] {
            for (m, repeat) in [1usize, 3, 4, 7, 64, 130].into_iter().flat_map(|m| [(m, 1), (m, 2)])
            {
                let n_in = 150;
                let x = values(n_in * cin, 3);
                let w = values(cin * cout, 5);
                let ins: Vec<u32> = (0..m).map(|i| ((i * 37 + 11) % n_in) as u32).collect();
                // Output rows not in order, above `base`; `repeat` 2: each twice in a row.
                let base = 7usize;
                let outs: Vec<u32> =
                    (0..m).map(|i| (base + (i / repeat * 53) % 149) as u32).collect();
                let y0 = values(149 * cout, 9);
                let mut want = y0.clone();
                let mut g = vec![0f32; m * cin];
                for (d, &r) in g.chunks_exact_mut(cin).zip(&ins) {
                    d.copy_from_slice(&x[r as usize * cin..][..cin]);
                }
                let mut o = vec![0f32; m * cout];
                crate::nn::matmul::gemm(
                    m,
                    cout,
                    cin,
                    &mut o,
                    &g,
                    (cin as isize, 1),
                    &w,
                    (cout as isize, 1),
                    false,
                    1.0,
                );
                for (s, &r) in o.chunks_exact(cout).zip(&outs) {
                    let r = r as usize - base;
                    want[r * cout..][..cout].iter_mut().zip(s).for_each(|(d, v)| *d += *v);
                }
                let mut got = y0.clone();
                row_gemm(Isa::V3, &x, cin, &w, cout, &ins, &outs, base, &mut got);
                let same = got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits());
                if !same {
                    let worst =
                        got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
                    panic!("cin {cin} cout {cout} m {m} repeat {repeat}: differs, worst {worst}");
                }
                assert!(got.iter().zip(&y0).any(|(a, b)| a != b), "nothing was added");
            }
        }
    }

    /// The weight-gradient kernel against a plain f64 sum (its chunked order differs from the
    /// GEMM's, so not bit for bit), and exactly against its own definition: chunks of 32 pairs,
    /// each an FMA chain from zero, added in order.
    #[test]
    fn outer_sum_is_the_chunked_sum_of_outer_products() {
        if !sim::isa::variants_for_test("row_gemm::outer_sum_is_the_chunked_sum").contains(&Isa::V3)
        {
            return;
        }
        for (cin, cout) in [(16usize, 16usize), (32, 32), (64, 64), (16, 64), (64, 16)] {
            for m in [1usize, 31, 32, 33, 100] {
                let (n_in, n_out) = (90, 80);
                let x = values(n_in * cin, 21);
                let dy = values(n_out * cout, 23);
                let ins: Vec<u32> = (0..m).map(|i| ((i * 29 + 5) % n_in) as u32).collect();
                let outs: Vec<u32> = (0..m).map(|i| ((i * 17 + 3) % n_out) as u32).collect();
                let dw0 = values(cin * cout, 25);
                let mut got = dw0.clone();
                outer_sum(Isa::V3, &x, cin, &dy, cout, &ins, &outs, &mut got);
                let mut exact = dw0.clone();
                for c in 0..cin {
                    for j in 0..cout {
                        let mut total = 0f64;
                        let mut v = dw0[c * cout + j];
                        for (ci, co) in ins.chunks(OUTER_CHUNK).zip(outs.chunks(OUTER_CHUNK)) {
                            let mut acc = 0f32;
                            for (&r, &o) in ci.iter().zip(co) {
                                let (a, g) = (x[r as usize * cin + c], dy[o as usize * cout + j]);
                                acc = a.mul_add(g, acc);
                                total += a as f64 * g as f64;
                            }
                            v += acc;
                        }
                        exact[c * cout + j] = v;
                        let want = dw0[c * cout + j] as f64 + total;
                        let err = (got[c * cout + j] as f64 - want).abs();
                        assert!(err < 1e-4 * (1.0 + want.abs()), "cin {cin} cout {cout} m {m}");
                    }
                }
                let same = got.iter().zip(&exact).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "cin {cin} cout {cout} m {m}: not the chunked FMA sums");
            }
        }
    }
}
