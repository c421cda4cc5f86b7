//! The training loop: seeded data order, AdamW with warm-up/decay, grad-norm clipping,
//! checkpoints and exact resume, a CSV log and a progress bar.

use super::adamw::{clip_factor, AdamW, AdamWConfig};
use super::checkpoint::{self, TrainState};
use super::data_order::{step_rng, DataOrder};
use super::error::Result;
use super::log::{LogRow, TrainLog};
use super::losses::Losses;
use super::params::ParamStore;
use super::schedule::Schedule;
use candle_core::{Device, Var};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a trainer optimises: a loss per dataset sample.
pub trait Objective {
    fn num_samples(&self) -> usize;
    /// The losses of sample `index`; `rng` is the step's own stream (augmentation).
    fn loss(&self, index: usize, rng: &mut ChaCha8Rng) -> candle_core::Result<Losses>;
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub seed: u64,
    /// Updates of a full run (the schedule's length).
    pub steps: u64,
    /// Samples per update (their losses are averaged).
    pub batch_size: usize,
    pub schedule: Schedule,
    #[serde(default)]
    pub optimizer: AdamWConfig,
    /// Global gradient L2-norm limit (streamlts.md: 35).
    #[serde(default = "default_clip")]
    pub grad_clip: f64,
    /// Save a checkpoint every this many updates (and at the end of a run).
    pub checkpoint_every: u64,
    /// Start a fresh run from these weights (safetensors, every parameter of the model, e.g.
    /// a shipped model or another run's `params.safetensors`) instead of the seeded
    /// initialisation; the optimizer starts fresh. A resumed run ignores it (its checkpoint
    /// holds the weights).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<PathBuf>,
    /// Name prefixes of parameters `init_from`'s file may lack (a layer added to a trained
    /// model, e.g. `temp_fusion.heading`): they keep their initialisation. Each prefix must
    /// name a parameter of the model; every other parameter must be in the file.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub init_new: Vec<String>,
    /// Name prefixes of the parameters that train (empty: all of them). Every other variable
    /// of the model, the batch norms' running statistics included, is kept exactly as it was
    /// loaded, so the frozen layers compute at inference what they computed before (during
    /// training their norms still normalise with batch statistics, as when they trained).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trainable: Vec<String>,
}

fn default_clip() -> f64 {
    35.0
}

pub struct Trainer {
    cfg: TrainConfig,
    store: ParamStore,
    /// The variables the optimizer updates.
    vars: Vec<(String, Var)>,
    /// The store's other variables when `train.trainable` names a subset: restored after each
    /// step (the forward pass moves running statistics).
    frozen: Vec<Var>,
    opt: AdamW,
    out: PathBuf,
    device: Device,
}

impl Trainer {
    /// A trainer for the variables already created in `store`, writing under `out`
    /// (`checkpoints/`, `train_log.csv`).
    pub fn new(cfg: TrainConfig, store: ParamStore, out: &Path, device: &Device) -> Result<Self> {
        std::fs::create_dir_all(out).map_err(super::TrainError::io(out))?;
        let all = store.vars();
        if let Some(p) =
            cfg.trainable.iter().find(|p| !all.iter().any(|(n, _)| n.starts_with(p.as_str())))
        {
            return Err(super::TrainError::Config(format!(
                "train.trainable: `{p}` is the prefix of no parameter"
            )));
        }
        let trains = |n: &str| {
            cfg.trainable.is_empty() || cfg.trainable.iter().any(|p| n.starts_with(p.as_str()))
        };
        let (vars, frozen): (Vec<_>, Vec<_>) = all.into_iter().partition(|(n, _)| trains(n));
        let frozen = frozen.into_iter().map(|(_, v)| v).collect();
        let opt = AdamW::new(vars.clone(), cfg.optimizer.clone())?;
        Ok(Trainer {
            cfg,
            store,
            vars,
            frozen,
            opt,
            out: out.to_path_buf(),
            device: device.clone(),
        })
    }

    /// Updates done so far.
    pub fn step(&self) -> u64 {
        self.opt.step_count()
    }

    pub fn log_path(&self) -> PathBuf {
        self.out.join("train_log.csv")
    }

    pub fn checkpoint_dir(&self) -> PathBuf {
        self.out.join("checkpoints")
    }

