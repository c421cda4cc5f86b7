//! End to end: `tacood eval` on a tiny hand-written dataset and detections file.

use std::path::Path;
use std::process::Command;

const FRAMES: &str = r#"{"frame":0,"t_aligned":0.1,"aligned":"scan_end","ego":"cav0","ego_pose_aligned":[0,0,2,0,0,0],"agents":[],"objects":[{"id":1,"name":"ego","class":"car","is_ego":true,"box_aligned":[0,0,0,4,2,1.5,0],"box_aligned_ego":[0,0,-1,4,2,1.5,0],"velocity":[10,0],"velocity_ego":[10,0],"observed":[]},{"id":2,"name":"a","class":"car","is_ego":false,"box_aligned":[10,0,0,4.5,1.9,1.6,0.2],"box_aligned_ego":[10,0,-1,4.5,1.9,1.6,0.2],"velocity":[12,0],"velocity_ego":[12,0],"observed":[]}]}
{"frame":1,"t_aligned":0.2,"aligned":"scan_end","ego":"cav0","ego_pose_aligned":[0,0,2,0,0,0],"agents":[],"objects":[{"id":1,"name":"ego","class":"car","is_ego":true,"box_aligned":[1,0,0,4,2,1.5,0],"box_aligned_ego":[0,0,-1,4,2,1.5,0],"velocity":[10,0],"velocity_ego":[10,0],"observed":[]},{"id":2,"name":"a","class":"car","is_ego":false,"box_aligned":[11,0,0,4.5,1.9,1.6,0.2],"box_aligned_ego":[10.2,0,-1,4.5,1.9,1.6,0.2],"velocity":[12,0],"velocity_ego":[12,0],"observed":[]},{"id":3,"name":"b","class":"car","is_ego":false,"box_aligned":[-5,8,0,4,1.8,1.5,1.57],"box_aligned_ego":[-6,8,-1,4,1.8,1.5,1.57],"velocity":[0,0],"velocity_ego":[0,0],"observed":[]}]}
"#;

const DETECTIONS: &str = r#"{"frame":0,"boxes":[[10,0,-1,4.5,1.9,1.6,0.2]],"scores":[0.9]}
{"frame":1,"boxes":[[10.2,0,-1,4.5,1.9,1.6,0.2],[-6,8,-1,4,1.8,1.5,1.57]],"scores":[0.8,0.7]}
"#;

fn eval(data: &Path, detections: &Path, out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["eval", "--data"])
        .arg(data)
        .arg("--detections")
        .arg(detections)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn detections_equal_to_ground_truth_score_100() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("frames.jsonl"), FRAMES).unwrap();
    let dets = dir.path().join("detections.jsonl");
    std::fs::write(&dets, DETECTIONS).unwrap();
    let out = dir.path().join("scores");
    let run = eval(dir.path(), &dets, &out);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["AP@0.5"], 100.0);
    assert_eq!(m["AP@0.7"], 100.0);
    assert_eq!(m["AP@0.5/fast"], 100.0);
    assert_eq!(m["AP@0.5/static"], 100.0);
    assert!(m["AP@0.5/slow"].is_null(), "no slow objects: AP undefined");
    assert_eq!(
        (m["num_gt"].as_u64(), m["num_pred"].as_u64()),
        (Some(3), Some(3)),
        "the ego carrier is not scored"
    );
    assert_eq!(m["mean_center_error"], 0.0);
    let png = std::fs::read(out.join("pr_curve.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
}

#[test]
fn corrupt_input_exits_2_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("frames.jsonl"), FRAMES).unwrap();
    let dets = dir.path().join("detections.jsonl");
    std::fs::write(&dets, format!("{}{{\"frame\":2,\"boxes\":[[1,2]", DETECTIONS)).unwrap();
    let run = eval(dir.path(), &dets, dir.path());
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("detections.jsonl:3:"), "{err}");
    assert!(!dir.path().join("metrics.json").exists());

    std::fs::write(&dets, DETECTIONS).unwrap();
    let run = eval(&dir.path().join("nowhere"), &dets, dir.path());
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("nowhere"));
}
