//! The fast caster. Columns are cast in parallel; inside a column every beam shares the
//! firing time, the optical centre and the plane spanned by the column's azimuth and the
//! sensor's up axis.
//!
//! Upright sensors (the usual mount) have a vertical column plane: its trace on the ground is
//! one ray, so the revolution's footprint grid is walked along it once, nearest cell first,
//! until no beam can still find a nearer surface. Each target met is posed exactly at the
//! column's time, clipped in 2-D against the ray, and the few beams whose height can reach it
//! are tested in closed form; only beams that enter a meshed object's box are cast against
//! its mesh. Tilted sensors cull every target against the column plane (swept sphere), then
//! slab-test the beams its angular extent selects.

use super::measure::{measure, Hit};
use super::rig::SensorRig;
use super::scan::{Point, Scan};
use super::scene::{to_local, RevolutionScene, Target};
use super::{pose_time, rng, CastError};
use crate::geometry::Box3;
use crate::scenario::Timing;
use crate::world::{Shape, Surface};
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use rayon::prelude::*;

const COLUMNS_PER_TASK: u32 = 32;

/// How far (in sine of the tilt) the sensor's up axis may lean and still count as upright.
const UPRIGHT: f64 = 1e-12;

pub fn cast(scene: &RevolutionScene, rig: &SensorRig, k: i64, timing: Timing, seed: u64) -> Result<Scan, CastError> {
    let spec = &rig.spec;
    let rings: Vec<Ring> = spec.elevations.iter().map(|e| Ring::new(*e)).collect();
    let rev = Revolution { scene, rig, k, timing, seed, rings: &rings };
    // Each task casts a chunk of columns straight into its own region of the scan's buffer
    // (a chunk's points never outnumber its rays); the regions are then closed up in order.
    // One write of every point and one move, instead of per-chunk buffers and a concatenation.
    let per_chunk = COLUMNS_PER_TASK as usize * rings.len();
    let rays = spec.azimuth_steps as usize * rings.len();
    let mut points: Vec<Point> = Vec::with_capacity(rays);
    let counts: Vec<usize> = points.spare_capacity_mut()[..rays]
        .par_chunks_mut(per_chunk)
        .enumerate()
        .map(|(c, region)| {
            let j0 = c as u32 * COLUMNS_PER_TASK;
            let j1 = (j0 + COLUMNS_PER_TASK).min(spec.azimuth_steps);
            let mut out = Out { region, len: 0 };
            let mut scratch = Scratch { best: vec![None; rings.len()], seen: vec![u32::MAX; scene.targets.len()] };
            for j in j0..j1 {
                cast_column(&rev, j, &mut scratch, &mut out)?;
            }
            Ok(out.len)
        })
        .collect::<Result<_, CastError>>()?;
    let mut len = 0;
    let base = points.as_mut_ptr();
    for (c, n) in counts.into_iter().enumerate() {
        // SAFETY: region c starts at c * per_chunk and its first n slots were written; the
        // destination [len, len + n) lies at or before it inside the capacity, and `copy`
        // allows overlap. Point is Copy, so nothing is dropped or duplicated.
        unsafe { std::ptr::copy(base.add(c * per_chunk), base.add(len), n) };
        len += n;
    }
    // SAFETY: the first len slots now hold initialised points (moved above).
    unsafe { points.set_len(len) };
    Ok(Scan { agent: rig.agent.clone(), revolution: k, scan_start: rig.revolution_start(k), scan_end: rig.revolution_end(k), points })
}

/// A task's region of the output and how much of it holds points.
struct Out<'a> {
    region: &'a mut [std::mem::MaybeUninit<Point>],
    len: usize,
}

impl Out<'_> {
    fn push(&mut self, p: Point) {
        self.region[self.len].write(p);
        self.len += 1;
    }
}

/// One channel's constants.
struct Ring {
    cos: f64,
    sin: f64,
    tan: f64,
}

impl Ring {
    fn new(e: f64) -> Ring {
        let (sin, cos) = e.sin_cos();
        Ring { cos, sin, tan: sin / cos }
    }
}

