//! The sparse tensor: features of the occupied cells of one cached coordinate set.

use super::cache::MapCache;
use super::coords::{CoordKey, CoordSet};
use super::SparseError;
use candle_core::Tensor;
use std::sync::Arc;

/// Row `i` of `features` (`[N, C]`) belongs to cell `i` of the set `key` in `cache`.
#[derive(Debug, Clone)]
pub struct SparseTensor {
    features: Tensor,
    key: CoordKey,
    set: Arc<CoordSet>,
    cache: Arc<MapCache>,
}

impl SparseTensor {
    /// Fails unless `features` is `[len of the set, C]`.
    pub fn new(features: Tensor, key: CoordKey, cache: Arc<MapCache>) -> Result<Self, SparseError> {
        let set = cache.set(key).ok_or(SparseError::MissingSet(key))?;
        let dims = features.dims();
        if dims.len() != 2 || dims[0] != set.len() {
            return Err(SparseError::Rows { key, rows: set.len(), shape: dims.to_vec() });
        }
        Ok(Self { features, key, set, cache })
    }

    /// Same cells, new features (`[N, C']`).
    pub fn with_features(&self, features: Tensor) -> Result<Self, SparseError> {
        Self::new(features, self.key, self.cache.clone())
    }

    pub fn features(&self) -> &Tensor {
        &self.features
    }

    pub fn key(&self) -> CoordKey {
        self.key
    }

    pub fn coords(&self) -> &Arc<CoordSet> {
        &self.set
    }

    pub fn cache(&self) -> &Arc<MapCache> {
        &self.cache
    }

    pub fn len(&self) -> usize {
        self.set.len()
    }

    pub fn is_empty(&self) -> bool {
        self.set.is_empty()
    }

    /// Feature channels.
    pub fn channels(&self) -> usize {
        self.features.dims()[1]
    }
}
