//! `perception.model: external`: the loop drives a user's program through the JSON-lines
//! protocol (the README's example detector, `python/example_detector.py`), and a child that
//! crashes, hangs or answers garbage is an error naming the frame, with what was detected so
//! far kept.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn run(out: &Path, command: &str, extra: &[&str]) -> Output {
    let sc = repo().join("scenarios/t-junction.yaml");
    Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .args(["--set", "warmup=8", "--set", "duration=10", "--set", "perception.model=external"])
        .args(["--set", &format!("perception.command={command}")])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn the_example_detector_round_trips_through_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let example = repo().join("python/example_detector.py");
    let o =
        run(&out, &format!("[python3, {}]", example.display()), &["--set", "output.points=true"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dets = perception::eval::read_detections(&out.join("detections.jsonl")).unwrap();
    let frames: Vec<serde_json::Value> =
        std::fs::read_to_string(out.join("run/t-junction/frames.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
    assert!(frames.len() >= 15, "{}", frames.len());
    assert_eq!(dets.len(), frames.len());
    let mut boxes = 0;
    for (d, f) in dets.iter().zip(&frames) {
        assert_eq!(d.frame, f["frame"].as_u64().unwrap());
        // One box per object the ego's points hit, at those points' centroid: what the child
        // computed from the PCD the loop wrote for it.
        let pcd = out.join("run/t-junction").join(f["agents"][0]["pcd"].as_str().unwrap());
        let points = sim::dataset::pcd::decode(&std::fs::read(pcd).unwrap()).unwrap();
        let mut by_object = std::collections::BTreeMap::<u32, Vec<[f32; 3]>>::new();
        for p in points.iter().filter(|p| p.object > 0) {
            by_object.entry(p.object).or_default().push(p.xyz);
        }
        assert_eq!(d.boxes.len(), by_object.len(), "frame {}", d.frame);
        for (b, pts) in d.boxes.iter().zip(by_object.values()) {
            let cx = pts.iter().map(|p| p[0] as f64).sum::<f64>() / pts.len() as f64;
            assert!((b.x - cx).abs() < 1e-4, "frame {}: {} vs {cx}", d.frame, b.x);
        }
        boxes += d.boxes.len();
    }
    assert!(boxes > 10, "{boxes}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["model"], "external");
    assert_eq!(m["complete"], true);
}

/// A child script with `body` run per input line (after `n` lines have been answered well).
fn faulty(dir: &Path, name: &str, body: &str) -> String {
    let script = dir.join(format!("{name}.py"));
    std::fs::write(
        &script,
        format!(
            "import json, sys, time\nfor n, line in enumerate(sys.stdin):\n    f = json.loads(line)\n    if n >= 2:\n        {body}\n    print(json.dumps({{'frame': f['frame'], 'boxes': [], 'scores': []}}), flush=True)\n"
        ),
    )
    .unwrap();
    format!("[python3, {}]", script.display())
}

#[test]
fn a_crash_a_hang_or_garbage_names_the_frame_and_keeps_the_frames_before() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("crash", "sys.exit(3)", "exited"),
        ("hang", "time.sleep(30)", "no reply within"),
        ("garbage", "print('hello', flush=True); continue", "not a detections line"),
    ];
    for (name, body, says) in cases {
        let out = dir.path().join(name);
        let o = run(&out, &faulty(dir.path(), name, body), &["--set", "perception.timeout=1.5"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(says) && err.contains("frame "), "{name}: {err}");
        let kept = perception::eval::read_detections(&out.join("detections.jsonl")).unwrap();
        assert_eq!(kept.len(), 2, "{name}: the two frames answered are kept");
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        assert_eq!(m["complete"], false, "{name}");
    }
}

/// Whether process `pid` still runs (a zombie waiting for its reaper does not).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .is_ok_and(|s| !s.lines().any(|l| l.starts_with("State:") && l.contains('Z')))
}

/// `kill -9` of tacood takes its child along (no orphan keeps running).
#[test]
fn the_child_dies_with_tacood_even_on_kill_9() {
    let dir = tempfile::tempdir().unwrap();
    let pid_file = dir.path().join("child.pid");
    let script = dir.path().join("sleeper.py");
    std::fs::write(
        &script,
        format!(
            // It never reads its input: the end of its stdin cannot stop it, only its parent's death.
            "import os, time\nopen({:?}, 'w').write(str(os.getpid()))\ntime.sleep(600)\n",
            pid_file.display().to_string()
        ),
    )
    .unwrap();
    let sc = repo().join("scenarios/t-junction.yaml");
    let out = dir.path().join("run");
    // `kill -9` cannot be caught: the work folders it leaves stay in the test's own folder.
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let mut tacood = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .env("TMPDIR", &tmp)
        .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .args(["--set", "warmup=8", "--set", "duration=10", "--set", "perception.model=external"])
        .args(["--set", &format!("perception.command=[python3, {}]", script.display())])
        .args(["--set", "perception.timeout=600"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    let child = loop {
        if let Some(pid) =
            std::fs::read_to_string(&pid_file).ok().and_then(|s| s.trim().parse().ok())
        {
            break pid;
        }
        assert!(started.elapsed().as_secs() < 120, "the child never started");
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    assert!(alive(child));
    tacood.kill().unwrap(); // SIGKILL
    tacood.wait().unwrap();
    let killed = std::time::Instant::now();
    while alive(child) {
        assert!(killed.elapsed().as_secs() < 10, "the child {child} outlived tacood");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}
