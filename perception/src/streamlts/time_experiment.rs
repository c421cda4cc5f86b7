//! The experiment testing whether TempFusion uses time (issue 13): a tiny TempFusion + LQDet
//! trained on synthetic moving boxes (`synthetic_sequences`), scored by the centre error of
//! its newest-frame detections at `t_aligned`, and probed by shifting every point time.
//!
//! Its front end is deliberately trivial so that only time can explain the results: one query
//! per box, at the centroid of the box's points (the simulator's per-point object id groups
//! them), with features of the point cloud's shape only (count, spread, height: no time). The
//! query's tau comes from the azimuth table of the sweep, as in the full model.

use super::config::{Ablations, TempFusionConfig};
use super::frame_map::FrameMap;
use super::memory::MemoryQueue;
use super::synthetic_sequences::{sequence, SeqFrame, Sequence, SequenceConfig};
use super::temp_fusion::{decode_rows, memory_frame, CurrentQueries, TempFusion, TempFusionOutput};
use super::time_table::AzimuthTimeTable;
use crate::heads::center_head::{CenterHead, CenterHeadConfig, CenterLossConfig};
use crate::heads::targets::assign;
use crate::nn::{linear, Linear};
use crate::train::adamw::{clip_factor, AdamW, AdamWConfig};
use crate::train::{Losses, ParamStore};
use candle_core::{Device, Result, Tensor};
use candle_nn::{Module, VarBuilder};

/// Shape features per box query.
const FEATURES: usize = 5;

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeExperimentConfig {
    pub sequences: SequenceConfig,
    /// Sequences `0..train` train, the next `val` are held out.
    pub train: usize,
    pub val: usize,
    pub fusion: TempFusionConfig,
    pub flags: Ablations,
    pub steps: usize,
    pub lr: f64,
    pub seed: u64,
}

/// The tiny model: a linear front end on the shape features, then TempFusion with LQDet.
pub struct TimeModel {
    pub store: ParamStore,
    front: Linear,
    temp: TempFusion,
    flags: Ablations,
    k_q: usize,
    frames: usize,
}

/// Newest-frame predictions of one held-out sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Per box (in the sequence's order): predicted centre, true aligned centre, speed.
    pub centres: Vec<[f64; 2]>,
    pub truth: Vec<[f64; 2]>,
    pub speeds: Vec<f64>,
    /// Velocity of each box, m/s (for the time-shift probe).
    pub velocities: Vec<[f64; 2]>,
    /// Age `t_aligned - tau` of each box's current query, seconds.
    pub ages: Vec<f64>,
}

impl TimeModel {
    pub fn new(cfg: &TimeExperimentConfig) -> Result<Self> {
        let store = ParamStore::new(cfg.seed);
        let vb: VarBuilder = store.var_builder(&Device::Cpu);
        let c = cfg.fusion.d_model;
        Ok(TimeModel {
            front: linear(FEATURES, c, vb.pp("front"))?,
            temp: TempFusion::new(vb.pp("temp_fusion"), &cfg.fusion, c, c)?,
            flags: cfg.flags,
            k_q: cfg.fusion.k_q,
            frames: cfg.fusion.frames,
            store,
        })
    }

