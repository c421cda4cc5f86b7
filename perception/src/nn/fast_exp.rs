//! `exp` and the in-place row softmax of the fused ops: f32 by range reduction and a degree-6
//! polynomial, 16 lanes at a time with AVX-512 (`scalef` applies the power of two), 8 with
//! AVX2/FMA, else a loop the compiler vectorises (libm's `expf` is a call per element, the
//! attention's main cost). f64 (gradient checks) keeps the exact `exp`.

use sim::isa::Isa;

pub trait FastExp: Copy + num_traits::Float {
    fn fast_exp(self) -> Self;

    /// `row = softmax(row)` in place (max-shifted, so large scores do not overflow). A row
    /// whose every score is -inf (all keys masked) becomes all zeros, not NaN.
    fn softmax_row(row: &mut [Self]) {
        softmax_row_generic(row)
    }
}

impl FastExp for f64 {
    fn fast_exp(self) -> f64 {
        self.exp()
    }
}

// exp(r) on [-ln2/2, ln2/2]: Taylor-like coefficients fitted for f32.
const C: [f32; 7] = [1.0, 1.0, 0.5, 0.166_666_67, 0.041_666_41, 0.008_333_452, 0.001_393_6];
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;

impl FastExp for f32 {
    /// Relative error below 2e-7 on [-87, 88]; inputs below -87 (masked scores) give ~1e-38.
    #[inline(always)]
    fn fast_exp(self) -> f32 {
        let x = self.clamp(-87.0, 88.0);
        // Round to nearest by the 1.5 * 2^23 trick: no libm call, so the loop vectorises.
        const SHIFT: f32 = 12_582_912.0;
        let n = (x * std::f32::consts::LOG2_E + SHIFT) - SHIFT;
        // x - n ln2 with ln2 split in two, so r stays exact to f32 precision.
        let r = x - n * LN2_HI - n * LN2_LO;
        let p = C[0] + r * (C[1] + r * (C[2] + r * (C[3] + r * (C[4] + r * (C[5] + r * C[6])))));
        p * f32::from_bits(((n as i32 + 127) as u32) << 23)
    }

    fn softmax_row(row: &mut [f32]) {
        softmax_row_f32(Isa::best(), row)
    }
}

/// `f32::softmax_row` with the kernel of `isa` (AVX-512 from V4, AVX2/FMA from V3): the
/// per-variant entry the tests compare.
pub(crate) fn softmax_row_f32(isa: Isa, row: &mut [f32]) {
    assert!(isa.is_available(), "{isa:?} is not available in this process");
    #[cfg(target_arch = "x86_64")]
    match isa {
        // SAFETY: `isa` is available, so the CPU has AVX-512F.
        Isa::V4 => return unsafe { avx512::softmax_row(row) },
        // SAFETY: `isa` is available, so the CPU has AVX2 and FMA.
        Isa::V3 => return unsafe { softmax_row_avx2(row) },
        Isa::Base => {}
    }
    softmax_row_generic(row)
}

/// The generic softmax compiled for AVX2/FMA.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn softmax_row_avx2(row: &mut [f32]) {
    softmax_row_generic(row)
}

#[inline(always)]
fn softmax_row_generic<T: FastExp>(row: &mut [T]) {
    let m = row.iter().fold(T::neg_infinity(), |a, &b| a.max(b));
    if m == T::neg_infinity() {
        row.fill(T::zero());
        return;
    }
    let inv = T::one() / exp_shifted_sum_generic(row, m);
    row.iter_mut().for_each(|s| *s = *s * inv);
}

