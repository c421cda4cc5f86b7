//! The detector's training objective on synthetic scenes, and its held-out evaluation.

use super::model::Detector;
use crate::eval::{evaluate, EvalConfig, EvalRange, FrameDetections, FramePair, GtFrame, GtObject, Metrics};
use crate::heads::center_head::CenterLossConfig;
use crate::train::augment::Augmentation;
use crate::train::synthetic::{scene, SyntheticConfig};
use crate::train::{Losses, Objective};
use crate::boxes::NmsConfig;
use rand_chacha::ChaCha8Rng;

/// Training scenes `0..train_scenes` of a synthetic set, augmented per step.
pub struct SyntheticObjective<'a> {
    pub detector: &'a Detector,
    pub scenes: &'a SyntheticConfig,
    pub loss: &'a CenterLossConfig,
    pub augment: bool,
}

impl Objective for SyntheticObjective<'_> {
    fn num_samples(&self) -> usize {
        self.scenes.train_scenes
    }

    fn loss(&self, index: usize, rng: &mut ChaCha8Rng) -> candle_core::Result<Losses> {
        let mut s = scene(self.scenes, index);
        if self.augment {
            let a = Augmentation::sample(rng);
            a.apply_points(&mut s.points);
            s.boxes = s.boxes.iter().map(|b| a.apply_box(b)).collect();
        }
        self.detector.loss(&s.points, &s.boxes, self.loss)
    }
}

/// Detections and ground truth of the held-out scenes (`train_scenes..train_scenes + val_scenes`),
/// frames numbered by scene index.
pub fn detect_held_out(
    detector: &Detector,
    scenes: &SyntheticConfig,
    nms: &NmsConfig,
) -> candle_core::Result<(Vec<GtFrame>, Vec<FrameDetections>)> {
    let mut gts = Vec::new();
    let mut dets = Vec::new();
    for i in scenes.train_scenes..scenes.train_scenes + scenes.val_scenes {
        let s = scene(scenes, i);
        let found = detector.detect(&s.points, nms)?;
        let frame = i as u64;
        gts.push(GtFrame { frame, objects: s.boxes.iter().map(|b| GtObject { bbox: b.bbox, speed: 0.0 }).collect() });
        dets.push(FrameDetections {
            frame,
            boxes: found.iter().map(|d| d.0).collect(),
            scores: found.iter().map(|d| d.1).collect(),
        });
    }
    Ok((gts, dets))
}

/// Score detections with the project's protocol (AP@0.3/0.5/0.7) over `range`.
pub fn score(gts: &[GtFrame], dets: &[FrameDetections], nms: &NmsConfig, range: EvalRange) -> Metrics {
    let pairs: Vec<FramePair> = gts.iter().zip(dets).map(|(gt, d)| FramePair { gt, detections: d }).collect();
    evaluate(&pairs, &EvalConfig { nms: *nms, range, iou_thresholds: vec![0.3, 0.5, 0.7] })
}
