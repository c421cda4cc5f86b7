//! `tacood train`: train the single-frame detector or StreamLTS (a config with a `streamlts:`
//! section) from a model config, resumably.

use super::BadInput;
use perception::detector::training::DetectorError;
use perception::detector::{train, TrainOptions, TrainReport};
use std::path::PathBuf;

/// Train the first detector (single agent, single frame: voxels -> MinkUnet -> stride-2 BEV ->
/// center head) as the config's `train:` and `data:` sections say, then score it on the
/// held-out frames. Writes into --out: checkpoints/step-NNNNNN/ (parameters, optimizer state,
/// position), train_log.csv (step, loss parts, lr, grad norm, seconds), loss.png,
/// detections.jsonl and metrics.json of the held-out frames, and a copy of the config.
/// A resumed run continues exactly where the last checkpoint left it.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model config YAML, e.g. perception/config/first_detector.yaml.
    #[arg(long)]
    pub config: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Length of the run in updates (the schedule spans it) [default: the config's train.steps].
    #[arg(long)]
    pub steps: Option<u64>,
    /// Continue from the latest checkpoint in --out (starts afresh when there is none).
    #[arg(long)]
    pub resume: bool,
}

pub fn main(a: Args) -> anyhow::Result<()> {
    if a.steps == Some(0) {
        return Err(BadInput("--steps 0: expected at least one update".into()).into());
    }
    let opts = TrainOptions {
        config: a.config,
        out: a.out,
        steps: a.steps,
        resume: a.resume,
        progress: true,
    };
    let r = if perception::streamlts::training::is_streamlts_config(&opts.config) {
        streamlts(&opts)?
    } else {
        single_frame(&opts)?
    };
    report(&r);
    Ok(())
}

/// StreamLTS sequence training (a config with a `streamlts:` section).
fn streamlts(opts: &TrainOptions) -> anyhow::Result<TrainReport> {
    use perception::streamlts::training::{train, SequenceError};
    train(opts).map_err(|e| match e {
        SequenceError::Config { .. }
        | SequenceError::OutputInUse(_)
        | SequenceError::Data(_)
        | SequenceError::NoWindow { .. }
        | SequenceError::Model(_) => anyhow::Error::new(BadInput(with_causes(&e))),
        other => anyhow::Error::new(other).context(format!("training into {}", opts.out.display())),
    })
}

fn single_frame(opts: &TrainOptions) -> anyhow::Result<TrainReport> {
    train(opts).map_err(|e| match e {
        DetectorError::Config(_) | DetectorError::OutputInUse(_) | DetectorError::Data(_) => {
            anyhow::Error::new(BadInput(with_causes(&e)))
        }
        other => anyhow::Error::new(other).context(format!("training into {}", opts.out.display())),
    })
}

fn report(r: &TrainReport) {
    if let Some(s) = r.resumed_from {
        println!("resumed from step {s}");
    }
    println!("steps: {}  parameters: {}", r.steps_done, r.num_parameters);
    if let (Some(f), Some(l), Some(t)) = (r.first_loss, r.last_loss, r.seconds_per_step) {
        println!("loss: {f:.4} -> {l:.4}  ({t:.3} s/step)");
    }
    if let Some(b) = r.peak_rss_bytes {
        println!("peak memory (VmHWM): {:.1} MiB", b as f64 / (1024.0 * 1024.0));
    }
    for t in &r.metrics.thresholds {
        let ap = t.ap.map_or("n/a".to_string(), |a| format!("{a:.2}"));
        println!("held-out AP@{:.1}: {ap}", t.iou);
    }
    println!("log: {}  plot: {}", r.log.display(), r.plot.display());
}

/// The error's message followed by its causes, `a: b: c` (a cause that a message already
/// quotes is not repeated).
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !s.contains(&text) {
            s.push_str(&format!(": {text}"));
        }
        cause = c.source();
    }
    s
}
