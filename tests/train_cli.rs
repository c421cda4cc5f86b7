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
}
