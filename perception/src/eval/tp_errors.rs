//! How far true positives are off, in the ground truth's own axes: longitudinal (along its
//! heading, where a box drawn at another time lies), lateral, size and yaw. This is how a
//! detector is diagnosed: time misalignment shows as a longitudinal bias on moving objects.

use super::speed::SpeedBin;
use serde_json::{json, Value};
use sim::geometry::{angle_diff, Box3};

/// One true positive's errors (prediction minus ground truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TpError {
    /// Centre offset along the ground truth's heading, m (signed: + ahead of it).
    pub longitudinal: f64,
    /// Centre offset across it, m (signed: + to its left).
    pub lateral: f64,
    /// Mean absolute difference of length, width and height, m.
    pub size: f64,
    /// Absolute heading difference, rad in [0, pi].
    pub yaw: f64,
}

impl TpError {
    pub fn of(pred: &Box3, gt: &Box3) -> TpError {
        let (s, c) = gt.yaw.sin_cos();
        let (dx, dy) = (pred.x - gt.x, pred.y - gt.y);
        TpError {
            longitudinal: c * dx + s * dy,
            lateral: -s * dx + c * dy,
            size: ((pred.l - gt.l).abs() + (pred.w - gt.w).abs() + (pred.h - gt.h).abs()) / 3.0,
            yaw: angle_diff(pred.yaw, gt.yaw).abs(),
        }
    }
}

/// Means over a set of true positives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TpErrorSummary {
    pub count: usize,
    /// Mean |longitudinal|.
    pub longitudinal: f64,
    /// Mean signed longitudinal (a box drawn in the past lags behind: negative).
    pub longitudinal_bias: f64,
    /// Mean |lateral|.
    pub lateral: f64,
    pub size: f64,
    pub yaw: f64,
}

impl TpErrorSummary {
    /// None without true positives.
    pub fn of(errors: &[TpError]) -> Option<TpErrorSummary> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len() as f64;
        let mean = |f: &dyn Fn(&TpError) -> f64| errors.iter().map(f).sum::<f64>() / n;
        Some(TpErrorSummary {
            count: errors.len(),
            longitudinal: mean(&|e| e.longitudinal.abs()),
            longitudinal_bias: mean(&|e| e.longitudinal),
            lateral: mean(&|e| e.lateral.abs()),
            size: mean(&|e| e.size),
            yaw: mean(&|e| e.yaw),
        })
    }

    pub fn to_json(&self) -> Value {
        json!({
            "count": self.count,
            "longitudinal": self.longitudinal,
            "longitudinal_bias": self.longitudinal_bias,
            "lateral": self.lateral,
            "size": self.size,
            "yaw": self.yaw,
        })
    }
}

/// The breakdown of `metrics.json`: every true positive, then per speed bin.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TpErrorBreakdown {
    pub all: Option<TpErrorSummary>,
    pub by_speed: Vec<(SpeedBin, Option<TpErrorSummary>)>,
}

impl TpErrorBreakdown {
    /// From `(speed bin of the ground truth, error)` of every true positive.
    pub fn of(tps: &[(SpeedBin, TpError)]) -> TpErrorBreakdown {
        let all: Vec<TpError> = tps.iter().map(|t| t.1).collect();
        let by_speed = SpeedBin::ALL
            .iter()
            .map(|&b| {
                let e: Vec<TpError> = tps.iter().filter(|t| t.0 == b).map(|t| t.1).collect();
                (b, TpErrorSummary::of(&e))
            })
            .collect();
        TpErrorBreakdown { all: TpErrorSummary::of(&all), by_speed }
    }

    pub fn to_json(&self) -> Value {
        let mut m = serde_json::Map::new();
        m.insert("all".into(), self.all.map_or(Value::Null, |s| s.to_json()));
        for (b, s) in &self.by_speed {
            m.insert(b.name().into(), s.map_or(Value::Null, |s| s.to_json()));
        }
        Value::Object(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shift_along_the_heading_is_longitudinal_only() {
        let yaw: f64 = 0.7;
        let gt = Box3 { x: 3.0, y: -2.0, z: -1.0, l: 4.5, w: 1.9, h: 1.5, yaw };
        let ahead = Box3 { x: gt.x + 0.3 * yaw.cos(), y: gt.y + 0.3 * yaw.sin(), ..gt };
        let e = TpError::of(&ahead, &gt);
        assert!((e.longitudinal - 0.3).abs() < 1e-12 && e.lateral.abs() < 1e-12, "{e:?}");
        assert_eq!((e.size, e.yaw), (0.0, 0.0));
        let left = Box3 { x: gt.x - 0.2 * yaw.sin(), y: gt.y + 0.2 * yaw.cos(), ..gt };
        let e = TpError::of(&left, &gt);
        assert!(e.longitudinal.abs() < 1e-12 && (e.lateral - 0.2).abs() < 1e-12, "{e:?}");
        let turned = Box3 { yaw: yaw - 3.0, l: 4.2, w: 2.2, h: 1.2, ..gt };
        let e = TpError::of(&turned, &gt);
        assert!((e.yaw - 3.0).abs() < 1e-12 && (e.size - 0.3).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn the_bias_keeps_the_sign_the_mean_error_drops() {
        let e = |l: f64| TpError { longitudinal: l, lateral: 0.0, size: 0.0, yaw: 0.0 };
        let s = TpErrorSummary::of(&[e(-0.5), e(-0.3), e(0.2)]).unwrap();
        assert!(
            (s.longitudinal - 1.0 / 3.0).abs() < 1e-12 && (s.longitudinal_bias + 0.2).abs() < 1e-12
        );
        assert_eq!(TpErrorSummary::of(&[]), None);
    }
}
