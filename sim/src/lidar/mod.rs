//! Rotating LiDAR emulation. Every azimuth column fires at its own time; the sensor and every
//! moving object are posed at that time by the trajectory store, then the column's beams are
//! cast (`caster`, fast; `reference`, per-ray through parry, for cross-checks).
//!
//! - `preset`: sensor specifications and overrides; `rig`: a mounted sensor and its clock.
//! - `scene`: what one revolution can hit; `bins`: its footprints by azimuth around the
//!   sensor; `posing`: objects and the sensor posed at a column's instant.
//! - `column`: what a column's beams share; `upright`, `tilted`: the targets against a
//!   vertical or a leaning column plane; `mesh_cast`: rays against vehicle meshes.
//! - `measure`: hit -> point (noise, dropout, intensity); `output`: points into the scan in order.
//! - `scan`: points and per-object observations; `undistort`: points -> world.
//! - `rng`: the seeded random streams and the per-ray measurement draws.
//! - `bench`: the fixed scene of `tacood bench lidar` and its export for Open3D.

pub mod bench;
pub mod bins;
pub mod caster;
pub mod column;
pub mod measure;
pub mod mesh_cast;
pub mod output;
pub mod posing;
pub mod preset;
pub mod reference;
pub mod rig;
pub mod rng;
pub mod scan;
pub mod scene;
pub mod tilted;
pub mod undistort;
pub mod upright;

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
pub fn cast(
    world: &World,
    store: &TrajectoryStore,
    rig: &SensorRig,
    k: i64,
    timing: Timing,
    seed: u64,
) -> Result<Scan, CastError> {
    cast_into(world, store, rig, k, timing, seed, Vec::new())
}

/// `cast`, reusing `buffer`'s memory for the points (e.g. a finished scan's `points`): no
/// fresh pages to fault in for every revolution.
pub fn cast_into(
    world: &World,
    store: &TrajectoryStore,
    rig: &SensorRig,
    k: i64,
    timing: Timing,
    seed: u64,
    buffer: Vec<scan::Point>,
) -> Result<Scan, CastError> {
    let scene = scene::RevolutionScene::new(world, store, rig, k);
    caster::cast(&scene, rig, k, timing, seed, buffer)
}
