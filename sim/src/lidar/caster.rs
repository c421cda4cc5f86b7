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
    let per_chunk = (COLUMNS_PER_TASK as usize * rings.len()).max(1);
    let rays = spec.azimuth_steps as usize * rings.len();
    let mut points: Vec<Point> = Vec::with_capacity(rays);
    let counts: Vec<usize> = points.spare_capacity_mut()[..rays]
        .par_chunks_mut(per_chunk)
        .enumerate()
        .map(|(c, region)| {
            let j0 = c as u32 * COLUMNS_PER_TASK;
            let j1 = (j0 + COLUMNS_PER_TASK).min(spec.azimuth_steps);
            let mut out = Out { region, len: 0 };
            let mut scratch = Scratch { best: vec![None; rings.len()], seen: vec![u32::MAX; scene.targets.len()], entering: Vec::new() };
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
    /// Beams of one column that enter one meshed box.
    entering: Vec<Entering>,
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
        upright_column(scene, rings, &column, j, best, &mut scratch.seen, &mut scratch.entering);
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
fn upright_column(scene: &RevolutionScene, rings: &[Ring], c: &Column, j: u32, best: &mut [Option<Hit>], seen: &mut [u32], entering: &mut Vec<Entering>) {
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
                upright_target(scene, &scene.targets[idx as usize], rings, c, h, best, entering);
            }
        }
        true
    });
}

/// One target against a vertical column's beams, all in closed form but the mesh search.
fn upright_target(scene: &RevolutionScene, target: &Target, rings: &[Ring], c: &Column, h: [f64; 2], best: &mut [Option<Hit>], entering: &mut Vec<Entering>) {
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
    entering.clear();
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
        match &target.shape {
            Shape::Box => {
                let cos_incidence = if s0 >= z0 { r.cos * hl[axis].abs() } else { r.sin.abs() };
                best[i] = Some(Hit { range: t_in, object: target.id, surface: target.surface, cos_incidence });
            }
            Shape::Mesh(_) => entering.push(Entering { ring: i, d: [r.cos * hl[0], r.cos * hl[1], r.sin], tan: r.tan, max, hit: None }),
        }
    }
    let Shape::Mesh(m) = &target.shape else { return };
    if entering.len() < SLICE_MIN_BEAMS {
        for e in entering.iter() {
            if let Some((range, cos_incidence)) = mesh_hit(&m.mesh, &b, ol, e.d, e.max) {
                best[e.ring] = Some(Hit { range, object: target.id, surface: target.surface, cos_incidence });
            }
        }
        return;
    }
    slice_mesh(&m.mesh, &b, ol, hl, entering);
    for e in entering.iter() {
        if let Some(hit) = e.hit {
            let (range, cos_incidence) = scaled_hit(&b, e.d, &hit);
            best[e.ring] = Some(Hit { range, object: target.id, surface: target.surface, cos_incidence });
        }
    }
}

/// A beam that enters a meshed box: ring, local direction, tan of its elevation, the range to
/// beat and the nearest triangle hit so far (unit space).
struct Entering {
    ring: usize,
    d: [f64; 3],
    tan: f64,
    max: f64,
    hit: Option<parry3d::query::RayIntersection>,
}

/// From this many beams into one meshed box on, the column's beams share one pass over the
/// triangles near their plane instead of one mesh search each.
const SLICE_MIN_BEAMS: usize = 3;

/// Slack of the slice (m, and in tan of elevation): the beams are cast in f32, a hair off the
/// f64 plane; every triangle they could touch stays in.
const SLICE_SLACK: f64 = 1e-4;

