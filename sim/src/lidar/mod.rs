//! Rotating LiDAR emulation. Every azimuth column fires at its own time; the sensor and every
//! moving object are posed at that time by the trajectory store, then the column's beams are
//! cast (`caster`, fast; `reference`, per-ray through parry, for cross-checks).
//!
//! - `preset`: sensor specifications and overrides; `rig`: a mounted sensor and its clock.
//! - `scene`: what one revolution can hit; `grid`: its footprints, walked along a column.
//! - `measure`: hit -> point (noise, dropout, intensity).
//! - `scan`: points and per-object observations; `undistort`: points -> world.
//! - `rng`: the seeded per-sensor, per-revolution, per-column random streams.
//! - `bench`: the fixed scene of `tacood bench lidar` and its export for Open3D.

pub mod bench;
pub mod caster;
pub mod grid;
pub mod measure;
pub mod preset;
pub mod reference;
pub mod rig;
pub mod rng;
pub mod scan;
pub mod scene;
pub mod undistort;

use crate::scenario::Timing;
use crate::trajectory::{TrajectoryError, TrajectoryStore};
use crate::world::World;
use rig::SensorRig;
use scan::Scan;

#[derive(Debug, thiserror::Error)]
pub enum CastError {
    #[error("sensor carrier: {0}")]
    Carrier(#[from] TrajectoryError),
}

/// The instant the scene is posed at for column `j`: its own firing time (exact), the start
/// of its sector (`sectors:N`, the OPV2Vt approximation) or of the revolution (`frozen`).
/// Points keep their column's firing time in every mode.
pub fn pose_time(timing: Timing, rig: &SensorRig, k: i64, j: u32) -> f64 {
    let n = rig.spec.azimuth_steps;
    match timing {
        Timing::Exact => rig.column_time(k, j),
        Timing::Frozen => rig.revolution_start(k),
        Timing::Sectors(s) => {
            let sector = (j as u64 * s as u64 / n as u64) as f64;
            rig.revolution_start(k) + sector / (s as f64 * rig.spec.frequency)
        }
    }
}

/// Cast revolution `k` of `rig` with the fast caster.
pub fn cast(world: &World, store: &TrajectoryStore, rig: &SensorRig, k: i64, timing: Timing, seed: u64) -> Result<Scan, CastError> {
    let scene = scene::RevolutionScene::new(world, store, rig, k);
    caster::cast(&scene, rig, k, timing, seed)
}
