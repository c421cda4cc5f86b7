//! Targets by azimuth, around where the sensor is during one revolution: bin `b` lists every
//! target that a horizontal ray of azimuth in bin `b`, from anywhere in the disc the sensor stays
//! in, could meet, nearest first, each with a lower bound on the horizontal distance at which
//! such a ray can first reach it. Built once per revolution; a column reads one bin.

use std::f64::consts::PI;

pub struct AzimuthBins {
    n: usize,
    /// Bin `b` holds `items[offsets[b]..offsets[b + 1]]`.
    offsets: Vec<u32>,
    items: Vec<Candidate>,
}

/// A target index and the least horizontal distance at which a ray can reach its footprint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub near: f64,
    pub target: u32,
}

/// Rounding slack on the lower distance bound (m).
const NEAR_SLACK: f64 = 1e-6;

impl AzimuthBins {
    /// `footprints[i]` = `[xmin, ymin, xmax, ymax]` of target `i`; the sensor stays within
    /// `radius` of `centre` (an infinite radius puts every target in every bin).
    pub fn new(footprints: &[[f64; 4]], centre: [f64; 2], radius: f64, n: usize) -> AzimuthBins {
        let n = n.max(1);
        let w = 2.0 * PI / n as f64;
        let mut spans: Vec<(f64, u32, i64, i64)> = Vec::with_capacity(footprints.len());
        for (i, f) in footprints.iter().enumerate() {
            let dx = (f[0] - centre[0]).max(centre[0] - f[2]).max(0.0);
            let dy = (f[1] - centre[1]).max(centre[1] - f[3]).max(0.0);
            let near = ((dx * dx + dy * dy).sqrt() - radius - NEAR_SLACK).max(0.0);
            let r = radius + NEAR_SLACK;
            let g = [f[0] - r, f[1] - r, f[2] + r, f[3] + r];
            let inside =
                centre[0] >= g[0] && centre[0] <= g[2] && centre[1] >= g[1] && centre[1] <= g[3];
            let (lo, hi) = if !radius.is_finite() || inside {
                (0, n as i64 - 1)
            } else {
                // A convex set seen from outside spans less than pi, between two of its corners.
                let base = ((g[1] + g[3]) / 2.0 - centre[1]).atan2((g[0] + g[2]) / 2.0 - centre[0]);
                let (mut a0, mut a1) = (f64::INFINITY, f64::NEG_INFINITY);
                for (x, y) in [(g[0], g[1]), (g[2], g[1]), (g[0], g[3]), (g[2], g[3])] {
                    let d = crate::geometry::angle_diff(base, (y - centre[1]).atan2(x - centre[0]));
                    a0 = a0.min(d);
                    a1 = a1.max(d);
                }
                // Two bins of slack each side: one for rounding here, one for `along`'s angle
                // (within 1.2e-5 rad; a bin is 3e-3).
                let lo = ((base + a0 + PI) / w).floor() as i64 - 2;
                let hi = ((base + a1 + PI) / w).floor() as i64 + 2;
                if hi - lo + 1 >= n as i64 {
                    (0, n as i64 - 1)
                } else {
                    (lo, hi)
                }
            };
            spans.push((near, i as u32, lo, hi));
        }
        spans.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let bin = |b: i64| b.rem_euclid(n as i64) as usize;
        let mut offsets = vec![0u32; n + 1];
        for s in &spans {
            for b in s.2..=s.3 {
                offsets[bin(b) + 1] += 1;
            }
        }
        for b in 0..n {
            offsets[b + 1] += offsets[b];
        }
        let mut fill = offsets.clone();
        let mut items = vec![Candidate { near: 0.0, target: 0 }; offsets[n] as usize];
        for s in &spans {
            for b in s.2..=s.3 {
                let k = &mut fill[bin(b)];
                items[*k as usize] = Candidate { near: s.0, target: s.1 };
                *k += 1;
            }
        }
        AzimuthBins { n, offsets, items }
    }

