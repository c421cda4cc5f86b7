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
    /// Queries with a box to regress.
    pub fn num_positive(&self) -> usize {
        self.reg_valid.iter().filter(|&&v| v > 0.5).count()
    }

    /// Queries whose classification target is 1 (every positive for footprint targets, one
    /// per box for centre-peaked ones).
    pub fn num_peaks(&self) -> usize {
        self.cls.iter().filter(|&&c| c >= 1.0).count()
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

/// How the classification target is drawn.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetKind {
    /// Centre-peaked heat: `exp(-d^2 / 2 sigma^2)` inside the footprint (sigma a sixth of the
    /// mean of l and w, at least half `min_radius`), exactly 1 at the query nearest each centre,
    /// so the best-placed cell wins NMS (CenterPoint).
    #[default]
    Gaussian,
    /// 1 everywhere inside the footprint (the first detector's targets: an ablation).
    Footprint,
}

/// Whether query `q` regresses box `b`: inside its footprint or within `min_radius` of its
/// centre (so a box too small for any cell centre still has one).
fn covers(b: &Box3, q: [f64; 2], min_radius: f64) -> bool {
    in_footprint(b, q) || (b.x - q[0]).hypot(b.y - q[1]) <= min_radius
}

/// Targets at the query centres `queries`. Every query that a box covers (`covers`) is a
/// positive that regresses the nearest such box centre; its classification target is that
/// box's heat (`kind`); the query nearest each box centre among those it covers is its peak.
pub fn assign(
    queries: &[[f64; 2]],
    boxes: &[LabeledBox],
    min_radius: f64,
    kind: TargetKind,
) -> Targets {
    assign_relative(queries, None, boxes, min_radius, kind)
}

