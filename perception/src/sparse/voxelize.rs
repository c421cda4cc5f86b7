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
    let dims = grid.dims();
    let extent = [clouds.len() as u32, dims[0] as u32, dims[1] as u32, dims[2] as u32];
    let total: usize = clouds.iter().map(|c| c.len()).sum();
    let mut point_voxel = Vec::with_capacity(total);
    let (mut sums, mut counts): (Vec<[f64; 3]>, Vec<u32>) = (Vec::new(), Vec::new());
    let set = match CoordSet::grid_builder(extent) {
        // One pass: each kept point's voxel (new ones numbered as they come) and the voxel's
        // running sums, in input order.
        Some(mut builder) => {
            for (b, cloud) in clouds.iter().enumerate() {
                for p in cloud.iter() {
                    let Some(c) = grid.cell_within([p[0], p[1], p[2]], dims) else { continue };
                    let v = builder.insert([b as i32, c[0], c[1], c[2]]).expect("inside its grid");
                    if v as usize == sums.len() {
                        sums.push([0.0; 3]);
                        counts.push(0);
                    }
                    let s = &mut sums[v as usize];
                    for a in 0..3 {
                        s[a] += f64::from(p[a]);
                    }
                    counts[v as usize] += 1;
                    point_voxel.push(v);
                }
            }
            builder.finish()
        }
        // A grid too large for a table over all of it: hash or bounded table by the cells.
        None => {
            let mut cells = Vec::with_capacity(total);
            for (b, cloud) in clouds.iter().enumerate() {
                for p in cloud.iter() {
                    if let Some(c) = grid.cell_within([p[0], p[1], p[2]], dims) {
                        cells.push([b as i32, c[0], c[1], c[2]]);
                    }
                }
            }
            let (set, rows) = CoordSet::with_rows(&cells);
            point_voxel = rows;
            (sums, counts) = (vec![[0.0; 3]; set.len()], vec![0; set.len()]);
            let kept = clouds.iter().flat_map(|c| c.iter()).filter(|p| inside(grid, p, dims));
            for (p, &v) in kept.zip(&point_voxel) {
                for a in 0..3 {
                    sums[v as usize][a] += f64::from(p[a]);
                }
                counts[v as usize] += 1;
            }
            set
        }
    };
    let means: Vec<[f64; 3]> =
        sums.iter().zip(&counts).map(|(s, &n)| s.map(|s| s / f64::from(n))).collect();
    let scale: [f32; 3] = std::array::from_fn(|a| grid.range[a + 3] - grid.range[a]);
    let mut point_features = Vec::with_capacity(point_voxel.len() * POINT_FEATURES);
    let kept = clouds.iter().flat_map(|c| c.iter()).filter(|p| inside(grid, p, dims));
    for (p, &v) in kept.zip(&point_voxel) {
        let mean = &means[v as usize];
        point_features.extend_from_slice(&[
            (p[0] - grid.range[0]) / scale[0],
            (p[1] - grid.range[1]) / scale[1],
            (p[2] - grid.range[2]) / scale[2],
            p[3],
            (f64::from(p[0]) - mean[0]) as f32,
            (f64::from(p[1]) - mean[1]) as f32,
            (f64::from(p[2]) - mean[2]) as f32,
        ]);
    }
    let assignment = Assignment { point_voxel, counts };
    Voxelized {
        cache: MapCache::new(CoordKey::voxel(1), set),
        assignment: Arc::new(assignment),
        point_features,
    }
}

#[inline]
fn inside(grid: &VoxelGrid, p: &[f32; 4], dims: [i32; 3]) -> bool {
    grid.cell_within([p[0], p[1], p[2]], dims).is_some()
}
