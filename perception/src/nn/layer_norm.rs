//! Layer norm over the last dim from composed ops, so it has a backward (candle-nn's fused
//! `LayerNorm` does not).

use candle_core::{Result, Tensor, D};
use candle_nn::{Init, VarBuilder};

/// `(x - mean) / sqrt(var + eps)` over the last dim, no affine parameters.
pub fn layer_norm(x: &Tensor, eps: f64) -> Result<Tensor> {
    let mean = x.mean_keepdim(D::Minus1)?;
    let xc = x.broadcast_sub(&mean)?;
    let var = xc.sqr()?.mean_keepdim(D::Minus1)?;
    xc.broadcast_div(&(var + eps)?.sqrt()?)
}

/// Layer norm with weight (init 1) and bias (init 0) over the last dim.
#[derive(Debug, Clone)]
pub struct LayerNorm {
    weight: Tensor,
    bias: Tensor,
    eps: f64,
}

impl LayerNorm {
    pub fn new(vb: VarBuilder, dim: usize, eps: f64) -> Result<Self> {
        Ok(Self {
            weight: vb.get_with_hints(dim, "weight", Init::Const(1.0))?,
            bias: vb.get_with_hints(dim, "bias", Init::Const(0.0))?,
            eps,
        })
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        layer_norm(x, self.eps)?.broadcast_mul(&self.weight)?.broadcast_add(&self.bias)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::check_gradient;

    #[test]
    fn gradients_reach_input_weight_and_bias() {
        check_gradient(
            &[(4, 6), (1, 6), (1, 6)],
            |v| layer_norm(&v[0], 1e-5)?.broadcast_mul(&v[1])?.broadcast_add(&v[2]),
            3,
        );
    }

    #[test]
    fn rows_are_normalised() {
        let x = crate::nn::seeded::randn(101, 2.0, 3.0, (3, 50), candle_core::DType::F32);
        let y = layer_norm(&x, 1e-6).unwrap();
        let m: Vec<f32> = y.mean(1).unwrap().to_vec1().unwrap();
        let v: Vec<f32> = y.sqr().unwrap().mean(1).unwrap().to_vec1().unwrap();
        assert!(m.iter().all(|m| m.abs() < 1e-5) && v.iter().all(|v| (v - 1.0).abs() < 1e-3));
    }
}
