//! TempFusion's transformer decoder layer (post-norm): hybrid self-attention of the queries
//! (current + memory t-1) over themselves and the older memory (keys and values position-
//! embedded), cross-attention to the global
//! tokens, feed-forward block; each followed by a residual and a layer norm.

use crate::nn::{linear, LayerNorm, Linear, MultiHeadAttention};
use candle_core::{Result, Tensor};
use candle_nn::{Module, VarBuilder};

#[derive(Debug, Clone)]
pub struct HybridDecoderLayer {
    self_attn: MultiHeadAttention,
    cross_attn: MultiHeadAttention,
    ffn_in: Linear,
    ffn_out: Linear,
    norm_self: LayerNorm,
    norm_cross: LayerNorm,
    norm_ffn: LayerNorm,
}

/// Features with their position embeddings, both `[N, D]`.
pub struct Embedded<'a> {
    pub features: &'a Tensor,
    pub pos: &'a Tensor,
}

impl HybridDecoderLayer {
    pub fn new(vb: VarBuilder, d: usize, heads: usize, ffn: usize) -> Result<Self> {
        Ok(HybridDecoderLayer {
            self_attn: MultiHeadAttention::new(vb.pp("self_attn"), d, heads)?,
            cross_attn: MultiHeadAttention::new(vb.pp("cross_attn"), d, heads)?,
            ffn_in: linear(d, ffn, vb.pp("ffn_in"))?,
            ffn_out: linear(ffn, d, vb.pp("ffn_out"))?,
            norm_self: LayerNorm::new(vb.pp("norm_self"), d, 1e-5)?,
            norm_cross: LayerNorm::new(vb.pp("norm_cross"), d, 1e-5)?,
            norm_ffn: LayerNorm::new(vb.pp("norm_ffn"), d, 1e-5)?,
        })
    }

    /// `queries` attend to themselves and `extra` (older memory; may be empty), then to
    /// `global` when given. Returns `[Q, D]`.
    pub fn forward(
        &self,
        queries: Embedded,
        extra: Option<Embedded>,
        global: Option<Embedded>,
    ) -> Result<Tensor> {
        let b = |t: &Tensor| t.unsqueeze(0);
        let (keys, kpos) = match &extra {
            Some(e) => (
                Tensor::cat(&[queries.features, e.features], 0)?,
                Tensor::cat(&[queries.pos, e.pos], 0)?,
            ),
            None => (queries.features.clone(), queries.pos.clone()),
        };
        let q = (queries.features + queries.pos)?;
        // Keys and values both carry the position embedding: with values of content only, no
        // query could read where its match in the memory lies, and the displacement that
        // reveals an object's velocity would never enter the features.
        let kv = b(&(&keys + &kpos)?)?;
        let sa = self.self_attn.forward(&b(&q)?, &kv, &kv, None)?.squeeze(0)?;
        let mut x = self.norm_self.forward(&(queries.features + sa)?)?;
        if let Some(g) = global {
            let q = (&x + queries.pos)?;
            let k = (g.features + g.pos)?;
            let ca =
                self.cross_attn.forward(&b(&q)?, &b(&k)?, &b(g.features)?, None)?.squeeze(0)?;
            x = self.norm_cross.forward(&(x + ca)?)?;
        }
        let f = self.ffn_out.forward(&self.ffn_in.forward(&x)?.relu()?)?;
        self.norm_ffn.forward(&(x + f)?)
    }
}
