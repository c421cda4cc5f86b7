//! Seeded synthetic sequences for the tests that prove time is used: boxes moving at 10-20 m/s
//! (and static ones) around a rotating LiDAR at the origin whose sweep starts at a random
//! azimuth and time in each sequence, so neither azimuth nor heading reveals how long ago a
//! box was scanned. Every point carries its firing time and is placed where its box was at
//! that time (the motion distortion of a real sweep).

use crate::heads::targets::LabeledBox;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::geometry::Box3;
use std::f64::consts::{PI, TAU};

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceConfig {
    pub seed: u64,
    /// Frames per sequence (the window).
    pub frames: usize,
    /// Revolutions per second.
    pub rate_hz: f64,
    /// Moving and static boxes per sequence, inclusive ranges.
    pub moving: [usize; 2],
    pub stationary: [usize; 2],
    /// Speed of the moving boxes, m/s.
    pub speed: [f64; 2],
    /// Distance of the box centres from the sensor at the last frame, metres.
    pub radius: [f64; 2],
    /// Points per box per revolution (on its four sides).
    pub points_per_box: usize,
}

impl SequenceConfig {
    /// The time experiment's sequences: 4 frames at 10 Hz, 1-2 boxes moving at 10-20 m/s and
    /// one static box, 8-18 m from the sensor, 40 points a box.
    pub fn small(seed: u64) -> SequenceConfig {
        SequenceConfig {
            seed,
            frames: 4,
            rate_hz: 10.0,
            moving: [1, 2],
            stationary: [1, 1],
            speed: [10.0, 20.0],
            radius: [8.0, 18.0],
            points_per_box: 40,
        }
    }
}

/// One point: sensor-frame position, absolute firing time, index of its box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeqPoint {
    pub xyz: [f64; 3],
    pub t: f64,
    pub object: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SeqFrame {
    /// End of the revolution (conventions.md).
    pub t_aligned: f64,
    pub points: Vec<SeqPoint>,
    /// Every box at `t_aligned`, with its velocity.
    pub aligned: Vec<LabeledBox>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    pub frames: Vec<SeqFrame>,
    /// Azimuth (sensor frame) where every revolution starts.
    pub sweep_start: f64,
}

