//! A tilted column plane (a sensor whose up axis leans): every target's swept sphere is culled
//! against the plane, then the beams its box's angular extent in the plane selects are
//! slab-tested, and mesh-tested where the target is meshed.

use super::column::{Best, Column};
use super::mesh_cast::mesh_hit;
use super::scene::{to_local_sc, RevolutionScene};
use crate::geometry::Box3;
use crate::world::Shape;

/// A tilted column plane: every target's swept sphere against the plane, then the beams its
/// box's angular extent in the plane selects, slab-tested.
pub fn cast(
    scene: &RevolutionScene,
    rings: &super::column::Rings,
    elevations: &[f64],
    c: &Column,
    best: &mut Best,
) {
    let Column { o, u, v, t_pose, max_range } = *c;
    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    for (index, target) in scene.targets.iter().enumerate() {
        let sc = target.sphere_centre;
        let w = [sc[0] - o[0], sc[1] - o[1], sc[2] - o[2]];
        let rad = target.sphere_radius;
        if dot(w, n).abs() > rad || dot(w, u) < -rad || dot(w, w).sqrt() - rad > max_range {
            continue;
        }
        let Some(p) = scene.pose(target, t_pose) else { continue };
        let b = p.b;
        let (lo, hi) = beam_range(&b, o, u, v, n, elevations);
        if lo >= hi {
            continue;
        }
        let ol = to_local_sc(&b, p.sin, p.cos, o, true);
        let (ul, vl) =
            (to_local_sc(&b, p.sin, p.cos, u, false), to_local_sc(&b, p.sin, p.cos, v, false));
        let half = [b.l / 2.0, b.w / 2.0, b.h / 2.0];
        for i in lo..hi {
            let (ce, se) = (rings.cos[i], rings.sin[i]);
            let d = [ce * ul[0] + se * vl[0], ce * ul[1] + se * vl[1], ce * ul[2] + se * vl[2]];
            let max = best.range[i];
            let Some((t_in, axis)) = slab(ol, d, half, max) else { continue };
            let hit = match &target.shape {
                Shape::Box => Some((t_in, d[axis].abs())),
                Shape::Mesh(m) => mesh_hit(&m.mesh, &b, ol, d, max),
            };
            if let Some((range, cos_incidence)) = hit {
                best.set(i, range, index as u32, cos_incidence);
            }
        }
    }
}

/// Beams `lo..hi` (elevations ascending) whose direction can reach the box's bounding sphere:
/// the sphere cuts the column plane in a disc, seen from the origin under an angular interval.
fn beam_range(
    b: &Box3,
    o: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
    n: [f64; 3],
    elevations: &[f64],
) -> (usize, usize) {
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
