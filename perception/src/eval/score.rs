//! The scoring protocol (conventions.md "Detection scoring"): score filter, NMS, range filter,
//! per-frame greedy matching, global ranking, VOC AP; plus centre error and AP split by speed.
//!
//! Split AP follows KITTI's "don't care" rule: for bin B, ground truth of other bins is ignored
//! and a prediction matched to it is neither TP nor FP. Matching always sees all ground truth, so
//! a correct detection of another bin never counts against B. An unmatched prediction is a FP of
//! the bin of the object it overlaps most (a displaced or duplicate detection of that object,
//! e.g. a fast car detected where it was a scan earlier, counts against fast only); one that
//! overlaps no object at all is a false alarm with no speed to go by, a FP in every bin.
//!
//! Class groups work the same way (conventions.md "Classes"): the headline figures score one
//! group (`vehicle` by default), matching sees every class, and a prediction matched to an
//! object of another group is neither TP nor FP; a prediction whose class lies outside the group
//! is not part of its evaluation, a class-agnostic one is part of every group's.

use super::ap::{average_precision, pr_curve, PrCurve};
use super::dataset::{GtFrame, GtObject};
use super::detections::FrameDetections;
use super::matching::{iou_matrix, match_greedy};
use super::range::EvalRange;
use super::speed::SpeedBin;
use super::tp_errors::{TpError, TpErrorBreakdown};
use crate::boxes::{postprocess, NmsConfig};
use serde_json::{json, Map, Value};
use sim::geometry::Box3;
pub use sim::trajectory::ClassGroup;
use sim::trajectory::ObjectClass;

/// The IoU at which true positives' centre errors are measured.
pub const CENTER_ERROR_IOU: f64 = 0.5;

#[derive(Debug, Clone, PartialEq)]
pub struct EvalConfig {
    pub nms: NmsConfig,
    pub range: EvalRange,
    /// Each gets an AP (and AP per speed bin).
    pub iou_thresholds: Vec<f64>,
    /// The class group of the headline figures; ground truth of other classes is ignored.
    pub classes: ClassGroup,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            nms: NmsConfig::default(),
            range: EvalRange::default(),
            iou_thresholds: vec![0.3, 0.5, 0.7],
            classes: ClassGroup::Vehicle,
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

/// The figures of one class group: AP at each threshold, counts.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupResult {
    pub group: ClassGroup,
    pub ap: Vec<(f64, Option<f64>)>,
    pub num_gt: usize,
    pub num_pred: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Of `config.classes`.
    pub thresholds: Vec<ThresholdResult>,
    /// Mean BEV distance (m) between TP centres and their ground truth at [`CENTER_ERROR_IOU`].
    pub mean_center_error: Option<f64>,
    /// Errors of the true positives at [`CENTER_ERROR_IOU`], overall and per speed bin.
    pub tp_errors: TpErrorBreakdown,
    pub num_frames: usize,
    /// Ground truth of the class group in range.
    pub num_gt: usize,
    pub num_gt_by_speed: Vec<(SpeedBin, usize)>,
    /// Predictions of the group (or class-agnostic) after score filter, NMS, cap and range.
    pub num_pred: usize,
    /// Every group scored: `vehicle` and `all` always, `vru` where a prediction is a VRU (or
    /// when it is the headline group).
    pub groups: Vec<GroupResult>,
    pub config: EvalConfig,
}

struct Frame {
    /// Descending score: the group's predictions (or every class-agnostic one).
    preds: Vec<(Box3, f64)>,
    /// Every object in range, of any class: matching sees them all.
    gts: Vec<GtObject>,
    /// Whether `gts[g]` is of the scored group.
    scored: Vec<bool>,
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
    /// Matched to ground truth of another class group: neither TP nor FP.
    OtherClass,
    /// FP of the bin of the scored object it overlaps most.
    Near(SpeedBin),
    /// FP overlapping no scored object: counts in every bin.
    FalseAlarm,
}

impl Outcome {
    /// Overall: `Some(is_tp)`, or `None` where the detection is ignored.
    fn overall(self) -> Option<bool> {
        match self {
            Outcome::Matched(_) => Some(true),
            Outcome::OtherClass => None,
            Outcome::Near(_) | Outcome::FalseAlarm => Some(false),
        }
    }

    /// In bin `bin`: `Some(is_tp)`, or `None` where the detection is ignored.
    fn in_bin(self, bin: SpeedBin) -> Option<bool> {
        match self {
            Outcome::Matched(b) => (b == bin).then_some(true),
            Outcome::OtherClass => None,
            Outcome::Near(b) => (b == bin).then_some(false),
            Outcome::FalseAlarm => Some(false),
        }
    }
}

