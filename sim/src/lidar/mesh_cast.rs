//! Rays against a vehicle mesh: a shared unit-box model scaled to the object's box. Any ray
//! goes through parry's mesh search (`mesh_hit`: the reference, and tilted columns); the beams
//! of one vertical column that enter one box share one walk over the triangles the column
//! plane cuts (`column_mesh`), each cut solved in the plane in closed form.

use crate::geometry::Box3;
use crate::world::mesh_index::MeshIndex;
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};

/// A beam of a vertical column that enters a meshed box: its ring's constants, the range to
/// beat, and the triangle that beats it (`NO_TRIANGLE` while none).
#[derive(Debug, Clone, Copy)]
pub struct Beam {
    pub ring: usize,
    pub tan: f64,
    pub cos: f64,
    pub sin: f64,
    pub best: f64,
    pub triangle: u32,
}

pub const NO_TRIANGLE: u32 = u32::MAX;

/// Which triangles one query has met (a triangle may be listed in several cells), and the
/// query's beams' tans, contiguous (for the branch-free counts in `cut_triangle`).
#[derive(Default)]
pub struct Stamps {
    marks: Vec<u32>,
    now: u32,
    tans: Vec<f64>,
}

impl Stamps {
    fn begin(&mut self, n: usize) {
        if self.marks.len() < n {
            self.marks.resize(n, 0);
        }
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.marks.fill(0);
            self.now = 1;
        }
    }

    #[inline]
    fn first_visit(&mut self, t: u32) -> bool {
        let m = &mut self.marks[t as usize];
        let first = *m != self.now;
        *m = self.now;
        first
    }
}

/// Slack on a segment's parameter: a beam through the point two triangles share hits both.
const SEGMENT_SLACK: f64 = 1e-9;

/// The beams (ascending tan) of one vertical column against a unit-box mesh scaled to `b`, in
/// the column plane: `ol` is the optical centre and `hl` the column's (unit, horizontal)
/// direction in the box frame, `[s0, s1]` the trace's horizontal span over the footprint.
/// The trace's cells are walked nearest first; every triangle the plane cuts gives a segment
/// in the plane (horizontal distance, height), and each beam, a ray in the plane, takes its
/// nearest crossing. Stops once no beam can still find a nearer one.
#[allow(clippy::too_many_arguments)]
pub fn column_mesh(index: &MeshIndex, b: &Box3, ol: [f64; 3], hl: [f64; 3], s0: f64, s1: f64, beams: &mut [Beam], stamps: &mut Stamps) {
    if beams.is_empty() {
        return;
    }
    stamps.begin(index.tris.len());
    stamps.tans.clear();
    stamps.tans.extend(beams.iter().map(|b| b.tan));
    let s = [b.l, b.w, b.h];
    // The trace in unit space: q + t e, t = horizontal distance.
    let q = [ol[0] / s[0], ol[1] / s[1]];
    let e = [hl[0] / s[0], hl[1] / s[1]];
    let (mut ta, mut tb) = (s0.max(0.0), s1);
    for a in 0..2 {
        let (lo, hi) = (index.origin[a] - q[a], index.origin[a] + index.cells[a] as f64 * index.cell[a] - q[a]);
        if e[a] == 0.0 {
            if lo > 0.0 || hi < 0.0 {
                return;
            }
        } else {
            let (n, f) = if e[a] > 0.0 { (lo / e[a], hi / e[a]) } else { (hi / e[a], lo / e[a]) };
            ta = ta.max(n);
            tb = tb.min(f);
        }
    }
    if ta > tb {
        return;
    }
    let cell_of = |a: usize, x: f64| (((x - index.origin[a]) / index.cell[a]).floor().max(0.0) as i64).min(index.cells[a] as i64 - 1);
    let mut cell = [cell_of(0, q[0] + ta * e[0]), cell_of(1, q[1] + ta * e[1])];
    let (mut step, mut t_next, mut t_delta) = ([0i64; 2], [f64::INFINITY; 2], [f64::INFINITY; 2]);
    for a in 0..2 {
        if e[a] > 0.0 {
            step[a] = 1;
            t_next[a] = (index.origin[a] + (cell[a] + 1) as f64 * index.cell[a] - q[a]) / e[a];
            t_delta[a] = index.cell[a] / e[a];
        } else if e[a] < 0.0 {
            step[a] = -1;
            t_next[a] = (index.origin[a] + cell[a] as f64 * index.cell[a] - q[a]) / e[a];
            t_delta[a] = -index.cell[a] / e[a];
        }
    }
    let nl = [-hl[1], hl[0]];
    let mut t_enter = ta;
    loop {
        let a = if t_next[0] < t_next[1] { 0 } else { 1 };
        let t_exit = t_next[a].min(tb);
        // The heights (above the optical centre) the beams still in play reach in this cell:
        // a beam whose best hit is nearer than the cell is done.
        let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
        for b in beams.iter() {
            let reach = b.best * b.cos;
            if reach >= t_enter {
                let (z0, z1) = (t_enter * b.tan, reach.min(t_exit) * b.tan);
                zlo = zlo.min(z0.min(z1));
                zhi = zhi.max(z0.max(z1));
            }
        }
        if zlo > zhi {
            return;
        }
        // The same in the unit space of the listings, with slack for rounding.
        let slack = 1e-9 * (1.0 + zlo.abs().max(zhi.abs()));
        let (ulo, uhi) = ((zlo - slack + ol[2]) / s[2], (zhi + slack + ol[2]) / s[2]);
        for item in index.cell_items(cell[0] as usize, cell[1] as usize) {
            if item.z[1] >= ulo && item.z[0] <= uhi && stamps.first_visit(item.tri) {
                cut_triangle(index, item.tri, s, ol, hl, nl, &stamps.tans, beams);
            }
        }
        t_enter = t_next[a];
        if t_enter > tb {
            return;
        }
        cell[a] += step[a];
        if cell[a] < 0 || cell[a] >= index.cells[a] as i64 {
            return;
        }
        t_next[a] += t_delta[a];
    }
}