/// `assign`, the yaw of each code taken relative to its query's reference heading
/// `ref_yaws[i]` when given (`decode_head` adds it back).
pub fn assign_relative(
    queries: &[[f64; 2]],
    ref_yaws: Option<&[f64]>,
    boxes: &[LabeledBox],
    min_radius: f64,
    kind: TargetKind,
) -> Targets {
    let n = queries.len();
    if let Some(r) = ref_yaws {
        assert_eq!(r.len(), n, "one reference heading per query");
    }
    let mut t =
        Targets { cls: vec![0.0; n], reg: vec![0.0; n * CODE_LEN], reg_valid: vec![0.0; n] };
    let dist = |g: &LabeledBox, q: &[f64; 2]| (g.bbox.x - q[0]).hypot(g.bbox.y - q[1]);
    for (i, q) in queries.iter().enumerate() {
        let nearest = boxes
            .iter()
            .filter(|g| covers(&g.bbox, *q, min_radius))
            .map(|g| (g, dist(g, q)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((g, d)) = nearest else { continue };
        t.reg_valid[i] = 1.0;
        let mut b = g.bbox;
        if let Some(r) = ref_yaws {
            b.yaw = sim::geometry::wrap_angle(b.yaw - r[i]);
        }
        t.reg[i * CODE_LEN..(i + 1) * CODE_LEN].copy_from_slice(&encode(&b, g.velocity, *q));
        t.cls[i] = match kind {
            TargetKind::Footprint => 1.0,
            TargetKind::Gaussian => {
                let sigma = ((g.bbox.l + g.bbox.w) / 12.0).max(min_radius / 2.0);
                // Below 1 off the peak (the peak is set below), so only peaks count as positives.
                ((-d * d / (2.0 * sigma * sigma)).exp() as f32).min(0.999)
            }
        };
    }
    if kind == TargetKind::Gaussian {
        for g in boxes {
            let peak = (0..n)
                .filter(|&i| covers(&g.bbox, queries[i], min_radius))
                .min_by(|&a, &b| dist(g, &queries[a]).total_cmp(&dist(g, &queries[b])));
            if let Some(i) = peak {
                t.cls[i] = 1.0;
            }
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
    fn every_positive_regresses_and_the_nearest_cell_is_the_peak() {
        let boxes = [car(0.0, 0.0, 0.0), car(10.0, 0.0, 0.3)];
        let q = [[0.4, 0.4], [1.9, 0.0], [5.0, 0.0], [10.2, 0.1], [9.0, 0.2], [0.0, -0.9]];
        let t = assign(&q, &boxes, 0.8, TargetKind::Gaussian);
        // Inside a footprint: a positive with a code, however far from the centre.
        assert_eq!(t.reg_valid, vec![1.0, 1.0, 0.0, 1.0, 1.0, 1.0]);
        assert_eq!(t.num_positive(), 5);
        // The query nearest each centre is its peak; the others are below it, falling with
        // distance; outside every box the target is 0.
        assert_eq!((t.cls[0], t.cls[3]), (1.0, 1.0));
        assert!(t.cls[5] < 1.0 && t.cls[1] < t.cls[5] && t.cls[2] == 0.0 && t.cls[4] < 1.0);
        assert_eq!(t.num_peaks(), 2);
        // The fourth query regresses the second box: dx = 10 - 10.2.
        assert!((t.reg[3 * CODE_LEN] + 0.2).abs() < 1e-6);
        // Footprint targets: 1 on every positive.
        let f = assign(&q, &boxes, 0.8, TargetKind::Footprint);
        assert_eq!(f.cls, f.reg_valid);
    }

    #[test]
    fn a_box_smaller_than_a_cell_still_gets_a_peak() {
        let tiny = LabeledBox {
            bbox: Box3 { x: 0.3, y: 0.3, z: -1.0, l: 0.4, w: 0.4, h: 1.0, yaw: 0.0 },
            velocity: [0.0, 0.0],
        };
        let t = assign(&[[0.0, 0.0], [0.8, 0.8]], &[tiny], 0.8, TargetKind::Gaussian);
        assert_eq!((t.cls[0], t.reg_valid), (1.0, vec![1.0, 1.0]));
    }

    /// Relative yaw codes: a query whose reference heading is its box's has the code of yaw 0
    /// (bin 0, zero offsets); one whose reference is a quarter turn off has that of -pi/2; every
    /// other value of the code is the absolute one's.
    #[test]
    fn relative_codes_take_the_yaw_from_each_reference() {
        use super::super::box_coding::{decode, group};
        let b = [car(0.0, 0.0, 2.5)];
        let q = [[0.3, 0.1], [-0.5, 0.2]];
        let refs = [2.5, 2.5 + std::f64::consts::FRAC_PI_2];
        let abs = assign(&q, &b, 0.8, TargetKind::Gaussian);
        let rel = assign_relative(&q, Some(&refs), &b, 0.8, TargetKind::Gaussian);
        assert_eq!((&abs.cls, &abs.reg_valid), (&rel.cls, &rel.reg_valid));
        let code = |t: &Targets, i: usize| t.reg[i * CODE_LEN..(i + 1) * CODE_LEN].to_vec();
        let c0 = code(&rel, 0);
        assert!((c0[group::DIR_SCORE.start] - 1.0).abs() < 1e-6);
        assert!(c0[group::DIR_COS.start].abs() < 1e-6 && c0[group::DIR_SIN.start].abs() < 1e-6);
        for i in 0..2 {
            let (ra, rr) = (decode(&code(&abs, i), q[i]).0, decode(&code(&rel, i), q[i]).0);
            assert!((ra.yaw - 2.5).abs() < 1e-5, "absolute yaw {}", ra.yaw);
            let want = sim::geometry::wrap_angle(2.5 - refs[i]);
            assert!(sim::geometry::angle_diff(rr.yaw, want).abs() < 1e-5, "{} vs {want}", rr.yaw);
            assert_eq!(code(&abs, i)[..6], code(&rel, i)[..6]);
            assert_eq!(code(&abs, i)[18..], code(&rel, i)[18..]);
        }
    }
}
