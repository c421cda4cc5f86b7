//! Rotated BEV non-maximum suppression, as used after every detection head and before scoring.

use super::iou::rotated_bev_iou;
use sim::geometry::Box3;

/// Post-processing of raw detections: score filter, NMS, cap on the number kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmsConfig {
    /// Boxes with a score <= this are dropped before NMS.
    pub score_threshold: f64,
    /// A box is suppressed when its rotated BEV IoU with a kept, higher-scoring box exceeds this.
    pub iou_threshold: f64,
    /// At most this many boxes are kept (the highest-scoring survivors).
    pub max_boxes: usize,
}

impl Default for NmsConfig {
    /// The StreamLTS inference setting (conventions.md "Detection scoring"): 0.5, 0.1, 500.
    fn default() -> Self {
        NmsConfig { score_threshold: 0.5, iou_threshold: 0.1, max_boxes: 500 }
    }
}

/// Greedy rotated BEV NMS. Returns the indices of the kept boxes in descending score (ties in
/// index order), at most `max_out` of them. Panics if the slices differ in length.
pub fn nms<S: Copy + Into<f64>>(
    boxes: &[Box3],
    scores: &[S],
    iou_thr: f64,
    max_out: usize,
) -> Vec<usize> {
    assert_eq!(boxes.len(), scores.len(), "nms: one score per box");
    let order = by_descending_score(scores, (0..boxes.len()).collect());
    suppress(boxes, order, iou_thr, max_out)
}

/// Score filter (`> score_threshold`), then [`nms`] with the config's IoU and cap.
pub fn postprocess<S: Copy + Into<f64>>(
    boxes: &[Box3],
    scores: &[S],
    cfg: &NmsConfig,
) -> Vec<usize> {
    assert_eq!(boxes.len(), scores.len(), "postprocess: one score per box");
    let confident = (0..boxes.len()).filter(|&i| scores[i].into() > cfg.score_threshold).collect();
    let order = by_descending_score(scores, confident);
    suppress(boxes, order, cfg.iou_threshold, cfg.max_boxes)
}

/// Weighted box merging after NMS: each kept box (`kept`, in descending score as [`postprocess`]
/// returns them) becomes the score-weighted mean of the confident boxes (score `>
/// score_threshold`) that overlap it with rotated BEV IoU `>= merge_iou`, each box joining the
/// best-scoring kept box it overlaps (a kept box always joins itself). Centre and size are
/// averaged; the yaw stays the kept box's (a weighted mean turn, tried, moved AP@0.7 by less
/// than 0.3 either way).
pub fn merge_kept<S: Copy + Into<f64>>(
    boxes: &[Box3],
    scores: &[S],
    kept: &[usize],
    score_threshold: f64,
    merge_iou: f64,
) -> Vec<Box3> {
    // Sums of w * [x, y, z, l, w, h] and of w per kept box.
    let mut sums = vec![([0.0f64; 6], 0.0f64); kept.len()];
    for (j, b) in boxes.iter().enumerate() {
        let s = scores[j].into();
        if s <= score_threshold {
            continue;
        }
        let home = match kept.iter().position(|&k| k == j) {
            Some(i) => Some(i),
            None => kept.iter().position(|&k| rotated_bev_iou(&boxes[k], b) >= merge_iou),
        };
        if let Some(i) = home {
            let v = [b.x, b.y, b.z, b.l, b.w, b.h];
            sums[i].0.iter_mut().zip(v).for_each(|(a, v)| *a += s * v);
            sums[i].1 += s;
        }
    }
    kept.iter()
        .zip(&sums)
        .map(|(&k, (sv, w))| {
            let m = sv.map(|a| a / w);
            Box3 { x: m[0], y: m[1], z: m[2], l: m[3], w: m[4], h: m[5], yaw: boxes[k].yaw }
        })
        .collect()
}

fn by_descending_score<S: Copy + Into<f64>>(scores: &[S], mut idx: Vec<usize>) -> Vec<usize> {
    // Stable sort: equal scores keep index order, so the result is deterministic.
    idx.sort_by(|&i, &j| scores[j].into().total_cmp(&scores[i].into()));
    idx
}

