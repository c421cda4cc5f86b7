//! BEV renders of a dataset already on disk (paper Figure 1 style, `render::frame_pngs`): a
//! frame's points read back from its PCDs and moved into the world with each agent's sensor
//! pose at each point's own time (poses from the dataset's trajectories.csv), so no scenario,
//! network or simulation is needed.

use super::{pcd, DatasetError};
use crate::export::ExportError;
use crate::frames::FrameRecord;
use crate::geometry::Box3;
use crate::render::{frame_pngs, Layer};
use crate::trajectory::TrajectoryStore;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Export(#[from] ExportError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("{path}: agent `{agent}` at t = {t}: {message}")]
    Pose { path: PathBuf, agent: String, t: f64, message: String },
}

/// A generated dataset's frames and trajectories, read once.
pub struct SavedDataset {
    pub dir: PathBuf,
    pub frames: Vec<FrameRecord>,
    pub store: TrajectoryStore,
}

impl SavedDataset {
    /// `dir` holds frames.jsonl, trajectories.csv and the agents' PCDs.
    pub fn open(dir: &Path) -> Result<SavedDataset, RenderError> {
        let frames = crate::export::read_frames(dir)?;
        let store = crate::export::read_trajectories_csv(&dir.join("trajectories.csv"))?;
        Ok(SavedDataset { dir: dir.to_path_buf(), frames, store })
    }

    /// The PNGs of frame record `f` (one per agent and `fused`), with `detections` (world
    /// frame) drawn in red where given.
    pub fn render(
        &self,
        f: &FrameRecord,
        detections: Option<&[Box3]>,
    ) -> Result<Vec<(String, Vec<u8>)>, RenderError> {
        render_saved(&self.dir, &self.store, f, detections)
    }
}

/// The PNGs of frame record `f` of the dataset in `dir` (its agents' PCDs read back and moved
/// with their sensors' poses from `store`), with `detections` (world frame) in red where given.
pub fn render_saved(
    dir: &Path,
    store: &TrajectoryStore,
    f: &FrameRecord,
    detections: Option<&[Box3]>,
) -> Result<Vec<(String, Vec<u8>)>, RenderError> {
    let mut layers = Vec::new();
    for a in &f.agents {
        let path = dir.join(&a.pcd);
        let bytes = std::fs::read(&path)
            .map_err(|source| DatasetError::Io { path: path.clone(), source })?;
        let points = pcd::decode(&bytes)
            .map_err(|source| DatasetError::Pcd { path: path.clone(), source })?;
        let layer = Layer::new(&a.id, &points, |t| a.sensor_pose_at(store, t).map_err(|e| (t, e)))
            .map_err(|(t, e)| RenderError::Pose {
                path: dir.join("trajectories.csv"),
                agent: a.id.clone(),
                t,
                message: e.to_string(),
            })?;
        layers.push(layer);
    }
    Ok(frame_pngs(f, &layers, detections))
}
