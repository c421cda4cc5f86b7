//! Rays against a vehicle mesh: a shared unit-box `TriMesh` scaled to the object's box. One
//! beam alone goes through parry's mesh search; the beams of one vertical column that enter
//! one box share one pass over the triangles near the column plane.

use crate::geometry::Box3;
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};

/// A beam that enters a meshed box: ring, local direction, tan of its elevation, the range to
/// beat and the nearest triangle hit so far (unit space).
pub struct Entering {
    pub ring: usize,
    pub d: [f64; 3],
    pub tan: f64,
    pub max: f64,
    pub hit: Option<parry3d::query::RayIntersection>,
}

/// From this many beams into one meshed box on, the column's beams share one pass over the
/// triangles near their plane instead of one mesh search each.
pub const SLICE_MIN_BEAMS: usize = 3;

/// Slack of the slice (m, and in tan of elevation): the beams are cast in f32, a hair off the
/// f64 plane; every triangle they could touch stays in.
const SLICE_SLACK: f64 = 1e-4;

/// All `entering` beams of one vertical column against a unit-box mesh scaled to `b`: the
/// triangles within `SLICE_SLACK` of the column plane (pruned through the mesh's BVH), each
/// tested, with parry's own ray-triangle cast, against the beams its elevation extent spans.
/// The nearest hit per beam is what the mesh search would return (the same triangle tests).
/// `rays` is scratch space for the beams' unit-space rays.
pub fn slice_mesh(mesh: &parry3d::shape::TriMesh, b: &Box3, ol: [f64; 3], hl: [f64; 3], entering: &mut [Entering], rays: &mut Vec<Ray>) {
    let s = [b.l, b.w, b.h];
    // Plane normal in the box frame (metric), and as a function of unit-space points.
    let nl = [-hl[1], hl[0]];
    let m = [nl[0] * s[0], nl[1] * s[1]];
    let c0 = nl[0] * ol[0] + nl[1] * ol[1];
    rays.clear();
    rays.extend(entering.iter().map(|e| unit_ray(b, ol, e.d)));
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
pub fn scaled_hit(b: &Box3, d: [f64; 3], hit: &parry3d::query::RayIntersection) -> (f64, f64) {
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
    use crate::lidar::scene::to_local;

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
        let rings: Vec<(f64, f64)> = (0..64).map(|i| (-25.0 + 27.0 * i as f64 / 63.0f64).to_radians().sin_cos()).collect();
        let (mut hits, mut beams) = (0, 0);
        for a in 0..200 {
            let az = -0.2 + 0.6 * a as f64 / 199.0;
            let ol = to_local(&b, o, true);
            let hl = to_local(&b, [az.cos(), az.sin(), 0.0], false);
            let mut entering: Vec<Entering> = rings
                .iter()
                .enumerate()
                .map(|(i, (sin, cos))| Entering { ring: i, d: [cos * hl[0], cos * hl[1], *sin], tan: sin / cos, max: 100.0, hit: None })
                .collect();
            slice_mesh(&model.mesh, &b, ol, hl, &mut entering, &mut Vec::new());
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
