//! Multi-head attention with q/k/v/output projections, on ops that all have a backward.

use super::linear::{linear, Linear};
use super::scaled_dot_product::scaled_dot_product_attention;
use candle_core::{Result, Tensor};
use candle_nn::{Module, VarBuilder};

#[derive(Debug, Clone)]
pub struct MultiHeadAttention {
    q: Linear,
    k: Linear,
    v: Linear,
    out: Linear,
    heads: usize,
}

impl MultiHeadAttention {
    /// Projections `q`, `k`, `v`, `out`, each `d_model -> d_model` with bias.
    pub fn new(vb: VarBuilder, d_model: usize, heads: usize) -> Result<Self> {
        if heads == 0 || !d_model.is_multiple_of(heads) {
            candle_core::bail!("d_model {d_model} is not divisible by {heads} heads");
        }
        Ok(Self {
            q: linear(d_model, d_model, vb.pp("q"))?,
            k: linear(d_model, d_model, vb.pp("k"))?,
            v: linear(d_model, d_model, vb.pp("v"))?,
            out: linear(d_model, d_model, vb.pp("out"))?,
            heads,
        })
    }

    /// `query [B, Lq, D]`, `key`/`value [B, Lk, D]`, optional additive `key_bias [B, Lk]` (0, or
    /// -inf at padded keys) -> `[B, Lq, D]`.
    pub fn forward(
        &self,
        query: &Tensor,
        key: &Tensor,
        value: &Tensor,
        key_bias: Option<&Tensor>,
    ) -> Result<Tensor> {
        let (b, lq, d) = query.dims3()?;
        let lk = key.dim(1)?;
        let dh = d / self.heads;
        let split =
            |x: Tensor, l: usize| x.reshape((b, l, self.heads, dh))?.transpose(1, 2)?.contiguous();
        let q = split(self.q.forward(query)?, lq)?;
        let k = split(self.k.forward(key)?, lk)?;
        let v = split(self.v.forward(value)?, lk)?;
        let att = scaled_dot_product_attention(&q, &k, &v, key_bias)?;
        self.out.forward(&att.transpose(1, 2)?.reshape((b, lq, d))?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device, D};
    use candle_nn::VarMap;

    #[test]
    fn every_parameter_gets_a_gradient_and_mask_hides_keys() {
        let vm = VarMap::new();
        let dev = Device::Cpu;
        let att =
            MultiHeadAttention::new(VarBuilder::from_varmap(&vm, DType::F32, &dev), 16, 4).unwrap();
        let q = crate::nn::seeded::randn(105, 0.0, 1.0, (2, 5, 16), candle_core::DType::F32);
        let kv = crate::nn::seeded::randn(106, 0.0, 1.0, (2, 7, 16), candle_core::DType::F32);
        let y = att.forward(&q, &kv, &kv, None).unwrap();
        assert_eq!(y.dims(), &[2, 5, 16]);
        let g = y.sqr().unwrap().sum_all().unwrap().backward().unwrap();
        for (name, var) in vm.data().lock().unwrap().iter() {
            let gv = g.get(var.as_tensor()).unwrap_or_else(|| panic!("{name} has no gradient"));
            let n: f32 = gv.abs().unwrap().sum_all().unwrap().to_scalar().unwrap();
            assert!(n > 0.0, "{name} has a zero gradient");
        }
        // Masking the last 3 keys equals dropping them.
        let mut m = vec![0f32; 7];
        m[4..].iter_mut().for_each(|v| *v = f32::NEG_INFINITY);
        let mask = Tensor::from_vec([m.clone(), m].concat(), (2, 7), &dev).unwrap();
        let a = att.forward(&q, &kv, &kv, Some(&mask)).unwrap();
        let kv4 = kv.narrow(1, 0, 4).unwrap();
        let b = att.forward(&q, &kv4, &kv4, None).unwrap();
        let err: f32 = (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .max_keepdim(D::Minus1)
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert!(err < 1e-5);
    }
}
