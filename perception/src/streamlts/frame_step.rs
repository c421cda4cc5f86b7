//! One frame of StreamLTS after the front end: TempFusion per agent (each with its own memory,
//! pushed afterwards), SpatialFusion of all agents' outputs at the ego, and the losses of the
//! frame against its time-aligned boxes.

use super::config::{Ablations, SpatialKeys, TempFusionConfig, YawReference};
use super::frame_map::FrameMap;
use super::memory::{MemoryState, MemoryView};
use super::spatial_fusion::{FusedQueries, SharedQueries, SpatialFusion};
use super::temp_fusion::{
    decode_rows, memory_frame, CurrentQueries, GlobalTokens, TempFusion, TempFusionOutput,
};
use crate::heads::center_head::{CenterHead, CenterLossConfig, HeadOutput};
use crate::heads::targets::{assign_relative, LabeledBox};
use crate::train::Losses;
use candle_core::Result;
use candle_nn::VarBuilder;

/// One agent's front-end output for the frame, in the ego's model frame.
pub struct AgentQueries {
    pub agent: String,
    pub current: CurrentQueries,
    pub global: Option<GlobalTokens>,
    /// The frame's model frame -> world (the ego's pose at `t_aligned`, augmentation undone).
    pub model_to_world: FrameMap,
}

/// The frame's outputs: per agent its TempFusion (LQDet) output, then the fused GQDet one.
pub struct FrameOutput {
    pub agents: Vec<String>,
    pub local: Vec<TempFusionOutput>,
    pub fused: FusedQueries,
    /// Bytes each agent sends the ego this frame (0 for the ego itself).
    pub shared_bytes: Vec<usize>,
}

/// TempFusion (weights shared by the agents) and SpatialFusion.
pub struct StreamFusion {
    pub temp: TempFusion,
    pub spatial: SpatialFusion,
    pub flags: Ablations,
    k_q: usize,
}

impl StreamFusion {
    /// Parameters under `temp_fusion.*` and `spatial_fusion.*`; `cell` the union's cell side,
    /// `keys` the agents its attention reads, `yaw` what the QDet heads' yaw codes are
    /// relative to.
    pub fn new(
        vb: VarBuilder,
        cfg: &TempFusionConfig,
        flags: Ablations,
        (local_channels, global_channels): (usize, usize),
        cell: f64,
        (keys, yaw): (SpatialKeys, YawReference),
    ) -> Result<Self> {
        Ok(StreamFusion {
            temp: TempFusion::new(vb.pp("temp_fusion"), cfg, local_channels, global_channels)?
                .with_yaw_reference(yaw),
            spatial: SpatialFusion::new(
                vb.pp("spatial_fusion"),
                cfg.d_model,
                &cfg.qdet,
                cell,
                keys,
            )?,
            flags,
            k_q: cfg.k_q,
        })
    }

    /// With TempFusion's heading embedding (`streamlts.heading_embedding`), its parameters
    /// under `temp_fusion.heading` of `vb` (the store `new` took).
    pub fn with_heading_embedding(mut self, vb: VarBuilder) -> Result<Self> {
        self.temp = self.temp.with_heading_embedding(vb.pp("temp_fusion"))?;
        Ok(self)
    }

    /// One frame at `now` (its `t_aligned`); `agents[0]` is the ego. Each agent's memory is
    /// read, then its top-K_q pushed (`detach`: without their graph). Agents absent from
    /// `agents` lose their memory.
    pub fn step(
        &self,
        agents: &[AgentQueries],
        now: f64,
        memory: &mut MemoryState,
        detach: bool,
    ) -> Result<FrameOutput> {
        let present: Vec<&str> = agents.iter().map(|a| a.agent.as_str()).collect();
        memory.retain_agents(&present);
        let mut local = Vec::with_capacity(agents.len());
        for a in agents {
            let queue = memory.queue(&a.agent);
            let view = if self.flags.temp_fusion {
                queue.view(now, &a.model_to_world, self.flags.time)
            } else {
                Vec::new()
            };
            let out = self.temp.forward(&a.current, a.global.as_ref(), &view, now, &self.flags)?;
            if self.flags.temp_fusion {
                queue.push(memory_frame(&out, self.k_q, now, &a.model_to_world, detach)?);
            }
            local.push(out);
        }
        self.fuse(present, local)
    }

