//! Named loss terms of one training step.

use candle_core::{Result, Tensor};

/// Scalar loss tensors by name; the training loss is their sum.
#[derive(Default, Clone)]
pub struct Losses {
    parts: Vec<(String, Tensor)>,
}

impl Losses {
    pub fn push(&mut self, name: &str, value: Tensor) {
        self.parts.push((name.to_string(), value));
    }

    /// Append `other`'s parts, each name prefixed with `prefix` and a dot.
    pub fn extend_prefixed(&mut self, prefix: &str, other: Losses) {
        for (n, t) in other.parts {
            self.parts.push((format!("{prefix}.{n}"), t));
        }
    }

    /// Keep only the parts whose name `keep` accepts.
    pub fn retain(&mut self, keep: impl Fn(&str) -> bool) {
        self.parts.retain(|(n, _)| keep(n));
    }

    /// The sum of all parts (a scalar tensor; an error when there are none).
    pub fn total(&self) -> Result<Tensor> {
        let mut it = self.parts.iter().map(|(_, t)| t);
        let first =
            it.next().ok_or_else(|| candle_core::Error::Msg("no loss terms".into()))?.clone();
        it.try_fold(first, |acc, t| acc + t)
    }

    /// Part values, in insertion order.
    pub fn values(&self) -> Result<Vec<(String, f32)>> {
        self.parts
            .iter()
            .map(|(n, t)| Ok((n.clone(), t.to_dtype(candle_core::DType::F32)?.to_scalar::<f32>()?)))
            .collect()
    }

    /// The part-wise mean of several samples' losses (same part names in the same order).
    pub fn mean(all: &[Losses]) -> Result<Losses> {
        let n = all.len() as f64;
        let first =
            all.first().ok_or_else(|| candle_core::Error::Msg("mean of no losses".into()))?;
        let mut out = Losses::default();
        for (i, (name, _)) in first.parts.iter().enumerate() {
            let mut sum = first.parts[i].1.clone();
            for l in &all[1..] {
                sum = (sum + &l.parts[i].1)?;
            }
            out.push(name, (sum / n)?);
        }
        Ok(out)
    }
}
