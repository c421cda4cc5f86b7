//! Ground truth read from a generated dataset's `frames.jsonl` (conventions.md "Dataset layout").
//! Only the fields scoring needs are read; unknown fields are ignored, so the reader does not
//! follow every change of the simulator's frame record.

use super::error::InputError;
use serde::Deserialize;
use sim::geometry::Box3;
use sim::trajectory::ObjectClass;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// One frame's scored objects (the ego's carrier excluded).
#[derive(Debug, Clone, PartialEq)]
pub struct GtFrame {
    pub frame: sim::frames::FrameId,
    pub objects: Vec<GtObject>,
}

/// An object at the frame's aligned time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtObject {
    /// `box_aligned_ego`: the box at `t_aligned` in the ego sensor frame at `t_aligned`.
    pub bbox: Box3,
    /// Ground speed in m/s, from the world-frame `velocity`.
    pub speed: f64,
    pub class: ObjectClass,
}

/// Which box of each object is the truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Truth {
    /// Every object's box at `t_aligned` (the TA-COOD target; seen or not).
    #[default]
    Aligned,
    /// The ego's own observations: each object the ego's points hit, at its observation time,
    /// expressed in the ego frame at `t_aligned` (a local detector's target, without the time
    /// alignment and cooperation the task asks for).
    Observed,
}

impl std::str::FromStr for Truth {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "aligned" => Ok(Truth::Aligned),
            "observed" => Ok(Truth::Observed),
            _ => Err(format!("unknown truth {s:?}: expected aligned or observed")),
        }
    }
}

/// The aligned truth of one frame record held in memory (the online loop's scorer): the same
/// objects `load_ground_truth` reads from its line.
pub fn gt_frame(record: &sim::frames::FrameRecord) -> GtFrame {
    GtFrame {
        frame: record.frame,
        objects: record
            .objects
            .iter()
            .filter(|o| !o.is_ego)
            .map(|o| GtObject {
                bbox: o.box_aligned_ego,
                speed: o.velocity[0].hypot(o.velocity[1]),
                class: o.class,
            })
            .collect(),
    }
}

/// `frames.jsonl` itself, or the one inside a scenario folder.
pub fn frames_file(data: &Path) -> Result<PathBuf, InputError> {
    if data.is_file() {
        return Ok(data.to_path_buf());
    }
    let inside = data.join("frames.jsonl");
    if inside.is_file() {
        return Ok(inside);
    }
    let message = if data.is_dir() {
        "no frames.jsonl here: pass a scenario folder (<out>/<split>/<scenario_id>) or its frames.jsonl"
    } else {
        "no such file or folder"
    };
    Err(InputError::File { path: data.to_path_buf(), message: message.into() })
}

/// All frames of `frames.jsonl` (or of the scenario folder holding it), in file order: the
/// aligned boxes.
pub fn load_ground_truth(data: &Path) -> Result<Vec<GtFrame>, InputError> {
    load_truth(data, Truth::Aligned)
}

