//! Sparse tensors and sparse convolution on candle.
//!
//! - `coords`: occupied cells and their keys in a frame's hierarchy (stride, 3-D or BEV).
//! - `maps/`: kernel maps, one file per conv kind, and their pairs bucketed by row block
//!   (`maps/buckets`); `cache`: maps built once per frame and shared.
//! - `tensor`: `SparseTensor` = features + cached coordinate set.
//! - `conv_op`: the fused gather-GEMM-scatter op with its backward; `conv`: the `SparseConv` layer;
//!   `row_gemm`: its per-offset step straight on the indexed rows (AVX2).
//! - `voxelize`: points -> voxels and the point-MLP input features; `scatter_mean`: per-voxel mean.
//! - `bench`: fixed maps of a ray-cast street scene and timings for `tacood bench perception`.

pub mod bench;
pub mod cache;
pub mod conv;
pub mod conv_op;
pub mod coords;
pub mod maps;
mod row_gemm;
pub mod scatter_mean;
pub mod tensor;
pub mod voxelize;

#[cfg(test)]
mod reference;
#[cfg(test)]
mod tests;

pub use cache::MapCache;
pub use conv::SparseConv;
pub use coords::{Coord, CoordKey, CoordSet, Space};
pub use maps::{KernelMap, MapKind};
pub use tensor::SparseTensor;

use thiserror::Error;

#[derive(Debug, Error)]
pub enum SparseError {
    #[error(
        "no coordinate set {0:?} in the map cache (build it by applying the conv that creates it)"
    )]
    MissingSet(CoordKey),
    #[error("coordinate set {0:?} already exists with different cells")]
    Conflict(CoordKey),
    #[error("dilating convs work on BEV sets, got {0:?}")]
    NotBev(CoordKey),
    #[error("height compression reads 3-D voxels, got {0:?}")]
    NotVoxel(CoordKey),
    #[error("features for {key:?} must be [{rows}, C], got {shape:?}")]
    Rows { key: CoordKey, rows: usize, shape: Vec<usize> },
    #[error("conv built for {expected}, applied to {got:?}")]
    Input { expected: String, got: CoordKey },
    #[error(transparent)]
    Height(#[from] maps::height::HeightError),
}

impl From<SparseError> for candle_core::Error {
    fn from(e: SparseError) -> Self {
        candle_core::Error::wrap(e)
    }
}