    /// The candidates of horizontal direction `d` (need not be unit, not zero), nearest first.
    #[inline(always)]
    pub fn along(&self, d: [f64; 2]) -> &[Candidate] {
        let a = approx_atan2(d[1], d[0]);
        let b = (((a + PI) * (self.n as f64 / (2.0 * PI))).floor() as i64).rem_euclid(self.n as i64)
            as usize;
        &self.items[self.offsets[b] as usize..self.offsets[b + 1] as usize]
    }
}

/// atan2 within 1.2e-5 rad (Abramowitz and Stegun 4.4.49 on [0, 1], by octant), for picking a
/// bin: the bins' extra slack absorbs the error. Arithmetic only (no libm call, no table).
#[inline(always)]
pub fn approx_atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    let a = if hi > 0.0 { lo / hi } else { 0.0 };
    let s = a * a;
    let mut r = a
        * (0.999_866_0
            + s * (-0.330_299_5 + s * (0.180_141_0 + s * (-0.085_133_0 + s * 0.020_835_1))));
    if ay > ax {
        r = std::f64::consts::FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 {
        -r
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn approx_atan2_is_within_its_bound() {
        let mut worst = 0.0f64;
        for k in 0..200_000 {
            let th = -PI + 2.0 * PI * (k as f64 + 0.37) / 200_000.0;
            let r = 0.01 + (k % 7) as f64 * 3.0;
            let (y, x) = (r * th.sin(), r * th.cos());
            worst = worst.max(crate::geometry::angle_diff(approx_atan2(y, x), y.atan2(x)).abs());
        }
        for (y, x) in [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-1.0, -1.0),
            (-0.0, -1.0),
        ] {
            worst =
                worst.max(crate::geometry::angle_diff(approx_atan2(y, x), f64::atan2(y, x)).abs());
        }
        assert!(worst < 1.2e-5, "{worst}");
    }

    /// Every footprint a ray from anywhere in the disc crosses is a candidate of its direction,
    /// no nearer than the bound says, and candidates come nearest first.
    #[test]
    fn every_footprint_a_ray_crosses_is_a_candidate() {
        let boxes: Vec<[f64; 4]> = (0..40)
            .map(|i| {
                let (x, y) = ((i * 37 % 101) as f64 - 50.0, (i * 53 % 97) as f64 - 48.0);
                [x, y, x + 1.0 + (i % 5) as f64, y + 2.0]
            })
            .collect();
        let (centre, radius) = ([3.0, -2.0], 1.5);
        let bins = AzimuthBins::new(&boxes, centre, radius, 512);
        let mut crossings = 0;
        for k in 0..4000 {
            let a = k as f64 * 0.0123;
            let (r, phi) = (radius * ((k * 7 % 11) as f64 / 10.0), k as f64 * 0.77);
            let p = [centre[0] + r * phi.cos(), centre[1] + r * phi.sin()];
            let d = [a.cos(), a.sin()];
            let cands = bins.along(d);
            assert!(cands.windows(2).all(|w| w[0].near <= w[1].near));
            for (i, b) in boxes.iter().enumerate() {
                let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
                for ax in 0..2 {
                    let (n, f) = ((b[ax] - p[ax]) / d[ax], (b[ax + 2] - p[ax]) / d[ax]);
                    t0 = t0.max(n.min(f));
                    t1 = t1.min(n.max(f));
                }
                if t0 <= t1 {
                    crossings += 1;
                    let c = cands.iter().find(|c| c.target == i as u32);
                    assert!(c.is_some_and(|c| c.near <= t0), "ray {k} misses box {i}");
                }
            }
        }
        assert!(crossings > 2000, "{crossings}");
    }

    #[test]
    fn an_unbounded_sensor_sees_every_target_everywhere() {
        let bins = AzimuthBins::new(
            &[[1.0, 1.0, 2.0, 2.0], [-5.0, 3.0, -4.0, 4.0]],
            [0.0, 0.0],
            f64::INFINITY,
            64,
        );
        for k in 0..64 {
            let a = k as f64 * 0.1;
            assert_eq!(bins.along([a.cos(), a.sin()]).len(), 2);
        }
    }
}
