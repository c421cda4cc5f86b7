//! Relative-motion attention (our addition to TempFusion, streamlts.md "Our choices"): each
//! current query attends over every memory entry with logits from content and from the pair's
//! relative motion, and reads back a value built from that relative motion: the displacement
//! from the entry to the query, the time between them as the model is told it (the difference
//! of their ages), and the velocity they imply (displacement / time).
//!
//! Why: the decoder's attention mixes absolute position embeddings, so an object's velocity
//! (the displacement between a query and its match in the memory) has to be recovered as a
//! difference of sines, which the synthetic time experiment showed is not learned in 15,000
//! steps (results/streamlts_synthetic). Given the implied velocity directly, LQDet only has to
//! pick the right match and multiply by the query's age. Under frame-wise time the "time
//! between" is the frame ages' difference, so that ablation never reads point times here either.

use crate::nn::{linear, linear_no_bias, Linear};
use candle_core::{DType, Device, Result, Tensor};
use candle_nn::{Init, Module, VarBuilder};

/// Features of one (query, entry) pair.
const PAIR_FEATURES: usize = 11;
/// Fastest speed a pair may imply, m/s: farther pairs cannot be the same object.
const MAX_SPEED: f64 = 60.0;
/// Shortest time between a query and an entry used to form a velocity, seconds.
const MIN_DT: f64 = 0.02;
/// Logit of an excluded pair.
const EXCLUDED: f32 = -1e4;
/// Entries each query considers (the likeliest by the prior): bounds the pairs to Q x 16.
const CANDIDATES: usize = 16;
/// Spread of the match prior on `|u - v|`, m/s.
const PRIOR_SIGMA: f32 = 5.0;

/// The queries or memory entries taking part, in the current model frame.
pub struct MotionSet<'a> {
    /// Content `[N, D]`.
    pub features: &'a Tensor,
    /// Where each was observed (at its tau), not where it is predicted to be.
    pub centres: &'a [[f64; 2]],
    /// Ages as the model is told them, seconds.
    pub ages: &'a [f64],
    /// Velocities (memory entries' predictions; zero for current queries), m/s.
    pub velocities: &'a [[f64; 2]],
}

#[derive(Debug, Clone)]
pub struct MotionMatch {
    q: Linear,
    k: Linear,
    bias_in: Linear,
    bias_out: Linear,
    value_in: Linear,
    value_out: Linear,
    out: Linear,
    hidden: usize,
}

/// Of a query at `p` with age `a` and an entry at `e` with age `b` and velocity `v`:
/// `[dx, dy, dt, ux, uy, |u|, ux - vx, uy - vy, |u - v|]` in units of 10 m, 0.1 s, 10 m/s,
/// then `u * a` in metres (where constant motion puts the query at `t_aligned`); `None` when
/// the pair cannot be one object.
fn pair_features(
    p: [f64; 2],
    a: f64,
    e: [f64; 2],
    b: f64,
    v: [f64; 2],
) -> Option<[f32; PAIR_FEATURES]> {
    let (dx, dy) = (p[0] - e[0], p[1] - e[1]);
    let dt = b - a;
    if dt < MIN_DT {
        return None;
    }
    let (ux, uy) = (dx / dt, dy / dt);
    let speed = ux.hypot(uy);
    if speed > MAX_SPEED {
        return None;
    }
    let (rx, ry) = (ux - v[0], uy - v[1]);
    let f = [dx / 10.0, dy / 10.0, dt / 0.1, ux / 10.0, uy / 10.0, speed / 10.0];
    // The constant-velocity displacement from the query's observation to t_aligned, metres.
    let r = [rx / 10.0, ry / 10.0, rx.hypot(ry) / 10.0, ux * a, uy * a];
    let mut out = [0.0f32; PAIR_FEATURES];
    for (o, x) in out.iter_mut().zip(f.into_iter().chain(r)) {
        *o = x as f32;
    }
    Some(out)
}

impl MotionMatch {
    /// Content width `d`, pair MLPs `hidden` wide; output `[Q, d]`.
    pub fn new(vb: VarBuilder, d: usize, hidden: usize) -> Result<Self> {
        Ok(MotionMatch {
            q: linear_no_bias(d, hidden, vb.pp("q"))?,
            k: linear_no_bias(d, hidden, vb.pp("k"))?,
            bias_in: linear(PAIR_FEATURES, hidden, vb.pp("bias.0"))?,
            bias_out: linear(hidden, 1, vb.pp("bias.1"))?,
            value_in: linear(PAIR_FEATURES, hidden, vb.pp("value.0"))?,
            value_out: linear(hidden, hidden, vb.pp("value.1"))?,
            // Starts near zero, so an untrained read does not disturb the features it joins
            // (with the default initialisation the first loss doubled and static boxes were
            // placed 0.5 m off after 5000 steps; measured), yet every parameter learns.
            out: Linear::new(
                vb.pp("out").get_with_hints(
                    (d, hidden),
                    "weight",
                    Init::Randn { mean: 0.0, stdev: 1e-3 },
                )?,
                Some(vb.pp("out").get_with_hints(d, "bias", Init::Const(0.0))?),
            ),
            hidden,
        })
    }

