//! What one revolution can hit: the static blocks and every object present during it (the
//! sensor's own carrier excluded), each with a sphere bounding everything it sweeps through
//! during the revolution, and the object's box posed at any instant by the trajectory store.

use super::rig::SensorRig;
use crate::geometry::Box3;
use crate::trajectory::{ObjectId, TrajectoryStore};
use crate::world::{Shape, Surface, World};

#[derive(Debug, Clone)]
pub struct Target {
    /// 0 for static geometry.
    pub id: ObjectId,
    pub shape: Shape,
    pub surface: Surface,
    /// The box for static targets; moving targets are posed per instant.
    pub fixed: Option<Box3>,
    pub sphere_centre: [f64; 3],
    pub sphere_radius: f64,
}

pub struct RevolutionScene<'a> {
    pub world: &'a World,
    pub store: &'a TrajectoryStore,
    pub targets: Vec<Target>,
}

fn half_diagonal(b: &Box3) -> f64 {
    0.5 * (b.l * b.l + b.w * b.w + b.h * b.h).sqrt()
}

impl<'a> RevolutionScene<'a> {
    pub fn new(world: &'a World, store: &'a TrajectoryStore, rig: &SensorRig, k: i64) -> RevolutionScene<'a> {
        let (t0, t1) = (rig.revolution_start(k), rig.revolution_end(k));
        let mut targets: Vec<Target> = world
            .statics
            .iter()
            .map(|s| Target {
                id: 0,
                shape: Shape::Box,
                surface: s.surface,
                fixed: Some(s.bbox),
                sphere_centre: [s.bbox.x, s.bbox.y, s.bbox.z],
                sphere_radius: half_diagonal(&s.bbox),
            })
            .collect();
        let step = store.step_length;
        for tr in &store.tracks {
            if Some(tr.info.id) == rig.carrier() {
                continue;
            }
            // Position is piecewise linear in t, so the states at the ends and at the samples
            // inside the revolution bound every intermediate one.
            let mut states: Vec<Box3> = [t0, t1].iter().filter_map(|t| tr.state_at(*t, step)).map(|s| s.bbox).collect();
            let lo = tr.samples.partition_point(|s| s.t < t0);
            let hi = tr.samples.partition_point(|s| s.t <= t1);
            states.extend(tr.samples[lo..hi].iter().filter_map(|s| tr.state_at(s.t, step)).map(|s| s.bbox));
            if states.is_empty() {
                continue;
            }
            let n = states.len() as f64;
            let c = [0, 1, 2].map(|a| states.iter().map(|b| [b.x, b.y, b.z][a]).sum::<f64>() / n);
            let r = states.iter().map(|b| ((b.x - c[0]).powi(2) + (b.y - c[1]).powi(2) + (b.z - c[2]).powi(2)).sqrt()).fold(0.0, f64::max);
            targets.push(Target {
                id: tr.info.id,
                shape: world.shape_of(&tr.info),
                surface: World::surface_of(&tr.info),
                fixed: None,
                sphere_centre: c,
                sphere_radius: r + half_diagonal(&states[0]) + 1e-6,
            });
        }
        RevolutionScene { world, store, targets }
    }

    /// The target's box at `t`, None where a moving object is absent then.
    pub fn pose(&self, target: &Target, t: f64) -> Option<Box3> {
        match target.fixed {
            Some(b) => Some(b),
            None => self.store.tracks[target.id as usize - 1].state_at(t, self.store.step_length).map(|s| s.bbox),
        }
    }
}

/// A world point or direction expressed in a box's (yaw-only) local frame.
pub fn to_local(b: &Box3, p: [f64; 3], is_point: bool) -> [f64; 3] {
    let (s, c) = b.yaw.sin_cos();
    let (x, y, z) = if is_point { (p[0] - b.x, p[1] - b.y, p[2] - b.z) } else { (p[0], p[1], p[2]) };
    [c * x + s * y, -s * x + c * y, z]
}
