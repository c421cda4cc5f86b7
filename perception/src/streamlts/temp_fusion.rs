//! TempFusion (streamlts.md step 6) of one agent's frame: the current RoI queries and the
//! memory queries are made motion- and time-aware (MTA: MLN on positions, current targets and
//! memory content; a time embedding added to the positions), pass the hybrid decoder layer,
//! get the initial features back as a residual, and LQDet detects on them; the top-K_q are
//! what the agent pushes into its memory.

use super::config::{Ablations, TempFusionConfig, YawReference};
use super::decoder::{Embedded, HybridDecoderLayer};
use super::encoding::{
    motion_vector, nerf, nerf_width, position_width, sine_position, sine_time, MOTION_LEN,
};
use super::frame_map::FrameMap;
use super::memory::{MemoryFrame, MemoryView};
use super::mln::MotionLayerNorm;
use super::motion_match::{MotionMatch, MotionSet};
use crate::heads::box_coding::{decode, CODE_LEN};
use crate::heads::center_head::{CenterHead, HeadOutput};
use crate::nn::{linear, LayerNorm, Linear};
use candle_core::{Device, Result, Tensor};
use candle_nn::{Module, VarBuilder};

/// The 3x4 identity: current queries' pose.
const IDENTITY_POSE: [f64; 12] = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];

/// The current frame's RoI queries of one agent, in the model frame.
#[derive(Debug, Clone)]
pub struct CurrentQueries {
    /// `[K, C_local]`.
    pub features: Tensor,
    /// BEV positions (cell centres, or the RoI head's predicted centres).
    pub centres: Vec<[f64; 2]>,
    /// Query timestamps tau (absolute seconds), from the observing agent's azimuth table.
    pub taus: Vec<f64>,
    /// The RoI head's heading of each query (model frame): its reference under
    /// `YawReference::Query`.
    pub yaws: Vec<f64>,
}

/// The current frame's global tokens (top-K_g cells of P^g).
#[derive(Debug, Clone)]
pub struct GlobalTokens {
    /// `[G, C_global]`.
    pub features: Tensor,
    pub centres: Vec<[f64; 2]>,
}

/// TempFusion's output rows: the current queries, then (with memory) the t-1 memory queries.
pub struct TempFusionOutput {
    /// `[Q, D]`: what LQDet read and what SpatialFusion fuses.
    pub features: Tensor,
    /// The query positions LQDet's codes are relative to.
    pub centres: Vec<[f64; 2]>,
    /// Each row's query timestamp (a memory row keeps its entry's).
    pub taus: Vec<f64>,
    /// Where each row's query was observed at its tau (a memory row keeps its entry's).
    pub observed: Vec<[f64; 2]>,
    /// Each row's reference heading (a memory row's: its pushed box's, re-projected) when the
    /// codes are relative to one (`YawReference::Query`); `None`: absolute yaw codes.
    pub ref_yaws: Option<Vec<f64>>,
    /// LQDet.
    pub head: HeadOutput,
    /// How many of the rows are the current queries (the first ones).
    pub num_current: usize,
}

pub struct TempFusion {
    cfg: TempFusionConfig,
    roi_proj: Linear,
    global_proj: Linear,
    pos_in: Linear,
    pos_out: Linear,
    time_proj: Linear,
    time_norm: LayerNorm,
    mln_pos: MotionLayerNorm,
    mln_target: MotionLayerNorm,
    mln_memory: MotionLayerNorm,
    decoder: HybridDecoderLayer,
    motion: MotionMatch,
    lqdet: CenterHead,
    yaw_reference: YawReference,
    /// `[cos, sin]` of a query's heading -> its content (`with_heading_embedding`).
    heading: Option<Linear>,
}

