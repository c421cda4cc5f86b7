//! Boxes, poses and angle helpers shared by every stage (the one place yaw is wrapped).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Wrap an angle into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// Signed shortest-arc difference `b - a`, in (-pi, pi].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    wrap_angle(b - a)
}

/// An oriented 3-D box: centre, size (l along the heading), yaw CCW from +x.
/// Serialised as `[x, y, z, l, w, h, yaw]`, the conventions.md box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 7]", into = "[f64; 7]")]
pub struct Box3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub l: f64,
    pub w: f64,
    pub h: f64,
    pub yaw: f64,
}

impl From<[f64; 7]> for Box3 {
    fn from(a: [f64; 7]) -> Self {
        Box3 { x: a[0], y: a[1], z: a[2], l: a[3], w: a[4], h: a[5], yaw: a[6] }
    }
}

impl From<Box3> for [f64; 7] {
    fn from(b: Box3) -> Self {
        [b.x, b.y, b.z, b.l, b.w, b.h, b.yaw]
    }
}

impl Box3 {
    /// The four BEV corners, counter-clockwise.
    pub fn bev_corners(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.yaw.sin_cos();
        let (hl, hw) = (self.l / 2.0, self.w / 2.0);
        let local = [[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]];
        local.map(|[u, v]| [self.x + c * u - s * v, self.y + s * u + c * v])
    }

    /// Whether a world point lies inside the box, with a tolerance in metres on every face.
    pub fn contains(&self, p: [f64; 3], tol: f64) -> bool {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (p[0] - self.x, p[1] - self.y);
        let u = c * dx + s * dy;
        let v = -s * dx + c * dy;
        u.abs() <= self.l / 2.0 + tol
            && v.abs() <= self.w / 2.0 + tol
            && (p[2] - self.z).abs() <= self.h / 2.0 + tol
    }

    /// The box expressed in another frame given by `frame` (a world pose).
    pub fn in_frame(&self, frame: &Pose) -> Box3 {
        let p = frame.inverse_transform_point([self.x, self.y, self.z]);
        Box3 { x: p[0], y: p[1], z: p[2], yaw: wrap_angle(self.yaw - frame.yaw), ..*self }
    }

    /// The inverse of `in_frame`: a box given in `frame` expressed in the world.
    pub fn from_frame(&self, frame: &Pose) -> Box3 {
        let p = frame.transform_point([self.x, self.y, self.z]);
        Box3 { x: p[0], y: p[1], z: p[2], yaw: wrap_angle(self.yaw + frame.yaw), ..*self }
    }

    /// The world pose of something mounted at `mount` on a vehicle with this box: the mount is
    /// given in the box frame at ground level (the box centre lowered by h/2), as in scenarios.
    pub fn carried_pose(&self, mount: &Pose) -> Pose {
        let ground = Pose {
            x: self.x,
            y: self.y,
            z: self.z - self.h / 2.0,
            yaw: self.yaw,
            ..Default::default()
        };
        ground.compose(mount)
    }
}

/// A rigid pose `[x, y, z, roll, pitch, yaw]` (extrinsic Z-Y-X: R = Rz(yaw) Ry(pitch) Rx(roll)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(from = "[f64; 6]", into = "[f64; 6]")]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

impl From<[f64; 6]> for Pose {
    fn from(a: [f64; 6]) -> Self {
        Pose { x: a[0], y: a[1], z: a[2], roll: a[3], pitch: a[4], yaw: a[5] }
    }
}

impl From<Pose> for [f64; 6] {
    fn from(p: Pose) -> Self {
        [p.x, p.y, p.z, p.roll, p.pitch, p.yaw]
    }
}

impl Pose {
    pub fn isometry(&self) -> nalgebra::Isometry3<f64> {
        let rot = nalgebra::UnitQuaternion::from_euler_angles(self.roll, self.pitch, self.yaw);
        nalgebra::Isometry3::from_parts(nalgebra::Translation3::new(self.x, self.y, self.z), rot)
    }

    pub fn from_isometry(iso: &nalgebra::Isometry3<f64>) -> Pose {
        let (roll, pitch, yaw) = iso.rotation.euler_angles();
        let t = iso.translation.vector;
        Pose { x: t.x, y: t.y, z: t.z, roll, pitch, yaw }
    }

    /// `self * other`: `other` is expressed in this pose's frame.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose::from_isometry(&(self.isometry() * other.isometry()))
    }

    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.isometry() * nalgebra::Point3::new(p[0], p[1], p[2]);
        [q.x, q.y, q.z]
    }

    pub fn inverse_transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.isometry().inverse_transform_point(&nalgebra::Point3::new(p[0], p[1], p[2]));
        [q.x, q.y, q.z]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_in_half_open_range() {
        assert!((wrap_angle(PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((angle_diff(3.0, -3.0) - (2.0 * PI - 6.0)).abs() < 1e-12);
    }

    #[test]
    fn box_in_own_frame_is_centred() {
        let b = Box3 { x: 5.0, y: -2.0, z: 1.0, l: 4.0, w: 2.0, h: 1.5, yaw: 0.7 };
        let frame = Pose { x: 5.0, y: -2.0, z: 1.0, yaw: 0.7, ..Default::default() };
        let local = b.in_frame(&frame);
        assert!(local.x.abs() < 1e-12 && local.y.abs() < 1e-12 && local.yaw.abs() < 1e-12);
        let other = Pose { x: -3.0, y: 8.0, z: 1.8, yaw: -2.9, ..Default::default() };
        let back = b.in_frame(&other).from_frame(&other);
        for (u, v) in <[f64; 7]>::from(b).iter().zip(<[f64; 7]>::from(back).iter()) {
            assert!((u - v).abs() < 1e-12, "{b:?} vs {back:?}");
        }
        assert!(b.contains([5.0 + 1.9 * 0.7f64.cos(), -2.0 + 1.9 * 0.7f64.sin(), 1.0], 0.0));
        assert!(!b.contains([5.0 + 2.1 * 0.7f64.cos(), -2.0 + 2.1 * 0.7f64.sin(), 1.0], 0.0));
    }
}
