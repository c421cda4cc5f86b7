//! A unit-box mesh's triangles by the vertical planes that can cut them. A vertical plane's
//! trace in the x-y plane is a line: its direction's angle and its signed offset from the
//! origin. The index splits angles and offsets into bins and lists, per (angle, offset) bin,
//! every triangle that some line of the bin crosses (a superset: each triangle's offset
//! interval is widened by how far the bin's angles can turn it). A column's plane reads one
//! list; the list is sorted by how far along the bin's direction each triangle begins, so a
//! caster can stop once no beam can reach further. Vertices in f64 (the `TriMesh`'s f32
//! values, widened exactly).

use parry3d::shape::TriMesh;
use std::f64::consts::PI;

/// One triangle as the plane test reads it: the x, y of its vertices and its height range,
/// in one cache line.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
pub struct Footprint {
    pub xy: [[f64; 2]; 3],
    pub z: [f64; 2],
}

/// A listed triangle and a lower bound on where it begins along the bin's direction.
#[derive(Debug, Clone, Copy)]
pub struct Listing {
    pub tri: u32,
    pub key: f32,
}

/// The line a vertical plane traces, as the index bins it.
#[derive(Debug, Clone, Copy)]
pub struct Trace {
    /// Unit direction and unit normal (direction turned left).
    pub dir: [f64; 2],
    pub normal: [f64; 2],
    /// normal . p for every point p of the line.
    pub offset: f64,
}

impl Trace {
    /// The line through `q` along `e` (need not be unit; None if zero).
    pub fn new(q: [f64; 2], e: [f64; 2]) -> Option<Trace> {
        let len = e[0].hypot(e[1]);
        if !(len > 0.0) {
            return None;
        }
        let dir = [e[0] / len, e[1] / len];
        let normal = [-dir[1], dir[0]];
        Some(Trace { dir, normal, offset: normal[0] * q[0] + normal[1] * q[1] })
    }
}

/// Rounding slack of the interval tests (unit-box units).
const SLACK: f64 = 1e-9;
/// Listings per model stay near this (angle bins are halved until they do, down to 16).
const LISTING_BUDGET: usize = 500_000;

#[derive(Debug, Clone)]
pub struct MeshIndex {
    /// Each triangle's vertices, in ascending order of their index in the mesh (so an edge is
    /// always taken the same way round by the two triangles sharing it).
    pub tris: Vec<[[f64; 3]; 3]>,
    /// Face normals (not normalised).
    pub normals: Vec<[f64; 3]>,
    pub footprints: Vec<Footprint>,
    /// Every vertex lies within `radius` of the z axis.
    pub radius: f64,
    /// How far a bin's lines can turn a point's projection: half the bin's angle times radius.
    pub turn: f64,
    angles: usize,
    offsets: usize,
    /// Bin (angle a, offset o) holds `items[starts[a * offsets + o]..starts[a * offsets + o + 1]]`.
    starts: Vec<u32>,
    items: Vec<Listing>,
}

