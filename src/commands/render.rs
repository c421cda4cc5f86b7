//! `tacood render`: bird's-eye views of a generated dataset's frames.

use super::BadInput;
use anyhow::Context;
use sim::dataset::render::SavedDataset;
use sim::frames::FrameId;
use std::collections::BTreeSet;
use std::path::PathBuf;

/// Render bird's-eye views of a generated dataset's frames (paper Figure 1 style): points
/// coloured by their own time (each moved into the world with its sensor's pose at that time),
/// observed boxes yellow, time-aligned boxes green, detections red. One PNG per agent and one
/// fused per frame: `<out>/<frame>_<agent>.png`, `<out>/<frame>_fused.png`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario folder of a generated dataset (holding frames.jsonl, trajectories.csv, PCDs).
    pub data: PathBuf,
    /// Frames to render, by frame number: `12`, `3,8`, `10-20`, `all` [default: the frame
    /// with the most objects].
    #[arg(long)]
    pub frames: Option<String>,
    /// Detections to draw in red: a detections.jsonl as `tacood eval` reads it (ego sensor
    /// frame at t_aligned).
    #[arg(long)]
    pub detections: Option<PathBuf>,
    /// Detections scoring at or below this are not drawn.
    #[arg(long, default_value_t = 0.5)]
    pub score_threshold: f64,
    /// Output folder [default: <data>/render].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Frame numbers from `spec` (`all`, numbers, `a-b` ranges, comma-separated).
fn parse_frames(spec: &str, have: &BTreeSet<FrameId>) -> Result<BTreeSet<FrameId>, String> {
    if spec.trim() == "all" {
        return Ok(have.clone());
    }
    let mut out = BTreeSet::new();
    for part in spec.split(',').map(str::trim) {
        let num = |s: &str| {
            s.trim().parse::<FrameId>().map_err(|_| format!("--frames `{spec}`: `{s}` is not a frame number (expected e.g. 12, 3,8, 10-20 or all)"))
        };
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if a > b {
                    return Err(format!("--frames `{spec}`: range `{part}` runs backwards"));
                }
                out.extend(have.range(a..=b).copied());
            }
            None => {
                out.insert(num(part)?);
            }
        }
    }
    Ok(out)
}

pub fn main(a: Args) -> anyhow::Result<()> {
    if !(0.0..=1.0).contains(&a.score_threshold) {
        return Err(BadInput(format!(
            "--score-threshold {}: expected a score in [0, 1]",
            a.score_threshold
        ))
        .into());
    }
    let data = SavedDataset::open(&a.data).map_err(|e| BadInput(e.to_string()))?;
    let have: BTreeSet<FrameId> = data.frames.iter().map(|f| f.frame).collect();
    let (Some(first), Some(last)) = (have.first(), have.last()) else {
        return Err(BadInput(format!("{}: no frames in frames.jsonl", a.data.display())).into());
    };
    let wanted = match &a.frames {
        Some(spec) => parse_frames(spec, &have).map_err(BadInput)?,
        None => data
            .frames
            .iter()
            .max_by_key(|f| f.objects.len())
            .map(|f| f.frame)
            .into_iter()
            .collect(),
    };
    if let Some(k) = wanted.iter().find(|k| !have.contains(k)) {
        return Err(BadInput(format!(
            "--frames: frame {k} is not in {} (frames {first} to {last})",
            a.data.join("frames.jsonl").display()
        ))
        .into());
    }
    if wanted.is_empty() {
        return Err(BadInput(format!(
            "--frames: no frame of {} selected (frames {first} to {last})",
            a.data.display()
        ))
        .into());
    }
    let detections = match &a.detections {
        Some(p) => Some(perception::eval::read_detections(p).map_err(|e| BadInput(e.to_string()))?),
        None => None,
    };
    let out = a.out.clone().unwrap_or_else(|| a.data.join("render"));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let bar = indicatif::ProgressBar::new(wanted.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("render [{bar:40}] {pos}/{len} frames, eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let mut written = 0;
    for f in data.frames.iter().filter(|f| wanted.contains(&f.frame)) {
        let dets = detections.as_ref().map(|d| {
            d.iter()
                .filter(|fd| fd.frame == f.frame)
                .flat_map(|fd| fd.boxes.iter().zip(&fd.scores))
                .filter(|(_, s)| **s > a.score_threshold)
                .map(|(b, _)| b.from_frame(&f.ego_pose_aligned))
                .collect::<Vec<_>>()
        });
        let pngs = data
            .render(f, dets.as_deref())
            .with_context(|| format!("rendering frame {}", f.frame))?;
        for (name, png) in pngs {
            let path = out.join(format!("{:06}_{name}.png", f.frame));
            sim::export::atomic_write(&path, &png)
                .with_context(|| format!("writing {}", path.display()))?;
            written += 1;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!("{} frames, {written} images -> {}", wanted.len(), out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_lists_ranges_and_all() {
        let have: BTreeSet<FrameId> = [30, 31, 32, 40].into();
        assert_eq!(parse_frames("all", &have).unwrap(), have);
        assert_eq!(parse_frames("31", &have).unwrap(), [31].into());
        assert_eq!(parse_frames("30-35, 40", &have).unwrap(), [30, 31, 32, 40].into());
        // A listed frame that does not exist is kept, so main can name it.
        assert_eq!(parse_frames("99", &have).unwrap(), [99].into());
        assert!(parse_frames("3x", &have).unwrap_err().contains("`3x` is not a frame number"));
        assert!(parse_frames("9-2", &have).unwrap_err().contains("backwards"));
    }
}
