//! The first trainable detector: single agent, single frame.
//! Points -> voxels -> backbone (point MLP, MinkUnet, DilationConv) -> stride-2 BEV P^l ->
//! center head -> decode -> rotated BEV NMS.

use super::config::{DetectorConfig, InferenceConfig};
use crate::backbone::Backbone;
use crate::heads::box_coding::{decode, CODE_LEN};
use crate::heads::center_head::{CenterHead, CenterLossConfig, HeadOutput};
use crate::heads::targets::{assign, LabeledBox};
use crate::sparse::voxelize::{voxelize, VoxelGrid};
use crate::train::Losses;
use candle_core::{Device, Result};
use candle_nn::VarBuilder;
use sim::geometry::Box3;

/// Where one `detect` spent its time, ms.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    pub voxelise_ms: f64,
    /// Kernel maps, point MLP, MinkUnet, DilationConv, head (its regression trunk on the cells
    /// that pass the score threshold only).
    pub network_ms: f64,
    /// Box decoding.
    pub decode_ms: f64,
    pub nms_ms: f64,
}

impl StageTimes {
    pub fn total_ms(&self) -> f64 {
        self.voxelise_ms + self.network_ms + self.decode_ms + self.nms_ms
    }
}

pub struct Detector {
    backbone: Backbone,
    head: CenterHead,
    /// The head on P~g (`global_head:`), trained only: detection reads P^l.
    global_head: Option<CenterHead>,
    grid: VoxelGrid,
    /// The regression radius of the global head's targets: at least half a stride-8 cell, so
    /// every box has a cell that regresses it.
    global_min_radius: f64,
    device: Device,
}

/// Head outputs at the occupied cells of P^l, with the cells' BEV centres (metres, sensor frame).
pub struct DetectorOutput {
    pub head: HeadOutput,
    pub centres: Vec<[f64; 2]>,
}

impl Detector {
    pub fn new(cfg: &DetectorConfig, vb: VarBuilder) -> Result<Self> {
        let backbone = Backbone::new(vb.pp("backbone"), &cfg.backbone)?;
        let head = CenterHead::new(cfg.backbone.local_channels, &cfg.head, vb.pp("head"))?;
        let global_head = cfg
            .global_head
            .as_ref()
            .map(|h| CenterHead::new(cfg.backbone.global_channels, h, vb.pp("global_head")))
            .transpose()?;
        let half_cell = 4.0 * f64::from(cfg.backbone.grid.voxel_size[0]);
        Ok(Detector {
            backbone,
            head,
            global_head,
            grid: cfg.backbone.grid,
            global_min_radius: cfg.loss.min_radius.max(half_cell),
            device: vb.device().clone(),
        })
    }

    /// One point cloud (`[x, y, z, intensity]`, sensor frame) through backbone and head.
    pub fn forward(&self, points: &[[f32; 4]], train: bool) -> Result<DetectorOutput> {
        let (features, centres) = self.local_map(&voxelize(&self.grid, &[points]), train)?;
        Ok(DetectorOutput { head: self.head.forward(&features)?, centres })
    }

    /// P^l's features `[N, C]` and its cells' BEV centres.
    fn local_map(
        &self,
        voxels: &crate::sparse::voxelize::Voxelized,
        train: bool,
    ) -> Result<(candle_core::Tensor, Vec<[f64; 2]>)> {
        Ok(self.maps(voxels, train)?.0)
    }

    /// P^l's and P~g's features, each with its cells' BEV centres.
    #[allow(clippy::type_complexity)]
    fn maps(
        &self,
        voxels: &crate::sparse::voxelize::Voxelized,
        train: bool,
    ) -> Result<((candle_core::Tensor, Vec<[f64; 2]>), (candle_core::Tensor, Vec<[f64; 2]>))> {
        if voxels.num_voxels() == 0 {
            candle_core::bail!(
                "no point of the cloud lies inside the voxel grid {:?}",
                self.grid.range
            );
        }
        let out = self.backbone.forward(voxels, &self.device, train)?;
        let with_centres = |t: &crate::sparse::SparseTensor| {
            let stride = t.key().stride;
            let centres = t
                .coords()
                .coords()
                .iter()
                .map(|c| self.grid.bev_centre(c[1], c[2], stride))
                .collect();
            (t.features().clone(), centres)
        };
        Ok((with_centres(&out.local), with_centres(&out.global)))
    }

