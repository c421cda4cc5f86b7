//! AdamW with decoupled weight decay whose state (m, v, step) can be saved and restored.
//!
//! `candle_nn::AdamW` keeps its moments private, so a resumed run could not continue it exactly;
//! this one exposes them by parameter name for checkpoints.

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};
use std::collections::HashMap;

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamWConfig {
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub weight_decay: f64,
}

impl Default for AdamWConfig {
    /// streamlts.md: betas 0.9 / 0.98, weight decay 0.01.
    fn default() -> Self {
        AdamWConfig { beta1: 0.9, beta2: 0.98, eps: 1e-8, weight_decay: 0.01 }
    }
}

struct Slot {
    name: String,
    var: Var,
    m: Tensor,
    v: Tensor,
}

pub struct AdamW {
    cfg: AdamWConfig,
    slots: Vec<Slot>,
    step: u64,
}

impl AdamW {
    pub fn new(vars: Vec<(String, Var)>, cfg: AdamWConfig) -> Result<Self> {
        let slots = vars
            .into_iter()
            .map(|(name, var)| {
                let z = var.zeros_like()?;
                Ok(Slot { name, m: z.clone(), v: z, var })
            })
            .collect::<Result<_>>()?;
        Ok(AdamW { cfg, slots, step: 0 })
    }

    /// Updates taken so far.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// One update at learning rate `lr`, with every gradient multiplied by `grad_scale`
    /// (gradient clipping). Parameters without a gradient keep their value and moments.
    pub fn step(&mut self, grads: &GradStore, lr: f64, grad_scale: f64) -> Result<()> {
        self.step += 1;
        let c = &self.cfg;
        let bc1 = 1.0 - c.beta1.powi(self.step as i32);
        let bc2 = 1.0 - c.beta2.powi(self.step as i32);
        for s in &mut self.slots {
            let Some(g) = grads.get(&s.var) else { continue };
            let g = (g * grad_scale)?;
            s.m = ((&s.m * c.beta1)? + (&g * (1.0 - c.beta1))?)?;
            s.v = ((&s.v * c.beta2)? + (g.sqr()? * (1.0 - c.beta2))?)?;
            let m_hat = (&s.m / bc1)?;
            let v_hat = (&s.v / bc2)?;
            let update = (m_hat / (v_hat.sqrt()? + c.eps)?)?;
            let decayed = (s.var.as_tensor() * (1.0 - lr * c.weight_decay))?;
            s.var.set(&(decayed - (update * lr)?)?)?;
        }
        Ok(())
    }

    /// Moments by `m.<name>` / `v.<name>`; the step count is kept by the caller's checkpoint.
    pub fn state(&self) -> HashMap<String, Tensor> {
        let mut out = HashMap::new();
        for s in &self.slots {
            out.insert(format!("m.{}", s.name), s.m.clone());
            out.insert(format!("v.{}", s.name), s.v.clone());
        }
        out
    }

    /// Restore moments and step; every parameter's moments must be present with its shape.
    pub fn load_state(
        &mut self,
        state: &HashMap<String, Tensor>,
        step: u64,
    ) -> std::result::Result<(), String> {
        for s in &mut self.slots {
            for (key, slot) in [("m", &mut s.m), ("v", &mut s.v)] {
                let k = format!("{key}.{}", s.name);
                let t =
                    state.get(&k).ok_or_else(|| format!("optimizer moment `{k}` is missing"))?;
                if t.shape() != s.var.shape() {
                    return Err(format!(
                        "optimizer moment `{k}` has shape {:?}, expected {:?}",
                        t.dims(),
                        s.var.dims()
                    ));
                }
                *slot = t.clone();
            }
        }
        self.step = step;
        Ok(())
    }
}

/// The global L2 norm of the gradients of `vars`, and the factor that brings it down to
/// `max_norm` (1 when it is already below).
pub fn clip_factor(grads: &GradStore, vars: &[(String, Var)], max_norm: f64) -> Result<(f64, f64)> {
    let mut sq = 0f64;
    for (_, v) in vars {
        if let Some(g) = grads.get(v) {
            sq += g.sqr()?.sum_all()?.to_dtype(candle_core::DType::F64)?.to_scalar::<f64>()?;
        }
    }
    let norm = sq.sqrt();
    Ok((norm, if norm > max_norm { max_norm / (norm + 1e-6) } else { 1.0 }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn first_step_moves_by_lr_against_the_gradient_sign() {
        // With bias correction the first Adam step is lr * g / (|g| + eps) = lr * sign(g).
        let w = Var::new(&[1f32, -2.0], &Device::Cpu).unwrap();
        let loss = (w.as_tensor() * &Tensor::new(&[3f32, -0.5], &Device::Cpu).unwrap())
            .unwrap()
            .sum_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        let cfg = AdamWConfig { weight_decay: 0.0, ..Default::default() };
        let mut opt = AdamW::new(vec![("w".into(), w.clone())], cfg).unwrap();
        opt.step(&grads, 0.1, 1.0).unwrap();
        let v = w.as_tensor().to_vec1::<f32>().unwrap();
        assert!((v[0] - 0.9).abs() < 1e-6 && (v[1] + 1.9).abs() < 1e-6, "{v:?}");
    }

    #[test]
    fn weight_decay_is_decoupled() {
        // A parameter at its loss minimum (gradient exactly 0) still shrinks by lr * wd.
        let w = Var::new(&[2f32], &Device::Cpu).unwrap();
        let loss = (w.as_tensor() - 2.0).unwrap().sqr().unwrap().sum_all().unwrap();
        let grads = loss.backward().unwrap();
        let mut opt = AdamW::new(vec![("w".into(), w.clone())], AdamWConfig::default()).unwrap();
        opt.step(&grads, 0.5, 1.0).unwrap();
        let v = w.as_tensor().to_vec1::<f32>().unwrap()[0];
        assert!((v - 2.0 * (1.0 - 0.5 * 0.01)).abs() < 1e-6, "{v}");
    }

    #[test]
    fn clip_factor_scales_to_the_limit() {
        let w = Var::new(&[0f32, 0.0], &Device::Cpu).unwrap();
        let loss = (w.as_tensor() * &Tensor::new(&[30f32, 40.0], &Device::Cpu).unwrap())
            .unwrap()
            .sum_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        let (norm, f) = clip_factor(&grads, &[("w".into(), w)], 35.0).unwrap();
        assert!((norm - 50.0).abs() < 1e-9 && (f * norm - 35.0).abs() < 1e-4);
    }
}
