//! The one conversion between our frame (right-handed: x east, y north, z up; radians) and
//! CARLA's (left-handed: y flipped; degrees; poses `[x, y, z, roll, yaw, pitch]` as OPV2V and
//! OpenCOOD store them).
//!
//! Mirroring y maps a rotation Rz(yaw) Ry(pitch) Rx(roll) to Rz(-yaw) Ry(pitch) Rx(-roll), and
//! CARLA's matrix for (roll, yaw, pitch) is Rz(yaw) Ry(-pitch) Rx(-roll) in its own axes, so
//! CARLA's angles are (roll, -yaw, -pitch) in degrees.

use crate::geometry::{wrap_angle, Box3, Pose};

/// Our pose -> CARLA `[x, y, z, roll, yaw, pitch]` (degrees).
pub fn pose_to_carla(p: &Pose) -> [f64; 6] {
    [p.x, -p.y, p.z, p.roll.to_degrees(), -p.yaw.to_degrees(), -p.pitch.to_degrees()]
}

/// CARLA `[x, y, z, roll, yaw, pitch]` (degrees) -> our pose.
pub fn pose_from_carla(c: &[f64; 6]) -> Pose {
    Pose {
        x: c[0],
        y: -c[1],
        z: c[2],
        roll: wrap_angle(c[3].to_radians()),
        pitch: wrap_angle(-c[5].to_radians()),
        yaw: wrap_angle(-c[4].to_radians()),
    }
}

/// A point in our frame -> CARLA's (and back: the map is its own inverse).
pub fn point_to_carla(p: [f64; 3]) -> [f64; 3] {
    [p[0], -p[1], p[2]]
}

/// An OPV2V vehicle entry: `location` (box centre at ground level), `center` (offset of the box
/// centre from it), `extent` (half sizes), `angle` (`[roll, yaw, pitch]` degrees), CARLA frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CarlaBox {
    pub location: [f64; 3],
    pub center: [f64; 3],
    pub extent: [f64; 3],
    pub angle: [f64; 3],
}

pub fn box_to_carla(b: &Box3) -> CarlaBox {
    let ground = point_to_carla([b.x, b.y, b.z - b.h / 2.0]);
    CarlaBox {
        location: ground,
        center: [0.0, 0.0, b.h / 2.0],
        extent: [b.l / 2.0, b.w / 2.0, b.h / 2.0],
        angle: [0.0, -b.yaw.to_degrees(), 0.0],
    }
}

/// As OpenCOOD reads it: centre = location + center, size = 2 extent, yaw from angle[1].
pub fn box_from_carla(c: &CarlaBox) -> Box3 {
    let p = point_to_carla([
        c.location[0] + c.center[0],
        c.location[1] + c.center[1],
        c.location[2] + c.center[2],
    ]);
    Box3 {
        x: p[0],
        y: p[1],
        z: p[2],
        l: 2.0 * c.extent[0],
        w: 2.0 * c.extent[1],
        h: 2.0 * c.extent[2],
        yaw: wrap_angle(-c.angle[1].to_radians()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_and_boxes_round_trip() {
        let p = Pose { x: 3.0, y: -4.0, z: 1.8, roll: 0.01, pitch: -0.02, yaw: 2.5 };
        let q = pose_from_carla(&pose_to_carla(&p));
        for (a, b) in <[f64; 6]>::from(p).iter().zip(<[f64; 6]>::from(q).iter()) {
            assert!((a - b).abs() < 1e-12, "{p:?} vs {q:?}");
        }
        let b = Box3 { x: 10.0, y: 20.0, z: 0.75, l: 4.5, w: 1.8, h: 1.5, yaw: -3.0 };
        let r = box_from_carla(&box_to_carla(&b));
        for (a, c) in <[f64; 7]>::from(b).iter().zip(<[f64; 7]>::from(r).iter()) {
            assert!((a - c).abs() < 1e-12, "{b:?} vs {r:?}");
        }
    }

    #[test]
    fn mirroring_preserves_where_a_point_is_relative_to_a_pose() {
        // A point 5 m ahead and 2 m left of a sensor facing north-east: in CARLA's frame, the
        // same point must be where CARLA's (x_to_world) matrix of the converted pose puts it.
        let p = Pose {
            x: 1.0,
            y: 2.0,
            z: 1.5,
            roll: 0.0,
            pitch: 0.0,
            yaw: std::f64::consts::FRAC_PI_4,
        };
        let world = p.transform_point([5.0, 2.0, 0.0]);
        let c = pose_to_carla(&p);
        let (cy, sy) = (c[4].to_radians().cos(), c[4].to_radians().sin());
        // Local point in CARLA's sensor frame (y flipped): (5, -2, 0); CARLA yaw-only rotation.
        let (lx, ly) = (5.0, -2.0);
        let carla_world = [c[0] + cy * lx - sy * ly, c[1] + sy * lx + cy * ly];
        let expect = point_to_carla(world);
        assert!(
            (carla_world[0] - expect[0]).abs() < 1e-12
                && (carla_world[1] - expect[1]).abs() < 1e-12
        );
    }
}