impl TempFusion {
    /// Parameters under `vb`; `local_channels` / `global_channels` are the backbone's P^l / P^g
    /// widths.
    pub fn new(
        vb: VarBuilder,
        cfg: &TempFusionConfig,
        local_channels: usize,
        global_channels: usize,
    ) -> Result<Self> {
        cfg.validate().map_err(candle_core::Error::msg)?;
        let d = cfg.d_model;
        let c = nerf_width(MOTION_LEN, cfg.motion_freqs);
        Ok(TempFusion {
            roi_proj: linear(local_channels, d, vb.pp("roi_proj"))?,
            global_proj: linear(global_channels, d, vb.pp("global_proj"))?,
            pos_in: linear(position_width(d / 2), d, vb.pp("pos.0"))?,
            pos_out: linear(d, d, vb.pp("pos.1"))?,
            time_proj: linear(d, d, vb.pp("time.proj"))?,
            time_norm: LayerNorm::new(vb.pp("time.norm"), d, 1e-5)?,
            mln_pos: MotionLayerNorm::new(vb.pp("mln_pos"), c, d)?,
            mln_target: MotionLayerNorm::new(vb.pp("mln_target"), c, d)?,
            mln_memory: MotionLayerNorm::new(vb.pp("mln_memory"), c, d)?,
            decoder: HybridDecoderLayer::new(vb.pp("decoder"), d, cfg.heads, cfg.ffn)?,
            motion: MotionMatch::new(vb.pp("motion"), d, d)?,
            lqdet: CenterHead::new(d, &cfg.qdet, vb.pp("lqdet"))?,
            cfg: cfg.clone(),
            yaw_reference: YawReference::Absolute,
            heading: None,
        })
    }

    /// Adds the heading embedding, parameters `heading.{weight,bias}` under `vb` (the
    /// TempFusion's own prefix), both initialised to zero.
    pub fn with_heading_embedding(mut self, vb: VarBuilder) -> Result<Self> {
        let d = self.cfg.d_model;
        let zero = candle_nn::Init::Const(0.0);
        let weight = vb.pp("heading").get_with_hints((d, 2), "weight", zero)?;
        let bias = vb.pp("heading").get_with_hints(d, "bias", zero)?;
        self.heading = Some(Linear::new(weight, Some(bias)));
        Ok(self)
    }

    /// `content + heading([cos, sin] of yaws)` with the heading embedding, else `content`.
    fn with_heading(&self, content: Tensor, yaws: &[f64]) -> Result<Tensor> {
        let Some(h) = &self.heading else { return Ok(content) };
        let cs: Vec<f32> = yaws.iter().flat_map(|y| [y.cos() as f32, y.sin() as f32]).collect();
        let cs = Tensor::from_vec(cs, (yaws.len(), 2), content.device())?;
        content + h.forward(&cs)?
    }

    /// What LQDet's yaw codes are relative to (`Absolute` unless set).
    pub fn with_yaw_reference(mut self, r: YawReference) -> Self {
        self.yaw_reference = r;
        self
    }

    pub fn config(&self) -> &TempFusionConfig {
        &self.cfg
    }

    /// The sinusoidal position embedding through its MLP, `[N, D]`.
    fn position_embedding(&self, xy: &[[f64; 2]], device: &Device) -> Result<Tensor> {
        let s = sine_position(xy, self.cfg.position_period, self.cfg.d_model / 2, device)?;
        self.pos_out.forward(&self.pos_in.forward(&s)?.relu()?)
    }

    /// Motion-time-aware position embedding and the encoded motion of a set of queries.
    fn mta_positions(
        &self,
        xy: &[[f64; 2]],
        motion: &[[f64; MOTION_LEN]],
        ages: &[f64],
        device: &Device,
    ) -> Result<(Tensor, Tensor)> {
        let c = nerf(motion, self.cfg.motion_freqs, device)?;
        let pe = self.mln_pos.forward(&self.position_embedding(xy, device)?, &c)?;
        let te = self.time_norm.forward(&self.time_proj.forward(&sine_time(
            ages,
            self.cfg.d_model,
            device,
        )?)?)?;
        Ok(((pe + te)?, c))
    }

