//! Generated scenarios as StreamLTS sequences: every frame's agents run through the model's
//! front end (backbone and RoI head, frozen) once, exactly as `tacood run` feeds them (the
//! PCDs decoded, each agent's points moved into the ego sensor frame at `t_aligned`, its own
//! azimuth table), and the outputs are kept: the current queries and global tokens per agent
//! and frame, with the frame's time-aligned targets and scored ground truth. TempFusion and
//! SpatialFusion then train and run over these frames with their memory, many times, at a
//! fraction of the cost of the backbone.
//!
//! Latency: a cooperator delayed by `d` frames contributes the queries of its revolution `d`
//! frames earlier, re-projected into the current model frame (`P_now^-1 P_then`), with their own
//! (older) query times, so TempFusion sees them as old.

use super::frame_map::FrameMap;
use super::frame_step::AgentQueries;
use super::model::StreamLts;
use super::online::{frame_inputs, model_inputs};
use super::temp_fusion::{CurrentQueries, GlobalTokens};
use crate::eval::{gt_frame, FrameDetections, GtFrame};
use crate::frame_detector::LoopFrame;
use crate::heads::targets::LabeledBox;
use candle_core::{Device, Result, Tensor};
use rayon::prelude::*;
use sim::frames::{FrameId, FrameRecord};
use sim::trajectory::ClassGroup;
use std::path::{Path, PathBuf};

/// One agent's front-end output in a frame (model frame = the ego sensor frame at `t_aligned`).
#[derive(Debug, Clone)]
pub struct CachedAgent {
    pub agent: String,
    /// `[K, C_local]` row-major.
    pub features: Vec<f32>,
    pub centres: Vec<[f64; 2]>,
    pub taus: Vec<f64>,
    /// The RoI head's headings of the queries.
    pub yaws: Vec<f64>,
    /// `[G, C_global]` row-major.
    pub global_features: Vec<f32>,
    pub global_centres: Vec<[f64; 2]>,
}

/// One frame of a scenario with every present agent's front-end output (the ego first, when
/// it has points in the grid), its training targets and its scored ground truth.
#[derive(Debug, Clone)]
pub struct CachedFrame {
    pub frame: FrameId,
    pub t_aligned: f64,
    pub model_to_world: FrameMap,
    /// Whether `agents[0]` is the ego (a frame without ego points is never trained on or
    /// detected in; it resets the memory).
    pub has_ego: bool,
    pub agents: Vec<CachedAgent>,
    /// The vehicles some agent of the frame hit, at `t_aligned` in the model frame with their
    /// velocities (the paper's targets: vehicles only, the ego's own carrier never).
    pub targets: Vec<LabeledBox>,
    /// What `tacood eval` scores against (every non-ego object, classes kept).
    pub gt: GtFrame,
}

/// A scenario folder's frames in `frames.jsonl` order.
#[derive(Debug, Clone)]
pub struct CachedScenario {
    pub dir: PathBuf,
    pub frames: Vec<CachedFrame>,
}

