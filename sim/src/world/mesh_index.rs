//! A unit-box mesh's triangles by footprint: a 2-D grid over the model's x-y extent whose cell
//! lists every triangle whose x-y bounding box overlaps it. A vertical plane cuts exactly the
//! triangles whose footprint its trace crosses, so walking the trace's cells finds them all,
//! nearest first. Each listing carries the triangle's height range, so a walk can skip the
//! triangles no beam still in play can reach. Vertices in f64 (the `TriMesh`'s f32 values,
//! widened exactly).

use parry3d::shape::TriMesh;

/// A triangle listed in a cell, with its height range.
#[derive(Debug, Clone, Copy)]
pub struct Listing {
    pub tri: u32,
    pub z: [f64; 2],
}

#[derive(Debug, Clone)]
pub struct MeshIndex {
    /// Each triangle's vertices, in ascending order of their index in the mesh (so an edge is
    /// always taken the same way round by the two triangles sharing it).
    pub tris: Vec<[[f64; 3]; 3]>,
    /// Face normals (not normalised).
    pub normals: Vec<[f64; 3]>,
    pub origin: [f64; 2],
    pub cell: [f64; 2],
    pub cells: [usize; 2],
    /// Cell (x, y) holds `items[offsets[y * cells[0] + x]..offsets[y * cells[0] + x + 1]]`.
    offsets: Vec<u32>,
    items: Vec<Listing>,
}

impl MeshIndex {
    pub fn new(mesh: &TriMesh) -> MeshIndex {
        let verts: Vec<[f64; 3]> = mesh.vertices().iter().map(|v| [v.x as f64, v.y as f64, v.z as f64]).collect();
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
                let (e, f) = ([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
                [e[1] * f[2] - e[2] * f[1], e[2] * f[0] - e[0] * f[2], e[0] * f[1] - e[1] * f[0]]
            })
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for v in &verts {
            for a in 0..2 {
                lo[a] = lo[a].min(v[a]);
                hi[a] = hi[a].max(v[a]);
            }
        }
        // A few triangles per cell.
        let side = ((tris.len() as f64 / 4.0).sqrt().round() as usize).clamp(1, 64);
        let cells = [side, side];
        let cell = [0, 1].map(|a| ((hi[a] - lo[a]) / side as f64).max(1e-9) * (1.0 + 1e-9));
        let index_of = |a: usize, x: f64| (((x - lo[a]) / cell[a]).floor().max(0.0) as usize).min(cells[a] - 1);
        let ranges: Vec<[usize; 4]> = tris
            .iter()
            .map(|p| {
                let (x0, x1) = (p[0][0].min(p[1][0]).min(p[2][0]), p[0][0].max(p[1][0]).max(p[2][0]));
                let (y0, y1) = (p[0][1].min(p[1][1]).min(p[2][1]), p[0][1].max(p[1][1]).max(p[2][1]));
                [index_of(0, x0), index_of(1, y0), index_of(0, x1), index_of(1, y1)]
            })
            .collect();
        let mut offsets = vec![0u32; cells[0] * cells[1] + 1];
        for r in &ranges {
            for y in r[1]..=r[3] {
                for x in r[0]..=r[2] {
                    offsets[y * cells[0] + x + 1] += 1;
                }
            }
        }
        for c in 0..cells[0] * cells[1] {
            offsets[c + 1] += offsets[c];
        }
        let mut fill = offsets.clone();
        let mut items = vec![Listing { tri: 0, z: [0.0; 2] }; offsets[cells[0] * cells[1]] as usize];
        for (i, r) in ranges.iter().enumerate() {
            let p = &tris[i];
            let z = [p[0][2].min(p[1][2]).min(p[2][2]), p[0][2].max(p[1][2]).max(p[2][2])];
            for y in r[1]..=r[3] {
                for x in r[0]..=r[2] {
                    let c = y * cells[0] + x;
                    items[fill[c] as usize] = Listing { tri: i as u32, z };
                    fill[c] += 1;
                }
            }
        }
        MeshIndex { tris, normals, origin: lo, cell, cells, offsets, items }
    }

    /// The triangles listed in cell (x, y).
    #[inline]
    pub fn cell_items(&self, x: usize, y: usize) -> &[Listing] {
        let c = y * self.cells[0] + x;
        &self.items[self.offsets[c] as usize..self.offsets[c + 1] as usize]
    }
}