impl MeshIndex {
    pub fn new(mesh: &TriMesh) -> MeshIndex {
        let verts: Vec<[f64; 3]> =
            mesh.vertices().iter().map(|v| [v.x as f64, v.y as f64, v.z as f64]).collect();
        let tris: Vec<[[f64; 3]; 3]> = mesh
            .indices()
            .iter()
            .map(|t| {
                let mut t = *t;
                t.sort_unstable();
                t.map(|i| verts[i as usize])
            })
            .collect();
        let normals = tris
            .iter()
            .map(|t| {
                let [a, b, c] = *t;
                let (e, f) = (
                    [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                    [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
                );
                [e[1] * f[2] - e[2] * f[1], e[2] * f[0] - e[0] * f[2], e[0] * f[1] - e[1] * f[0]]
            })
            .collect();
        let footprints: Vec<Footprint> = tris
            .iter()
            .map(|p| Footprint {
                xy: p.map(|v| [v[0], v[1]]),
                z: [p[0][2].min(p[1][2]).min(p[2][2]), p[0][2].max(p[1][2]).max(p[2][2])],
            })
            .collect();
        let radius =
            verts.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max) * (1.0 + 1e-12) + SLACK;
        // Angle bins over the full turn (a direction, not only a line: the lists are sorted
        // along it), as many as the budget allows; offset bins about twice as wide as a bin's
        // lines turn a point (so a small triangle is listed in two or three of them).
        let n = tris.len().max(1);
        let mut angles = 256;
        while angles > 16 && angles * n * 3 > LISTING_BUDGET {
            angles /= 2;
        }
        let width = 2.0 * PI / angles as f64;
        // |n(theta) - n(centre)| <= |theta - centre| <= width / 2 (with rounding slack).
        let turn = width / 2.0 * (1.0 + 1e-6) * radius + SLACK;
        let offsets = (radius / turn).round().clamp(8.0, 256.0) as usize;
        let bin = 2.0 * radius / offsets as f64;
        let offset_bin = |x: f64| (((x + radius) / bin).floor().max(0.0) as usize).min(offsets - 1);
        let mut lists: Vec<Vec<(f64, u32)>> = vec![Vec::new(); angles * offsets];
        for a in 0..angles {
            let th = -PI + (a as f64 + 0.5) * width;
            let (dir, normal) = ([th.cos(), th.sin()], [-th.sin(), th.cos()]);
            for (i, f) in footprints.iter().enumerate() {
                let d = f.xy.map(|v| normal[0] * v[0] + normal[1] * v[1]);
                let along = f.xy.map(|v| dir[0] * v[0] + dir[1] * v[1]);
                let lo = d[0].min(d[1]).min(d[2]) - turn;
                let hi = d[0].max(d[1]).max(d[2]) + turn;
                if hi < -radius || lo > radius {
                    continue;
                }
                let key = along[0].min(along[1]).min(along[2]);
                for o in offset_bin(lo)..=offset_bin(hi) {
                    lists[a * offsets + o].push((key, i as u32));
                }
            }
        }
        let mut starts = Vec::with_capacity(lists.len() + 1);
        let mut items = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        starts.push(0u32);
        for l in &mut lists {
            l.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            // The key rounded down to f32 (a lower bound still).
            items.extend(l.iter().map(|&(k, tri)| Listing { tri, key: lower_f32(k) }));
            starts.push(items.len() as u32);
        }
        MeshIndex { tris, normals, footprints, radius, turn, angles, offsets, starts, items }
    }

    /// Every triangle the line `trace` can cross, in ascending `key`: a triangle's vertices
    /// all lie at or beyond `key - turn` along `trace.dir`. Empty when the line passes clear
    /// of the model.
    #[inline(always)]
    pub fn along(&self, trace: &Trace) -> &[Listing] {
        let r = self.radius;
        if !(trace.offset.abs() <= r) {
            return &[];
        }
        let width = 2.0 * PI / self.angles as f64;
        let th = trace.dir[1].atan2(trace.dir[0]);
        let a = (((th + PI) / width).floor().max(0.0) as usize).min(self.angles - 1);
        let bin = 2.0 * r / self.offsets as f64;
        let o = (((trace.offset + r) / bin).floor().max(0.0) as usize).min(self.offsets - 1);
        let c = a * self.offsets + o;
        &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
    }

    /// Listings held (memory: 8 bytes each).
    pub fn listings(&self) -> usize {
        self.items.len()
    }
}

/// The largest f32 at or below `x`.
fn lower_f32(x: f64) -> f32 {
    let f = x as f32;
    if f as f64 > x {
        f.next_down()
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Vector;

    /// A crumpled sheet of small triangles over the unit square, and some long slivers.
    fn mesh() -> TriMesh {
        let mut v = Vec::new();
        let mut t = Vec::new();
        let n = 24;
        for i in 0..=n {
            for j in 0..=n {
                let (x, y) = (i as f32 / n as f32 - 0.5, j as f32 / n as f32 - 0.5);
                v.push(Vector::new(x, y, ((i * 7 + j * 3) % 5) as f32 / 10.0 - 0.25));
            }
        }
        for i in 0..n as u32 {
            for j in 0..n as u32 {
                let k = |a: u32, b: u32| a * (n as u32 + 1) + b;
                t.push([k(i, j), k(i + 1, j), k(i + 1, j + 1)]);
                t.push([k(i, j), k(i + 1, j + 1), k(i, j + 1)]);
            }
        }
        // Slivers corner to corner.
        let c = v.len() as u32;
        v.extend([
            Vector::new(-0.5, -0.5, 0.0),
            Vector::new(0.5, 0.5, 0.1),
            Vector::new(0.49, 0.5, -0.1),
            Vector::new(0.5, -0.5, 0.2),
        ]);
        t.push([c, c + 1, c + 2]);
        t.push([c + 3, c + 2, c]);
        TriMesh::new(v, t).unwrap()
    }

    /// Every triangle a line crosses is listed for it, no nearer along it than its key says,
    /// and the listings come in ascending key.
    #[test]
    fn every_triangle_a_line_crosses_is_listed() {
        let index = MeshIndex::new(&mesh());
        let (mut crossings, mut listed) = (0, 0);
        for k in 0..3000 {
            let th = k as f64 * 0.618_034 * 2.0 * PI;
            let e = [th.cos() * (1.0 + (k % 3) as f64), th.sin() * (1.0 + (k % 3) as f64)];
            let q = [((k * 37) % 101) as f64 / 100.0 - 0.5, ((k * 53) % 97) as f64 / 96.0 - 0.5];
            let trace = Trace::new(q, e).unwrap();
            let list = index.along(&trace);
            listed += list.len();
            assert!(list.windows(2).all(|w| w[0].key <= w[1].key));
            for (i, f) in index.footprints.iter().enumerate() {
                let d =
                    f.xy.map(|v| trace.normal[0] * (v[0] - q[0]) + trace.normal[1] * (v[1] - q[1]));
                let crosses = d.iter().any(|x| *x >= 0.0) && d.iter().any(|x| *x <= 0.0);
                if crosses {
                    crossings += 1;
                    let l = list.iter().find(|l| l.tri == i as u32);
                    let first =
                        f.xy.iter()
                            .map(|v| trace.dir[0] * v[0] + trace.dir[1] * v[1])
                            .fold(f64::INFINITY, f64::min);
                    assert!(
                        l.is_some_and(|l| l.key as f64 - index.turn <= first),
                        "line {k} misses triangle {i}"
                    );
                }
            }
        }
        assert!(crossings > 30_000, "{crossings}");
        // A superset, but not the whole mesh.
        assert!(listed < 3000 * index.tris.len() / 4, "{listed}");
    }

    #[test]
    fn a_line_clear_of_the_model_lists_nothing() {
        let index = MeshIndex::new(&mesh());
        assert!(index.along(&Trace::new([0.0, 0.8], [1.0, 0.0]).unwrap()).is_empty());
        assert!(!index.along(&Trace::new([0.0, 0.3], [1.0, 0.0]).unwrap()).is_empty());
    }
}