    /// Overwrite every parameter with `init_from`'s (when the config names it).
    pub fn init_from_weights(&mut self) -> Result<()> {
        let Some(path) = self.cfg.init_from.clone() else { return Ok(()) };
        let bad = |what: String| super::TrainError::BadCheckpoint { path: path.clone(), what };
        let values = candle_core::safetensors::load(&path, &self.device)
            .map_err(|e| bad(format!("train.init_from: {e}")))?;
        let names: Vec<String> = self.store.vars().into_iter().map(|(n, _)| n).collect();
        if let Some(p) = self.cfg.init_new.iter().find(|p| !names.iter().any(|n| n.starts_with(*p)))
        {
            return Err(bad(format!("train.init_new: `{p}` is the prefix of no parameter")));
        }
        let new = |n: &str| self.cfg.init_new.iter().any(|p| n.starts_with(p.as_str()));
        let kept = self
            .store
            .load_except(&values, new)
            .map_err(|e| bad(format!("train.init_from: {e}")))?;
        if !kept.is_empty() {
            tracing::info!("train.init_new: {} left at their initialisation", kept.join(", "));
        }
        Ok(())
    }

    /// Continue from the latest checkpoint under `out`, if there is one; returns its step.
    pub fn resume(&mut self) -> Result<Option<u64>> {
        let Some(path) = checkpoint::latest(&self.checkpoint_dir())? else { return Ok(None) };
        let state = checkpoint::load(&path, &self.store, &mut self.opt, &self.device)?;
        if state.seed != self.cfg.seed {
            return Err(super::TrainError::BadCheckpoint {
                path,
                what: format!(
                    "it was trained with seed {}, the config says {}",
                    state.seed, self.cfg.seed
                ),
            });
        }
        Ok(Some(state.step))
    }

    pub fn save_checkpoint(&self) -> Result<PathBuf> {
        checkpoint::save(
            &self.checkpoint_dir(),
            &self.store,
            &self.opt,
            &TrainState { step: self.step(), seed: self.cfg.seed },
        )
    }

