//! The fast caster. Columns are cast in parallel; inside a column every beam shares the
//! firing time, the optical centre and the plane spanned by the column's azimuth and the
//! sensor's up axis. So each target is culled once per column (swept sphere against the
//! plane), posed exactly at the column's time, and its box's angular extent in that plane
//! selects the few beams that can reach it; only those are slab-tested, and only beams that
//! enter a meshed object's box are tested against its mesh.

use super::measure::{measure, Hit};
use super::rig::SensorRig;
use super::scan::{Point, Scan};
use super::scene::{to_local, RevolutionScene};
use super::{pose_time, rng, CastError};
use crate::geometry::Box3;
use crate::scenario::Timing;
use crate::world::{Shape, Surface};
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use rayon::prelude::*;

const COLUMNS_PER_TASK: u32 = 32;

pub fn cast(scene: &RevolutionScene, rig: &SensorRig, k: i64, timing: Timing, seed: u64) -> Result<Scan, CastError> {
    let spec = &rig.spec;
    let trig: Vec<(f64, f64)> = spec.elevations.iter().map(|e| (e.cos(), e.sin())).collect();
    // Chunks of columns share one output buffer and one hit buffer (allocation showed up in profiles).
    let chunks: Vec<u32> = (0..spec.azimuth_steps).step_by(COLUMNS_PER_TASK as usize).collect();
    let columns: Vec<Vec<Point>> = chunks
        .into_par_iter()
        .map(|j0| {
            let j1 = (j0 + COLUMNS_PER_TASK).min(spec.azimuth_steps);
            let mut out = Vec::with_capacity((j1 - j0) as usize * trig.len());
            let mut best = vec![None; trig.len()];
            for j in j0..j1 {
                cast_column(&Revolution { scene, rig, k, timing, seed, trig: &trig }, j, &mut best, &mut out)?;
            }
            Ok(out)
        })
        .collect::<Result<_, CastError>>()?;
    Ok(Scan {
        agent: rig.agent.clone(),
        revolution: k,
        scan_start: rig.revolution_start(k),
        scan_end: rig.revolution_end(k),
        points: columns.concat(),
    })
}

/// What every column of one revolution shares.
struct Revolution<'a> {
    scene: &'a RevolutionScene<'a>,
    rig: &'a SensorRig,
    k: i64,
    timing: Timing,
    seed: u64,
    /// (cos, sin) of each channel's elevation.
    trig: &'a [(f64, f64)],
}

fn cast_column(rev: &Revolution, j: u32, best: &mut [Option<Hit>], out: &mut Vec<Point>) -> Result<(), CastError> {
    let Revolution { scene, rig, k, timing, seed, trig } = *rev;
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
    let nn = uu.cross(&vv);
    let (u, v, n) = ([uu.x, uu.y, uu.z], [vv.x, vv.y, vv.z], [nn.x, nn.y, nn.z]);
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    best.fill(None);
    let limit = |h: &Option<Hit>| h.map_or(spec.max_range, |h| h.range);

    let gz = scene.world.ground_z;
    for (i, (c, s)) in trig.iter().enumerate() {
        let dz = c * u[2] + s * v[2];
        if dz < 0.0 {
            let r = (gz - o[2]) / dz;
            if r >= 0.0 && r < limit(&best[i]) {
                best[i] = Some(Hit { range: r, object: 0, surface: Surface::Ground, cos_incidence: -dz });
            }
        }
    }

    for target in &scene.targets {
        let c = target.sphere_centre;
        let w = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
        let rad = target.sphere_radius;
        if dot(w, n).abs() > rad || dot(w, u) < -rad || dot(w, w).sqrt() - rad > spec.max_range {
            continue;
        }
        let Some(b) = scene.pose(target, t_pose) else { continue };
        let (lo, hi) = beam_range(&b, o, u, v, n, &spec.elevations);
        if lo >= hi {
            continue;
        }
        let ol = to_local(&b, o, true);
        let (ul, vl) = (to_local(&b, u, false), to_local(&b, v, false));
        let half = [b.l / 2.0, b.w / 2.0, b.h / 2.0];
        for i in lo..hi {
            let (ce, se) = trig[i];
            let d = [ce * ul[0] + se * vl[0], ce * ul[1] + se * vl[1], ce * ul[2] + se * vl[2]];
            let max = limit(&best[i]);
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

    let mut rng = rng::stream(seed, rng::MEASUREMENT, rig.index as u64, k, j as u64);
    out.extend(best.iter().zip(trig).enumerate().filter_map(|(i, (h, (ce, se)))| measure(spec, i, [ce * ca, ce * sa, *se], t_fire, *h, &mut rng)));
    Ok(())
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