#[derive(Debug, thiserror::Error)]
pub enum SequenceDataError {
    #[error(transparent)]
    Export(#[from] sim::export::ExportError),
    #[error("cannot read {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Pcd { path: PathBuf, message: String },
    #[error("{dir} frame {frame}: {message}")]
    Frame { dir: PathBuf, frame: FrameId, message: String },
    #[error("{0}: no frames (expected a scenario folder holding a non-empty frames.jsonl)")]
    Empty(PathBuf),
}

fn rows_of(t: &Tensor) -> Result<Vec<f32>> {
    t.flatten_all()?.to_vec1()
}

/// The training targets of `rec`: vehicles (car, truck, bus, motorcycle) other than the ego that
/// at least one of the frame's agents hit, at `t_aligned` in the ego sensor frame.
pub fn frame_targets(rec: &FrameRecord) -> Vec<LabeledBox> {
    rec.objects
        .iter()
        .filter(|o| !o.is_ego && ClassGroup::Vehicle.contains(o.class))
        .filter(|o| o.observed.iter().any(|ob| ob.num_points > 0))
        .map(|o| LabeledBox { bbox: o.box_aligned_ego, velocity: o.velocity_ego })
        .collect()
}

/// Every frame of the scenario folder `dir` through `model`'s front end (frames in parallel;
/// each frame's result does not depend on the thread count). `progress` is advanced once per
/// frame.
pub fn cache_scenario(
    model: &StreamLts,
    dir: &Path,
    progress: &indicatif::ProgressBar,
) -> std::result::Result<CachedScenario, SequenceDataError> {
    let records = sim::export::read_frames(dir)?;
    if records.is_empty() {
        return Err(SequenceDataError::Empty(dir.to_path_buf()));
    }
    let store = sim::export::read_trajectories_csv(&dir.join("trajectories.csv"))?;
    let range = model.config.backbone.grid.range;
    let frames = records
        .par_iter()
        .map(|rec| {
            let bad = |message: String| SequenceDataError::Frame {
                dir: dir.to_path_buf(),
                frame: rec.frame,
                message,
            };
            let clouds = rec
                .agents
                .iter()
                .map(|a| {
                    let path = dir.join(&a.pcd);
                    let bytes = std::fs::read(&path)
                        .map_err(|source| SequenceDataError::Io { path: path.clone(), source })?;
                    sim::dataset::pcd::decode(&bytes)
                        .map_err(|e| SequenceDataError::Pcd { path, message: e.to_string() })
                })
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let frame = LoopFrame { record: rec, clouds: &clouds, store: &store };
            let data = frame_inputs(&frame, &range).map_err(|e| bad(e.to_string()))?;
            let inputs = model_inputs(rec, &data);
            let mut agents = Vec::with_capacity(inputs.agents.len());
            for a in &inputs.agents {
                let (current, global, _) =
                    model.front_end(a, false).map_err(|e| bad(e.to_string()))?;
                let feats = |t: &Tensor| rows_of(t).map_err(|e| bad(e.to_string()));
                agents.push(CachedAgent {
                    agent: a.agent.to_string(),
                    features: feats(&current.features)?,
                    centres: current.centres,
                    taus: current.taus,
                    yaws: current.yaws,
                    global_features: feats(&global.features)?,
                    global_centres: global.centres,
                });
            }
            progress.inc(1);
            Ok::<_, SequenceDataError>(CachedFrame {
                frame: rec.frame,
                t_aligned: rec.t_aligned,
                model_to_world: inputs.model_to_world,
                has_ego: data.2.first() == Some(&0),
                agents,
                targets: frame_targets(rec),
                gt: gt_frame(rec),
            })
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    Ok(CachedScenario { dir: dir.to_path_buf(), frames })
}

/// The number of frames of the folders' `frames.jsonl` (for a progress bar's length).
pub fn count_frames(dirs: &[PathBuf]) -> std::result::Result<u64, SequenceDataError> {
    let mut n = 0;
    for d in dirs {
        n += sim::export::read_frames(d)?.len() as u64;
    }
    Ok(n)
}

impl CachedScenario {
    /// Whether frames `k - n + 1 ..= k` are consecutive revolutions (frame ids one apart).
    pub fn consecutive(&self, k: usize, n: usize) -> bool {
        k + 1 >= n && (k + 1 - n..k).all(|j| self.frames[j + 1].frame == self.frames[j].frame + 1)
    }

    /// The model's queries of frame `k`: the ego's own, then each cooperator's from `delay`
    /// frames earlier (when that frame exists and is `delay` revolutions back), re-projected
    /// into frame `k`'s model frame; `None`: the ego alone. Empty when frame `k` has no ego.
    pub fn frame_queries(
        &self,
        k: usize,
        delay: Option<usize>,
        device: &Device,
    ) -> Result<Vec<AgentQueries>> {
        let now = &self.frames[k];
        if !now.has_ego {
            return Ok(Vec::new());
        }
        let m = now.model_to_world;
        let mut out = vec![to_queries(&now.agents[0], None, &m, device)?];
        let Some(delay) = delay else { return Ok(out) };
        let source = (delay <= k)
            .then(|| &self.frames[k - delay])
            .filter(|f| f.frame + delay as u64 == now.frame);
        if let Some(src) = source {
            let then_to_now = (delay > 0).then(|| m.inverse().then_after(&src.model_to_world));
            for a in src.agents.iter().filter(|a| a.agent != now.agents[0].agent) {
                out.push(to_queries(a, then_to_now.as_ref(), &m, device)?);
            }
        }
        Ok(out)
    }
}

/// A cached agent as the fusion's input, its positions mapped by `map` when given.
fn to_queries(
    a: &CachedAgent,
    map: Option<&FrameMap>,
    model_to_world: &FrameMap,
    device: &Device,
) -> Result<AgentQueries> {
    let moved = |c: &[[f64; 2]]| -> Vec<[f64; 2]> {
        match map {
            None => c.to_vec(),
            Some(m) => c
                .iter()
                .map(|p| {
                    let q = m.apply_point([p[0], p[1], 0.0]);
                    [q[0], q[1]]
                })
                .collect(),
        }
    };
    let k = a.centres.len();
    let g = a.global_centres.len();
    let c = a.features.len().checked_div(k).unwrap_or(0);
    let cg = a.global_features.len().checked_div(g).unwrap_or(0);
    Ok(AgentQueries {
        agent: a.agent.clone(),
        current: CurrentQueries {
            features: Tensor::from_slice(&a.features, (k, c), device)?,
            centres: moved(&a.centres),
            taus: a.taus.clone(),
            yaws: match map {
                None => a.yaws.clone(),
                Some(m) => a.yaws.iter().map(|&y| m.apply_yaw(y)).collect(),
            },
        },
        global: Some(GlobalTokens {
            features: Tensor::from_slice(&a.global_features, (g, cg), device)?,
            centres: moved(&a.global_centres),
        }),
        model_to_world: *model_to_world,
    })
}

/// Detections of every frame of a cached scenario in order, the memory carried (and reset
/// where frames are not consecutive or the ego has no points), cooperators `delay` frames old
/// (`None`: the ego alone).
pub fn detect_scenario(
    model: &StreamLts,
    scn: &CachedScenario,
    delay: Option<usize>,
) -> candle_core::Result<Vec<FrameDetections>> {
    let mut memory = model.new_memory();
    let mut out = Vec::with_capacity(scn.frames.len());
    for (k, f) in scn.frames.iter().enumerate() {
        if !f.has_ego || !scn.consecutive(k, 2) {
            memory.reset();
        }
        if !f.has_ego {
            out.push(FrameDetections::new(f.frame, Vec::new(), Vec::new()));
            continue;
        }
        let queries = scn.frame_queries(k, delay, &Device::Cpu)?;
        let step = model.fusion.step_inference(&queries, f.t_aligned, &mut memory)?;
        let found = model.fused_detections(&step)?;
        out.push(FrameDetections::new(
            f.frame,
            found.iter().map(|d| d.0).collect(),
            found.iter().map(|d| d.1).collect(),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::geometry::Pose;

    fn agent(name: &str, centres: Vec<[f64; 2]>, tau: f64, feature: f32) -> CachedAgent {
        CachedAgent {
            agent: name.into(),
            features: vec![feature; centres.len() * 3],
            taus: vec![tau; centres.len()],
            yaws: vec![0.0; centres.len()],
            global_features: vec![feature; 2],
            global_centres: vec![[1.0, 2.0]],
            centres,
        }
    }

    /// Frames `ids` of an ego driving +x at 15 m/s while turning (0.05 rad per frame), with a
    /// cooperator whose single query sits at model (10, 5) in every frame.
    fn scenario(ids: &[u64]) -> CachedScenario {
        let frames = ids
            .iter()
            .enumerate()
            .map(|(k, &id)| {
                let pose = Pose { x: 1.5 * k as f64, yaw: 0.05 * k as f64, ..Default::default() };
                let t = 0.1 * id as f64;
                CachedFrame {
                    frame: id,
                    t_aligned: t,
                    model_to_world: FrameMap::from_pose(&pose),
                    has_ego: true,
                    agents: vec![
                        agent("ego", vec![[0.0, 0.0]], t - 0.05, k as f32),
                        agent("cav", vec![[10.0, 5.0]], t - 0.02, 10.0 + k as f32),
                    ],
                    targets: Vec::new(),
                    gt: GtFrame { frame: id, objects: Vec::new() },
                }
            })
            .collect();
        CachedScenario { dir: PathBuf::from("test"), frames }
    }

    /// A cooperator delayed by d frames brings the queries of its revolution d frames back:
    /// their features and query times, at the same world positions (re-projected into the
    /// current model frame), never the current frame's. Without that older frame, it is absent.
    #[test]
    fn a_delayed_cooperator_keeps_its_world_positions_and_its_times() {
        let scn = scenario(&[10, 11, 12]);
        let dev = Device::Cpu;
        let now = scn.frame_queries(2, Some(0), &dev).unwrap();
        assert_eq!(now.len(), 2);
        assert_eq!(now[1].current.centres, vec![[10.0, 5.0]]);
        let feature = |q: &AgentQueries| q.current.features.to_vec2::<f32>().unwrap()[0][0];
        assert_eq!(feature(&now[1]), 12.0);
        let late = scn.frame_queries(2, Some(2), &dev).unwrap();
        assert_eq!((late[0].agent.as_str(), feature(&late[0])), ("ego", 2.0));
        let coop = &late[1];
        assert_eq!(feature(coop), 10.0);
        assert!((coop.current.taus[0] - (1.0 - 0.02)).abs() < 1e-12);
        let c = coop.current.centres[0];
        let world_now = scn.frames[2].model_to_world.apply_point([c[0], c[1], 0.0]);
        let world_then = scn.frames[0].model_to_world.apply_point([10.0, 5.0, 0.0]);
        for i in 0..3 {
            assert!((world_now[i] - world_then[i]).abs() < 1e-9, "{world_now:?} {world_then:?}");
        }
        assert!((c[0] - 10.0).abs() > 0.5, "the centre was not re-projected: {c:?}");
        let g = coop.global.as_ref().unwrap().centres[0];
        let gw = scn.frames[2].model_to_world.apply_point([g[0], g[1], 0.0]);
        let gw0 = scn.frames[0].model_to_world.apply_point([1.0, 2.0, 0.0]);
        assert!((gw[0] - gw0[0]).abs() < 1e-9 && (gw[1] - gw0[1]).abs() < 1e-9);
        assert!(coop.model_to_world == scn.frames[2].model_to_world);
        // Frame 11 is missing: two frames before 12 is not revolution 10, so no cooperator.
        let gap = scenario(&[9, 10, 12]);
        assert_eq!(gap.frame_queries(2, Some(2), &dev).unwrap().len(), 1);
        assert_eq!(scn.frame_queries(1, Some(2), &dev).unwrap().len(), 1);
        assert_eq!(scn.frame_queries(2, None, &dev).unwrap().len(), 1);
        // No ego points: nothing.
        let mut blind = scenario(&[1, 2]);
        blind.frames[1].has_ego = false;
        assert!(blind.frame_queries(1, Some(0), &dev).unwrap().is_empty());
    }

    /// Windows are runs of consecutive revolutions that all have ego points.
    #[test]
    fn windows_need_consecutive_frames_with_ego_points() {
        let mut scn = scenario(&[1, 2, 3, 4, 6, 7, 8, 9, 10]);
        scn.frames[7].has_ego = false; // frame 9
        let w = super::super::training::windows(&[scn.clone()], 4);
        assert_eq!(w, vec![(0, 3)]);
        assert!(scn.consecutive(3, 4) && !scn.consecutive(4, 2) && scn.consecutive(8, 5));
        assert_eq!(super::super::training::windows(&[scn], 1).len(), 8);
    }
}
