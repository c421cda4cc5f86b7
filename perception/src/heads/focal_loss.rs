//! Sigmoid focal loss (Lin et al. 2017), normalised by the number of positives.

use candle_core::{Result, Tensor};

/// Focal loss parameters; the defaults are the paper's gamma 2, alpha 0.25.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FocalLoss {
    pub gamma: f64,
    pub alpha: f64,
}

impl Default for FocalLoss {
    fn default() -> Self {
        FocalLoss { gamma: 2.0, alpha: 0.25 }
    }
}

impl FocalLoss {
    /// Sum of the per-element loss of `logits` against 0/1 `targets` (same shape), divided by
    /// `max(number of positives, 1)`. A scalar tensor.
    pub fn forward(&self, logits: &Tensor, targets: &Tensor) -> Result<Tensor> {
        let y = targets.to_dtype(logits.dtype())?;
        // BCE with logits, stable form: max(x, 0) - x y + ln(1 + e^-|x|).
        let ce =
            ((logits.relu()? - (logits * &y)?)? + (logits.abs()?.neg()?.exp()? + 1.0)?.log()?)?;
        let p = candle_nn::ops::sigmoid(logits)?;
        let one_minus_y = y.affine(-1.0, 1.0)?;
        let p_t = ((&p * &y)? + (p.affine(-1.0, 1.0)? * &one_minus_y)?)?;
        let alpha_t = ((&y * self.alpha)? + (&one_minus_y * (1.0 - self.alpha))?)?;
        let modulating = p_t.affine(-1.0, 1.0)?.powf(self.gamma)?;
        let total = (alpha_t * modulating)?.mul(&ce)?.sum_all()?;
        let num_pos = y.sum_all()?.to_dtype(candle_core::DType::F32)?.to_scalar::<f32>()?.max(1.0);
        total / num_pos as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn matches_hand_values() {
        // Per element: x=0,y=1 -> 0.25 * 0.5^2 * ln 2 = 0.0433217;
        // x=2,y=0 -> 0.75 * sigmoid(2)^2 * (2 + ln(1 + e^-2)) = 1.2375586;
        // x=-3,y=1 -> 0.25 * (1 - sigmoid(-3))^2 * (3 + ln(1 + e^-3)) = 0.6915701; 2 positives.
        let x = Tensor::new(&[0f32, 2.0, -3.0], &Device::Cpu).unwrap();
        let y = Tensor::new(&[1f32, 0.0, 1.0], &Device::Cpu).unwrap();
        let l = FocalLoss::default().forward(&x, &y).unwrap().to_scalar::<f32>().unwrap();
        let expected = (0.0433217 + 1.2375586 + 0.6915701) / 2.0;
        assert!((l - expected).abs() < 1e-5, "{l} vs {expected}");
    }

    #[test]
    fn confident_right_answers_cost_almost_nothing_and_pull_the_right_way() {
        let x = Var::new(&[6f32, -6.0, 0.5], &Device::Cpu).unwrap();
        let y = Tensor::new(&[1f32, 0.0, 1.0], &Device::Cpu).unwrap();
        let loss = FocalLoss::default().forward(x.as_tensor(), &y).unwrap();
        let g = loss.backward().unwrap().get(&x).unwrap().to_vec1::<f32>().unwrap();
        // Gradient descent raises the positive logit, lowers the negative one.
        assert!(g[0] < 0.0 && g[1] > 0.0 && g[2] < 0.0, "{g:?}");
        // The easy examples get far smaller gradients than the hard one (the focal term).
        assert!(g[0].abs() < 1e-3 * g[2].abs() && g[1].abs() < 1e-2 * g[2].abs(), "{g:?}");
    }
}