/// What every column of one revolution shares.
struct Revolution<'a> {
    scene: &'a RevolutionScene<'a>,
    rig: &'a SensorRig,
    k: i64,
    timing: Timing,
    seed: u64,
    rings: &'a [Ring],
}

/// Per-task buffers: each beam's nearest hit, and the column that last met each target.
struct Scratch {
    best: Vec<Option<Hit>>,
    seen: Vec<u32>,
}

fn cast_column(rev: &Revolution, j: u32, scratch: &mut Scratch, out: &mut Out) -> Result<(), CastError> {
    let Revolution { scene, rig, k, timing, seed, rings } = *rev;
    let spec = &rig.spec;
    let t_fire = rig.column_time(k, j);
    let t_pose = pose_time(timing, rig, k, j);
    let pose = rig.pose_at(scene.store, t_pose)?;
    let iso = pose.isometry();
    let o = [iso.translation.x, iso.translation.y, iso.translation.z];
    let az = spec.column_azimuth(j);
    let (sa, ca) = az.sin_cos();
    let uu = iso.rotation * nalgebra::Vector3::new(ca, sa, 0.0);
    let vv = iso.rotation * nalgebra::Vector3::new(0.0, 0.0, 1.0);
    let (u, v) = ([uu.x, uu.y, uu.z], [vv.x, vv.y, vv.z]);
    let best = &mut scratch.best[..];
    best.fill(None);

    let gz = scene.world.ground_z;
    for (i, r) in rings.iter().enumerate() {
        let dz = r.cos * u[2] + r.sin * v[2];
        if dz < 0.0 {
            let range = (gz - o[2]) / dz;
            if range >= 0.0 && range < best[i].map_or(spec.max_range, |h| h.range) {
                best[i] = Some(Hit { range, object: 0, surface: Surface::Ground, cos_incidence: -dz });
            }
        }
    }

    let column = Column { o, u, v, t_pose, max_range: spec.max_range };
    if u[2].abs() <= UPRIGHT && v[0].abs() <= UPRIGHT && v[1].abs() <= UPRIGHT {
        upright_column(scene, rings, &column, j, best, &mut scratch.seen);
    } else {
        tilted_column(scene, rings, &spec.elevations, &column, best);
    }

    let mut rng = rng::stream(seed, rng::MEASUREMENT, rig.index as u64, k, j as u64);
    for (i, (h, r)) in best.iter().zip(rings).enumerate() {
        if let Some(p) = measure(spec, i, [r.cos * ca, r.cos * sa, r.sin], t_fire, *h, &mut rng) {
            out.push(p);
        }
    }
    Ok(())
}

/// One column's geometry: optical centre, the plane's in-plane axes (azimuth `u`, up `v`).
struct Column {
    o: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
    t_pose: f64,
    max_range: f64,
}

/// A vertical column plane: walk the footprint grid along its ground trace, nearest first.
/// Beam `i` reaches ground distance `range cos(e_i)`; once the walk enters cells beyond every
/// beam's current reach, no target met later can be nearer.
fn upright_column(scene: &RevolutionScene, rings: &[Ring], c: &Column, j: u32, best: &mut [Option<Hit>], seen: &mut [u32]) {
    let norm = (c.u[0] * c.u[0] + c.u[1] * c.u[1]).sqrt();
    let h = [c.u[0] / norm, c.u[1] / norm];
    let reach = |best: &[Option<Hit>]| best.iter().zip(rings).map(|(b, r)| b.map_or(c.max_range, |b| b.range) * r.cos).fold(0.0, f64::max);
    let mut horizon = reach(best);
    scene.grid.walk([c.o[0], c.o[1]], h, c.max_range, |items, t_enter| {
        if t_enter > horizon {
            horizon = reach(best);
            if t_enter > horizon {
                return false;
            }
        }
        for &idx in items {
            if seen[idx as usize] != j {
                seen[idx as usize] = j;
                upright_target(scene, &scene.targets[idx as usize], rings, c, h, best);
            }
        }
        true
    });
}

