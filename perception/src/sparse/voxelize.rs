//! Points -> voxels (0.4 m by default) and the point-MLP input features of each point:
//! `[xyz normalised to [0,1] by the range, intensity, xyz - mean of its voxel]` (7 values).

use super::cache::MapCache;
use super::coords::{CoordKey, CoordSet};
use super::scatter_mean::Assignment;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Number of point-MLP input features per point.
pub const POINT_FEATURES: usize = 7;

/// The voxel grid: a box in the sensor frame cut into cells of `voxel_size`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VoxelGrid {
    /// `[x_min, y_min, z_min, x_max, y_max, z_max]` in metres.
    pub range: [f32; 6],
    /// Cell size `[x, y, z]` in metres.
    pub voxel_size: [f32; 3],
}

impl VoxelGrid {
    /// Cells per axis, rounded up.
    pub fn dims(&self) -> [i32; 3] {
        std::array::from_fn(|a| {
            ((self.range[a + 3] - self.range[a]) / self.voxel_size[a]).ceil() as i32
        })
    }

    /// BEV centre (metres) of the stride-`stride` cell `(x, y)`.
    pub fn bev_centre(&self, x: i32, y: i32, stride: u32) -> [f64; 2] {
        let s = stride as f64;
        [
            self.range[0] as f64 + (x as f64 + 0.5) * s * self.voxel_size[0] as f64,
            self.range[1] as f64 + (y as f64 + 0.5) * s * self.voxel_size[1] as f64,
        ]
    }

    /// Cell of `p`, if inside the range.
    pub fn cell(&self, p: [f32; 3]) -> Option<[i32; 3]> {
        self.cell_within(p, self.dims())
    }

    /// `cell` with the grid's `dims()` computed once by the caller.
    #[inline]
    fn cell_within(&self, p: [f32; 3], dims: [i32; 3]) -> Option<[i32; 3]> {
        let mut c = [0; 3];
        for a in 0..3 {
            let v = (p[a] - self.range[a]) / self.voxel_size[a];
            // For v >= 0 truncation is the floor (no libm call); v < 0 and NaN lie outside.
            if !(v >= 0.0 && (v as i32) < dims[a]) {
                return None;
            }
            c[a] = v as i32;
        }
        Some(c)
    }
}

/// A voxelised batch: the stride-1 voxel set (root of `cache`), which voxel each kept point fell
/// in, and the point features `[P, 7]` row-major.
#[derive(Debug, Clone)]
pub struct Voxelized {
    pub cache: Arc<MapCache>,
    pub assignment: Arc<Assignment>,
    pub point_features: Vec<f32>,
}

impl Voxelized {
    pub fn num_points(&self) -> usize {
        self.assignment.point_voxel.len()
    }

    pub fn num_voxels(&self) -> usize {
        self.assignment.counts.len()
    }

    /// The key of the stride-1 voxel set.
    pub fn key(&self) -> CoordKey {
        CoordKey::voxel(1)
    }
}

/// Voxelises `clouds` (one per batch entry, points `[x, y, z, intensity]`), dropping points
/// outside the range. Voxels are numbered in order of their first point.
pub fn voxelize(grid: &VoxelGrid, clouds: &[&[[f32; 4]]]) -> Voxelized {
    let total: usize = clouds.iter().map(|c| c.len()).sum();
    let mut cells = Vec::with_capacity(total);
    let mut kept = Vec::with_capacity(total);
    let dims = grid.dims();
    for (b, cloud) in clouds.iter().enumerate() {
        for p in cloud.iter() {
            if let Some(c) = grid.cell_within([p[0], p[1], p[2]], dims) {
                cells.push([b as i32, c[0], c[1], c[2]]);
                kept.push(*p);
            }
        }
    }
    let (set, point_voxel) = CoordSet::with_rows(&cells);
    let assignment = Assignment::new(point_voxel, set.len());
    let mut sums = vec![[0f64; 3]; set.len()];
    for (p, &v) in kept.iter().zip(&assignment.point_voxel) {
        for (s, &c) in sums[v as usize].iter_mut().zip(&p[..3]) {
            *s += f64::from(c);
        }
    }
    let mut point_features = Vec::with_capacity(kept.len() * POINT_FEATURES);
    for (p, &v) in kept.iter().zip(&assignment.point_voxel) {
        let n = f64::from(assignment.counts[v as usize]);
        let mean = sums[v as usize].map(|s| s / n);
        point_features
            .extend((0..3).map(|a| (p[a] - grid.range[a]) / (grid.range[a + 3] - grid.range[a])));
        point_features.push(p[3]);
        point_features.extend((0..3).map(|a| (f64::from(p[a]) - mean[a]) as f32));
    }
    Voxelized {
        cache: MapCache::new(CoordKey::voxel(1), set),
        assignment: Arc::new(assignment),
        point_features,
    }
}
