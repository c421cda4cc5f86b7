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
    parse_trajectories_csv, read_trajectories_csv, sample_as_written, trajectories_csv,
    write_trajectories_csv, AsWritten,
};

/// Write `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename.
/// A reader never sees a half-written file, and an existing file stays intact on failure.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    std::fs::create_dir_all(parent(path))?;
    write_and_rename(path, bytes, true)
}

/// `atomic_write` without its fsync (and without creating the folder, which must exist): a
/// temporary file, then a rename, so a process that dies mid-write leaves no partial file
/// under `path`. The bytes reach the disk when the kernel writes them back, so after a power
/// loss `path` may be empty or torn. Only for files that every reader verifies before using
/// them (the dataset's PCDs, checked against `manifest.jsonl`) and whose writer makes them
/// durable in one batch (`sync_filesystem`) before it marks them complete.
pub fn write_unsynced(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_and_rename(path, bytes, false)
}

fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

fn write_and_rename(path: &Path, bytes: &[u8], sync: bool) -> std::io::Result<()> {
    let (tmp, mut file) = tempfile_in(parent(path), path)?;
    let _registered = crate::cleanup::register(&tmp);
    let written = file.write_all(bytes).and_then(|_| if sync { file.sync_all() } else { Ok(()) });
    drop(file);
    // On any failure (a full disk while writing, a failed rename) the temporary goes too.
    let done = written.and_then(|_| std::fs::rename(&tmp, path));
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// Makes durable, in one batch, what `write_unsynced` wrote: files' data, their names
/// (renames) and folders. On Linux one `syncfs` of the filesystem holding `dir`, an open handle
/// of the folder taken before those files were written (the kernel reports a writeback error
/// to a handle opened before it happened); elsewhere an fsync of each of `files` and of their
/// folders.
#[derive(Debug)]
pub struct BatchSync {
    dir: std::fs::File,
}

impl BatchSync {
    /// Take the handle of `dir` (an existing folder) before writing into it.
    pub fn open(dir: &Path) -> std::io::Result<BatchSync> {
        Ok(BatchSync { dir: std::fs::File::open(dir)? })
    }

    /// Wait until `files` (and everything else written on the filesystem) are on the disk.
    pub fn sync(&self, files: &[PathBuf]) -> std::io::Result<()> {
        #[cfg(target_os = "linux")]
        {
            let _ = files;
            use std::os::fd::AsRawFd;
            // SAFETY: the descriptor is open for `self.dir`'s lifetime; syncfs only reads it.
            if unsafe { libc::syncfs(self.dir.as_raw_fd()) } != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        }
        #[cfg(not(target_os = "linux"))]
        {
            let mut dirs = std::collections::BTreeSet::new();
            for f in files {
                std::fs::File::open(f)?.sync_all()?;
                dirs.insert(parent(f).to_path_buf());
            }
            for d in dirs {
                // Folders cannot be fsynced on every platform; the files' data is what counts.
                if let Ok(d) = std::fs::File::open(&d) {
                    let _ = d.sync_all();
                }
            }
            let _ = self.dir.sync_all();
            Ok(())
        }
    }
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

    /// The unsynced write also replaces atomically and leaves no temporary; a failed one (its
    /// folder is missing) leaves nothing; the batch sync succeeds on what was written.
    #[test]
    fn unsynced_write_then_batch_sync() {
        let d = tempfile::tempdir().unwrap();
        let sync = BatchSync::open(d.path()).unwrap();
        let p = d.path().join("a.pcd");
        write_unsynced(&p, b"one").unwrap();
        write_unsynced(&p, b"two").unwrap();
        assert!(write_unsynced(&d.path().join("missing/b.pcd"), b"x").is_err());
        sync.sync(std::slice::from_ref(&p)).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> =
            std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }
}
