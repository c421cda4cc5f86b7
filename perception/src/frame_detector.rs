//! The interface the loop calls once per frame: `FrameDetector::detect(&frame, &mut state)`,
//! with `state` the model's memory carried from frame to frame (nothing for a single-frame
//! model, the memory queue for StreamLTS). The reference detectors and the trained
//! single-frame detector implement it; `tacood run` drives any of them online.

use crate::detector::inference::TrainedDetector;
use crate::detector::training::DetectorError;
use crate::eval::FrameDetections;
use sim::frames::{FrameId, FrameRecord};
use sim::lidar::scan::Point;
use sim::scenario::ModelKind;
use sim::trajectory::TrajectoryStore;

/// One frame as the loop hands it to a detector.
#[derive(Debug, Clone, Copy)]
pub struct LoopFrame<'a> {
    /// The frame's record: agents (ego first), their revolutions and sensor poses, and the
    /// ground truth (which only the reference detectors read).
    pub record: &'a FrameRecord,
    /// Each agent's points in `record.agents` order, in its sensor frame at each point's own
    /// firing time (as the PCDs hold them).
    pub clouds: &'a [Vec<Point>],
    /// The trajectories so far, for the agents' own sensor poses (ego-motion compensation, as
    /// a dataset's trajectories.csv serves them).
    pub store: &'a TrajectoryStore,
}

#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error(transparent)]
    Model(#[from] DetectorError),
    #[error("frame {frame}: the sensor pose of agent `{agent}`: {source}")]
    Pose { frame: FrameId, agent: String, source: sim::trajectory::TrajectoryError },
    #[error("frame {frame}: {message}")]
    Frame { frame: FrameId, message: String },
    #[error("{0}")]
    Start(String),
}

pub trait FrameDetector {
    /// What the model carries from one frame to the next.
    type State: Default;
    /// Boxes in the ego sensor frame at the frame's `t_aligned`.
    fn detect(
        &self,
        frame: &LoopFrame<'_>,
        state: &mut Self::State,
    ) -> Result<FrameDetections, DetectError>;
}

/// A reference detector (`oracle-aligned`, `-observed`, `-extrapolated`).
#[derive(Debug, Clone, Copy)]
pub struct Oracle(pub ModelKind);

impl FrameDetector for Oracle {
    type State = ();
    fn detect(&self, frame: &LoopFrame<'_>, _: &mut ()) -> Result<FrameDetections, DetectError> {
        if matches!(self.0, ModelKind::SingleFrame | ModelKind::StreamLts | ModelKind::External) {
            return Err(DetectError::Frame {
                frame: frame.record.frame,
                message: format!("{:?} is not a reference detector", self.0),
            });
        }
        Ok(crate::oracle::detect(self.0, frame.record))
    }
}

/// The ego's points ego-motion compensated into its sensor frame at `t_aligned`, as
/// `[x, y, z, intensity]` (what `train::dataset::FrameDataset::load` gives the ego's sample).
pub fn ego_points(frame: &LoopFrame<'_>) -> Result<Vec<[f32; 4]>, DetectError> {
    agent_points(frame, 0)
}

/// Agent `index`'s points (in `record.agents` order), each moved by its own sensor pose into
/// the ego sensor frame at `t_aligned`, as `[x, y, z, intensity]`.
pub fn agent_points(frame: &LoopFrame<'_>, index: usize) -> Result<Vec<[f32; 4]>, DetectError> {
    let rec = frame.record;
    let (agent, pts) = rec.agents.get(index).zip(frame.clouds.get(index)).ok_or_else(|| {
        DetectError::Frame { frame: rec.frame, message: format!("no points of agent {index}") }
    })?;
    let xyz = sim::lidar::undistort::points_in_frame(
        pts,
        |t| agent.sensor_pose_at(frame.store, t),
        Some(&rec.ego_pose_aligned),
    )
    .map_err(|source| DetectError::Pose {
        frame: rec.frame,
        agent: agent.id.clone(),
        source,
    })?;
    Ok(xyz
        .iter()
        .zip(pts)
        .map(|(q, p)| [q[0] as f32, q[1] as f32, q[2] as f32, p.intensity])
        .collect())
}

impl FrameDetector for TrainedDetector {
    type State = ();
    fn detect(&self, frame: &LoopFrame<'_>, _: &mut ()) -> Result<FrameDetections, DetectError> {
        let points = ego_points(frame)?;
        let found =
            self.detector.detect(&points, &self.config.inference).map_err(DetectorError::from)?;
        let id = frame.record.frame;
        Ok(FrameDetections::new(
            id,
            found.iter().map(|d| d.0).collect(),
            found.iter().map(|d| d.1).collect(),
        ))
    }
}