    /// One query per box of `frame`, its point times shifted by `shift` seconds.
    fn queries(&self, frame: &SeqFrame, shift: f64) -> Result<CurrentQueries> {
        let table = AzimuthTimeTable::from_points(
            frame.points.iter().map(|p| (p.xyz[0], p.xyz[1], p.t + shift)),
            360,
        )
        .ok_or_else(|| candle_core::Error::msg("a synthetic frame without points"))?;
        let (mut feats, mut centres, mut taus) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..frame.aligned.len() {
            let pts: Vec<[f64; 3]> =
                frame.points.iter().filter(|p| p.object == i).map(|p| p.xyz).collect();
            let n = pts.len().max(1) as f64;
            let mean = |k: usize| pts.iter().map(|p| p[k]).sum::<f64>() / n;
            let (mx, my, mz) = (mean(0), mean(1), mean(2));
            let cov = |a: usize, ma: f64, b: usize, mb: f64| {
                pts.iter().map(|p| (p[a] - ma) * (p[b] - mb)).sum::<f64>() / n
            };
            // The centre of the points' extent along their principal axes (a rectangle fit:
            // far less noisy than the centroid).
            let (sxx, syy, sxy) = (cov(0, mx, 0, mx), cov(1, my, 1, my), cov(0, mx, 1, my));
            let axis = 0.5 * (2.0 * sxy).atan2(sxx - syy);
            let (s, c) = axis.sin_cos();
            let extent = |u: [f64; 2]| {
                let proj = pts.iter().map(|p| u[0] * (p[0] - mx) + u[1] * (p[1] - my));
                let (lo, hi) = proj.fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v), h.max(v)));
                0.5 * (lo + hi)
            };
            let (a, b) = (extent([c, s]), extent([-s, c]));
            let (cx, cy) = (mx + a * c - b * s, my + a * s + b * c);
            feats.extend([
                (n / 40.0) as f32,
                (cov(0, mx, 0, mx) / 4.0) as f32,
                (cov(1, my, 1, my) / 4.0) as f32,
                (cov(0, mx, 1, my) / 4.0) as f32,
                mz as f32,
            ]);
            centres.push([cx, cy]);
            taus.push(table.time_at_sensor_xy(cx, cy));
        }
        let k = centres.len();
        Ok(CurrentQueries {
            features: self.front.forward(&Tensor::from_vec(feats, (k, FEATURES), &Device::Cpu)?)?,
            // No RoI head here: the experiment's codes are absolute (`YawReference` default).
            yaws: vec![0.0; k],
            centres,
            taus,
        })
    }

    /// Every frame of `seq` in order, memory reset at the window start and detached.
    fn window(&self, seq: &Sequence, shift: f64) -> Result<Vec<(TempFusionOutput, usize)>> {
        let mut memory = MemoryQueue::new(self.frames);
        let ego = FrameMap::IDENTITY;
        let mut outs = Vec::new();
        for f in &seq.frames {
            let q = self.queries(f, shift)?;
            let k = q.centres.len();
            let view = if self.flags.temp_fusion {
                memory.view(f.t_aligned, &ego, self.flags.time)
            } else {
                Vec::new()
            };
            let out = self.temp.forward(&q, None, &view, f.t_aligned, &self.flags)?;
            if self.flags.temp_fusion {
                memory.push(memory_frame(&out, self.k_q, f.t_aligned, &ego, true)?);
            }
            outs.push((out, k));
        }
        Ok(outs)
    }

    /// LQDet losses of every frame that has memory (all but the first), averaged.
    pub fn loss(&self, seq: &Sequence) -> Result<Losses> {
        let cfg = CenterLossConfig::default();
        let outs = self.window(seq, 0.0)?;
        let per_frame = outs
            .iter()
            .zip(&seq.frames)
            .skip(1)
            .map(|((o, _), f)| {
                let t = assign(&o.centres, &f.aligned, cfg.min_radius, cfg.targets);
                let mut l = CenterHead::loss(&o.head, &t, &cfg)?;
                // Only what the experiment scores: score, centre and velocity.
                l.retain(|n| matches!(n, "cls" | "center" | "velocity"));
                Ok(l)
            })
            .collect::<Result<Vec<_>>>()?;
        Losses::mean(&per_frame)
    }

    /// Newest-frame centres of each box's current query, point times shifted by `shift`.
    pub fn predict(&self, seq: &Sequence, shift: f64) -> Result<Prediction> {
        let outs = self.window(seq, shift)?;
        let (out, k) = outs.last().ok_or_else(|| candle_core::Error::msg("empty sequence"))?;
        let rows = decode_rows(out)?;
        let f = seq.frames.last().expect("a sequence has frames");
        Ok(Prediction {
            centres: rows[..*k].iter().map(|r| [r.centre[0], r.centre[1]]).collect(),
            truth: f.aligned.iter().map(|g| [g.bbox.x, g.bbox.y]).collect(),
            speeds: f.aligned.iter().map(|g| g.velocity[0].hypot(g.velocity[1])).collect(),
            velocities: f.aligned.iter().map(|g| g.velocity).collect(),
            ages: out.taus[..*k].iter().map(|t| f.t_aligned - t - shift).collect(),
        })
    }
}

