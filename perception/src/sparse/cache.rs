//! The coordinate sets and kernel maps of one frame's sparse hierarchy, built once and shared by
//! every layer (and by backward) through an `Arc`.

use super::coords::{CoordKey, CoordSet, Space};
use super::maps::{self, KernelMap, MapKind};
use super::SparseError;
use rustc_hash::FxHashMap;
use std::sync::{Arc, Mutex};

/// Coordinate sets by key and kernel maps by (input key, kind).
#[derive(Debug, Default)]
pub struct MapCache {
    inner: Mutex<Inner>,
}

#[derive(Debug, Default)]
struct Inner {
    sets: FxHashMap<CoordKey, Arc<CoordSet>>,
    maps: FxHashMap<(CoordKey, MapKind), Arc<KernelMap>>,
}

/// A map ready to apply: where it leads and the pairs.
#[derive(Debug, Clone)]
pub struct ResolvedMap {
    pub out_key: CoordKey,
    pub out_set: Arc<CoordSet>,
    pub map: Arc<KernelMap>,
}

impl MapCache {
    /// A cache whose root set (e.g. the stride-1 voxels) is `set` under `key`.
    pub fn new(key: CoordKey, set: CoordSet) -> Arc<Self> {
        let cache = Self::default();
        cache.lock().sets.insert(key, Arc::new(set));
        Arc::new(cache)
    }

    pub fn set(&self, key: CoordKey) -> Option<Arc<CoordSet>> {
        self.lock().sets.get(&key).cloned()
    }

    /// The map of `kind` applied to the set `key` (for `Up`, `key` is the FINE target set and the
    /// map reads from its stride-2 coarse set), building and caching it and its output set.
    pub fn resolve(&self, key: CoordKey, kind: MapKind) -> Result<ResolvedMap, SparseError> {
        let mut inner = self.lock();
        let map = inner.map(key, kind)?;
        let out_key = out_key(key, kind);
        let out_set = inner.sets[&out_key].clone();
        Ok(ResolvedMap { out_key, out_set, map })
    }

    /// Number of cached kernel maps (for tests of the caching itself).
    pub fn num_maps(&self) -> usize {
        self.lock().maps.len()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // A panic while building a map leaves no half-inserted entry, so the data stays valid.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The key of the set a map of `kind` writes to, given the key it is resolved on.
pub fn out_key(key: CoordKey, kind: MapKind) -> CoordKey {
    match kind {
        MapKind::Submanifold { .. } | MapKind::Up { .. } => key,
        MapKind::Down { .. } => CoordKey { stride: key.stride * 2, space: key.space },
        MapKind::Dilate { .. } => match key.space {
            Space::Bev { dilations } => {
                CoordKey { stride: key.stride, space: Space::Bev { dilations: dilations + 1 } }
            }
            Space::Voxel3d => key,
        },
        MapKind::HeightCompress { .. } => CoordKey::bev(key.stride),
    }
}

impl Inner {
    fn set(&self, key: CoordKey) -> Result<Arc<CoordSet>, SparseError> {
        self.sets.get(&key).cloned().ok_or(SparseError::MissingSet(key))
    }

    fn map(&mut self, key: CoordKey, kind: MapKind) -> Result<Arc<KernelMap>, SparseError> {
        if let Some(m) = self.maps.get(&(key, kind)) {
            return Ok(m.clone());
        }
        let input = self.set(key)?;
        let dim = key.dim();
        let (new_set, map) = match kind {
            MapKind::Submanifold { kernel } => (None, maps::submanifold(&input, dim, kernel)),
            MapKind::Down { kernel } => {
                let (coarse, map) = maps::downsample(&input, dim, kernel);
                // Keep an existing coarse set: every map into a key must index the same rows.
                let out = out_key(key, kind);
                match self.sets.get(&out) {
                    Some(existing) if existing.coords() != coarse.coords() => {
                        return Err(SparseError::Conflict(out));
                    }
                    _ => (Some(coarse), map),
                }
            }
            MapKind::Up { kernel } => (None, self.map(key, MapKind::Down { kernel })?.transposed()),
            MapKind::Dilate { kernel } => {
                if dim != 2 {
                    return Err(SparseError::NotBev(key));
                }
                let (grown, map) = maps::dilate_2d(&input, kernel);
                (Some(grown), map)
            }
            MapKind::HeightCompress { levels } => {
                if dim != 3 {
                    return Err(SparseError::NotVoxel(key));
                }
                let (bev, map) = maps::height_compress(&input, levels)?;
                (Some(bev), map)
            }
        };
        if let Some(s) = new_set {
            self.sets.entry(out_key(key, kind)).or_insert_with(|| Arc::new(s));
        }
        let map = Arc::new(map);
        self.maps.insert((key, kind), map.clone());
        Ok(map)
    }
}
