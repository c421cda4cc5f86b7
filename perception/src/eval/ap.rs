//! Precision/recall over globally score-sorted detections and VOC all-point interpolated AP.

/// Precision and recall after each detection, in the order given (descending score).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PrCurve {
    pub precision: Vec<f64>,
    pub recall: Vec<f64>,
}

/// The curve of detections labelled TP (`true`) or FP, against `num_gt` positives (> 0).
pub fn pr_curve(is_tp: &[bool], num_gt: usize) -> PrCurve {
    assert!(num_gt > 0, "recall needs at least one ground-truth object");
    let (mut tp, mut curve) = (0usize, PrCurve::default());
    for (i, &hit) in is_tp.iter().enumerate() {
        tp += hit as usize;
        curve.precision.push(tp as f64 / (i + 1) as f64);
        curve.recall.push(tp as f64 / num_gt as f64);
    }
    curve
}

/// VOC all-point interpolated AP in [0, 1]: the area under the precision envelope (precision
/// made non-increasing in recall) over recall from 0 to 1.
pub fn voc_ap(curve: &PrCurve) -> f64 {
    let mrec: Vec<f64> =
        [0.0].into_iter().chain(curve.recall.iter().copied()).chain([1.0]).collect();
    let mut mpre: Vec<f64> =
        [0.0].into_iter().chain(curve.precision.iter().copied()).chain([0.0]).collect();
    for i in (0..mpre.len() - 1).rev() {
        mpre[i] = mpre[i].max(mpre[i + 1]);
    }
    (1..mrec.len())
        .filter(|&i| mrec[i] != mrec[i - 1])
        .map(|i| (mrec[i] - mrec[i - 1]) * mpre[i])
        .sum()
}

/// AP in percent of TP/FP-labelled detections sorted by descending score; `None` without
/// ground truth (AP is undefined there, and reported as null rather than NaN).
pub fn average_precision(is_tp: &[bool], num_gt: usize) -> Option<f64> {
    (num_gt > 0).then(|| 100.0 * voc_ap(&pr_curve(is_tp, num_gt)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-9)
    }

    #[test]
    fn perfect_detector_scores_100() {
        assert!(close(average_precision(&[true; 5], 5), 100.0));
    }

    #[test]
    fn hand_computed_orderings() {
        // TP FP TP of 2 GT: recall 0.5 at precision 1, then 1 at 2/3 -> 0.5 + 0.5 * 2/3.
        assert!(close(average_precision(&[true, false, true], 2), 100.0 * (0.5 + 1.0 / 3.0)));
        // FP first: precision 1/2 at recall 1/2 and 2/3 at recall 1; the envelope lifts the first.
        assert!(close(average_precision(&[false, true, true], 2), 100.0 * 2.0 / 3.0));
        // Half the objects found, without FPs: 50.
        assert!(close(average_precision(&[true, true], 4), 50.0));
        // TP FP FP TP of 3 GT: 1/3 * 1 + 1/3 * 1/2, the last third never recalled.
        assert!(close(
            average_precision(&[true, false, false, true], 3),
            100.0 * (1.0 / 3.0 + 1.0 / 6.0)
        ));
    }

    #[test]
    fn empty_inputs_are_defined() {
        assert!(close(average_precision(&[], 3), 0.0));
        assert!(close(average_precision(&[false, false], 3), 0.0));
        assert_eq!(average_precision(&[false], 0), None);
        assert_eq!(average_precision(&[], 0), None);
    }
}