/// Score the frames: per frame `postprocess` (score filter, NMS, cap), then the range filter on
/// predictions and ground truth, then matching and AP at each of `cfg.iou_thresholds`, for
/// `cfg.classes` and for the other class groups.
pub fn evaluate(frames: &[FramePair], cfg: &EvalConfig) -> Metrics {
    // NMS and the IoU matrices once per frame; each class group selects its rows of them.
    let prepared: Vec<Prepared> = frames.iter().map(|f| prepare(f, cfg)).collect();
    let mut m = evaluate_group(&prepared, cfg, cfg.classes);
    let predicts_vru =
        frames.iter().any(|f| f.detections.classes.iter().any(|c| ClassGroup::Vru.contains(*c)));
    for g in ClassGroup::ALL {
        if g == cfg.classes {
            m.groups.push(m.summary());
        } else if g != ClassGroup::Vru || predicts_vru {
            let other = evaluate_group(&prepared, cfg, g);
            m.groups.push(other.summary());
        }
    }
    m
}

fn evaluate_group(frames: &[Prepared], cfg: &EvalConfig, group: ClassGroup) -> Metrics {
    let prepared: Vec<Frame> = frames.iter().map(|f| f.select(group)).collect();
    let scored_gt = || prepared.iter().flat_map(|f| f.gts.iter().zip(&f.scored));
    let num_gt = scored_gt().filter(|(_, &s)| s).count();
    let num_gt_by_speed: Vec<(SpeedBin, usize)> = SpeedBin::ALL
        .iter()
        .map(|&b| (b, scored_gt().filter(|(g, &s)| s && SpeedBin::of(g.speed) == b).count()))
        .collect();
    let thresholds = cfg
        .iou_thresholds
        .iter()
        .map(|&iou| {
            let ranked = rank(&prepared, iou);
            let overall: Vec<bool> = ranked.iter().filter_map(|r| r.outcome.overall()).collect();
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
    let tps: Vec<(SpeedBin, TpError)> = prepared
        .iter()
        .flat_map(|f| {
            let matches = match_greedy(&f.ious, f.gts.len(), CENTER_ERROR_IOU);
            matches.into_iter().zip(&f.preds).filter_map(|(m, (p, _))| {
                let g = m.filter(|&g| f.scored[g])?;
                Some((SpeedBin::of(f.gts[g].speed), TpError::of(p, &f.gts[g].bbox)))
            })
        })
        .collect();
    let centre = |e: &TpError| e.longitudinal.hypot(e.lateral);
    Metrics {
        thresholds,
        mean_center_error: (!tps.is_empty())
            .then(|| tps.iter().map(|t| centre(&t.1)).sum::<f64>() / tps.len() as f64),
        tp_errors: TpErrorBreakdown::of(&tps),
        num_frames: frames.len(),
        num_gt,
        num_gt_by_speed,
        num_pred: prepared.iter().map(|f| f.preds.len()).sum(),
        groups: Vec::new(),
        config: EvalConfig { classes: group, ..cfg.clone() },
    }
}

/// One frame after score filter, NMS, cap and range filter, with every class still in.
struct Prepared {
    /// Descending score, with the detector's class where it gave one.
    preds: Vec<(Box3, f64, Option<ObjectClass>)>,
    /// Every object in range.
    gts: Vec<GtObject>,
    ious: Vec<Vec<f64>>,
}

fn prepare(f: &FramePair, cfg: &EvalConfig) -> Prepared {
    let d = f.detections;
    let preds: Vec<(Box3, f64, Option<ObjectClass>)> = postprocess(&d.boxes, &d.scores, &cfg.nms)
        .into_iter()
        .map(|i| (d.boxes[i], d.scores[i], d.class(i)))
        .filter(|(b, _, _)| cfg.range.contains(b))
        .collect();
    let gts: Vec<GtObject> =
        f.gt.objects.iter().filter(|g| cfg.range.contains(&g.bbox)).copied().collect();
    let pred_boxes: Vec<Box3> = preds.iter().map(|p| p.0).collect();
    let gt_boxes: Vec<Box3> = gts.iter().map(|g| g.bbox).collect();
    let ious = iou_matrix(&pred_boxes, &gt_boxes);
    Prepared { preds, gts, ious }
}

impl Prepared {
    /// The frame as `group` scores it: its predictions (or class-agnostic ones), every object.
    fn select(&self, group: ClassGroup) -> Frame {
        let keep: Vec<usize> = (0..self.preds.len())
            .filter(|&i| self.preds[i].2.is_none_or(|c| group.contains(c)))
            .collect();
        Frame {
            preds: keep.iter().map(|&i| (self.preds[i].0, self.preds[i].1)).collect(),
            gts: self.gts.clone(),
            scored: self.gts.iter().map(|g| group.contains(g.class)).collect(),
            ious: keep.iter().map(|&i| self.ious[i].clone()).collect(),
        }
    }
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
                    Some(g) if f.scored[g] => Outcome::Matched(bin(g)),
                    Some(_) => Outcome::OtherClass,
                    None => most_overlapped(row, &f.scored)
                        .map_or(Outcome::FalseAlarm, |g| Outcome::Near(bin(g))),
                };
                Ranked { score, outcome }
            })
        })
        .collect();
    ranked.sort_by(|a, b| b.score.total_cmp(&a.score));
    ranked
}

