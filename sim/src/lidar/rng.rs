//! Deterministic random streams, derived from the scenario seed, so results do not depend on
//! thread scheduling or casting order: ChaCha streams per (purpose, sensor, revolution, column)
//! for set-up draws, and a counter-based generator for the per-ray measurement draws (one
//! hash of (sensor, revolution, column, ring): no state, nothing to seed per column).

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

/// The measurement draws of one sensor's revolution: `bits(column, ring)` is a 64-bit hash of
/// the key and the ray (splitmix64's finaliser over a Weyl sequence indexed by the ray), so
/// any ray's draws can be made in any order, on any thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RayDraws {
    key: u64,
}

impl RayDraws {
    pub fn new(seed: u64, purpose: u64, sensor: u64, revolution: i64) -> RayDraws {
        let mut h = splitmix(seed);
        for v in [purpose, sensor, revolution as u64] {
            h = splitmix(h ^ v);
        }
        RayDraws { key: h }
    }

    /// `bits(column, i)` for every ring i of `out`, in one loop (it vectorises).
    #[inline]
    pub fn fill(&self, column: u32, out: &mut [u64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.bits(column, i);
        }
    }

    /// Rings are u16 (the point format), so (column, ring) -> column * 2^16 + ring is one-to-one.
    #[inline]
    pub fn bits(&self, column: u32, ring: usize) -> u64 {
        let n = ((column as u64) << 16) | ring as u64;
        splitmix(self.key.wrapping_add(n.wrapping_mul(0x9E37_79B9_7F4A_7C15)))
    }
}

#[cfg(target_arch = "x86_64")]
impl RayDraws {
    /// `bits(column, ring0 + l)` in lane l of eight (the same bits: wrapping 64-bit products).
    /// `ring0 + 7` must stay below 2^16.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F and DQ (`Isa::V4`).
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub fn bits_avx512(&self, column: u32, ring0: usize) -> std::arch::x86_64::__m512i {
        use std::arch::x86_64::*;
        let c = |v: u64| _mm512_set1_epi64(v as i64);
        // (column << 16 | ring0) + l = column << 16 | (ring0 + l) while ring0 + l < 2^16.
        let n = _mm512_add_epi64(
            c(((column as u64) << 16) | ring0 as u64),
            _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7),
        );
        let mut z = _mm512_add_epi64(c(self.key), _mm512_mullo_epi64(n, c(0x9E37_79B9_7F4A_7C15)));
        // splitmix
        z = _mm512_add_epi64(z, c(0x9E37_79B9_7F4A_7C15));
        z = _mm512_mullo_epi64(
            _mm512_xor_si512(z, _mm512_srli_epi64::<30>(z)),
            c(0xBF58_476D_1CE4_E5B9),
        );
        z = _mm512_mullo_epi64(
            _mm512_xor_si512(z, _mm512_srli_epi64::<27>(z)),
            c(0x94D0_49BB_1331_11EB),
        );
        _mm512_xor_si512(z, _mm512_srli_epi64::<31>(z))
    }
}

/// A 32-bit draw as a uniform in (0, 1): ample resolution for a dropout test and noise to 6 sigma.
#[inline]
pub fn unit(x: u32) -> f64 {
    (x as f64 + 0.5) * (1.0 / 4_294_967_296.0)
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
    if in_tail(p) {
        normal_tail(p)
    } else {
        normal_central(p)
    }
}

const NORMAL_LOW: f64 = 0.02425;

/// Bins of the inverse-CDF table: the top bits of a 32-bit draw pick one.
const TABLE_BITS: u32 = 12;
const TABLE_BINS: usize = 1 << TABLE_BITS;
/// Bins this near either end (p below 16/4096: 0.8 % of draws) take `normal_from` itself: the
/// inverse CDF curves too fast there for linear interpolation.
const TABLE_EDGE: usize = 16;

/// The inverse normal CDF at the bin edges k / 4096 (f32: ample for a noise draw).
fn normal_table() -> &'static [f32; TABLE_BINS + 1] {
    static TABLE: std::sync::OnceLock<Box<[f32; TABLE_BINS + 1]>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = Box::new([0.0f32; TABLE_BINS + 1]);
        for (k, v) in t.iter_mut().enumerate().take(TABLE_BINS).skip(1) {
            *v = normal_from(k as f64 / TABLE_BINS as f64) as f32;
        }
        t
    })
}

