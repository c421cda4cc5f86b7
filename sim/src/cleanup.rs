//! Temporary paths removed however tacood ends. Drop guards (`tempfile::TempDir`,
//! `export::atomic_write`'s temporaries) cover every return and panic; a signal (Ctrl-C,
//! `kill`, a closed terminal) would end the process without running them, so each temporary is
//! also registered here and `on_signals` removes what is registered before the process exits
//! with the signal's status. `kill -9` cannot be caught: a resume removes the temporaries it
//! leaves in an output folder, and `temp_folder` removes the work folders it leaves in the
//! system temporary folder (each named with its process's id) the next time tacood makes one.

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

/// A fresh work folder in the system temporary folder, `tacood-<what>-pid<PID>-<6 letters or
/// digits>`, removed when the guard drops or a signal ends the process. First the folders of
/// that naming that processes no longer running left behind (`kill -9`) are removed
/// (`sweep_stale`).
pub fn temp_folder(what: &str) -> std::io::Result<tempfile::TempDir> {
    let tmp = std::env::temp_dir();
    sweep_stale(&tmp);
    let dir = tempfile::Builder::new()
        .prefix(&format!("tacood-{what}-pid{}-", std::process::id()))
        .rand_bytes(6)
        .tempdir_in(&tmp)?;
    remove_on_signal(dir.path());
    Ok(dir)
}

/// The process id in the name of a work folder `temp_folder` makes, None for any other name.
fn folder_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix("tacood-")?;
    let (rest, random) = rest.rsplit_once('-')?;
    if random.len() != 6 || !random.bytes().all(|b| b.is_ascii_alphanumeric()) {
        return None;
    }
    let (what, pid) = rest.rsplit_once("-pid")?;
    let digits = !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit());
    if what.is_empty() || !digits || pid.starts_with('0') {
        return None;
    }
    // Positive, and a valid pid_t.
    pid.parse::<i32>().ok().map(|p| p as u32)
}

/// Remove the work folders in `dir` that `temp_folder` made for processes no longer running:
/// only folders (not links) named exactly so, owned by this user, of another process id that
/// no process has (`kill(pid, 0)` fails with ESRCH). Best effort: what cannot be read or
/// removed stays.
#[cfg(unix)]
pub fn sweep_stale(dir: &Path) {
    use std::os::unix::fs::MetadataExt;
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(folder_pid) else { continue };
        if pid == std::process::id() || running(pid) {
            continue;
        }
        let path = e.path();
        match std::fs::symlink_metadata(&path) {
            Ok(m) if m.is_dir() && m.uid() == me => {
                let _ = std::fs::remove_dir_all(&path);
            }
            _ => {}
        }
    }
}

#[cfg(not(unix))]
pub fn sweep_stale(_dir: &Path) {}

/// The process id in the name of an `export::atomic_write` temporary, `.<file>.tmp<pid>-<n>`.
fn temporary_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?;
    let (rest, n) = rest.rsplit_once('-')?;
    let (file, pid) = rest.rsplit_once(".tmp")?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if file.is_empty() || !digits(n) || !digits(pid) || pid.starts_with('0') {
        return None;
    }
    pid.parse::<i32>().ok().map(|p| p as u32)
}

/// Remove from `dir` (not its subfolders) the temporaries of `export::atomic_write` that
/// processes no longer running left (`kill -9` mid-write): files (not links) named
/// `.<file>.tmp<pid>-<n>`, owned by this user, of a pid no process has. Best effort.
#[cfg(unix)]
pub fn remove_dead_temporaries(dir: &Path) {
    use std::os::unix::fs::MetadataExt;
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(temporary_pid) else { continue };
        if pid == std::process::id() || running(pid) {
            continue;
        }
        let path = e.path();
        match std::fs::symlink_metadata(&path) {
            Ok(m) if m.is_file() && m.uid() == me => {
                let _ = std::fs::remove_file(&path);
            }
            _ => {}
        }
    }
}

#[cfg(not(unix))]
pub fn remove_dead_temporaries(_dir: &Path) {}

