//! What one revolution can hit: the static blocks and every object present during it (the
//! sensor's own carrier excluded), each with a sphere and a footprint (with its height range)
//! bounding everything it sweeps through during the revolution, a grid of the footprints, and
//! the object's box posed at any instant by the trajectory store.

use super::grid::BevGrid;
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
    /// Swept footprint `[xmin, ymin, xmax, ymax]` and height range `[zmin, zmax]`.
    pub footprint: [f64; 4],
    pub heights: [f64; 2],
}

pub struct RevolutionScene<'a> {
    pub world: &'a World,
    pub store: &'a TrajectoryStore,
    pub targets: Vec<Target>,
    /// Target indices by footprint.
    pub grid: BevGrid,
}

fn half_diagonal(b: &Box3) -> f64 {
    0.5 * (b.l * b.l + b.w * b.w + b.h * b.h).sqrt()
}

/// Margin (m) on swept bounds, against rounding in the interpolation.
const SWEEP_MARGIN: f64 = 1e-6;

/// Footprint and height range of boxes whose centres move inside the convex hull of `states`
/// (any yaw: the footprint circle's radius bounds every heading).
fn swept_bounds(states: &[Box3], any_yaw: bool) -> ([f64; 4], [f64; 2]) {
    let mut f = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    let mut z = [f64::INFINITY, f64::NEG_INFINITY];
    for b in states {
        let corners = if any_yaw {
            let r = 0.5 * (b.l * b.l + b.w * b.w).sqrt();
            [[b.x - r, b.y - r], [b.x + r, b.y + r], [b.x - r, b.y - r], [b.x + r, b.y + r]]
        } else {
            b.bev_corners()
        };
        for c in corners {
            f = [f[0].min(c[0]), f[1].min(c[1]), f[2].max(c[0]), f[3].max(c[1])];
        }
        z = [z[0].min(b.z - b.h / 2.0), z[1].max(b.z + b.h / 2.0)];
    }
    let m = SWEEP_MARGIN;
    ([f[0] - m, f[1] - m, f[2] + m, f[3] + m], [z[0] - m, z[1] + m])
}

impl<'a> RevolutionScene<'a> {
    pub fn new(world: &'a World, store: &'a TrajectoryStore, rig: &SensorRig, k: i64) -> RevolutionScene<'a> {
        let (t0, t1) = (rig.revolution_start(k), rig.revolution_end(k));
        let mut targets: Vec<Target> = world
            .statics
            .iter()
            .map(|s| {
                let (footprint, heights) = swept_bounds(&[s.bbox], false);
                Target {
                    id: 0,
                    shape: Shape::Box,
                    surface: s.surface,
                    fixed: Some(s.bbox),
                    sphere_centre: [s.bbox.x, s.bbox.y, s.bbox.z],
                    sphere_radius: half_diagonal(&s.bbox),
                    footprint,
                    heights,
                }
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
            let (footprint, heights) = swept_bounds(&states, true);
            targets.push(Target {
                id: tr.info.id,
                shape: world.shape_of(&tr.info),
                surface: World::surface_of(&tr.info),
                fixed: None,
                sphere_centre: c,
                sphere_radius: r + half_diagonal(&states[0]) + 1e-6,
                footprint,
                heights,
            });
        }
        let grid = BevGrid::new(&targets.iter().map(|t| t.footprint).collect::<Vec<_>>());
        RevolutionScene { world, store, targets, grid }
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
