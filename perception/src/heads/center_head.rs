//! The center-based head: per BEV cell a classification logit and a box code, with its losses.

use super::box_coding::{group, CODE_LEN};
use super::focal_loss::FocalLoss;
use super::heat_loss::HeatLoss;
use super::smooth_l1::masked_smooth_l1;
use super::targets::{TargetKind, Targets};
use crate::nn::{linear, Linear};
use crate::train::Losses;
use candle_core::{Result, Tensor};
use candle_nn::{Init, Module, VarBuilder};

/// Sizes of the head.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CenterHeadConfig {
    /// Width of the hidden layers of each trunk.
    pub hidden: usize,
    /// Hidden layers per trunk (classification and regression each have their own).
    #[serde(default = "default_layers")]
    pub layers: usize,
    /// Prior probability of a positive at initialisation (sets the cls bias; focal-loss practice).
    #[serde(default = "default_prior")]
    pub prior: f64,
}

fn default_prior() -> f64 {
    0.01
}

fn default_layers() -> usize {
    2
}

/// Loss weights of the head (streamlts.md: focal weight 2, smooth L1 beta 1).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CenterLossConfig {
    /// Classification targets: centre-peaked heat (default) or the whole footprint.
    pub targets: TargetKind,
    /// The loss of centre-peaked targets.
    pub heat: HeatLoss,
    /// The loss of footprint targets.
    pub focal: FocalLoss,
    pub cls_weight: f64,
    pub reg_weight: f64,
    pub beta: f64,
    /// Minimum regression radius around a GT centre, metres.
    pub min_radius: f64,
    /// Weight of the single-frame detector's global head's losses (`global_head:`) against the
    /// RoI head's. Adam scales each parameter's steps by its own gradient, so the global head
    /// and `to_global` learn as fast at any weight; what the weight sets is how much the global
    /// loss moves the backbone the two heads share.
    pub global_weight: f64,
    /// A weight per regression group on top of `reg_weight` (each group's smooth L1 is summed
    /// over its values and averaged over the rows with a target).
    pub group_weights: GroupWeights,
}

/// Weights of the regression groups of `box_coding::group`, 1 each by default.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroupWeights {
    pub center: f64,
    pub z: f64,
    pub size: f64,
    pub dir_cos: f64,
    pub dir_sin: f64,
    pub dir_score: f64,
    pub velocity: f64,
}

impl Default for GroupWeights {
    fn default() -> Self {
        GroupWeights {
            center: 1.0,
            z: 1.0,
            size: 1.0,
            dir_cos: 1.0,
            dir_sin: 1.0,
            dir_score: 1.0,
            velocity: 1.0,
        }
    }
}

impl GroupWeights {
    /// The weight of the group named as in `box_coding::group::ALL`.
    pub fn get(&self, group: &str) -> f64 {
        match group {
            "center" => self.center,
            "z" => self.z,
            "size" => self.size,
            "dir_cos" => self.dir_cos,
            "dir_sin" => self.dir_sin,
            "dir_score" => self.dir_score,
            "velocity" => self.velocity,
            other => panic!("no regression group {other}"),
        }
    }

    /// An error naming the first weight that is negative or not finite.
    pub fn validate(&self) -> std::result::Result<(), String> {
        for (name, _) in group::ALL {
            let w = self.get(name);
            if !w.is_finite() || w < 0.0 {
                return Err(format!(
                    "loss.group_weights.{name}: expected a finite weight >= 0, got {w}"
                ));
            }
        }
        Ok(())
    }
}

impl Default for CenterLossConfig {
    fn default() -> Self {
        CenterLossConfig {
            targets: TargetKind::default(),
            heat: HeatLoss::default(),
            focal: FocalLoss::default(),
            cls_weight: 2.0,
            reg_weight: 1.0,
            beta: 1.0,
            min_radius: 0.8,
            global_weight: 1.0,
            group_weights: GroupWeights::default(),
        }
    }
}

/// `[N, C]` cell features through two trunks of `layers` x (Linear -> LeakyReLU), one to the
/// logit `cls [N]`, one to the box code `reg [N, CODE_LEN]` (a shared trunk made the score and
/// the box compete for the same few channels).
pub struct CenterHead {
    cls_trunk: Vec<Linear>,
    reg_trunk: Vec<Linear>,
    cls: Linear,
    reg: Linear,
}

fn trunk(in_channels: usize, cfg: &CenterHeadConfig, vb: VarBuilder) -> Result<Vec<Linear>> {
    (0..cfg.layers)
        .map(|i| linear(if i == 0 { in_channels } else { cfg.hidden }, cfg.hidden, vb.pp(i)))
        .collect()
}

fn run_trunk(layers: &[Linear], x: &Tensor) -> Result<Tensor> {
    layers.iter().try_fold(x.clone(), |h, l| crate::nn::leaky_relu(&l.forward(&h)?, 0.1))
}

