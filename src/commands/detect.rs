//! `tacood detect`: a trained model (the single-frame detector, or StreamLTS when the weights'
//! config has a `streamlts:` section) on a generated dataset's frames.

use super::BadInput;
use anyhow::Context;
use std::path::PathBuf;

/// Detect every ego frame of a generated dataset with trained weights (the ego's points,
/// ego-motion compensated into its sensor frame at t_aligned) and write detections.jsonl, as
/// `tacood eval` reads it.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario folder of a generated dataset (holding frames.jsonl, trajectories.csv, PCDs).
    #[arg(long)]
    pub data: PathBuf,
    /// Weights (safetensors) with their config as the .yaml of the same name beside them; a
    /// training checkpoint's folder works too (its params.safetensors with the run's
    /// config.yaml two folders up) [default: the shipped weights].
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Where to write the detections.
    #[arg(long, default_value = "detections.jsonl")]
    pub out: PathBuf,
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let weights = a
        .weights
        .clone()
        .unwrap_or_else(|| PathBuf::from(sim::scenario::SHIPPED_SINGLE_FRAME_WEIGHTS));
    if !weights.is_dir()
        && perception::streamlts::training::is_streamlts_config(&weights.with_extension("yaml"))
    {
        let det = perception::streamlts::online::StreamLtsDetector::load(&weights)
            .map_err(|e| BadInput(format!("--weights {}: {e}", weights.display())))?;
        let dets = det.detect_dataset(&a.data).map_err(BadInput)?;
        return write(&a.out, &dets);
    }
    let det = if weights.is_dir() {
        let params = weights.join("params.safetensors");
        let config = weights.join("../../config.yaml");
        perception::detector::inference::TrainedDetector::load_with_config(&params, &config)
    } else {
        perception::detector::inference::TrainedDetector::load(&weights)
    }
    .map_err(|e| BadInput(format!("--weights {}: {e}", weights.display())))?;
    let dets = det.detect_dataset(&a.data).map_err(|e| BadInput(e.to_string()))?;
    write(&a.out, &dets)
}

fn write(out: &std::path::Path, dets: &[perception::eval::FrameDetections]) -> anyhow::Result<()> {
    perception::eval::write_detections(out, dets)
        .with_context(|| format!("writing {}", out.display()))?;
    let boxes: usize = dets.iter().map(|d| d.boxes.len()).sum();
    println!("{} frames, {boxes} detections -> {}", dets.len(), out.display());
    Ok(())
}
