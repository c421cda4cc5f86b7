//! A set of occupied integer cells, `[batch, x, y, z]` (z = 0 for BEV sets), with an index from
//! cell to row: a dense table over the cells' bounding box when that box is small next to the
//! number of cells (a frame's voxels, its BEV grids), a hash map otherwise.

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

/// A dense table covers the bounding box when it has at most this many cells per occupied cell
/// (plus a floor, so small sets are dense too) and at most `DENSE_MAX` cells: a frame's voxels
/// at 0.4 m over +-51.2 m (about 16 per occupied voxel) are, a sparse world-wide set is not.
const DENSE_PER_CELL: usize = 48;
const DENSE_FLOOR: usize = 1 << 16;
const DENSE_MAX: usize = 1 << 24;

/// Row of a cell: one lookup in a table over the bounding box, or a hash map.
#[derive(Debug, Clone)]
enum Index {
    Dense(Dense),
    Hash(FxHashMap<Coord, u32>),
}

/// `rows[((b * ny + y) * nx + x) * nz + z]` relative to `min`; `u32::MAX` where empty.
#[derive(Debug, Clone)]
struct Dense {
    min: Coord,
    extent: [u32; 4],
    rows: Vec<u32>,
}

impl Dense {
    /// A table over the bounding box of `cells`, when it is small enough (see `DENSE_PER_CELL`).
    fn over(cells: &[Coord]) -> Option<Self> {
        let first = cells.first()?;
        let (mut lo, mut hi) = (*first, *first);
        for c in cells {
            for a in 0..4 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
        }
        let extent: [u32; 4] = std::array::from_fn(|a| (hi[a] as i64 - lo[a] as i64 + 1) as u32);
        let volume = extent.iter().try_fold(1usize, |v, &e| v.checked_mul(e as usize))?;
        let limit = cells.len().saturating_mul(DENSE_PER_CELL).clamp(DENSE_FLOOR, DENSE_MAX);
        (volume <= limit).then(|| Dense { min: lo, extent, rows: vec![u32::MAX; volume] })
    }

    #[inline]
    fn slot(&self, c: &Coord) -> Option<usize> {
        let mut at = 0usize;
        // Order b, y, x, z: z innermost keeps a voxel column in one cache line.
        for a in [0, 2, 1, 3] {
            let d = c[a].wrapping_sub(self.min[a]) as u32;
            if d >= self.extent[a] {
                return None;
            }
            at = at * self.extent[a] as usize + d as usize;
        }
        Some(at)
    }
}

/// Unique cells in a fixed order (row `i` of a feature matrix belongs to `coords[i]`).
#[derive(Debug, Clone)]
pub struct CoordSet {
    coords: Vec<Coord>,
    index: Index,
}

impl CoordSet {
    /// Keeps the first occurrence of each cell, in input order (deterministic).
    pub fn from_coords(cells: impl IntoIterator<Item = Coord>) -> Self {
        let cells: Vec<Coord> = cells.into_iter().collect();
        Self::with_rows(&cells).0
    }

    /// The set of `cells` (first occurrences, in input order) and the row of every input cell.
    pub fn with_rows(cells: &[Coord]) -> (Self, Vec<u32>) {
        let mut coords = Vec::new();
        let mut rows = Vec::with_capacity(cells.len());
        let index = match Dense::over(cells) {
            Some(mut d) => {
                for c in cells {
                    let at = d.slot(c).expect("inside its own bounding box");
                    let slot = &mut d.rows[at];
                    if *slot == u32::MAX {
                        *slot = coords.len() as u32;
                        coords.push(*c);
                    }
                    rows.push(*slot);
                }
                Index::Dense(d)
            }
            None => {
                let mut index = FxHashMap::default();
                index.reserve(cells.len());
                for c in cells {
                    let r = *index.entry(*c).or_insert_with(|| {
                        coords.push(*c);
                        (coords.len() - 1) as u32
                    });
                    rows.push(r);
                }
                Index::Hash(index)
            }
        };
        (Self { coords, index }, rows)
    }

