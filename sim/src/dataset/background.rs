//! The dataset's PCD writer thread: the caller encodes a frame's point clouds and hands them
//! over in page-aligned buffers; this thread checksums and writes them, a frame's files side by
//! side (`export::write_unsynced`: a temporary written with direct I/O where the filesystem
//! takes it, then a rename, no fsync), then appends the frame's lines to `manifest.jsonl`, while the caller
//! steps the traffic and casts the next frame. `finish` waits for it and returns every entry
//! in frame order; the dataset writer then syncs the filesystem once, before frames.jsonl.
//!
//! A crash at any point leaves the folder resumable: a manifest line is appended only after
//! its file has been renamed into place, and a resume reads a PCD back only when its size and
//! checksum match that line (a file whose bytes never reached the disk is cast again).

use super::manifest::{self, Entry};
use crate::export::pages::PageBuf;
use std::collections::HashSet;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

/// One PCD of a frame, in its plan's order.
pub(super) enum Item {
    /// Recorded by an interrupted writer and read back (not written again).
    Keep(Entry),
    /// `file` (relative to the scenario folder) to write with these bytes.
    Write { file: String, bytes: PageBuf },
}

/// The first failure: the file and the error.
pub(super) type Failure = (PathBuf, std::io::Error);

/// Frames queued at most (each a few MB per agent): the caller waits beyond that, so memory
/// stays bounded when the disk is slower than casting.
const QUEUE: usize = 4;

#[derive(Debug)]
pub(super) struct Background {
    frames: Option<mpsc::SyncSender<Vec<Item>>>,
    /// Written buffers handed back for the next frames' encoding.
    spare: mpsc::Receiver<PageBuf>,
    thread: Option<std::thread::JoinHandle<Result<Vec<Entry>, Failure>>>,
}

impl Background {
    /// Start the thread writing into `dir`, appending to `log` (manifest.jsonl).
    pub(super) fn start(dir: &Path, log: std::fs::File) -> std::io::Result<Background> {
        let (frames, queue) = mpsc::sync_channel(QUEUE);
        let (give_back, spare) = mpsc::channel();
        let dir = dir.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("pcd-writer".into())
            .spawn(move || run(&dir, log, queue, give_back))?;
        Ok(Background { frames: Some(frames), spare, thread: Some(thread) })
    }

    /// A buffer to encode into (one the thread has finished with, else a new one).
    pub(super) fn buffer(&self) -> PageBuf {
        self.spare.try_recv().unwrap_or_default()
    }

    /// Queue a frame's PCDs (waits while `QUEUE` frames are waiting). An error is the thread's
    /// first failure (it stops at it).
    pub(super) fn send(&mut self, items: Vec<Item>) -> Result<(), Failure> {
        let sent = self.frames.as_ref().map(|f| f.send(items).is_ok()).unwrap_or(false);
        if sent {
            return Ok(());
        }
        match self.finish() {
            Err(e) => Err(e),
            Ok(_) => Err((PathBuf::new(), std::io::Error::other("the PCD writer has stopped"))),
        }
    }

    /// Wait for every queued frame; every PCD's entry in frame order.
    pub(super) fn finish(&mut self) -> Result<Vec<Entry>, Failure> {
        self.frames = None;
        match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
            None => Err((PathBuf::new(), std::io::Error::other("the PCD writer has stopped"))),
        }
    }
}

impl Drop for Background {
    /// Dropped without `finish` (the run failed): the queued frames are still written, so that
    /// nothing writes into the folder once its lock is released.
    fn drop(&mut self) {
        self.frames = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(
    dir: &Path,
    mut log: std::fs::File,
    queue: mpsc::Receiver<Vec<Item>>,
    give_back: mpsc::Sender<PageBuf>,
) -> Result<Vec<Entry>, Failure> {
    let mut entries = Vec::new();
    let mut folders: HashSet<PathBuf> = HashSet::new();
    for items in queue {
        // The frame's entries in order: kept, or the index of a write.
        let mut order = Vec::new();
        let mut writes = Vec::new();
        for item in items {
            match item {
                Item::Keep(e) => order.push(Ok(e)),
                Item::Write { file, bytes } => {
                    let path = dir.join(&file);
                    let folder = path.parent().unwrap_or(dir).to_path_buf();
                    if !folders.contains(&folder) {
                        std::fs::create_dir_all(&folder).map_err(|e| (folder.clone(), e))?;
                        folders.insert(folder);
                    }
                    order.push(Err(writes.len()));
                    writes.push((file, path, bytes));
                }
            }
        }
        // The frame's files side by side, each checksummed and written by a thread of its own:
        // with direct I/O each write waits for the disk, which takes several at once.
        let written: Vec<Result<Entry, Failure>> = std::thread::scope(|s| {
            let handles: Vec<_> = writes
                .into_iter()
                .map(|(file, path, bytes)| {
                    let give_back = &give_back;
                    s.spawn(move || {
                        let entry = Entry::of(file, bytes.as_slice());
                        crate::export::write_unsynced(&path, bytes.as_slice())
                            .map_err(|e| (path, e))?;
                        let _ = give_back.send(bytes);
                        Ok(entry)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                .collect()
        });
        let mut new = Vec::new();
        for w in written {
            new.push(w?);
        }
        if !new.is_empty() {
            let path = dir.join(manifest::FILE);
            log.write_all(crate::jsonl::to_string(&new).as_bytes()).map_err(|e| (path, e))?;
        }
        entries.extend(order.into_iter().map(|e| e.unwrap_or_else(|i| new[i].clone())));
    }
    Ok(entries)
}
