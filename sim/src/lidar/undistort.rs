//! Undoing motion distortion: each point to the world with the sensor pose at its own time.

use super::rig::SensorRig;
use super::scan::Point;
use crate::trajectory::{TrajectoryError, TrajectoryStore};

/// World coordinates of `points` (sensor frame at their own firing times).
pub fn points_to_world(points: &[Point], rig: &SensorRig, store: &TrajectoryStore) -> Result<Vec<[f64; 3]>, TrajectoryError> {
    let mut out = Vec::with_capacity(points.len());
    let mut cached: Option<(f64, nalgebra::Isometry3<f64>)> = None;
    for p in points {
        // Points of one column share a time: pose once per column.
        let iso = match cached {
            Some((t, iso)) if t == p.t => iso,
            _ => {
                let iso = rig.pose_at(store, p.t)?.isometry();
                cached = Some((p.t, iso));
                iso
            }
        };
        let q = iso * nalgebra::Point3::new(p.xyz[0] as f64, p.xyz[1] as f64, p.xyz[2] as f64);
        out.push([q.x, q.y, q.z]);
    }
    Ok(out)
}
