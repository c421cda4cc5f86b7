//! The one box coding of the project (streamlts.md "Boxes, targets, losses"): a box and its
//! velocity relative to a query centre, as the regression targets of every detection head.

use sim::geometry::{wrap_angle, Box3};
use std::f64::consts::{FRAC_PI_2, PI};

/// Direction bin centres a_k: 0, pi/2, pi, 3pi/2.
pub const DIR_BINS: [f64; 4] = [0.0, FRAC_PI_2, PI, 3.0 * FRAC_PI_2];

/// Velocity targets are the velocity in m/s times this.
pub const VELOCITY_SCALE: f64 = 0.1;

/// Length of one code: `[dx, dy, z, ln l, ln w, ln h]`, 4 cos offsets, 4 sin offsets,
/// 4 bin scores, `[vx, vy] * 0.1`.
pub const CODE_LEN: usize = 20;

/// Where each output group lives in a code; losses are taken per group.
pub mod group {
    use std::ops::Range;
    pub const CENTER: Range<usize> = 0..2;
    pub const Z: Range<usize> = 2..3;
    pub const SIZE: Range<usize> = 3..6;
    pub const DIR_COS: Range<usize> = 6..10;
    pub const DIR_SIN: Range<usize> = 10..14;
    pub const DIR_SCORE: Range<usize> = 14..18;
    pub const VELOCITY: Range<usize> = 18..20;
    /// Every group with its name, in code order.
    pub const ALL: [(&str, Range<usize>); 7] = [
        ("center", CENTER),
        ("z", Z),
        ("size", SIZE),
        ("dir_cos", DIR_COS),
        ("dir_sin", DIR_SIN),
        ("dir_score", DIR_SCORE),
        ("velocity", VELOCITY),
    ];
}

/// Encode `b` (with world-or-frame velocity `v`, same frame as `b`) relative to the BEV query
/// centre `q`. Sizes must be positive.
pub fn encode(b: &Box3, v: [f64; 2], q: [f64; 2]) -> [f32; CODE_LEN] {
    let mut c = [0f32; CODE_LEN];
    c[0] = (b.x - q[0]) as f32;
    c[1] = (b.y - q[1]) as f32;
    c[2] = b.z as f32;
    c[3] = b.l.ln() as f32;
    c[4] = b.w.ln() as f32;
    c[5] = b.h.ln() as f32;
    let (s, co) = b.yaw.sin_cos();
    for (k, a) in DIR_BINS.iter().enumerate() {
        c[group::DIR_COS.start + k] = (co - a.cos()) as f32;
        c[group::DIR_SIN.start + k] = (s - a.sin()) as f32;
        c[group::DIR_SCORE.start + k] = bin_score(b.yaw, *a) as f32;
    }
    c[18] = (v[0] * VELOCITY_SCALE) as f32;
    c[19] = (v[1] * VELOCITY_SCALE) as f32;
    c
}

/// `1 - arccos(cos(theta - a)) / pi`: 1 at the bin centre, 0 opposite it.
fn bin_score(theta: f64, a: f64) -> f64 {
    1.0 - (theta - a).cos().clamp(-1.0, 1.0).acos() / PI
}

/// Decode a code relative to query centre `q` into a box and its velocity. The yaw comes from
/// the cos/sin offsets of the best-scoring bin, so a code need not be self-consistent.
pub fn decode(c: &[f32], q: [f64; 2]) -> (Box3, [f64; 2]) {
    assert_eq!(c.len(), CODE_LEN, "a box code has {CODE_LEN} values");
    let best = (0..4)
        .max_by(|&i, &j| c[group::DIR_SCORE.start + i].total_cmp(&c[group::DIR_SCORE.start + j]))
        .expect("four bins");
    let a = DIR_BINS[best];
    let co = a.cos() + c[group::DIR_COS.start + best] as f64;
    let s = a.sin() + c[group::DIR_SIN.start + best] as f64;
    let b = Box3 {
        x: q[0] + c[0] as f64,
        y: q[1] + c[1] as f64,
        z: c[2] as f64,
        l: (c[3] as f64).exp(),
        w: (c[4] as f64).exp(),
        h: (c[5] as f64).exp(),
        yaw: wrap_angle(s.atan2(co)),
    };
    (b, [c[18] as f64 / VELOCITY_SCALE, c[19] as f64 / VELOCITY_SCALE])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_over_all_yaws() {
        for i in 0..72 {
            let yaw = wrap_angle(-PI + 0.001 + i as f64 * 2.0 * PI / 72.0);
            let b = Box3 { x: 12.3, y: -4.5, z: -1.1, l: 4.4, w: 1.9, h: 1.6, yaw };
            let v = [3.0, -7.5];
            let q = [12.0, -4.0];
            let (d, dv) = decode(&encode(&b, v, q), q);
            for (x, y) in <[f64; 7]>::from(b).iter().zip(<[f64; 7]>::from(d).iter()).take(6) {
                assert!((x - y).abs() < 1e-5, "{b:?} vs {d:?}");
            }
            assert!(
                sim::geometry::angle_diff(b.yaw, d.yaw).abs() < 1e-5,
                "yaw {} vs {}",
                b.yaw,
                d.yaw
            );
            assert!((dv[0] - v[0]).abs() < 1e-5 && (dv[1] - v[1]).abs() < 1e-5);
        }
    }

    #[test]
    fn bin_scores_peak_at_their_bin_and_vanish_opposite() {
        let c = encode(
            &Box3 { x: 0.0, y: 0.0, z: 0.0, l: 1.0, w: 1.0, h: 1.0, yaw: FRAC_PI_2 },
            [0.0; 2],
            [0.0; 2],
        );
        let s = &c[group::DIR_SCORE];
        assert!((s[1] - 1.0).abs() < 1e-6 && s[3].abs() < 1e-6);
        assert!((s[0] - 0.5).abs() < 1e-6 && (s[2] - 0.5).abs() < 1e-6);
        // The offsets of the matching bin are zero: the box points exactly along a_1.
        assert!(
            c[group::DIR_COS.start + 1].abs() < 1e-6 && c[group::DIR_SIN.start + 1].abs() < 1e-6
        );
    }

    #[test]
    fn decode_follows_the_best_bin() {
        // Bin 2 (pi) wins; its offsets turn pi into pi - 0.3.
        let mut c = [0f32; CODE_LEN];
        c[group::DIR_SCORE.start + 2] = 0.9;
        let t = PI - 0.3;
        c[group::DIR_COS.start + 2] = (t.cos() - PI.cos()) as f32;
        c[group::DIR_SIN.start + 2] = (t.sin() - PI.sin()) as f32;
        let (b, _) = decode(&c, [1.0, 2.0]);
        assert!((b.yaw - t).abs() < 1e-5 && (b.x - 1.0).abs() < 1e-9 && (b.l - 1.0).abs() < 1e-9);
    }
}
