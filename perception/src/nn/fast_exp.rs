//! `exp` for the softmax kernels: f32 by range reduction and a degree-6 polynomial that the
//! compiler vectorises (libm's `expf` is a call per element, the attention's main cost);
//! f64 (gradient checks) keeps the exact `exp`.

pub trait FastExp: Copy {
    fn fast_exp(self) -> Self;
}

impl FastExp for f64 {
    fn fast_exp(self) -> f64 {
        self.exp()
    }
}

impl FastExp for f32 {
    /// Relative error below 2e-7 on [-87, 88]; inputs below -87 (masked scores) give ~1e-38.
    #[inline(always)]
    fn fast_exp(self) -> f32 {
        let x = self.clamp(-87.0, 88.0);
        // Round to nearest by the 1.5 * 2^23 trick: no libm call, so the loop vectorises.
        const SHIFT: f32 = 12_582_912.0;
        let n = (x * std::f32::consts::LOG2_E + SHIFT) - SHIFT;
        // x - n ln2 with ln2 split in two, so r stays exact to f32 precision.
        let r = x - n * 0.693_145_75 - n * 1.428_606_8e-6;
        let p = 1.0 + r * (1.0 + r * (0.5 + r * (0.166_666_67 + r * (0.041_666_41 + r * (0.008_333_452 + r * 0.001_393_6)))));
        p * f32::from_bits(((n as i32 + 127) as u32) << 23)
    }
}

/// `row[i] = exp(row[i] - max)` and returns the sum, with AVX2/FMA when the CPU has them.
pub fn exp_shifted_sum<T: FastExp + num_traits::Float>(row: &mut [T], max: T) -> T {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function is compiled for.
        return unsafe { exp_shifted_sum_avx2(row, max) };
    }
    exp_shifted_sum_generic(row, max)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp_shifted_sum_avx2<T: FastExp + num_traits::Float>(row: &mut [T], max: T) -> T {
    exp_shifted_sum_generic(row, max)
}

#[inline(always)]
fn exp_shifted_sum_generic<T: FastExp + num_traits::Float>(row: &mut [T], max: T) -> T {
    row.iter_mut().for_each(|s| *s = (*s - max).fast_exp());
    row.iter().fold(T::zero(), |a, &b| a + b)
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
}
