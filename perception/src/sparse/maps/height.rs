//! Height compression map: a conv whose kernel spans the whole z column, summed into BEV cells.

use super::KernelMap;
use crate::sparse::coords::CoordSet;
use thiserror::Error;

#[derive(Debug, Error)]
#[error("voxel z level {z} outside the height-compression kernel's {levels} levels")]
pub struct HeightError {
    pub z: i32,
    pub levels: u8,
}

/// BEV set `{(b, x, y)}` and the map `y[b,x,y] = sum_z x[b,x,y,z] W[z]`, one offset per z level.
pub fn height_compress(
    voxels: &CoordSet,
    levels: u8,
) -> Result<(CoordSet, KernelMap), HeightError> {
    let bev = CoordSet::from_coords(voxels.coords().iter().map(|c| [c[0], c[1], c[2], 0]));
    let mut per_offset = vec![(Vec::new(), Vec::new()); usize::from(levels)];
    for (i, c) in voxels.coords().iter().enumerate() {
        let z = c[3];
        if z < 0 || z >= i32::from(levels) {
            return Err(HeightError { z, levels });
        }
        let o = bev.get(&[c[0], c[1], c[2], 0]).expect("every column is in the BEV set");
        let (ins, outs) = &mut per_offset[z as usize];
        ins.push(i as u32);
        outs.push(o);
    }
    let map = KernelMap::from_offsets(voxels.len(), bev.len(), per_offset);
    Ok((bev, map))
}
