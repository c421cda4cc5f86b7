//! Coordinate-dilating 2-D map: every output cell within `kernel/2` of an input cell is active.

use super::{cube_offsets, KernelMap};
use crate::sparse::coords::CoordSet;
use rayon::prelude::*;

/// Grown set (the input cells first, in their order, then new cells in discovery order) and the
/// map `y[o] = sum_d x[o + d] W[d]`.
pub fn dilate_2d(set: &CoordSet, kernel: u8) -> (CoordSet, KernelMap) {
    let r = i32::from(kernel / 2);
    let offsets = cube_offsets(2, -r, r);
    let grown = CoordSet::from_coords(
        set.coords().iter().copied().chain(
            set.coords()
                .iter()
                .flat_map(|c| offsets.iter().map(move |d| [c[0], c[1] + d[0], c[2] + d[1], c[3]])),
        ),
    );
    let per_offset = offsets
        .par_iter()
        .map(|d| {
            let mut ins = Vec::new();
            let mut outs = Vec::new();
            for (o, c) in grown.coords().iter().enumerate() {
                if let Some(i) = set.get(&[c[0], c[1] + d[0], c[2] + d[1], c[3]]) {
                    ins.push(i);
                    outs.push(o as u32);
                }
            }
            (ins, outs)
        })
        .collect();
    let map = KernelMap::from_offsets(set.len(), grown.len(), per_offset);
    (grown, map)
}