fn suppress(boxes: &[Box3], order: Vec<usize>, iou_thr: f64, max_out: usize) -> Vec<usize> {
    let mut kept: Vec<usize> = Vec::new();
    for i in order {
        if kept.len() >= max_out {
            break;
        }
        if kept.iter().all(|&k| rotated_bev_iou(&boxes[k], &boxes[i]) <= iou_thr) {
            kept.push(i);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f64, y: f64, yaw: f64) -> Box3 {
        Box3 { x, y, z: 0.0, l: 4.0, w: 2.0, h: 1.5, yaw }
    }

    #[test]
    fn overlapping_lower_scores_are_suppressed_and_disjoint_kept() {
        let boxes =
            [car(0.0, 0.0, 0.0), car(0.3, 0.1, 0.1), car(20.0, 0.0, 0.0), car(20.5, 0.0, 0.0)];
        let scores = [0.6f32, 0.9, 0.7, 0.4];
        // Box 1 outranks its neighbour 0; box 2 outranks 3.
        assert_eq!(nms(&boxes, &scores, 0.1, 500), vec![1, 2]);
    }

    #[test]
    fn overlap_at_or_below_threshold_survives() {
        // IoU of boxes shifted by half their length is 1/3.
        let boxes = [car(0.0, 0.0, 0.0), car(2.0, 0.0, 0.0)];
        assert_eq!(nms(&boxes, &[0.9, 0.8], 0.5, 10), vec![0, 1]);
        assert_eq!(nms(&boxes, &[0.9, 0.8], 0.3, 10), vec![0]);
    }

    #[test]
    fn cap_keeps_the_best_and_ties_go_by_index() {
        let boxes: Vec<_> = (0..5).map(|i| car(10.0 * i as f64, 0.0, 0.0)).collect();
        assert_eq!(nms(&boxes, &[0.5, 0.9, 0.5, 0.8, 0.1], 0.1, 3), vec![1, 3, 0]);
    }

    #[test]
    fn postprocess_drops_low_scores_before_suppression() {
        // Box 0 is below the threshold and box 2 exactly at it (the filter is strict), so box 1 is
        // not suppressed by the dropped box 0.
        let boxes = [car(0.0, 0.0, 0.0), car(0.2, 0.0, 0.0), car(30.0, 0.0, 0.0)];
        let kept = postprocess(&boxes, &[0.45f64, 0.55, 0.5], &NmsConfig::default());
        assert_eq!(kept, vec![1]);
        let kept = postprocess(&boxes, &[0.95f64, 0.55, 0.51], &NmsConfig::default());
        assert_eq!(kept, vec![0, 2]);
    }

    #[test]
    fn merging_averages_a_kept_box_with_its_duplicates_by_score() {
        // Box 1 wins; box 0 overlaps it by an IoU in (0.5, 0.9) and joins it, box 3 (score at
        // the threshold) does not count, box 2 is a detection of its own.
        let mut b0 = car(0.5, 0.0, 0.3);
        b0.l = 5.0;
        let boxes = [b0, car(0.0, 0.0, 0.0), car(20.0, 0.0, 0.0), car(0.25, 0.0, 0.0)];
        let scores = [0.6f32, 0.9, 0.7, 0.5];
        let iou = rotated_bev_iou(&boxes[0], &boxes[1]);
        assert!(iou > 0.5 && iou < 0.9, "{iou}");
        let cfg = NmsConfig::default();
        let kept = postprocess(&boxes, &scores, &cfg);
        assert_eq!(kept, vec![1, 2]);
        let merged = merge_kept(&boxes, &scores, &kept, cfg.score_threshold, 0.5);
        assert!((merged[0].x - 0.6 * 0.5 / 1.5).abs() < 1e-6, "{:?}", merged[0]);
        assert!((merged[0].l - (0.9 * 4.0 + 0.6 * 5.0) / 1.5).abs() < 1e-6);
        assert_eq!(merged[0].yaw, 0.0, "the yaw is the kept box's");
        assert_eq!(merged[1], boxes[2]);
        // Above box 0's IoU it stays out of the merge: the kept box is unchanged.
        let strict = merge_kept(&boxes, &scores, &kept, cfg.score_threshold, 0.9);
        assert_eq!(strict[0], boxes[1]);
    }
}