/// Triangle `t` against the beams, if the column plane cuts it.
#[inline]
#[allow(clippy::too_many_arguments)]
fn cut_triangle(index: &MeshIndex, t: u32, s: [f64; 3], ol: [f64; 3], hl: [f64; 3], nl: [f64; 2], tans: &[f64], beams: &mut [Beam]) {
    // Each vertex: signed distance to the plane, horizontal distance along it, height.
    let tri = &index.tris[t as usize];
    let mut p = [[0.0f64; 3]; 3];
    for k in 0..3 {
        let v = tri[k];
        let w = [v[0] * s[0] - ol[0], v[1] * s[1] - ol[1], v[2] * s[2] - ol[2]];
        p[k] = [nl[0] * w[0] + nl[1] * w[1], hl[0] * w[0] + hl[1] * w[1], w[2]];
    }
    let side = [p[0][0] >= 0.0, p[1][0] >= 0.0, p[2][0] >= 0.0];
    if side[0] == side[1] && side[1] == side[2] {
        return;
    }
    let mut ends = [[0.0f64; 2]; 2];
    let mut k = 0;
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        if side[i] != side[j] && k < 2 {
            let f = p[i][0] / (p[i][0] - p[j][0]);
            ends[k] = [p[i][1] + f * (p[j][1] - p[i][1]), p[i][2] + f * (p[j][2] - p[i][2])];
            k += 1;
        }
    }
    let [a, c] = ends;
    let d = [c[0] - a[0], c[1] - a[1]];
    // Only the beams whose elevation lies between the segment's ends (seen from the centre).
    let (first, last) = if beams.len() > 4 && a[0] > 0.0 && c[0] > 0.0 {
        let (ta, tc) = (a[1] / a[0], c[1] / c[0]);
        let (lo, hi) = (ta.min(tc), ta.max(tc));
        let slack = 1e-9 * (1.0 + hi.abs().max(lo.abs()));
        below(tans, lo - slack, hi + slack)
    } else {
        (0, beams.len())
    };
    let cross_a = a[0] * d[1] - a[1] * d[0];
    for beam in &mut beams[first..last] {
        let den = beam.cos * d[1] - beam.sin * d[0];
        if den == 0.0 {
            continue;
        }
        let inv = 1.0 / den;
        let range = cross_a * inv;
        let along = (a[0] * beam.sin - a[1] * beam.cos) * inv;
        if (-SEGMENT_SLACK..=1.0 + SEGMENT_SLACK).contains(&along) && range > 0.0 && range < beam.best {
            beam.best = range;
            beam.triangle = t;
        }
    }
}

