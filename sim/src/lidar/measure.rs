//! From a ray's first hit to a return: range limits, dropout, range noise, intensity.

use super::preset::SensorSpec;
use super::rng;
use super::scan::Point;
use crate::trajectory::ObjectId;
use crate::world::Surface;

/// The first surface along a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance from the optical centre (m).
    pub range: f64,
    pub object: ObjectId,
    pub surface: Surface,
    /// |cos| of the angle between the ray and the surface normal.
    pub cos_incidence: f64,
}

/// Attenuation of the intensity model per metre of range (an attenuation length of 200 m).
pub(crate) const INTENSITY_FALLOFF: f32 = 1.0 / 200.0;

/// One sensor's measurement model, with its dropout rate as a threshold on 32 random bits.
#[derive(Debug, Clone, Copy)]
pub struct Measurement {
    min_range: f64,
    max_range: f64,
    range_noise: f64,
    /// A ray is lost when the low 32 bits of its draw are below this (0 ..= 2^32).
    drop_below: u64,
    normal: rng::FastNormal,
}

impl Measurement {
    pub fn new(spec: &SensorSpec) -> Measurement {
        // The least x with unit(x) >= dropout: exactly `unit(x) < dropout` as an integer test.
        let p = spec.dropout;
        let unit = |x: u64| (x as f64 + 0.5) * (1.0 / 4_294_967_296.0);
        let mut x = ((p * 4_294_967_296.0 - 0.5).ceil().max(0.0) as u64).min(1 << 32);
        while x > 0 && unit(x - 1) >= p {
            x -= 1;
        }
        while x < 1 << 32 && unit(x) < p {
            x += 1;
        }
        Measurement {
            min_range: spec.min_range,
            max_range: spec.max_range,
            range_noise: spec.range_noise,
            drop_below: x,
            normal: rng::FastNormal::default(),
        }
    }

    /// Turn a beam's hit into a point; `dir` is the beam's unit direction in the sensor frame and
    /// `bits` the ray's draw (`rng::RayDraws::bits`): low half dropout, high half noise. The
    /// draws belong to the ray, not to an order of consumption, so two casters that agree on
    /// geometry agree on noise.
    #[inline]
    pub fn point(&self, ring: usize, dir: [f64; 3], t: f64, h: &Hit, bits: u64) -> Option<Point> {
        if !self.keeps(h.range, bits) {
            return None;
        }
        let r = self.noisy_range(h.range, self.noise_draw(bits));
        Some(Point {
            xyz: [(r * dir[0]) as f32, (r * dir[1]) as f32, (r * dir[2]) as f32],
            intensity: intensity(
                diffuse(h.surface.reflectivity(), h.cos_incidence),
                h.range as f32,
            ),
            t,
            ring: ring as u16,
            object: h.object,
        })
    }

    /// Whether a hit at `range` returns (range limits, then the ray's dropout draw).
    #[inline]
    pub fn keeps(&self, range: f64, bits: u64) -> bool {
        (range >= self.min_range)
            & (range <= self.max_range)
            & ((bits & 0xFFFF_FFFF) >= self.drop_below)
    }

    /// Whether any ray's draw matters (noise or dropout): else a hit in range always returns,
    /// at its exact range, and no draw need be made.
    pub fn draws(&self) -> bool {
        self.range_noise > 0.0 || self.drop_below > 0
    }

    /// Whether the model adds range noise.
    pub fn has_noise(&self) -> bool {
        self.range_noise > 0.0
    }

    /// The standard normal draws' generator (`noise_draw` for many rays at once).
    pub fn normal(&self) -> &rng::FastNormal {
        &self.normal
    }

    /// The ray's standard normal draw (from the high half of its bits).
    #[inline]
    pub fn noise_draw(&self, bits: u64) -> f64 {
        self.normal.draw((bits >> 32) as u32)
    }

    /// The measured range, given the ray's standard normal draw `z`.
    #[inline]
    pub fn noisy_range(&self, range: f64, z: f64) -> f64 {
        let noise = if self.range_noise > 0.0 { self.range_noise * z } else { 0.0 };
        (range + noise).max(0.0)
    }
}

/// The diffuse part of the intensity: reflectivity times |cos| of the incidence angle.
#[inline]
pub fn diffuse(reflectivity: f64, cos_incidence: f64) -> f32 {
    (reflectivity * cos_incidence.clamp(0.0, 1.0)) as f32
}

/// The intensity: the diffuse part attenuated with range (in f32, the point's precision).
#[inline]
pub fn intensity(diffuse: f32, range: f32) -> f32 {
    diffuse * exp_neg(-range * INTENSITY_FALLOFF)
}

/// e^x for x <= 0 in f32 (inputs below -87 give e^-87): 2^k e^r with |r| <= ln 2 / 2 and a
/// degree-6 Taylor polynomial (relative error near f32's rounding). Arithmetic only, so loops
/// over it vectorise.
#[inline]
pub fn exp_neg(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // Adding 1.5 * 2^23 rounds to an integer held in the low mantissa bits.
    const SHIFT: f32 = 12_582_912.0;
    let x = x.max(-87.0);
    let t = x * std::f32::consts::LOG2_E + SHIFT;
    let k = t - SHIFT;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let r2 = r * r;
    let p = ((1.0 + r) + r2 * (0.5 + r * (1.0 / 6.0)))
        + (r2 * r2) * ((1.0 / 24.0 + r * (1.0 / 120.0)) + r2 * (1.0 / 720.0));
    // 2^k from k's low bits: (k + 127) << 23 is the exponent field.
    p * f32::from_bits(t.to_bits().wrapping_add(127) << 23)
}

