//! The center-based head: per BEV cell a classification logit and a box code, with its losses.

use super::box_coding::{group, CODE_LEN};
use super::focal_loss::FocalLoss;
use super::smooth_l1::masked_smooth_l1;
use super::targets::Targets;
use crate::nn::{linear, Linear};
use crate::train::Losses;
use candle_core::{Result, Tensor};
use candle_nn::{Init, Module, VarBuilder};

/// Sizes of the head.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CenterHeadConfig {
    /// Width of the shared hidden layer.
    pub hidden: usize,
    /// Prior probability of a positive at initialisation (sets the cls bias; focal-loss practice).
    #[serde(default = "default_prior")]
    pub prior: f64,
}

fn default_prior() -> f64 {
    0.01
}

/// Loss weights of the head (streamlts.md: focal weight 2, smooth L1 beta 1).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CenterLossConfig {
    pub focal: FocalLoss,
    pub cls_weight: f64,
    pub reg_weight: f64,
    pub beta: f64,
    /// Minimum regression radius around a GT centre, metres.
    pub min_radius: f64,
}

impl Default for CenterLossConfig {
    fn default() -> Self {
        CenterLossConfig {
            focal: FocalLoss::default(),
            cls_weight: 2.0,
            reg_weight: 1.0,
            beta: 1.0,
            min_radius: 0.8,
        }
    }
}

/// `[N, C]` cell features -> hidden -> LeakyReLU -> (`cls [N]`, `reg [N, CODE_LEN]`).
pub struct CenterHead {
    shared: Linear,
    cls: Linear,
    reg: Linear,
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
        let shared = linear(in_channels, cfg.hidden, vb.pp("shared"))?;
        let cls_w = vb.pp("cls").get_with_hints(
            (1, cfg.hidden),
            "weight",
            Init::Randn { mean: 0.0, stdev: 0.01 },
        )?;
        let bias = -((1.0 - cfg.prior) / cfg.prior).ln();
        let cls_b = vb.pp("cls").get_with_hints(1, "bias", Init::Const(bias))?;
        let reg = linear(cfg.hidden, CODE_LEN, vb.pp("reg"))?;
        Ok(CenterHead { shared, cls: Linear::new(cls_w, Some(cls_b)), reg })
    }

    pub fn forward(&self, features: &Tensor) -> Result<HeadOutput> {
        let h = candle_nn::ops::leaky_relu(&self.shared.forward(features)?, 0.1)?;
        Ok(HeadOutput { cls: self.cls.forward(&h)?.squeeze(1)?, reg: self.reg.forward(&h)? })
    }

    /// Weighted focal loss on `cls` plus smooth L1 per code group on the valid rows.
    pub fn loss(out: &HeadOutput, t: &Targets, cfg: &CenterLossConfig) -> Result<Losses> {
        let dev = out.cls.device();
        let n = t.cls.len();
        let cls_t = Tensor::from_slice(&t.cls, n, dev)?;
        let reg_t = Tensor::from_slice(&t.reg, (n, CODE_LEN), dev)?;
        let valid = Tensor::from_slice(&t.reg_valid, n, dev)?;
        let mut losses = Losses::default();
        losses.push("cls", (cfg.focal.forward(&out.cls, &cls_t)? * cfg.cls_weight)?);
        for (name, r) in group::ALL {
            let w = r.len();
            let l = masked_smooth_l1(
                &out.reg.narrow(1, r.start, w)?,
                &reg_t.narrow(1, r.start, w)?,
                &valid,
                cfg.beta,
            )?;
            losses.push(name, (l * cfg.reg_weight)?);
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

    #[test]
    fn every_parameter_gets_a_gradient() {
        let store = ParamStore::new(7);
        let head = CenterHead::new(
            8,
            &CenterHeadConfig { hidden: 16, prior: 0.01 },
            store.var_builder(&Device::Cpu),
        )
        .unwrap();
        let queries: Vec<[f64; 2]> =
            (0..40).map(|i| [(i % 8) as f64 * 0.8, (i / 8) as f64 * 0.8]).collect();
        let boxes = [LabeledBox {
            bbox: sim::geometry::Box3 { x: 2.0, y: 1.6, z: -1.0, l: 4.0, w: 2.0, h: 1.5, yaw: 0.4 },
            velocity: [2.0, 1.0],
        }];
        let t = assign(&queries, &boxes, 0.8);
        assert!(t.num_positive() > 0 && t.reg_valid.iter().sum::<f32>() > 0.0);
        let x = crate::nn::seeded::randn(118, 0.0, 1.0, (40, 8), candle_core::DType::F32);
        let out = head.forward(&x).unwrap();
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
        assert_eq!(store.vars().len(), 6);
    }
}