/// All `entering` beams of one vertical column against a unit-box mesh scaled to `b`: the
/// triangles within `SLICE_SLACK` of the column plane (pruned through the mesh's BVH), each
/// tested, with parry's own ray-triangle cast, against the beams its elevation extent spans.
/// The nearest hit per beam is what the mesh search would return (the same triangle tests).
fn slice_mesh(mesh: &parry3d::shape::TriMesh, b: &Box3, ol: [f64; 3], hl: [f64; 3], entering: &mut [Entering]) {
    let s = [b.l, b.w, b.h];
    // Plane normal in the box frame (metric), and as a function of unit-space points.
    let nl = [-hl[1], hl[0]];
    let m = [nl[0] * s[0], nl[1] * s[1]];
    let c0 = nl[0] * ol[0] + nl[1] * ol[1];
    let rays: Vec<Ray> = entering.iter().map(|e| unit_ray(b, ol, e.d)).collect();
    let near_plane = |node: &parry3d::partitioning::BvhNode| {
        let a = node.aabb();
        let centre = 0.5 * (m[0] * (a.mins.x + a.maxs.x) as f64 + m[1] * (a.mins.y + a.maxs.y) as f64);
        let radius = 0.5 * (m[0].abs() * (a.maxs.x - a.mins.x) as f64 + m[1].abs() * (a.maxs.y - a.mins.y) as f64);
        (centre - c0).abs() <= radius + SLICE_SLACK
    };
    for t in mesh.bvh().leaves(near_plane) {
        let tri = mesh.triangle(t);
        let p = [tri.a, tri.b, tri.c].map(|v| [v.x as f64 * s[0] - ol[0], v.y as f64 * s[1] - ol[1], v.z as f64 * s[2] - ol[2]]);
        let dist = p.map(|q| nl[0] * q[0] + nl[1] * q[1]);
        if dist.iter().all(|d| *d > SLICE_SLACK) || dist.iter().all(|d| *d < -SLICE_SLACK) {
            continue;
        }
        // Elevation extent of the triangle seen from the centre, in the plane; all beams when
        // it reaches behind or above the centre's vertical.
        let along = p.map(|q| q[0] * hl[0] + q[1] * hl[1]);
        let (lo, hi) = if along.iter().all(|a| *a > SLICE_SLACK) {
            let tans = [0, 1, 2].map(|k| p[k][2] / along[k]);
            let (t0, t1) = (tans.iter().copied().fold(f64::INFINITY, f64::min), tans.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            (t0 - SLICE_SLACK * (1.0 + t0.abs()), t1 + SLICE_SLACK * (1.0 + t1.abs()))
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        };
        let first = entering.partition_point(|e| e.tan < lo);
        for (e, ray) in entering[first..].iter_mut().zip(&rays[first..]) {
            if e.tan > hi {
                break;
            }
            let best = e.hit.map_or(e.max as f32, |h| h.time_of_impact);
            if let Some(h) = tri.cast_local_ray_and_get_normal(ray, best, false) {
                if e.hit.is_none_or(|old| h.time_of_impact < old.time_of_impact) {
                    e.hit = Some(h);
                }
            }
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
    let hit = mesh.cast_local_ray_and_get_normal(&unit_ray(b, o, d), max as f32, false)?;
    Some(scaled_hit(b, d, &hit))
}

/// A local-frame ray in the unit space of a mesh scaled to `b`.
fn unit_ray(b: &Box3, o: [f64; 3], d: [f64; 3]) -> Ray {
    let s = [b.l, b.w, b.h];
    Ray::new(
        Vector::new((o[0] / s[0]) as f32, (o[1] / s[1]) as f32, (o[2] / s[2]) as f32),
        Vector::new((d[0] / s[0]) as f32, (d[1] / s[1]) as f32, (d[2] / s[2]) as f32),
    )
}

/// Range and |cos incidence| of a unit-space hit of the local direction `d`.
fn scaled_hit(b: &Box3, d: [f64; 3], hit: &parry3d::query::RayIntersection) -> (f64, f64) {
    let s = [b.l, b.w, b.h];
    // Normals map with the inverse transpose of the scaling.
    let nl = [hit.normal.x as f64 / s[0], hit.normal.y as f64 / s[1], hit.normal.z as f64 / s[2]];
    let norm = (nl[0] * nl[0] + nl[1] * nl[1] + nl[2] * nl[2]).sqrt();
    let cos = if norm > 0.0 { (nl[0] * d[0] + nl[1] * d[1] + nl[2] * d[2]).abs() / norm } else { 1.0 };
    (hit.time_of_impact as f64, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A UV sphere as OBJ text: hundreds of small triangles, like a vehicle model.
    fn sphere_obj(rings: usize, segments: usize) -> String {
        let mut s = String::new();
        for i in 0..=rings {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            for k in 0..segments {
                let ph = 2.0 * std::f64::consts::PI * k as f64 / segments as f64;
                s += &format!("v {} {} {}\n", th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
            }
        }
        for i in 0..rings {
            for k in 0..segments {
                let v = |i: usize, k: usize| i * segments + k % segments + 1;
                s += &format!("f {} {} {} {}\n", v(i, k), v(i, k + 1), v(i + 1, k + 1), v(i + 1, k));
            }
        }
        s
    }

    /// One pass over the triangles near a column plane finds, beam for beam, the hit of the
    /// per-beam mesh search.
    #[test]
    fn sliced_mesh_matches_per_beam_search() {
        let model = crate::world::mesh::parse_obj(&sphere_obj(16, 24), "sphere.obj").unwrap();
        let b = Box3 { x: 6.0, y: 1.0, z: 0.75, l: 4.5, w: 1.8, h: 1.5, yaw: 0.3 };
        let o = [0.0, 0.0, 1.8];
        let rings: Vec<Ring> = (0..64).map(|i| Ring::new((-25.0 + 27.0 * i as f64 / 63.0f64).to_radians())).collect();
        let (mut hits, mut beams) = (0, 0);
        for a in 0..200 {
            let az = -0.2 + 0.6 * a as f64 / 199.0;
            let ol = to_local(&b, o, true);
            let hl = to_local(&b, [az.cos(), az.sin(), 0.0], false);
            let mut entering: Vec<Entering> = rings
                .iter()
                .enumerate()
                .map(|(i, r)| Entering { ring: i, d: [r.cos * hl[0], r.cos * hl[1], r.sin], tan: r.tan, max: 100.0, hit: None })
                .collect();
            slice_mesh(&model.mesh, &b, ol, hl, &mut entering);
            for e in &entering {
                let want = mesh_hit(&model.mesh, &b, ol, e.d, e.max).map(|h| h.0);
                let got = e.hit.map(|h| scaled_hit(&b, e.d, &h).0);
                assert_eq!(got, want, "azimuth {az}, ring {}", e.ring);
                hits += got.is_some() as usize;
                beams += 1;
            }
        }
        assert!(hits > beams / 10, "{hits} of {beams} beams hit");
    }
}
