//! Files written from the simulation: the atomic write every writer uses, `trajectories.csv`
//! (written and read back in `trajectories`),
//! and the compatibility exports of a native dataset (`opv2v`, `cosense3d`, through the one
//! CARLA frame conversion in `carla`, every agent in every frame by `roster`).

pub mod carla;
pub mod cosense3d;
pub mod opv2v;
pub mod roster;
#[cfg(test)]
mod tests;
mod trajectories;

use crate::frames::FrameRecord;
use std::path::PathBuf;

use std::io::Write as _;
use std::path::Path;
pub use trajectories::{
    parse_trajectories_csv, read_trajectories_csv, trajectories_csv, write_trajectories_csv,
};

/// Write `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename.
/// A reader never sees a half-written file, and an existing file stays intact on failure.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let (tmp, mut file) = tempfile_in(dir, path)?;
    let _registered = crate::cleanup::register(&tmp);
    let written = file.write_all(bytes).and_then(|_| file.sync_all());
    drop(file);
    // On any failure (a full disk while writing, a failed rename) the temporary goes too.
    let done = written.and_then(|_| std::fs::rename(&tmp, path));
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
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
    #[error(transparent)]
    Frames(#[from] crate::jsonl::JsonlError),
}

impl ExportError {
    pub fn io(path: &Path, source: std::io::Error) -> ExportError {
        ExportError::Io { path: path.to_path_buf(), source }
    }
}

/// Every frame record of a native scenario folder (or of a frames.jsonl file itself).
pub fn read_frames(data: &Path) -> Result<Vec<FrameRecord>, ExportError> {
    Ok(crate::frames::read_frames(data)?.into_iter().map(|(_, f)| f).collect())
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
        let names: Vec<_> =
            std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }
}
