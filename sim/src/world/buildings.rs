//! Buildings: blocks placed clear of the roads around each junction (seeded), or the
//! `building` polygons of a SUMO polygon file.

use super::mesh::{MeshError, MeshModel};
use super::net::{parse_shape, RoadMap};
use crate::geometry::Box3;
use rand::Rng;
use std::f64::consts::FRAC_PI_4;
use std::path::Path;

/// Metres kept free between a block and a lane's edge (sidewalk-free nets still get a verge).
const ROAD_CLEARANCE: f64 = 2.5;

/// Blocks in the four diagonal quadrants of every junction, each the largest of a few seeded
/// candidates that keeps `ROAD_CLEARANCE` from every lane, `keep_clear` point and other block.
pub fn generate(roads: &RoadMap, keep_clear: &[[f64; 2]], rng: &mut impl Rng) -> Vec<Box3> {
    let mut out: Vec<Box3> = Vec::new();
    for j in &roads.junctions {
        for q in 0..4 {
            let dir = FRAC_PI_4 + q as f64 * std::f64::consts::FRAC_PI_2;
            for _ in 0..6 {
                let dist = rng.random_range(14.0..30.0);
                let (l, w) = (rng.random_range(8.0..20.0), rng.random_range(8.0..20.0));
                let h = rng.random_range(6.0..25.0);
                let c = [j[0] + dist * dir.cos(), j[1] + dist * dir.sin()];
                let b = Box3 { x: c[0], y: c[1], z: h / 2.0, l, w, h, yaw: 0.0 };
                if clear(&b, roads, keep_clear, &out) {
                    out.push(b);
                    break;
                }
            }
        }
    }
    out
}

fn clear(b: &Box3, roads: &RoadMap, keep_clear: &[[f64; 2]], others: &[Box3]) -> bool {
    let poly = b.bev_corners();
    let lanes_ok = roads.lanes.iter().all(|lane| {
        lane.shape.windows(2).all(|s| {
            segment_polygon_distance(s[0], s[1], &poly) > lane.width / 2.0 + ROAD_CLEARANCE
        })
    });
    let points_ok = keep_clear.iter().all(|p| segment_polygon_distance(*p, *p, &poly) > 3.0);
    let others_ok = others.iter().all(|o| {
        let q = o.bev_corners();
        (0..4).all(|i| segment_polygon_distance(q[i], q[(i + 1) % 4], &poly) > 1.0)
    });
    lanes_ok && points_ok && others_ok
}

fn inside_convex(p: [f64; 2], poly: &[[f64; 2]; 4]) -> bool {
    (0..4).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % 4]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
    })
}

fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let s = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - s * dx).powi(2) + (p[1] - a[1] - s * dy).powi(2)).sqrt()
}

fn segments_cross(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let o = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    };
    o(a, b, c) * o(a, b, d) < 0.0 && o(c, d, a) * o(c, d, b) < 0.0
}

/// Distance from segment ab to a convex CCW quadrilateral (0 when they overlap).
fn segment_polygon_distance(a: [f64; 2], b: [f64; 2], poly: &[[f64; 2]; 4]) -> f64 {
    if inside_convex(a, poly) || inside_convex(b, poly) {
        return 0.0;
    }
    let mut d = f64::INFINITY;
    for i in 0..4 {
        let (c, e) = (poly[i], poly[(i + 1) % 4]);
        if segments_cross(a, b, c, e) {
            return 0.0;
        }
        d = d
            .min(point_segment_distance(a, c, e))
            .min(point_segment_distance(b, c, e))
            .min(point_segment_distance(c, a, b))
            .min(point_segment_distance(e, a, b));
    }
    d
}

#[derive(Debug, thiserror::Error)]
pub enum PolyError {
    #[error("cannot read {file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
}

/// A building of a polygon file: its outline (counter-clockwise, no repeated closing point)
/// extruded from the ground to `height`.
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    pub id: String,
    pub outline: Vec<[f64; 2]>,
    pub height: f64,
}

impl Footprint {
    /// The outline's minimum-area enclosing rectangle, extruded: the block the caster clips
    /// against first (and the building itself where the outline is that rectangle).
    pub fn block(&self) -> Box3 {
        min_area_rect(&self.outline, self.height)
    }

    /// Whether the outline is its enclosing rectangle (within 1 mm of area): a box will do.
    pub fn is_rectangle(&self) -> bool {
        let b = self.block();
        (polygon_area(&self.outline) - b.l * b.w).abs() <= 1e-3 * (1.0 + b.l + b.w)
    }

