//! Files written from the simulation: the atomic write every writer uses, `trajectories.csv`
//! (written and read back in `trajectories`),
//! and the compatibility exports of a native dataset (`opv2v`, `cosense3d`, through the one
//! CARLA frame conversion in `carla`, every agent in every frame by `roster`).

pub mod carla;
pub mod cosense3d;
pub mod opv2v;
pub mod pages;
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
/// under `path`. The data's writeback is started at once (`start_writeback`) but not waited
/// for, so after a power loss before a sync `path` may be empty or torn. Only for files that
/// every reader verifies before using them (the dataset's PCDs, checked against
/// `manifest.jsonl`) and whose writer makes them durable in one batch (`BatchSync`) before it
/// marks them complete.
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
    let written = if sync {
        file.write_all(bytes).and_then(|_| file.sync_all())
    } else {
        write_direct(&mut file, bytes).map(|_| start_writeback(&file))
    };
    drop(file);
    // On any failure (a full disk while writing, a failed rename) the temporary goes too.
    let done = written.and_then(|_| std::fs::rename(&tmp, path));
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// Write `bytes` to `file` (new, empty), its whole aligned pages with direct I/O where `bytes`
/// starts on a page (`pages::PageBuf`) and the filesystem takes it (Linux `O_DIRECT`: the disk
/// reads them from `bytes`, with no copy into the page cache, and the write returns once they
/// are on the device, though not yet flushed from its cache), the rest (the last partial page,
/// or all of it elsewhere) through the page cache. Where direct I/O is refused (`EINVAL`: not
/// supported, or a larger alignment needed) it goes on through the page cache.
fn write_direct(file: &mut std::fs::File, bytes: &[u8]) -> std::io::Result<()> {
    let done = direct_pages(file, bytes)?;
    file.write_all(&bytes[done..])
}

/// The whole pages of `write_direct` (its direct I/O): how many bytes were written.
#[cfg(target_os = "linux")]
fn direct_pages(file: &mut std::fs::File, bytes: &[u8]) -> std::io::Result<usize> {
    use std::os::fd::AsRawFd;
    if !(bytes.as_ptr() as usize).is_multiple_of(pages::ALIGN) || bytes.len() < pages::ALIGN {
        return Ok(0);
    }
    let fd = file.as_raw_fd();
    // SAFETY: fcntl on a descriptor open for the call; it reads the status flags.
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    // SAFETY: as above; it sets them.
    if flags < 0 || unsafe { libc::fcntl(fd, libc::F_SETFL, flags | libc::O_DIRECT) } != 0 {
        return Ok(0);
    }
    let whole = bytes.len() - bytes.len() % pages::ALIGN;
    let mut done = 0;
    while done < whole {
        match std::io::Write::write(file, &bytes[done..whole]) {
            Ok(0) => return Err(std::io::ErrorKind::WriteZero.into()),
            Ok(n) => done += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) if e.raw_os_error() == Some(libc::EINVAL) => break,
            Err(e) => return Err(e),
        }
    }
    // SAFETY: as above; back to the flags the file was opened with.
    if unsafe { libc::fcntl(fd, libc::F_SETFL, flags) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(done)
}

#[cfg(not(target_os = "linux"))]
fn direct_pages(_: &mut std::fs::File, _: &[u8]) -> std::io::Result<usize> {
    Ok(0)
}

/// Start writing `file`'s data back to the disk without waiting for it (Linux:
/// `sync_file_range(SYNC_FILE_RANGE_WRITE)`; elsewhere nothing). The kernel would otherwise
/// keep the data dirty until the page cache holds a tenth of memory or for minutes
/// (`vm.dirty_background_ratio`, `vm.dirty_expire_centisecs`), leaving gigabytes for the
/// batch's one sync to write while nothing else runs; started here, the disk works while the
/// next frames are cast. It promises nothing: an error is ignored, since the kernel records
/// a writeback error for the sync that follows (`BatchSync::sync`) to report.
fn start_writeback(file: &std::fs::File) {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        // SAFETY: the descriptor is open for the call; the kernel only reads it.
        let _ =
            unsafe { libc::sync_file_range(file.as_raw_fd(), 0, 0, libc::SYNC_FILE_RANGE_WRITE) };
    }
    #[cfg(not(target_os = "linux"))]
    let _ = file;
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

    /// From page-aligned storage (whole pages with direct I/O where the filesystem takes it,
    /// the rest through the page cache) every size is written exactly, with no temporary left.
    #[test]
    fn aligned_writes_are_exact() {
        let d = tempfile::tempdir().unwrap();
        let mut buf = pages::PageBuf::default();
        for (i, len) in [0, 1, 4095, 4096, 4097, 3 * 4096 + 5, 2 << 20].into_iter().enumerate() {
            let bytes = buf.resize(len);
            for (k, b) in bytes.iter_mut().enumerate() {
                *b = (k * 7 + i) as u8;
            }
            let p = d.path().join(format!("{len}.pcd"));
            write_unsynced(&p, buf.as_slice()).unwrap();
            assert_eq!(std::fs::read(&p).unwrap(), buf.as_slice(), "{len} bytes");
        }
        // Replacing a longer file leaves none of its bytes.
        let p = d.path().join("4097.pcd");
        buf.resize(10).fill(1);
        write_unsynced(&p, buf.as_slice()).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), [1; 10]);
        let names: Vec<_> =
            std::fs::read_dir(d.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 7, "{names:?}");
    }
}