/// Sequence `index` of the set `cfg` describes (same inputs, same sequence).
pub fn sequence(cfg: &SequenceConfig, index: usize) -> Sequence {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(index as u64);
    let period = 1.0 / cfg.rate_hz;
    let sweep_start = rng.random_range(-PI..PI);
    let t0 = 2.0 + rng.random_range(0.0..period);
    let t_end = t0 + cfg.frames as f64 * period;
    let n_moving = rng.random_range(cfg.moving[0]..=cfg.moving[1]);
    let n_static = rng.random_range(cfg.stationary[0]..=cfg.stationary[1]);
    // Boxes at the last t_aligned, kept apart over the whole sequence.
    let mut boxes: Vec<LabeledBox> = Vec::new();
    for attempt in 0..200 {
        if boxes.len() == n_moving + n_static {
            break;
        }
        let moving = boxes.len() < n_moving;
        let (r, a) = (rng.random_range(cfg.radius[0]..cfg.radius[1]), rng.random_range(-PI..PI));
        let yaw = rng.random_range(-PI..PI);
        let speed = if moving { rng.random_range(cfg.speed[0]..cfg.speed[1]) } else { 0.0 };
        let b = LabeledBox {
            bbox: Box3 {
                x: r * a.cos(),
                y: r * a.sin(),
                z: -1.0,
                l: rng.random_range(4.0..4.8),
                w: rng.random_range(1.7..2.0),
                h: 1.5,
                yaw,
            },
            velocity: [speed * yaw.cos(), speed * yaw.sin()],
        };
        let span = cfg.frames as f64 * period;
        let at = |g: &LabeledBox, dt: f64| {
            [g.bbox.x + g.velocity[0] * dt, g.bbox.y + g.velocity[1] * dt]
        };
        let clear = (0..=4).all(|s| {
            let dt = -span * s as f64 / 4.0;
            let p = at(&b, dt);
            p[0].hypot(p[1]) > 4.0
                && boxes.iter().all(|o| {
                    let q = at(o, dt);
                    (p[0] - q[0]).hypot(p[1] - q[1]) > 6.0
                })
        });
        if clear || attempt == 199 {
            boxes.push(b);
        }
    }
    let frames = (0..cfg.frames)
        .map(|k| {
            let start = t0 + k as f64 * period;
            let t_aligned = start + period;
            let shift = |g: &LabeledBox, t: f64| {
                let dt = t - t_end;
                LabeledBox {
                    bbox: Box3 {
                        x: g.bbox.x + g.velocity[0] * dt,
                        y: g.bbox.y + g.velocity[1] * dt,
                        ..g.bbox
                    },
                    velocity: g.velocity,
                }
            };
            // The firing time of azimuth `az` in this revolution.
            let fire = |az: f64| start + (az - sweep_start).rem_euclid(TAU) / TAU * period;
            let mut points = Vec::new();
            for (i, g) in boxes.iter().enumerate() {
                for _ in 0..cfg.points_per_box {
                    // A point on one of the four sides, in box coordinates.
                    let (hl, hw) = (g.bbox.l / 2.0, g.bbox.w / 2.0);
                    let u = rng.random_range(0.0..2.0 * (g.bbox.l + g.bbox.w));
                    let (px, py) = if u < g.bbox.l {
                        (u - hl, hw)
                    } else if u < 2.0 * g.bbox.l {
                        (u - g.bbox.l - hl, -hw)
                    } else if u < 2.0 * g.bbox.l + g.bbox.w {
                        (hl, u - 2.0 * g.bbox.l - hw)
                    } else {
                        (-hl, u - 2.0 * g.bbox.l - g.bbox.w - hw)
                    };
                    let pz = rng.random_range(-g.bbox.h / 2.0..g.bbox.h / 2.0);
                    let place = |t: f64| {
                        let b = shift(g, t).bbox;
                        let (s, c) = b.yaw.sin_cos();
                        [b.x + c * px - s * py, b.y + s * px + c * py, b.z + pz]
                    };
                    // Where the point is when its azimuth fires (two fixed-point steps).
                    let mut t = fire(g.bbox.y.atan2(g.bbox.x));
                    for _ in 0..3 {
                        let p = place(t);
                        t = fire(p[1].atan2(p[0]));
                    }
                    points.push(SeqPoint { xyz: place(t), t, object: i });
                }
            }
            SeqFrame {
                t_aligned,
                points,
                aligned: boxes.iter().map(|g| shift(g, t_aligned)).collect(),
            }
        })
        .collect();
    Sequence { frames, sweep_start }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn cfg() -> SequenceConfig {
        SequenceConfig::small(3)
    }

    #[test]
    fn points_fire_in_their_revolution_where_their_box_was() {
        let s = sequence(&cfg(), 2);
        assert_eq!(s, sequence(&cfg(), 2));
        assert_ne!(s.sweep_start, sequence(&cfg(), 3).sweep_start);
        for (k, f) in s.frames.iter().enumerate() {
            if k > 0 {
                assert!((f.t_aligned - s.frames[k - 1].t_aligned - 0.1).abs() < 1e-9);
            }
            for p in &f.points {
                assert!(p.t > f.t_aligned - 0.1 - 1e-9 && p.t <= f.t_aligned + 1e-9);
                // The box at the point's own time contains it.
                let g = &f.aligned[p.object];
                let dt = p.t - f.t_aligned;
                let b = Box3 {
                    x: g.bbox.x + g.velocity[0] * dt,
                    y: g.bbox.y + g.velocity[1] * dt,
                    ..g.bbox
                };
                assert!(b.contains(p.xyz, 1e-3), "{p:?} not on {b:?}");
                // Its time is its azimuth's in this sweep.
                let want = f.t_aligned - 0.1
                    + (p.xyz[1].atan2(p.xyz[0]) - s.sweep_start).rem_euclid(TAU) / TAU * 0.1;
                assert!((p.t - want).abs() < 1e-6);
            }
        }
        let speeds: Vec<f64> =
            s.frames[0].aligned.iter().map(|g| g.velocity[0].hypot(g.velocity[1])).collect();
        assert!(speeds.contains(&0.0) && speeds.iter().any(|&v| (10.0..20.0).contains(&v)));
    }
}
