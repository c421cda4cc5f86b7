//! Per-query timestamps (streamlts.md "Memory queue and time", paper Eq. 3): the firing time of
//! an observing agent's points nearest in azimuth to a query's centre, from an azimuth table of
//! that agent's revolution in its OWN sensor frame. The model sees ages `t_aligned - tau`.

use sim::geometry::Pose;
use std::f64::consts::TAU;

/// Mean firing time per azimuth bin of one revolution (absolute seconds, f64), empty bins
/// filled from their neighbours.
#[derive(Debug, Clone, PartialEq)]
pub struct AzimuthTimeTable {
    times: Vec<f64>,
}

impl AzimuthTimeTable {
    /// From the revolution's points `(x, y, t)` in the sensor frame as fired; None without
    /// points. `bins` (e.g. 360) split the circle from azimuth -pi.
    pub fn from_points(
        points: impl IntoIterator<Item = (f64, f64, f64)>,
        bins: usize,
    ) -> Option<Self> {
        assert!(bins >= 2, "an azimuth table needs at least two bins");
        let (mut sum, mut n) = (vec![0.0; bins], vec![0usize; bins]);
        for (x, y, t) in points {
            let b = bin_of(y.atan2(x), bins);
            sum[b] += t;
            n[b] += 1;
        }
        let filled: Vec<usize> = (0..bins).filter(|&b| n[b] > 0).collect();
        if filled.is_empty() {
            return None;
        }
        let mut times: Vec<f64> =
            (0..bins).map(|b| if n[b] > 0 { sum[b] / n[b] as f64 } else { f64::NAN }).collect();
        // The span of one revolution's times; a jump of more than half of it between two
        // neighbours is where the sweep starts and ends, not to be interpolated across.
        let lo = filled.iter().map(|&b| times[b]).fold(f64::INFINITY, f64::min);
        let hi = filled.iter().map(|&b| times[b]).fold(f64::NEG_INFINITY, f64::max);
        let seam = (hi - lo) / 2.0;
        for b in 0..bins {
            if n[b] > 0 {
                continue;
            }
            // The nearest filled bins before and after (circularly) and their distances.
            let before = (1..bins).map(|d| ((b + bins - d) % bins, d)).find(|&(i, _)| n[i] > 0);
            let after = (1..bins).map(|d| ((b + d) % bins, d)).find(|&(i, _)| n[i] > 0);
            let (Some((i, di)), Some((j, dj))) = (before, after) else { continue };
            let (ti, tj) = (times[i], times[j]);
            times[b] = if (tj - ti).abs() <= seam || seam == 0.0 {
                ti + (tj - ti) * di as f64 / (di + dj) as f64
            } else if di <= dj {
                ti
            } else {
                tj
            };
        }
        Some(AzimuthTimeTable { times })
    }

    pub fn bins(&self) -> usize {
        self.times.len()
    }

    /// tau of a point at `(x, y)` in the agent's sensor frame.
    pub fn time_at_sensor_xy(&self, x: f64, y: f64) -> f64 {
        self.times[bin_of(y.atan2(x), self.times.len())]
    }

    /// tau of a world point, seen from the agent's sensor at `sensor` (its world pose, e.g. at
    /// the revolution's end): the azimuth is the agent's own, whatever frame the query lives in.
    pub fn time_at_world(&self, sensor: &Pose, world: [f64; 3]) -> f64 {
        let p = sensor.inverse_transform_point(world);
        self.time_at_sensor_xy(p[0], p[1])
    }
}