    /// One frame. `memory` is the agent's memory as `MemoryQueue::view` gives it (newest
    /// first); `now` the frame's `t_aligned`.
    pub fn forward(
        &self,
        current: &CurrentQueries,
        global: Option<&GlobalTokens>,
        memory: &[MemoryView],
        now: f64,
        flags: &Ablations,
    ) -> Result<TempFusionOutput> {
        let dev = current.features.device().clone();
        let initial = self.roi_proj.forward(&current.features)?;
        let relative = self.yaw_reference == YawReference::Query;
        if !flags.temp_fusion {
            return Ok(TempFusionOutput {
                ref_yaws: relative.then(|| current.yaws.clone()),
                head: self.lqdet.forward(&initial)?,
                features: initial,
                centres: current.centres.clone(),
                taus: current.taus.clone(),
                observed: current.centres.clone(),
                num_current: current.centres.len(),
            });
        }
        // Current queries: zero motion, identity pose, their own age (or the frame's: 0).
        let own_time = flags.current_query_time && flags.time == super::memory::AgeMode::PointWise;
        let cur_ages: Vec<f64> =
            current.taus.iter().map(|&t| if own_time { now - t } else { 0.0 }).collect();
        let cur_motion: Vec<_> =
            cur_ages.iter().map(|&a| motion_vector([0.0; 2], a, &IDENTITY_POSE)).collect();
        let (cur_pos, cur_c) =
            self.mta_positions(&current.centres, &cur_motion, &cur_ages, &dev)?;
        let cur_target =
            self.with_heading(self.mln_target.forward(&initial, &cur_c)?, &current.yaws)?;

        // Memory frames: re-projected centres, their velocity, age and relative pose.
        let mut mem = Vec::with_capacity(memory.len());
        for m in memory.iter().filter(|m| !m.ages.is_empty()) {
            let xy: Vec<[f64; 2]> = m.centres.iter().map(|c| [c[0], c[1]]).collect();
            let motion: Vec<_> = m
                .velocities
                .iter()
                .zip(&m.ages)
                .map(|(v, &a)| motion_vector(*v, a, &m.relative_pose))
                .collect();
            let (pos, c) = self.mta_positions(&xy, &motion, &m.ages, &dev)?;
            let content =
                self.with_heading(self.mln_memory.forward(&m.embeddings, &c)?, &m.yaws)?;
            mem.push((xy, pos, content, m));
        }
        let mut centres = current.centres.clone();
        let mut taus = current.taus.clone();
        let mut observed = current.centres.clone();
        let mut ref_yaws = current.yaws.clone();
        let (q_feat, q_pos, q_init) = match mem.first() {
            Some((xy, pos, content, m)) => {
                centres.extend_from_slice(xy);
                ref_yaws.extend_from_slice(&m.yaws);
                // A memory row keeps its entry's tau (in either age mode).
                taus.extend_from_slice(&m.taus);
                observed.extend(m.observed.iter().map(|c| [c[0], c[1]]));
                (
                    Tensor::cat(&[&cur_target, content], 0)?,
                    Tensor::cat(&[&cur_pos, pos], 0)?,
                    Tensor::cat(&[&initial, &m.embeddings], 0)?,
                )
            }
            None => (cur_target.clone(), cur_pos, initial),
        };
        let older: Vec<_> = mem.iter().skip(1).collect();
        let (e_feat, e_pos) = if older.is_empty() {
            (None, None)
        } else {
            (
                Some(Tensor::cat(&older.iter().map(|o| &o.2).collect::<Vec<_>>(), 0)?),
                Some(Tensor::cat(&older.iter().map(|o| &o.1).collect::<Vec<_>>(), 0)?),
            )
        };
        let extra = match (&e_feat, &e_pos) {
            (Some(features), Some(pos)) => Some(Embedded { features, pos }),
            _ => None,
        };
        let glob = match global.filter(|g| flags.global_attention && !g.centres.is_empty()) {
            Some(g) => Some((
                self.global_proj.forward(&g.features)?,
                self.position_embedding(&g.centres, &dev)?,
            )),
            None => None,
        };
        let out = self.decoder.forward(
            Embedded { features: &q_feat, pos: &q_pos },
            extra,
            glob.as_ref().map(|(features, pos)| Embedded { features, pos }),
        )?;
        // Residual to the initial RoI / memory features.
        let mut features = (out + q_init)?;
        if flags.relative_motion && !mem.is_empty() {
            // What each current query reads of its motion from every memory entry.
            let (mut xy, mut ages, mut vel) = (Vec::new(), Vec::new(), Vec::new());
            for (_, _, _, m) in &mem {
                xy.extend(m.observed.iter().map(|c| [c[0], c[1]]));
                ages.extend_from_slice(&m.ages);
                vel.extend_from_slice(&m.velocities);
            }
            let content = Tensor::cat(&mem.iter().map(|o| &o.2).collect::<Vec<_>>(), 0)?;
            let zero_v = vec![[0.0; 2]; current.centres.len()];
            let read = self.motion.forward(
                &MotionSet {
                    features: &cur_target,
                    centres: &current.centres,
                    ages: &cur_ages,
                    velocities: &zero_v,
                },
                &MotionSet { features: &content, centres: &xy, ages: &ages, velocities: &vel },
            )?;
            let rows = features.dim(0)?;
            let pad_rows = |t: &Tensor| -> Result<Tensor> {
                let rest = rows - t.dim(0)?;
                let pad = Tensor::zeros((rest, t.dim(1)?), t.dtype(), &dev)?;
                Tensor::cat(&[t, &pad], 0)
            };
            features = (&features + pad_rows(&read)?)?;
        }
        let head = self.lqdet.forward(&features)?;
        let num_current = current.centres.len();
        let ref_yaws = relative.then_some(ref_yaws);
        Ok(TempFusionOutput { head, features, centres, taus, observed, ref_yaws, num_current })
    }
}