/// Raw head outputs for N cells.
pub struct HeadOutput {
    /// Logits, `[N]`.
    pub cls: Tensor,
    /// Box codes, `[N, CODE_LEN]`.
    pub reg: Tensor,
}

impl CenterHead {
    pub fn new(in_channels: usize, cfg: &CenterHeadConfig, vb: VarBuilder) -> Result<Self> {
        let cls_trunk = trunk(in_channels, cfg, vb.pp("cls_trunk"))?;
        let reg_trunk = trunk(in_channels, cfg, vb.pp("reg_trunk"))?;
        let cls_w = vb.pp("cls").get_with_hints(
            (1, cfg.hidden),
            "weight",
            Init::Randn { mean: 0.0, stdev: 0.01 },
        )?;
        let bias = -((1.0 - cfg.prior) / cfg.prior).ln();
        let cls_b = vb.pp("cls").get_with_hints(1, "bias", Init::Const(bias))?;
        let reg = linear(cfg.hidden, CODE_LEN, vb.pp("reg"))?;
        Ok(CenterHead { cls_trunk, reg_trunk, cls: Linear::new(cls_w, Some(cls_b)), reg })
    }

    pub fn forward(&self, features: &Tensor) -> Result<HeadOutput> {
        Ok(HeadOutput { cls: self.logits(features)?, reg: self.codes(features)? })
    }

    /// The classification trunk alone: logits `[N]`.
    pub fn logits(&self, features: &Tensor) -> Result<Tensor> {
        self.cls.forward(&run_trunk(&self.cls_trunk, features)?)?.squeeze(1)
    }

    /// The regression trunk alone: box codes `[N, CODE_LEN]` (inference runs it only on the
    /// cells whose score passes the threshold; rows are independent).
    pub fn codes(&self, features: &Tensor) -> Result<Tensor> {
        self.reg.forward(&run_trunk(&self.reg_trunk, features)?)
    }

