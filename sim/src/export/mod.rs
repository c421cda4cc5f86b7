//! Files written from the simulation: the atomic write every writer uses, `trajectories.csv`,
//! and the compatibility exports of a native dataset (`opv2v`, `cosense3d`, through the one
//! CARLA frame conversion in `carla`).

pub mod carla;
pub mod cosense3d;
pub mod opv2v;
#[cfg(test)]
mod tests;

use crate::frames::FrameRecord;
use crate::trajectory::TrajectoryStore;
use std::path::PathBuf;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// Write `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename.
/// A reader never sees a half-written file, and an existing file stays intact on failure.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let mut tmp = tempfile_in(dir, path)?;
    tmp.1.write_all(bytes)?;
    tmp.1.sync_all()?;
    drop(tmp.1);
    std::fs::rename(&tmp.0, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp.0);
    })
}

fn tempfile_in(dir: &Path, target: &Path) -> std::io::Result<(std::path::PathBuf, std::fs::File)> {
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    for i in 0..1000u32 {
        let p = dir.join(format!(".{name}.tmp{}-{i}", std::process::id()));
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&p) {
            Ok(f) => return Ok((p, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("could not create a temporary file"))
}

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
}

impl ExportError {
    pub fn io(path: &Path, source: std::io::Error) -> ExportError {
        ExportError::Io { path: path.to_path_buf(), source }
    }
}

/// Every frame record of a native scenario folder (or of a frames.jsonl file itself).
pub fn read_frames(data: &Path) -> Result<Vec<FrameRecord>, ExportError> {
    let path = if data.is_dir() { data.join("frames.jsonl") } else { data.to_path_buf() };
    let text = std::fs::read_to_string(&path).map_err(|e| ExportError::io(&path, e))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .map_err(|e| ExportError::Format { path: path.clone(), message: format!("line {}: {e}", i + 1) })
        })
        .collect()
}

/// `trajectories.csv` as conventions.md defines it: `t,id,class,x,y,z,yaw,l,w,h,speed`,
/// one row per object per step, (x, y, z) the box centre; rows ordered by time, then id.
pub fn trajectories_csv(store: &TrajectoryStore) -> String {
    let mut rows: Vec<(f64, u32, usize)> = Vec::new();
    for tr in &store.tracks {
        for (i, s) in tr.samples.iter().enumerate() {
            rows.push((s.t, tr.info.id, i));
        }
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut out = String::from("t,id,class,x,y,z,yaw,l,w,h,speed\n");
    for (_, id, i) in rows {
        let tr = &store.tracks[id as usize - 1];
        let s = &tr.samples[i];
        let inf = &tr.info;
        writeln!(
            out,
            "{:.3},{},{},{:.4},{:.4},{:.4},{:.6},{:.3},{:.3},{:.3},{:.4}",
            s.t, id, inf.class.as_str(), s.x, s.y, s.z, s.yaw, inf.length, inf.width, inf.height, s.speed
        )
        .unwrap();
    }
    out
}

pub fn write_trajectories_csv(store: &TrajectoryStore, path: &Path) -> std::io::Result<()> {
    atomic_write(path, trajectories_csv(store).as_bytes())
}

#[cfg(test)]
mod atomic_tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.txt");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }
}
