//! A frame's record (one line of frames.jsonl): the agents' revolutions and every object's
//! aligned and observed boxes, as conventions.md defines them.

use super::plan::FramePlan;
use super::FrameError;
use crate::geometry::{Box3, Pose};
use crate::lidar::rig::{Mounting, SensorRig};
use crate::lidar::scan::{Observation, Point};
use crate::scenario::{AgentKind, Aligned};
use crate::trajectory::{ObjectClass, ObjectId, TrajectoryStore};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentRecord {
    pub id: String,
    pub kind: AgentKind,
    pub carrier: Option<ObjectId>,
    pub sensor: String,
    /// In the carrier's box frame with z from the ground (CAV), in the world (RSU).
    pub mount: Pose,
    pub revolution: i64,
    pub scan_start: f64,
    pub scan_end: f64,
    pub latency: f64,
    pub sensor_pose_start: Pose,
    pub sensor_pose_end: Pose,
    pub num_points: usize,
    /// Relative to the scenario folder.
    pub pcd: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservedRecord {
    pub agent: String,
    /// World box at the observation time.
    #[serde(rename = "box")]
    pub bbox: Box3,
    /// The same box in that agent's sensor frame at that time (DairV2X-style local label).
    pub box_sensor: Box3,
    /// Mean firing time of the points on the object; nearest-azimuth time when none.
    pub time: f64,
    /// World velocity [vx, vy] at `time`.
    pub velocity: [f64; 2],
    pub num_points: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    pub id: ObjectId,
    pub name: String,
    pub class: ObjectClass,
    pub is_ego: bool,
    pub box_aligned: Box3,
    pub box_aligned_ego: Box3,
    pub velocity: [f64; 2],
    pub velocity_ego: [f64; 2],
    /// One entry per contributing agent whose sensor could see it (within max range, present
    /// during the revolution), hits or not.
    pub observed: Vec<ObservedRecord>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    pub frame: super::FrameId,
    pub t_aligned: f64,
    pub aligned: Aligned,
    pub ego: String,
    /// The ego sensor's world pose at `t_aligned` (the frame of every `*_ego` field).
    pub ego_pose_aligned: Pose,
    pub agents: Vec<AgentRecord>,
    pub objects: Vec<ObjectRecord>,
}

/// What ground truth needs from a cast revolution.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanStats {
    pub num_points: usize,
    pub observations: BTreeMap<ObjectId, Observation>,
}

impl AgentRecord {
    /// The sensor's world pose at time `t` (a CAV's from its carrier's trajectory, e.g. the store
    /// read back from the dataset's trajectories.csv; an RSU's is its mount).
    pub fn sensor_pose_at(
        &self,
        store: &TrajectoryStore,
        t: f64,
    ) -> Result<Pose, crate::trajectory::TrajectoryError> {
        match self.carrier {
            Some(id) => Ok(store.state_at(id, t)?.bbox.carried_pose(&self.mount)),
            None => Ok(self.mount),
        }
    }
}

impl ScanStats {
    pub fn of(points: &[Point]) -> ScanStats {
        ScanStats {
            num_points: points.len(),
            observations: crate::lidar::scan::observations(points),
        }
    }
}

pub fn pcd_path(agent: &str, frame: super::FrameId) -> String {
    format!("{agent}/{frame:06}.pcd")
}

fn rotate_into(v: [f64; 2], frame: &Pose) -> [f64; 2] {
    let r = frame.isometry().rotation.inverse() * nalgebra::Vector3::new(v[0], v[1], 0.0);
    [r.x, r.y]
}

/// When a sensor's beam swept over the object's centre during revolution `k`: the column
/// nearest its bearing, refined since both move (a fixed point of bearing -> column time).
pub fn nearest_azimuth_time(
    rig: &SensorRig,
    store: &TrajectoryStore,
    id: ObjectId,
    k: i64,
) -> Option<f64> {
    let mut t = 0.5 * (rig.revolution_start(k) + rig.revolution_end(k));
    for _ in 0..4 {
        let b = store.state_at(id, t).ok()?.bbox;
        let p = rig.pose_at(store, t).ok()?.inverse_transform_point([b.x, b.y, b.z]);
        let j = rig.spec.nearest_column(p[1].atan2(p[0]));
        let next = rig.column_time(k, j);
        if next == t {
            break;
        }
        t = next;
    }
    store.state_at(id, t).ok().map(|_| t)
}

/// The record of frame `plan`; `stats[i]` belongs to `plan.contributions[i]`.
pub fn ground_truth(
    rigs: &[SensorRig],
    store: &TrajectoryStore,
    plan: &FramePlan,
    stats: &[ScanStats],
) -> Result<FrameRecord, FrameError> {
    let ego = &rigs[plan.contributions[0].rig];
    let ego_pose = ego.pose_at(store, plan.t_aligned)?;
    let mut agents = Vec::new();
    for (c, s) in plan.contributions.iter().zip(stats) {
        let r = &rigs[c.rig];
        let (t0, t1) = (r.revolution_start(c.revolution), r.revolution_end(c.revolution));
        agents.push(AgentRecord {
            id: r.agent.clone(),
            kind: r.kind,
            carrier: r.carrier(),
            sensor: r.spec.model.clone(),
            mount: match r.mounting {
                Mounting::Fixed(p) => p,
                Mounting::Carrier(_) => r.mount,
            },
            revolution: c.revolution,
            scan_start: t0,
            scan_end: t1,
            latency: c.latency,
            sensor_pose_start: r.pose_at(store, t0)?,
            // The revolution is half-open; its end pose is the carrier's at scan_end.
            sensor_pose_end: r.pose_at(store, t1)?,
            num_points: s.num_points,
            pcd: pcd_path(&r.agent, plan.frame),
        });
    }
    let mut objects = Vec::new();
    for (info, st) in store.objects_at(plan.t_aligned) {
        let mut observed = Vec::new();
        for (c, s) in plan.contributions.iter().zip(stats) {
            let r = &rigs[c.rig];
            if r.carrier() == Some(info.id) {
                continue;
            }
            let (time, num_points) = match s.observations.get(&info.id) {
                Some(o) => (o.mean_time, o.num_points),
                None => match nearest_azimuth_time(r, store, info.id, c.revolution) {
                    Some(t) => (t, 0),
                    None => continue,
                },
            };
            let (Ok(o), Ok(sensor)) = (store.state_at(info.id, time), r.pose_at(store, time))
            else {
                continue;
            };
            let b = o.bbox;
            let dist =
                ((b.x - sensor.x).powi(2) + (b.y - sensor.y).powi(2) + (b.z - sensor.z).powi(2))
                    .sqrt();
            if num_points == 0 && dist > r.spec.max_range {
                continue;
            }
            observed.push(ObservedRecord {
                agent: r.agent.clone(),
                bbox: b,
                box_sensor: b.in_frame(&sensor),
                time,
                velocity: o.velocity,
                num_points,
            });
        }
        objects.push(ObjectRecord {
            id: info.id,
            name: info.name.clone(),
            class: info.class,
            is_ego: ego.carrier() == Some(info.id),
            box_aligned: st.bbox,
            box_aligned_ego: st.bbox.in_frame(&ego_pose),
            velocity: st.velocity,
            velocity_ego: rotate_into(st.velocity, &ego_pose),
            observed,
        });
    }
    Ok(FrameRecord {
        frame: plan.frame,
        t_aligned: plan.t_aligned,
        aligned: plan.aligned,
        ego: ego.agent.clone(),
        ego_pose_aligned: ego_pose,
        agents,
        objects,
    })
}
