//! Which agents an export lists in each frame: all of them, in every frame.
//!
//! A native frame holds only the agents that contributed to it (present for their whole
//! revolution and within the scenario's communication range). OpenCOOD assumes every agent
//! folder holds every timestamp, and CoSense3D's sequence loader keeps the agents of a
//! sequence's first frame for the whole sequence, so both exports list every agent of the
//! scenario (every agent that contributed to at least one frame) in every frame. An agent that
//! did not contribute to a frame gets an empty point cloud and its sensor pose at `t_aligned`
//! (an RSU's is its mount; a CAV's from `trajectories.csv`, or, where its vehicle is not in the
//! network then, the pose of its nearest contributed frame), so each loader's own communication
//! range decides whether it is used.

use super::ExportError;
use crate::frames::{AgentRecord, FrameRecord};
use crate::scenario::AgentKind;
use crate::trajectory::TrajectoryStore;
use std::path::Path;

/// One agent in one frame of an export.
#[derive(Debug, Clone, PartialEq)]
pub struct ListedAgent {
    pub record: AgentRecord,
    /// False where the native frame does not hold this agent: its cloud is empty.
    pub contributes: bool,
}

/// Every agent id of the frames, the ego's first, then in order of first appearance.
pub fn agent_ids(frames: &[FrameRecord]) -> Vec<String> {
    let mut ids: Vec<String> = Vec::new();
    for f in frames {
        if !ids.contains(&f.ego) {
            ids.insert(0, f.ego.clone());
        }
        for a in &f.agents {
            if !ids.contains(&a.id) {
                ids.push(a.id.clone());
            }
        }
    }
    ids
}

/// For each frame, every agent of `agent_ids(frames)` in that order. `data` is the native
/// scenario folder (its `trajectories.csv` is read only when some CAV misses a frame).
pub fn every_agent_every_frame(
    frames: &[FrameRecord],
    data: &Path,
) -> Result<Vec<Vec<ListedAgent>>, ExportError> {
    let ids = agent_ids(frames);
    let missing_cav = frames.iter().any(|f| {
        ids.iter().any(|id| {
            !f.agents.iter().any(|a| &a.id == id)
                && nearest_record(frames, f.t_aligned, id).is_some_and(|a| a.kind == AgentKind::Cav)
        })
    });
    let store = if missing_cav {
        Some(super::read_trajectories_csv(&data.join("trajectories.csv"))?)
    } else {
        None
    };
    Ok(frames.iter().map(|f| listed(f, frames, &ids, store.as_ref())).collect())
}

fn listed(
    f: &FrameRecord,
    frames: &[FrameRecord],
    ids: &[String],
    store: Option<&TrajectoryStore>,
) -> Vec<ListedAgent> {
    ids.iter()
        .map(|id| match f.agents.iter().find(|a| &a.id == id) {
            Some(a) => ListedAgent { record: a.clone(), contributes: true },
            None => {
                let near = nearest_record(frames, f.t_aligned, id).expect("every id has a record");
                ListedAgent { record: absent(near, f, store), contributes: false }
            }
        })
        .collect()
}

/// The record of agent `id` in the frame nearest in time to `t`.
fn nearest_record<'a>(frames: &'a [FrameRecord], t: f64, id: &str) -> Option<&'a AgentRecord> {
    frames
        .iter()
        .filter_map(|f| f.agents.iter().find(|a| a.id == id).map(|a| (f.t_aligned, a)))
        .min_by(|(ta, _), (tb, _)| (ta - t).abs().total_cmp(&(tb - t).abs()))
        .map(|(_, a)| a)
}

/// A record for an agent that did not contribute to frame `f`: no points, its pose at
/// `t_aligned`, its scan times set to `t_aligned`.
fn absent(near: &AgentRecord, f: &FrameRecord, store: Option<&TrajectoryStore>) -> AgentRecord {
    let pose = match (near.kind, near.carrier, store) {
        (AgentKind::Cav, Some(c), Some(s)) => match s.state_at(c, f.t_aligned) {
            Ok(st) => st.bbox.carried_pose(&near.mount),
            Err(_) => near.sensor_pose_end,
        },
        _ => near.sensor_pose_end,
    };
    AgentRecord {
        revolution: -1,
        scan_start: f.t_aligned,
        scan_end: f.t_aligned,
        sensor_pose_start: pose,
        sensor_pose_end: pose,
        num_points: 0,
        pcd: String::new(),
        ..near.clone()
    }
}
