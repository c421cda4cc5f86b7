//! Strided (stride 2) down-sampling map and its coarse coordinate set.

use super::{cube_offsets, KernelMap};
use crate::sparse::coords::CoordSet;
use rayon::prelude::*;

/// Coarse set `{floor(c / 2)}` (z halved too when `dim` is 3) and the map
/// `y[o] = sum_d x[2 o + d] W[d]`, `d` in `{0,1}^dim` (kernel 2) or `{-1,0,1}^dim` (kernel 3).
pub fn downsample(fine: &CoordSet, dim: usize, kernel: u8) -> (CoordSet, KernelMap) {
    let half = |c: &[i32; 4]| {
        let z = if dim == 3 { c[3].div_euclid(2) } else { c[3] };
        [c[0], c[1].div_euclid(2), c[2].div_euclid(2), z]
    };
    let coarse = CoordSet::from_coords(fine.coords().iter().map(half));
    let offsets = match kernel {
        2 => cube_offsets(dim, 0, 1),
        3 => cube_offsets(dim, -1, 1),
        k => panic!("down-sampling kernel must be 2 or 3, got {k}"),
    };
    let per_offset = offsets
        .par_iter()
        .map(|d| {
            let mut ins = Vec::new();
            let mut outs = Vec::new();
            for (o, c) in coarse.coords().iter().enumerate() {
                let z = if dim == 3 { 2 * c[3] + d[2] } else { c[3] };
                if let Some(i) = fine.get(&[c[0], 2 * c[1] + d[0], 2 * c[2] + d[1], z]) {
                    ins.push(i);
                    outs.push(o as u32);
                }
            }
            (ins, outs)
        })
        .collect();
    let map = KernelMap::from_offsets(fine.len(), coarse.len(), per_offset);
    (coarse, map)
}
