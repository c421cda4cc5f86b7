//! Vehicle and pedestrian meshes from the eclipse-sumo wheel (`sumo/data/3D/*.obj`), each
//! normalised once into the unit box so one shared `TriMesh` serves every object of any size.

use super::mesh_index::MeshIndex;
use parry3d::math::Vector;
use parry3d::shape::TriMesh;
use std::path::Path;

/// A model in unit-box coordinates: x forward, y left, z up, each in [-0.5, 0.5]. An object
/// of size (l, w, h) maps it by scaling, so ray parameters are the same in both spaces.
#[derive(Clone)]
pub struct MeshModel {
    pub name: String,
    pub mesh: TriMesh,
    pub triangles: usize,
    /// The same triangles by the vertical planes that can cut them, for the column caster.
    pub index: MeshIndex,
}

impl std::fmt::Debug for MeshModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "MeshModel({}, {} triangles)", self.name, self.triangles)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("cannot read mesh {file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}:{line}: {message}")]
    Parse { file: String, line: usize, message: String },
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
}

/// Parse a Wavefront OBJ (vertices and faces; polygons fanned into triangles) into the unit
/// box. SUMO's models are y-up with the front towards +z, so (x, y, z)_obj -> (z, x, y).
pub fn load_obj(path: &Path) -> Result<MeshModel, MeshError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|source| MeshError::Io { file: file.clone(), source })?;
    parse_obj(&text, &file)
}

pub fn parse_obj(text: &str, file: &str) -> Result<MeshModel, MeshError> {
    let mut verts: Vec<[f64; 3]> = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let perr = |line: usize, message: String| MeshError::Parse { file: file.into(), line, message };
    for (ln, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it
                    .take(3)
                    .map(|s| s.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|e| perr(ln + 1, format!("bad vertex: {e}")))?;
                if c.len() != 3 {
                    return Err(perr(ln + 1, "vertex needs 3 coordinates".into()));
                }
                verts.push([c[2], c[0], c[1]]);
            }
            Some("f") => {
                let mut idx = Vec::new();
                for tok in it {
                    let first = tok.split('/').next().unwrap_or("");
                    let i: i64 = first
                        .parse()
                        .map_err(|_| perr(ln + 1, format!("bad face index `{tok}`")))?;
                    let n = verts.len() as i64;
                    let k = if i < 0 { n + i } else { i - 1 };
                    if !(0..n).contains(&k) {
                        return Err(perr(ln + 1, format!("face index {i} out of range (1..={n})")));
                    }
                    idx.push(k as u32);
                }
                for w in 1..idx.len().saturating_sub(1) {
                    tris.push([idx[0], idx[w], idx[w + 1]]);
                }
            }
            _ => {}
        }
    }
    let name =
        Path::new(file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    from_triangles(name, &verts, tris, file)
}

/// A model from triangles over `verts` (any frame), normalised into the unit box; `file`
/// names the source in errors.
pub fn from_triangles(
    name: String,
    verts: &[[f64; 3]],
    tris: Vec<[u32; 3]>,
    file: &str,
) -> Result<MeshModel, MeshError> {
    if tris.is_empty() {
        return Err(MeshError::Invalid { file: file.into(), message: "no faces".into() });
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in verts {
        for a in 0..3 {
            lo[a] = lo[a].min(v[a]);
            hi[a] = hi[a].max(v[a]);
        }
    }
    if (0..3).any(|a| hi[a] - lo[a] <= 0.0) {
        return Err(MeshError::Invalid { file: file.into(), message: "flat bounding box".into() });
    }
    let unit: Vec<Vector> = verts
        .iter()
        .map(|v| {
            let c = |a: usize| ((v[a] - lo[a]) / (hi[a] - lo[a]) - 0.5) as f32;
            Vector::new(c(0), c(1), c(2))
        })
        .collect();
    let triangles = tris.len();
    let mesh = TriMesh::new(unit, tris)
        .map_err(|e| MeshError::Invalid { file: file.into(), message: format!("{e:?}") })?;
    let index = MeshIndex::new(&mesh);
    Ok(MeshModel { name, mesh, triangles, index })
}

/// The wheel's model for a SUMO vClass, or None where no model fits (a box is used).
pub fn model_for_vclass(vclass: &str) -> Option<&'static str> {
    match vclass {
        "passenger" | "private" | "taxi" | "evehicle" | "emergency" | "authority" | "army"
        | "vip" | "custom1" | "custom2" => Some("car-normal-citrus"),
        "delivery" => Some("car-microcargo-citrus"),
        "bus" | "coach" => Some("car-minibus-citrus"),
        "tram" => Some("tram"),
        "pedestrian" => Some("humanResting"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::query::{Ray, RayCast};

    #[test]
    fn quad_obj_fills_the_unit_box() {
        // A unit square quad in the obj's x-z plane at y = 0, and one at y = 2 (two faces).
        let obj = "v 0 0 0\nv 1 0 0\nv 1 0 3\nv 0 0 3\nv 0 2 0\nv 1 2 0\nv 1 2 3\nv 0 2 3\nf 1 2 3 4\nf 5/1 6/1 7/1 8/1\n";
        let m = parse_obj(obj, "quad.obj").unwrap();
        assert_eq!(m.triangles, 4);
        // Downward ray through the middle hits the top face (obj y = 2 -> unit z = +0.5) first.
        let ray = Ray::new(Vector::new(0.0, 0.0, 2.0), Vector::new(0.0, 0.0, -1.0));
        let toi = m.mesh.cast_local_ray(&ray, 10.0, false).unwrap();
        assert!((toi - 1.5).abs() < 1e-6, "{toi}");
    }

    #[test]
    fn bad_index_names_file_and_line() {
        let e = parse_obj("v 0 0 0\nf 1 2 3\n", "x.obj").unwrap_err().to_string();
        assert!(e.starts_with("x.obj:2:"), "{e}");
    }
}
