//! `tacood eval`: score a detections file against a generated dataset's ground truth.

use super::BadInput;
use anyhow::Context;
use perception::eval::{self, EvalConfig, EvalRange};
use std::path::PathBuf;

/// Score detections (`detections.jsonl`) against ground truth (`frames.jsonl`) with the
/// StreamLTS protocol: score filter, rotated BEV NMS at IoU 0.1 (top 500), range filter on box
/// centres, per-frame greedy matching, VOC all-point AP at IoU 0.3 / 0.5 / 0.7, also split by
/// object speed (static < 0.5 m/s, slow < 30 km/h, fast). The frames scored are those listed in
/// the detections file. Writes `metrics.json` and `pr_curve.png`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario folder of a generated dataset (holding frames.jsonl), or a frames.jsonl file.
    #[arg(long)]
    pub data: PathBuf,
    /// Detections, one JSON line per frame: {"frame", "boxes": [[x,y,z,l,w,h,yaw]...], "scores"},
    /// in the ego sensor frame at t_aligned.
    #[arg(long)]
    pub detections: PathBuf,
    /// Evaluation range on box centres, x0,y0,z0,x1,y1,z1 in metres (ego sensor frame).
    /// The default is the paper's OPV2Vt range.
    #[arg(long, default_value = "-140.8,-38.4,-3,140.8,38.4,1", allow_hyphen_values = true)]
    pub range: EvalRange,
    /// The class group of the headline AP: vehicle (car, truck, bus, motorcycle), vru
    /// (pedestrian, bicycle) or all. Ground truth of other classes is ignored (a detection
    /// matched to it is neither TP nor FP); metrics.json also lists the other groups.
    #[arg(long, default_value = "vehicle")]
    pub classes: eval::ClassGroup,
    /// The truth scored against: aligned (every object at t_aligned, the TA-COOD target) or
    /// observed (the objects the ego's points hit, each at its observation time: a local
    /// detector's own target).
    #[arg(long, default_value = "aligned")]
    pub truth: eval::Truth,
    /// Detections scoring at or below this are dropped before NMS.
    #[arg(long, default_value_t = 0.5)]
    pub score_threshold: f64,
    /// Output folder for metrics.json and pr_curve.png [default: the detections file's folder].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn main(a: Args) -> anyhow::Result<()> {
    if !(0.0..=1.0).contains(&a.score_threshold) {
        return Err(BadInput(format!(
            "--score-threshold {}: expected a score in [0, 1]",
            a.score_threshold
        ))
        .into());
    }
    let bad = |e: eval::InputError| BadInput(e.to_string());
    let gt = eval::load_truth(&a.data, a.truth).map_err(bad)?;
    let dets = eval::read_detections(&a.detections).map_err(bad)?;
    let frames = eval::pair_frames(&gt, &dets).map_err(|k| {
        BadInput(format!(
            "{}: frame {k} has no ground truth in {}",
            a.detections.display(),
            a.data.display()
        ))
    })?;
    let mut cfg = EvalConfig { range: a.range, classes: a.classes, ..EvalConfig::default() };
    cfg.nms.score_threshold = a.score_threshold;
    let metrics = eval::evaluate(&frames, &cfg);

    let out = match a.out {
        Some(o) => o,
        None => a.detections.parent().map(PathBuf::from).unwrap_or_default(),
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let metrics_path = out.join("metrics.json");
    metrics
        .write_json(&metrics_path, &[])
        .with_context(|| format!("writing {}", metrics_path.display()))?;
    let plot_path = out.join("pr_curve.png");
    let png = eval::plot::pr_plot_png(&metrics)?;
    sim::export::atomic_write(&plot_path, &png)
        .with_context(|| format!("writing {}", plot_path.display()))?;

    print!("{}", perception::eval::report::summary(&metrics));
    println!("-> {}", metrics_path.display());
    Ok(())
}
