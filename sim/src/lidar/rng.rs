//! Deterministic random streams: one per (purpose, sensor, revolution, column), derived from
//! the scenario seed, so results do not depend on thread scheduling or casting order.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub const PHASE: u64 = 1;
pub const MEASUREMENT: u64 = 2;
pub const BUILDINGS: u64 = 3;

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub fn stream(seed: u64, purpose: u64, sensor: u64, revolution: i64, column: u64) -> ChaCha8Rng {
    let mut h = splitmix(seed);
    for v in [purpose, sensor, revolution as u64, column] {
        h = splitmix(h ^ v);
    }
    ChaCha8Rng::seed_from_u64(h)
}

/// A standard normal from one uniform in (0, 1): the inverse normal CDF (Acklam's rational
/// approximation, relative error below 1.2e-9). One draw per normal, and no transcendental
/// function outside the 5 % tails.
pub fn normal_from(p: f64) -> f64 {
    const A: [f64; 6] = [-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02, 1.38357751867269e+02, -3.066479806614716e+01, 2.506628277459239e+00];
    const B: [f64; 5] = [-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02, 6.680131188771972e+01, -1.328068155288572e+01];
    const C: [f64; 6] = [-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00, -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00];
    const D: [f64; 4] = [7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00, 3.754408661907416e+00];
    const LOW: f64 = 0.02425;
    let tail = |q: f64| (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5]) / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0);
    if p < LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_draws_have_unit_moments_and_known_quantiles() {
        assert!((normal_from(0.975) - 1.959963984540054).abs() < 1e-8);
        assert!((normal_from(0.01) + 2.326347874040841).abs() < 1e-8);
        let mut r = stream(1, 0, 0, 0, 0);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| normal_from((rand::Rng::random::<u32>(&mut r) as f64 + 0.5) / 4_294_967_296.0)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "{mean} {var}");
    }
}
