//! `detections.jsonl` (conventions.md "Detection scoring" 5): one line per evaluated frame,
//! `{"frame": k, "boxes": [[x,y,z,l,w,h,yaw], ...], "scores": [...]}`, boxes in the ego sensor
//! frame at `t_aligned`, and optionally `"classes": ["car", ...]` (one per box, the dataset's class
//! names) from a model that predicts them. A frame evaluated with nothing detected is still
//! listed, with empty lists.

use super::error::InputError;
use serde::{Deserialize, Serialize};
use sim::geometry::Box3;
use sim::trajectory::ObjectClass;
use std::collections::BTreeSet;
use std::path::Path;

/// One frame's detections, `boxes[i]` scored `scores[i]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameDetections {
    pub frame: sim::frames::FrameId,
    pub boxes: Vec<Box3>,
    pub scores: Vec<f64>,
    /// One class per box, or empty for a class-agnostic detector (its boxes count in every
    /// class group scored).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub classes: Vec<ObjectClass>,
}

impl FrameDetections {
    /// Class-agnostic detections.
    pub fn new(frame: sim::frames::FrameId, boxes: Vec<Box3>, scores: Vec<f64>) -> FrameDetections {
        FrameDetections { frame, boxes, scores, classes: Vec::new() }
    }

    /// The class of box `i`, if the detector gave classes.
    pub fn class(&self, i: usize) -> Option<ObjectClass> {
        self.classes.get(i).copied()
    }
}

/// The file's text: one compact JSON object per line, in the given order.
pub fn detections_jsonl(frames: &[FrameDetections]) -> String {
    sim::jsonl::to_string(frames)
}

/// Write `detections.jsonl` atomically.
pub fn write_detections(path: &Path, frames: &[FrameDetections]) -> std::io::Result<()> {
    sim::jsonl::write(path, frames)
}

/// Read and validate a detections file: one score per box, finite numbers, sizes >= 0, scores
/// in [0, 1], each frame at most once.
pub fn read_detections(path: &Path) -> Result<Vec<FrameDetections>, InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| InputError::Io { path: path.to_path_buf(), source })?;
    parse_detections(&text, path)
}

/// `read_detections` of the file's text (`path` names it in errors).
pub fn parse_detections(text: &str, path: &Path) -> Result<Vec<FrameDetections>, InputError> {
    let mut seen = BTreeSet::new();
    let mut frames = Vec::new();
    for (line_no, f) in sim::jsonl::parse_text::<FrameDetections>(path, text)? {
        let bad =
            |message: String| InputError::Line { path: path.to_path_buf(), line: line_no, message };
        check(&f).map_err(bad)?;
        if !seen.insert(f.frame) {
            return Err(bad(format!("frame {} appears twice", f.frame)));
        }
        frames.push(f);
    }
    Ok(frames)
}

/// The fuzz harness of the reader (`fuzz/`, and briefly in the tests): any bytes give frames or
/// an error, never a panic, and what is read is written and read back the same.
pub fn fuzz(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = Path::new("detections.jsonl");
    if let Ok(frames) = parse_detections(text, path) {
        let back = parse_detections(&detections_jsonl(&frames), path)
            .unwrap_or_else(|e| panic!("written detections do not read back: {e}"));
        assert_eq!(back, frames, "detections round trip");
    }
}

/// What a detections line must satisfy: one score (in [0, 1]) per box, finite boxes with
/// non-negative sizes, one class per box or none.
pub fn check(f: &FrameDetections) -> Result<(), String> {
    if f.boxes.len() != f.scores.len() {
        return Err(format!(
            "{} boxes but {} scores: need one score per box",
            f.boxes.len(),
            f.scores.len()
        ));
    }
    for (i, b) in f.boxes.iter().enumerate() {
        let v: [f64; 7] = (*b).into();
        if v.iter().any(|x| !x.is_finite()) || v[3..6].iter().any(|&s| s < 0.0) {
            return Err(format!("boxes[{i}]: expected finite [x,y,z,l,w,h,yaw] with l, w, h >= 0"));
        }
    }
    if !f.classes.is_empty() && f.classes.len() != f.boxes.len() {
        return Err(format!(
            "{} boxes but {} classes: need one class per box, or no `classes`",
            f.boxes.len(),
            f.classes.len()
        ));
    }
    if let Some(i) = f.scores.iter().position(|s| !(0.0..=1.0).contains(s)) {
        return Err(format!("scores[{i}] = {}: expected a score in [0, 1]", f.scores[i]));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_then_read_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("detections.jsonl");
        let frames = vec![
            FrameDetections {
                frame: 0,
                boxes: vec![Box3 {
                    x: 1.5,
                    y: -2.0,
                    z: -1.0,
                    l: 4.4,
                    w: 1.9,
                    h: 1.6,
                    yaw: 0.123456789,
                }],
                scores: vec![0.875],
                classes: vec![],
            },
            FrameDetections::new(1, vec![], vec![]),
            FrameDetections {
                frame: 2,
                boxes: vec![Box3 { x: 3.0, y: 1.0, z: -1.0, l: 0.5, w: 0.5, h: 1.8, yaw: 0.0 }],
                scores: vec![0.5],
                classes: vec![ObjectClass::Pedestrian],
            },
        ];
        write_detections(&path, &frames).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with(
            r#"{"frame":0,"boxes":[[1.5,-2.0,-1.0,4.4,1.9,1.6,0.123456789]],"scores":[0.875]}"#
        ));
        assert!(text.contains(r#""classes":["pedestrian"]"#), "{text}");
        assert_eq!(read_detections(&path).unwrap(), frames);
    }

    #[test]
    fn rejects_inconsistent_lines_with_their_line_number() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.jsonl");
        let ok = r#"{"frame":0,"boxes":[[0,0,0,4,2,1.5,0]],"scores":[0.9]}"#;
        for (bad, needle) in [
            (r#"{"frame":1,"boxes":[[0,0,0,4,2,1.5,0]],"scores":[]}"#, "1 boxes but 0 scores"),
            (r#"{"frame":1,"boxes":[[0,0,0,4,2,1.5]],"scores":[0.9]}"#, "boxes[0]"),
            (r#"{"frame":1,"boxes":[[0,0,0,4,-2,1.5,0]],"scores":[0.9]}"#, "boxes[0]"),
            (r#"{"frame":1,"boxes":[[0,0,0,4,2,1.5,0]],"scores":[1.5]}"#, "scores[0]"),
            (
                r#"{"frame":1,"boxes":[[0,0,0,4,2,1.5,0]],"scores":[0.9],"classes":["car","bus"]}"#,
                "2 classes",
            ),
            (
                r#"{"frame":1,"boxes":[[0,0,0,4,2,1.5,0]],"scores":[0.9],"classes":["tank"]}"#,
                "unknown variant",
            ),
            (r#"{"frame":0,"boxes":[],"scores":[]}"#, "appears twice"),
            (r#"{"frame":1,"boxes":[],"scores":[]"#, "EOF"),
        ] {
            std::fs::write(&path, format!("{ok}\n{bad}\n")).unwrap();
            let err = read_detections(&path).unwrap_err().to_string();
            assert!(err.contains("d.jsonl:2:") && err.contains(needle), "{err}");
        }
    }
}
