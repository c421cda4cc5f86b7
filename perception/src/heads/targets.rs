//! Training targets of a center-based head at a set of BEV query centres.

use super::box_coding::{encode, CODE_LEN};
use sim::geometry::Box3;

/// A ground-truth box with its velocity `[vx, vy]` (m/s), both in the frame of the queries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabeledBox {
    pub bbox: Box3,
    pub velocity: [f64; 2],
}

/// Per-query targets: classification (0/1), box codes, and whether the code is to be learned.
#[derive(Debug, Clone, PartialEq)]
pub struct Targets {
    pub cls: Vec<f32>,
    /// `[N * CODE_LEN]`, row-major; rows with `reg_valid == 0` are zero.
    pub reg: Vec<f32>,
    pub reg_valid: Vec<f32>,
}

impl Targets {
    pub fn num_positive(&self) -> usize {
        self.cls.iter().filter(|&&c| c > 0.5).count()
    }
}

/// Whether BEV point `p` lies inside the rotated footprint of `b`.
pub fn in_footprint(b: &Box3, p: [f64; 2]) -> bool {
    let (s, c) = b.yaw.sin_cos();
    let (dx, dy) = (p[0] - b.x, p[1] - b.y);
    (c * dx + s * dy).abs() <= b.l / 2.0 && (-s * dx + c * dy).abs() <= b.w / 2.0
}

/// The radius around a GT centre within which a query regresses that box:
/// `max(mean(l, w) / 2, min_radius)` (streamlts.md uses 0.8 m).
pub fn regression_radius(b: &Box3, min_radius: f64) -> f64 {
    ((b.l + b.w) / 4.0).max(min_radius)
}

/// Targets at the query centres `queries`: positive where a centre is inside a box footprint;
/// the code of the nearest box centre within its regression radius, if any.
pub fn assign(queries: &[[f64; 2]], boxes: &[LabeledBox], min_radius: f64) -> Targets {
    let n = queries.len();
    let mut t =
        Targets { cls: vec![0.0; n], reg: vec![0.0; n * CODE_LEN], reg_valid: vec![0.0; n] };
    for (i, q) in queries.iter().enumerate() {
        if boxes.iter().any(|g| in_footprint(&g.bbox, *q)) {
            t.cls[i] = 1.0;
        }
        let nearest = boxes
            .iter()
            .map(|g| (g, (g.bbox.x - q[0]).hypot(g.bbox.y - q[1])))
            .filter(|(g, d)| *d <= regression_radius(&g.bbox, min_radius))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((g, _)) = nearest {
            t.reg_valid[i] = 1.0;
            t.reg[i * CODE_LEN..(i + 1) * CODE_LEN]
                .copy_from_slice(&encode(&g.bbox, g.velocity, *q));
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f64, y: f64, yaw: f64) -> LabeledBox {
        LabeledBox {
            bbox: Box3 { x, y, z: -1.0, l: 4.0, w: 2.0, h: 1.5, yaw },
            velocity: [1.0, 0.0],
        }
    }

    #[test]
    fn footprint_is_rotated() {
        let b = car(0.0, 0.0, std::f64::consts::FRAC_PI_2).bbox;
        assert!(in_footprint(&b, [0.0, 1.9]) && !in_footprint(&b, [1.9, 0.0]));
    }

    #[test]
    fn positives_inside_regression_near_centre() {
        let boxes = [car(0.0, 0.0, 0.0), car(10.0, 0.0, 0.3)];
        let q = [[0.4, 0.4], [1.9, 0.0], [5.0, 0.0], [10.2, 0.1]];
        let t = assign(&q, &boxes, 0.8);
        assert_eq!(t.cls, vec![1.0, 1.0, 0.0, 1.0]);
        // (1.9, 0) is inside the first car but 1.9 m > radius 1.5 m from its centre.
        assert_eq!(t.reg_valid, vec![1.0, 0.0, 0.0, 1.0]);
        // The second query regresses the second box: dx = 10 - 10.2.
        assert!((t.reg[3 * CODE_LEN] + 0.2).abs() < 1e-6);
        assert_eq!(t.num_positive(), 3);
    }
}
