//! Seeded synthetic scenes: LiDAR-like point clouds of car-shaped boxes (hood lower than the
//! roof) on a ground plane, seen from a sensor at the origin (sensor frame: x forward, y left,
//! z up). A stand-in for simulator frames that needs no SUMO and trains in seconds.

use crate::heads::targets::LabeledBox;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim::geometry::Box3;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticConfig {
    pub seed: u64,
    /// Scenes used for training; the held-out scenes follow them (indices `train..train+val`).
    pub train_scenes: usize,
    pub val_scenes: usize,
    /// BEV area `[x_min, y_min, x_max, y_max]` in which box centres are placed, metres.
    pub area: [f64; 4],
    /// Boxes per scene, inclusive range.
    pub boxes: [usize; 2],
    /// Sensor height above the ground, metres (the ground is at `z = -sensor_height`).
    #[serde(default = "default_height")]
    pub sensor_height: f64,
    /// Points per square metre of surface at 10 m; density falls with the square of range.
    #[serde(default = "default_density")]
    pub density_at_10m: f64,
    /// Ground points per scene.
    #[serde(default = "default_ground")]
    pub ground_points: usize,
}

fn default_height() -> f64 {
    1.8
}
fn default_density() -> f64 {
    60.0
}
fn default_ground() -> usize {
    6000
}

/// One scene: points `[x, y, z, intensity]` and the boxes (velocity 0: the scenes are static).
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub points: Vec<[f32; 4]>,
    pub boxes: Vec<LabeledBox>,
}

/// Scene `index` of the set described by `cfg`; the same (cfg, index) always gives the same scene.
pub fn scene(cfg: &SyntheticConfig, index: usize) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(index as u64);
    let [x0, y0, x1, y1] = cfg.area;
    let ground_z = -cfg.sensor_height;
    let n_boxes = rng.random_range(cfg.boxes[0]..=cfg.boxes[1]);
    let mut boxes: Vec<Box3> = Vec::new();
    for _ in 0..n_boxes * 20 {
        if boxes.len() == n_boxes {
            break;
        }
        let (l, w, h) =
            (rng.random_range(3.6..5.2), rng.random_range(1.6..2.1), rng.random_range(1.4..1.9));
        let b = Box3 {
            x: rng.random_range(x0..x1),
            y: rng.random_range(y0..y1),
            z: ground_z + h / 2.0,
            l,
            w,
            h,
            yaw: rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        };
        // Keep boxes apart and off the sensor.
        let clear =
            b.x.hypot(b.y) > 4.0 && boxes.iter().all(|o| (o.x - b.x).hypot(o.y - b.y) > 5.6);
        if clear {
            boxes.push(b);
        }
    }
    let mut points = Vec::new();
    for b in &boxes {
        box_points(b, cfg.density_at_10m, &mut rng, &mut points);
    }
    ground(cfg, &boxes, &mut rng, &mut points);
    Scene {
        points,
        boxes: boxes.into_iter().map(|bbox| LabeledBox { bbox, velocity: [0.0; 2] }).collect(),
    }
}

/// Fraction of the length taken by the hood, and the hood's height as a fraction of `h`: the
/// car profile is asymmetric so that, as with real cars, the heading is visible in the points.
const HOOD_LENGTH: f64 = 0.3;
const HOOD_HEIGHT: f64 = 0.55;

/// A flat rectangle of a car's surface in box coordinates (x along the heading, front at +l/2):
/// the normal axis and its sign, the offset along it, and the ranges of the other two axes.
struct Panel {
    axis: usize,
    sign: f64,
    offset: f64,
    u: (f64, f64),
    v: (f64, f64),
}

/// The outer surface of a car in box `b`: hood, windshield, roof, front, rear and two-step sides.
fn panels(b: &Box3) -> Vec<Panel> {
    let (hl, hw, hh) = (b.l / 2.0, b.w / 2.0, b.h / 2.0);
    let zh = -hh + HOOD_HEIGHT * b.h;
    let xb = hl - HOOD_LENGTH * b.l;
    let p = |axis, sign, offset, u, v| Panel { axis, sign, offset, u, v };
    let mut out = vec![
        p(0, 1.0, hl, (-hw, hw), (-hh, zh)),
        p(0, 1.0, xb, (-hw, hw), (zh, hh)),
        p(0, -1.0, -hl, (-hw, hw), (-hh, hh)),
        p(2, 1.0, zh, (xb, hl), (-hw, hw)),
        p(2, 1.0, hh, (-hl, xb), (-hw, hw)),
    ];
    for sign in [1.0, -1.0] {
        out.push(p(1, sign, sign * hw, (xb, hl), (-hh, zh)));
        out.push(p(1, sign, sign * hw, (-hl, xb), (-hh, hh)));
    }
    out
}

