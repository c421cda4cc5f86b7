//! `tacood sweep`: a small grid x seeds over the T-junction, listed, run as separate processes,
//! tabulated, and resumed without re-running what is complete.

use std::path::Path;
use std::process::{Command, Output};

fn tacood(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tacood")).args(args).output().unwrap()
}

#[test]
fn a_sweep_lists_runs_tabulates_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/t-junction.yaml");
    let file = dir.path().join("sweep.yaml");
    std::fs::write(
        &file,
        format!(
            "base: {}\nset: {{warmup: 8, duration: 10}}\ngrid: {{perception.model: [oracle-aligned, oracle-observed]}}\nseeds: [1, 2]\nplots: [{{metric: mean_center_error, x: perception.model}}]\n",
            base.display()
        ),
    )
    .unwrap();
    let f = file.to_str().unwrap();
    let listed = tacood(&["sweep", f, "--list"]);
    assert!(listed.status.success(), "{}", String::from_utf8_lossy(&listed.stderr));
    let lines: Vec<String> =
        String::from_utf8_lossy(&listed.stdout).lines().map(str::to_string).collect();
    assert_eq!(lines.len(), 4, "{lines:?}");
    assert!(lines[3].starts_with("3\t003-perception.model=oracle-observed_seed=2"), "{lines:?}");
    // A shard holds the runs with index = K mod N.
    let shard = tacood(&["sweep", f, "--list", "--shard", "1/2"]);
    let shard: Vec<String> =
        String::from_utf8_lossy(&shard.stdout).lines().map(str::to_string).collect();
    assert_eq!(shard.len(), 2);
    assert!(shard[0].starts_with("1\t") && shard[1].starts_with("3\t"), "{shard:?}");

    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let ran = tacood(&["sweep", f, "--out", o, "--jobs", "2", "--quiet"]);
    assert!(ran.status.success(), "{}", String::from_utf8_lossy(&ran.stderr));
    let csv = std::fs::read_to_string(out.join("table.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 5, "{csv}");
    let col = |name: &str| {
        rows[0].iter().position(|c| *c == name).unwrap_or_else(|| panic!("{name}: {csv}"))
    };
    let (model, status, centre, seed) =
        (col("perception.model"), col("status"), col("mean_center_error"), col("seed"));
    for r in &rows[1..] {
        assert_eq!(r[status], "ok", "{csv}");
        // Each run's own metrics: the aligned oracle is exact, the observed one lags.
        let error: f64 = r[centre].parse().unwrap();
        if r[model] == "oracle-aligned" {
            assert_eq!(error, 0.0);
        } else {
            assert!(error > 0.1, "{csv}");
        }
    }
    assert_eq!(rows[1][seed], "1");
    assert_eq!(rows[2][seed], "2");
    assert!(std::fs::read_to_string(out.join("table.md")).unwrap().contains("| oracle-observed |"));
    // Over seeds: one summary row per model, two runs each; the plot is a PNG.
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| oracle-aligned | 2 | 100.000 ± 0.000 |"), "{summary}");
    let png = std::fs::read(out.join("plot-mean_center_error-perception.model.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    // The same sweep as two shards (separate processes) collected into one table: the same
    // runs and results as the unsharded table.
    let sharded = dir.path().join("sharded");
    let so = sharded.to_str().unwrap();
    for k in ["0/2", "1/2"] {
        let r = tacood(&["sweep", f, "--out", so, "--shard", k, "--quiet"]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let r = tacood(&["sweep", f, "--out", so, "--collect", "--quiet"]);
    assert!(r.status.success());
    let merged = std::fs::read_to_string(sharded.join("table.csv")).unwrap();
    let keep = |table: &str| -> Vec<Vec<String>> {
        let rows: Vec<Vec<&str>> = table.lines().map(|l| l.split(',').collect()).collect();
        let cols: Vec<usize> = [
            "index",
            "perception.model",
            "seed",
            "status",
            "AP@0.5",
            "AP@0.7",
            "mean_center_error",
            "num_gt",
        ]
        .iter()
        .map(|c| rows[0].iter().position(|h| h == c).unwrap())
        .collect();
        rows.iter().map(|r| cols.iter().map(|&i| r[i].to_string()).collect()).collect()
    };
    assert_eq!(keep(&merged), keep(&csv));
    // Again: every run is complete, nothing runs.
    let again = tacood(&["sweep", f, "--out", o, "--quiet"]);
    assert!(String::from_utf8_lossy(&again.stdout).contains("(0 to do, 4 complete)"));
    // A value the scenario refuses stops the sweep before anything runs, naming file and axis.
    std::fs::write(
        &file,
        format!("base: {}\ngrid: {{communication.latency: [0.1, -1]}}\n", base.display()),
    )
    .unwrap();
    let bad = tacood(&["sweep", f, "--out", dir.path().join("bad").to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("sweep.yaml") && err.contains("communication.latency"), "{err}");
    assert!(!dir.path().join("bad").exists());
}
