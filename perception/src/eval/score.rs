//! The scoring protocol (conventions.md "Detection scoring"): score filter, NMS, range filter,
//! per-frame greedy matching, global ranking, VOC AP; plus centre error and AP split by speed.
//!
//! Split AP follows KITTI's "don't care" rule: for bin B, ground truth of other bins is ignored
//! and a prediction matched to it is neither TP nor FP. Matching always sees all ground truth, so
//! a correct detection of another bin never counts against B. An unmatched prediction is a FP of
//! the bin of the object it overlaps most (a displaced or duplicate detection of that object,
//! e.g. a fast car detected where it was a scan earlier, counts against fast only); one that
//! overlaps no object at all is a false alarm with no speed to go by, a FP in every bin.

use super::ap::{average_precision, pr_curve, PrCurve};
use super::dataset::{GtFrame, GtObject};
use super::detections::FrameDetections;
use super::matching::{iou_matrix, match_greedy};
use super::range::EvalRange;
use super::speed::SpeedBin;
use crate::boxes::{postprocess, NmsConfig};
use serde_json::{json, Map, Value};
use sim::geometry::Box3;

/// The IoU at which true positives' centre errors are measured.
pub const CENTER_ERROR_IOU: f64 = 0.5;

#[derive(Debug, Clone, PartialEq)]
pub struct EvalConfig {
    pub nms: NmsConfig,
    pub range: EvalRange,
    /// Each gets an AP (and AP per speed bin).
    pub iou_thresholds: Vec<f64>,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            nms: NmsConfig::default(),
            range: EvalRange::default(),
            iou_thresholds: vec![0.3, 0.5, 0.7],
        }
    }
}

/// One evaluated frame: its ground truth and the detections for it.
#[derive(Debug, Clone, Copy)]
pub struct FramePair<'a> {
    pub gt: &'a GtFrame,
    pub detections: &'a FrameDetections,
}

/// Pair each detections frame with its ground truth. The detections file decides which frames
/// are evaluated (a detector may skip warm-up frames); a frame missing from the ground truth is
/// an error, returned as its number.
pub fn pair_frames<'a>(
    gt: &'a [GtFrame],
    dets: &'a [FrameDetections],
) -> Result<Vec<FramePair<'a>>, u64> {
    let by_frame: std::collections::HashMap<u64, &GtFrame> =
        gt.iter().map(|f| (f.frame, f)).collect();
    dets.iter()
        .map(|d| by_frame.get(&d.frame).map(|&g| FramePair { gt: g, detections: d }).ok_or(d.frame))
        .collect()
}

/// Results at one IoU threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct ThresholdResult {
    pub iou: f64,
    /// Percent; `None` without ground truth.
    pub ap: Option<f64>,
    /// Over all detections by descending score; `None` without ground truth.
    pub curve: Option<PrCurve>,
    pub ap_by_speed: Vec<(SpeedBin, Option<f64>)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    pub thresholds: Vec<ThresholdResult>,
    /// Mean BEV distance (m) between TP centres and their ground truth at [`CENTER_ERROR_IOU`].
    pub mean_center_error: Option<f64>,
    pub num_frames: usize,
    /// Ground truth in range.
    pub num_gt: usize,
    pub num_gt_by_speed: Vec<(SpeedBin, usize)>,
    /// Predictions after score filter, NMS, cap and range filter.
    pub num_pred: usize,
    pub config: EvalConfig,
}

struct Frame {
    /// Descending score.
    preds: Vec<(Box3, f64)>,
    gts: Vec<GtObject>,
    ious: Vec<Vec<f64>>,
}

/// A ranked detection at one threshold: its score and which speed bins it counts in.
struct Ranked {
    score: f64,
    outcome: Outcome,
}

#[derive(Clone, Copy, PartialEq)]
enum Outcome {
    /// TP of the matched object's bin.
    Matched(SpeedBin),
    /// FP of the bin of the object it overlaps most.
    Near(SpeedBin),
    /// FP overlapping no object: counts in every bin.
    FalseAlarm,
}

impl Outcome {
    /// In bin `bin`: `Some(is_tp)`, or `None` where the detection is ignored.
    fn in_bin(self, bin: SpeedBin) -> Option<bool> {
        match self {
            Outcome::Matched(b) => (b == bin).then_some(true),
            Outcome::Near(b) => (b == bin).then_some(false),
            Outcome::FalseAlarm => Some(false),
        }
    }
}

