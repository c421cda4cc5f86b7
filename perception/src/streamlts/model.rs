//! The StreamLTS model (streamlts.md "Data flow of one frame"), top to bottom as the paper's
//! figure: per agent the single-frame detector's backbone (point MLP, MinkUnet, DilationConv)
//! and RoI head pick the top-K_roi queries of P^l (their tau from the agent's azimuth table)
//! and the top-K_g global tokens of P~g; TempFusion per agent with its memory; SpatialFusion
//! and GQDet at the ego; score filter and rotated BEV NMS. The memory lives outside the
//! model (`MemoryState`), so the loop carries it from frame to frame.

use super::config::StreamLtsConfig;
use super::frame_map::FrameMap;
use super::frame_step::{AgentQueries, FrameOutput, StreamFusion};
use super::memory::MemoryState;
use super::temp_fusion::{decode_head, keep_standing_references, CurrentQueries, GlobalTokens};
use super::time_table::AzimuthTimeTable;
use crate::backbone::Backbone;
use crate::heads::center_head::{CenterHead, HeadOutput};
use crate::sparse::voxelize::voxelize;
use crate::train::ParamStore;
use candle_core::{Device, Result, Tensor};
use candle_nn::VarBuilder;
use sim::geometry::Box3;
use std::path::Path;

/// One agent's data for a frame.
pub struct AgentInput<'a> {
    pub agent: &'a str,
    /// `[x, y, z, intensity]` in the model frame: the ego sensor frame at `t_aligned` (each
    /// point moved by its own sensor pose), augmented when training.
    pub points: &'a [[f32; 4]],
    /// The agent's revolution in its own sensor frame.
    pub times: &'a AzimuthTimeTable,
    /// Model frame -> the agent's sensor frame (where a query's azimuth is read).
    pub model_to_sensor: FrameMap,
}

/// A frame of every agent, the ego first.
pub struct FrameInputs<'a> {
    pub t_aligned: f64,
    /// Model frame -> world.
    pub model_to_world: FrameMap,
    pub agents: Vec<AgentInput<'a>>,
}

/// The RoI head's outputs at P^l's cells (for its loss against the observed boxes).
pub struct RoiOutput {
    pub head: HeadOutput,
    pub centres: Vec<[f64; 2]>,
}

pub struct StreamLts {
    backbone: Backbone,
    roi_head: CenterHead,
    /// The single-frame detector's head on P~g (`global_head:`): ranks the global tokens.
    global_head: Option<CenterHead>,
    pub fusion: StreamFusion,
    pub config: StreamLtsConfig,
    device: Device,
}