    /// `step` at inference (memory detached): the agents' TempFusions, independent of each
    /// other, run side by side; the same outputs and memory, bit for bit.
    pub fn step_inference(
        &self,
        agents: &[AgentQueries],
        now: f64,
        memory: &mut MemoryState,
    ) -> Result<FrameOutput> {
        use rayon::prelude::*;
        let present: Vec<&str> = agents.iter().map(|a| a.agent.as_str()).collect();
        memory.retain_agents(&present);
        let views: Vec<Vec<MemoryView>> = agents
            .iter()
            .map(|a| match self.flags.temp_fusion {
                true => memory.queue(&a.agent).view(now, &a.model_to_world, self.flags.time),
                false => Vec::new(),
            })
            .collect();
        let local: Vec<TempFusionOutput> = agents
            .par_iter()
            .zip(&views)
            .map(|(a, view)| {
                self.temp.forward(&a.current, a.global.as_ref(), view, now, &self.flags)
            })
            .collect::<Result<_>>()?;
        if self.flags.temp_fusion {
            for (a, out) in agents.iter().zip(&local) {
                let frame = memory_frame(out, self.k_q, now, &a.model_to_world, true)?;
                memory.queue(&a.agent).push(frame);
            }
        }
        self.fuse(present, local)
    }

    /// SpatialFusion of the agents' TempFusion outputs.
    fn fuse(&self, present: Vec<&str>, local: Vec<TempFusionOutput>) -> Result<FrameOutput> {
        let scores: Vec<Vec<f64>> = local
            .iter()
            .map(|o| Ok(decode_rows(o)?.into_iter().map(|r| r.score).collect()))
            .collect::<Result<_>>()?;
        let shared: Vec<SharedQueries> = local
            .iter()
            .zip(&scores)
            .map(|(o, s)| SharedQueries {
                features: &o.features,
                centres: &o.centres,
                scores: s,
                ref_yaws: o.ref_yaws.as_deref(),
            })
            .collect();
        let shared_bytes =
            shared.iter().enumerate().map(|(i, s)| if i == 0 { 0 } else { s.bytes() }).collect();
        let fused = self.spatial.forward(&shared)?;
        Ok(FrameOutput {
            agents: present.iter().map(|s| s.to_string()).collect(),
            local,
            fused,
            shared_bytes,
        })
    }
}

