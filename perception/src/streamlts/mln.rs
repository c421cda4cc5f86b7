//! The motion-aware layer norm (MLN, StreamPETR; streamlts.md "MTA"): `LN(x)` without affine
//! parameters, then scaled and shifted by functions of the encoded motion `c`:
//! `LN(x) * gamma(c) + beta(c)`, with gamma starting at 1 and beta at 0 for every `c` (zero
//! weights, biases 1 and 0), so an untrained MLN is a plain layer norm.

use crate::nn::{layer_norm, Linear};
use candle_core::{Result, Tensor};
use candle_nn::{Init, Module, VarBuilder};

#[derive(Debug, Clone)]
pub struct MotionLayerNorm {
    gamma: Linear,
    beta: Linear,
}

impl MotionLayerNorm {
    /// `c_dim` encoded-motion channels -> `dim` feature channels; parameters `gamma.*`, `beta.*`.
    pub fn new(vb: VarBuilder, c_dim: usize, dim: usize) -> Result<Self> {
        let lin = |vb: VarBuilder, bias: f64| -> Result<Linear> {
            let w = vb.get_with_hints((dim, c_dim), "weight", Init::Const(0.0))?;
            let b = vb.get_with_hints(dim, "bias", Init::Const(bias))?;
            Ok(Linear::new(w, Some(b)))
        };
        Ok(MotionLayerNorm { gamma: lin(vb.pp("gamma"), 1.0)?, beta: lin(vb.pp("beta"), 0.0)? })
    }

    /// `x [N, dim]`, `c [N, c_dim]` -> `[N, dim]`.
    pub fn forward(&self, x: &Tensor, c: &Tensor) -> Result<Tensor> {
        let n = layer_norm(x, 1e-5)?;
        (n * self.gamma.forward(c)?)? + self.beta.forward(c)?
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::ParamStore;
    use candle_core::{DType, Device};

    #[test]
    fn starts_as_layer_norm_and_every_parameter_learns() {
        let store = ParamStore::new(2);
        let mln = MotionLayerNorm::new(store.var_builder(&Device::Cpu), 6, 8).unwrap();
        let x = crate::nn::seeded::randn(140, 1.0, 2.0, (5, 8), DType::F32);
        let c = crate::nn::seeded::randn(141, 0.0, 1.0, (5, 6), DType::F32);
        let y = mln.forward(&x, &c).unwrap();
        let d: f32 = (&y - layer_norm(&x, 1e-5).unwrap())
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert!(d < 1e-6, "an untrained MLN differs from LN by {d}");
        let r = crate::nn::seeded::randn(142, 0.0, 1.0, (5, 8), DType::F32);
        let g = (y * r).unwrap().sum_all().unwrap().backward().unwrap();
        for (name, v) in store.vars() {
            let n: f32 = g.get(&v).unwrap().abs().unwrap().sum_all().unwrap().to_scalar().unwrap();
            assert!(n > 0.0, "{name} has a zero gradient");
        }
    }
}