    /// `[Q, d]`: what each current query reads from the memory.
    pub fn forward(&self, queries: &MotionSet, entries: &MotionSet) -> Result<Tensor> {
        let (nq, ne, h) = (queries.centres.len(), entries.centres.len(), self.hidden);
        let dev: Device = queries.features.device().clone();
        // Each query's CANDIDATES most likely entries by the fixed prior (an entry whose own
        // velocity explains the displacement, sigma 5 m/s; early on, with velocities still near
        // zero, it favours the slow explanation, so static queries keep their own entries);
        // impossible pairs never take part. Unused slots point at entry 0 and are closed.
        let c = CANDIDATES.min(ne.max(1));
        let mut feats = Vec::with_capacity(nq * c * PAIR_FEATURES);
        let (mut prior, mut open, mut picked) =
            (Vec::with_capacity(nq * c), Vec::with_capacity(nq * c), Vec::with_capacity(nq * c));
        let mut row: Vec<(f32, usize, [f32; PAIR_FEATURES])> = Vec::with_capacity(ne);
        for i in 0..nq {
            row.clear();
            for j in 0..ne {
                let f = pair_features(
                    queries.centres[i],
                    queries.ages[i],
                    entries.centres[j],
                    entries.ages[j],
                    entries.velocities[j],
                );
                if let Some(f) = f {
                    let r = 10.0 * f[8];
                    row.push((-(r * r) / (2.0 * PRIOR_SIGMA * PRIOR_SIGMA), j, f));
                }
            }
            row.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            for k in 0..c {
                let (p, j, f) = row.get(k).copied().unwrap_or((EXCLUDED, 0, [0.0; PAIR_FEATURES]));
                feats.extend(f);
                prior.push(p);
                open.push(if k < row.len() { 1.0f32 } else { 0.0 });
                picked.push((i * ne + j) as u32);
            }
        }
        if ne == 0 {
            return Tensor::zeros((nq, self.out.weight().dim(0)?), DType::F32, &dev);
        }
        let pairs = Tensor::from_vec(feats, (nq * c, PAIR_FEATURES), &dev)?;
        let bias =
            self.bias_out.forward(&self.bias_in.forward(&pairs)?.relu()?)?.reshape((nq, c))?;
        // Content matters: without it static boxes were mismatched (measured).
        let content = self
            .q
            .forward(queries.features)?
            .matmul(&self.k.forward(entries.features)?.t()?)?
            .affine(1.0 / (h as f64).sqrt(), 0.0)?
            .flatten_all()?
            .index_select(&Tensor::from_vec(picked, nq * c, &dev)?, 0)?
            .reshape((nq, c))?;
        let prior = Tensor::from_vec(prior, (nq, c), &dev)?;
        // Weights over the possible pairs only (a closed slot's weight is zeroed, so a query
        // with none reads nothing). No "attend to nothing" slot: with one, training learned to
        // send every weight there before the pairs' motion became useful (measured).
        let open = Tensor::from_vec(open, (nq, c), &dev)?;
        let weights = (crate::nn::softmax_last_dim(&((content + bias)? + prior)?)? * open)?;
        // Values carry the pair's motion only (the entries' content already reaches the
        // queries through the decoder's attention).
        let values =
            self.value_out.forward(&self.value_in.forward(&pairs)?.relu()?)?.reshape((nq, c, h))?;
        let read = weights.unsqueeze(1)?.matmul(&values)?.squeeze(1)?;
        self.out.forward(&read)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_give_the_implied_velocity_and_exclude_impossible_matches() {
        // An entry 1.5 m behind the query, 0.1 s older: 15 m/s along +x.
        let f = pair_features([11.5, 2.0], 0.02, [10.0, 2.0], 0.12, [14.0, 0.0]).unwrap();
        assert!((f[3] - 1.5).abs() < 1e-6 && f[4].abs() < 1e-6, "{f:?}");
        assert!((f[6] - 0.1).abs() < 1e-6, "{f:?}");
        // 8 m in 0.1 s is 80 m/s: not one object; nor an entry younger than the query.
        assert!(pair_features([18.0, 2.0], 0.02, [10.0, 2.0], 0.12, [0.0; 2]).is_none());
        assert!(pair_features([10.0, 2.0], 0.12, [10.0, 2.0], 0.02, [0.0; 2]).is_none());
    }
}
