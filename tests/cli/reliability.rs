//! Issue 17's end-to-end cases: nothing left behind on a signal, a scenario argument that is
//! no scenario refused without reading it whole, a `TACOOD_PYTHON_ENV` that is no environment
//! refused untouched.

use std::path::Path;
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

fn tacood() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tacood"))
}

fn scenario(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(name).display().to_string()
}

/// The child's output, or a failure (the child killed) once `limit` has passed.
fn finish_within(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|d| d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// An endless or binary "scenario" is refused at once (it was read into memory without end).
#[test]
fn a_device_or_binary_given_as_the_scenario_is_refused_at_once() {
    for (arg, expected) in [("/dev/zero", "larger than 16 MiB"), ("/dev/urandom", "MiB")] {
        let child = tacood()
            .args(["check", arg])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let out = finish_within(child, Duration::from_secs(20));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{arg}: {err}");
        assert!(err.contains(arg) && err.contains(expected), "{arg}: {err}");
    }
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("scenario.yaml");
    std::fs::write(&bin, [0x7f, b'E', b'L', b'F', 0xff, 0xfe, 0, 1]).unwrap();
    let out = tacood().arg("check").arg(&bin).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("not a text file") && err.matches("error").count() == 1, "{err}");
}

/// `TACOOD_PYTHON_ENV` at a folder of the user's own files, or at a file, is refused (exit 2,
/// naming it), and nothing there is changed.
#[test]
fn a_python_env_that_is_no_environment_is_refused_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain");
    std::fs::create_dir(&plain).unwrap();
    std::fs::write(plain.join("notes.txt"), "mine").unwrap();
    let file = dir.path().join("env.txt");
    std::fs::write(&file, "mine").unwrap();
    for (env, what) in [(&plain, "no pyvenv.cfg"), (&file, "is a file")] {
        let out = tacood()
            .args(["run", &scenario("t-junction.yaml"), "--quiet", "--out"])
            .arg(dir.path().join("out"))
            .env("TACOOD_PYTHON_ENV", env)
            .env("TACOOD_PYTHON", "/bin/false")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(&env.display().to_string()) && err.contains(what), "{err}");
    }
    assert_eq!(entries(&plain), ["notes.txt"]);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
    assert_eq!(entries(dir.path()), ["env.txt", "out", "plain"], "nothing made beside them");
}

/// SIGTERM (as SIGINT and SIGHUP) mid-`generate` removes its temporary folder (SUMO's work
/// folder in the system's temporary folder; `run` keeps it in its output) and ends tacood as
/// the signal does.
#[cfg(unix)]
#[test]
fn a_signal_leaves_no_temporary_folder() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let child = tacood()
        .args(["generate", &scenario("t-junction.yaml"), "--quiet", "--set", "duration=60"])
        .arg("--out")
        .arg(dir.path().join("out"))
        .env("TMPDIR", &tmp)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = child;
    let start = Instant::now();
    while !entries(&tmp).iter().any(|e| e.starts_with("tacood-t-junction-")) {
        assert!(child.try_wait().unwrap().is_none(), "tacood ended before its work folder");
        assert!(start.elapsed() < Duration::from_secs(120), "no work folder in {tmp:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    let kill = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let out = finish_within(child, Duration::from_secs(30));
    assert_eq!(out.status.signal(), Some(15), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(entries(&tmp), Vec::<String>::new(), "left behind in the temporary folder");
}

/// A traffic source that fails to start (here randomTrips, on an additional file that is no
/// XML) is an error (exit 1), and its work folder goes with it.
#[test]
fn a_traffic_start_failure_leaves_no_temporary_folder() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let bad = dir.path().join("bad.add.xml");
    std::fs::write(&bad, "<additional><garbage").unwrap();
    let vtypes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/common/vtypes.add.xml");
    let additional = format!("traffic.additional=[{}, {}]", vtypes.display(), bad.display());
    let child = tacood()
        .args(["generate", &scenario("t-junction.yaml"), "--quiet", "--set", "duration=6"])
        .args(["--set", &additional, "--out"])
        .arg(dir.path().join("out"))
        .env("TMPDIR", &tmp)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = finish_within(child, Duration::from_secs(120));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("randomTrips") || err.contains("SUMO"), "{err}");
    assert_eq!(entries(&tmp), Vec::<String>::new(), "left behind in the temporary folder");
}

