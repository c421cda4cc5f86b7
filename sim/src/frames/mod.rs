//! Frames: frame k is the ego's revolution k. `plan` decides which revolution of each agent
//! goes into a frame; `truth` writes its ground truth (aligned and observed boxes).

pub mod plan;
pub mod truth;

pub use plan::{first_frame, plan_frame, plan_frames, Contribution, FramePlan};
pub use truth::{ground_truth, AgentRecord, FrameRecord, ObjectRecord, ObservedRecord, ScanStats};

#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("the scenario has no agents: frames are the ego's revolutions")]
    NoAgents,
    #[error("the ego agent `{0}` has no sensor rig (its vehicle never appears in the traffic)")]
    EgoAbsent(String),
    #[error(transparent)]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
}
