//! The penalty-reduced focal loss of centre heat maps (CenterNet, CenterPoint): a cell at a
//! box's peak (target 1) is pulled to 1, the others to 0, less so the nearer they are to a peak
//! (target y in (0, 1) weighs them by (1 - y)^beta). Normalised by the number of peaks.

use candle_core::{Result, Tensor};

/// Exponents of the loss; CenterNet's alpha 2, beta 4 by default.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeatLoss {
    pub alpha: f64,
    pub beta: f64,
}

impl Default for HeatLoss {
    fn default() -> Self {
        HeatLoss { alpha: 2.0, beta: 4.0 }
    }
}

impl HeatLoss {
    /// `logits` and heat `targets` in [0, 1] (same shape; exactly 1 at peaks) -> a scalar.
    pub fn forward(&self, logits: &Tensor, targets: &Tensor) -> Result<Tensor> {
        let y = targets.to_dtype(logits.dtype())?;
        let peak = y.ge(1.0)?.to_dtype(logits.dtype())?;
        let not_peak = peak.affine(-1.0, 1.0)?;
        // ln p and ln(1 - p) from the logits, stably: -softplus(-x) and -softplus(x).
        let softplus =
            |x: &Tensor| -> Result<Tensor> { x.relu()? + (x.abs()?.neg()?.exp()? + 1.0)?.log()? };
        let log_p = softplus(&logits.neg()?)?.neg()?;
        let log_not_p = softplus(logits)?.neg()?;
        let p = candle_nn::ops::sigmoid(logits)?;
        let pos = (p.affine(-1.0, 1.0)?.powf(self.alpha)? * log_p)?.mul(&peak)?;
        let weight = y.affine(-1.0, 1.0)?.powf(self.beta)?;
        let neg = ((weight * p.powf(self.alpha)?)? * log_not_p)?.mul(&not_peak)?;
        let num_peaks = peak.sum_all()?.to_dtype(candle_core::DType::F32)?.to_scalar::<f32>()?;
        (pos + neg)?.sum_all()?.neg()? / num_peaks.max(1.0) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn matches_hand_values() {
        // x = 0 at a peak: (1 - 0.5)^2 ln 2 = 0.1732868; x = 1 at heat 0.5:
        // (1 - 0.5)^4 sigmoid(1)^2 softplus(1) = 0.0625 * 0.5344466 * 1.3132617 = 0.0438659;
        // x = -2 at heat 0: sigmoid(-2)^2 softplus(-2) = 0.0142087 * 0.1269280 = 0.0018035.
        let x = Tensor::new(&[0f32, 1.0, -2.0], &Device::Cpu).unwrap();
        let y = Tensor::new(&[1f32, 0.5, 0.0], &Device::Cpu).unwrap();
        let l = HeatLoss::default().forward(&x, &y).unwrap().to_scalar::<f32>().unwrap();
        assert!((l - (0.1732868 + 0.0438659 + 0.0018035)).abs() < 1e-5, "{l}");
    }

    #[test]
    fn a_cell_near_a_peak_is_pushed_down_less() {
        let x = Tensor::new(&[2f32], &Device::Cpu).unwrap();
        let near = Tensor::new(&[0.9f32], &Device::Cpu).unwrap();
        let far = Tensor::new(&[0f32], &Device::Cpu).unwrap();
        let f =
            |y: &Tensor| HeatLoss::default().forward(&x, y).unwrap().to_scalar::<f32>().unwrap();
        assert!(f(&near) < f(&far) * 0.01, "{} vs {}", f(&near), f(&far));
    }
}
