//! The readers' fuzz harnesses (`sim::fuzzing`), each run briefly on seeded mutations of the
//! seed inputs in `fuzz/seeds/<target>/` (the corpus `fuzz/` starts from): a panic fails.
//! The long runs, with coverage guidance, are cargo-fuzz's (results/fuzz/README.md).

use crate::support::repo;
use sim::fuzzing;

/// The seed inputs of a target.
pub fn seeds(target: &str) -> Vec<Vec<u8>> {
    let dir = repo(&format!("fuzz/seeds/{target}"));
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let seeds: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    assert!(!seeds.is_empty(), "no seeds in {}", dir.display());
    seeds
}

#[test]
fn scenario_yaml() {
    fuzzing::seeded_run(fuzzing::scenario_yaml, &seeds("scenario_yaml"), 1500, 1);
}

#[test]
fn set_override() {
    fuzzing::seeded_run(fuzzing::set_override, &seeds("set_override"), 1500, 2);
}

#[test]
fn pcd() {
    fuzzing::seeded_run(fuzzing::pcd, &seeds("pcd"), 4000, 3);
}

#[test]
fn frames_jsonl() {
    fuzzing::seeded_run(fuzzing::frames_jsonl, &seeds("frames_jsonl"), 3000, 4);
}

#[test]
fn trajectories_csv() {
    fuzzing::seeded_run(fuzzing::trajectories_csv, &seeds("trajectories_csv"), 4000, 5);
}
