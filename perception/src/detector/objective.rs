//! Where the detector's frames come from (synthetic scenes or generated datasets), its
//! training objective over them, and its held-out detections and scoring.

use super::config::{DataConfig, InferenceConfig};
use super::model::Detector;
use crate::boxes::NmsConfig;
use crate::eval::{
    evaluate, EvalConfig, EvalRange, FrameDetections, FramePair, GtFrame, GtObject, Metrics,
};
use crate::heads::center_head::CenterLossConfig;
use crate::heads::targets::LabeledBox;
use crate::train::augment::Augmentation;
use crate::train::dataset::{Agents, DatasetError, FrameDataset};
use crate::train::synthetic::{scene, SyntheticConfig};
use crate::train::{Losses, Objective};
use rand_chacha::ChaCha8Rng;
use sim::trajectory::ObjectClass;

/// Training and held-out frames.
pub enum Frames {
    /// Scenes `0..train_scenes` train, the next `val_scenes` are held out.
    Synthetic(SyntheticConfig),
    Generated {
        train: FrameDataset,
        val: FrameDataset,
    },
}

/// Points and training boxes of one frame.
pub type TrainFrame = (Vec<[f32; 4]>, Vec<LabeledBox>);

impl Frames {
    pub fn open(cfg: &DataConfig) -> Result<Self, DatasetError> {
        Ok(match cfg {
            DataConfig::Synthetic { scenes, .. } => Frames::Synthetic(scenes.clone()),
            DataConfig::Generated { train, val, ego_motion, train_agents, .. } => {
                Frames::Generated {
                    train: FrameDataset::open(train, *ego_motion, *train_agents)?,
                    val: FrameDataset::open(val, *ego_motion, Agents::Ego)?,
                }
            }
        })
    }

    pub fn num_train(&self) -> usize {
        match self {
            Frames::Synthetic(s) => s.train_scenes,
            Frames::Generated { train, .. } => train.len(),
        }
    }

    pub fn num_val(&self) -> usize {
        match self {
            Frames::Synthetic(s) => s.val_scenes,
            Frames::Generated { val, .. } => val.len(),
        }
    }

    pub fn train_frame(&self, i: usize) -> Result<TrainFrame, DatasetError> {
        match self {
            Frames::Synthetic(s) => {
                let sc = scene(s, i);
                Ok((sc.points, sc.boxes))
            }
            Frames::Generated { train, .. } => {
                let f = train.load(i)?;
                Ok((f.points, f.observed))
            }
        }
    }

    /// Held-out frame `i`'s folder (an index into `val_folders`) and its frame number there:
    /// the generated dataset's own numbers, or the synthetic scene's index.
    pub fn val_origin(&self, i: usize) -> (usize, u64) {
        match self {
            Frames::Synthetic(s) => (0, (s.train_scenes + i) as u64),
            Frames::Generated { val, .. } => {
                let (folder, frame) = val.origin(i);
                (folder, frame)
            }
        }
    }

    /// The held-out scenario folders (none for synthetic scenes).
    pub fn val_folders(&self) -> Vec<std::path::PathBuf> {
        match self {
            Frames::Synthetic(_) => Vec::new(),
            Frames::Generated { val, .. } => val.folders().map(|p| p.to_path_buf()).collect(),
        }
    }

    /// Points and scored ground truth of held-out frame `i`.
    pub fn val_frame(&self, i: usize) -> Result<(Vec<[f32; 4]>, Vec<GtObject>), DatasetError> {
        match self {
            Frames::Synthetic(s) => {
                let sc = scene(s, s.train_scenes + i);
                Ok((
                    sc.points,
                    sc.boxes
                        .iter()
                        .map(|b| GtObject { bbox: b.bbox, speed: 0.0, class: ObjectClass::Car })
                        .collect(),
                ))
            }
            Frames::Generated { val, .. } => {
                let f = val.load(i)?;
                Ok((f.points, f.aligned))
            }
        }
    }
}

/// The training frames, augmented per step when `augment`.
pub struct DetectorObjective<'a> {
    pub detector: &'a Detector,
    pub frames: &'a Frames,
    pub loss: &'a CenterLossConfig,
    pub augment: bool,
}

impl Objective for DetectorObjective<'_> {
    fn num_samples(&self) -> usize {
        self.frames.num_train()
    }

    fn loss(&self, index: usize, rng: &mut ChaCha8Rng) -> candle_core::Result<Losses> {
        let (mut points, mut boxes) =
            self.frames.train_frame(index).map_err(candle_core::Error::wrap)?;
        if self.augment {
            let a = Augmentation::sample(rng);
            a.apply_points(&mut points);
            boxes = boxes.iter().map(|b| a.apply_box(b)).collect();
        }
        self.detector.loss(&points, &boxes, self.loss)
    }
}

/// Detections and ground truth of every held-out frame, in held-out order, each numbered as in
/// its dataset (`Frames::val_origin`), so a detections file re-scores with `tacood eval`.
pub fn detect_held_out(
    detector: &Detector,
    frames: &Frames,
    inference: &InferenceConfig,
) -> candle_core::Result<(Vec<GtFrame>, Vec<FrameDetections>)> {
    let mut gts = Vec::new();
    let mut dets = Vec::new();
    for i in 0..frames.num_val() {
        let (points, objects) = frames.val_frame(i).map_err(candle_core::Error::wrap)?;
        let found = detector.detect(&points, inference)?;
        let (_, frame) = frames.val_origin(i);
        gts.push(GtFrame { frame, objects });
        dets.push(FrameDetections::new(
            frame,
            found.iter().map(|d| d.0).collect(),
            found.iter().map(|d| d.1).collect(),
        ));
    }
    Ok((gts, dets))
}

/// Score detections with the project's protocol (AP@0.3/0.5/0.7, vehicles as the headline
/// group) over `range`.
pub fn score(
    gts: &[GtFrame],
    dets: &[FrameDetections],
    nms: &NmsConfig,
    range: EvalRange,
) -> Metrics {
    let pairs: Vec<FramePair> =
        gts.iter().zip(dets).map(|(gt, d)| FramePair { gt, detections: d }).collect();
    evaluate(&pairs, &EvalConfig { nms: *nms, range, ..EvalConfig::default() })
}