/// Points on the car surface in `b` where it faces the sensor at the origin.
fn box_points(b: &Box3, density: f64, rng: &mut ChaCha8Rng, out: &mut Vec<[f32; 4]>) {
    let (s, c) = b.yaw.sin_cos();
    let range2 = (b.x * b.x + b.y * b.y).max(1.0);
    let intensity = rng.random_range(0.3..0.9);
    let world = |p: [f64; 3]| [b.x + c * p[0] - s * p[1], b.y + s * p[0] + c * p[1], b.z + p[2]];
    for panel in panels(b) {
        // The two in-plane axes, in increasing order (u first).
        let (ua, va) = match panel.axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let mut centre = [0.0; 3];
        centre[panel.axis] = panel.offset;
        centre[ua] = 0.5 * (panel.u.0 + panel.u.1);
        centre[va] = 0.5 * (panel.v.0 + panel.v.1);
        let mut normal = [0.0; 3];
        normal[panel.axis] = panel.sign;
        let n_w = [c * normal[0] - s * normal[1], s * normal[0] + c * normal[1], normal[2]];
        let fc = world(centre);
        // Visible when the sensor is on the outer side of the panel's plane.
        if n_w[0] * fc[0] + n_w[1] * fc[1] + n_w[2] * fc[2] >= 0.0 {
            continue;
        }
        let area = (panel.u.1 - panel.u.0) * (panel.v.1 - panel.v.0);
        let n = (area * density * 100.0 / range2).round() as usize;
        for _ in 0..n {
            let mut p = centre;
            p[ua] = rng.random_range(panel.u.0..panel.u.1);
            p[va] = rng.random_range(panel.v.0..panel.v.1);
            let q = world(p);
            out.push([q[0] as f32, q[1] as f32, q[2] as f32, intensity as f32]);
        }
    }
}

/// Ground points, denser near the sensor (radius drawn like a rotating LiDAR's rings), none
/// under a box.
fn ground(cfg: &SyntheticConfig, boxes: &[Box3], rng: &mut ChaCha8Rng, out: &mut Vec<[f32; 4]>) {
    let [x0, y0, x1, y1] = cfg.area;
    let r_max = [x0, x1].iter().flat_map(|x| [y0, y1].map(|y| x.hypot(y))).fold(0.0, f64::max);
    let z = -cfg.sensor_height;
    let mut placed = 0;
    while placed < cfg.ground_points {
        let r = 2.0 + (r_max - 2.0) * rng.random::<f64>().powi(2);
        let a = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let (x, y) = (r * a.cos(), r * a.sin());
        placed += 1;
        if x < x0
            || x > x1
            || y < y0
            || y > y1
            || boxes.iter().any(|b| crate::heads::targets::in_footprint(b, [x, y]))
        {
            continue;
        }
        out.push([
            x as f32,
            y as f32,
            (z + rng.random_range(-0.03..0.03)) as f32,
            rng.random_range(0.0..0.3) as f32,
        ]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> SyntheticConfig {
        SyntheticConfig {
            seed: 11,
            train_scenes: 4,
            val_scenes: 2,
            area: [-30.0, -30.0, 30.0, 30.0],
            boxes: [3, 8],
            sensor_height: 1.8,
            density_at_10m: 60.0,
            ground_points: 3000,
        }
    }

    #[test]
    fn deterministic_and_points_lie_on_visible_box_faces_or_ground() {
        let (a, b) = (scene(&cfg(), 3), scene(&cfg(), 3));
        assert_eq!(a, b);
        assert_ne!(a, scene(&cfg(), 4));
        assert!(a.boxes.len() >= 3);
        // The hood is lower than the roof: the front fifth of every box holds no point near the top.
        for g in &a.boxes {
            let b = g.bbox;
            let (s, c) = b.yaw.sin_cos();
            let front_top = a.points.iter().filter(|p| {
                let (dx, dy) = (p[0] as f64 - b.x, p[1] as f64 - b.y);
                b.contains([p[0] as f64, p[1] as f64, p[2] as f64], 1e-3)
                    && c * dx + s * dy > 0.3 * b.l
                    && p[2] as f64 > b.z + 0.3 * b.h
            });
            assert_eq!(front_top.count(), 0, "{b:?}");
        }
        for p in &a.points {
            let on_ground = (p[2] as f64 + 1.8).abs() < 0.031;
            let on_box = a
                .boxes
                .iter()
                .any(|g| g.bbox.contains([p[0] as f64, p[1] as f64, p[2] as f64], 1e-3));
            assert!(on_ground || on_box, "{p:?}");
        }
        // Every box was hit, on the side facing the sensor: the hits' centroid is nearer than the centre.
        for g in &a.boxes {
            let b = g.bbox;
            let hits: Vec<_> = a
                .points
                .iter()
                .filter(|p| b.contains([p[0] as f64, p[1] as f64, p[2] as f64], 1e-3))
                .collect();
            assert!(!hits.is_empty());
            let n = hits.len() as f64;
            let (mx, my) = hits
                .iter()
                .fold((0.0, 0.0), |(x, y), p| (x + p[0] as f64 / n, y + p[1] as f64 / n));
            assert!(
                mx.hypot(my) < b.x.hypot(b.y) - 0.05,
                "box {b:?}: hits centred at ({mx}, {my})"
            );
        }
    }
}