/// The scored ground truth a prediction overlaps most (lowest index on ties), if any.
fn most_overlapped(ious: &[f64], scored: &[bool]) -> Option<usize> {
    (0..ious.len()).filter(|&g| scored[g] && ious[g] > 0.0).fold(None, |best, g| match best {
        Some(b) if ious[b] >= ious[g] => Some(b),
        _ => Some(g),
    })
}

impl Metrics {
    /// This metrics' headline figures as a group entry.
    fn summary(&self) -> GroupResult {
        GroupResult {
            group: self.config.classes,
            ap: self.thresholds.iter().map(|t| (t.iou, t.ap)).collect(),
            num_gt: self.num_gt,
            num_pred: self.num_pred,
        }
    }

    /// AP in percent at IoU `iou`, if it was evaluated and there was ground truth.
    pub fn ap(&self, iou: f64) -> Option<f64> {
        self.thresholds.iter().find(|t| t.iou == iou).and_then(|t| t.ap)
    }

    /// The one `metrics.json` writer (`tacood run`, `eval`, `train`): `to_json` plus the
    /// caller's `extra` keys (model, latency, the loop's speed, ...), pretty, newline-ended,
    /// written atomically.
    pub fn write_json(
        &self,
        path: &std::path::Path,
        extra: &[(&str, Value)],
    ) -> std::io::Result<()> {
        let mut json = self.to_json();
        for (k, v) in extra {
            json[*k] = v.clone();
        }
        let text = serde_json::to_string_pretty(&json).expect("metrics serialise") + "\n";
        sim::export::atomic_write(path, text.as_bytes())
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
        m.insert("classes".into(), json!(self.config.classes.name()));
        m.insert("mean_center_error".into(), json!(self.mean_center_error));
        m.insert("tp_errors".into(), self.tp_errors.to_json());
        let mut groups = Map::new();
        for g in &self.groups {
            let mut e = Map::new();
            for (iou, ap) in &g.ap {
                e.insert(format!("AP@{iou}"), json!(ap));
            }
            e.insert("num_gt".into(), json!(g.num_gt));
            e.insert("num_pred".into(), json!(g.num_pred));
            groups.insert(g.group.name().into(), Value::Object(e));
        }
        m.insert("groups".into(), Value::Object(groups));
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
            objects: objects
                .iter()
                .map(|&(bbox, speed)| GtObject { bbox, speed, class: ObjectClass::Car })
                .collect(),
        }
    }

    fn dets(frame: u64, boxes: &[(Box3, f64)]) -> FrameDetections {
        FrameDetections::new(
            frame,
            boxes.iter().map(|b| b.0).collect(),
            boxes.iter().map(|b| b.1).collect(),
        )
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

    fn object(bbox: Box3, class: ObjectClass) -> GtObject {
        GtObject { bbox, speed: 0.0, class }
    }

    fn pedestrian(x: f64, y: f64) -> Box3 {
        Box3 { x, y, z: -1.0, l: 0.5, w: 0.5, h: 1.8, yaw: 0.0 }
    }

    fn with_classes(g: ClassGroup) -> EvalConfig {
        EvalConfig { classes: g, ..EvalConfig::default() }
    }

    /// A car and a pedestrian; a detection on the pedestrian (best score), a false alarm, then
    /// one on the car.
    fn car_and_pedestrian(classes: Vec<ObjectClass>) -> (GtFrame, FrameDetections) {
        let gt = GtFrame {
            frame: 0,
            objects: vec![
                object(car(10.0, 0.0), ObjectClass::Car),
                object(pedestrian(5.0, 4.0), ObjectClass::Pedestrian),
            ],
        };
        let mut d =
            dets(0, &[(pedestrian(5.0, 4.0), 0.95), (car(30.0, 20.0), 0.8), (car(10.0, 0.0), 0.6)]);
        d.classes = classes;
        (gt, d)
    }

    #[test]
    fn each_class_group_ignores_the_others_ground_truth() {
        let (gt, d) = car_and_pedestrian(vec![]);
        let pairs = [FramePair { gt: &gt, detections: &d }];
        let ap = |g: ClassGroup| evaluate(&pairs, &with_classes(g)).ap(0.5).unwrap();
        // vehicle: the pedestrian's detection is neither TP nor FP: FP (false alarm), TP.
        assert!((ap(ClassGroup::Vehicle) - 50.0).abs() < 1e-9, "{}", ap(ClassGroup::Vehicle));
        // vru: TP, FP, and the car's detection ignored.
        assert!((ap(ClassGroup::Vru) - 100.0).abs() < 1e-9, "{}", ap(ClassGroup::Vru));
        // all: TP, FP, TP over two objects: 0.5 * 1 + 0.5 * 2/3.
        assert!((ap(ClassGroup::All) - 250.0 / 3.0).abs() < 1e-9, "{}", ap(ClassGroup::All));
        let m = evaluate(&pairs, &EvalConfig::default());
        assert_eq!((m.num_gt, m.num_pred), (1, 3));
        // A class-agnostic detector gets no VRU entry of its own.
        let names: Vec<&str> = m.groups.iter().map(|g| g.group.name()).collect();
        assert_eq!(names, ["vehicle", "all"]);
    }

    #[test]
    fn a_pedestrian_prediction_on_a_pedestrian_is_no_vehicle_tp_or_fp() {
        let gt = GtFrame {
            frame: 0,
            objects: vec![object(pedestrian(5.0, 4.0), ObjectClass::Pedestrian)],
        };
        let mut d = dets(0, &[(pedestrian(5.0, 4.0), 0.9)]);
        let pairs = [FramePair { gt: &gt, detections: &d }];
        let m = evaluate(&pairs, &EvalConfig::default());
        // No vehicle ground truth: no AP; the detection counts nowhere (not even as a FP).
        assert_eq!((m.ap(0.5), m.num_gt), (None, 0));
        let at = |t: &ThresholdResult| t.curve.clone();
        assert!(m.thresholds.iter().all(|t| at(t).is_none()));
        // Labelled a pedestrian, it is left out of the vehicle evaluation and is a VRU TP.
        d.classes = vec![ObjectClass::Pedestrian];
        let pairs = [FramePair { gt: &gt, detections: &d }];
        let m = evaluate(&pairs, &EvalConfig::default());
        assert_eq!(m.num_pred, 0);
        let vru = m.groups.iter().find(|g| g.group == ClassGroup::Vru).expect("a VRU entry");
        assert_eq!((vru.ap[1], vru.num_gt, vru.num_pred), ((0.5, Some(100.0)), 1, 1));
    }

    #[test]
    fn labelled_predictions_outside_the_group_are_left_out() {
        let (gt, d) =
            car_and_pedestrian(vec![ObjectClass::Pedestrian, ObjectClass::Car, ObjectClass::Car]);
        let pairs = [FramePair { gt: &gt, detections: &d }];
        let m = evaluate(&pairs, &EvalConfig::default());
        assert_eq!(m.num_pred, 2);
        assert!((m.ap(0.5).unwrap() - 50.0).abs() < 1e-9);
        let json = m.to_json();
        assert_eq!(json["classes"], "vehicle");
        assert_eq!(json["groups"]["vru"]["AP@0.5"], 100.0);
        assert_eq!(json["groups"]["vehicle"]["AP@0.5"], json["AP@0.5"]);
    }

    #[test]
    fn a_detector_shifted_along_the_heading_reports_longitudinal_error() {
        let mut gts = Vec::new();
        let mut ds = Vec::new();
        for (k, yaw) in [0.0f64, 0.8, -2.0, 3.0].into_iter().enumerate() {
            let g = Box3 { yaw, ..car(5.0 * k as f64, -3.0) };
            let p = Box3 { x: g.x + 0.3 * yaw.cos(), y: g.y + 0.3 * yaw.sin(), ..g };
            gts.push(GtFrame { frame: k as u64, objects: vec![object(g, ObjectClass::Car)] });
            ds.push(dets(k as u64, &[(p, 0.9)]));
        }
        let m = run(&gts, &ds);
        let e = m.tp_errors.all.expect("true positives");
        assert_eq!(e.count, 4);
        assert!((e.longitudinal - 0.3).abs() < 1e-9 && (e.longitudinal_bias - 0.3).abs() < 1e-9);
        assert!(e.lateral < 1e-9 && e.size < 1e-12 && e.yaw < 1e-12, "{e:?}");
        assert!((m.mean_center_error.unwrap() - 0.3).abs() < 1e-9);
        let by: Vec<usize> =
            m.tp_errors.by_speed.iter().map(|(_, e)| e.map_or(0, |e| e.count)).collect();
        assert_eq!(by, [4, 0, 0]);
        assert!(
            (m.to_json()["tp_errors"]["static"]["longitudinal"].as_f64().unwrap() - 0.3).abs()
                < 1e-9
        );
    }
}