    /// The extruded outline as a mesh in the unit box of `block()` (walls, floor and roof,
    /// the caps triangulated by ear clipping), `file` naming the source in errors.
    pub fn prism(&self, file: &str) -> Result<MeshModel, MeshError> {
        let b = self.block();
        let (s, c) = b.yaw.sin_cos();
        // The outline in the block's frame (ground at z = 0).
        let local: Vec<[f64; 2]> = self
            .outline
            .iter()
            .map(|p| [c * (p[0] - b.x) + s * (p[1] - b.y), -s * (p[0] - b.x) + c * (p[1] - b.y)])
            .collect();
        let n = local.len() as u32;
        let flat: Vec<f64> = local.iter().flat_map(|p| [p[0], p[1]]).collect();
        let cap = earcutr::earcut(&flat, &[], 2).map_err(|e| MeshError::Invalid {
            file: file.into(),
            message: format!("building `{}`: outline cannot be triangulated: {e:?}", self.id),
        })?;
        if cap.len() < 3 {
            return Err(MeshError::Invalid {
                file: file.into(),
                message: format!("building `{}`: outline encloses no area", self.id),
            });
        }
        let mut verts: Vec<[f64; 3]> = local.iter().map(|p| [p[0], p[1], 0.0]).collect();
        verts.extend(local.iter().map(|p| [p[0], p[1], self.height]));
        let mut tris: Vec<[u32; 3]> = Vec::new();
        for t in cap.chunks(3) {
            let [a, b, c] = [t[0] as u32, t[1] as u32, t[2] as u32];
            tris.push([a, c, b]);
            tris.push([a + n, b + n, c + n]);
        }
        for i in 0..n {
            let j = (i + 1) % n;
            tris.push([i, j, j + n]);
            tris.push([i, j + n, i + n]);
        }
        super::mesh::from_triangles(format!("building {}", self.id), &verts, tris, file)
    }
}

/// Signed area (positive counter-clockwise).
fn signed_area(p: &[[f64; 2]]) -> f64 {
    (0..p.len())
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % p.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

fn polygon_area(p: &[[f64; 2]]) -> f64 {
    signed_area(p).abs()
}

/// Every `<poly>` whose type contains "building", its outline extruded to its `height` param
/// (10 m when absent).
pub fn from_poly_file(path: &Path) -> Result<Vec<Footprint>, PolyError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|source| PolyError::Io { file: file.clone(), source })?;
    let doc = roxmltree::Document::parse(&text)
        .map_err(|e| PolyError::Parse { file: file.clone(), message: e.to_string() })?;
    let mut out = Vec::new();
    for p in doc.descendants().filter(|n| n.has_tag_name("poly")) {
        if !p.attribute("type").unwrap_or("").contains("building") {
            continue;
        }
        let id = p.attribute("id").unwrap_or("?");
        let bad = |message: String| PolyError::Parse {
            file: file.clone(),
            message: format!("poly `{id}`: {message}"),
        };
        let mut outline = p
            .attribute("shape")
            .and_then(parse_shape)
            .ok_or_else(|| bad("`shape` must hold points `x,y`".into()))?;
        // SUMO closes shapes by repeating the first point; drop repeats of any kind.
        outline.dedup();
        if outline.len() > 1 && outline.first() == outline.last() {
            outline.pop();
        }
        if outline.len() < 3 || !(polygon_area(&outline) > 1e-6) {
            return Err(bad("`shape` must enclose an area (at least 3 distinct points)".into()));
        }
        if signed_area(&outline) < 0.0 {
            outline.reverse();
        }
        let height = match p
            .children()
            .find(|c| c.has_tag_name("param") && c.attribute("key") == Some("height"))
        {
            None => 10.0,
            Some(c) => match c.attribute("value").and_then(|v| v.parse::<f64>().ok()) {
                Some(h) if h.is_finite() && h > 0.0 => h,
                _ => {
                    return Err(bad(format!(
                        "param `height` must be metres > 0, got `{}`",
                        c.attribute("value").unwrap_or("")
                    )))
                }
            },
        };
        out.push(Footprint { id: id.to_string(), outline, height });
    }
    Ok(out)
}