/// `kill -9` mid-`generate` cannot be caught: its work folder stays in the temporary folder,
/// and the next tacood that makes a work folder there removes it (its process is gone), while
/// a folder of a process still running stays.
#[cfg(unix)]
#[test]
fn a_work_folder_left_by_kill_9_goes_with_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let generate = |out: &str, warmup: &str, duration: &str| {
        let mut c = tacood();
        c.args(["generate", &scenario("t-junction.yaml"), "--quiet"])
            .args(["--set", warmup, "--set", duration, "--out"])
            .arg(dir.path().join(out))
            .env("TMPDIR", &tmp)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped());
        c
    };
    let mut killed = generate("killed", "warmup=5", "duration=60").spawn().unwrap();
    let start = Instant::now();
    let stale = loop {
        if let Some(e) = entries(&tmp).into_iter().find(|e| e.starts_with("tacood-t-junction-")) {
            break e;
        }
        assert!(killed.try_wait().unwrap().is_none(), "tacood ended before its work folder");
        assert!(start.elapsed() < Duration::from_secs(120), "no work folder in {tmp:?}");
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(500));
    killed.kill().unwrap(); // SIGKILL
    killed.wait().unwrap();
    assert_eq!(entries(&tmp), std::slice::from_ref(&stale), "kill -9 leaves the work folder");
    // A folder of the same naming whose process runs.
    let mut live = Command::new("sleep").arg("300").spawn().unwrap();
    let kept = format!("tacood-t-junction-pid{}-aB3xY9", live.id());
    std::fs::create_dir(tmp.join(&kept)).unwrap();
    std::fs::write(tmp.join(&kept).join("sumo.log"), b"in use").unwrap();
    let next = generate("next", "warmup=5.5", "duration=6").spawn().unwrap();
    let out = finish_within(next, Duration::from_secs(300));
    let _ = live.kill();
    let _ = live.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(entries(&tmp), [kept], "the stale folder {stale} survived, or the live one went");
}

/// A run into a folder holding another scenario's run (here: another seed) is refused before
/// anything runs, its files untouched; the first scenario then runs there again.
#[test]
fn a_run_never_overwrites_another_scenarios_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("R");
    let run = |seed: &str| {
        tacood()
            .args(["run", &scenario("t-junction.yaml"), "--quiet", "--set", "warmup=5"])
            .args(["--set", "duration=6", "--set", &format!("seed={seed}"), "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    let first = run("11");
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let files = ["trajectories.csv", "summary.json", "events.jsonl", "metrics.json"];
    let read = || files.map(|f| std::fs::read(out.join(f)).unwrap());
    let before = read();
    let other = run("12");
    let err = String::from_utf8_lossy(&other.stderr);
    assert_eq!(other.status.code(), Some(2), "{err}");
    assert!(
        err.contains("holds the run of another scenario") && err.contains("scenario.yaml"),
        "{err}"
    );
    assert!(read() == before, "the other seed's run changed the first one's files");
    // What a `kill -9` mid-write leaves (a process id no process has: beyond the kernel's
    // pid_max, 4194304 at most) goes with the next run of the scenario.
    let cut = out.join(".metrics.json.tmp2147483647-0");
    std::fs::write(&cut, b"half").unwrap();
    let again = run("11");
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert!(!cut.exists(), "a dead writer's temporary survived the rerun");
    // Its traffic again (summary.json and metrics.json hold wall times).
    let after = read();
    assert!(after[0] == before[0] && after[2] == before[2], "the same scenario's rerun differs");
}
