//! Per-frame greedy matching of predictions to ground truth (conventions.md "Detection scoring" 3).

use crate::boxes::rotated_bev_iou;
use sim::geometry::Box3;

/// Rotated BEV IoU of every prediction (rows) with every ground-truth box (columns).
pub fn iou_matrix(preds: &[Box3], gts: &[Box3]) -> Vec<Vec<f64>> {
    preds.iter().map(|p| gts.iter().map(|g| rotated_bev_iou(p, g)).collect()).collect()
}

/// Predictions, given in descending score, each take the still unmatched ground truth of highest
/// IoU (lowest index on ties). At IoU >= `thr` that is a match (a TP) and the ground truth is
/// used up; otherwise the prediction is a FP and takes nothing. Returns each prediction's match.
pub fn match_greedy(ious: &[Vec<f64>], num_gt: usize, thr: f64) -> Vec<Option<usize>> {
    let mut taken = vec![false; num_gt];
    ious.iter()
        .map(|row| {
            let best =
                (0..num_gt).filter(|&g| !taken[g]).fold(
                    None,
                    |best: Option<usize>, g| match best {
                        Some(b) if row[b] >= row[g] => Some(b),
                        _ => Some(g),
                    },
                );
            let hit = best.filter(|&g| row[g] >= thr);
            if let Some(g) = hit {
                taken[g] = true;
            }
            hit
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn higher_scores_match_first_and_use_the_ground_truth_up() {
        // Prediction 0 (best score) overlaps both GT, GT 1 more; prediction 1 only overlaps GT 1.
        let ious = vec![vec![0.6, 0.8], vec![0.0, 0.9], vec![0.55, 0.0]];
        assert_eq!(match_greedy(&ious, 2, 0.5), vec![Some(1), None, Some(0)]);
    }

    #[test]
    fn a_miss_below_threshold_takes_nothing() {
        let ious = vec![vec![0.3], vec![0.7]];
        assert_eq!(match_greedy(&ious, 1, 0.5), vec![None, Some(0)]);
        assert_eq!(match_greedy(&ious, 1, 0.3), vec![Some(0), None]);
    }

    #[test]
    fn no_ground_truth_means_no_matches() {
        assert_eq!(match_greedy(&[vec![], vec![]], 0, 0.5), vec![None, None]);
    }
}
