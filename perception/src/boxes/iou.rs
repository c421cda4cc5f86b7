//! Intersection over union of oriented boxes: rotated BEV (exact polygon overlap) and 3-D.

use super::polygon::{area, clip_convex};
use sim::geometry::Box3;

/// Area of the overlap of the two boxes' BEV footprints (exact convex polygon intersection).
pub fn bev_intersection_area(a: &Box3, b: &Box3) -> f64 {
    // Footprints farther apart than their circumscribed circles cannot overlap.
    let reach = (a.l.hypot(a.w) + b.l.hypot(b.w)) / 2.0;
    if (a.x - b.x).hypot(a.y - b.y) > reach {
        return 0.0;
    }
    area(&clip_convex(&a.bev_corners(), &b.bev_corners()))
}

/// Rotated BEV IoU in [0, 1]; 0 when both footprints are degenerate.
pub fn rotated_bev_iou(a: &Box3, b: &Box3) -> f64 {
    let inter = bev_intersection_area(a, b);
    let union = a.l * a.w + b.l * b.w - inter;
    if union <= 0.0 {
        return 0.0;
    }
    (inter / union).clamp(0.0, 1.0)
}

/// 3-D IoU of boxes that rotate about z only: BEV overlap times the z overlap.
pub fn iou_3d(a: &Box3, b: &Box3) -> f64 {
    let z_lo = (a.z - a.h / 2.0).max(b.z - b.h / 2.0);
    let z_hi = (a.z + a.h / 2.0).min(b.z + b.h / 2.0);
    let inter = bev_intersection_area(a, b) * (z_hi - z_lo).max(0.0);
    let union = a.l * a.w * a.h + b.l * b.w * b.h - inter;
    if union <= 0.0 {
        return 0.0;
    }
    (inter / union).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, FRAC_PI_4, PI};

    fn b(x: f64, y: f64, l: f64, w: f64, yaw: f64) -> Box3 {
        Box3 { x, y, z: 0.0, l, w, h: 1.0, yaw }
    }

    #[test]
    fn identical_boxes_have_iou_one() {
        let a = b(3.0, -1.0, 4.5, 1.8, 0.3);
        assert!((rotated_bev_iou(&a, &a) - 1.0).abs() < 1e-12);
        assert!((iou_3d(&a, &a) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn disjoint_boxes_have_iou_zero() {
        assert_eq!(rotated_bev_iou(&b(0.0, 0.0, 4.0, 2.0, 0.0), &b(10.0, 0.0, 4.0, 2.0, 1.0)), 0.0);
        // Close enough for the circle test to pass, yet separated along y.
        assert!(rotated_bev_iou(&b(0.0, 0.0, 4.0, 2.0, 0.0), &b(0.0, 2.5, 4.0, 2.0, 0.0)) < 1e-12);
    }

    #[test]
    fn square_under_its_45_degree_rotation_is_one_over_sqrt2() {
        // The overlap is the regular octagon of apothem 1: area 8 (sqrt 2 - 1), IoU 1/sqrt 2.
        let (a, r) = (b(0.0, 0.0, 2.0, 2.0, 0.0), b(0.0, 0.0, 2.0, 2.0, FRAC_PI_4));
        assert!((bev_intersection_area(&a, &r) - 8.0 * (2f64.sqrt() - 1.0)).abs() < 1e-12);
        assert!((rotated_bev_iou(&a, &r) - FRAC_1_SQRT_2).abs() < 1e-12);
    }

    #[test]
    fn contained_box_iou_is_area_ratio() {
        let (outer, inner) = (b(0.0, 0.0, 4.0, 4.0, 0.2), b(0.3, -0.2, 2.0, 1.0, 1.1));
        assert!((rotated_bev_iou(&outer, &inner) - 2.0 / 16.0).abs() < 1e-12);
    }

    #[test]
    fn boxes_sharing_an_edge_have_iou_zero() {
        let iou = rotated_bev_iou(&b(0.0, 0.0, 4.0, 2.0, 0.0), &b(4.0, 0.0, 4.0, 2.0, 0.0));
        assert!(iou.abs() < 1e-12, "{iou}");
    }

    #[test]
    fn half_shifted_box_is_one_third() {
        // Overlap 2x2 of two 4x2 boxes: 4 / (8 + 8 - 4).
        let iou = rotated_bev_iou(&b(0.0, 0.0, 4.0, 2.0, 0.0), &b(2.0, 0.0, 4.0, 2.0, 0.0));
        assert!((iou - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn iou_is_symmetric_and_blind_to_half_turns() {
        let a = b(0.0, 0.0, 4.6, 1.9, 0.4);
        for (i, o) in [
            b(1.0, 0.5, 4.0, 2.0, -0.7),
            b(-0.4, 0.9, 2.0, 2.0, 2.9),
            b(2.0, 0.0, 5.0, 1.5, FRAC_PI_2),
        ]
        .iter()
        .enumerate()
        {
            let (ab, ba) = (rotated_bev_iou(&a, o), rotated_bev_iou(o, &a));
            assert!(ab > 0.0 && (ab - ba).abs() < 1e-12, "case {i}: {ab} vs {ba}");
            let flipped = Box3 { yaw: o.yaw + PI, ..*o };
            assert!((rotated_bev_iou(&a, &flipped) - ab).abs() < 1e-12, "case {i}");
        }
    }

    #[test]
    fn iou_3d_scales_with_z_overlap() {
        let a = b(0.0, 0.0, 4.0, 2.0, 0.0);
        let raised = Box3 { z: 0.5, ..a };
        // Same footprint, half the height shared: 0.5 / (1 + 1 - 0.5).
        assert!((iou_3d(&a, &raised) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(iou_3d(&a, &Box3 { z: 2.0, ..a }), 0.0);
    }
}
