//! What one revolution can hit: the static blocks and every object present during it (the
//! sensor's own carrier excluded), each with a sphere and a footprint (with its height range)
//! bounding everything it sweeps through during the revolution, the footprints binned by
//! azimuth around the sensor, the object's box posed at any instant (through the samples that
//! cover the revolution), and the sensor's own path.

use super::bins::AzimuthBins;
use super::posing::{track_bbox, Posed, SensorPath, TrackWindow};
use super::rig::{Mounting, SensorRig};
use crate::geometry::Box3;
use crate::trajectory::{ObjectId, TrajectoryStore};
use crate::world::{Shape, Surface, World};

/// Where a target's box comes from.
#[derive(Debug, Clone)]
pub enum Placement {
    /// Static geometry, posed once.
    Fixed(Posed),
    /// `store.tracks[track]`, through its samples around the revolution where one span covers it.
    Moving { track: usize, window: Option<TrackWindow> },
}

#[derive(Debug, Clone)]
pub struct Target {
    /// 0 for static geometry.
    pub id: ObjectId,
    pub shape: Shape,
    pub surface: Surface,
    pub placement: Placement,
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
    /// Target indices by azimuth around the sensor, nearest first.
    pub bins: AzimuthBins,
    pub sensor: SensorPath,
}

/// Azimuth bins per revolution.
const AZIMUTH_BINS: usize = 2048;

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
    pub fn new(
        world: &'a World,
        store: &'a TrajectoryStore,
        rig: &SensorRig,
        k: i64,
    ) -> RevolutionScene<'a> {
        let (t0, t1) = (rig.revolution_start(k), rig.revolution_end(k));
        let mut targets: Vec<Target> = world
            .statics
            .iter()
            .map(|s| {
                let (footprint, heights) = swept_bounds(&[s.bbox], false);
                Target {
                    id: 0,
                    shape: s.shape.clone(),
                    surface: s.surface,
                    placement: Placement::Fixed(Posed::new(s.bbox)),
                    sphere_centre: [s.bbox.x, s.bbox.y, s.bbox.z],
                    sphere_radius: half_diagonal(&s.bbox),
                    footprint,
                    heights,
                }
            })
            .collect();
        let step = store.step_length;
        for (ti, tr) in store.tracks.iter().enumerate() {
            if Some(tr.info.id) == rig.carrier() {
                continue;
            }
            // Position is piecewise linear in t, so the states at the ends and at the samples
            // inside the revolution bound every intermediate one.
            let mut states: Vec<Box3> =
                [t0, t1].iter().filter_map(|t| tr.state_at(*t, step)).map(|s| s.bbox).collect();
            let lo = tr.samples.partition_point(|s| s.t < t0);
            let hi = tr.samples.partition_point(|s| s.t <= t1);
            states.extend(
                tr.samples[lo..hi].iter().filter_map(|s| tr.state_at(s.t, step)).map(|s| s.bbox),
            );
            if states.is_empty() {
                continue;
            }
            let n = states.len() as f64;
            let c = [0, 1, 2].map(|a| states.iter().map(|b| [b.x, b.y, b.z][a]).sum::<f64>() / n);
            let r = states
                .iter()
                .map(|b| {
                    ((b.x - c[0]).powi(2) + (b.y - c[1]).powi(2) + (b.z - c[2]).powi(2)).sqrt()
                })
                .fold(0.0, f64::max);
            let (footprint, heights) = swept_bounds(&states, true);
            targets.push(Target {
                id: tr.info.id,
                shape: world.shape_of(&tr.info),
                surface: World::surface_of(&tr.info),
                placement: Placement::Moving {
                    track: ti,
                    window: TrackWindow::new(tr, step, t0, t1),
                },
                sphere_centre: c,
                sphere_radius: r + half_diagonal(&states[0]) + 1e-6,
                footprint,
                heights,
            });
        }
        let (centre, radius) = sensor_disc(rig, store, t0, t1);
        let bins = AzimuthBins::new(
            &targets.iter().map(|t| t.footprint).collect::<Vec<_>>(),
            centre,
            radius,
            AZIMUTH_BINS,
        );
        RevolutionScene { world, store, targets, bins, sensor: SensorPath::new(rig, store, t0, t1) }
    }

    /// The target's box at `t`, None where a moving object is absent then.
    #[inline(always)]
    pub fn pose(&self, target: &Target, t: f64) -> Option<Posed> {
        match &target.placement {
            Placement::Fixed(p) => Some(*p),
            Placement::Moving { track, window } => {
                track_bbox(&self.store.tracks[*track], window.as_ref(), self.store.step_length, t)
                    .map(Posed::new)
            }
        }
    }
}

/// A disc (centre, radius) holding the sensor's optical centre (x, y) during `[t0, t1]`; an
/// infinite radius where the carrier is not present throughout.
fn sensor_disc(rig: &SensorRig, store: &TrajectoryStore, t0: f64, t1: f64) -> ([f64; 2], f64) {
    match rig.mounting {
        Mounting::Fixed(p) => ([p.x, p.y], 0.0),
        Mounting::Carrier(id) => {
            // The box centre moves inside the hull of its states at t0, t1 and the samples in
            // between; the mount offset turns with the heading, at most 2 |offset| from its
            // place at t0.
            let Ok(track) = store.track(id) else { return ([0.0, 0.0], f64::INFINITY) };
            let step = store.step_length;
            let (Some(a), Some(b)) = (track.state_at(t0, step), track.state_at(t1, step)) else {
                return ([0.0, 0.0], f64::INFINITY);
            };
            let lo = track.samples.partition_point(|s| s.t < t0);
            let hi = track.samples.partition_point(|s| s.t <= t1);
            let c = [a.bbox.x, a.bbox.y];
            let far = track.samples[lo..hi]
                .iter()
                .map(|s| [s.x, s.y])
                .chain([[b.bbox.x, b.bbox.y]])
                .map(|p| (p[0] - c[0]).hypot(p[1] - c[1]))
                .fold(0.0, f64::max);
            let m = rig.mount.x.hypot(rig.mount.y);
            let (s, co) = a.bbox.yaw.sin_cos();
            (
                [
                    c[0] + co * rig.mount.x - s * rig.mount.y,
                    c[1] + s * rig.mount.x + co * rig.mount.y,
                ],
                far + 2.0 * m + 1e-6,
            )
        }
    }
}

/// A world point or direction expressed in a box's (yaw-only) local frame.
pub fn to_local(b: &Box3, p: [f64; 3], is_point: bool) -> [f64; 3] {
    let (s, c) = b.yaw.sin_cos();
    to_local_sc(b, s, c, p, is_point)
}

/// `to_local` with the heading's sine and cosine given.
#[inline]
pub fn to_local_sc(b: &Box3, s: f64, c: f64, p: [f64; 3], is_point: bool) -> [f64; 3] {
    let (x, y, z) =
        if is_point { (p[0] - b.x, p[1] - b.y, p[2] - b.z) } else { (p[0], p[1], p[2]) };
    [c * x + s * y, -s * x + c * y, z]
}