/// The frame's losses against its time-aligned `boxes` (model frame): LQDet's averaged over
/// the first `local_agents` agents (`lqdet.*`, the same names however many agents a frame has)
/// and GQDet's (`gqdet.*`).
pub fn frame_losses(
    out: &FrameOutput,
    boxes: &[LabeledBox],
    cfg: &CenterLossConfig,
    local_agents: usize,
) -> Result<Losses> {
    let head_loss = |head: &HeadOutput, centres: &[[f64; 2]], refs: Option<&[f64]>| {
        let t = assign_relative(centres, refs, boxes, cfg.min_radius, cfg.targets);
        CenterHead::loss(head, &t, cfg)
    };
    let mut losses = Losses::default();
    let local = out
        .local
        .iter()
        .take(local_agents)
        .map(|o| head_loss(&o.head, &o.centres, o.ref_yaws.as_deref()))
        .collect::<Result<Vec<_>>>()?;
    if !local.is_empty() {
        losses.extend_prefixed("lqdet", Losses::mean(&local)?);
    }
    let fused = &out.fused;
    losses.extend_prefixed(
        "gqdet",
        head_loss(&fused.head, &fused.union.centres, fused.union.ref_yaws.as_deref())?,
    );
    Ok(losses)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::heads::center_head::CenterHeadConfig;
    use crate::train::ParamStore;
    use candle_core::{DType, Device};
    use sim::geometry::Box3;

    pub(crate) fn tiny_config() -> TempFusionConfig {
        TempFusionConfig {
            d_model: 16,
            heads: 2,
            ffn: 32,
            k_roi: 12,
            k_g: 4,
            k_q: 6,
            frames: 3,
            motion_freqs: 2,
            position_period: 4.0,
            qdet: CenterHeadConfig { hidden: 16, layers: 1, prior: 0.01 },
        }
    }

    /// The fusion of `tiny_config` in a store seeded by `seed` (8 local, 6 global channels).
    fn tiny_fusion(seed: u64, yaw: YawReference) -> (ParamStore, StreamFusion) {
        let store = ParamStore::new(seed);
        let fusion = StreamFusion::new(
            store.var_builder(&Device::Cpu),
            &tiny_config(),
            Ablations::default(),
            (8, 6),
            0.8,
            (SpatialKeys::Masked, yaw),
        )
        .unwrap();
        (store, fusion)
    }

    /// A 4-frame window of two agents (random features, queries around two boxes, the ego
    /// driving), loss on the newest frame only, memory detached: every trainable parameter
    /// of TempFusion and SpatialFusion receives a non-zero gradient.
    #[test]
    fn every_parameter_gets_a_gradient_in_one_window() {
        let cfg = tiny_config();
        let (store, mut fusion) = tiny_fusion(5, YawReference::Query);
        let boxes = [
            LabeledBox {
                bbox: Box3 { x: 5.0, y: 2.0, z: -1.0, l: 4.0, w: 2.0, h: 1.5, yaw: 0.3 },
                velocity: [10.0, 2.0],
            },
            LabeledBox {
                bbox: Box3 { x: -6.0, y: 4.0, z: -1.0, l: 4.5, w: 1.9, h: 1.6, yaw: -1.2 },
                velocity: [0.0, 0.0],
            },
        ];
        let mut memory = MemoryState::new(cfg.frames);
        memory.reset();
        let mut last = None;
        for k in 0..4 {
            let now = 3.4 + 0.1 * k as f64;
            let pose = sim::geometry::Pose {
                x: 1.0 * k as f64,
                yaw: 0.02 * k as f64,
                ..Default::default()
            };
            let agents: Vec<AgentQueries> = (0..2)
                .map(|a| {
                    let seed = 200 + 10 * k as u64 + a as u64;
                    let centres: Vec<[f64; 2]> = (0..cfg.k_roi)
                        .map(|i| {
                            let b = &boxes[i % 2].bbox;
                            [b.x + 0.8 * (i / 2 % 3) as f64 - 0.8, b.y + 0.4 * (i / 6) as f64]
                        })
                        .collect();
                    AgentQueries {
                        agent: format!("agent{a}"),
                        current: CurrentQueries {
                            features: crate::nn::seeded::randn(
                                seed,
                                0.0,
                                1.0,
                                (cfg.k_roi, 8),
                                DType::F32,
                            ),
                            taus: (0..cfg.k_roi).map(|i| now - 0.008 * i as f64).collect(),
                            yaws: (0..cfg.k_roi).map(|i| 0.1 * i as f64).collect(),
                            centres,
                        },
                        global: Some(GlobalTokens {
                            features: crate::nn::seeded::randn(
                                seed + 1000,
                                0.0,
                                1.0,
                                (cfg.k_g, 6),
                                DType::F32,
                            ),
                            centres: (0..cfg.k_g).map(|i| [3.2 * i as f64 - 6.0, 1.6]).collect(),
                        }),
                        model_to_world: FrameMap::from_pose(&pose),
                    }
                })
                .collect();
            last = Some(fusion.step(&agents, now, &mut memory, true).unwrap());
        }
        let out = last.unwrap();
        // The newest frame's queries: 12 current + 6 memory rows of t-1 per agent.
        assert_eq!(out.local[0].centres.len(), cfg.k_roi + cfg.k_q);
        assert_eq!(memory.get("agent0").unwrap().len(), 3);
        // Per query: its feature, position and reference heading, f32.
        assert_eq!(out.shared_bytes, vec![0, (cfg.k_roi + cfg.k_q) * (16 + 2 + 1) * 4]);
        // The global-attention switch: with it off, the global tokens do not matter.
        let probe = |f: &StreamFusion, scale: f64| {
            let mut m = MemoryState::new(cfg.frames);
            let a = AgentQueries {
                agent: "a".into(),
                current: CurrentQueries {
                    features: crate::nn::seeded::randn(7, 0.0, 1.0, (cfg.k_roi, 8), DType::F32),
                    centres: (0..cfg.k_roi).map(|i| [i as f64, 0.0]).collect(),
                    taus: vec![2.95; cfg.k_roi],
                    yaws: vec![0.0; cfg.k_roi],
                },
                global: Some(GlobalTokens {
                    features: (crate::nn::seeded::randn(8, 0.0, 1.0, (cfg.k_g, 6), DType::F32)
                        * scale)
                        .unwrap(),
                    centres: (0..cfg.k_g).map(|i| [0.0, i as f64]).collect(),
                }),
                model_to_world: FrameMap::IDENTITY,
            };
            let o = f.step(&[a], 3.0, &mut m, true).unwrap();
            o.local[0].features.flatten_all().unwrap().to_vec1::<f32>().unwrap()
        };
        assert_ne!(probe(&fusion, 1.0), probe(&fusion, 3.0));
        fusion.flags.global_attention = false;
        assert_eq!(probe(&fusion, 1.0), probe(&fusion, 3.0));
        let losses = frame_losses(&out, &boxes, &CenterLossConfig::default(), 1).unwrap();
        let grads = losses.total().unwrap().backward().unwrap();
        let vars = store.vars();
        assert!(vars.len() > 40, "{} parameters", vars.len());
        for (name, v) in vars {
            let g = grads.get(&v).unwrap_or_else(|| panic!("{name} has no gradient"));
            let n: f32 = g.abs().unwrap().sum_all().unwrap().to_scalar().unwrap();
            assert!(n > 0.0, "{name} has a zero gradient");
        }
    }

    /// The memory holds the last T frames' own observations: after many frames every entry's
    /// query time lies within the sweep (0.1 s) before the frame that pushed it, so no entry
    /// grows older than T frames however long the sequence runs (a re-pushed memory row would
    /// keep its old time and be read ever older).
    #[test]
    fn memory_entries_are_never_older_than_their_frames() {
        let cfg = tiny_config();
        let (_store, fusion) = tiny_fusion(9, YawReference::Absolute);
        let mut memory = MemoryState::new(cfg.frames);
        let mut max_lag = 0f64;
        let mut oldest = 0f64;
        for k in 0..12u64 {
            let now = 2.0 + 0.1 * k as f64;
            let pose = sim::geometry::Pose { x: 0.5 * k as f64, ..Default::default() };
            let agent = AgentQueries {
                agent: "a".into(),
                current: CurrentQueries {
                    features: crate::nn::seeded::randn(
                        300 + k,
                        0.0,
                        1.0,
                        (cfg.k_roi, 8),
                        DType::F32,
                    ),
                    centres: (0..cfg.k_roi).map(|i| [2.0 * i as f64 - 10.0, 3.0]).collect(),
                    taus: (0..cfg.k_roi).map(|i| now - 0.1 * i as f64 / cfg.k_roi as f64).collect(),
                    yaws: vec![0.0; cfg.k_roi],
                },
                global: None,
                model_to_world: FrameMap::from_pose(&pose),
            };
            let next = 2.0 + 0.1 * (k + 1) as f64;
            fusion.step(&[agent], now, &mut memory, true).unwrap();
            let q = memory.get("a").unwrap();
            let m = FrameMap::from_pose(&sim::geometry::Pose {
                x: 0.5 * (k + 1) as f64,
                ..Default::default()
            });
            let pw = q.view(next, &m, super::super::memory::AgeMode::PointWise);
            let fw = q.view(next, &m, super::super::memory::AgeMode::FrameWise);
            for (p, f) in pw.iter().zip(&fw) {
                assert_eq!(p.ages.len(), cfg.k_q);
                for (a, b) in p.ages.iter().zip(&f.ages) {
                    max_lag = max_lag.max(a - b);
                    oldest = oldest.max(*a);
                }
            }
        }
        assert!(max_lag <= 0.1 + 1e-9, "an entry is {max_lag} s older than its frame");
        assert!(oldest <= 0.1 * cfg.frames as f64 + 0.1 + 1e-9, "oldest entry {oldest} s");
    }

    /// Frame `k` of a window: `n` agents with seeded features, spread positions, one query time
    /// a frame, RoI headings turned by `turn`, each agent's pose moving with `k`.
    fn window_agents(cfg: &TempFusionConfig, k: u64, n: u64, turn: f64) -> Vec<AgentQueries> {
        let now = 4.0 + 0.1 * k as f64;
        (0..n)
            .map(|a| AgentQueries {
                agent: format!("agent{a}"),
                current: CurrentQueries {
                    features: crate::nn::seeded::randn(
                        500 + 10 * k + a,
                        0.0,
                        1.0,
                        (cfg.k_roi, 8),
                        DType::F32,
                    ),
                    centres: (0..cfg.k_roi)
                        .map(|i| [1.1 * i as f64 - 6.0, 0.7 * a as f64])
                        .collect(),
                    taus: vec![now - 0.05; cfg.k_roi],
                    yaws: (0..cfg.k_roi).map(|i| 0.5 * i as f64 - 2.0 + turn).collect(),
                },
                global: None,
                model_to_world: FrameMap::from_pose(&sim::geometry::Pose {
                    x: 1.5 * k as f64,
                    yaw: 0.1 * k as f64,
                    ..Default::default()
                }),
            })
            .collect()
    }

    /// The heading embedding starts at zero: the outputs equal the model's without it, bit for
    /// bit. Once its layer is non-zero, turning the RoI headings (nothing else) changes LQDet's
    /// outputs of the current rows, and of the memory rows after them, where without it
    /// (absolute codes) nothing changes.
    #[test]
    fn heading_embedding_starts_silent_then_reads_the_heading() {
        let cfg = tiny_config();
        let run = |fusion: &StreamFusion, turn: f64| -> (Vec<u32>, usize) {
            let mut memory = MemoryState::new(cfg.frames);
            let mut last = None;
            for k in 0..3u64 {
                let agents = window_agents(&cfg, k, 2, turn);
                last = Some(fusion.step(&agents, 4.0 + 0.1 * k as f64, &mut memory, true).unwrap());
            }
            let out = last.unwrap();
            let bits = out.local[0].head.reg.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            (bits.iter().map(|x| x.to_bits()).collect(), out.local[0].num_current)
        };
        let (_plain_store, plain) = tiny_fusion(13, YawReference::Absolute);
        let (store, with) = tiny_fusion(13, YawReference::Absolute);
        let with = with.with_heading_embedding(store.var_builder(&Device::Cpu)).unwrap();
        assert_eq!(run(&plain, 0.0), run(&with, 0.0), "a zero layer changes nothing");
        assert_eq!(run(&plain, 0.0), run(&plain, 0.7), "without it the headings are not read");
        let (_, w) =
            store.vars().into_iter().find(|(n, _)| n == "temp_fusion.heading.weight").unwrap();
        w.set(&crate::nn::seeded::randn(3, 0.0, 1.0, w.dims(), DType::F32)).unwrap();
        let ((a, current), (b, _)) = (run(&with, 0.0), run(&with, 0.7));
        let code = crate::heads::box_coding::CODE_LEN;
        let (ra, rb): (Vec<_>, Vec<_>) = (a.chunks(code).collect(), b.chunks(code).collect());
        let differ = |rows: std::ops::Range<usize>| rows.into_iter().any(|r| ra[r] != rb[r]);
        assert!(differ(0..current), "current rows read their RoI headings");
        assert!(ra.len() > current && differ(current..ra.len()), "memory rows change too");
    }

    /// `step_inference` (agents side by side) gives `step`'s outputs and memory bit for bit,
    /// over a window long enough that memory rows are read, with global tokens.
    #[test]
    fn inference_step_equals_the_sequential_step() {
        let cfg = tiny_config();
        let (_store, fusion) = tiny_fusion(12, YawReference::Query);
        let bits = |t: &candle_core::Tensor| -> Vec<u32> {
            t.flatten_all().unwrap().to_vec1::<f32>().unwrap().iter().map(|x| x.to_bits()).collect()
        };
        let (mut m1, mut m2) = (MemoryState::new(cfg.frames), MemoryState::new(cfg.frames));
        for k in 0..4u64 {
            let now = 4.0 + 0.1 * k as f64;
            let agents: Vec<AgentQueries> = window_agents(&cfg, k, 3, 0.0)
                .into_iter()
                .map(|mut a| {
                    a.global = Some(GlobalTokens {
                        features: crate::nn::seeded::randn(900 + k, 0.0, 1.0, (4, 6), DType::F32),
                        centres: (0..4).map(|i| [4.0 * i as f64 - 8.0, 3.0]).collect(),
                    });
                    a
                })
                .collect();
            let a = fusion.step(&agents, now, &mut m1, true).unwrap();
            let b = fusion.step_inference(&agents, now, &mut m2).unwrap();
            assert_eq!(a.agents, b.agents);
            for (x, y) in a.local.iter().zip(&b.local) {
                assert_eq!(bits(&x.features), bits(&y.features));
                assert_eq!(bits(&x.head.reg), bits(&y.head.reg));
                assert_eq!(x.num_current, y.num_current);
            }
            assert_eq!(bits(&a.fused.head.cls), bits(&b.fused.head.cls));
            assert_eq!(bits(&a.fused.head.reg), bits(&b.fused.head.reg));
            assert_eq!(a.shared_bytes, b.shared_bytes);
            if k == 3 {
                assert!(a.local[0].num_current < a.local[0].centres.len(), "memory rows read");
            }
        }
        for id in ["agent0", "agent1", "agent2"] {
            let (q1, q2) = (m1.get(id).unwrap(), m2.get(id).unwrap());
            let (v1, v2) = (
                q1.view(4.4, &FrameMap::IDENTITY, super::super::memory::AgeMode::PointWise),
                q2.view(4.4, &FrameMap::IDENTITY, super::super::memory::AgeMode::PointWise),
            );
            assert_eq!(v1.len(), v2.len());
            for (x, y) in v1.iter().zip(&v2) {
                assert_eq!(
                    (&x.centres, &x.velocities, &x.ages),
                    (&y.centres, &y.velocities, &y.ages)
                );
                assert_eq!(bits(&x.embeddings), bits(&y.embeddings));
            }
        }
    }

    /// With `YawReference::Query` the headings LQDet and GQDet decode are relative to their
    /// queries': turning every query's RoI heading by 0.4 rad (features, positions and times
    /// unchanged) turns every decoded box, memory rows and fused ones included, by exactly
    /// 0.4 over a 3-frame window and changes nothing else; with absolute codes nothing turns.
    #[test]
    fn relative_yaw_codes_turn_with_their_references() {
        use super::super::temp_fusion::decode_head;
        let cfg = tiny_config();
        for yaw in [YawReference::Query, YawReference::Absolute] {
            let (_store, fusion) = tiny_fusion(11, yaw);
            let run = |turn: f64| {
                let mut memory = MemoryState::new(cfg.frames);
                let mut last = None;
                for k in 0..3u64 {
                    let now = 4.0 + 0.1 * k as f64;
                    let agents = window_agents(&cfg, k, 2, turn);
                    last = Some(fusion.step(&agents, now, &mut memory, true).unwrap());
                }
                let out = last.unwrap();
                let u = &out.fused.union;
                let mut rows = decode_rows(&out.local[0]).unwrap();
                rows.extend(
                    decode_head(&out.fused.head, &u.centres, u.ref_yaws.as_deref()).unwrap(),
                );
                (rows, out.local[0].num_current)
            };
            let ((a, current), (b, _)) = (run(0.0), run(0.4));
            assert!(a.len() > current, "the window's last frame reads memory rows");
            for (x, y) in a.iter().zip(&b) {
                let d = sim::geometry::angle_diff(x.bbox.yaw, y.bbox.yaw);
                let want = if yaw == YawReference::Query { 0.4 } else { 0.0 };
                assert!((d - want).abs() < 1e-6, "{yaw:?}: turned by {d}");
                assert!((0..3).all(|i| (x.centre[i] - y.centre[i]).abs() < 1e-9));
                assert_eq!(x.score, y.score);
            }
        }
    }
}