fn min_area_rect(pts: &[[f64; 2]], h: f64) -> Box3 {
    let mut best: Option<(f64, Box3)> = None;
    for i in 0..pts.len() {
        let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
        let yaw = (b[1] - a[1]).atan2(b[0] - a[0]);
        let (s, c) = yaw.sin_cos();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in pts {
            let uv = [c * p[0] + s * p[1], -s * p[0] + c * p[1]];
            for k in 0..2 {
                lo[k] = lo[k].min(uv[k]);
                hi[k] = hi[k].max(uv[k]);
            }
        }
        let (l, w) = (hi[0] - lo[0], hi[1] - lo[1]);
        let (mu, mv) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
        let bx = Box3 { x: c * mu - s * mv, y: s * mu + c * mv, z: h / 2.0, l, w, h, yaw };
        if l * w > 0.0 && best.as_ref().is_none_or(|(area, _)| l * w < *area) {
            best = Some((l * w, bx));
        }
    }
    best.map(|b| b.1).unwrap_or(Box3 {
        x: pts[0][0],
        y: pts[0][1],
        z: h / 2.0,
        l: 0.1,
        w: 0.1,
        h,
        yaw: 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::net::Lane;
    use rand::SeedableRng;

    #[test]
    fn generated_blocks_keep_clear_of_a_cross() {
        let lane = |a: [f64; 2], b: [f64; 2]| Lane { shape: vec![a, b], width: 3.2 };
        let roads = RoadMap {
            lanes: vec![
                lane([-100.0, 1.6], [100.0, 1.6]),
                lane([-100.0, -1.6], [100.0, -1.6]),
                lane([1.6, -100.0], [1.6, 100.0]),
            ],
            junctions: vec![[0.0, 0.0]],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let b = generate(&roads, &[], &mut rng);
        assert!(b.len() >= 3, "{b:?}");
        // Road edges: |y| = 3.2 (two lanes along x), |x - 1.6| = 1.6 (one lane along y).
        for bx in &b {
            let k = bx.bev_corners();
            assert!(
                k.iter().all(|c| c[1] > 3.2 + ROAD_CLEARANCE)
                    || k.iter().all(|c| c[1] < -3.2 - ROAD_CLEARANCE),
                "{bx:?}"
            );
            assert!(
                k.iter().all(|c| c[0] - 1.6 > 1.6 + ROAD_CLEARANCE)
                    || k.iter().all(|c| 1.6 - c[0] > 1.6 + ROAD_CLEARANCE),
                "{bx:?}"
            );
        }
    }

    fn poly_file(body: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.poly.xml");
        std::fs::write(&path, format!("<additional>{body}</additional>")).unwrap();
        (dir, path)
    }

    #[test]
    fn outlines_are_closed_counter_clockwise_and_checked() {
        // Clockwise, closed by repeating the first point.
        let (_d, p) = poly_file(
            r#"<poly id="a" type="building" shape="0,0 0,4 4,4 4,0 0,0"><param key="height" value="7.5"/></poly>"#,
        );
        let f = from_poly_file(&p).unwrap();
        assert_eq!(f[0].outline, vec![[4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]]);
        assert!(signed_area(&f[0].outline) > 0.0 && f[0].height == 7.5 && f[0].is_rectangle());
        let bad = |body: &str| from_poly_file(&poly_file(body).1).unwrap_err().to_string();
        let e = bad(
            r#"<poly id="b" type="building" shape="0,0 4,0 4,4"><param key="height" value="-3"/></poly>"#,
        );
        assert!(
            e.contains("b.poly.xml")
                && e.contains("poly `b`")
                && e.contains("height")
                && e.contains("-3"),
            "{e}"
        );
        let e = bad(r#"<poly id="c" type="building" shape="0,0 4,0 8,0"/>"#);
        assert!(e.contains("poly `c`") && e.contains("enclose an area"), "{e}");
    }

    /// The prism of an L: its walls and caps are the outline's, in the block's unit box.
    #[test]
    fn prism_of_an_l_has_its_area_and_walls() {
        let f = Footprint {
            id: "l".into(),
            outline: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 1.0], [1.0, 1.0], [1.0, 3.0], [0.0, 3.0]],
            height: 5.0,
        };
        assert!(!f.is_rectangle());
        let m = f.prism("test").unwrap();
        let b = f.block();
        // Cap triangles (normal along z) sum to twice the L's area (floor and roof), in metres.
        let area: f64 = m
            .index
            .tris
            .iter()
            .zip(&m.index.normals)
            .filter(|(_, n)| n[0] == 0.0 && n[1] == 0.0)
            .map(|(_, n)| n[2].abs() / 2.0 * b.l * b.w)
            .sum();
        assert!((area - 2.0 * 6.0).abs() < 1e-5, "{area}");
        assert_eq!(m.triangles, 2 * 4 + 2 * 6);
    }

    #[test]
    fn min_area_rect_of_rotated_square() {
        let (s, c) = 0.3f64.sin_cos();
        let sq: Vec<[f64; 2]> = [[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]
            .iter()
            .map(|p| [c * p[0] - s * p[1] + 5.0, s * p[0] + c * p[1]])
            .collect();
        let b = min_area_rect(&sq, 4.0);
        assert!((b.l * b.w - 4.0).abs() < 1e-9 && (b.x - 5.0).abs() < 1e-9 && b.y.abs() < 1e-9);
    }
}