    /// Training losses of one cloud against its boxes (same frame).
    pub fn loss(
        &self,
        points: &[[f32; 4]],
        boxes: &[LabeledBox],
        cfg: &CenterLossConfig,
    ) -> Result<Losses> {
        let ((local, centres), (global, global_centres)) =
            self.maps(&voxelize(&self.grid, &[points]), true)?;
        let head = self.head.forward(&local)?;
        let targets = assign(&centres, boxes, cfg.min_radius, cfg.targets);
        let mut losses = CenterHead::loss(&head, &targets, cfg)?;
        if let Some(g) = &self.global_head {
            let gcfg = CenterLossConfig {
                min_radius: self.global_min_radius,
                cls_weight: cfg.cls_weight * cfg.global_weight,
                reg_weight: cfg.reg_weight * cfg.global_weight,
                ..cfg.clone()
            };
            let t = assign(&global_centres, boxes, gcfg.min_radius, gcfg.targets);
            losses.extend_prefixed("global", CenterHead::loss(&g.forward(&global)?, &t, &gcfg)?);
        }
        Ok(losses)
    }

    /// Detections `(box, score)` of one cloud after the config's post-processing (score filter,
    /// rotated BEV NMS, box merging where set), by descending score.
    pub fn detect(
        &self,
        points: &[[f32; 4]],
        inference: &InferenceConfig,
    ) -> Result<Vec<(Box3, f64)>> {
        Ok(self.detect_timed(points, inference)?.0)
    }

    /// `detect`, with the time each stage took.
    pub fn detect_timed(
        &self,
        points: &[[f32; 4]],
        inference: &InferenceConfig,
    ) -> Result<(Vec<(Box3, f64)>, StageTimes)> {
        let t0 = std::time::Instant::now();
        let voxels = voxelize(&self.grid, &[points]);
        let t1 = std::time::Instant::now();
        let (features, centres) = self.local_map(&voxels, false)?;
        // Box codes only where the score passes: the regression trunk is half the head's work
        // and its rows are independent, so the kept rows equal the full forward's.
        let scores: Vec<f32> = candle_nn::ops::sigmoid(&self.head.logits(&features)?)?.to_vec1()?;
        let keep: Vec<usize> =
            (0..scores.len()).filter(|&i| scores[i] as f64 > inference.score_threshold).collect();
        let codes: Vec<f32> = if keep.is_empty() {
            Vec::new()
        } else {
            let rows: Vec<u32> = keep.iter().map(|&i| i as u32).collect();
            let rows = candle_core::Tensor::from_vec(rows, keep.len(), &self.device)?;
            self.head.codes(&features.index_select(&rows, 0)?)?.flatten_all()?.to_vec1()?
        };
        let t2 = std::time::Instant::now();
        let boxes: Vec<Box3> = keep
            .iter()
            .enumerate()
            .map(|(j, &i)| decode(&codes[j * CODE_LEN..(j + 1) * CODE_LEN], centres[i]).0)
            .collect();
        let kept_scores: Vec<f32> = keep.iter().map(|&i| scores[i]).collect();
        let t3 = std::time::Instant::now();
        let found = inference.apply(&boxes, &kept_scores);
        let t4 = std::time::Instant::now();
        let ms = |a: std::time::Instant, b: std::time::Instant| (b - a).as_secs_f64() * 1e3;
        let times = StageTimes {
            voxelise_ms: ms(t0, t1),
            network_ms: ms(t1, t2),
            decode_ms: ms(t2, t3),
            nms_ms: ms(t3, t4),
        };
        Ok((found, times))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::synthetic::scene;
    use crate::train::ParamStore;
    use std::path::Path;

    /// The tiny config with the front end `kind` (pillars: one z level).
    fn tiny_config(kind: crate::backbone::Kind) -> DetectorConfig {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/first_detector_tiny.yaml");
        let mut cfg = DetectorConfig::from_yaml_file(&path).unwrap();
        cfg.backbone.kind = kind;
        if kind == crate::backbone::Kind::Pillars {
            let g = &mut cfg.backbone.grid;
            g.voxel_size[2] = g.range[5] - g.range[2];
        }
        cfg.backbone.validate(&path).unwrap();
        cfg
    }

    const KINDS: [crate::backbone::Kind; 3] = [
        crate::backbone::Kind::Minkunet,
        crate::backbone::Kind::Pillars,
        crate::backbone::Kind::Voxelnet,
    ];

    #[test]
    fn every_parameter_on_the_detection_path_gets_a_gradient() {
        for kind in KINDS {
            every_parameter_gets_a_gradient_with(kind);
        }
    }

    /// With a head on P~g, `to_global` and that head train too.
    #[test]
    fn the_global_head_trains_the_global_map() {
        let mut cfg = tiny_config(crate::backbone::Kind::Minkunet);
        cfg.global_head = Some(cfg.head.clone());
        let checked = gradients_reach(&cfg, false);
        assert!(checked.iter().any(|n| n.contains("to_global")), "{checked:?}");
        assert!(checked.iter().any(|n| n.starts_with("global_head.")), "{checked:?}");
    }

    fn every_parameter_gets_a_gradient_with(kind: crate::backbone::Kind) {
        gradients_reach(&tiny_config(kind), true);
    }

    /// Asserts a non-zero gradient for every parameter (but the norms' statistics and, when
    /// `skip_global`, P~g's conv) and returns the names checked.
    fn gradients_reach(cfg: &DetectorConfig, skip_global: bool) -> Vec<String> {
        let kind = cfg.backbone.kind;
        let store = ParamStore::new(0);
        let det = Detector::new(cfg, store.var_builder(&Device::Cpu)).unwrap();
        let super::super::config::DataConfig::Synthetic { scenes, .. } = &cfg.data else {
            panic!("synthetic config")
        };
        let s = scene(scenes, 0);
        let losses = det.loss(&s.points, &s.boxes, &cfg.loss).unwrap();
        let grads = losses.total().unwrap().backward().unwrap();
        let mut checked = Vec::new();
        for (name, v) in store.vars() {
            // Running statistics are not trained; P~g feeds TempFusion, which this detector lacks.
            if name.ends_with("running_mean")
                || name.ends_with("running_var")
                || (skip_global && name.contains("to_global"))
            {
                continue;
            }
            let g = grads.get(&v).unwrap_or_else(|| panic!("{kind:?}: {name} has no gradient"));
            let n = g.abs().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap();
            assert!(n > 0.0, "{kind:?}: {name} has a zero gradient");
            checked.push(name);
        }
        assert!(checked.len() > 20, "{kind:?}: {} parameters checked", checked.len());
        checked
    }

    #[test]
    fn detections_are_decoded_near_their_cells_and_sorted() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/first_detector_tiny.yaml");
        let cfg = DetectorConfig::from_yaml_file(&path).unwrap();
        let det = Detector::new(&cfg, ParamStore::new(0).var_builder(&Device::Cpu)).unwrap();
        let super::super::config::DataConfig::Synthetic { scenes, .. } = &cfg.data else {
            panic!("synthetic config")
        };
        // An untrained head scores everything near the prior (0.01); with no threshold all cells
        // come through NMS, by descending score, each within a few metres of the grid.
        let nms = InferenceConfig {
            score_threshold: 0.0,
            iou_threshold: 0.1,
            max_boxes: 50,
            merge_iou: None,
        };
        let d = det.detect(&scene(scenes, 1).points, &nms).unwrap();
        assert!(!d.is_empty() && d.len() <= 50);
        assert!(d.windows(2).all(|w| w[0].1 >= w[1].1));
        assert!(d
            .iter()
            .all(|(b, s)| *s < 0.2 && b.x.abs() < 20.0 && b.y.abs() < 20.0 && b.l > 0.0));
    }