/// Trains a model on `cfg` (AdamW, constant rate after a short warm-up, clip 35); returns it
/// with the losses of the steps.
pub fn train(cfg: &TimeExperimentConfig) -> Result<(TimeModel, Vec<f32>)> {
    let model = TimeModel::new(cfg)?;
    let vars = model.store.vars();
    let mut opt =
        AdamW::new(vars.clone(), AdamWConfig { weight_decay: 0.0, ..AdamWConfig::default() })?;
    let mut losses = Vec::with_capacity(cfg.steps);
    for step in 0..cfg.steps {
        let seq = sequence(&cfg.sequences, step % cfg.train);
        let total = model.loss(&seq)?.total()?;
        let grads = total.backward()?;
        let (_, scale) = clip_factor(&grads, &vars, 35.0)?;
        let lr = cfg.lr * ((step + 1) as f64 / 50.0).min(1.0);
        opt.step(&grads, lr, scale)?;
        losses.push(total.to_scalar::<f32>()?);
    }
    Ok((model, losses))
}

/// Held-out figures of a trained model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TimeReport {
    /// Median centre error at `t_aligned` over every held-out box, metres; moving and static.
    pub median_error_m: f64,
    pub median_error_moving_m: f64,
    pub median_error_static_m: f64,
    /// Predicted centres moved by adding `shift_s` to every point time, along each box's
    /// velocity (metres; `v * shift` expected), medians over moving boxes whose shifted age
    /// stays within the trained range, and over static boxes (any direction).
    pub shift_s: f64,
    pub shift_along_velocity_moving_m: f64,
    pub shift_expected_moving_m: f64,
    pub shift_moving_within_range: usize,
    pub shift_static_m: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn evaluate(model: &TimeModel, cfg: &TimeExperimentConfig, shift: f64) -> Result<TimeReport> {
    let (mut all, mut moving, mut stat) = (Vec::new(), Vec::new(), Vec::new());
    let (mut along, mut expected, mut still) = (Vec::new(), Vec::new(), Vec::new());
    for i in cfg.train..cfg.train + cfg.val {
        let seq = sequence(&cfg.sequences, i);
        let p = model.predict(&seq, 0.0)?;
        let s = model.predict(&seq, shift)?;
        for b in 0..p.centres.len() {
            let e = (p.centres[b][0] - p.truth[b][0]).hypot(p.centres[b][1] - p.truth[b][1]);
            all.push(e);
            let d = [s.centres[b][0] - p.centres[b][0], s.centres[b][1] - p.centres[b][1]];
            if p.speeds[b] > 0.0 {
                moving.push(e);
                // Adding `shift` to tau makes the box look `shift` younger: it should be
                // placed `v * shift` back along its velocity. Only ages that stay >= 0.
                if p.ages[b] >= shift {
                    let u = [p.velocities[b][0] / p.speeds[b], p.velocities[b][1] / p.speeds[b]];
                    along.push(-(d[0] * u[0] + d[1] * u[1]));
                    expected.push(p.speeds[b] * shift);
                }
            } else {
                stat.push(e);
                still.push(d[0].hypot(d[1]));
            }
        }
    }
    Ok(TimeReport {
        median_error_m: median(all),
        median_error_moving_m: median(moving),
        median_error_static_m: median(stat),
        shift_s: shift,
        shift_moving_within_range: along.len(),
        shift_along_velocity_moving_m: median(along),
        shift_expected_moving_m: median(expected),
        shift_static_m: median(still),
    })
}

