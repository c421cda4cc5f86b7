//! End to end: `tacood train` on the tiny synthetic config: trains, writes its outputs, resumes,
//! refuses to overwrite a run, and reports bad configs as bad input.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tiny() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("perception/config/first_detector_tiny.yaml")
}

fn train(config: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tacood"))
        .arg("train")
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn trains_resumes_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = train(&tiny(), &out, &["--steps", "6"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("held-out AP@0.5"), "{stdout}");
    let log = std::fs::read_to_string(out.join("train_log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 6);
    assert!(out.join("checkpoints/step-000006/params.safetensors").exists());

    // A longer run resumes from step 6 and logs only the new steps after the old ones.
    let more = train(&tiny(), &out, &["--steps", "9", "--resume"]);
    assert!(more.status.success(), "{}", String::from_utf8_lossy(&more.stderr));
    assert!(String::from_utf8_lossy(&more.stdout).contains("resumed from step 6"));
    let steps: Vec<String> = std::fs::read_to_string(out.join("train_log.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect();
    assert_eq!(steps, (1..=9).map(|s| s.to_string()).collect::<Vec<_>>());

    let again = train(&tiny(), &out, &[]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
}

#[test]
fn a_misspelt_field_is_bad_input_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(tiny()).unwrap().replace("hidden: 16", "hiden: 16");
    let cfg = dir.path().join("bad.yaml");
    std::fs::write(&cfg, text).unwrap();
    let run = train(&cfg, &dir.path().join("run"), &[]);
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("bad.yaml") && err.contains("hiden"), "{err}");
    // A negative regression-group weight, and a trainable prefix that names no parameter.
    let tiny_text = std::fs::read_to_string(tiny()).unwrap();
    for (edit, want) in [
        ("loss:\n  group_weights: { center: -2.0 }\n", "loss.group_weights.center"),
        ("", "train.trainable: `hed.`"),
    ] {
        let mut text = format!("{edit}{tiny_text}");
        if edit.is_empty() {
            text =
                text.replace("  checkpoint_every: 5", "  checkpoint_every: 5\n  trainable: [hed.]");
        }
        std::fs::write(&cfg, text).unwrap();
        let run = train(&cfg, &dir.path().join("run2"), &[]);
        assert_eq!(run.status.code(), Some(2));
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains("bad.yaml") && err.contains(want), "{err}");
    }
}

/// Held-out detections keep the dataset's frame numbers, so `tacood eval` on the same folder
/// reproduces the held-out score of `tacood train` (the same metrics.json, key for key).
#[test]
fn held_out_detections_rescore_with_eval() {
    let dir = tempfile::tempdir().unwrap();
    let (data, out) = trained_on_the_busy_dataset(dir.path());
    let first = sim::export::read_frames(&data).unwrap()[0].frame;
    assert!(first > 0, "the busy dataset starts after its warm-up");

    let dets = std::fs::read_to_string(out.join("detections.jsonl")).unwrap();
    let numbers: Vec<u64> = dets
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["frame"].as_u64().unwrap())
        .collect();
    let want: Vec<u64> = sim::export::read_frames(&data).unwrap().iter().map(|r| r.frame).collect();
    assert_eq!(numbers, want);

    let rescored = dir.path().join("eval");
    let ev = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["eval", "--data"])
        .arg(&data)
        .arg("--detections")
        .arg(out.join("detections.jsonl"))
        .args(["--range", "-12.8,-12.8,-3,12.8,12.8,1", "--score-threshold", "0", "--out"])
        .arg(&rescored)
        .output()
        .unwrap();
    assert!(ev.status.success(), "{}", String::from_utf8_lossy(&ev.stderr));
    let read = |p: PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (mut a, mut b) = (read(out.join("metrics.json")), read(rescored.join("metrics.json")));
    assert!(a["num_pred"].as_u64().unwrap() > 0 && a["num_gt"].as_u64().unwrap() > 0, "{a}");
    // The configs differ only in how the range was written (the grid's f32 against the flag's
    // decimals).
    let (ra, rb) = (a["config"]["range"].take(), b["config"]["range"].take());
    for (x, y) in ra.as_array().unwrap().iter().zip(rb.as_array().unwrap()) {
        assert!((x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < 1e-6, "{ra} vs {rb}");
    }
    assert_eq!(a, b);
}

/// `tacood detect` runs trained weights (here a training checkpoint) over a dataset's ego
/// frames: one line per frame, in the dataset's numbers, the same as the run's own held-out
/// detections; weights that do not exist are bad input.
#[test]
fn detect_writes_one_line_per_frame_from_a_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let (data, out) = trained_on_the_busy_dataset(dir.path());

    let dets = dir.path().join("dets.jsonl");
    let run = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["detect", "--data"])
        .arg(&data)
        .arg("--weights")
        .arg(out.join("checkpoints/step-000002"))
        .arg("--out")
        .arg(&dets)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let ours = std::fs::read_to_string(&dets).unwrap();
    assert_eq!(ours, std::fs::read_to_string(out.join("detections.jsonl")).unwrap());
    assert_eq!(ours.lines().count(), sim::export::read_frames(&data).unwrap().len());

    let bad = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["detect", "--data"])
        .arg(&data)
        .args(["--weights", "nowhere.safetensors"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("nowhere"));
}

/// The busy dataset written under `dir` (no SUMO), and the tiny model trained on it for two
/// steps into `dir/run`, keeping every box (an untrained model scores low): (data, run).
fn trained_on_the_busy_dataset(dir: &Path) -> (PathBuf, PathBuf) {
    use crate::support::*;
    let sc = busy_scenario(dir, &[]);
    let store = store_of(&busy_objects(), 10.0);
    let opts = dataset_opts();
    let data = sim::dataset::write(&sc, &store, &busy_world(), &dir.join("d"), &opts).unwrap().dir;
    let text = std::fs::read_to_string(tiny()).unwrap();
    let cut = text.find("data:").unwrap();
    let folder = data.display();
    let cfg = format!(
        "{}data:\n  source: generated\n  train: [{folder}]\n  val: [{folder}]\n  augment: false\n\
         inference:\n  score_threshold: 0.0\n  iou_threshold: 0.1\n  max_boxes: 500\n",
        &text[..cut]
    );
    let cfg_path = dir.join("gen.yaml");
    std::fs::write(&cfg_path, cfg).unwrap();
    let out = dir.join("run");
    let run = train(&cfg_path, &out, &["--steps", "2"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    (data, out)
}