    /// Weighted classification loss (heat or focal, by target kind) plus smooth L1 per code
    /// group on the valid rows.
    pub fn loss(out: &HeadOutput, t: &Targets, cfg: &CenterLossConfig) -> Result<Losses> {
        let dev = out.cls.device();
        let n = t.cls.len();
        let cls_t = Tensor::from_slice(&t.cls, n, dev)?;
        let reg_t = Tensor::from_slice(&t.reg, (n, CODE_LEN), dev)?;
        let valid = Tensor::from_slice(&t.reg_valid, n, dev)?;
        let mut losses = Losses::default();
        let cls = match cfg.targets {
            TargetKind::Gaussian => cfg.heat.forward(&out.cls, &cls_t)?,
            TargetKind::Footprint => cfg.focal.forward(&out.cls, &cls_t)?,
        };
        losses.push("cls", (cls * cfg.cls_weight)?);
        for (name, r) in group::ALL {
            let w = r.len();
            let l = masked_smooth_l1(
                &out.reg.narrow(1, r.start, w)?,
                &reg_t.narrow(1, r.start, w)?,
                &valid,
                cfg.beta,
            )?;
            losses.push(name, (l * (cfg.reg_weight * cfg.group_weights.get(name)))?);
        }
        Ok(losses)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::heads::targets::{assign, LabeledBox};
    use crate::train::ParamStore;
    use candle_core::{DType, Device};

    /// A seeded 16-wide head on 8 channels, the heat targets of one box over a 8 x 5 grid of
    /// 0.8 m cells, and the head's outputs on random features (seed `features`).
    fn one_box_setup(seed: u64, features: u64) -> (ParamStore, HeadOutput, Targets) {
        let store = ParamStore::new(seed);
        let head = CenterHead::new(
            8,
            &CenterHeadConfig { hidden: 16, layers: 2, prior: 0.01 },
            store.var_builder(&Device::Cpu),
        )
        .unwrap();
        let queries: Vec<[f64; 2]> =
            (0..40).map(|i| [(i % 8) as f64 * 0.8, (i / 8) as f64 * 0.8]).collect();
        let boxes = [LabeledBox {
            bbox: sim::geometry::Box3 { x: 2.0, y: 1.6, z: -1.0, l: 4.0, w: 2.0, h: 1.5, yaw: 0.4 },
            velocity: [2.0, 1.0],
        }];
        let t = assign(&queries, &boxes, 0.8, TargetKind::Gaussian);
        let x = crate::nn::seeded::randn(features, 0.0, 1.0, (40, 8), DType::F32);
        let out = head.forward(&x).unwrap();
        (store, out, t)
    }

    #[test]
    fn every_parameter_gets_a_gradient() {
        let (store, out, t) = one_box_setup(7, 118);
        assert!(t.num_positive() > 0 && t.reg_valid.iter().sum::<f32>() > 0.0);
        let losses = CenterHead::loss(&out, &t, &CenterLossConfig::default()).unwrap();
        let grads = losses.total().unwrap().backward().unwrap();
        for (name, v) in store.vars() {
            let g = grads.get(&v).unwrap_or_else(|| panic!("{name} has no gradient"));
            let norm = g
                .sqr()
                .unwrap()
                .sum_all()
                .unwrap()
                .to_dtype(DType::F64)
                .unwrap()
                .to_scalar::<f64>()
                .unwrap();
            assert!(norm > 0.0, "{name} has a zero gradient");
        }
        // Two trunks of two layers (weight and bias each), then the two output layers.
        assert_eq!(store.vars().len(), 12);
    }

    /// Trained on one box, the head scores highest at the cell nearest the box's centre (the
    /// centre-peaked target makes the best-placed cell win NMS), and the footprint ablation
    /// does not single it out.
    #[test]
    fn after_training_on_one_box_the_best_cell_is_the_one_nearest_its_centre() {
        use crate::train::adamw::{AdamW, AdamWConfig};
        // A 10 x 6 grid of 0.8 m cells, each with its own (seeded) random features.
        let queries: Vec<[f64; 2]> =
            (0..60).map(|i| [(i % 10) as f64 * 0.8, (i / 10) as f64 * 0.8]).collect();
        let x = crate::nn::seeded::randn(131, 0.0, 1.0, (60, 16), DType::F32);
        let boxes = [LabeledBox {
            bbox: sim::geometry::Box3 { x: 3.3, y: 2.3, z: -1.0, l: 4.5, w: 2.0, h: 1.5, yaw: 0.2 },
            velocity: [5.0, 1.0],
        }];
        let nearest = (0..60)
            .min_by(|&a, &b| {
                let d = |i: usize| (queries[i][0] - 3.3).hypot(queries[i][1] - 2.3);
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        const STEPS: usize = 600;
        let best_after_training = |kind: TargetKind| {
            let store = ParamStore::new(11);
            let cfg = CenterHeadConfig { hidden: 32, layers: 2, prior: 0.01 };
            let head = CenterHead::new(16, &cfg, store.var_builder(&Device::Cpu)).unwrap();
            let loss_cfg = CenterLossConfig { targets: kind, ..CenterLossConfig::default() };
            let t = assign(&queries, &boxes, 0.8, kind);
            let mut opt = AdamW::new(store.vars(), AdamWConfig::default()).unwrap();
            for _ in 0..STEPS {
                let out = head.forward(&x).unwrap();
                let g = CenterHead::loss(&out, &t, &loss_cfg).unwrap().total().unwrap();
                opt.step(&g.backward().unwrap(), 0.03, 1.0).unwrap();
            }
            let s: Vec<f32> = head.forward(&x).unwrap().cls.to_vec1().unwrap();
            let best = (0..60).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap();
            let second = s.iter().enumerate().filter(|&(i, _)| i != best).map(|p| *p.1);
            (best, s[best] - second.fold(f32::MIN, f32::max), t)
        };
        let (best, margin, t) = best_after_training(TargetKind::Gaussian);
        assert_eq!(best, nearest, "margin {margin}: {:?}", t.cls);
        assert!(margin > 0.5, "the peak's logit leads by only {margin}");
        assert!(t.num_positive() >= 12 && t.num_peaks() == 1);
        // Footprint targets: every covered cell is pushed to the same score.
        let (_, margin, _) = best_after_training(TargetKind::Footprint);
        assert!(margin < 0.5, "footprint targets single out a cell by {margin}");
    }

    #[test]
    fn a_group_weight_scales_that_group_alone() {
        let (_store, out, t) = one_box_setup(3, 5);
        let plain = CenterHead::loss(&out, &t, &CenterLossConfig::default()).unwrap();
        let weights = GroupWeights { center: 3.0, velocity: 0.0, ..GroupWeights::default() };
        let cfg = CenterLossConfig { group_weights: weights, ..CenterLossConfig::default() };
        let weighted = CenterHead::loss(&out, &t, &cfg).unwrap();
        let (plain, weighted) = (plain.values().unwrap(), weighted.values().unwrap());
        assert_eq!(plain.len(), weighted.len());
        for ((name, a), (same, b)) in plain.iter().zip(&weighted) {
            assert_eq!(name, same);
            let factor = match name.as_str() {
                "center" => 3.0,
                "velocity" => 0.0,
                _ => 1.0,
            };
            assert!(*a > 0.0, "{name} has no loss to scale");
            assert!((b - a * factor).abs() <= 1e-6 * a.abs(), "{name}: {a} -> {b}");
        }
        let bad = GroupWeights { size: -1.0, ..GroupWeights::default() };
        let msg = bad.validate().unwrap_err();
        assert!(msg.contains("loss.group_weights.size") && msg.contains("-1"), "{msg}");
    }
}