/// One target against a vertical column's beams, all in closed form but the mesh search.
fn upright_target(scene: &RevolutionScene, target: &Target, rings: &[Ring], c: &Column, h: [f64; 2], best: &mut [Option<Hit>]) {
    let Some(b) = scene.pose(target, c.t_pose) else { return };
    // The ground trace in the box's frame, clipped against its footprint: s in [s0, s1].
    let ol = to_local(&b, c.o, true);
    let hl = to_local(&b, [h[0], h[1], 0.0], false);
    let half = [b.l / 2.0, b.w / 2.0];
    let (mut s0, mut s1, mut axis) = (f64::NEG_INFINITY, c.max_range, 0);
    for a in 0..2 {
        if hl[a] == 0.0 {
            if ol[a].abs() > half[a] {
                return;
            }
            continue;
        }
        let inv = 1.0 / hl[a];
        let (mut near, mut far) = ((-half[a] - ol[a]) * inv, (half[a] - ol[a]) * inv);
        if near > far {
            std::mem::swap(&mut near, &mut far);
        }
        if near > s0 {
            s0 = near;
            axis = a;
        }
        s1 = s1.min(far);
    }
    if s0 > s1 || s1 <= 0.0 {
        return;
    }
    // Heights of the box's bottom and top above the optical centre; beam i sits at s tan(e_i).
    let (zl, zh) = (-b.h / 2.0 - ol[2], b.h / 2.0 - ol[2]);
    let sa = s0.max(0.0);
    let lo_tan = if zl >= 0.0 { zl / s1 } else if sa > 0.0 { zl / sa } else { f64::NEG_INFINITY };
    let hi_tan = if zh <= 0.0 { zh / s1 } else if sa > 0.0 { zh / sa } else { f64::INFINITY };
    // One ring of slack each side: the exact test below decides.
    let lo = rings.partition_point(|r| r.tan < lo_tan).saturating_sub(1);
    let hi = (rings.partition_point(|r| r.tan <= hi_tan) + 1).min(rings.len());
    for i in lo..hi {
        let r = &rings[i];
        let max = best[i].map_or(c.max_range, |h| h.range);
        if max * r.cos < sa {
            continue;
        }
        let (z0, z1) = if r.tan == 0.0 {
            if zl > 0.0 || zh < 0.0 {
                continue;
            }
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            let (p, q) = (zl / r.tan, zh / r.tan);
            if p < q { (p, q) } else { (q, p) }
        };
        let (s_in, s_out) = (s0.max(z0), s1.min(z1));
        let t_in = s_in / r.cos;
        if s_in > s_out || s_in <= 0.0 || t_in > max {
            continue;
        }
        let hit = match &target.shape {
            Shape::Box => Some((t_in, if s0 >= z0 { r.cos * hl[axis].abs() } else { r.sin.abs() })),
            Shape::Mesh(m) => mesh_hit(&m.mesh, &b, ol, [r.cos * hl[0], r.cos * hl[1], r.sin], max),
        };
        if let Some((range, cos_incidence)) = hit {
            best[i] = Some(Hit { range, object: target.id, surface: target.surface, cos_incidence });
        }
    }
}

/// A tilted column plane: every target's swept sphere against the plane, then the beams its
/// box's angular extent in the plane selects, slab-tested.
fn tilted_column(scene: &RevolutionScene, rings: &[Ring], elevations: &[f64], c: &Column, best: &mut [Option<Hit>]) {
    let Column { o, u, v, t_pose, max_range } = *c;
    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    for target in &scene.targets {
        let sc = target.sphere_centre;
        let w = [sc[0] - o[0], sc[1] - o[1], sc[2] - o[2]];
        let rad = target.sphere_radius;
        if dot(w, n).abs() > rad || dot(w, u) < -rad || dot(w, w).sqrt() - rad > max_range {
            continue;
        }
        let Some(b) = scene.pose(target, t_pose) else { continue };
        let (lo, hi) = beam_range(&b, o, u, v, n, elevations);
        if lo >= hi {
            continue;
        }
        let ol = to_local(&b, o, true);
        let (ul, vl) = (to_local(&b, u, false), to_local(&b, v, false));
        let half = [b.l / 2.0, b.w / 2.0, b.h / 2.0];
        for i in lo..hi {
            let (ce, se) = (rings[i].cos, rings[i].sin);
            let d = [ce * ul[0] + se * vl[0], ce * ul[1] + se * vl[1], ce * ul[2] + se * vl[2]];
            let max = best[i].map_or(max_range, |h| h.range);
            let Some((t_in, axis)) = slab(ol, d, half, max) else { continue };
            let hit = match &target.shape {
                Shape::Box => Some((t_in, d[axis].abs())),
                Shape::Mesh(m) => mesh_hit(&m.mesh, &b, ol, d, max),
            };
            if let Some((range, cos_incidence)) = hit {
                best[i] = Some(Hit { range, object: target.id, surface: target.surface, cos_incidence });
            }
        }
    }
}

