//! Frames: frame k is the ego's revolution k. `plan` decides which revolution of each agent
//! goes into a frame; `truth` writes its ground truth (aligned and observed boxes).

pub mod plan;
pub mod truth;

pub use plan::{first_frame, plan_frame, plan_frames, Contribution, FramePlan};
pub use truth::{ground_truth, AgentRecord, FrameRecord, ObjectRecord, ObservedRecord, ScanStats};

/// A frame's number: the ego's revolution index (frames start at the warm-up, so never
/// negative). frames.jsonl, detections.jsonl and every reader use this one type.
pub type FrameId = u64;

/// `frames.jsonl` itself, or the one inside a scenario folder.
pub fn frames_file(data: &std::path::Path) -> std::path::PathBuf {
    if data.is_dir() {
        data.join("frames.jsonl")
    } else {
        data.to_path_buf()
    }
}

/// The one reader of `frames.jsonl` (of a scenario folder or the file itself): every frame
/// record with its line number.
pub fn read_frames(
    data: &std::path::Path,
) -> Result<Vec<(usize, FrameRecord)>, crate::jsonl::JsonlError> {
    crate::jsonl::read(&frames_file(data))
}

#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("the scenario has no agents: frames are the ego's revolutions")]
    NoAgents,
    #[error("the ego agent `{0}` has no sensor rig (its vehicle never appears in the traffic)")]
    EgoAbsent(String),
    #[error(transparent)]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
}
