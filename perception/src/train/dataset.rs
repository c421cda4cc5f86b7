//! Frames of a generated dataset (`tacood generate`, conventions.md "Dataset layout") as
//! single-agent samples: the ego's points, its observed boxes (training targets of a local
//! head) and the aligned boxes (what detections are scored against).

use crate::eval::GtObject;
use crate::heads::targets::LabeledBox;
use sim::frames::FrameRecord;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path} line {line}: {message}")]
    Parse { path: PathBuf, line: usize, message: String },
    #[error("{path}: {message}")]
    Pcd { path: PathBuf, message: String },
    #[error("{path} frame {frame}: the ego `{ego}` is not among the frame's agents")]
    NoEgo { path: PathBuf, frame: i64, ego: String },
    #[error("{0}: no frames (expected a scenario folder holding a non-empty frames.jsonl)")]
    Empty(PathBuf),
}

/// One sample: points `[x, y, z, intensity]` in the ego sensor frame (each at its firing time),
/// the ego's observed boxes with at least one point, and every aligned box except the ego's own.
#[derive(Debug, Clone)]
pub struct FrameSample {
    pub points: Vec<[f32; 4]>,
    pub observed: Vec<LabeledBox>,
    pub aligned: Vec<GtObject>,
}

/// The frames of some scenario folders, in folder then frame order.
pub struct FrameDataset {
    frames: Vec<(PathBuf, FrameRecord)>,
}

impl FrameDataset {
    pub fn open(scenario_dirs: &[PathBuf]) -> Result<Self, DatasetError> {
        let mut frames = Vec::new();
        for dir in scenario_dirs {
            let path = dir.join("frames.jsonl");
            let text = std::fs::read_to_string(&path).map_err(|source| DatasetError::Io { path: path.clone(), source })?;
            let before = frames.len();
            for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
                let rec: FrameRecord = serde_json::from_str(line)
                    .map_err(|e| DatasetError::Parse { path: path.clone(), line: i + 1, message: e.to_string() })?;
                frames.push((dir.clone(), rec));
            }
            if frames.len() == before {
                return Err(DatasetError::Empty(dir.clone()));
            }
        }
        Ok(FrameDataset { frames })
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn load(&self, index: usize) -> Result<FrameSample, DatasetError> {
        let (dir, rec) = &self.frames[index];
        let ego = rec.agents.iter().find(|a| a.id == rec.ego).ok_or_else(|| DatasetError::NoEgo {
            path: dir.join("frames.jsonl"),
            frame: rec.frame,
            ego: rec.ego.clone(),
        })?;
        let pcd = dir.join(&ego.pcd);
        let bytes = std::fs::read(&pcd).map_err(|source| DatasetError::Io { path: pcd.clone(), source })?;
        let pts = sim::dataset::pcd::decode(&bytes).map_err(|e| DatasetError::Pcd { path: pcd, message: e.to_string() })?;
        let points = pts.iter().map(|p| [p.xyz[0], p.xyz[1], p.xyz[2], p.intensity]).collect();
        // World velocities into the sensor frame by the sensor's yaw at the end of its scan.
        let (s, c) = (-ego.sensor_pose_end.yaw).sin_cos();
        let observed = rec
            .objects
            .iter()
            .filter(|o| !o.is_ego)
            .flat_map(|o| o.observed.iter().filter(|ob| ob.agent == rec.ego && ob.num_points > 0))
            .map(|ob| {
                let [vx, vy] = ob.velocity;
                LabeledBox { bbox: ob.box_sensor, velocity: [c * vx - s * vy, s * vx + c * vy] }
            })
            .collect();
        let aligned = rec
            .objects
            .iter()
            .filter(|o| !o.is_ego)
            .map(|o| GtObject { bbox: o.box_aligned_ego, speed: o.velocity[0].hypot(o.velocity[1]) })
            .collect();
        Ok(FrameSample { points, observed, aligned })
    }

    /// The scenario folder and frame number of sample `index`.
    pub fn source(&self, index: usize) -> (&Path, i64) {
        let (dir, rec) = &self.frames[index];
        (dir, rec.frame)
    }
}