/// For ascending `tans` and `lo <= hi`: the number of tans below `lo` and the number at most
/// `hi`, i.e. `partition_point(|t| t < lo)` and `partition_point(|t| t <= hi)`, counted
/// branch-free (a few beams: cheaper than two binary searches' dependent loads).
#[inline]
fn below(tans: &[f64], lo: f64, hi: f64) -> (usize, usize) {
    let (mut a, mut b) = (0usize, 0usize);
    for t in tans {
        a += (*t < lo) as usize;
        b += (*t <= hi) as usize;
    }
    (a, b)
}

/// |cos| of the incidence of a beam (local direction `d`) on triangle `t` of a mesh scaled to `b`.
pub fn triangle_incidence(index: &MeshIndex, t: u32, b: &Box3, d: [f64; 3]) -> f64 {
    let n = index.normals[t as usize];
    // Normals map with the inverse transpose of the scaling.
    let m = [n[0] / b.l, n[1] / b.w, n[2] / b.h];
    let norm = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
    if norm > 0.0 { (m[0] * d[0] + m[1] * d[1] + m[2] * d[2]).abs() / norm } else { 1.0 }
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

    #[test]
    fn counts_are_the_partition_points() {
        let tans = [-0.4, -0.2, -0.2, -0.1, 0.0, 0.0, 0.05, 0.3];
        for lo in [-1.0, -0.4, -0.3, -0.2, -0.15, 0.0, 0.01, 0.3, 0.5] {
            for hi in [-0.4, -0.2, -0.1, 0.0, 0.04, 0.3, 1.0] {
                if lo <= hi {
                    assert_eq!(below(&tans, lo, hi), (tans.partition_point(|t| *t < lo), tans.partition_point(|t| *t <= hi)), "{lo} {hi}");
                }
            }
        }
        assert_eq!(below(&[], 0.0, 1.0), (0, 0));
    }

    /// The column walk finds, beam for beam, the hit of parry's per-ray mesh search: same
    /// misses, ranges within float rounding of the f32 search, same incidence.
    #[test]
    fn column_walk_matches_per_beam_search() {
        let model = crate::world::mesh::parse_obj(&sphere_obj(16, 24), "sphere.obj").unwrap();
        let b = Box3 { x: 6.0, y: 1.0, z: 0.75, l: 4.5, w: 1.8, h: 1.5, yaw: 0.3 };
        let (mut hits, mut beams_n, mut differ) = (0, 0, 0);
        for o in [[0.0, 0.0, 1.8], [0.0, 0.0, 0.4], [1.0, -0.5, 4.0]] {
            let ol = to_local(&b, o, true);
            for a in 0..400 {
                let az = -0.25 + 0.8 * a as f64 / 399.0;
                let hl = to_local(&b, [az.cos(), az.sin(), 0.0], false);
                let mut beams: Vec<Beam> = (0..64)
                    .map(|i| {
                        let (sin, cos) = (-25.0 + 27.0 * i as f64 / 63.0f64).to_radians().sin_cos();
                        Beam { ring: i, tan: sin / cos, cos, sin, best: 100.0, triangle: NO_TRIANGLE }
                    })
                    .collect();
                column_mesh(&model.index, &b, ol, hl, f64::NEG_INFINITY, 100.0, &mut beams, &mut Stamps::default());
                for e in &beams {
                    let d = [e.cos * hl[0], e.cos * hl[1], e.sin];
                    let want = mesh_hit(&model.mesh, &b, ol, d, 100.0);
                    let got = (e.triangle != NO_TRIANGLE).then(|| (e.best, triangle_incidence(&model.index, e.triangle, &b, d)));
                    match (got, want) {
                        (Some(g), Some(w)) => {
                            assert!((g.0 - w.0).abs() < 1e-4 && (g.1 - w.1).abs() < 1e-3, "azimuth {az}, ring {}: {g:?} vs {w:?}", e.ring);
                            hits += 1;
                        }
                        (None, None) => {}
                        _ => differ += 1,
                    }
                    beams_n += 1;
                }
            }
        }
        // Rays grazing a shared edge may fall either way in f32.
        assert!(differ * 20_000 <= beams_n, "{differ} of {beams_n} beams differ");
        assert!(hits > beams_n / 12, "{hits} of {beams_n} beams hit");
    }
}
