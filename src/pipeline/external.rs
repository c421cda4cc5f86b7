//! `perception.model: external`: a user's detector (e.g. a PyTorch model) as a child process
//! speaking JSON lines. Per frame the loop writes each agent's points as a PCD (the dataset's
//! format) into a temporary folder and sends one line on the child's stdin:
//!
//! `{"frame", "t_aligned", "ego", "ego_pose_aligned", "agents": [{"id", "kind", "pcd",
//! "num_points", "scan_start", "scan_end", "latency", "sensor_pose_start",
//! "sensor_pose_end", "mount", "carrier"}]}`
//!
//! (poses `{x, y, z, roll, pitch, yaw}` in the world frame; PCD points in the agent's sensor
//! frame at each point's own time `t`). The child answers with one line of `detections.jsonl`:
//! `{"frame", "boxes": [[x, y, z, l, w, h, yaw], ...], "scores": [...], "classes"?: [...]}`,
//! boxes in the ego sensor frame at `t_aligned`. A child that exits, stays silent past
//! `perception.timeout` or answers something else is an error naming the frame.

use perception::eval::FrameDetections;
use perception::frame_detector::{DetectError, FrameDetector, LoopFrame};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::Mutex;
use std::time::Duration;

pub struct External {
    io: Mutex<Io>,
    command: String,
    timeout: Duration,
    dir: tempfile::TempDir,
}

struct Io {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<std::io::Result<String>>,
}

impl External {
    /// Start `command` (program and arguments; a program path with a `/` relative to `base`).
    pub fn start(command: &[String], base: &Path, timeout: f64) -> Result<External, DetectError> {
        let err = DetectError::Start;
        let (program, args) = command.split_first().ok_or_else(|| err("empty command".into()))?;
        let program = if program.contains('/') && Path::new(program).is_relative() {
            base.join(program)
        } else {
            PathBuf::from(program)
        };
        let shown = command.join(" ");
        let mut child = sim::process::die_with_parent(&mut std::process::Command::new(&program))
            .args(args)
            .current_dir(base)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| err(format!("starting the external detector `{shown}`: {e}")))?;
        let stdout = child.stdout.take().expect("piped");
        let (tx, lines) = std::sync::mpsc::channel();
        // A reader thread, so that a silent child is a timeout, not a hang.
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout).lines() {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let stdin = child.stdin.take();
        let dir = sim::cleanup::temp_folder("external")
            .map_err(|e| err(format!("a folder for the external detector's point clouds: {e}")))?;
        Ok(External {
            io: Mutex::new(Io { child, stdin, lines }),
            command: shown,
            timeout: Duration::from_secs_f64(timeout),
            dir,
        })
    }

    fn request(&self, frame: &LoopFrame<'_>) -> Result<String, DetectError> {
        let rec = frame.record;
        let err = |message: String| DetectError::Frame { frame: rec.frame, message };
        let mut agents = Vec::new();
        for (a, pts) in rec.agents.iter().zip(frame.clouds) {
            let path = self.dir.path().join(&a.pcd);
            sim::export::atomic_write(&path, &sim::dataset::pcd::encode(pts))
                .map_err(|e| err(format!("writing {}: {e}", path.display())))?;
            agents.push(serde_json::json!({
                "id": a.id, "kind": a.kind, "pcd": path, "num_points": pts.len(),
                "scan_start": a.scan_start, "scan_end": a.scan_end, "latency": a.latency,
                "sensor_pose_start": a.sensor_pose_start, "sensor_pose_end": a.sensor_pose_end,
                "mount": a.mount, "carrier": a.carrier,
            }));
        }
        Ok(serde_json::json!({
            "frame": rec.frame, "t_aligned": rec.t_aligned, "ego": rec.ego,
            "ego_pose_aligned": rec.ego_pose_aligned, "agents": agents,
        })
        .to_string())
    }
}

impl FrameDetector for External {
    type State = ();
    fn detect(&self, frame: &LoopFrame<'_>, _: &mut ()) -> Result<FrameDetections, DetectError> {
        let id = frame.record.frame;
        let err = |message: String| DetectError::Frame {
            frame: id,
            message: format!("external detector `{}`: {message}", self.command),
        };
        let line = self.request(frame)?;
        let mut io = self.io.lock().map_err(|_| err("a previous frame panicked".into()))?;
        let exited = |io: &mut Io| match io.child.try_wait() {
            Ok(Some(status)) => format!("exited ({status})"),
            _ => "closed its output".into(),
        };
        let stdin = io.stdin.as_mut().ok_or_else(|| err("its stdin is closed".into()))?;
        if writeln!(stdin, "{line}").and_then(|_| stdin.flush()).is_err() {
            let why = exited(&mut io);
            return Err(err(why));
        }
        let reply = match io.lines.recv_timeout(self.timeout) {
            Ok(Ok(l)) => l,
            Ok(Err(e)) => return Err(err(format!("reading its reply: {e}"))),
            Err(RecvTimeoutError::Timeout) => {
                let _ = io.child.kill();
                return Err(err(format!(
                    "no reply within {:.1} s (perception.timeout)",
                    self.timeout.as_secs_f64()
                )));
            }
            Err(RecvTimeoutError::Disconnected) => {
                // The reader ended: wait briefly for the exit status.
                let _ = io.child.wait();
                let why = exited(&mut io);
                return Err(err(why));
            }
        };
        let short: String = reply.chars().take(120).collect();
        let dets: FrameDetections = serde_json::from_str(&reply)
            .map_err(|e| err(format!("reply `{short}` is not a detections line: {e}")))?;
        perception::eval::detections::check(&dets)
            .map_err(|m| err(format!("reply `{short}`: {m}")))?;
        if dets.frame != id {
            return Err(err(format!("replied for frame {} instead", dets.frame)));
        }
        // This frame's point clouds are no longer needed.
        for a in &frame.record.agents {
            let _ = std::fs::remove_file(self.dir.path().join(&a.pcd));
        }
        Ok(dets)
    }
}

impl Drop for External {
    fn drop(&mut self) {
        if let Ok(io) = self.io.get_mut() {
            // End of input asks the child to finish; one that does not is killed.
            io.stdin.take();
            for _ in 0..20 {
                if matches!(io.child.try_wait(), Ok(Some(_))) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = io.child.kill();
            let _ = io.child.wait();
        }
    }
}
