//! Which revolutions make each frame.

use super::FrameError;
use crate::lidar::rig::SensorRig;
use crate::scenario::{Aligned, Scenario};
use crate::trajectory::TrajectoryStore;

/// One agent's revolution used in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contribution {
    /// Index into the rigs (= the scenario's agents).
    pub rig: usize,
    pub revolution: i64,
    /// 0 for the ego, the communication latency for cooperators.
    pub latency: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FramePlan {
    /// The ego's revolution index.
    pub frame: super::FrameId,
    pub t_aligned: f64,
    pub aligned: Aligned,
    /// The ego first, then cooperators in scenario order.
    pub contributions: Vec<Contribution>,
}

/// Index of the ego's rig in `rigs`.
pub fn ego_index(sc: &Scenario, rigs: &[SensorRig]) -> Result<usize, FrameError> {
    let ego = sc.ego_agent().ok_or(FrameError::NoAgents)?;
    rigs.iter().position(|r| r.agent == ego.id).ok_or_else(|| FrameError::EgoAbsent(ego.id.clone()))
}

/// The ego revolution of the first frame: the first that starts at or after the warmup (and
/// the first traffic step, `t_start`).
pub fn first_frame(sc: &Scenario, ego: &SensorRig, t_start: f64) -> i64 {
    ((sc.warmup.max(t_start) - ego.phase) * ego.spec.frequency).ceil() as i64
}

/// Frames from `warmup` to `duration`: every ego revolution that starts at or after the warmup,
/// ends by the duration and during which its carrier is present. A cooperator contributes its
/// latest revolution that ended at or before `t_aligned - latency`, if it was present for all
/// of it and its sensor was within communication range of the ego's at `t_aligned`.
pub fn plan_frames(
    sc: &Scenario,
    rigs: &[SensorRig],
    store: &TrajectoryStore,
) -> Result<Vec<FramePlan>, FrameError> {
    let e = ego_index(sc, rigs)?;
    let ego = &rigs[e];
    let end = sc.duration.min(store.t_end);
    let mut k = first_frame(sc, ego, store.t_start);
    let mut frames = Vec::new();
    while ego.revolution_end(k) <= end + 1e-9 {
        frames.extend(plan_frame(sc, rigs, e, store, k)?);
        k += 1;
    }
    Ok(frames)
}

/// Frame `k` (the ego's revolution `k`, `rigs[e]`), None when the ego's carrier is absent for
/// part of it. The store must hold every step up to one past the revolution's end: the online
/// loop plans a frame one traffic step after its end, and gets the frame the batch plan gets.
/// Cooperators are taken in scenario order whatever the order of `rigs`.
pub fn plan_frame(
    sc: &Scenario,
    rigs: &[SensorRig],
    e: usize,
    store: &TrajectoryStore,
    k: i64,
) -> Result<Option<FramePlan>, FrameError> {
    let ego = &rigs[e];
    if !ego.present_during(store, k) {
        return Ok(None);
    }
    let t_aligned = match sc.ground_truth.aligned {
        Aligned::ScanEnd => ego.revolution_end(k),
        Aligned::ScanMid => 0.5 * (ego.revolution_start(k) + ego.revolution_end(k)),
    };
    let ego_pos = ego.pose_at(store, t_aligned)?;
    let mut contributions = vec![Contribution { rig: e, revolution: k, latency: 0.0 }];
    let latency = sc.communication.latency;
    let mut order: Vec<usize> = (0..rigs.len()).filter(|i| *i != e).collect();
    order.sort_by_key(|&i| rigs[i].index);
    for i in order {
        let r = &rigs[i];
        let kc = r.latest_ended_by(t_aligned - latency);
        if r.revolution_start(kc) < store.t_start - 1e-9 || !r.present_during(store, kc) {
            continue;
        }
        let p = r.pose_at(store, r.revolution_end(kc))?;
        let d = ((p.x - ego_pos.x).powi(2) + (p.y - ego_pos.y).powi(2) + (p.z - ego_pos.z).powi(2))
            .sqrt();
        if d <= sc.communication.range {
            contributions.push(Contribution { rig: i, revolution: kc, latency });
        }
    }
    let frame = super::FrameId::try_from(k).expect("frames start at or after t = 0");
    Ok(Some(FramePlan { frame, t_aligned, aligned: sc.ground_truth.aligned, contributions }))
}