    /// Train until `until` updates are done (at most the config's `steps`), checkpointing on
    /// the way and at the end. Returns the rows logged by this call.
    pub fn train_until(
        &mut self,
        obj: &dyn Objective,
        until: u64,
        progress: bool,
    ) -> Result<Vec<LogRow>> {
        let until = until.min(self.cfg.steps);
        // Rows past the current step belong to an interrupted run and are redone.
        let mut log = TrainLog::open(&self.log_path(), self.step())?;
        let mut order = DataOrder::new(self.cfg.seed, obj.num_samples());
        let bar = if progress {
            indicatif::ProgressBar::new(until)
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} [{elapsed} < {eta}] {msg}",
            )
            .expect("static template"),
        );
        bar.set_position(self.step());
        // What the frozen variables hold now (loaded, resumed or initialised) is what they keep.
        let frozen = self
            .frozen
            .iter()
            .map(|v| Ok((v.clone(), v.as_tensor().copy()?)))
            .collect::<candle_core::Result<Vec<_>>>()?;
        let mut rows = Vec::new();
        while self.step() < until {
            let step = self.step();
            let t0 = Instant::now();
            let mut rng = step_rng(self.cfg.seed, step);
            let bs = self.cfg.batch_size as u64;
            let per_sample = (0..bs)
                .map(|j| obj.loss(order.sample(step * bs + j), &mut rng))
                .collect::<candle_core::Result<Vec<_>>>()?;
            let losses = Losses::mean(&per_sample)?;
            let total = losses.total()?;
            let grads = total.backward()?;
            let (grad_norm, scale) = clip_factor(&grads, &self.vars, self.cfg.grad_clip)?;
            let lr = self.cfg.schedule.lr(step, self.cfg.steps);
            self.opt.step(&grads, lr, scale)?;
            for (v, value) in &frozen {
                v.set(value)?;
            }
            let row = LogRow {
                step: step + 1,
                total: total.to_scalar::<f32>()?,
                parts: losses.values()?,
                lr,
                grad_norm,
                seconds: t0.elapsed().as_secs_f64(),
            };
            log.append(&row)?;
            bar.set_position(step + 1);
            bar.set_message(format!(
                "loss {:.4}  {:.2} samples/s",
                row.total,
                bs as f64 / row.seconds.max(1e-9)
            ));
            rows.push(row);
            if self.step().is_multiple_of(self.cfg.checkpoint_every) && self.step() < until {
                self.save_checkpoint()?;
            }
        }
        bar.finish();
        self.save_checkpoint()?;
        Ok(rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::schedule::Decay;
    use candle_core::{Module, Tensor};

    /// Fit y = 2 x0 - x1 + 0.5 with a tiny MLP, one random sample set per index.
    struct Regression {
        mlp: (candle_nn::Linear, candle_nn::Linear),
        xs: Vec<[f32; 2]>,
    }

    impl Objective for Regression {
        fn num_samples(&self) -> usize {
            self.xs.len()
        }
        fn loss(&self, index: usize, rng: &mut ChaCha8Rng) -> candle_core::Result<Losses> {
            use rand::Rng;
            let [a, b] = self.xs[index];
            let noise: f32 = rng.random_range(-0.01..0.01);
            let x = Tensor::new(&[[a + noise, b]], &Device::Cpu)?;
            let y = self.mlp.1.forward(&self.mlp.0.forward(&x)?.tanh()?)?;
            let mut l = Losses::default();
            l.push("mse", (y - (2.0 * a - b + 0.5) as f64)?.sqr()?.sum_all()?);
            Ok(l)
        }
    }

    fn setup(out: &Path) -> (Trainer, Regression) {
        let store = ParamStore::new(1);
        let vb = store.var_builder(&Device::Cpu);
        let mlp = (
            candle_nn::linear(2, 8, vb.pp("a")).unwrap(),
            candle_nn::linear(8, 1, vb.pp("b")).unwrap(),
        );
        let xs = (0..7).map(|i| [(i as f32 * 0.37).sin(), (i as f32 * 0.91).cos()]).collect();
        let cfg = TrainConfig {
            seed: 5,
            steps: 30,
            batch_size: 2,
            schedule: Schedule {
                peak_lr: 0.02,
                warmup_steps: 3,
                decay: Decay::Cosine { min_ratio: 0.1 },
            },
            optimizer: AdamWConfig::default(),
            grad_clip: 35.0,
            checkpoint_every: 4,
            init_from: None,
            init_new: Vec::new(),
            trainable: Vec::new(),
        };
        (Trainer::new(cfg, store, out, &Device::Cpu).unwrap(), Regression { mlp, xs })
    }

    fn params(t: &Trainer) -> Vec<f32> {
        t.store
            .vars()
            .iter()
            .flat_map(|(_, v)| v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .collect()
    }

    #[test]
    fn resumed_run_equals_uninterrupted_run() {
        let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (mut full, obj) = setup(d1.path());
        let rows = full.train_until(&obj, 30, false).unwrap();
        assert!(rows.last().unwrap().total < rows[0].total, "loss falls");

        let (mut first, obj) = setup(d2.path());
        first.train_until(&obj, 13, false).unwrap();
        // Pretend the process died after logging steps past the last periodic checkpoint.
        drop(first);
        std::fs::remove_dir_all(d2.path().join("checkpoints/step-000013")).unwrap();
        let (mut second, obj) = setup(d2.path());
        assert_eq!(second.resume().unwrap(), Some(12));
        second.train_until(&obj, 30, false).unwrap();

        let (a, b) = (params(&full), params(&second));
        let max_diff = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
        assert!(max_diff <= 1e-6, "parameters differ by {max_diff}");
        let (_, log) = TrainLog::read(&d2.path().join("train_log.csv")).unwrap();
        assert_eq!(
            log.iter().map(|r| r[0] as u64).collect::<Vec<_>>(),
            (1..=30).collect::<Vec<_>>()
        );
    }

    #[test]
    fn init_from_copies_another_runs_weights_and_names_a_bad_file() {
        let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (mut trained, obj) = setup(d1.path());
        trained.train_until(&obj, 30, false).unwrap();
        let weights = d1.path().join("checkpoints/step-000030/params.safetensors");
        assert!(weights.is_file(), "the checkpoint holds its parameters");

        let (mut fresh, _) = setup(d2.path());
        assert_ne!(params(&fresh), params(&trained), "a fresh run starts elsewhere");
        fresh.cfg.init_from = Some(weights);
        fresh.init_from_weights().unwrap();
        assert_eq!(params(&fresh), params(&trained));
        assert_eq!(fresh.step(), 0, "the optimizer starts fresh");

        fresh.cfg.init_from = Some(d2.path().join("missing.safetensors"));
        let e = fresh.init_from_weights().unwrap_err().to_string();
        assert!(e.contains("missing.safetensors") && e.contains("train.init_from"), "{e}");
    }
}
