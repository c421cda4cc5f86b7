//! The StreamLTS inference bench (`tacood bench streamlts`, also part of `bench perception`):
//! frames of an ego and its cooperators on the bench's street scans (64-beam, 2048 columns),
//! each agent's points moved into the ego frame and timed by their azimuth, the memory carried
//! from frame to frame, so from the fourth frame on TempFusion reads a full queue.

use super::frame_map::FrameMap;
use super::model::{AgentInput, FrameInputs, StreamLts};
use super::time_table::AzimuthTimeTable;
use crate::sparse::bench::{street_scans, SENSORS};
use sim::geometry::Pose;
use std::f64::consts::{PI, TAU};
use std::time::Instant;

/// Seconds per timed frame.
#[derive(Debug, Clone, Default)]
pub struct FrameTimes {
    /// The whole frame: every agent's front end, TempFusion, SpatialFusion, NMS.
    pub total: Vec<f64>,
    /// The agents' front ends alone (voxelise, backbone, RoI head, top-K; side by side as in a
    /// frame), run again on the same inputs right after the frame.
    pub front_ends: Vec<f64>,
}

/// Times `frames` frames (after `warmup` untimed ones) of `agents` agents.
pub fn time_frames(
    model: &StreamLts,
    agents: usize,
    warmup: usize,
    frames: usize,
) -> candle_core::Result<FrameTimes> {
    let scans = street_scans(1);
    let agents = agents.clamp(1, scans.len());
    let ids: Vec<String> = (0..agents).map(|i| format!("agent{i}")).collect();
    let poses: Vec<Pose> = (0..agents)
        .map(|i| Pose {
            x: (SENSORS[i][0] - SENSORS[0][0]) as f64,
            y: (SENSORS[i][1] - SENSORS[0][1]) as f64,
            ..Default::default()
        })
        .collect();
    // Each agent's points in the ego frame (its sensor offset added).
    let moved: Vec<Vec<[f32; 4]>> = (0..agents)
        .map(|i| {
            let (dx, dy) = (poses[i].x as f32, poses[i].y as f32);
            scans[i].iter().map(|p| [p[0] + dx, p[1] + dy, p[2], p[3]]).collect()
        })
        .collect();
    let mut memory = model.new_memory();
    let mut times = FrameTimes::default();
    for k in 0..warmup + frames {
        let t = 5.0 + 0.1 * k as f64;
        let tables: Vec<AzimuthTimeTable> = scans[..agents]
            .iter()
            .map(|s| {
                let fire = |p: &[f32; 4]| {
                    let az = (p[1] as f64).atan2(p[0] as f64) + PI;
                    (p[0] as f64, p[1] as f64, t - 0.1 + az / TAU * 0.1)
                };
                AzimuthTimeTable::from_points(s.iter().map(fire), 360).expect("scans have points")
            })
            .collect();
        let inputs = FrameInputs {
            t_aligned: t,
            model_to_world: FrameMap::IDENTITY,
            agents: (0..agents)
                .map(|i| AgentInput {
                    agent: &ids[i],
                    points: &moved[i],
                    times: &tables[i],
                    model_to_sensor: FrameMap::from_pose(&poses[i]).inverse(),
                })
                .collect(),
        };
        let start = Instant::now();
        model.detect(&inputs, &mut memory)?;
        if k >= warmup {
            times.total.push(start.elapsed().as_secs_f64());
            let start = Instant::now();
            let fronts = model.front_ends(&inputs, false)?;
            times.front_ends.push(start.elapsed().as_secs_f64());
            drop(fronts);
        }
    }
    Ok(times)
}