fn bin_of(azimuth: f64, bins: usize) -> usize {
    let u = (azimuth + std::f64::consts::PI) / TAU;
    ((u * bins as f64).floor() as isize).rem_euclid(bins as isize) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One sweep of `columns` columns at `f` Hz starting at `t0` from azimuth -pi, counter-
    /// clockwise, one point per column at `range`, skipping columns in `gaps`.
    fn sweep(
        columns: usize,
        f: f64,
        t0: f64,
        gaps: &[std::ops::Range<usize>],
    ) -> Vec<(f64, f64, f64)> {
        (0..columns)
            .filter(|j| !gaps.iter().any(|g| g.contains(j)))
            .map(|j| {
                let phi = -std::f64::consts::PI + TAU * (j as f64 + 0.5) / columns as f64;
                let t = t0 + (j as f64 + 0.5) / columns as f64 / f;
                (20.0 * phi.cos(), 20.0 * phi.sin(), t)
            })
            .collect()
    }

    #[test]
    fn a_query_gets_the_time_its_azimuth_fired_within_one_bin() {
        let (f, t0, bins) = (10.0, 3.4, 360);
        let table = AzimuthTimeTable::from_points(sweep(2048, f, t0, &[]), bins).unwrap();
        let bin_time = 1.0 / f / bins as f64;
        for k in 0..100 {
            let phi = -std::f64::consts::PI + TAU * (k as f64 + 0.37) / 100.0;
            let want = t0 + (phi + std::f64::consts::PI) / (TAU * f);
            let got = table.time_at_sensor_xy(7.0 * phi.cos(), 7.0 * phi.sin());
            assert!((got - want).abs() <= bin_time, "azimuth {phi}: {got} vs {want}");
        }
    }

    #[test]
    fn empty_bins_are_filled_and_the_seam_is_not_interpolated_across() {
        let (f, t0) = (10.0, 1.0);
        // A 40-degree shadow in the middle of the sweep and one at its seam (start/end).
        let gaps = [900..1130, 0..20, 2030..2048];
        let table = AzimuthTimeTable::from_points(sweep(2048, f, t0, &gaps), 360).unwrap();
        assert!(table.times.iter().all(|t| t.is_finite()));
        // Inside the shadow: interpolated along the sweep, within two bins of the truth.
        let phi = -std::f64::consts::PI + TAU * 1000.0 / 2048.0;
        let want = t0 + 1000.0 / 2048.0 / f;
        let got = table.time_at_sensor_xy(phi.cos(), phi.sin());
        assert!((got - want).abs() < 2.0 / f / 360.0, "{got} vs {want}");
        // At the seam (azimuth pi, where the sweep ends and starts): the nearer side's time,
        // never the middle of the revolution: the first bin is 3 bins from the sweep's
        // first points and 4 from its last, the last bin the other way round.
        let start = table.time_at_sensor_xy(-1.0, -1e-3);
        let end = table.time_at_sensor_xy(-1.0, 1e-3);
        assert!((start - t0).abs() < 0.01 && (end - (t0 + 0.1)).abs() < 0.01, "{start} {end}");
    }

    #[test]
    fn a_cooperator_at_a_rotated_pose_uses_its_own_azimuth() {
        let (f, t0) = (10.0, 5.0);
        let table = AzimuthTimeTable::from_points(sweep(1024, f, t0, &[]), 360).unwrap();
        // The cooperator stands at (30, 10) facing +y (yaw 90 degrees). A world point due
        // north of it lies at azimuth 0 in its frame: the middle of its sweep.
        let pose = Pose {
            x: 30.0,
            y: 10.0,
            z: 2.0,
            roll: 0.0,
            pitch: 0.0,
            yaw: std::f64::consts::FRAC_PI_2,
        };
        let got = table.time_at_world(&pose, [30.0, 25.0, 1.0]);
        assert!((got - (t0 + 0.05)).abs() < 1.0 / f / 360.0, "{got}");
        // Read in the world's axes instead (azimuth 90 degrees), the answer would be 25 ms off.
        assert!((table.time_at_sensor_xy(0.0, 15.0) - got).abs() > 0.02);
    }

    #[test]
    fn no_points_no_table() {
        assert_eq!(AzimuthTimeTable::from_points(std::iter::empty(), 360), None);
    }
}
