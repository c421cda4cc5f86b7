//! `tacood run` on highway-env's merge (cars at about 30 m/s): frames, ground truth, scoring and
//! the ACC as on SUMO; the same seed writes the same bytes; latency costs alignment at speed.

use std::path::Path;
use std::process::Command;

fn run(out: &Path, extra: &[&str]) -> serde_json::Value {
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/merge.yaml");
    let mut args: Vec<String> =
        ["run", &sc.display().to_string(), "--out", &out.display().to_string(), "--quiet"]
            .iter()
            .map(|s| s.to_string())
            .collect();
    for s in ["duration=4", "warmup=2", "lidar.defaults.azimuth_steps=720"].iter().chain(extra) {
        args.push("--set".into());
        args.push(s.to_string());
    }
    let o = Command::new(env!("CARGO_BIN_EXE_tacood")).args(&args).output().unwrap();
    assert!(o.status.success(), "tacood {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

#[test]
fn a_highway_env_merge_runs_scores_and_repeats_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (dir.path().join("a"), dir.path().join("b"), dir.path().join("c"));
    let m = run(&a, &[]);
    assert!(m["num_gt"].as_u64().unwrap() >= 20, "{m}");
    assert_eq!(m["AP@0.7"].as_f64(), Some(100.0), "{m}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["objects"], 5, "{summary}");
    // Same seed: the same trajectories and frames, byte for byte.
    run(&b, &[]);
    for f in ["trajectories.csv", "run/merge/frames.jsonl", "detections.jsonl"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    // At 30 m/s, 100 ms of latency is 3 m: the observed boxes miss the aligned ones.
    let late = run(&c, &["perception.model=oracle-observed", "communication.latency=0.1"]);
    assert!(late["AP@0.7"].as_f64().unwrap() < 90.0, "{late}");
}
