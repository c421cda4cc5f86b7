//! The readers' fuzz harnesses: each takes arbitrary bytes and must answer with a value or a
//! clear error, never a panic, and what it accepts must survive its writer's round trip.
//! `fuzz/` (cargo-fuzz, nightly) runs them under libFuzzer; `seeded_run` runs a short
//! deterministic mutation loop of each in the normal test suite (`tests/fuzz_seeded.rs`).

use crate::scenario::Scenario;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

/// The shipped scenarios' folder: fuzzed scenarios are read as if they were a file in it, so
/// their relative paths reach real networks and route files.
pub fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// The default scenario's text, the base of the `--set` harness.
pub const INTERSECTION_YAML: &str = include_str!("../../scenarios/intersection.yaml");

/// A scenario file's text (`Scenario::from_str`, validation included).
pub fn scenario_yaml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(sc) = Scenario::from_str(text, &scenarios_dir().join("fuzzed.yaml"), &[]) {
        // What `check --out` writes must load again.
        let again = sc.resolved_yaml();
        Scenario::from_str(&again, &scenarios_dir().join("resolved.yaml"), &[])
            .unwrap_or_else(|e| panic!("a resolved scenario does not load again: {e}\n{again}"));
    }
}

/// `--set` overrides (one per line, at most 8) on the default scenario.
pub fn set_override(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let overrides: Vec<String> = text.lines().take(8).map(str::to_string).collect();
    let file = scenarios_dir().join("intersection.yaml");
    let _ = Scenario::from_str(INTERSECTION_YAML, &file, &overrides);
}

/// A PCD (`dataset::pcd::decode`); what decodes encodes to a file that decodes to the same.
pub fn pcd(data: &[u8]) {
    if let Ok(points) = crate::dataset::pcd::decode(data) {
        let bytes = crate::dataset::pcd::encode(&points);
        let back = crate::dataset::pcd::decode(&bytes).expect("an encoded PCD decodes");
        assert_eq!(crate::dataset::pcd::encode(&back), bytes, "PCD round trip");
    }
}

/// `frames.jsonl` text (`jsonl::parse_text` of frame records); what parses round-trips.
pub fn frames_jsonl(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = Path::new("frames.jsonl");
    type Frames = Vec<(usize, crate::frames::FrameRecord)>;
    if let Ok(frames) = crate::jsonl::parse_text::<crate::frames::FrameRecord>(path, text) {
        let again = crate::jsonl::to_string(frames.iter().map(|(_, f)| f));
        let back: Frames = crate::jsonl::parse_text(path, &again).expect("written frames parse");
        assert!(back.iter().map(|b| &b.1).eq(frames.iter().map(|f| &f.1)), "frames round trip");
    }
}

/// `trajectories.csv` text (`export::parse_trajectories_csv`); what parses round-trips.
pub fn trajectories_csv(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = Path::new("trajectories.csv");
    if let Ok(store) = crate::export::parse_trajectories_csv(text, path) {
        let again = crate::export::trajectories_csv(&store);
        let back = crate::export::parse_trajectories_csv(&again, path)
            .unwrap_or_else(|e| panic!("written trajectories do not parse: {e}\n{again}"));
        assert_eq!(crate::export::trajectories_csv(&back), again, "trajectories round trip");
    }
}

/// Tokens a mutation splices in: the values readers trip over.
const TOKENS: &[&str] = &[
    ".nan",
    ".inf",
    "-.inf",
    "NaN",
    "1e308",
    "1e400",
    "-1",
    "0",
    "4294967296",
    "18446744073709551616",
    "-0",
    "[",
    "]",
    "{",
    "}",
    ":",
    ",",
    "\"",
    "\n",
    "=",
    ".",
    "0.",
    "null",
    "true",
    "~",
    "*a",
    "&a",
    "!!binary",
    "- ",
    "POINTS 99999999999\n",
    "DATA binary\n",
    "\u{feff}",
    "\u{0}",
];

/// Run `target` on `iterations` mutations of `seeds` (and on each seed itself), deterministic
/// for `rng_seed`: the short fuzz run of the normal test suite.
pub fn seeded_run(target: fn(&[u8]), seeds: &[Vec<u8>], iterations: usize, rng_seed: u64) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(rng_seed);
    for s in seeds {
        target(s);
    }
    for _ in 0..iterations {
        let mut input = seeds[rng.random_range(0..seeds.len())].clone();
        for _ in 0..rng.random_range(1..=4) {
            mutate(&mut input, &mut rng);
        }
        target(&input);
    }
}

fn mutate(input: &mut Vec<u8>, rng: &mut impl Rng) {
    let len = input.len();
    let at = if len == 0 { 0 } else { rng.random_range(0..len) };
    match rng.random_range(0..6) {
        0 if len > 0 => input[at] ^= 1 << rng.random_range(0..8),
        1 if len > 0 => input[at] = rng.random(),
        2 if len > 0 => {
            let end = (at + rng.random_range(1..=16)).min(len);
            input.drain(at..end);
        }
        3 if len > 0 => {
            let end = (at + rng.random_range(1..=64)).min(len);
            let copy = input[at..end].to_vec();
            let to = rng.random_range(0..=len);
            input.splice(to..to, copy);
        }
        4 if len > 0 => input.truncate(at),
        _ => {
            let token = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
            input.splice(at..at, token.iter().copied());
        }
    }
}