    /// A builder over the whole box `[0, extent)` with a dense table (`None` when the box has
    /// more than `DENSE_MAX` cells): cells are inserted one at a time, each getting the row of
    /// its first occurrence, without a pass to find the bounding box first.
    pub fn grid_builder(extent: [u32; 4]) -> Option<GridBuilder> {
        let volume = extent.iter().try_fold(1usize, |v, &e| v.checked_mul(e as usize))?;
        (volume <= DENSE_MAX).then(|| GridBuilder {
            dense: Dense { min: [0; 4], extent, rows: vec![u32::MAX; volume] },
            coords: Vec::new(),
        })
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
    #[inline]
    pub fn get(&self, c: &Coord) -> Option<u32> {
        match &self.index {
            Index::Dense(d) => d.slot(c).map(|s| d.rows[s]).filter(|&r| r != u32::MAX),
            Index::Hash(h) => h.get(c).copied(),
        }
    }

    /// Whether the index is a dense table (for tests and benches).
    pub fn is_dense(&self) -> bool {
        matches!(self.index, Index::Dense(_))
    }
}

/// `CoordSet::grid_builder`'s state.
#[derive(Debug)]
pub struct GridBuilder {
    dense: Dense,
    coords: Vec<Coord>,
}

impl GridBuilder {
    /// The row of `c` (a new one when `c` is new); `None` when `c` lies outside the box.
    #[inline]
    pub fn insert(&mut self, c: Coord) -> Option<u32> {
        let at = self.dense.slot(&c)?;
        let slot = &mut self.dense.rows[at];
        if *slot == u32::MAX {
            *slot = self.coords.len() as u32;
            self.coords.push(c);
        }
        Some(*slot)
    }

    pub fn len(&self) -> usize {
        self.coords.len()
    }

    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }

    pub fn finish(self) -> CoordSet {
        CoordSet { coords: self.coords, index: Index::Dense(self.dense) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_keep_first_row() {
        let s = CoordSet::from_coords([[0, 1, 2, 3], [0, 5, 5, 5], [0, 1, 2, 3], [1, 1, 2, 3]]);
        assert!(s.is_dense());
        assert_eq!(s.len(), 3);
        assert_eq!(s.get(&[0, 1, 2, 3]), Some(0));
        assert_eq!(s.get(&[1, 1, 2, 3]), Some(2));
        assert_eq!(s.get(&[0, 0, 0, 0]), None);
    }

    /// A cell drawn uniformly from `ranges` (batch, x, y, z).
    fn random_cell(rng: &mut rand_chacha::ChaCha8Rng, ranges: [std::ops::Range<i32>; 4]) -> Coord {
        use rand::Rng;
        ranges.map(|r| rng.random_range(r))
    }

    /// A grid builder gives the rows and lookups `with_rows` gives.
    #[test]
    fn grid_builder_matches_with_rows() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let cells: Vec<Coord> = (0..4000)
            .map(|_| {
                let b = rng.random_range(0..2);
                [b, rng.random_range(0..30), rng.random_range(0..20), rng.random_range(0..4)]
            })
            .collect();
        let (set, rows) = CoordSet::with_rows(&cells);
        let mut g = CoordSet::grid_builder([2, 30, 20, 4]).unwrap();
        let grid_rows: Vec<u32> = cells.iter().map(|&c| g.insert(c).unwrap()).collect();
        assert_eq!(g.insert([0, 30, 0, 0]), None, "outside the box");
        assert_eq!(g.insert([0, -1, 0, 0]), None, "outside the box");
        let built = g.finish();
        assert_eq!(grid_rows, rows);
        assert_eq!(built.coords(), set.coords());
        for _ in 0..5000 {
            let c = random_cell(&mut rng, [-1..3, -3..33, -3..23, -1..5]);
            assert_eq!(built.get(&c), set.get(&c), "{c:?}");
        }
        assert!(CoordSet::grid_builder([1, 1 << 12, 1 << 12, 2]).is_none(), "too large a box");
    }

    /// The dense table and the hash map give the same rows for every cell, inside and outside
    /// the bounding box (negative cells and the i32 extremes included).
    #[test]
    fn dense_and_hash_indexes_agree() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let cells: Vec<Coord> =
            (0..5000).map(|_| random_cell(&mut rng, [0..2, -40..40, -30..50, -2..8])).collect();
        let (dense, rows) = CoordSet::with_rows(&cells);
        assert!(dense.is_dense(), "a compact set gets a table");
        // Far-apart cells make the bounding box too large for a table.
        let mut spread = cells.clone();
        spread.push([0, 1 << 29, -(1 << 29), 0]);
        let (hash, hash_rows) = CoordSet::with_rows(&spread);
        assert!(!hash.is_dense());
        assert_eq!(&hash_rows[..cells.len()], &rows[..]);
        assert_eq!(&hash.coords()[..dense.len()], dense.coords());
        for (c, &r) in cells.iter().zip(&rows) {
            assert_eq!(dense.coords()[r as usize], *c);
        }
        for _ in 0..20000 {
            let c = random_cell(&mut rng, [-1..3, -45..45, -35..55, -4..10]);
            let expect = hash.get(&c);
            assert_eq!(dense.get(&c), expect, "{c:?}");
        }
        for c in [[0, i32::MIN, 0, 0], [0, i32::MAX, i32::MAX, i32::MAX], [i32::MIN; 4]] {
            assert_eq!(dense.get(&c), None);
            assert_eq!(hash.get(&c), None);
        }
    }
}
