//! `tacood run` end to end on a small real scenario: SUMO, LiDAR frames, reference detectors,
//! scoring; and `tacood eval` re-scoring what `run` wrote.

use std::path::Path;
use std::process::Command;

fn tacood<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_tacood")).args(args).output().unwrap();
    assert!(out.status.success(), "tacood {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `tacood run` of the intersection's seconds 15 to 20 into `out`, quietly, with `extra`.
fn short_run(out: &Path, extra: &[&str]) -> Vec<String> {
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/intersection.yaml");
    let (sc, out) = (sc.display().to_string(), out.display().to_string());
    let args = ["run", &sc, "--out", &out, "--quiet", "--set", "warmup=15", "--set", "duration=20"];
    args.iter().chain(extra).map(|s| s.to_string()).collect()
}

fn metrics(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap()
}

#[test]
fn oracles_bound_the_time_alignment_problem_and_eval_rescores_identically() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let common = short_run(&out, &["--set", "communication.latency=0.1"]);
    let common: Vec<&str> = common.iter().map(String::as_str).collect();
    let mut ap7 = std::collections::BTreeMap::new();
    for model in ["oracle-aligned", "oracle-observed", "oracle-extrapolated"] {
        let setting = format!("perception.model={model}");
        let stdout = tacood(&[&common[..], &["--set", &setting]].concat());
        let m = metrics(&out);
        assert_eq!(m["model"], model);
        assert!(m["num_gt"].as_u64().unwrap() > 20, "too few objects to mean anything: {m}");
        ap7.insert(model, m["AP@0.7"].as_f64().unwrap());
        if model != "oracle-aligned" {
            assert!(
                stdout.contains("reused"),
                "the frames of an identical scenario were not reused: {stdout}"
            );
        }
    }
    assert_eq!(ap7["oracle-aligned"], 100.0);
    // Ignoring sub-frame time costs AP at 0.7; a perfect constant-velocity model recovers it.
    assert!(ap7["oracle-observed"] < 90.0, "{ap7:?}");
    assert!(ap7["oracle-extrapolated"] > ap7["oracle-observed"] + 10.0, "{ap7:?}");

    // Re-scoring the last detections with `tacood eval` gives the same numbers.
    let data = out.join("run/intersection");
    let again = dir.path().join("again");
    tacood(&[
        "eval",
        "--data",
        data.to_str().unwrap(),
        "--detections",
        out.join("detections.jsonl").to_str().unwrap(),
        "--range=-51.2,-51.2,-3,51.2,51.2,1",
        "--out",
        again.to_str().unwrap(),
    ]);
    let (a, b) = (metrics(&out), metrics(&again));
    for k in ["AP@0.3", "AP@0.5", "AP@0.7", "num_gt", "num_pred"] {
        assert_eq!(a[k], b[k], "{k}");
    }
    assert!(out.join("pr_curve.png").is_file() && out.join("trajectories.csv").is_file());
}

/// The trained single-frame detector in the loop, from the shipped weights: it writes
/// detections for every frame and scores them. The bound is what the shipped model reaches on
/// this short window with a margin (results/single_frame/README.md), far above an untrained
/// head (which scores nothing above 0.5).
#[test]
fn the_shipped_single_frame_detector_runs_in_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let stdout = tacood(&short_run(&out, &["--set", "perception.model=single-frame"]));
    assert!(stdout.contains("SingleFrame"), "{stdout}");
    let m = metrics(&out);
    assert_eq!(m["model"], "single-frame");
    assert_eq!(m["classes"], "vehicle");
    let dets = std::fs::read_to_string(out.join("detections.jsonl")).unwrap();
    assert_eq!(dets.lines().count() as u64, m["num_frames"].as_u64().unwrap());
    let ap5 = m["AP@0.5"].as_f64().unwrap();
    assert!(ap5 >= SHIPPED_AP50_BOUND, "AP@0.5 {ap5} below {SHIPPED_AP50_BOUND}: {m}");
}

/// AP@0.5 of the shipped weights on the window above (77.8 at step 16000), less a margin.
const SHIPPED_AP50_BOUND: f64 = 70.0;
