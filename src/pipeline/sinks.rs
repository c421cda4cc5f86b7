//! What observes the loop's frames: the dataset writer (`Disk`), the scorer (`Scorer`) and the
//! bird's-eye view of the busiest frame (`Busiest`).

use super::{Frame, LoopError};
use perception::eval::{FrameDetections, GtFrame};
use sim::dataset::{DiskWriter, Options};
use sim::frames::FrameRecord;
use sim::lidar::scan::Point;
use sim::scenario::Scenario;
use sim::trajectory::TrajectoryStore;
use std::path::Path;

/// The dataset writer: each frame's PCDs (when asked) and its line of frames.jsonl.
pub struct Disk {
    pub writer: DiskWriter,
}

impl Disk {
    pub fn open(sc: &Scenario, out: &Path, opts: &Options) -> Result<Disk, LoopError> {
        Ok(Disk { writer: DiskWriter::open(sc, out, opts)? })
    }

    pub fn frame(&mut self, f: &Frame<'_>) -> Result<(), LoopError> {
        Ok(self.writer.frame(f.rigs, f.store, f.plan, f.scans, f.record)?)
    }

    pub fn finish(self, store: &TrajectoryStore) -> Result<sim::dataset::Summary, LoopError> {
        Ok(self.writer.finish(store)?)
    }
}

/// Ground truth and detections of every frame, scored at the end.
#[derive(Default)]
pub struct Scorer {
    pub truth: Vec<GtFrame>,
    pub detections: Vec<FrameDetections>,
}

impl Scorer {
    pub fn frame(&mut self, record: &FrameRecord, dets: &FrameDetections) {
        self.truth.push(perception::eval::gt_frame(record));
        self.detections.push(dets.clone());
    }
}

/// The frame with the most objects (the first of equals: its clouds are copied only when the
/// count grows), its clouds and detections, for `bev.png`.
#[derive(Default)]
pub struct Busiest {
    kept: Option<(FrameRecord, Vec<Vec<Point>>, FrameDetections)>,
}

impl Busiest {
    pub fn frame(&mut self, f: &Frame<'_>, dets: &FrameDetections) {
        let n = f.record.objects.len();
        if self.kept.as_ref().is_none_or(|(r, _, _)| n > r.objects.len()) {
            self.kept = Some((f.record.clone(), f.scans.clouds.clone(), dets.clone()));
        }
    }

    /// The fused BEV PNG (paper Figure 1 style) with the detections in red.
    pub fn render(&self, store: &TrajectoryStore) -> Result<Option<Vec<u8>>, LoopError> {
        let Some((rec, clouds, dets)) = &self.kept else { return Ok(None) };
        let mut layers = Vec::new();
        for (a, pts) in rec.agents.iter().zip(clouds) {
            let layer = sim::render::Layer::new(&a.id, pts, |t| a.sensor_pose_at(store, t))
                .map_err(|e| LoopError::Plot(format!("frame {}: {e}", rec.frame)))?;
            layers.push(layer);
        }
        let world: Vec<_> =
            dets.boxes.iter().map(|b| b.from_frame(&rec.ego_pose_aligned)).collect();
        Ok(sim::render::frame_pngs(rec, &layers, Some(&world))
            .into_iter()
            .find(|(n, _)| n == "fused")
            .map(|(_, png)| png))
    }
}
