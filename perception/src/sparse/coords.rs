//! A set of occupied integer cells, `[batch, x, y, z]` (z = 0 for BEV sets), with a hash index.

use rustc_hash::FxHashMap;

/// One occupied cell: `[batch, x, y, z]` in units of the set's own cells (stride `s` cells are
/// `s` voxels wide), so going down one stride is a floor division by 2.
pub type Coord = [i32; 4];

/// Which coordinate set of a frame's hierarchy this is; the key of the map cache.
#[derive(Clone, Copy, Debug, Hash, PartialEq, Eq, PartialOrd, Ord)]
pub struct CoordKey {
    /// Cell size in voxels (1, 2, 4, 8, ...).
    pub stride: u32,
    pub space: Space,
}

/// The spatial layout of a coordinate set.
#[derive(Clone, Copy, Debug, Hash, PartialEq, Eq, PartialOrd, Ord)]
pub enum Space {
    /// 3-D voxels `(b, x, y, z)`.
    Voxel3d,
    /// 2-D bird's-eye-view cells `(b, x, y, 0)`, grown `dilations` times by dilating convs.
    Bev { dilations: u8 },
}

impl CoordKey {
    pub fn voxel(stride: u32) -> Self {
        Self { stride, space: Space::Voxel3d }
    }

    pub fn bev(stride: u32) -> Self {
        Self { stride, space: Space::Bev { dilations: 0 } }
    }

    /// Number of spatial dimensions (3 for voxels, 2 for BEV).
    pub fn dim(&self) -> usize {
        match self.space {
            Space::Voxel3d => 3,
            Space::Bev { .. } => 2,
        }
    }
}

/// Unique cells in a fixed order (row `i` of a feature matrix belongs to `coords[i]`).
#[derive(Debug, Clone)]
pub struct CoordSet {
    coords: Vec<Coord>,
    index: FxHashMap<Coord, u32>,
}

impl CoordSet {
    /// Keeps the first occurrence of each cell, in input order (deterministic).
    pub fn from_coords(cells: impl IntoIterator<Item = Coord>) -> Self {
        let cells = cells.into_iter();
        let mut coords = Vec::with_capacity(cells.size_hint().0);
        let mut index = FxHashMap::default();
        index.reserve(cells.size_hint().0);
        for c in cells {
            index.entry(c).or_insert_with(|| {
                coords.push(c);
                (coords.len() - 1) as u32
            });
        }
        Self { coords, index }
    }

    pub fn len(&self) -> usize {
        self.coords.len()
    }

    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }

    pub fn coords(&self) -> &[Coord] {
        &self.coords
    }

    /// Row of `c`, if occupied.
    pub fn get(&self, c: &Coord) -> Option<u32> {
        self.index.get(c).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_keep_first_row() {
        let s = CoordSet::from_coords([[0, 1, 2, 3], [0, 5, 5, 5], [0, 1, 2, 3], [1, 1, 2, 3]]);
        assert_eq!(s.len(), 3);
        assert_eq!(s.get(&[0, 1, 2, 3]), Some(0));
        assert_eq!(s.get(&[1, 1, 2, 3]), Some(2));
        assert_eq!(s.get(&[0, 0, 0, 0]), None);
    }
}
