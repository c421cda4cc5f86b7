//! Ground truth read from a generated dataset's `frames.jsonl` (conventions.md "Dataset layout").
//! Only the fields scoring needs are read; unknown fields are ignored, so the reader does not
//! follow every change of the simulator's frame record.

use super::error::{parse_line, read_lines, InputError};
use serde::Deserialize;
use sim::geometry::Box3;
use sim::trajectory::ObjectClass;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// One frame's scored objects (the ego's carrier excluded).
#[derive(Debug, Clone, PartialEq)]
pub struct GtFrame {
    pub frame: u64,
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

#[derive(Deserialize)]
struct FrameLine {
    frame: u64,
    objects: Vec<ObjectLine>,
}

#[derive(Deserialize)]
struct ObjectLine {
    box_aligned_ego: Box3,
    velocity: [f64; 2],
    class: ObjectClass,
    #[serde(default)]
    is_ego: bool,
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

/// All frames of `frames.jsonl` (or of the scenario folder holding it), in file order.
pub fn load_ground_truth(data: &Path) -> Result<Vec<GtFrame>, InputError> {
    let path = frames_file(data)?;
    let mut seen = BTreeSet::new();
    let mut frames = Vec::new();
    for (line_no, line) in read_lines(&path)? {
        let parsed: FrameLine = parse_line(&path, line_no, &line)?;
        let bad = |message: String| InputError::Line { path: path.clone(), line: line_no, message };
        if !seen.insert(parsed.frame) {
            return Err(bad(format!("frame {} appears twice", parsed.frame)));
        }
        let mut objects = Vec::new();
        for (i, o) in parsed.objects.into_iter().filter(|o| !o.is_ego).enumerate() {
            let b: [f64; 7] = o.box_aligned_ego.into();
            if b.iter().chain(&o.velocity).any(|v| !v.is_finite())
                || b[3..6].iter().any(|&s| s < 0.0)
            {
                return Err(bad(format!(
                    "object {i} (non-ego): box_aligned_ego and velocity must be finite, sizes >= 0"
                )));
            }
            objects.push(GtObject {
                bbox: o.box_aligned_ego,
                speed: o.velocity[0].hypot(o.velocity[1]),
                class: o.class,
            });
        }
        frames.push(GtFrame { frame: parsed.frame, objects });
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINE: &str = r#"{"frame": 3, "t_aligned": 0.4, "aligned": "scan_end", "ego": "cav0", "agents": [],
        "objects": [
          {"id": 1, "name": "ego", "class": "car", "is_ego": true, "box_aligned": [0,0,0,4,2,1.5,0],
           "box_aligned_ego": [0,0,-1,4,2,1.5,0], "velocity": [10, 0], "observed": []},
          {"id": 2, "name": "v2", "class": "car", "box_aligned": [9,0,0,4,2,1.5,0],
           "box_aligned_ego": [9,1,-1,4.5,1.8,1.5,0.1], "velocity": [3, 4], "observed": []}]}"#;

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