/// The experiment's default sizes: a 32-wide TempFusion on sequences of 1-2 moving boxes
/// (10-20 m/s) and one static box, 400 training and 60 held-out sequences.
pub fn small_config(flags: Ablations, steps: usize) -> TimeExperimentConfig {
    TimeExperimentConfig {
        sequences: SequenceConfig::small(21),
        train: 400,
        val: 60,
        fusion: TempFusionConfig {
            d_model: 32,
            heads: 4,
            ffn: 64,
            k_roi: 4,
            k_g: 0,
            k_q: 8,
            frames: 3,
            motion_freqs: 3,
            position_period: 4.0,
            qdet: CenterHeadConfig { hidden: 32, layers: 1, prior: 0.01 },
        },
        flags,
        steps,
        lr: 3e-3,
        seed: 4,
    }
}

/// One trained variant of the experiment.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AblationRun {
    pub name: &'static str,
    pub seconds: f64,
    /// Mean loss of the first and the last 50 steps.
    pub first_loss: f32,
    pub last_loss: f32,
    pub report: TimeReport,
}

/// The paper's time ablations on the synthetic sequences, each trained `steps` steps: full,
/// frame-wise time, no TempFusion (those of them named in `only`, all when it is empty).
pub fn ablation_runs(steps: usize, only: &[&str]) -> Result<Vec<AblationRun>> {
    use super::memory::AgeMode;
    let variants = [
        ("full", Ablations::default()),
        ("frame_wise_time", Ablations { time: AgeMode::FrameWise, ..Ablations::default() }),
        ("no_temp_fusion", Ablations { temp_fusion: false, ..Ablations::default() }),
        ("no_relative_motion", Ablations { relative_motion: false, ..Ablations::default() }),
    ];
    variants
        .into_iter()
        .filter(|(name, _)| only.is_empty() || only.contains(name))
        .map(|(name, flags)| {
            let cfg = small_config(flags, steps);
            let t = std::time::Instant::now();
            let (model, losses) = train(&cfg)?;
            let seconds = t.elapsed().as_secs_f64();
            let mean = |l: &[f32]| l.iter().sum::<f32>() / l.len().max(1) as f32;
            let n = losses.len();
            Ok(AblationRun {
                name,
                seconds,
                first_loss: mean(&losses[..n.min(50)]),
                last_loss: mean(&losses[n.saturating_sub(50)..]),
                report: evaluate(&model, &cfg, 0.05)?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::memory::AgeMode;
    use super::*;

    /// Untrained models: adding 50 ms to every point time changes nothing for the frame-wise
    /// and no-TempFusion models (they must never read tau), and changes the full model's
    /// predictions (it must).
    #[test]
    fn only_the_point_wise_model_reads_point_times() {
        let seq = sequence(&small_config(Ablations::default(), 1).sequences, 7);
        let moved = |flags: Ablations| {
            let m = TimeModel::new(&small_config(flags, 1)).unwrap();
            let (a, b) = (m.predict(&seq, 0.0).unwrap(), m.predict(&seq, 0.05).unwrap());
            a.centres
                .iter()
                .zip(&b.centres)
                .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
                .fold(0.0, f64::max)
        };
        assert_eq!(moved(Ablations { time: AgeMode::FrameWise, ..Ablations::default() }), 0.0);
        assert_eq!(moved(Ablations { temp_fusion: false, ..Ablations::default() }), 0.0);
        assert!(moved(Ablations::default()) > 1e-4);
        // The reference code's constant time for current queries: only the memory's ages move.
        let own = moved(Ablations { current_query_time: false, ..Ablations::default() });
        assert!(own > 0.0);
    }

    /// A short training run (2500 steps, about a minute): the loss falls; moving boxes are
    /// placed well below the error of leaving them where they were scanned (0.78 m, what every
    /// variant without the relative-motion attention reaches) and a 50 ms point-time shift moves
    /// them back along their velocity by a quarter of `v * 50 ms` at least (time is read:
    /// without the relative-motion attention it moved them 0.0003 m); static boxes are found
    /// and move under the shift less than half as much as the moving ones. At 2500 steps static
    /// boxes are still placed 0.3 m off (0.14 m at 5000; results/streamlts_synthetic).
    #[test]
    fn briefly_trained_moving_boxes_follow_their_point_times() {
        let cfg = small_config(Ablations::default(), 2500);
        let (model, losses) = train(&cfg).unwrap();
        let mean = |l: &[f32]| l.iter().sum::<f32>() / l.len() as f32;
        assert!(mean(&losses[2450..]) < 0.3 * mean(&losses[..50]), "{losses:?}");
        let r = evaluate(&model, &cfg, 0.05).unwrap();
        assert!(r.median_error_moving_m < 0.55, "{r:?}");
        assert!(r.shift_along_velocity_moving_m > 0.25 * r.shift_expected_moving_m, "{r:?}");
        assert!(r.median_error_static_m < 0.5, "{r:?}");
        assert!(r.shift_static_m < 0.5 * r.shift_along_velocity_moving_m, "{r:?}");
    }

    /// The issue's goals on the synthetic sequences (about 5 minutes on 2 cores): median centre
    /// error at `t_aligned` < 0.25 m; the full model beats frame-wise time and no TempFusion on
    /// moving boxes; a 50 ms point-time shift moves moving boxes by about `v * 50 ms`.
    /// NOT MET YET (results/streamlts_synthetic/README.md): with the relative-motion attention
    /// the moving boxes' error falls from 0.78 to 0.31 m and a 50 ms shift moves them 0.33 m
    /// (of 0.76 expected); the goals need better matching of queries to their memory entries.
    #[test]
    #[ignore = "issue 13 goal, not met yet; minutes long (results/streamlts_synthetic)"]
    fn issue_goals_on_synthetic_moving_boxes() {
        let steps =
            std::env::var("STREAMLTS_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(5000);
        let only = std::env::var("STREAMLTS_ONLY").unwrap_or_default();
        let only: Vec<&str> = only.split(',').filter(|s| !s.is_empty()).collect();
        let runs = ablation_runs(steps, &only).unwrap();
        println!("{}", serde_json::to_string_pretty(&runs).unwrap());
        assert_eq!(runs.len(), 4, "the goals compare all four variants");
        let (full, fw, none) = (&runs[0].report, &runs[1].report, &runs[2].report);
        let no_rel = &runs[3].report;
        assert!(full.median_error_moving_m < no_rel.median_error_moving_m);
        assert!(full.median_error_m < 0.25, "{full:?}");
        assert!(
            full.median_error_moving_m + 0.1
                < fw.median_error_moving_m.min(none.median_error_moving_m)
        );
        let ratio = full.shift_along_velocity_moving_m / full.shift_expected_moving_m;
        assert!((0.6..1.4).contains(&ratio), "shift ratio {ratio}");
        assert!(full.shift_static_m < 0.05 && fw.shift_along_velocity_moving_m == 0.0);
    }
}

#[cfg(test)]
mod age_path {
    use super::*;
    use crate::heads::targets::LabeledBox;
    use rand::{Rng, SeedableRng};

    /// One frame of three boxes whose velocity the front end is told (features 3 and 4), each
    /// scanned `age` before `now`; `shift` is added to every tau.
    fn frame(
        model: &TimeModel,
        rng: &mut rand_chacha::ChaCha8Rng,
        shift: f64,
    ) -> (TempFusionOutput, Vec<LabeledBox>, Vec<f64>) {
        let now = 3.0;
        let (mut feats, mut centres, mut taus, mut boxes, mut ages) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for i in 0..3 {
            let yaw: f64 = rng.random_range(-3.1..3.1);
            let speed: f64 = rng.random_range(10.0..20.0);
            let v = [speed * yaw.cos(), speed * yaw.sin()];
            let age: f64 = rng.random_range(0.0..0.1);
            let c = [10.0 * i as f64 - 10.0, 5.0];
            feats.extend([1.0f32, 0.1, 0.05, (v[1] / 10.0) as f32, (v[0] / 10.0) as f32]);
            centres.push(c);
            taus.push(now - age + shift);
            ages.push(age);
            let bbox = sim::geometry::Box3 {
                x: c[0] + v[0] * age,
                y: c[1] + v[1] * age,
                z: -1.0,
                l: 4.5,
                w: 1.9,
                h: 1.5,
                yaw,
            };
            boxes.push(LabeledBox { bbox, velocity: v });
        }
        let x = Tensor::from_vec(feats, (3, FEATURES), &Device::Cpu).unwrap();
        let yaws = vec![0.0; centres.len()];
        let q = CurrentQueries { features: model.front.forward(&x).unwrap(), centres, taus, yaws };
        (model.temp.forward(&q, None, &[], now, &model.flags).unwrap(), boxes, ages)
    }

    /// The MTA age path on its own: told each box's velocity, TempFusion learns to place it at
    /// `t_aligned` from its tau alone (`v * age` ahead of where it was scanned): the median
    /// error falls well below that of the best age-blind guess (`v * 0.05 s` ahead), and
    /// adding 50 ms to tau moves the prediction back by about `v * 50 ms`. Fails when the ages
    /// do not reach the model (constant, absolute or frame-wise times).
    #[test]
    fn told_the_velocity_tempfusion_learns_to_extrapolate_by_the_age() {
        let model = TimeModel::new(&small_config(Ablations::default(), 1)).unwrap();
        let vars = model.store.vars();
        let cfg = AdamWConfig { weight_decay: 0.0, ..AdamWConfig::default() };
        let mut opt = AdamW::new(vars, cfg).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let loss_cfg = CenterLossConfig::default();
        for _ in 0..3000 {
            let (out, boxes, _) = frame(&model, &mut rng, 0.0);
            let t = assign(&out.centres, &boxes, loss_cfg.min_radius, loss_cfg.targets);
            let mut l = CenterHead::loss(&out.head, &t, &loss_cfg).unwrap();
            l.retain(|n| n == "center");
            opt.step(&l.total().unwrap().backward().unwrap(), 3e-3, 1.0).unwrap();
        }
        let (mut err, mut blind, mut moved, mut want) = (vec![], vec![], vec![], vec![]);
        for k in 0..100u64 {
            let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(1000 + k);
            let mut b = a.clone();
            let (out, boxes, ages) = frame(&model, &mut a, 0.0);
            let (shifted, _, _) = frame(&model, &mut b, 0.05);
            let (p, s) = (decode_rows(&out).unwrap(), decode_rows(&shifted).unwrap());
            for (i, g) in boxes.iter().enumerate() {
                let speed = g.velocity[0].hypot(g.velocity[1]);
                err.push((p[i].centre[0] - g.bbox.x).hypot(p[i].centre[1] - g.bbox.y));
                blind.push(speed * (ages[i] - 0.05).abs());
                if ages[i] >= 0.05 {
                    let u = [g.velocity[0] / speed, g.velocity[1] / speed];
                    let d = [s[i].centre[0] - p[i].centre[0], s[i].centre[1] - p[i].centre[1]];
                    moved.push(-(d[0] * u[0] + d[1] * u[1]));
                    want.push(speed * 0.05);
                }
            }
        }
        let (e, bl) = (median(err), median(blind));
        let ratio = median(moved) / median(want);
        assert!(e < 0.5 * bl, "median error {e:.3} m vs the age-blind {bl:.3} m");
        assert!((0.6..1.4).contains(&ratio), "a 50 ms shift moved boxes {ratio:.2} x v * 50 ms");
    }
}