/// Whether a process `pid` exists (a zombie, or another user's process, counts).
#[cfg(unix)]
fn running(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else { return true };
    if pid <= 0 {
        return true;
    }
    // SAFETY: signal 0 sends nothing: the call only checks that the process exists.
    let rc = unsafe { libc::kill(pid, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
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

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn only_exact_work_folder_names_carry_a_pid() {
        assert_eq!(folder_pid("tacood-t-junction-pid4242-aB3xY9"), Some(4242));
        assert_eq!(folder_pid("tacood-external-pid7-000000"), Some(7));
        for other in [
            "tacood-t-junction-aB3xY9",       // before the pid was in the name
            "tacood-town-05-aB3xY9",          // digits that are not marked as the pid
            "tacood--pid12-aB3xY9",           // no name
            "tacood-x-pid-aB3xY9",            // no pid
            "tacood-x-pid012-aB3xY9",         // a leading zero
            "tacood-x-pid0-aB3xY9",           // not a process
            "tacood-x-pid99999999999-aB3xY9", // beyond pid_t
            "tacood-x-pid12-aB3xY",           // 5 random letters
            "tacood-x-pid12-aB3x.9",
            "tacood-x-pid12",
            "other-x-pid12-aB3xY9",
            ".tacood-x-pid12-aB3xY9",
        ] {
            assert_eq!(folder_pid(other), None, "{other}");
        }
    }

    #[test]
    fn a_dead_processs_temporaries_go_others_stay() {
        assert_eq!(temporary_pid(".metrics.json.tmp4242-0"), Some(4242));
        assert_eq!(temporary_pid(".000007.pcd.tmp17-12"), Some(17));
        for other in [".tmp12-0", ".a.tmp-0", ".a.tmp12-", ".a.tmp012-0", "a.tmp12-0", ".a.tmp12"] {
            assert_eq!(temporary_pid(other), None, "{other}");
        }
        let tmp = tempfile::tempdir().unwrap();
        let mut ended = std::process::Command::new("true").spawn().unwrap();
        let dead = ended.id();
        ended.wait().unwrap();
        let names = [
            format!(".metrics.json.tmp{dead}-0"),
            format!(".metrics.json.tmp{}-0", std::process::id()),
            "metrics.json".to_string(),
            format!(".loop.csv.tmp{dead}"),
        ];
        for n in &names {
            std::fs::write(tmp.path().join(n), b"half").unwrap();
        }
        std::fs::create_dir(tmp.path().join(format!(".sub.tmp{dead}-0"))).unwrap();
        remove_dead_temporaries(tmp.path());
        let mut left: Vec<String> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        left.sort();
        let mut kept = vec![names[1].clone(), names[2].clone(), names[3].clone()];
        kept.push(format!(".sub.tmp{dead}-0"));
        kept.sort();
        assert_eq!(left, kept);
    }

    #[test]
    fn a_dead_processs_folders_go_a_live_ones_and_other_names_stay() {
        let tmp = tempfile::tempdir().unwrap();
        let mut ended = std::process::Command::new("true").spawn().unwrap();
        let dead = ended.id();
        ended.wait().unwrap();
        let mut sleeper = std::process::Command::new("sleep").arg("60").spawn().unwrap();
        let names = [
            format!("tacood-t-junction-pid{dead}-aB3xY9"),
            format!("tacood-external-pid{dead}-000000"),
            format!("tacood-t-junction-pid{}-aB3xY9", sleeper.id()),
            format!("tacood-t-junction-pid{}-aB3xY9", std::process::id()),
            format!("tacood-t-junction-{dead}-aB3xY9"),
            format!("other-pid{dead}-aB3xY9"),
        ];
        for n in &names {
            std::fs::create_dir(tmp.path().join(n)).unwrap();
            std::fs::write(tmp.path().join(n).join("sumo.log"), b"log").unwrap();
        }
        // A file and a link of the naming are no work folders.
        let file = format!("tacood-file-pid{dead}-aB3xY9");
        std::fs::write(tmp.path().join(&file), b"").unwrap();
        let link = format!("tacood-link-pid{dead}-aB3xY9");
        std::os::unix::fs::symlink(tmp.path().join(&names[2]), tmp.path().join(&link)).unwrap();
        sweep_stale(tmp.path());
        let _ = sleeper.kill();
        let _ = sleeper.wait();
        let mut left: Vec<String> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        left.sort();
        let mut kept = vec![names[2].clone(), names[3].clone(), names[4].clone(), names[5].clone()];
        kept.extend([file, link]);
        kept.sort();
        assert_eq!(left, kept);
    }
}
