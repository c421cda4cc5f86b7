//! The dataset's PCD writer thread: the caller encodes a frame's point clouds into page-aligned
//! buffers and hands them over; this thread gives them to `WRITERS` threads that checksum and
//! write several files at once (`export::write_unsynced`: a temporary, written with direct I/O
//! where the filesystem takes it, then a rename, no fsync), and appends each frame's lines to
//! `manifest.jsonl` in frame order, while the caller steps the traffic and casts the next
//! frame. `finish` waits for it and returns every entry in frame order; the dataset writer
//! then syncs the filesystem once, before frames.jsonl.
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

/// Files written at once: the disk (direct I/O, so each write waits for it) takes several
/// requests at a time; a frame holds 1 to 4 files, so the next frame's files start while the
/// last of one are still being written.
const WRITERS: usize = 4;

/// Frames whose files are being written at once, at most (their buffers are held meanwhile).
const IN_FLIGHT: usize = 2;

/// A file to write: its frame (in the order received), its place among the frame's writes.
struct Job {
    frame: usize,
    slot: usize,
    file: String,
    path: PathBuf,
    bytes: PageBuf,
}

/// A frame whose files are being written: its entries in order (kept, or the slot of a write)
/// and the writes' entries as they finish.
struct Pending {
    order: Vec<Result<Entry, usize>>,
    done: Vec<Option<Entry>>,
    left: usize,
}

fn run(
    dir: &Path,
    mut log: std::fs::File,
    queue: mpsc::Receiver<Vec<Item>>,
    give_back: mpsc::Sender<PageBuf>,
) -> Result<Vec<Entry>, Failure> {
    let (jobs, job_queue) = mpsc::sync_channel::<Job>(WRITERS);
    let job_queue = std::sync::Mutex::new(job_queue);
    let (report, reports) = mpsc::channel::<(usize, usize, Result<Entry, Failure>)>();
    std::thread::scope(|s| {
        for _ in 0..WRITERS {
            let (job_queue, report, give_back) = (&job_queue, report.clone(), give_back.clone());
            s.spawn(move || loop {
                let job = job_queue.lock().unwrap_or_else(|e| e.into_inner()).recv();
                let Ok(Job { frame, slot, file, path, bytes }) = job else { return };
                // A panic is reported as the job's failure (the coordinator waits for a report).
                let write = std::panic::AssertUnwindSafe(|| {
                    let entry = Entry::of(file, bytes.as_slice());
                    let written = crate::export::write_unsynced(&path, bytes.as_slice());
                    let _ = give_back.send(bytes);
                    written.map(|_| entry).map_err(|e| (path.clone(), e))
                });
                let written = std::panic::catch_unwind(write).unwrap_or_else(|_| {
                    Err((path.clone(), std::io::Error::other("the PCD writer panicked")))
                });
                let _ = report.send((frame, slot, written));
            });
        }
        drop(report);
        // Dropping `jobs` (on return) ends the writers once they finish what they hold.
        let mut coordinator = Coordinator {
            log: &mut log,
            dir,
            entries: Vec::new(),
            pending: Default::default(),
            first: 0,
        };
        let mut folders: HashSet<PathBuf> = HashSet::new();
        for (frame, items) in queue.into_iter().enumerate() {
            let mut pending = Pending { order: Vec::new(), done: Vec::new(), left: 0 };
            let mut writes = Vec::new();
            for item in items {
                match item {
                    Item::Keep(e) => pending.order.push(Ok(e)),
                    Item::Write { file, bytes } => {
                        let path = dir.join(&file);
                        let folder = path.parent().unwrap_or(dir).to_path_buf();
                        if !folders.contains(&folder) {
                            std::fs::create_dir_all(&folder).map_err(|e| (folder.clone(), e))?;
                            folders.insert(folder);
                        }
                        let slot = writes.len();
                        pending.order.push(Err(slot));
                        writes.push(Job { frame, slot, file, path, bytes });
                    }
                }
            }
            pending.done = vec![None; writes.len()];
            pending.left = writes.len();
            coordinator.pending.push_back(pending);
            // A frame with nothing to write (all resumed) is complete already.
            coordinator.flush()?;
            for job in writes {
                if jobs.send(job).is_err() {
                    return Err((
                        PathBuf::new(),
                        std::io::Error::other("the PCD writers have stopped"),
                    ));
                }
            }
            while let Ok(r) = reports.try_recv() {
                coordinator.record(r)?;
            }
            while coordinator.pending.len() > IN_FLIGHT {
                coordinator.wait(&reports)?;
            }
        }
        drop(jobs);
        while !coordinator.pending.is_empty() {
            coordinator.wait(&reports)?;
        }
        Ok(coordinator.entries)
    })
}

/// Puts the writers' reports back in frame order: a frame's lines go to manifest.jsonl once
/// all its files and those of every frame before it are in place.
struct Coordinator<'a> {
    log: &'a mut std::fs::File,
    dir: &'a Path,
    entries: Vec<Entry>,
    /// The frames received and not yet complete, from frame number `first` on.
    pending: std::collections::VecDeque<Pending>,
    first: usize,
}

impl Coordinator<'_> {
    fn wait(
        &mut self,
        reports: &mpsc::Receiver<(usize, usize, Result<Entry, Failure>)>,
    ) -> Result<(), Failure> {
        match reports.recv() {
            Ok(r) => self.record(r),
            Err(_) => Err((PathBuf::new(), std::io::Error::other("the PCD writers have stopped"))),
        }
    }

    fn record(
        &mut self,
        (frame, slot, written): (usize, usize, Result<Entry, Failure>),
    ) -> Result<(), Failure> {
        let p = &mut self.pending[frame - self.first];
        p.done[slot] = Some(written?);
        p.left -= 1;
        self.flush()
    }

    /// Append the lines of the complete frames at the front.
    fn flush(&mut self) -> Result<(), Failure> {
        while self.pending.front().is_some_and(|p| p.left == 0) {
            let Some(p) = self.pending.pop_front() else { break };
            self.first += 1;
            let new: Vec<Entry> = p.done.into_iter().flatten().collect();
            if !new.is_empty() {
                let path = self.dir.join(manifest::FILE);
                self.log
                    .write_all(crate::jsonl::to_string(&new).as_bytes())
                    .map_err(|e| (path, e))?;
            }
            self.entries.extend(p.order.into_iter().map(|e| e.unwrap_or_else(|i| new[i].clone())));
        }
        Ok(())
    }
}