/// A standard normal from a 32-bit draw, fast: the inverse normal CDF at `unit(x)`, linearly
/// interpolated in a table of 4096 bins (within 2e-4 of `normal_from(unit(x))`), and
/// `normal_from` itself in the outermost bins.
#[derive(Clone, Copy)]
pub struct FastNormal {
    table: &'static [f32; TABLE_BINS + 1],
}

impl std::fmt::Debug for FastNormal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("FastNormal")
    }
}

impl Default for FastNormal {
    fn default() -> Self {
        FastNormal { table: normal_table() }
    }
}

impl FastNormal {
    #[inline]
    pub fn draw(&self, x: u32) -> f64 {
        let k = (x >> (32 - TABLE_BITS)) as usize;
        if !(TABLE_EDGE..TABLE_BINS - TABLE_EDGE).contains(&k) {
            return normal_from(unit(x));
        }
        let frac = ((x & ((1 << (32 - TABLE_BITS)) - 1)) as f64 + 0.5)
            * (1.0 / (1u64 << (32 - TABLE_BITS)) as f64);
        let (a, b) = (self.table[k] as f64, self.table[k + 1] as f64);
        a + frac * (b - a)
    }
}

impl FastNormal {
    /// `draw` of the high halves of `bits`, bit for bit, into `out`: the table for every draw
    /// (branch-free: the loop vectorises), then `normal_from` for the few in the outer bins.
    #[inline]
    pub fn draw_high(&self, bits: &[u64], out: &mut [f64]) {
        const LOW: u32 = (1 << (32 - TABLE_BITS)) - 1;
        let scale = 1.0 / (1u64 << (32 - TABLE_BITS)) as f64;
        for (o, b) in out.iter_mut().zip(bits) {
            let x = (*b >> 32) as u32;
            let k =
                ((x >> (32 - TABLE_BITS)) as usize).clamp(TABLE_EDGE, TABLE_BINS - TABLE_EDGE - 1);
            let frac = ((x & LOW) as f64 + 0.5) * scale;
            let (a, b) = (self.table[k] as f64, self.table[k + 1] as f64);
            *o = a + frac * (b - a);
        }
        for (o, b) in out.iter_mut().zip(bits) {
            let x = (*b >> 32) as u32;
            let k = (x >> (32 - TABLE_BITS)) as usize;
            if !(TABLE_EDGE..TABLE_BINS - TABLE_EDGE).contains(&k) {
                *o = normal_from(unit(x));
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl FastNormal {
    /// `draw` of the high halves of eight 64-bit draws, bit for bit: the table for every lane
    /// (two gathers), then `normal_from` for the lanes in the outer bins.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F, DQ and VL (`Isa::V4`).
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    pub fn draw_high_avx512(&self, bits: std::arch::x86_64::__m512i) -> std::arch::x86_64::__m512d {
        use std::arch::x86_64::*;
        const LOW: u64 = (1 << (32 - TABLE_BITS)) - 1;
        let c = |v: u64| _mm512_set1_epi64(v as i64);
        let x = _mm512_srli_epi64::<32>(bits);
        let k_raw = _mm512_srli_epi64::<{ 32 - TABLE_BITS }>(x);
        let k = _mm512_min_epu64(
            _mm512_max_epu64(k_raw, c(TABLE_EDGE as u64)),
            c((TABLE_BINS - TABLE_EDGE - 1) as u64),
        );
        // (x & LOW) < 2^20: exact in f64 either way.
        let scale = _mm512_set1_pd(1.0 / (1u64 << (32 - TABLE_BITS)) as f64);
        let frac = _mm512_mul_pd(
            _mm512_add_pd(_mm512_cvtepi64_pd(_mm512_and_si512(x, c(LOW))), _mm512_set1_pd(0.5)),
            scale,
        );
        let t = self.table.as_ptr();
        // SAFETY: k and k + 1 lie in [TABLE_EDGE, TABLE_BINS - TABLE_EDGE], inside the table.
        let (a, b) = unsafe {
            (
                _mm512_cvtps_pd(_mm512_i64gather_ps::<4>(k, t)),
                _mm512_cvtps_pd(_mm512_i64gather_ps::<4>(_mm512_add_epi64(k, c(1)), t)),
            )
        };
        let o = _mm512_add_pd(a, _mm512_mul_pd(frac, _mm512_sub_pd(b, a)));
        let edge = _mm512_cmplt_epu64_mask(k_raw, c(TABLE_EDGE as u64))
            | _mm512_cmpge_epu64_mask(k_raw, c((TABLE_BINS - TABLE_EDGE) as u64));
        if edge == 0 {
            return o;
        }
        let (mut out, mut xs) = ([0.0f64; 8], [0u64; 8]);
        // SAFETY: both arrays hold eight lanes.
        unsafe {
            _mm512_storeu_pd(out.as_mut_ptr(), o);
            _mm512_storeu_si512(xs.as_mut_ptr() as *mut _, x);
        }
        for l in 0..8 {
            if edge & (1 << l) != 0 {
                out[l] = normal_from(unit(xs[l] as u32));
            }
        }
        // SAFETY: out holds eight lanes.
        unsafe { _mm512_loadu_pd(out.as_ptr()) }
    }
}

/// Whether `normal_from(p)` takes the tail formula.
#[inline]
pub fn in_tail(p: f64) -> bool {
    !(NORMAL_LOW..=1.0 - NORMAL_LOW).contains(&p)
}

/// `normal_from` for p outside the tails: pure arithmetic, no branch.
#[inline]
pub fn normal_central(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e+01,
        2.209460984245205e+02,
        -2.759285104469687e+02,
        1.38357751867269e+02,
        -3.066479806614716e+01,
        2.506628277459239e+00,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e+01,
        1.615858368580409e+02,
        -1.556989798598866e+02,
        6.680131188771972e+01,
        -1.328068155288572e+01,
    ];
    let q = p - 0.5;
    let r = q * q;
    (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
        / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
}

fn normal_tail(p: f64) -> f64 {
    const C: [f64; 6] = [
        -7.784894002430293e-03,
        -3.223964580411365e-01,
        -2.400758277161838e+00,
        -2.549732539343734e+00,
        4.374664141464968e+00,
        2.938163982698783e+00,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-03,
        3.224671290700398e-01,
        2.445134137142996e+00,
        3.754408661907416e+00,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < NORMAL_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_draws_are_reproducible_and_keyed() {
        let a = RayDraws::new(7, MEASUREMENT, 2, 40);
        assert_eq!(a, RayDraws::new(7, MEASUREMENT, 2, 40));
        assert_eq!(a.bits(1000, 33), RayDraws::new(7, MEASUREMENT, 2, 40).bits(1000, 33));
        // Any change of seed, sensor, revolution, column or ring changes the draw.
        let others = [
            RayDraws::new(8, MEASUREMENT, 2, 40),
            RayDraws::new(7, MEASUREMENT, 3, 40),
            RayDraws::new(7, MEASUREMENT, 2, 41),
        ];
        for o in others {
            assert_ne!(o.bits(1000, 33), a.bits(1000, 33));
        }
        assert_ne!(a.bits(1001, 33), a.bits(1000, 33));
        assert_ne!(a.bits(1000, 34), a.bits(1000, 33));
    }

    /// Neighbouring rays and neighbouring keys give independent-looking bits: every output bit
    /// is set about half the time, and the bits of adjacent rays (and of adjacent revolutions)
    /// agree about half the time.
    #[test]
    fn ray_draws_look_independent() {
        let (a, b) = (RayDraws::new(1, MEASUREMENT, 0, 5), RayDraws::new(1, MEASUREMENT, 0, 6));
        let n = 2048 * 64;
        let mut ones = [0u32; 64];
        let (mut same_ring, mut same_rev) = (0u64, 0u64);
        for j in 0..2048u32 {
            for r in 0..64usize {
                let x = a.bits(j, r);
                for (k, o) in ones.iter_mut().enumerate() {
                    *o += ((x >> k) & 1) as u32;
                }
                same_ring += (!(x ^ a.bits(j, r + 1))).count_ones() as u64;
                same_rev += (!(x ^ b.bits(j, r))).count_ones() as u64;
            }
        }
        for (k, o) in ones.iter().enumerate() {
            let f = *o as f64 / n as f64;
            assert!((f - 0.5).abs() < 0.006, "bit {k} set in {f}");
        }
        for s in [same_ring, same_rev] {
            let f = s as f64 / (64.0 * n as f64);
            assert!((f - 0.5).abs() < 0.002, "{f}");
        }
        // Uniforms from either half are uniform: mean 1/2, variance 1/12.
        let us: Vec<f64> = (0..n as u32)
            .flat_map(|i| {
                let x = a.bits(i / 64, (i % 64) as usize);
                [unit(x as u32), unit((x >> 32) as u32)]
            })
            .collect();
        let mean = us.iter().sum::<f64>() / us.len() as f64;
        let var = us.iter().map(|u| (u - mean).powi(2)).sum::<f64>() / us.len() as f64;
        assert!((mean - 0.5).abs() < 0.003 && (var - 1.0 / 12.0).abs() < 0.001, "{mean} {var}");
    }

    #[test]
    fn fast_normal_is_the_inverse_cdf() {
        let f = FastNormal::default();
        let mut worst = 0.0f64;
        for k in 0..2_000_000u64 {
            let x = (k * 2147 + k / 3) as u32;
            worst = worst.max((f.draw(x) - normal_from(unit(x))).abs());
        }
        assert!(worst < 2e-4, "{worst}");
        assert_eq!(f.draw(0), normal_from(unit(0)));
        assert_eq!(f.draw(u32::MAX), normal_from(unit(u32::MAX)));
        let d = RayDraws::new(4, MEASUREMENT, 0, 0);
        let n = 400_000;
        let xs: Vec<f64> =
            (0..n).map(|i| f.draw((d.bits(i / 64, (i % 64) as usize) >> 32) as u32)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let beyond2 = xs.iter().filter(|x| x.abs() > 2.0).count() as f64 / n as f64;
        assert!(
            mean.abs() < 0.006 && (var - 1.0).abs() < 0.006 && (beyond2 - 0.0455).abs() < 0.002,
            "{mean} {var} {beyond2}"
        );
    }

    /// The eight-wide hash and normal draw give the per-ray functions' bits, outer bins included.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn eight_wide_draws_are_the_per_ray_draws() {
        use std::arch::x86_64::*;
        let isas = crate::isa::variants_for_test("rng::eight_wide_draws_are_the_per_ray_draws");
        if !isas.contains(&crate::isa::Isa::V4) {
            return; // reported as skipped above
        }
        let f = FastNormal::default();
        let (mut edges, mut lanes) = (0, 0);
        for (seed, sensor, rev) in [(0, 0, 0), (7, 3, -4), (u64::MAX, 99, 1 << 40)] {
            let d = RayDraws::new(seed, MEASUREMENT, sensor, rev);
            for column in [0u32, 1, 1023, 2047, 65_535, u32::MAX] {
                for ring0 in [0usize, 8, 56, 120] {
                    let (mut got, mut z) = ([0u64; 8], [0.0f64; 8]);
                    // SAFETY: V4 is available (checked above), so the CPU has AVX-512 F, DQ and
                    // VL; the arrays hold 8 lanes.
                    unsafe {
                        let v = d.bits_avx512(column, ring0);
                        _mm512_storeu_si512(got.as_mut_ptr() as *mut _, v);
                        _mm512_storeu_pd(z.as_mut_ptr(), f.draw_high_avx512(v));
                    }
                    let want: Vec<u64> = (0..8).map(|l| d.bits(column, ring0 + l)).collect();
                    assert_eq!(got.to_vec(), want, "{seed} {sensor} {rev} {column} {ring0}");
                    let mut z_want = [0.0f64; 8];
                    f.draw_high(&want, &mut z_want);
                    assert_eq!(z.map(f64::to_bits), z_want.map(f64::to_bits));
                    lanes += 8;
                }
            }
        }
        // Draws chosen to land in the outer bins and on every bin edge.
        for x in [
            0u32,
            1,
            0x00FF_FFFF,
            0x0100_0000,
            0xFEFF_FFFF,
            0xFF00_0000,
            u32::MAX,
            0x7FFF_FFFF,
            0x8000_0000,
        ] {
            let bits = [(x as u64) << 32; 8];
            let mut z = [0.0f64; 8];
            // SAFETY: as above.
            unsafe {
                _mm512_storeu_pd(
                    z.as_mut_ptr(),
                    f.draw_high_avx512(_mm512_loadu_si512(bits.as_ptr() as *const _)),
                )
            };
            assert_eq!(z[0].to_bits(), f.draw(x).to_bits(), "{x:#x}");
            edges += !(TABLE_EDGE..TABLE_BINS - TABLE_EDGE)
                .contains(&((x >> (32 - TABLE_BITS)) as usize)) as usize;
        }
        assert!(lanes > 500 && edges >= 4, "{lanes} {edges}");
    }

    #[test]
    fn normal_draws_have_unit_moments_and_known_quantiles() {
        assert!((normal_from(0.975) - 1.959963984540054).abs() < 1e-8);
        assert!((normal_from(0.01) + 2.326347874040841).abs() < 1e-8);
        let mut r = stream(1, 0, 0, 0, 0);
        let n = 200_000;
        let xs: Vec<f64> = (0..n)
            .map(|_| normal_from((rand::Rng::random::<u32>(&mut r) as f64 + 0.5) / 4_294_967_296.0))
            .collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "{mean} {var}");
    }
}