#[derive(Debug, thiserror::Error)]
pub enum StreamLtsError {
    #[error(transparent)]
    Config(#[from] super::config::StreamLtsConfigError),
    #[error("single-frame weights {path}: {what}")]
    Weights { path: std::path::PathBuf, what: String },
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// Indices of the `k` largest of `scores`, largest first (ties by index).
fn top_k(scores: &[f32], k: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    idx.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    idx.truncate(k);
    idx
}

fn rows(t: &Tensor, idx: &[usize]) -> Result<Tensor> {
    let i: Vec<u32> = idx.iter().map(|&i| i as u32).collect();
    t.index_select(&Tensor::from_vec(i, idx.len(), t.device())?, 0)
}

impl StreamLts {
    /// Parameters: `backbone.*` and `head.*` (the single-frame detector's names), then
    /// `temp_fusion.*` and `spatial_fusion.*`.
    pub fn new(config: &StreamLtsConfig, vb: VarBuilder) -> Result<Self> {
        let b = &config.backbone;
        // Created in the order of the parameter names' listing: backbone, head, fusion.
        let backbone = Backbone::new(vb.pp("backbone"), b)?;
        let roi_head = CenterHead::new(b.local_channels, &config.head, vb.pp("head"))?;
        let global_head = config
            .global_head
            .as_ref()
            .map(|h| CenterHead::new(b.global_channels, h, vb.pp("global_head")))
            .transpose()?;
        let mut fusion = StreamFusion::new(
            vb.clone(),
            &config.streamlts.temp_fusion,
            config.streamlts.ablations,
            (b.local_channels, b.global_channels),
            config.streamlts.union_cell,
            (config.streamlts.spatial_keys, config.streamlts.yaw_reference),
        )?;
        if config.streamlts.heading_embedding {
            fusion = fusion.with_heading_embedding(vb.clone())?;
        }
        fusion.spatial = fusion.spatial.with_kind(config.streamlts.spatial_fusion);
        Ok(StreamLts {
            backbone,
            roi_head,
            global_head,
            fusion,
            config: config.clone(),
            device: vb.device().clone(),
        })
    }

    /// The model of `config` (a `streamlts_*.yaml`) in a fresh store seeded by `seed`, its
    /// backbone, RoI head (and global head, when the config has one) loaded from the single-frame
    /// detector's `weights` (e.g.
    /// `perception/weights/single_frame_cpu.safetensors`); TempFusion and SpatialFusion start
    /// from their seeded initialisation. Returns the model and its (trainable) store.
    pub fn from_single_frame(
        config: &Path,
        weights: &Path,
        seed: u64,
    ) -> std::result::Result<(StreamLts, ParamStore), StreamLtsError> {
        let cfg = StreamLtsConfig::from_yaml_file(config)?;
        let store = ParamStore::new(seed);
        let model = StreamLts::new(&cfg, store.var_builder(&Device::Cpu))?;
        let bad = |what: String| StreamLtsError::Weights { path: weights.into(), what };
        let tensors = candle_core::safetensors::load(weights, &Device::Cpu)
            .map_err(|e| bad(e.to_string()))?;
        let mut loaded = 0;
        for (name, var) in store.vars() {
            if !["backbone.", "head.", "global_head."].iter().any(|p| name.starts_with(p)) {
                continue;
            }
            let t = tensors.get(&name).ok_or_else(|| bad(format!("lacks `{name}`")))?;
            if t.shape() != var.shape() {
                return Err(bad(format!(
                    "`{name}` is {:?}, {} needs {:?}",
                    t.dims(),
                    config.display(),
                    var.dims()
                )));
            }
            var.set(&t.to_dtype(var.dtype())?)?;
            loaded += 1;
        }
        if loaded == 0 {
            return Err(bad("holds no backbone or head parameter".into()));
        }
        Ok((model, store))
    }

    /// Backbone and RoI head of one agent: its current queries, global tokens and the RoI
    /// head's raw outputs.
    pub fn front_end(
        &self,
        a: &AgentInput,
        train: bool,
    ) -> Result<(CurrentQueries, GlobalTokens, RoiOutput)> {
        let grid = &self.config.backbone.grid;
        let tf = &self.config.streamlts.temp_fusion;
        let voxels = voxelize(grid, &[a.points]);
        if voxels.num_voxels() == 0 {
            candle_core::bail!("agent {}: no point lies inside the voxel grid", a.agent);
        }
        let out = self.backbone.forward(&voxels, &self.device, train)?;
        let (local, global) = (out.local, out.global);
        let cells = |t: &crate::sparse::SparseTensor| -> Vec<[f64; 2]> {
            let s = t.key().stride;
            t.coords().coords().iter().map(|c| grid.bev_centre(c[1], c[2], s)).collect()
        };
        let centres = cells(&local);
        let head = self.roi_head.forward(local.features())?;
        let scores: Vec<f32> = head.cls.to_vec1()?;
        let pick = top_k(&scores, tf.k_roi);
        let dec = decode_head(&head, &centres, None)?;
        let query_centres: Vec<[f64; 2]> = if self.fusion.flags.roi_regression {
            pick.iter().map(|&i| [dec[i].centre[0], dec[i].centre[1]]).collect()
        } else {
            pick.iter().map(|&i| centres[i]).collect()
        };
        let taus = query_centres
            .iter()
            .map(|c| {
                let s = a.model_to_sensor.apply_point([c[0], c[1], 0.0]);
                a.times.time_at_sensor_xy(s[0], s[1])
            })
            .collect();
        let current = CurrentQueries {
            features: rows(local.features(), &pick)?,
            centres: query_centres,
            taus,
            yaws: pick.iter().map(|&i| dec[i].bbox.yaw).collect(),
        };
        // Global tokens ranked by the global head's score, or by their feature norm where the
        // single-frame detector has no head on P~g.
        let ranks: Vec<f32> = match &self.global_head {
            Some(h) => h.logits(global.features())?.to_vec1()?,
            None => global.features().sqr()?.sum(1)?.to_vec1()?,
        };
        let g = top_k(&ranks, tf.k_g);
        let gc = cells(&global);
        let global = GlobalTokens {
            features: rows(global.features(), &g)?,
            centres: g.iter().map(|&i| gc[i]).collect(),
        };
        Ok((current, global, RoiOutput { head, centres }))
    }

    /// Every agent's `front_end`, the ego's with gradients when `train`. At inference the
    /// agents are independent and run side by side (each agent's result is the same bits as
    /// alone: no kernel's split depends on the load).
    pub fn front_ends(
        &self,
        frame: &FrameInputs,
        train: bool,
    ) -> Result<Vec<(CurrentQueries, GlobalTokens, RoiOutput)>> {
        if train {
            frame.agents.iter().enumerate().map(|(i, a)| self.front_end(a, i == 0)).collect()
        } else {
            use rayon::prelude::*;
            frame.agents.par_iter().map(|a| self.front_end(a, false)).collect()
        }
    }

    /// One frame: every agent's front end and TempFusion (its memory read and pushed), then
    /// SpatialFusion. Cooperators run without gradients; the ego only with `train`.
    pub fn forward(
        &self,
        frame: &FrameInputs,
        memory: &mut MemoryState,
        train: bool,
    ) -> Result<(FrameOutput, Vec<RoiOutput>)> {
        let fronts = self.front_ends(frame, train)?;
        let mut queries = Vec::with_capacity(frame.agents.len());
        let mut rois = Vec::with_capacity(frame.agents.len());
        for (i, (a, (mut current, mut global, roi))) in frame.agents.iter().zip(fronts).enumerate()
        {
            if !(train && i == 0) {
                current.features = current.features.detach();
                global.features = global.features.detach();
            }
            queries.push(AgentQueries {
                agent: a.agent.to_string(),
                current,
                global: Some(global),
                model_to_world: frame.model_to_world,
            });
            rois.push(roi);
        }
        let out = if train {
            let detach = self.config.streamlts.detach_memory;
            self.fusion.step(&queries, frame.t_aligned, memory, detach)?
        } else {
            self.fusion.step_inference(&queries, frame.t_aligned, memory)?
        };
        Ok((out, rois))
    }

    /// The frame's fused detections `(box, score)` in the model frame (the ego sensor frame at
    /// `t_aligned`), after the score filter and rotated BEV NMS, by descending score.
    pub fn detect(
        &self,
        frame: &FrameInputs,
        memory: &mut MemoryState,
    ) -> Result<Vec<(Box3, f64)>> {
        let (out, _) = self.forward(frame, memory, false)?;
        self.fused_detections(&out)
    }

    /// A frame output's fused detections `(box, score)` after the config's post-processing
    /// (score filter, rotated BEV NMS, box merging where set), by descending score.
    pub fn fused_detections(&self, out: &FrameOutput) -> Result<Vec<(Box3, f64)>> {
        let inference = &self.config.inference;
        let u = &out.fused.union;
        let mut rows = decode_head(&out.fused.head, &u.centres, u.ref_yaws.as_deref())?;
        keep_standing_references(&mut rows, &u.centres, self.config.streamlts.standing_speed);
        let keep: Vec<usize> =
            (0..rows.len()).filter(|&i| rows[i].score > inference.score_threshold).collect();
        let boxes: Vec<Box3> = keep.iter().map(|&i| rows[i].bbox).collect();
        let scores: Vec<f32> = keep.iter().map(|&i| rows[i].score as f32).collect();
        Ok(inference.apply(&boxes, &scores))
    }

    /// A fresh memory of the config's T frames per agent.
    pub fn new_memory(&self) -> MemoryState {
        MemoryState::new(self.config.streamlts.temp_fusion.frames)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::synthetic::{scene, SyntheticConfig};

    fn config_dir() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config")
    }

    /// An azimuth table giving every point the time 1 s.
    fn constant_time_table(points: &[[f32; 4]]) -> AzimuthTimeTable {
        AzimuthTimeTable::from_points(points.iter().map(|p| (p[0] as f64, p[1] as f64, 1.0)), 360)
            .unwrap()
    }

    /// The ego's input in its own sensor frame.
    fn ego_input<'a>(points: &'a [[f32; 4]], table: &'a AzimuthTimeTable) -> AgentInput<'a> {
        AgentInput { agent: "ego", points, times: table, model_to_sensor: FrameMap::IDENTITY }
    }

    /// The points of a synthetic scene of `boxes` cars within +-`half` m.
    fn synthetic_points(seed: u64, half: f64, boxes: [usize; 2], ground: usize) -> Vec<[f32; 4]> {
        let sc = SyntheticConfig {
            seed,
            train_scenes: 1,
            val_scenes: 0,
            area: [-half, -half, half, half],
            boxes,
            sensor_height: 1.8,
            density_at_10m: 60.0,
            ground_points: ground,
        };
        scene(&sc, 0).points
    }

    /// With a head on P~g in the config, the global tokens are its best-scoring cells, best
    /// first (not the largest feature norms).
    #[test]
    fn global_tokens_are_the_global_heads_top_cells() {
        let text = std::fs::read_to_string(config_dir().join("streamlts_cpu.yaml")).unwrap()
            + "global_head: { hidden: 16, layers: 1, prior: 0.01 }\n";
        let t = tempfile::tempdir().unwrap();
        let path = t.path().join("g.yaml");
        std::fs::write(&path, text).unwrap();
        let cfg = StreamLtsConfig::from_yaml_file(&path).unwrap();
        let model = StreamLts::new(&cfg, ParamStore::new(4).var_builder(&Device::Cpu)).unwrap();
        let points = synthetic_points(3, 30.0, [4, 6], 4000);
        let table = constant_time_table(&points);
        let a = ego_input(&points, &table);
        let (_, tokens, _) = model.front_end(&a, false).unwrap();
        let grid = &cfg.backbone.grid;
        let out = model.backbone.forward(&voxelize(grid, &[&points]), &Device::Cpu, false).unwrap();
        let head = model.global_head.as_ref().unwrap();
        let scores: Vec<f32> = head.logits(out.global.features()).unwrap().to_vec1().unwrap();
        let norms: Vec<f32> =
            out.global.features().sqr().unwrap().sum(1).unwrap().to_vec1().unwrap();
        let k = cfg.streamlts.temp_fusion.k_g;
        let centre = |i: usize| {
            let c = out.global.coords().coords()[i];
            grid.bev_centre(c[1], c[2], out.global.key().stride)
        };
        let by_score: Vec<[f64; 2]> = top_k(&scores, k).into_iter().map(centre).collect();
        let by_norm: Vec<[f64; 2]> = top_k(&norms, k).into_iter().map(centre).collect();
        assert_ne!(
            by_score, by_norm,
            "the two rankings must differ for this test to mean anything"
        );
        assert_eq!(tokens.centres, by_score);
    }

    /// The shipped single-frame weights load into the CPU config's backbone and RoI head; three
    /// frames of an ego and a cooperator run with memory carried between them; the ablation
    /// switches change what runs.
    #[test]
    fn loads_the_single_frame_weights_and_runs_frames_with_memory() {
        let weights =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/single_frame_cpu.safetensors");
        let cfg = config_dir().join("streamlts_cpu.yaml");
        let (model, store) = StreamLts::from_single_frame(&cfg, &weights, 1).unwrap();
        let file = candle_core::safetensors::load(&weights, &Device::Cpu).unwrap();
        let vars: std::collections::HashMap<_, _> = store.vars().into_iter().collect();
        let w = "backbone.minkunet.stage1.entry.conv.weight";
        let d: f32 = (vars[w].as_tensor() - &file[w])
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert_eq!(d, 0.0, "{w} was not loaded");
        let points = synthetic_points(2, 20.0, [3, 5], 3000);
        let mut memory = model.new_memory();
        let mut sizes = Vec::new();
        for k in 0..3 {
            let t = 5.0 + 0.1 * k as f64;
            let fire = |p: &[f32; 4]| {
                let az = (p[1] as f64).atan2(p[0] as f64) + std::f64::consts::PI;
                (p[0] as f64, p[1] as f64, t - 0.1 + az / std::f64::consts::TAU * 0.1)
            };
            let table = AzimuthTimeTable::from_points(points.iter().map(fire), 360).unwrap();
            let agents = ["ego", "cav"]
                .map(|agent| AgentInput {
                    agent,
                    points: &points,
                    times: &table,
                    model_to_sensor: FrameMap::IDENTITY,
                })
                .into_iter()
                .collect();
            let frame = FrameInputs { t_aligned: t, model_to_world: FrameMap::IDENTITY, agents };
            let (out, _) = model.forward(&frame, &mut memory, false).unwrap();
            sizes.push(out.local[0].centres.len());
            assert!(out.shared_bytes[0] == 0 && out.shared_bytes[1] > 0);
            let dets = model.detect(&frame, &mut model.new_memory()).unwrap();
            assert!(dets.iter().all(|(b, s)| b.l.is_finite() && *s > 0.5));
        }
        // The RoI-regression switch: off, every query sits at its P^l cell's centre.
        let mut model = model;
        let table = constant_time_table(&points);
        let a = ego_input(&points, &table);
        let on_grid = |c: &[f64; 2]| {
            let g = model.config.backbone.grid.range;
            (0..2).all(|k| {
                let u = (c[k] - g[k] as f64) / 0.8 - 0.5;
                (u - u.round()).abs() < 1e-4
            })
        };
        let regressed = model.front_end(&a, false).unwrap().0.centres;
        assert!(!regressed.iter().all(on_grid));
        model.fusion.flags.roi_regression = false;
        assert!(model.front_end(&a, false).unwrap().0.centres.iter().all(on_grid));
        let tf = &model.config.streamlts.temp_fusion;
        // No memory in the first frame; then the t-1 memory queries join the current ones.
        assert_eq!(sizes[1], sizes[0] + tf.k_q.min(sizes[0]));
        assert_eq!(memory.get("ego").unwrap().len(), 3);
    }
}