/// `row[i] = exp(row[i] - max)` and returns the sum.
#[inline(always)]
fn exp_shifted_sum_generic<T: FastExp>(row: &mut [T], max: T) -> T {
    row.iter_mut().for_each(|s| *s = (*s - max).fast_exp());
    row.iter().fold(T::zero(), |a, &b| a + b)
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{C, LN2_HI, LN2_LO};
    use std::arch::x86_64::*;

    /// 16 lanes of `exp(x)`, `x` clamped to [-87, 88] like the scalar version.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn exp16(x: __m512) -> __m512 {
        let x = _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(-87.0)), _mm512_set1_ps(88.0));
        let n = _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
            _mm512_mul_ps(x, _mm512_set1_ps(std::f32::consts::LOG2_E)),
        );
        let r = _mm512_fnmadd_ps(
            n,
            _mm512_set1_ps(LN2_LO),
            _mm512_fnmadd_ps(n, _mm512_set1_ps(LN2_HI), x),
        );
        let mut p = _mm512_set1_ps(C[6]);
        for &c in C[..6].iter().rev() {
            p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(c));
        }
        _mm512_scalef_ps(p, n)
    }

    #[target_feature(enable = "avx512f")]
    pub(super) fn softmax_row(row: &mut [f32]) {
        let n = row.len();
        let full = n / 16 * 16;
        let tail: __mmask16 = ((1u32 << (n - full)) - 1) as __mmask16;
        let ptr = row.as_mut_ptr();
        // SAFETY: every load and store below is either a full lane below `full <= n` or the
        // tail's, masked to the `n - full` elements left.
        unsafe {
            let mut m = _mm512_set1_ps(f32::NEG_INFINITY);
            for i in (0..full).step_by(16) {
                m = _mm512_max_ps(m, _mm512_loadu_ps(ptr.add(i)));
            }
            m = _mm512_max_ps(
                m,
                _mm512_mask_loadu_ps(_mm512_set1_ps(f32::NEG_INFINITY), tail, ptr.add(full)),
            );
            let m = _mm512_reduce_max_ps(m);
            if m == f32::NEG_INFINITY {
                row.fill(0.0);
                return;
            }
            let m = _mm512_set1_ps(m);
            let mut s = _mm512_setzero_ps();
            for i in (0..full).step_by(16) {
                let e = exp16(_mm512_sub_ps(_mm512_loadu_ps(ptr.add(i)), m));
                _mm512_storeu_ps(ptr.add(i), e);
                s = _mm512_add_ps(s, e);
            }
            let e = exp16(_mm512_sub_ps(_mm512_maskz_loadu_ps(tail, ptr.add(full)), m));
            _mm512_mask_storeu_ps(ptr.add(full), tail, e);
            s = _mm512_add_ps(s, _mm512_maskz_mov_ps(tail, e));
            let inv = _mm512_set1_ps(1.0 / _mm512_reduce_add_ps(s));
            for i in (0..full).step_by(16) {
                _mm512_storeu_ps(ptr.add(i), _mm512_mul_ps(_mm512_loadu_ps(ptr.add(i)), inv));
            }
            _mm512_mask_storeu_ps(
                ptr.add(full),
                tail,
                _mm512_mul_ps(_mm512_maskz_loadu_ps(tail, ptr.add(full)), inv),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_to_exp_over_the_softmax_range() {
        let mut worst = 0.0f64;
        for i in -8700..=8800 {
            let x = i as f32 * 0.01;
            let e = (f64::from(x.fast_exp()) - f64::from(x).exp()).abs() / f64::from(x).exp();
            worst = worst.max(e);
        }
        assert!(worst < 1e-6, "max relative error {worst}");
        assert!(f32::NEG_INFINITY.fast_exp() < 1e-37);
        assert_eq!(0.0f32.fast_exp(), 1.0);
    }

    #[test]
    fn a_fully_masked_row_is_zero_not_nan() {
        for n in [3usize, 16, 40] {
            let mut a = vec![f32::NEG_INFINITY; n];
            let mut b = vec![f64::NEG_INFINITY; n];
            f32::softmax_row(&mut a);
            f64::softmax_row(&mut b);
            assert!(a.iter().all(|&v| v == 0.0) && b.iter().all(|&v| v == 0.0), "{a:?} {b:?}");
        }
    }

    #[test]
    fn f32_softmax_row_matches_f64_for_every_tail_length() {
        // Lengths around the 16-lane width (masked tails), spread and masked (-inf) scores, on
        // every kernel this process can run.
        for &isa in sim::isa::variants_for_test("fast_exp::f32_softmax_row_matches_f64") {
            for n in [1usize, 5, 15, 16, 17, 31, 33, 100, 1792] {
                let x: Vec<f64> = (0..n).map(|i| ((i * 37 % 101) as f64 - 50.0) * 0.4).collect();
                let mut x64 = x.clone();
                if n > 3 {
                    x64[2] = f64::NEG_INFINITY;
                }
                let mut x32: Vec<f32> = x64.iter().map(|&v| v as f32).collect();
                f64::softmax_row(&mut x64);
                softmax_row_f32(isa, &mut x32);
                // An f32 sum of n terms is within (n - 1) eps of the exact sum (in any order of
                // additions); exp adds under 2 eps, the reciprocal and the product one each.
                let eps = f64::from(f32::EPSILON);
                let rel = (n as f64 + 4.0) * eps;
                let sum: f64 = x32.iter().map(|&v| f64::from(v)).sum();
                assert!((sum - 1.0).abs() <= rel + n as f64 * eps, "{isa:?} n {n}: sum {sum}");
                for (a, b) in x32.iter().zip(&x64) {
                    assert!(
                        (f64::from(*a) - b).abs() <= rel * b + 1e-37,
                        "{isa:?} n {n}: {a} vs {b} (tolerance {})",
                        rel * b
                    );
                }
            }
        }
    }
}
