//! Temporary paths removed however tacood ends. Drop guards (`tempfile::TempDir`,
//! `export::atomic_write`'s temporaries) cover every return and panic; a signal (Ctrl-C,
//! `kill`, a closed terminal) would end the process without running them, so each temporary is
//! also registered here and `on_signals` removes what is registered before the process exits
//! with the signal's status. (`kill -9` cannot be caught: a resume removes what it leaves.)

use std::path::{Path, PathBuf};
use std::sync::Mutex;

static REGISTERED: Mutex<Vec<(u64, PathBuf)>> = Mutex::new(Vec::new());
static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// A registered temporary path; dropping the guard unregisters it (the owner removes it).
#[derive(Debug)]
pub struct Registered(u64);

/// Remove `path` (a file or a folder) if a signal ends the process while the guard lives.
pub fn register(path: &Path) -> Registered {
    let id = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    lock().push((id, path.to_path_buf()));
    Registered(id)
}

impl Drop for Registered {
    fn drop(&mut self) {
        lock().retain(|(id, _)| *id != self.0);
    }
}

fn lock() -> std::sync::MutexGuard<'static, Vec<(u64, PathBuf)>> {
    REGISTERED.lock().unwrap_or_else(|e| e.into_inner())
}

/// Remove `path` if a signal ends the process, for the rest of the process's life (a folder
/// whose owner removes it on drop: removing it again once gone does nothing).
pub fn remove_on_signal(path: &Path) {
    let id = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    lock().push((id, path.to_path_buf()));
}

/// Remove every registered path now (what a signal handler does before exiting).
pub fn remove_registered() {
    for (_, p) in lock().iter() {
        if p.is_dir() {
            let _ = std::fs::remove_dir_all(p);
        } else {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// SIGINT, SIGTERM and SIGHUP (those not ignored when the process started) remove the
/// registered paths, then end the process as the signal
/// would have. Call first thing in `main`, before any thread starts: the signals are blocked in
/// this thread (and so in every thread it starts) and taken by one thread that waits for them.
/// Children are unaffected (a spawned program starts with an empty signal mask).
#[cfg(unix)]
pub fn on_signals() -> std::io::Result<()> {
    // SAFETY: `set` and `old` are local, initialised (sigemptyset, zeroed) before use; the calls
    // only read the signals' dispositions and write `set`, `old` and this thread's signal mask.
    let set = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            // A signal this process was started ignoring (`nohup`, a shell's background job)
            // stays ignored.
            let mut old: libc::sigaction = std::mem::zeroed();
            let ignored = libc::sigaction(s, std::ptr::null(), &mut old) == 0
                && old.sa_sigaction == libc::SIG_IGN;
            if !ignored {
                libc::sigaddset(&mut set, s);
            }
        }
        let rc = libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
        if rc != 0 {
            return Err(std::io::Error::from_raw_os_error(rc));
        }
        set
    };
    std::thread::Builder::new().name("signals".into()).spawn(move || loop {
        let mut sig: libc::c_int = 0;
        // SAFETY: `set` is an initialised sigset_t owned by this thread; sigwait writes `sig`.
        if unsafe { libc::sigwait(&set, &mut sig) } != 0 {
            continue;
        }
        remove_registered();
        // SAFETY: restoring the default action and unblocking the signal in this thread, then
        // raising it, ends the process with the signal's usual status (what a shell reports).
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            let mut one: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut one);
            libc::sigaddset(&mut one, sig);
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &one, std::ptr::null_mut());
            libc::raise(sig);
        }
        std::process::exit(128 + sig);
    })?;
    Ok(())
}

#[cfg(not(unix))]
pub fn on_signals() -> std::io::Result<()> {
    Ok(())
}
