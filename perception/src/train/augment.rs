//! Global augmentation (streamlts.md "Training"): rotation U(-pi/2, pi/2), random x/y flips,
//! scale U(0.95, 1.05), applied alike to points, boxes and velocities.

use crate::heads::targets::LabeledBox;
use rand::Rng;
use sim::geometry::{wrap_angle, Box3};

/// One drawn augmentation; `apply_*` map the sensor frame into the augmented frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Augmentation {
    pub rotation: f64,
    /// Mirror y (x axis stays).
    pub flip_x: bool,
    /// Mirror x (y axis stays).
    pub flip_y: bool,
    pub scale: f64,
}

impl Augmentation {
    pub const IDENTITY: Augmentation =
        Augmentation { rotation: 0.0, flip_x: false, flip_y: false, scale: 1.0 };

    pub fn sample(rng: &mut impl Rng) -> Self {
        use std::f64::consts::FRAC_PI_2;
        Augmentation {
            rotation: rng.random_range(-FRAC_PI_2..FRAC_PI_2),
            flip_x: rng.random_bool(0.5),
            flip_y: rng.random_bool(0.5),
            scale: rng.random_range(0.95..1.05),
        }
    }

    /// The linear BEV part: flips, then rotation, then scale.
    fn map_xy(&self, x: f64, y: f64) -> (f64, f64) {
        let y = if self.flip_x { -y } else { y };
        let x = if self.flip_y { -x } else { x };
        let (s, c) = self.rotation.sin_cos();
        (self.scale * (c * x - s * y), self.scale * (s * x + c * y))
    }

    /// The whole map as a 3x3 matrix (x/y as `map_xy`, z scaled), for composing it with poses.
    pub fn linear_map(&self) -> [[f64; 3]; 3] {
        let (xx, xy) = self.map_xy(1.0, 0.0);
        let (yx, yy) = self.map_xy(0.0, 1.0);
        [[xx, yx, 0.0], [xy, yy, 0.0], [0.0, 0.0, self.scale]]
    }

    fn map_yaw(&self, yaw: f64) -> f64 {
        let yaw = if self.flip_x { -yaw } else { yaw };
        let yaw = if self.flip_y { std::f64::consts::PI - yaw } else { yaw };
        wrap_angle(yaw + self.rotation)
    }

    pub fn apply_points(&self, points: &mut [[f32; 4]]) {
        for p in points {
            let (x, y) = self.map_xy(p[0] as f64, p[1] as f64);
            *p = [x as f32, y as f32, (p[2] as f64 * self.scale) as f32, p[3]];
        }
    }

    pub fn apply_box(&self, g: &LabeledBox) -> LabeledBox {
        let b = g.bbox;
        let (x, y) = self.map_xy(b.x, b.y);
        let s = self.scale;
        // Velocity is a BEV vector: same linear map, including the scale (speeds scale with space).
        let (vx, vy) = self.map_xy(g.velocity[0], g.velocity[1]);
        LabeledBox {
            bbox: Box3 {
                x,
                y,
                z: b.z * s,
                l: b.l * s,
                w: b.w * s,
                h: b.h * s,
                yaw: self.map_yaw(b.yaw),
            },
            velocity: [vx, vy],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn points_inside_a_box_stay_inside_the_augmented_box() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let g = LabeledBox {
            bbox: Box3 { x: 8.0, y: 3.0, z: -1.0, l: 4.0, w: 2.0, h: 1.5, yaw: 0.6 },
            velocity: [3.0, 1.0],
        };
        // A point just behind the front face, on the heading axis, and one moved along velocity.
        let front = [8.0 + 1.9 * 0.6f64.cos(), 3.0 + 1.9 * 0.6f64.sin()];
        for _ in 0..50 {
            let a = Augmentation::sample(&mut rng);
            let mut pts = [
                [front[0] as f32, front[1] as f32, -1.0, 0.5],
                [(8.0 + 3.0) as f32, (3.0 + 1.0) as f32, -1.0, 0.5],
            ];
            a.apply_points(&mut pts);
            let ga = a.apply_box(&g);
            assert!(
                ga.bbox.contains([pts[0][0] as f64, pts[0][1] as f64, pts[0][2] as f64], 1e-4),
                "{a:?}"
            );
            // The front point is still ahead along the new yaw.
            let (dx, dy) = (pts[0][0] as f64 - ga.bbox.x, pts[0][1] as f64 - ga.bbox.y);
            assert!(dx * ga.bbox.yaw.cos() + dy * ga.bbox.yaw.sin() > 1.7, "{a:?}");
            // The velocity turns with the scene: centre + v maps to the mapped point.
            let (ex, ey) = (ga.bbox.x + ga.velocity[0], ga.bbox.y + ga.velocity[1]);
            assert!((ex - pts[1][0] as f64).abs() < 1e-4 && (ey - pts[1][1] as f64).abs() < 1e-4);
        }
    }
}
