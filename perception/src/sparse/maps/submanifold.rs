//! Submanifold conv map: outputs only where inputs are, so the active set never grows.

use super::{cube_offsets, KernelMap};
use crate::sparse::coords::CoordSet;
use rayon::prelude::*;

/// `y[o] = sum_d x[o + d] W[d]` over the occupied neighbours `o + d` of each cell.
pub fn submanifold(set: &CoordSet, dim: usize, kernel: u8) -> KernelMap {
    let r = i32::from(kernel / 2);
    let offsets = cube_offsets(dim, -r, r);
    let per_offset = offsets
        .par_iter()
        .map(|d| {
            let mut ins = Vec::new();
            let mut outs = Vec::new();
            for (o, c) in set.coords().iter().enumerate() {
                if let Some(i) = set.get(&[c[0], c[1] + d[0], c[2] + d[1], c[3] + d[2]]) {
                    ins.push(i);
                    outs.push(o as u32);
                }
            }
            (ins, outs)
        })
        .collect();
    KernelMap::from_offsets(set.len(), set.len(), per_offset)
}