/// All frames of `frames.jsonl`, with `truth`'s boxes (read by the one frames.jsonl reader,
/// `sim::frames::read_frames`).
pub fn load_truth(data: &Path, truth: Truth) -> Result<Vec<GtFrame>, InputError> {
    let path = frames_file(data)?;
    let mut seen = BTreeSet::new();
    let mut frames = Vec::new();
    for (line_no, rec) in sim::frames::read_frames(&path)? {
        let bad = |message: String| InputError::Line { path: path.clone(), line: line_no, message };
        if !seen.insert(rec.frame) {
            return Err(bad(format!("frame {} appears twice", rec.frame)));
        }
        let mut objects = Vec::new();
        for (i, o) in rec.objects.iter().filter(|o| !o.is_ego).enumerate() {
            let b: [f64; 7] = o.box_aligned_ego.into();
            if b.iter().chain(&o.velocity).any(|v| !v.is_finite())
                || b[3..6].iter().any(|&s| s < 0.0)
            {
                return Err(bad(format!(
                    "object {i} (non-ego): box_aligned_ego and velocity must be finite, sizes >= 0"
                )));
            }
            match truth {
                Truth::Aligned => objects.push(GtObject {
                    bbox: o.box_aligned_ego,
                    speed: o.velocity[0].hypot(o.velocity[1]),
                    class: o.class,
                }),
                Truth::Observed => {
                    let seen = o.observed.iter().find(|ob| ob.agent == rec.ego);
                    if let Some(ob) = seen.filter(|ob| ob.num_points > 0) {
                        objects.push(GtObject {
                            bbox: ob.bbox.in_frame(&rec.ego_pose_aligned),
                            speed: ob.velocity[0].hypot(ob.velocity[1]),
                            class: o.class,
                        });
                    }
                }
            }
        }
        frames.push(GtFrame { frame: rec.frame, objects });
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINE: &str = r#"{"frame": 3, "t_aligned": 0.4, "aligned": "scan_end", "ego": "cav0", "agents": [],
        "ego_pose_aligned": [0, 0, 2, 0, 0, 0],
        "objects": [
          {"id": 1, "name": "ego", "class": "car", "is_ego": true, "box_aligned": [0,0,0,4,2,1.5,0],
           "box_aligned_ego": [0,0,-1,4,2,1.5,0], "velocity": [10, 0], "velocity_ego": [10, 0], "observed": []},
          {"id": 2, "name": "v2", "class": "car", "is_ego": false, "box_aligned": [9,0,0,4,2,1.5,0],
           "box_aligned_ego": [9,1,-1,4.5,1.8,1.5,0.1], "velocity": [3, 4], "velocity_ego": [3, 4], "observed": []}]}"#;

    #[test]
    fn reads_scored_objects_and_skips_the_ego_carrier() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("frames.jsonl"), format!("{}\n\n", LINE.replace('\n', "")))
            .unwrap();
        let frames = load_ground_truth(dir.path()).unwrap();
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].frame, 3);
        assert_eq!(frames[0].objects.len(), 1);
        assert_eq!(frames[0].objects[0].bbox.x, 9.0);
        assert!((frames[0].objects[0].speed - 5.0).abs() < 1e-12);
        assert_eq!(frames[0].objects[0].class, ObjectClass::Car);
    }

    #[test]
    fn observed_truth_is_the_egos_observations_in_the_aligned_ego_frame() {
        // The ego at (10, 0) facing +y saw car 2 (at world (10, 9), yaw pi/2) with 40 points,
        // car 3 only through another agent, car 4 with no point.
        let line = r#"{"frame": 5, "t_aligned": 0.5, "aligned": "scan_end", "agents": [], "ego": "cav0",
            "ego_pose_aligned": [10, 0, 2, 0, 0, 1.5707963267948966],
            "objects": [
              {"id": 2, "name": "a", "class": "car", "is_ego": false, "box_aligned": [10,9,0.75,4,2,1.5,0],
               "box_aligned_ego": [9.5,0,-1,4,2,1.5,0], "velocity": [0, 5], "velocity_ego": [5, 0],
               "observed": [{"agent": "cav0", "box": [10,9,0.75,4,2,1.5,1.5707963267948966],
                             "box_sensor": [0,0,0,4,2,1.5,0], "time": 0.45,
                             "velocity": [0, 5], "num_points": 40}]},
              {"id": 3, "name": "b", "class": "car", "is_ego": false, "box_aligned": [7,3,0.75,4,2,1.5,0],
               "box_aligned_ego": [3,3,-1,4,2,1.5,0], "velocity": [0, 0], "velocity_ego": [0, 0],
               "observed": [{"agent": "rsu", "box": [7,3,0.75,4,2,1.5,0], "box_sensor": [0,0,0,4,2,1.5,0],
                             "time": 0.45, "velocity": [0, 0], "num_points": 9}]},
              {"id": 4, "name": "c", "class": "bus", "is_ego": false, "box_aligned": [10,20,1.5,9,2.5,3,0],
               "box_aligned_ego": [20,0,-1,9,2.5,3,0], "velocity": [0, 0], "velocity_ego": [0, 0],
               "observed": [{"agent": "cav0", "box": [10,20,1.5,9,2.5,3,0], "box_sensor": [0,0,0,4,2,1.5,0],
                             "time": 0.45, "velocity": [0, 0], "num_points": 0}]}]}"#;
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("frames.jsonl"), line.replace('\n', "") + "\n").unwrap();
        let aligned = load_truth(dir.path(), Truth::Aligned).unwrap();
        assert_eq!(aligned[0].objects.len(), 3);
        let observed = load_truth(dir.path(), Truth::Observed).unwrap();
        assert_eq!(observed[0].objects.len(), 1);
        let b = observed[0].objects[0].bbox;
        // 9 m ahead of the ego, along its heading, at its observation time.
        assert!((b.x - 9.0).abs() < 1e-9 && b.y.abs() < 1e-9 && b.yaw.abs() < 1e-9, "{b:?}");
        assert!((b.z + 1.25).abs() < 1e-9 && (observed[0].objects[0].speed - 5.0).abs() < 1e-12);
    }

    #[test]
    fn bad_lines_name_file_line_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.jsonl");
        let broken = LINE.replace('\n', "").replace("[3, 4]", "[3]");
        std::fs::write(&path, format!("{}\n{broken}\n", LINE.replace('\n', ""))).unwrap();
        let err = load_ground_truth(&path).unwrap_err().to_string();
        assert!(err.contains("frames.jsonl:2:") && err.contains("objects[1].velocity"), "{err}");
        std::fs::write(&path, "{\"frame\": 1, \"objects\": [\n").unwrap();
        let err = load_ground_truth(&path).unwrap_err().to_string();
        assert!(err.contains("frames.jsonl:1:"), "{err}");
        let err = load_ground_truth(&dir.path().join("missing")).unwrap_err().to_string();
        assert!(err.contains("missing") && err.contains("no such"), "{err}");
    }
}
