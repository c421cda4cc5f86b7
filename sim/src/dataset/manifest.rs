//! `manifest.jsonl`: the size and checksum (XXH3-64) of every point cloud a writer wrote, one
//! line per PCD (`{"file": "cav1/000012.pcd", "bytes": 123, "xxh3": "00ff..."}`), in frame
//! order. A resume reuses a PCD only when its bytes match its line; anything else (no line, a
//! short or altered file, a torn last line) is cast again.

use crate::frames::{self, FramePlan};
use crate::lidar::rig::SensorRig;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The manifest's file name in a scenario folder.
pub const FILE: &str = "manifest.jsonl";

/// One written file: its path relative to the scenario folder, size and checksum.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Entry {
    pub file: String,
    pub bytes: u64,
    /// XXH3-64 of the file's bytes, 16 lowercase hex digits.
    pub xxh3: String,
}

impl Entry {
    pub fn of(file: String, bytes: &[u8]) -> Entry {
        Entry { file, bytes: bytes.len() as u64, xxh3: format!("{:016x}", checksum(bytes)) }
    }

    /// Whether `bytes` are the file this entry recorded.
    pub fn matches(&self, bytes: &[u8]) -> bool {
        self.bytes == bytes.len() as u64 && self.xxh3 == format!("{:016x}", checksum(bytes))
    }
}

/// The checksum recorded for each file.
pub fn checksum(bytes: &[u8]) -> u64 {
    xxhash_rust::xxh3::xxh3_64(bytes)
}

/// A PCD an earlier writer recorded: read back (when its bytes still match) instead of cast.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recorded {
    pub path: PathBuf,
    pub entry: Entry,
}

impl Recorded {
    /// The file's points when it still holds the bytes recorded and they decode; `None` (cast it
    /// again) for a missing, short, altered or corrupt file.
    pub fn read_back(&self) -> Option<Vec<crate::lidar::scan::Point>> {
        let bytes = std::fs::read(&self.path).ok()?;
        if !self.entry.matches(&bytes) {
            return None;
        }
        super::pcd::decode(&bytes).ok()
    }
}

/// What an earlier, interrupted writer of a folder recorded (empty for a fresh folder).
#[derive(Debug, Clone, Default)]
pub struct Manifest {
    dir: PathBuf,
    entries: Arc<HashMap<String, Entry>>,
}

impl Manifest {
    /// The folder's manifest; lines that do not parse (a torn last line) are left out, so their
    /// files are cast again.
    pub fn load(dir: &Path) -> Manifest {
        let text = std::fs::read_to_string(dir.join(FILE)).unwrap_or_default();
        let entries = text
            .lines()
            .filter_map(|l| serde_json::from_str::<Entry>(l).ok())
            .map(|e| (e.file.clone(), e))
            .collect();
        Manifest { dir: dir.to_path_buf(), entries: Arc::new(entries) }
    }

    /// The entry recorded for `file` (relative to the scenario folder).
    pub fn get(&self, file: &str) -> Option<&Entry> {
        self.entries.get(file)
    }

    /// The recorded PCDs of `plan`, by contribution (`None`: cast it).
    pub fn reusable(&self, rigs: &[SensorRig], plan: &FramePlan) -> Vec<Option<Recorded>> {
        plan.contributions
            .iter()
            .map(|c| {
                let file = frames::truth::pcd_path(&rigs[c.rig].agent, plan.frame);
                let entry = self.entries.get(&file)?.clone();
                Some(Recorded { path: self.dir.join(&file), entry })
            })
            .collect()
    }
}
