//! Plain-loop sparse convolution straight from the definitions (no kernel maps, no hash index),
//! to check the maps and the fused op against.

use super::coords::Coord;
use super::maps::MapKind;
use std::collections::{BTreeMap, BTreeSet};

/// `(input cell, output cell, weight offset index)` of every product the conv sums.
pub struct Reference {
    pub outputs: BTreeSet<Coord>,
    pub triples: Vec<(Coord, Coord, usize)>,
}

fn offset_index(d: [i32; 3], lo: i32, n: i32, dim: usize) -> usize {
    let nz = if dim == 3 { n } else { 1 };
    let dz = if dim == 3 { d[2] - lo } else { 0 };
    (((d[0] - lo) * n + (d[1] - lo)) * nz + dz) as usize
}

fn offsets(dim: usize, lo: i32, hi: i32) -> Vec<[i32; 3]> {
    let mut v = Vec::new();
    for dx in lo..=hi {
        for dy in lo..=hi {
            let zr = if dim == 3 { lo..=hi } else { 0..=0 };
            for dz in zr {
                v.push([dx, dy, dz]);
            }
        }
    }
    v
}

/// The products of `kind` on the input cells `inputs`; for `Up`, `inputs` is the coarse set and
/// `fine` the target set.
pub fn reference(kind: MapKind, dim: usize, inputs: &[Coord], fine: Option<&[Coord]>) -> Reference {
    let input: BTreeSet<Coord> = inputs.iter().copied().collect();
    let shift = |c: Coord, d: [i32; 3]| {
        [c[0], c[1] + d[0], c[2] + d[1], c[3] + if dim == 3 { d[2] } else { 0 }]
    };
    let mut triples = Vec::new();
    let outputs: BTreeSet<Coord>;
    match kind {
        MapKind::Submanifold { kernel } | MapKind::Dilate { kernel } => {
            let r = i32::from(kernel / 2);
            let dim = if matches!(kind, MapKind::Dilate { .. }) { 2 } else { dim };
            outputs = if matches!(kind, MapKind::Dilate { .. }) {
                input
                    .iter()
                    .flat_map(|&c| {
                        offsets(2, -r, r)
                            .into_iter()
                            .map(move |d| [c[0], c[1] + d[0], c[2] + d[1], c[3]])
                    })
                    .collect()
            } else {
                input.clone()
            };
            for &o in &outputs {
                for d in offsets(dim, -r, r) {
                    let i = shift(o, d);
                    if input.contains(&i) {
                        triples.push((i, o, offset_index(d, -r, kernel as i32, dim)));
                    }
                }
            }
        }
        MapKind::Down { kernel } | MapKind::Up { kernel } => {
            let (lo, hi) = if kernel == 2 { (0, 1) } else { (-1, 1) };
            let (fine_set, coarse_set): (BTreeSet<Coord>, BTreeSet<Coord>) = match kind {
                MapKind::Down { .. } => {
                    (input.clone(), input.iter().map(|c| half(*c, dim)).collect())
                }
                _ => {
                    let f: BTreeSet<Coord> =
                        fine.expect("Up needs the fine set").iter().copied().collect();
                    let c = f.iter().map(|c| half(*c, dim)).collect();
                    (f, c)
                }
            };
            for &o in &coarse_set {
                for d in offsets(dim, lo, hi) {
                    let f = [
                        o[0],
                        2 * o[1] + d[0],
                        2 * o[2] + d[1],
                        if dim == 3 { 2 * o[3] + d[2] } else { o[3] },
                    ];
                    if fine_set.contains(&f) {
                        let k = offset_index(d, lo, hi - lo + 1, dim);
                        match kind {
                            MapKind::Down { .. } => triples.push((f, o, k)),
                            _ => triples.push((o, f, k)),
                        }
                    }
                }
            }
            outputs = if matches!(kind, MapKind::Down { .. }) { coarse_set } else { fine_set };
        }
        MapKind::HeightCompress { .. } => {
            outputs = input.iter().map(|c| [c[0], c[1], c[2], 0]).collect();
            for &i in &input {
                triples.push((i, [i[0], i[1], i[2], 0], i[3] as usize));
            }
        }
    }
    Reference { outputs, triples }
}

fn half(c: Coord, dim: usize) -> Coord {
    [c[0], c[1].div_euclid(2), c[2].div_euclid(2), if dim == 3 { c[3].div_euclid(2) } else { c[3] }]
}

impl Reference {
    /// `y[out] = sum x[in] W[k]` with features by cell; `w` is `[K][cin][cout]` flat.
    pub fn forward(
        &self,
        x: &BTreeMap<Coord, Vec<f64>>,
        w: &[f64],
        cin: usize,
        cout: usize,
    ) -> BTreeMap<Coord, Vec<f64>> {
        let mut y: BTreeMap<Coord, Vec<f64>> =
            self.outputs.iter().map(|&o| (o, vec![0.0; cout])).collect();
        for (i, o, k) in &self.triples {
            let yo = y.get_mut(o).unwrap();
            for a in 0..cin {
                for b in 0..cout {
                    yo[b] += x[i][a] * w[(k * cin + a) * cout + b];
                }
            }
        }
        y
    }

    /// Gradients of `sum(y * r)`: `(dx by cell, dW flat)`.
    pub fn backward(
        &self,
        x: &BTreeMap<Coord, Vec<f64>>,
        w: &[f64],
        r: &BTreeMap<Coord, Vec<f64>>,
        cin: usize,
        cout: usize,
    ) -> (BTreeMap<Coord, Vec<f64>>, Vec<f64>) {
        let mut dx: BTreeMap<Coord, Vec<f64>> = x.keys().map(|&c| (c, vec![0.0; cin])).collect();
        let mut dw = vec![0.0; w.len()];
        for (i, o, k) in &self.triples {
            for a in 0..cin {
                for b in 0..cout {
                    dx.get_mut(i).unwrap()[a] += r[o][b] * w[(k * cin + a) * cout + b];
                    dw[(k * cin + a) * cout + b] += x[i][a] * r[o][b];
                }
            }
        }
        (dx, dw)
    }
}
