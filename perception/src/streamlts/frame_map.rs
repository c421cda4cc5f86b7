//! Affine maps between the frames a StreamLTS window lives in: world, an ego sensor frame at a
//! frame's `t_aligned`, and that frame after the window's augmentation (rotation, flips, scale:
//! linear, not rigid). A memory entry moves from frame 1 to frame 2 by `P2^-1 P1`, where `P`
//! maps the model's (augmented) frame into the world.

use crate::train::augment::Augmentation;
use sim::geometry::Pose;

/// `y = R x + t` with a general (invertible) 3x3 `R`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMap {
    pub r: [[f64; 3]; 3],
    pub t: [f64; 3],
}

impl FrameMap {
    pub const IDENTITY: FrameMap =
        FrameMap { r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], t: [0.0; 3] };

    /// The rigid map from the frame `pose` describes into the world.
    pub fn from_pose(pose: &Pose) -> FrameMap {
        let m = pose.isometry().to_homogeneous();
        FrameMap {
            r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)])),
            t: [m[(0, 3)], m[(1, 3)], m[(2, 3)]],
        }
    }

    /// The augmentation as a map from the sensor frame into the augmented frame.
    pub fn from_augmentation(a: &Augmentation) -> FrameMap {
        FrameMap { r: a.linear_map(), t: [0.0; 3] }
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn then_after(&self, other: &FrameMap) -> FrameMap {
        let mut r = [[0.0; 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|k| self.r[i][k] * other.r[k][j]).sum();
            }
        }
        FrameMap { r, t: self.apply_point(other.t) }
    }

    pub fn inverse(&self) -> FrameMap {
        let m = &self.r;
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        assert!(det.abs() > 1e-12, "a frame map must be invertible");
        let c = |i: usize, j: usize| {
            let (a, b) = ((i + 1) % 3, (i + 2) % 3);
            let (p, q) = ((j + 1) % 3, (j + 2) % 3);
            m[a][p] * m[b][q] - m[a][q] * m[b][p]
        };
        // The inverse is the transposed cofactor matrix over the determinant.
        let r = [0, 1, 2].map(|i| [0, 1, 2].map(|j| c(j, i) / det));
        let inv = FrameMap { r, t: [0.0; 3] };
        let t = inv.apply_vector(self.t);
        FrameMap { r, t: t.map(|v| -v) }
    }

    pub fn apply_point(&self, p: [f64; 3]) -> [f64; 3] {
        let v = self.apply_vector(p);
        [v[0] + self.t[0], v[1] + self.t[1], v[2] + self.t[2]]
    }

    /// Directions and velocities: the linear part only.
    pub fn apply_vector(&self, v: [f64; 3]) -> [f64; 3] {
        self.r.map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2])
    }

    /// A BEV heading (yaw, radians) turned by the linear part: the direction of the mapped unit
    /// vector (a reflection mirrors it).
    pub fn apply_yaw(&self, yaw: f64) -> f64 {
        let v = self.apply_vector([yaw.cos(), yaw.sin(), 0.0]);
        v[1].atan2(v[0])
    }

    /// The 3x4 matrix `[R | t]`, row-major (the `E` the MTA encodes).
    pub fn rows_3x4(&self) -> [f64; 12] {
        let mut out = [0.0; 12];
        for i in 0..3 {
            out[i * 4..i * 4 + 3].copy_from_slice(&self.r[i]);
            out[i * 4 + 3] = self.t[i];
        }
        out
    }
}

/// The map from the model's frame of one frame (the ego sensor frame at its `t_aligned`, then
/// augmented by `aug`) into the world.
pub fn model_to_world(ego_sensor: &Pose, aug: &Augmentation) -> FrameMap {
    FrameMap::from_pose(ego_sensor).then_after(&FrameMap::from_augmentation(aug).inverse())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < 1e-9)
    }

    #[test]
    fn pose_maps_agree_with_sim_and_invert() {
        let p = Pose { x: 3.0, y: -2.0, z: 1.5, roll: 0.05, pitch: -0.1, yaw: 2.2 };
        let m = FrameMap::from_pose(&p);
        let x = [4.0, 1.0, -0.5];
        assert!(close(m.apply_point(x), p.transform_point(x)));
        assert!(close(m.inverse().apply_point(m.apply_point(x)), x));
        let a = Augmentation { rotation: 0.7, flip_x: true, flip_y: false, scale: 1.04 };
        let am = FrameMap::from_augmentation(&a);
        assert!(close(am.inverse().then_after(&am).apply_point(x), x));
    }
}
