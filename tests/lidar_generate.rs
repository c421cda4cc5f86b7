//! `tacood generate` end to end on the default scenario (real SUMO, the wheel's meshes).

use std::path::Path;
use std::process::Command;

fn tacood(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tacood")).args(args).output().unwrap()
}

#[test]
fn generate_writes_the_dataset_renders_and_refuses_a_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/intersection.yaml");
    let sc = sc.to_str().unwrap();
    let args = [
        "generate", sc, "--out", out, "--split", "val", "--render", "--quiet",
        "--set", "warmup=11.0", "--set", "duration=11.35", "--set", "ground_truth.aligned=scan_mid",
    ];
    let r = tacood(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let d = dir.path().join("val/intersection");
    let text = std::fs::read_to_string(d.join("frames.jsonl")).unwrap();
    let frames: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert!(frames.len() >= 2, "{} frames", frames.len());
    for f in &frames {
        assert_eq!(f["aligned"], "scan_mid");
        let a0 = &f["agents"][0];
        let mid = 0.5 * (a0["scan_start"].as_f64().unwrap() + a0["scan_end"].as_f64().unwrap());
        assert!((f["t_aligned"].as_f64().unwrap() - mid).abs() < 1e-9);
        assert!(f["agents"].as_array().unwrap().len() >= 2, "cooperators contribute");
        for a in f["agents"].as_array().unwrap() {
            let pcd = std::fs::read(d.join(a["pcd"].as_str().unwrap())).unwrap();
            let pts = sim::dataset::pcd::decode(&pcd).unwrap();
            assert_eq!(pts.len() as u64, a["num_points"].as_u64().unwrap());
            assert!(pts.len() > 50_000);
        }
        let frame = f["frame"].as_i64().unwrap();
        assert!(d.join(format!("render/{frame:06}_fused.png")).is_file());
        assert!(d.join(format!("render/{frame:06}_cav1.png")).is_file());
        // Objects carry points (meshes and the generated buildings are in the world).
        assert!(f["objects"].as_array().unwrap().iter().any(|o| o["observed"].as_array().unwrap().iter().any(|ob| ob["num_points"].as_u64().unwrap() > 0)));
    }
    for f in ["scenario.yaml", "trajectories.csv"] {
        assert!(d.join(f).is_file());
    }
    let again = tacood(&args);
    assert_eq!(again.status.code(), Some(2));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("already holds a complete dataset"), "{err}");
}
