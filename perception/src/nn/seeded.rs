//! Reproducible random tensors for tests and benchmarks (candle's `Tensor::randn` draws from an
//! unseeded thread-local generator, so a failure could not be replayed).

use candle_core::{DType, Device, Shape, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Normal draws `mean + std * z` of `shape` (Box-Muller over ChaCha8 seeded by `seed`), as `dtype`.
pub fn randn(seed: u64, mean: f64, std: f64, shape: impl Into<Shape>, dtype: DType) -> Tensor {
    let shape: Shape = shape.into();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let v: Vec<f64> = (0..shape.elem_count())
        .map(|_| {
            // u1 in (0, 1]: ln(u1) stays finite.
            let u1 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random();
            mean + std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        })
        .collect();
    Tensor::from_vec(v, shape, &Device::Cpu)
        .and_then(|t| t.to_dtype(dtype))
        .expect("a CPU tensor of f64 converts to any float type")
}

#[cfg(test)]
mod tests {
    #[test]
    fn same_seed_same_tensor_and_plausible_moments() {
        let a = super::randn(5, 2.0, 3.0, 20_000, candle_core::DType::F64);
        let b = super::randn(5, 2.0, 3.0, 20_000, candle_core::DType::F64);
        let c = super::randn(6, 2.0, 3.0, 20_000, candle_core::DType::F64);
        let (a, b, c): (Vec<f64>, Vec<f64>, Vec<f64>) =
            (a.to_vec1().unwrap(), b.to_vec1().unwrap(), c.to_vec1().unwrap());
        assert_eq!(a, b);
        assert_ne!(a, c);
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / a.len() as f64;
        assert!((mean - 2.0).abs() < 0.1 && (var.sqrt() - 3.0).abs() < 0.1, "{mean} {var}");
    }
}