/// Score the frames: per frame `postprocess` (score filter, NMS, cap), then the range filter on
/// predictions and ground truth, then matching and AP at each of `cfg.iou_thresholds`.
pub fn evaluate(frames: &[FramePair], cfg: &EvalConfig) -> Metrics {
    let prepared: Vec<Frame> = frames.iter().map(|f| prepare(f, cfg)).collect();
    let num_gt = prepared.iter().map(|f| f.gts.len()).sum();
    let num_gt_by_speed: Vec<(SpeedBin, usize)> = SpeedBin::ALL
        .iter()
        .map(|&b| {
            (b, prepared.iter().flat_map(|f| &f.gts).filter(|g| SpeedBin::of(g.speed) == b).count())
        })
        .collect();
    let thresholds = cfg
        .iou_thresholds
        .iter()
        .map(|&iou| {
            let ranked = rank(&prepared, iou);
            let overall: Vec<bool> =
                ranked.iter().map(|r| matches!(r.outcome, Outcome::Matched(_))).collect();
            let ap_by_speed = num_gt_by_speed
                .iter()
                .map(|&(bin, n)| {
                    let is_tp: Vec<bool> =
                        ranked.iter().filter_map(|r| r.outcome.in_bin(bin)).collect();
                    (bin, average_precision(&is_tp, n))
                })
                .collect();
            ThresholdResult {
                iou,
                ap: average_precision(&overall, num_gt),
                curve: (num_gt > 0).then(|| pr_curve(&overall, num_gt)),
                ap_by_speed,
            }
        })
        .collect();
    let errors: Vec<f64> = prepared
        .iter()
        .flat_map(|f| {
            let matches = match_greedy(&f.ious, f.gts.len(), CENTER_ERROR_IOU);
            matches.into_iter().zip(&f.preds).filter_map(|(m, (p, _))| {
                m.map(|g| (p.x - f.gts[g].bbox.x).hypot(p.y - f.gts[g].bbox.y))
            })
        })
        .collect();
    Metrics {
        thresholds,
        mean_center_error: (!errors.is_empty())
            .then(|| errors.iter().sum::<f64>() / errors.len() as f64),
        num_frames: frames.len(),
        num_gt,
        num_gt_by_speed,
        num_pred: prepared.iter().map(|f| f.preds.len()).sum(),
        config: cfg.clone(),
    }
}

fn prepare(f: &FramePair, cfg: &EvalConfig) -> Frame {
    let d = f.detections;
    let preds: Vec<(Box3, f64)> = postprocess(&d.boxes, &d.scores, &cfg.nms)
        .into_iter()
        .map(|i| (d.boxes[i], d.scores[i]))
        .filter(|(b, _)| cfg.range.contains(b))
        .collect();
    let gts: Vec<GtObject> =
        f.gt.objects.iter().filter(|g| cfg.range.contains(&g.bbox)).copied().collect();
    let pred_boxes: Vec<Box3> = preds.iter().map(|p| p.0).collect();
    let gt_boxes: Vec<Box3> = gts.iter().map(|g| g.bbox).collect();
    let ious = iou_matrix(&pred_boxes, &gt_boxes);
    Frame { preds, gts, ious }
}

/// All frames' detections at IoU `thr`, sorted by descending score; the sort is stable, so ties
/// keep frame order, then score order within the frame.
fn rank(frames: &[Frame], thr: f64) -> Vec<Ranked> {
    let mut ranked: Vec<Ranked> = frames
        .iter()
        .flat_map(|f| {
            let matches = match_greedy(&f.ious, f.gts.len(), thr);
            let bin = |g: usize| SpeedBin::of(f.gts[g].speed);
            matches.into_iter().zip(&f.ious).zip(&f.preds).map(move |((m, row), &(_, score))| {
                let outcome = match m {
                    Some(g) => Outcome::Matched(bin(g)),
                    None => {
                        most_overlapped(row).map_or(Outcome::FalseAlarm, |g| Outcome::Near(bin(g)))
                    }
                };
                Ranked { score, outcome }
            })
        })
        .collect();
    ranked.sort_by(|a, b| b.score.total_cmp(&a.score));
    ranked
}

/// The ground truth a prediction overlaps most (lowest index on ties), if it overlaps any.
fn most_overlapped(ious: &[f64]) -> Option<usize> {
    (0..ious.len()).filter(|&g| ious[g] > 0.0).fold(None, |best, g| match best {
        Some(b) if ious[b] >= ious[g] => Some(b),
        _ => Some(g),
    })
}