/// Beams `lo..hi` (elevations ascending) whose direction can reach the box's bounding sphere:
/// the sphere cuts the column plane in a disc, seen from the origin under an angular interval.
fn beam_range(b: &Box3, o: [f64; 3], u: [f64; 3], v: [f64; 3], n: [f64; 3], elevations: &[f64]) -> (usize, usize) {
    let w = [b.x - o[0], b.y - o[1], b.z - o[2]];
    let dot = |a: [f64; 3], c: [f64; 3]| a[0] * c[0] + a[1] * c[1] + a[2] * c[2];
    let r = 0.5 * (b.l * b.l + b.w * b.w + b.h * b.h).sqrt() + 1e-6;
    let off = dot(w, n);
    if off.abs() > r {
        return (0, 0);
    }
    let disc = (r * r - off * off).sqrt();
    let (pu, pv) = (dot(w, u), dot(w, v));
    let dist = (pu * pu + pv * pv).sqrt();
    if dist <= disc {
        return (0, elevations.len());
    }
    if pu < -disc {
        return (0, 0);
    }
    let centre = pv.atan2(pu);
    let half = (disc / dist).asin();
    let lo = elevations.partition_point(|e| *e < centre - half);
    let hi = elevations.partition_point(|e| *e <= centre + half);
    (lo, hi)
}

/// Entry parameter and entry axis of a ray into a centred box, for an origin outside it.
pub(crate) fn slab(o: [f64; 3], d: [f64; 3], half: [f64; 3], max: f64) -> Option<(f64, usize)> {
    let (mut t0, mut t1, mut axis) = (f64::NEG_INFINITY, max, 0);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a].abs() > half[a] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[a];
        let (mut near, mut far) = ((-half[a] - o[a]) * inv, (half[a] - o[a]) * inv);
        if near > far {
            std::mem::swap(&mut near, &mut far);
        }
        if near > t0 {
            t0 = near;
            axis = a;
        }
        t1 = t1.min(far);
        if t0 > t1 {
            return None;
        }
    }
    (t0 > 0.0).then_some((t0, axis))
}

/// First hit of a local-frame ray on a unit-box mesh scaled to `b`: range and |cos incidence|.
/// The scaling is linear, so the ray parameter is the same in the unit space.
pub(crate) fn mesh_hit(mesh: &parry3d::shape::TriMesh, b: &Box3, o: [f64; 3], d: [f64; 3], max: f64) -> Option<(f64, f64)> {
    let s = [b.l, b.w, b.h];
    let ray = Ray::new(
        Vector::new((o[0] / s[0]) as f32, (o[1] / s[1]) as f32, (o[2] / s[2]) as f32),
        Vector::new((d[0] / s[0]) as f32, (d[1] / s[1]) as f32, (d[2] / s[2]) as f32),
    );
    let hit = mesh.cast_local_ray_and_get_normal(&ray, max as f32, false)?;
    // Normals map with the inverse transpose of the scaling.
    let nl = [hit.normal.x as f64 / s[0], hit.normal.y as f64 / s[1], hit.normal.z as f64 / s[2]];
    let norm = (nl[0] * nl[0] + nl[1] * nl[1] + nl[2] * nl[2]).sqrt();
    let cos = if norm > 0.0 { (nl[0] * d[0] + nl[1] * d[1] + nl[2] * d[2]).abs() / norm } else { 1.0 };
    Some((hit.time_of_impact as f64, cos))
}
