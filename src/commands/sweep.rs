//! `tacood sweep`: run a sweep file's runs as separate processes and tabulate them.

use super::BadInput;
use std::path::PathBuf;
use std::sync::Mutex;
use tacood::sweep::{RunResult, Sweep};

/// Run every run of a sweep (a base scenario, `set` overrides, `grid` / `zip` axes over dotted
/// keys, `seeds`) as its own `tacood run` into `DIR/runs/<index>-<values>/`, `--jobs` at a
/// time, then write `DIR/table.csv` and `DIR/table.md` (index, axes, seed, status, every scalar
/// of each run's metrics.json), `DIR/summary.md` (per combination of axis values: mean and
/// spread over seeds) and the sweep file's `plots` (`plot-<metric>-<x>.png`). A run is complete when its `result.json` is written (last,
/// atomically): a re-run skips complete runs with status `ok` and retries the others; a run
/// that fails or exceeds `--timeout` is recorded with its status and log (`log.txt`) and does
/// not stop the sweep.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Sweep YAML file.
    pub sweep: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the expanded run list (index, folder, overrides) and stop.
    #[arg(long)]
    pub list: bool,
    /// Runs at a time (each is one process; SUMO runs one simulation per process).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Seconds a run may take before it is killed and recorded as `timeout`.
    #[arg(long, default_value_t = 3600.0)]
    pub timeout: f64,
    /// `K/N`: only the runs whose index is K mod N (for a scheduler's job array).
    #[arg(long)]
    pub shard: Option<String>,
    /// Only write the tables and plots from the runs already in `--out` (e.g. after the
    /// shards of a job array have finished).
    #[arg(long)]
    pub collect: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn shard(spec: &Option<String>) -> anyhow::Result<Option<(usize, usize)>> {
    let Some(s) = spec else { return Ok(None) };
    let bad = || BadInput(format!("--shard {s}: expected K/N with 0 <= K < N"));
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (k.parse().map_err(|_| bad())?, n.parse().map_err(|_| bad())?);
    if n == 0 || k >= n {
        return Err(bad().into());
    }
    Ok(Some((k, n)))
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let sweep = Sweep::load(&a.sweep).map_err(|e| BadInput(e.to_string()))?;
    let shard = shard(&a.shard)?;
    if a.jobs == 0 || !(a.timeout.is_finite() && a.timeout > 0.0) {
        return Err(BadInput(
            "--jobs must be >= 1 and --timeout a positive number of seconds".into(),
        )
        .into());
    }
    let mine: Vec<&tacood::sweep::Run> =
        sweep.runs.iter().filter(|r| shard.is_none_or(|(k, n)| r.index % n == k)).collect();
    if a.list {
        for r in &mine {
            println!("{}\t{}\t{}", r.index, r.folder(), r.overrides(&sweep.common).join(" "));
        }
        return Ok(());
    }
    let out =
        a.out.clone().ok_or_else(|| BadInput("--out DIR is required to run a sweep".into()))?;
    let exe = std::env::current_exe()?;
    let result_of = |r: &tacood::sweep::Run| {
        let dir = out.join("runs").join(r.folder());
        std::fs::read_to_string(dir.join("result.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<RunResult>(&t).ok())
    };
    let todo: Vec<&tacood::sweep::Run> = if a.collect {
        Vec::new()
    } else {
        mine.iter().copied().filter(|r| result_of(r).is_none_or(|x| x.status != "ok")).collect()
    };
    println!(
        "{}: {} runs ({} to do, {} complete)",
        a.sweep.display(),
        mine.len(),
        todo.len(),
        mine.len() - todo.len()
    );
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(todo.len() as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg:10} [{bar:40}] {pos}/{len} runs, eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message("sweep");
    let queue = Mutex::new(todo.into_iter());
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..a.jobs.min(mine.len().max(1)) {
            s.spawn(|| loop {
                let Some(r) = queue.lock().expect("queue").next() else { break };
                let dir = out.join("runs").join(r.folder());
                let overrides = r.overrides(&sweep.common);
                let result =
                    tacood::sweep::run_process(&exe, &sweep.base, &overrides, &dir, a.timeout);
                let status = result.as_ref().map_or("failed".to_string(), |x| x.status.clone());
                if status != "ok" {
                    failures.lock().expect("failures").push(format!("{} ({status})", r.folder()));
                }
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    let (csv, md) = tacood::sweep::tables(&sweep, &out);
    sim::export::atomic_write(&out.join("table.csv"), csv.as_bytes())?;
    sim::export::atomic_write(&out.join("table.md"), md.as_bytes())?;
    let summary = tacood::sweep::summary(
        &sweep,
        &out,
        &["AP@0.5", "AP@0.7", "safety.collisions", "safety.min_ttc", "realtime_factor"],
    );
    sim::export::atomic_write(&out.join("summary.md"), summary.as_bytes())?;
    for p in &sweep.plots {
        let png = tacood::sweep::plot_png(&sweep, &out, p).map_err(anyhow::Error::msg)?;
        let name = format!("plot-{}-{}.png", p.metric, p.x).replace(['/', '@'], "_");
        sim::export::atomic_write(&out.join(name), &png)?;
    }
    let failures = failures.into_inner().expect("failures");
    for f in &failures {
        eprintln!("run not ok: {f}");
    }
    println!("-> {} ({} runs not ok)", out.join("table.csv").display(), failures.len());
    Ok(())
}
