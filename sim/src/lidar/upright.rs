//! A vertical column plane (an upright sensor): the column's ground trace is one horizontal
//! ray, so the targets it can meet are one azimuth bin's, nearest first, until no beam can
//! still find a nearer surface. Each target is posed at the column's instant and clipped in 2-D
//! against the trace; in the plane (horizontal distance s, height z) a box is a rectangle and
//! beam i the line z = s tan(e_i), so the beams that enter it through its near side, its roof
//! or its floor are three runs of rings found by their tan, each hit in closed form. Only
//! beams that enter a meshed object's box are cast against its mesh.

use super::column::{Best, Column, Rings};
use super::mesh_cast::{column_mesh, triangle_incidence, Beam, Scratch, NO_TRIANGLE};
use super::scene::{to_local_sc, RevolutionScene, Target};
use crate::world::Shape;

/// Per-task buffers for the mesh tests.
#[derive(Default)]
pub struct MeshScratch {
    beams: Vec<Beam>,
    mesh: Scratch,
}

impl MeshScratch {
    /// The mesh tests of `isa` (one, four or eight listings at a time) where this process may
    /// use them.
    pub fn new(isa: crate::isa::Isa) -> MeshScratch {
        MeshScratch { beams: Vec::new(), mesh: Scratch::new(isa) }
    }
}

/// `h` = the column's horizontal direction (unit).
#[inline(always)]
pub fn cast(
    scene: &RevolutionScene,
    rings: &Rings,
    c: &Column,
    h: [f64; 2],
    best: &mut Best,
    mesh: &mut MeshScratch,
) {
    let mut horizon = best.reach(rings);
    for cand in scene.bins.along(h) {
        if cand.near > horizon {
            horizon = best.reach(rings);
            if cand.near > horizon {
                return;
            }
        }
        target(scene, &scene.targets[cand.target as usize], cand.target, rings, c, h, best, mesh);
    }
}

/// The ring runs `[lo, hi)` that enter a box through a face, with the range along ring i.
struct Face {
    lo: usize,
    hi: usize,
    kind: FaceKind,
}

#[derive(Clone, Copy)]
enum FaceKind {
    /// The vertical side at horizontal distance s0, crossed with |cos| `cos_h` of the beam's
    /// horizontal direction against its normal.
    Side { s0: f64, cos_h: f64 },
    /// The roof or floor, at height z from the optical centre.
    Cap { z: f64 },
}

impl FaceKind {
    #[inline]
    fn range_cos(self, rings: &Rings, i: usize) -> (f64, f64) {
        match self {
            FaceKind::Side { s0, cos_h } => (s0 * rings.inv_cos[i], rings.cos[i] * cos_h),
            FaceKind::Cap { z } => (z * rings.inv_sin[i], rings.sin[i].abs()),
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn target(
    scene: &RevolutionScene,
    target: &Target,
    index: u32,
    rings: &Rings,
    c: &Column,
    h: [f64; 2],
    best: &mut Best,
    mesh: &mut MeshScratch,
) {
    let Some(p) = scene.pose(target, c.t_pose) else { return };
    let b = &p.b;
    // The ground trace in the box's frame, clipped against its footprint: s in [s0, s1].
    let ol = to_local_sc(b, p.sin, p.cos, c.o, true);
    let hl = to_local_sc(b, p.sin, p.cos, [h[0], h[1], 0.0], false);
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
    // Heights of the box's floor and roof above the optical centre.
    let (zl, zh) = (-b.h / 2.0 - ol[2], b.h / 2.0 - ol[2]);
    let n = rings.len();
    // In ascending tan: floor [zl/s1, zl/s0), side [zl/s0, zh/s0], roof (zh/s0, zh/s1].
    let mut faces = [const { None }; 3];
    if s0 > 0.0 {
        if zl > 0.0 {
            faces[0] = Some(Face {
                lo: rings.lower(zl / s1),
                hi: rings.lower(zl / s0),
                kind: FaceKind::Cap { z: zl },
            });
        }
        faces[1] = Some(Face {
            lo: rings.lower(zl / s0),
            hi: rings.upper(zh / s0),
            kind: FaceKind::Side { s0, cos_h: hl[axis].abs() },
        });
        if zh < 0.0 {
            faces[2] = Some(Face {
                lo: rings.upper(zh / s0),
                hi: rings.upper(zh / s1),
                kind: FaceKind::Cap { z: zh },
            });
        }
    } else if zl > 0.0 {
        faces[0] = Some(Face { lo: rings.lower(zl / s1), hi: n, kind: FaceKind::Cap { z: zl } });
    } else if zh < 0.0 {
        faces[2] = Some(Face { lo: 0, hi: rings.upper(zh / s1), kind: FaceKind::Cap { z: zh } });
    } else {
        // The optical centre is inside the box: nothing of it is seen (as a solid ray cast
        // from inside reports contact at range 0).
        return;
    }
    let Shape::Mesh(m) = &target.shape else {
        for f in faces.iter().flatten() {
            for i in f.lo..f.hi {
                let (range, cos) = f.kind.range_cos(rings, i);
                if range < best.range[i] {
                    best.set(i, range, index, cos);
                }
            }
        }
        return;
    };
    let beams = &mut mesh.beams;
    beams.clear();
    for f in faces.iter().flatten() {
        for i in f.lo..f.hi {
            let (range, _) = f.kind.range_cos(rings, i);
            if range < best.range[i] {
                beams.push(Beam {
                    ring: i,
                    tan: rings.tan[i],
                    cos: rings.cos[i],
                    sin: rings.sin[i],
                    best: best.range[i],
                    triangle: NO_TRIANGLE,
                });
            }
        }
    }
    column_mesh(&m.index, b, ol, hl, s0, s1, beams, &mut mesh.mesh);
    for e in beams.iter().filter(|e| e.triangle != NO_TRIANGLE) {
        let cos =
            triangle_incidence(&m.index, e.triangle, b, [e.cos * hl[0], e.cos * hl[1], e.sin]);
        best.set(e.ring, e.best, index, cos);
    }
}