/// One output row's LQDet detection, model frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowDetection {
    pub centre: [f64; 3],
    pub velocity: [f64; 2],
    pub score: f64,
    pub bbox: sim::geometry::Box3,
}

/// Decoded LQDet boxes of every output row.
pub fn decode_rows(out: &TempFusionOutput) -> Result<Vec<RowDetection>> {
    decode_head(&out.head, &out.centres, out.ref_yaws.as_deref())
}

/// Decoded boxes of a QDet head's rows relative to their query `centres`, and to their
/// reference headings `ref_yaws` where the yaw codes are relative (`None`: absolute).
pub fn decode_head(
    head: &HeadOutput,
    centres: &[[f64; 2]],
    ref_yaws: Option<&[f64]>,
) -> Result<Vec<RowDetection>> {
    let scores: Vec<f32> = candle_nn::ops::sigmoid(&head.cls)?.to_vec1()?;
    let codes: Vec<f32> = head.reg.flatten_all()?.to_vec1()?;
    Ok((0..scores.len())
        .map(|i| {
            let (mut b, v) = decode(&codes[i * CODE_LEN..(i + 1) * CODE_LEN], centres[i]);
            if let Some(r) = ref_yaws {
                b.yaw = sim::geometry::wrap_angle(b.yaw + r[i]);
            }
            RowDetection { centre: [b.x, b.y, b.z], velocity: v, score: scores[i] as f64, bbox: b }
        })
        .collect())
}

/// `streamlts.standing_speed`: every row whose own predicted speed is below `below` (m/s) is
/// moved back onto its query position `centres[i]` (z, size, yaw and score kept); `below` 0
/// changes nothing.
pub fn keep_standing_references(rows: &mut [RowDetection], centres: &[[f64; 2]], below: f64) {
    for (r, c) in rows.iter_mut().zip(centres) {
        if r.velocity[0].hypot(r.velocity[1]) < below {
            r.bbox.x = c[0];
            r.bbox.y = c[1];
            r.centre[0] = c[0];
            r.centre[1] = c[1];
        }
    }
}

