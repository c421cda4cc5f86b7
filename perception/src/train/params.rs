//! A parameter store whose initial values depend only on (seed, parameter name).
//!
//! candle's `VarMap` draws initial values from the thread RNG, so two runs never start equal;
//! this store is a `VarBuilder` backend that draws them from a ChaCha stream per name instead.

use candle_core::{DType, Device, Result, Shape, Tensor, Var};
use candle_nn::init::{Init, NormalOrUniform};
use candle_nn::var_builder::SimpleBackend;
use candle_nn::VarBuilder;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};

/// Named trainable variables, shared by clones (the model's `VarBuilder` and the trainer).
#[derive(Clone)]
pub struct ParamStore {
    seed: u64,
    vars: Arc<Mutex<BTreeMap<String, Var>>>,
}

impl ParamStore {
    pub fn new(seed: u64) -> Self {
        ParamStore { seed, vars: Arc::default() }
    }

    /// A builder that creates (or returns existing) f32 variables in this store.
    pub fn var_builder(&self, device: &Device) -> VarBuilder<'static> {
        VarBuilder::from_backend(Box::new(self.clone()), DType::F32, device.clone())
    }

    /// All variables, sorted by name.
    pub fn vars(&self) -> Vec<(String, Var)> {
        self.vars
            .lock()
            .expect("param store lock")
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }

    /// A store of the variables whose names start with one of `prefixes`, sharing them with
    /// this one (a trainer over it updates only those: the rest stay frozen). Its seed is this
    /// store's.
    pub fn subset(&self, prefixes: &[&str]) -> ParamStore {
        let vars = self
            .vars()
            .into_iter()
            .filter(|(name, _)| prefixes.iter().any(|p| name.starts_with(p)))
            .collect();
        ParamStore { seed: self.seed, vars: Arc::new(Mutex::new(vars)) }
    }

    pub fn num_parameters(&self) -> usize {
        self.vars.lock().expect("param store lock").values().map(|v| v.elem_count()).sum()
    }

    /// Current values by name (for checkpoints).
    pub fn tensors(&self) -> HashMap<String, Tensor> {
        self.vars().into_iter().map(|(k, v)| (k, v.as_tensor().clone())).collect()
    }

    /// Overwrite every variable from `values`; each must be present with the same shape.
    pub fn load(&self, values: &HashMap<String, Tensor>) -> std::result::Result<(), String> {
        self.load_except(values, |_| false).map(|_| ())
    }

    /// `load`, where a parameter for which `may_lack` holds and that `values` lacks keeps its
    /// value; returns those names.
    pub fn load_except(
        &self,
        values: &HashMap<String, Tensor>,
        may_lack: impl Fn(&str) -> bool,
    ) -> std::result::Result<Vec<String>, String> {
        let mut kept = Vec::new();
        for (name, var) in self.vars() {
            if may_lack(&name) && !values.contains_key(&name) {
                kept.push(name);
                continue;
            }
            let t = values.get(&name).ok_or_else(|| format!("parameter `{name}` is missing"))?;
            if t.shape() != var.shape() {
                return Err(format!(
                    "parameter `{name}` has shape {:?}, the model needs {:?}",
                    t.dims(),
                    var.dims()
                ));
            }
            var.set(&t.to_dtype(var.dtype()).map_err(|e| e.to_string())?)
                .map_err(|e| e.to_string())?;
        }
        Ok(kept)
    }

    fn init(
        &self,
        shape: &Shape,
        name: &str,
        init: Init,
        dtype: DType,
        dev: &Device,
    ) -> Result<Var> {
        let n = shape.elem_count();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ fnv1a(name));
        let values: Vec<f32> = match init {
            Init::Const(c) => vec![c as f32; n],
            Init::Uniform { lo, up } => (0..n).map(|_| rng.random_range(lo..up) as f32).collect(),
            Init::Randn { mean, stdev } => {
                (0..n).map(|_| (mean + stdev * normal(&mut rng)) as f32).collect()
            }
            Init::Kaiming { dist, fan, non_linearity } => {
                let std = non_linearity.gain() / (fan.for_shape(shape) as f64).sqrt();
                match dist {
                    NormalOrUniform::Uniform => {
                        let b = 3f64.sqrt() * std;
                        (0..n).map(|_| rng.random_range(-b..b) as f32).collect()
                    }
                    NormalOrUniform::Normal => {
                        (0..n).map(|_| (std * normal(&mut rng)) as f32).collect()
                    }
                }
            }
        };
        Var::from_tensor(&Tensor::from_vec(values, shape.clone(), dev)?.to_dtype(dtype)?)
    }
}

