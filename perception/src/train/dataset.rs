//! Frames of a generated dataset (`tacood generate`, conventions.md "Dataset layout") as
//! single-agent samples: the ego's in its sensor frame at `t_aligned` (or, with `Agents::All`,
//! every agent's revolution in its own sensor frame at its scan end), the points moved there
//! with the sensor pose at each point's own firing time (ego-motion compensation, streamlts.md
//! step 1; object motion stays), the agent's observed vehicles (training targets of a local
//! head) and, for the ego, the aligned boxes (what detections are scored against). Sensor poses
//! come from the folder's trajectories.csv through THE interpolation rule.

use crate::eval::GtObject;
use crate::heads::targets::LabeledBox;
use sim::frames::FrameId;
use sim::frames::FrameRecord;
use sim::trajectory::{ClassGroup, TrajectoryError, TrajectoryStore};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("cannot read {path}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Frames(sim::export::ExportError),
    #[error("{path}: {message}")]
    Pcd { path: PathBuf, message: String },
    #[error("{path} frame {frame}: the ego `{ego}` is not among the frame's agents")]
    NoEgo { path: PathBuf, frame: FrameId, ego: String },
    #[error("{0}: no frames (expected a scenario folder holding a non-empty frames.jsonl)")]
    Empty(PathBuf),
    #[error("{path} frame {frame}: cannot pose the ego sensor at a point's time: {source}")]
    Pose { path: PathBuf, frame: FrameId, source: TrajectoryError },
}

/// One sample, all in the ego sensor frame at `t_aligned`: points `[x, y, z, intensity]`
/// (ego-motion compensated), the ego's observed boxes with at least one point (at their
/// observation times), and every aligned box except the ego's own.
#[derive(Debug, Clone)]
pub struct FrameSample {
    pub points: Vec<[f32; 4]>,
    pub observed: Vec<LabeledBox>,
    pub aligned: Vec<GtObject>,
}

/// What the loader does about the ego's motion during a sweep.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EgoMotion {
    /// Points and labels into the ego sensor frame at `t_aligned` (each point with the sensor
    /// pose at its own time).
    #[default]
    Compensate,
    /// Points as fired (sensor frame at each point's time), labels in the sensor frame at their
    /// observation times: the distorted input of a model that ignores point time.
    None,
}

/// The frames of some scenario folders, in folder then frame order.
pub struct FrameDataset {
    ego_motion: EgoMotion,
    /// (index into `dirs`, record).
    frames: Vec<(usize, FrameRecord)>,
    /// (index into `frames`, index into its `agents`): one sample each.
    samples: Vec<(usize, usize)>,
    dirs: Vec<(PathBuf, TrajectoryStore)>,
}

/// Whose point clouds are samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Agents {
    /// The ego's frames only (what is scored).
    #[default]
    Ego,
    /// Every agent's revolutions, each once (a cooperator's revolution can serve several
    /// frames), each in its own sensor frame at its scan end, with its own observed boxes: the
    /// local detector's training data (CAVs and RSUs alike).
    All,
}

