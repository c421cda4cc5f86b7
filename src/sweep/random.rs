//! A sweep's `random` axes: `n` rows drawn with the sweep's `seed` (ChaCha8, so the same file
//! gives the same runs on every machine), each row one value per axis, like a `zip` row.
//!
//! ```yaml
//! seed: 7
//! random:
//!   n: 6
//!   axes:
//!     communication.latency: {uniform: [0.0, 0.3], decimals: 3}
//!     traffic.demand.period: {integers: [1, 4]}
//!     perception.model: {choice: [oracle-observed, oracle-extrapolated]}
//! ```

use rand::{Rng, SeedableRng};
use serde::Deserialize;
use serde_norway::Value;

/// The most rows a `random` section may draw.
pub const MAX_DRAWS: usize = 10_000;

/// How one axis is drawn: exactly one of `uniform` (floats in [lo, hi], rounded to `decimals`,
/// 3 by default), `integers` (in [lo, hi], both included) or `choice` (one of the values).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Draw {
    #[serde(default)]
    pub uniform: Option<[f64; 2]>,
    #[serde(default)]
    pub decimals: Option<u32>,
    #[serde(default)]
    pub integers: Option<[i64; 2]>,
    #[serde(default)]
    pub choice: Option<Vec<Value>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomSection {
    pub n: usize,
    pub axes: serde_norway::Mapping,
}

impl Draw {
    /// Why the draw is invalid, if it is.
    fn check(&self) -> Result<(), String> {
        let kinds = [self.uniform.is_some(), self.integers.is_some(), self.choice.is_some()];
        if kinds.iter().filter(|k| **k).count() != 1 {
            return Err("expected exactly one of {uniform: [lo, hi]}, {integers: [lo, hi]}, {choice: [a, b, ...]}".into());
        }
        if self.decimals.is_some() && self.uniform.is_none() {
            return Err("`decimals` rounds `uniform` draws only".into());
        }
        if let Some([lo, hi]) = self.uniform {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(format!(
                    "uniform: expected finite [lo, hi] with lo <= hi, got [{lo}, {hi}]"
                ));
            }
            if self.decimals.is_some_and(|d| d > 12) {
                return Err("decimals: expected at most 12".into());
            }
        }
        if let Some([lo, hi]) = self.integers {
            if lo > hi {
                return Err(format!("integers: expected [lo, hi] with lo <= hi, got [{lo}, {hi}]"));
            }
        }
        if self.choice.as_ref().is_some_and(Vec::is_empty) {
            return Err("choice: expected a non-empty list of values".into());
        }
        Ok(())
    }

    /// One value, as `--set` takes it.
    fn sample(&self, rng: &mut impl Rng) -> String {
        if let Some([lo, hi]) = self.uniform {
            let d = self.decimals.unwrap_or(3) as usize;
            let v = if lo == hi { lo } else { rng.random_range(lo..=hi) };
            return format!("{v:.d$}");
        }
        if let Some([lo, hi]) = self.integers {
            return rng.random_range(lo..=hi).to_string();
        }
        let c = self.choice.as_ref().expect("checked: one kind");
        super::scalar(&c[rng.random_range(0..c.len())])
    }
}

/// Why a `random` section is invalid: the axis it is about (None: the section itself) and the
/// message, which names the field.
pub type DrawError = (Option<String>, String);

/// The axes (in file order) and `n` rows of values drawn with `seed`; an error names the field
/// and, where it is one axis's, that axis.
pub fn expand(r: &RandomSection, seed: u64) -> Result<(Vec<String>, Vec<Vec<String>>), DrawError> {
    if r.n == 0 || r.n > MAX_DRAWS {
        return Err((None, format!("random.n: expected draws in [1, {MAX_DRAWS}], got {}", r.n)));
    }
    if r.axes.is_empty() {
        return Err((None, "random.axes: expected at least one axis".into()));
    }
    let mut axes = Vec::new();
    let mut draws = Vec::new();
    for (k, v) in &r.axes {
        let Value::String(k) = k else {
            return Err((None, format!("random.axes: axis {k:?} is not a dotted key")));
        };
        let bad = |e: String| (Some(k.clone()), format!("random.axes.{k}: {e}"));
        let d: Draw = serde_norway::from_value(v.clone()).map_err(|e| bad(e.to_string()))?;
        d.check().map_err(bad)?;
        axes.push(k.clone());
        draws.push(d);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let rows = (0..r.n).map(|_| draws.iter().map(|d| d.sample(&mut rng)).collect()).collect();
    Ok((axes, rows))
}