/// A standard normal sample (Box-Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// A stable 64-bit hash of a name (std's hasher may change between Rust versions).
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

impl SimpleBackend for ParamStore {
    fn get(&self, s: Shape, name: &str, h: Init, dtype: DType, dev: &Device) -> Result<Tensor> {
        if let Some(v) = self.vars.lock().expect("param store lock").get(name) {
            if v.shape() != &s {
                candle_core::bail!(
                    "parameter `{name}` requested with shape {s:?}, it has {:?}",
                    v.shape()
                );
            }
            return Ok(v.as_tensor().clone());
        }
        let v = self.init(&s, name, h, dtype, dev)?;
        self.vars.lock().expect("param store lock").insert(name.to_string(), v.clone());
        Ok(v.as_tensor().clone())
    }

    fn get_unchecked(&self, name: &str, _dtype: DType, _dev: &Device) -> Result<Tensor> {
        match self.vars.lock().expect("param store lock").get(name) {
            Some(v) => Ok(v.as_tensor().clone()),
            None => candle_core::bail!(
                "parameter `{name}` does not exist yet; create it with a shape first"
            ),
        }
    }

    fn contains_tensor(&self, name: &str) -> bool {
        self.vars.lock().expect("param store lock").contains_key(name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file lacking a parameter fails to load, unless `may_lack` names it: then it keeps its
    /// value and is reported, and every other parameter is loaded.
    #[test]
    fn load_except_keeps_only_what_it_may_lack() {
        let src = ParamStore::new(1);
        let _ = candle_nn::linear(3, 2, src.var_builder(&Device::Cpu).pp("a")).unwrap();
        let values: HashMap<String, Tensor> =
            src.vars().into_iter().map(|(n, v)| (n, v.as_tensor().clone())).collect();
        let dst = ParamStore::new(2);
        let vb = dst.var_builder(&Device::Cpu);
        let _ = candle_nn::linear(3, 2, vb.pp("a")).unwrap();
        let new = candle_nn::linear(2, 2, vb.pp("new")).unwrap();
        let before = new.weight().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert!(dst.load(&values).unwrap_err().contains("new."), "a missing parameter is an error");
        let kept = dst.load_except(&values, |n| n.starts_with("new.")).unwrap();
        assert_eq!(kept, vec!["new.bias".to_string(), "new.weight".to_string()]);
        assert_eq!(new.weight().flatten_all().unwrap().to_vec1::<f32>().unwrap(), before);
        let get = |s: &ParamStore, n: &str| {
            let (_, v) = s.vars().into_iter().find(|(m, _)| m == n).unwrap();
            v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap()
        };
        assert_eq!(get(&dst, "a.weight"), get(&src, "a.weight"), "the rest is loaded");
        assert!(dst.load_except(&values, |n| n.starts_with("a.")).is_err(), "only what it lacks");
    }

    #[test]
    fn same_seed_same_values_whatever_the_creation_order() {
        let a = ParamStore::new(3);
        let b = ParamStore::new(3);
        let (va, vb) = (a.var_builder(&Device::Cpu), b.var_builder(&Device::Cpu));
        let x1 = candle_nn::linear(4, 5, va.pp("x")).unwrap();
        let _ = candle_nn::linear(3, 3, va.pp("y")).unwrap();
        let _ = candle_nn::linear(3, 3, vb.pp("y")).unwrap();
        let x2 = candle_nn::linear(4, 5, vb.pp("x")).unwrap();
        let d = (x1.weight() - x2.weight())
            .unwrap()
            .abs()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert_eq!(d, 0.0);
        let other = ParamStore::new(4);
        let x3 = candle_nn::linear(4, 5, other.var_builder(&Device::Cpu).pp("x")).unwrap();
        let d = (x1.weight() - x3.weight())
            .unwrap()
            .abs()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(d > 0.0);
        assert_eq!(a.num_parameters(), 4 * 5 + 5 + 3 * 3 + 3);
        // candle's linear asks for Kaiming-normal weights: std = sqrt(2) / sqrt(fan_in) = 0.177 for 64.
        let big = candle_nn::linear(64, 64, a.var_builder(&Device::Cpu).pp("big")).unwrap();
        let std =
            big.weight().sqr().unwrap().mean_all().unwrap().to_scalar::<f32>().unwrap().sqrt();
        assert!((std - 2f32.sqrt() / 8.0).abs() < 0.01, "{std}");
    }
}