/// The top-`k_q` current-query rows by LQDet score as the memory frame to push (centres and
/// velocities in the world via `model_to_world`); `detach` cuts the embeddings from the graph.
pub fn memory_frame(
    out: &TempFusionOutput,
    k_q: usize,
    now: f64,
    model_to_world: &FrameMap,
    detach: bool,
) -> Result<MemoryFrame> {
    let rows = decode_rows(out)?;
    // Only the current queries: memory rows re-pushed would keep their old query times and
    // be read ever older (ages of seconds after a few hundred frames, never seen in training,
    // each extrapolated by velocity x age into ghost boxes), so the memory holds the last T
    // frames' own observations.
    let mut order: Vec<usize> = (0..out.num_current.min(rows.len())).collect();
    order.sort_by(|&a, &b| rows[b].score.total_cmp(&rows[a].score).then(a.cmp(&b)));
    order.truncate(k_q);
    let idx = Tensor::from_vec(
        order.iter().map(|&i| i as u32).collect::<Vec<_>>(),
        order.len(),
        out.features.device(),
    )?;
    let emb = out.features.index_select(&idx, 0)?;
    Ok(MemoryFrame {
        frame_time: now,
        model_to_world: *model_to_world,
        centres: order.iter().map(|&i| model_to_world.apply_point(rows[i].centre)).collect(),
        velocities: order
            .iter()
            .map(|&i| {
                let v =
                    model_to_world.apply_vector([rows[i].velocity[0], rows[i].velocity[1], 0.0]);
                [v[0], v[1]]
            })
            .collect(),
        taus: order.iter().map(|&i| out.taus[i]).collect(),
        yaws: order.iter().map(|&i| model_to_world.apply_yaw(rows[i].bbox.yaw)).collect(),
        observed: order
            .iter()
            .map(|&i| model_to_world.apply_point([out.observed[i][0], out.observed[i][1], 0.0]))
            .collect(),
        embeddings: if detach { emb.detach() } else { emb },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::geometry::Box3;

    fn row(x: f64, y: f64, v: [f64; 2]) -> RowDetection {
        let bbox = Box3 { x, y, z: -1.0, l: 4.5, w: 1.8, h: 1.5, yaw: 0.3 };
        RowDetection { centre: [x, y, -1.0], velocity: v, score: 0.8, bbox }
    }

    /// Below the speed a box sits exactly on its query; at or above it, and with the switch
    /// off, it keeps its regressed centre; nothing but x and y moves.
    #[test]
    fn standing_boxes_keep_their_query_position() {
        let centres = [[10.0, 2.0], [20.0, -3.0], [30.0, 5.0]];
        let original = vec![
            row(10.3, 2.1, [0.5, 0.5]),
            row(20.4, -3.2, [2.0, 0.0]),
            row(30.2, 5.1, [0.0, 0.0]),
        ];
        let mut rows = original.clone();
        keep_standing_references(&mut rows, &centres, 2.0);
        assert_eq!((rows[0].bbox.x, rows[0].bbox.y), (10.0, 2.0));
        assert_eq!(rows[0].centre, [10.0, 2.0, -1.0]);
        assert_eq!(rows[1], original[1], "2 m/s is not below 2 m/s");
        assert_eq!((rows[2].bbox.x, rows[2].bbox.y), (30.0, 5.0));
        for (r, o) in rows.iter().zip(&original) {
            assert_eq!(
                (r.bbox.z, r.bbox.l, r.bbox.w, r.bbox.h, r.bbox.yaw),
                (o.bbox.z, o.bbox.l, o.bbox.w, o.bbox.h, o.bbox.yaw)
            );
            assert_eq!((r.score, r.velocity), (o.score, o.velocity));
        }
        let mut off = original.clone();
        keep_standing_references(&mut off, &centres, 0.0);
        assert_eq!(off, original);
    }
}