impl Metrics {
    /// AP in percent at IoU `iou`, if it was evaluated and there was ground truth.
    pub fn ap(&self, iou: f64) -> Option<f64> {
        self.thresholds.iter().find(|t| t.iou == iou).and_then(|t| t.ap)
    }

    /// The `metrics.json` object. Undefined values (no ground truth, no TP) are null.
    pub fn to_json(&self) -> Value {
        let mut m = Map::new();
        for t in &self.thresholds {
            m.insert(format!("AP@{}", t.iou), json!(t.ap));
            for (bin, ap) in &t.ap_by_speed {
                m.insert(format!("AP@{}/{}", t.iou, bin.name()), json!(ap));
            }
        }
        m.insert("mean_center_error".into(), json!(self.mean_center_error));
        m.insert("num_frames".into(), json!(self.num_frames));
        m.insert("num_gt".into(), json!(self.num_gt));
        for (bin, n) in &self.num_gt_by_speed {
            m.insert(format!("num_gt/{}", bin.name()), json!(n));
        }
        m.insert("num_pred".into(), json!(self.num_pred));
        let c = &self.config;
        m.insert(
            "config".into(),
            json!({
                "score_threshold": c.nms.score_threshold,
                "nms_iou": c.nms.iou_threshold,
                "max_boxes": c.nms.max_boxes,
                "range": c.range.to_array(),
                "center_error_iou": CENTER_ERROR_IOU,
                "speed_bins_mps": {"static_below": SpeedBin::STATIC_MAX, "slow_below": SpeedBin::SLOW_MAX},
            }),
        );
        Value::Object(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f64, y: f64) -> Box3 {
        Box3 { x, y, z: -1.0, l: 4.0, w: 2.0, h: 1.5, yaw: 0.0 }
    }

    fn gt(frame: u64, objects: &[(Box3, f64)]) -> GtFrame {
        GtFrame {
            frame,
            objects: objects.iter().map(|&(bbox, speed)| GtObject { bbox, speed }).collect(),
        }
    }

    fn dets(frame: u64, boxes: &[(Box3, f64)]) -> FrameDetections {
        FrameDetections {
            frame,
            boxes: boxes.iter().map(|b| b.0).collect(),
            scores: boxes.iter().map(|b| b.1).collect(),
        }
    }

    fn run(gts: &[GtFrame], ds: &[FrameDetections]) -> Metrics {
        evaluate(&pair_frames(gts, ds).unwrap(), &EvalConfig::default())
    }

    #[test]
    fn detections_equal_to_ground_truth_score_100_at_every_threshold() {
        let gts = [
            gt(0, &[(car(10.0, 0.0), 0.0), (car(20.0, 5.0), 12.0)]),
            gt(1, &[(car(-30.0, 3.0), 5.0)]),
        ];
        let ds: Vec<_> = gts
            .iter()
            .map(|g| dets(g.frame, &g.objects.iter().map(|o| (o.bbox, 0.9)).collect::<Vec<_>>()))
            .collect();
        let m = run(&gts, &ds);
        for t in &m.thresholds {
            assert_eq!(t.ap, Some(100.0), "AP@{}", t.iou);
            assert!(t.ap_by_speed.iter().all(|&(_, ap)| ap == Some(100.0)));
        }
        assert_eq!(m.mean_center_error, Some(0.0));
        assert_eq!((m.num_gt, m.num_pred, m.num_frames), (3, 3, 2));
    }

    #[test]
    fn global_ranking_across_frames_gives_the_hand_computed_ap() {
        // Ranked: 0.9 TP (frame 0), 0.8 FP (frame 1, far from any GT),
        // 0.7 TP (frame 1): TP FP TP of 2 GT -> AP 83.33 at 0.5.
        let gts = [gt(0, &[(car(0.0, 0.0), 0.0)]), gt(1, &[(car(50.0, 0.0), 0.0)])];
        let ds = [
            dets(0, &[(car(0.0, 0.0), 0.9)]),
            dets(1, &[(car(50.0, 0.0), 0.7), (car(60.0, 0.0), 0.8)]),
        ];
        let m = run(&gts, &ds);
        assert!((m.ap(0.5).unwrap() - 100.0 * (0.5 + 1.0 / 3.0)).abs() < 1e-9);
    }

    #[test]
    fn a_low_iou_prediction_is_tp_only_at_low_thresholds() {
        // Shifted 1.2 m along x: overlap 2.8 x 2, IoU 5.6 / 10.4 = 0.538.
        let m = run(&[gt(0, &[(car(0.0, 0.0), 0.0)])], &[dets(0, &[(car(1.2, 0.0), 0.9)])]);
        assert_eq!((m.ap(0.3), m.ap(0.5), m.ap(0.7)), (Some(100.0), Some(100.0), Some(0.0)));
        assert!((m.mean_center_error.unwrap() - 1.2).abs() < 1e-12);
    }

    #[test]
    fn empty_predictions_and_empty_ground_truth_are_defined() {
        let m = run(&[gt(0, &[(car(0.0, 0.0), 0.0)])], &[dets(0, &[])]);
        assert_eq!(m.ap(0.5), Some(0.0));
        assert_eq!(m.mean_center_error, None);
        let m = run(&[gt(0, &[])], &[dets(0, &[(car(0.0, 0.0), 0.9)])]);
        assert_eq!(m.ap(0.5), None);
        let json = m.to_json();
        assert!(json["AP@0.5"].is_null() && json["AP@0.5/fast"].is_null());
        assert_eq!(json["num_pred"], 1);
        assert!(!serde_json::to_string(&json).unwrap().contains("NaN"));
    }

    #[test]
    fn score_filter_nms_and_range_apply_before_matching() {
        let gts = [gt(0, &[(car(0.0, 0.0), 0.0), (car(0.0, 50.0), 0.0)])];
        let ds = [dets(
            0,
            &[
                (car(0.0, 0.0), 0.9),
                (car(0.2, 0.0), 0.8),  // suppressed by NMS, not a FP
                (car(30.0, 0.0), 0.4), // below the score threshold
                (Box3 { z: 2.0, ..car(-20.0, 0.0) }, 0.95), // above the z range
            ],
        )];
        let m = run(&gts, &ds);
        // The GT at y = 50 is outside y +-38.4: one GT, one prediction, both matched.
        assert_eq!((m.num_gt, m.num_pred, m.ap(0.5)), (1, 1, Some(100.0)));
    }

    #[test]
    fn split_ap_ignores_other_bins_but_counts_false_alarms() {
        let gts = [gt(0, &[(car(0.0, 0.0), 0.0), (car(20.0, 0.0), 15.0), (car(40.0, 0.0), 3.0)])];
        // Ranked: fast TP 0.95, FP 0.9, static TP 0.8; the slow object is missed.
        let ds = [dets(0, &[(car(20.0, 0.0), 0.95), (car(-40.0, 0.0), 0.9), (car(0.0, 0.0), 0.8)])];
        let m = run(&gts, &ds);
        let by =
            |bin| m.thresholds[1].ap_by_speed.iter().find(|(b, _)| *b == bin).unwrap().1.unwrap();
        assert!((by(SpeedBin::Fast) - 100.0).abs() < 1e-9, "fast: TP then FP");
        assert!(
            (by(SpeedBin::Static) - 50.0).abs() < 1e-9,
            "static: FP then TP, the fast TP ignored"
        );
        assert_eq!(by(SpeedBin::Slow), 0.0);
        assert!((m.ap(0.5).unwrap() - 100.0 * (1.0 / 3.0 + 2.0 / 9.0)).abs() < 1e-9);
        assert_eq!(m.to_json()["num_gt/slow"], 1);
    }

    #[test]
    fn a_displaced_detection_is_a_false_positive_of_its_objects_bin_only() {
        let gts = [gt(0, &[(car(0.0, 0.0), 0.0), (car(20.0, 0.0), 15.0)])];
        // Ranked: static TP 0.9, the fast car found 2.5 m behind (IoU 0.23 < 0.5) 0.8.
        let ds = [dets(0, &[(car(0.0, 0.0), 0.9), (car(17.5, 0.0), 0.8)])];
        let m = run(&gts, &ds);
        let by =
            |bin| m.thresholds[1].ap_by_speed.iter().find(|(b, _)| *b == bin).unwrap().1.unwrap();
        assert_eq!((by(SpeedBin::Static), by(SpeedBin::Fast)), (100.0, 0.0));
        assert_eq!(m.ap(0.5), Some(50.0));
        // IoU 0.23 misses at 0.3 too.
        assert_eq!(m.ap(0.3), Some(50.0));
    }

    #[test]
    fn frames_without_ground_truth_are_reported() {
        assert_eq!(pair_frames(&[gt(0, &[])], &[dets(0, &[]), dets(7, &[])]).unwrap_err(), 7);
    }
}