    /// `detect` runs the regression trunk on the kept cells only: its boxes are those the full
    /// eval-mode forward decodes at the same cells.
    #[test]
    fn detect_equals_the_full_forward_at_the_kept_cells() {
        for kind in KINDS {
            detect_equals_the_full_forward_with(kind);
        }
    }

    fn detect_equals_the_full_forward_with(kind: crate::backbone::Kind) {
        let cfg = tiny_config(kind);
        let det = Detector::new(&cfg, ParamStore::new(3).var_builder(&Device::Cpu)).unwrap();
        let super::super::config::DataConfig::Synthetic { scenes, .. } = &cfg.data else {
            panic!("synthetic config")
        };
        let points = scene(scenes, 2).points;
        let full = det.forward(&points, false).unwrap();
        let scores: Vec<f32> = candle_nn::ops::sigmoid(&full.head.cls).unwrap().to_vec1().unwrap();
        let codes: Vec<f32> = full.head.reg.flatten_all().unwrap().to_vec1().unwrap();
        // A threshold between the scores keeps about half the cells; no NMS suppression.
        let mut sorted = scores.clone();
        sorted.sort_by(f32::total_cmp);
        let threshold = sorted[sorted.len() / 2] as f64;
        let nms = InferenceConfig {
            score_threshold: threshold,
            iou_threshold: 1.0,
            max_boxes: 100_000,
            merge_iou: None,
        };
        let found = det.detect(&points, &nms).unwrap();
        let mut expected: Vec<(Box3, f64)> = (0..scores.len())
            .filter(|&i| scores[i] as f64 > threshold)
            .map(|i| {
                (
                    decode(&codes[i * CODE_LEN..(i + 1) * CODE_LEN], full.centres[i]).0,
                    scores[i] as f64,
                )
            })
            .collect();
        expected.sort_by(|a, b| b.1.total_cmp(&a.1));
        assert!(found.len() > 10, "{} boxes", found.len());
        assert_eq!(found.len(), expected.len());
        for ((b, s), (e, t)) in found.iter().zip(&expected) {
            assert!((s - t).abs() < 1e-6);
            let (b, e) = (<[f64; 7]>::from(*b), <[f64; 7]>::from(*e));
            let err = b.iter().zip(&e).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            assert!(err < 1e-4, "{b:?} vs {e:?}");
        }
    }
}