/// `exp_neg` of eight lanes, bit for bit (the same f32 operations in the same order).
///
/// # Safety
/// The CPU must have AVX2 (`Isa::V3`).
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
pub fn exp_neg_avx2(x: std::arch::x86_64::__m256) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    const SHIFT: f32 = 12_582_912.0;
    let c = _mm256_set1_ps;
    let (add, sub, mul) =
        (|a, b| _mm256_add_ps(a, b), |a, b| _mm256_sub_ps(a, b), |a, b| _mm256_mul_ps(a, b));
    let x = _mm256_max_ps(x, c(-87.0));
    let t = add(mul(x, c(std::f32::consts::LOG2_E)), c(SHIFT));
    let k = sub(t, c(SHIFT));
    let r = sub(sub(x, mul(k, c(LN2_HI))), mul(k, c(LN2_LO)));
    let r2 = mul(r, r);
    let p = add(
        add(add(c(1.0), r), mul(r2, add(c(0.5), mul(r, c(1.0 / 6.0))))),
        mul(mul(r2, r2), add(add(c(1.0 / 24.0), mul(r, c(1.0 / 120.0))), mul(r2, c(1.0 / 720.0)))),
    );
    let scale =
        _mm256_slli_epi32::<23>(_mm256_add_epi32(_mm256_castps_si256(t), _mm256_set1_epi32(127)));
    mul(p, _mm256_castsi256_ps(scale))
}

impl Measurement {
    /// The model's constants for a vectorised pass: min and max range, range noise (sigma) and
    /// the dropout threshold on the low 32 bits of a draw.
    pub fn limits(&self) -> (f64, f64, f64, u64) {
        (self.min_range, self.max_range, self.range_noise, self.drop_below)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{SensorOverrides, SensorPreset};

    fn model(dropout: f64, noise: f64) -> Measurement {
        let o = SensorOverrides {
            dropout: Some(dropout),
            range_noise: Some(noise),
            ..Default::default()
        };
        Measurement::new(&SensorSpec::preset(SensorPreset::Hdl64e).with_overrides(&o).unwrap())
    }

    #[test]
    fn exp_neg_is_exp() {
        for k in 0..=20_000 {
            let x = -(k as f32) * 0.004;
            let (a, b) = (exp_neg(x) as f64, (x as f64).exp());
            assert!((a - b).abs() <= 5e-7 * b, "{x}: {a} vs {b}");
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert!(exp_neg(-1e6) > 0.0 && exp_neg(-1e6) == exp_neg(-87.0));
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn eight_wide_exp_neg_is_exp_neg() {
        use std::arch::x86_64::*;
        let isas = crate::isa::variants_for_test("measure::eight_wide_exp_neg_is_exp_neg");
        if !isas.contains(&crate::isa::Isa::V3) {
            return; // reported as skipped above
        }
        let xs: Vec<f32> = (0..80_000)
            .map(|k| -(k as f32) * 0.0013)
            .chain([0.0, -0.0, -86.9, -87.0, -87.1, -1e6, f32::MIN])
            .collect();
        for c in xs.chunks(8) {
            let mut a = [0.0f32; 8];
            a[..c.len()].copy_from_slice(c);
            let mut got = [0.0f32; 8];
            // SAFETY: V3 is available (checked above), so the CPU has AVX2; the arrays
            // hold 8 lanes.
            unsafe {
                _mm256_storeu_ps(got.as_mut_ptr(), exp_neg_avx2(_mm256_loadu_ps(a.as_ptr())))
            };
            for l in 0..8 {
                assert_eq!(got[l].to_bits(), exp_neg(a[l]).to_bits(), "{}", a[l]);
            }
        }
    }

    #[test]
    fn dropout_threshold_is_the_float_test() {
        for p in [0.0, 1e-12, 0.1, 0.2, 0.5, 0.999_999_9, 1.0] {
            let m = model(p, 0.0);
            let unit = |x: u64| (x as f64 + 0.5) / 4_294_967_296.0;
            assert!(m.drop_below == 0 || unit(m.drop_below - 1) < p, "{p}");
            assert!(m.drop_below == 1 << 32 || unit(m.drop_below) >= p, "{p}");
        }
        assert_eq!(model(0.0, 0.0).drop_below, 0);
        assert_eq!(model(1.0, 0.0).drop_below, 1 << 32);
    }

    /// Over many rays of one key: the configured dropout rate, and range noise of the
    /// configured spread and no bias.
    #[test]
    fn noise_has_the_configured_spread_and_dropout_its_rate() {
        let m = model(0.2, 0.05);
        let draws = rng::RayDraws::new(3, rng::MEASUREMENT, 1, 17);
        let hit = Hit { range: 30.0, object: 0, surface: Surface::Ground, cos_incidence: 0.5 };
        let mut d = Vec::new();
        let n = 2048 * 64;
        for j in 0..2048 {
            for r in 0..64 {
                if let Some(p) = m.point(r, [1.0, 0.0, 0.0], 0.0, &hit, draws.bits(j, r)) {
                    d.push(p.xyz[0] as f64 - 30.0);
                }
            }
        }
        let kept = d.len() as f64 / n as f64;
        assert!((kept - 0.8).abs() < 0.005, "kept {kept}");
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
        assert!(mean.abs() < 0.001 && (sd - 0.05).abs() < 0.001, "mean {mean} sd {sd}");
    }
}
