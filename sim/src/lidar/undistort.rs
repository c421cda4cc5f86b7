//! Undoing motion distortion: each point moved with the sensor pose at its own time, into the
//! world or into any other frame (e.g. the ego sensor frame at `t_aligned`).

use super::rig::SensorRig;
use super::scan::Point;
use crate::geometry::Pose;
use crate::trajectory::{TrajectoryError, TrajectoryStore};

/// World coordinates of `points` (sensor frame at their own firing times).
pub fn points_to_world(
    points: &[Point],
    rig: &SensorRig,
    store: &TrajectoryStore,
) -> Result<Vec<[f64; 3]>, TrajectoryError> {
    points_in_frame(points, |t| rig.pose_at(store, t), None)
}

/// Coordinates of `points` in `frame` (a world pose; the world itself when `None`), each point
/// moved with `sensor_pose_at(its time)`.
pub fn points_in_frame<E>(
    points: &[Point],
    sensor_pose_at: impl Fn(f64) -> Result<Pose, E>,
    frame: Option<&Pose>,
) -> Result<Vec<[f64; 3]>, E> {
    let to_frame = frame.map_or_else(nalgebra::Isometry3::identity, |f| f.isometry().inverse());
    let mut out = Vec::with_capacity(points.len());
    let mut cached: Option<(f64, nalgebra::Isometry3<f64>)> = None;
    for p in points {
        // Points of one column share a time: pose once per column.
        let iso = match cached {
            Some((t, iso)) if t == p.t => iso,
            _ => {
                let iso = to_frame * sensor_pose_at(p.t)?.isometry();
                cached = Some((p.t, iso));
                iso
            }
        };
        let q = iso * nalgebra::Point3::new(p.xyz[0] as f64, p.xyz[1] as f64, p.xyz[2] as f64);
        out.push([q.x, q.y, q.z]);
    }
    Ok(out)
}