impl FrameDataset {
    pub fn open(
        scenario_dirs: &[PathBuf],
        ego_motion: EgoMotion,
        agents: Agents,
    ) -> Result<Self, DatasetError> {
        let mut frames: Vec<(usize, FrameRecord)> = Vec::new();
        let mut dirs = Vec::new();
        for dir in scenario_dirs {
            let records = sim::export::read_frames(dir).map_err(DatasetError::Frames)?;
            if records.is_empty() {
                return Err(DatasetError::Empty(dir.clone()));
            }
            let store = sim::export::read_trajectories_csv(&dir.join("trajectories.csv"))
                .map_err(DatasetError::Frames)?;
            frames.extend(records.into_iter().map(|r| (dirs.len(), r)));
            dirs.push((dir.clone(), store));
        }
        let mut samples = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for (fi, (di, rec)) in frames.iter().enumerate() {
            for (ai, a) in rec.agents.iter().enumerate() {
                let take = match agents {
                    Agents::Ego => a.id == rec.ego,
                    Agents::All => seen.insert((*di, a.id.clone(), a.revolution)),
                };
                if take {
                    samples.push((fi, ai));
                }
            }
            if agents == Agents::Ego && !rec.agents.iter().any(|a| a.id == rec.ego) {
                return Err(DatasetError::NoEgo {
                    path: dirs[*di].0.join("frames.jsonl"),
                    frame: rec.frame,
                    ego: rec.ego.clone(),
                });
            }
        }
        Ok(FrameDataset { ego_motion, frames, samples, dirs })
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Where sample `index` comes from: its folder (an index into the folders the dataset was
    /// opened with) and its frame number there (`frames.jsonl`'s `frame`).
    pub fn origin(&self, index: usize) -> (usize, FrameId) {
        let (dir, rec) = &self.frames[self.samples[index].0];
        (*dir, rec.frame)
    }

    /// The agent whose revolution sample `index` is.
    pub fn agent(&self, index: usize) -> &sim::frames::AgentRecord {
        let (fi, ai) = self.samples[index];
        &self.frames[fi].1.agents[ai]
    }

    /// The scenario folders, in the order they were opened.
    pub fn folders(&self) -> impl Iterator<Item = &Path> {
        self.dirs.iter().map(|(d, _)| d.as_path())
    }

    /// Sample `index`: the agent's points and observed vehicles in its sensor frame at the end of
    /// its revolution (the ego's: at `t_aligned`), and, for the ego, the aligned boxes.
    pub fn load(&self, index: usize) -> Result<FrameSample, DatasetError> {
        let (fi, ai) = self.samples[index];
        let (di, rec) = &self.frames[fi];
        let (dir, store) = &self.dirs[*di];
        let agent = &rec.agents[ai];
        let is_ego = agent.id == rec.ego;
        let frame = if is_ego { rec.ego_pose_aligned } else { agent.sensor_pose_end };
        let pcd = dir.join(&agent.pcd);
        let bytes =
            std::fs::read(&pcd).map_err(|source| DatasetError::Io { path: pcd.clone(), source })?;
        let pts = sim::dataset::pcd::decode(&bytes)
            .map_err(|e| DatasetError::Pcd { path: pcd, message: e.to_string() })?;
        let compensate = self.ego_motion == EgoMotion::Compensate;
        let points = if compensate {
            // Each point: sensor frame at its time -> world -> the sample's frame.
            let xyz = sim::lidar::undistort::points_in_frame(
                &pts,
                |t| agent.sensor_pose_at(store, t),
                Some(&frame),
            )
            .map_err(|source| DatasetError::Pose {
                path: dir.join("trajectories.csv"),
                frame: rec.frame,
                source,
            })?;
            xyz.iter()
                .zip(&pts)
                .map(|(q, p)| [q[0] as f32, q[1] as f32, q[2] as f32, p.intensity])
                .collect()
        } else {
            pts.iter().map(|p| [p.xyz[0], p.xyz[1], p.xyz[2], p.intensity]).collect()
        };
        // Observed world boxes and velocities into the same frame: vehicles only (the paper's
        // targets), never the agent's own carrier.
        let (s, c) = (-frame.yaw).sin_cos();
        let observed = rec
            .objects
            .iter()
            .filter(|o| Some(o.id) != agent.carrier && ClassGroup::Vehicle.contains(o.class))
            .flat_map(|o| o.observed.iter().filter(|ob| ob.agent == agent.id && ob.num_points > 0))
            .map(|ob| {
                let [vx, vy] = ob.velocity;
                let bbox = if compensate { ob.bbox.in_frame(&frame) } else { ob.box_sensor };
                LabeledBox { bbox, velocity: [c * vx - s * vy, s * vx + c * vy] }
            })
            .collect();
        let aligned = rec
            .objects
            .iter()
            .filter(|o| is_ego && !o.is_ego)
            .map(|o| GtObject {
                bbox: o.box_aligned_ego,
                speed: o.velocity[0].hypot(o.velocity[1]),
                class: o.class,
            })
            .collect();
        Ok(FrameSample { points, observed, aligned })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::lidar::scan::Point;

    /// One frame: the ego (cav1 on object 2, yawed +90 degrees, driving +y at 5 m/s) saw car 4
    /// with 2 points; car 5 was seen by nobody; a PCD of three points fired at 0.95 s.
    fn write_scenario(dir: &Path) {
        use std::f64::consts::FRAC_PI_2;
        let line = serde_json::json!({
            "frame": 7, "t_aligned": 1.0, "aligned": "scan_end", "ego": "cav1",
            "ego_pose_aligned": [0.0, 0.0, 1.8, 0.0, 0.0, FRAC_PI_2],
            "agents": [{
                "id": "cav1", "kind": "cav", "carrier": 2, "sensor": "hdl-64e", "mount": [0.0, 0.0, 1.8, 0.0, 0.0, 0.0],
                "revolution": 7, "scan_start": 0.9, "scan_end": 1.0, "latency": 0.0,
                "sensor_pose_start": [0.0, 0.0, 1.8, 0.0, 0.0, FRAC_PI_2],
                "sensor_pose_end": [0.0, 0.0, 1.8, 0.0, 0.0, FRAC_PI_2],
                "num_points": 3, "pcd": "cav1/000007.pcd"
            }],
            "objects": [
                {"id": 2, "name": "cav1", "class": "car", "is_ego": true,
                 "box_aligned": [0.0, 0.0, 0.75, 4.6, 1.85, 1.5, 1.57], "box_aligned_ego": [0.0, 0.0, -1.05, 4.6, 1.85, 1.5, 0.0],
                 "velocity": [0.0, 5.0], "velocity_ego": [5.0, 0.0], "observed": []},
                {"id": 4, "name": "cav2", "class": "car", "is_ego": false,
                 "box_aligned": [0.0, 10.0, 0.75, 4.5, 1.8, 1.5, 1.57], "box_aligned_ego": [10.0, 0.0, -1.05, 4.5, 1.8, 1.5, 0.0],
                 "velocity": [0.0, 3.0], "velocity_ego": [3.0, 0.0],
                 "observed": [{"agent": "cav1", "box": [0.0, 9.9, 0.75, 4.5, 1.8, 1.5, 1.57],
                               "box_sensor": [9.9, 0.0, -1.05, 4.5, 1.8, 1.5, 0.0], "time": 0.95,
                               "velocity": [0.0, 3.0], "num_points": 2}]},
                {"id": 5, "name": "bg0", "class": "car", "is_ego": false,
                 "box_aligned": [50.0, 0.0, 0.75, 4.5, 1.8, 1.5, 0.0], "box_aligned_ego": [0.0, -50.0, -1.05, 4.5, 1.8, 1.5, -1.57],
                 "velocity": [4.0, 0.0], "velocity_ego": [0.0, -4.0],
                 "observed": [{"agent": "cav1", "box": [50.0, 0.0, 0.75, 4.5, 1.8, 1.5, 0.0],
                               "box_sensor": [0.0, -50.0, -1.05, 4.5, 1.8, 1.5, -1.57], "time": 0.95,
                               "velocity": [4.0, 0.0], "num_points": 0}]}
            ]
        });
        std::fs::write(dir.join("frames.jsonl"), format!("{line}\n")).unwrap();
        let mut csv = String::from("t,id,class,x,y,z,yaw,l,w,h,speed\n");
        for k in 0..=4 {
            let t = 0.9 + 0.05 * k as f64;
            csv += &format!("{t:.3},1,car,50.0,0.0,0.75,0.0,4.5,1.8,1.5,0.0\n");
            csv += &format!(
                "{t:.3},2,car,0.0,{:.4},0.75,1.570796,4.6,1.85,1.5,5.0\n",
                5.0 * (t - 1.0)
            );
        }
        std::fs::write(dir.join("trajectories.csv"), csv).unwrap();
        std::fs::create_dir_all(dir.join("cav1")).unwrap();
        let p = |x: f32, object| Point {
            xyz: [x, 0.0, -1.0],
            intensity: 0.5,
            t: 0.95,
            ring: 3,
            object,
        };
        let pcd = sim::dataset::pcd::encode(&[p(7.7, 4), p(7.8, 4), p(3.0, 0)]);
        std::fs::write(dir.join("cav1/000007.pcd"), pcd).unwrap();
    }

    #[test]
    fn reads_ego_points_observed_and_aligned_boxes() {
        let dir = tempfile::tempdir().unwrap();
        write_scenario(dir.path());
        let ds =
            FrameDataset::open(&[dir.path().to_path_buf()], EgoMotion::Compensate, Agents::Ego)
                .unwrap();
        assert_eq!((ds.len(), ds.origin(0).1), (1, 7));
        let f = ds.load(0).unwrap();
        assert_eq!(f.points.len(), 3);
        // Fired 50 ms before t_aligned, 0.25 m further back along +y: 0.25 m nearer now.
        let [x, y, z, i] = f.points[0];
        assert!(
            (x - 7.45).abs() < 1e-4 && y.abs() < 1e-4 && (z + 1.0).abs() < 1e-4 && i == 0.5,
            "{:?}",
            f.points[0]
        );
        // Without compensation the point stays as fired.
        let raw = FrameDataset::open(&[dir.path().to_path_buf()], EgoMotion::None, Agents::Ego)
            .unwrap()
            .load(0)
            .unwrap();
        assert_eq!(raw.points[0], [7.7, 0.0, -1.0, 0.5]);
        // Only car 4 has ego points; its world velocity (0, 3) is (3, 0) in the +90-degree sensor frame.
        assert_eq!(f.observed.len(), 1);
        assert_eq!(f.observed[0].bbox.x, 9.9);
        assert!(
            (f.observed[0].velocity[0] - 3.0).abs() < 1e-9
                && f.observed[0].velocity[1].abs() < 1e-9
        );
        // Scoring sees every non-ego object at the aligned time, seen or not.
        assert_eq!(f.aligned.len(), 2);
        assert_eq!((f.aligned[0].bbox.x, f.aligned[1].speed), (10.0, 4.0));
    }

    #[test]
    fn a_missing_trajectories_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        write_scenario(dir.path());
        std::fs::remove_file(dir.path().join("trajectories.csv")).unwrap();
        let e = FrameDataset::open(&[dir.path().to_path_buf()], EgoMotion::Compensate, Agents::Ego)
            .err()
            .unwrap();
        assert!(e.to_string().contains("trajectories.csv"), "{e}");
    }

    #[test]
    fn a_folder_without_frames_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let e = FrameDataset::open(&[dir.path().to_path_buf()], EgoMotion::Compensate, Agents::Ego)
            .err()
            .unwrap();
        assert!(e.to_string().contains("frames.jsonl"), "{e}");
    }
}
