//! `tacood test`: a regression suite.

use super::BadInput;
use std::path::PathBuf;
use std::sync::Mutex;

/// Run a regression suite: each case (a scenario with overrides) as its own `tacood run` into
/// `DIR/<case>/`, `--jobs` at a time, then its expectations on the run's metrics.json
/// (`AP@0.7 >= 60`, `safety.collisions == 0`, ...). Prints a pass/fail table naming each failed
/// expectation with the measured value, writes JUnit XML with `--junit`; exits 1 when an
/// expectation fails, 2 when the suite itself is invalid.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Suite YAML file (e.g. scenarios/suites/small-intersections.yaml).
    pub suite: PathBuf,
    /// Output folder (one sub-folder per case).
    #[arg(long, default_value = "out/suite")]
    pub out: PathBuf,
    /// Cases at a time.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Seconds a case may take.
    #[arg(long, default_value_t = 1800.0)]
    pub timeout: f64,
    /// Only these cases (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Also write the verdicts as JUnit XML here.
    #[arg(long)]
    pub junit: Option<PathBuf>,
}

/// A failed expectation (exit code 1).
#[derive(Debug, thiserror::Error)]
#[error("{0} of {1} cases failed an expectation")]
pub struct SuiteFailed(pub usize, pub usize);

pub fn main(a: Args) -> anyhow::Result<()> {
    let cases = tacood::suite::load(&a.suite).map_err(|e| BadInput(e.to_string()))?;
    if let Some(unknown) = a.only.iter().find(|n| !cases.iter().any(|c| &c.name == *n)) {
        return Err(BadInput(format!(
            "--only: no case named `{unknown}` in {}",
            a.suite.display()
        ))
        .into());
    }
    if a.jobs == 0 || !(a.timeout.is_finite() && a.timeout > 0.0) {
        return Err(BadInput(
            "--jobs must be >= 1 and --timeout a positive number of seconds".into(),
        )
        .into());
    }
    let cases: Vec<_> =
        cases.into_iter().filter(|c| a.only.is_empty() || a.only.contains(&c.name)).collect();
    let exe = std::env::current_exe()?;
    let results = Mutex::new(Vec::new());
    let queue = Mutex::new(cases.iter());
    std::thread::scope(|s| {
        for _ in 0..a.jobs.min(cases.len().max(1)) {
            s.spawn(|| loop {
                let Some(c) = queue.lock().expect("queue").next() else { break };
                let dir = a.out.join(&c.name);
                let r =
                    tacood::sweep::run_process(&exe, &c.scenario, &c.overrides, &dir, a.timeout);
                let (status, secs) =
                    r.map_or(("failed".to_string(), 0.0), |r| (r.status, r.seconds));
                let metrics = std::fs::read_to_string(dir.join("metrics.json"))
                    .ok()
                    .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                    .map(|v| {
                        let mut m = std::collections::BTreeMap::new();
                        tacood::sweep::scalars(&v, "", &mut m);
                        m
                    });
                let verdicts = tacood::suite::judge(c, &status, metrics.as_ref());
                results.lock().expect("results").push((c.name.clone(), status, secs, verdicts));
            });
        }
    });
    let mut results = results.into_inner().expect("results");
    let order = |n: &str| cases.iter().position(|c| c.name == n);
    results.sort_by_key(|r| order(&r.0));
    println!("| case | run | expectation | measured | verdict |\n|---|---|---|---|---|");
    for (name, status, _, verdicts) in &results {
        for v in verdicts {
            let m = if v.measured.is_empty() { "missing" } else { &v.measured };
            println!(
                "| {name} | {status} | {} | {m} | {} |",
                v.expectation,
                if v.pass { "pass" } else { "FAIL" }
            );
        }
    }
    if let Some(path) = &a.junit {
        let name =
            a.suite.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        sim::export::atomic_write(path, tacood::suite::junit(&name, &results).as_bytes())?;
    }
    let failed = results.iter().filter(|r| r.3.iter().any(|v| !v.pass)).count();
    if failed > 0 {
        return Err(SuiteFailed(failed, results.len()).into());
    }
    println!("{} cases passed", results.len());
    Ok(())
}
