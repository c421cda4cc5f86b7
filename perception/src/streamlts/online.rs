//! StreamLTS as `tacood run` drives it (`perception.model: streamlts`): weights (safetensors)
//! with their model config (`<same stem>.yaml`) loaded once as constants; every frame the ego's
//! and each cooperator's revolution (as the frame record names them, latency included) enter
//! the model in the ego sensor frame at `t_aligned`, each with the azimuth table of its own
//! points; the memory is carried from frame to frame in the loop's state.

use super::config::StreamLtsConfig;
use super::frame_map::FrameMap;
use super::memory::MemoryState;
use super::model::{AgentInput, FrameInputs, StreamLts, StreamLtsError};
use super::time_table::AzimuthTimeTable;
use crate::eval::FrameDetections;
use crate::frame_detector::{agent_points, DetectError, FrameDetector, LoopFrame};
use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use sim::frames::FrameRecord;
use std::path::{Path, PathBuf};

/// Azimuth bins of each agent's time table (1 degree).
const TIME_BINS: usize = 360;

/// A StreamLTS model with its weights.
pub struct StreamLtsDetector {
    pub model: StreamLts,
    pub weights: PathBuf,
}

/// The memory the loop carries: made at the first frame with the model's T.
#[derive(Default)]
pub struct StreamMemory(Option<MemoryState>);

impl StreamMemory {
    pub fn get(&self) -> Option<&MemoryState> {
        self.0.as_ref()
    }
}

impl StreamLtsDetector {
    /// `weights` (`X.safetensors`, every parameter of the model) and `X.yaml` beside them.
    pub fn load(weights: &Path) -> Result<StreamLtsDetector, StreamLtsError> {
        let config_file = weights.with_extension("yaml");
        let config = StreamLtsConfig::from_yaml_file(&config_file)?;
        let bad = |what: String| StreamLtsError::Weights { path: weights.into(), what };
        let params = candle_core::safetensors::load(weights, &Device::Cpu)
            .map_err(|e| bad(e.to_string()))?;
        let vb = VarBuilder::from_tensors(params, DType::F32, &Device::Cpu);
        let model = StreamLts::new(&config, vb)
            .map_err(|e| bad(format!("does not fit {}: {e}", config_file.display())))?;
        Ok(StreamLtsDetector { model, weights: weights.to_path_buf() })
    }
}

impl StreamLtsDetector {
    /// Detections of every frame of the generated scenario folder `dir`, in order, the memory
    /// carried: the frames as `tacood run` feeds them (each agent's revolution as the frame
    /// record names it), so they equal the loop's online detections.
    pub fn detect_dataset(&self, dir: &Path) -> Result<Vec<FrameDetections>, String> {
        let scn = super::sequence_data::cache_scenario(
            &self.model,
            dir,
            &indicatif::ProgressBar::hidden(),
        )
        .map_err(|e| e.to_string())?;
        super::sequence_data::detect_scenario(&self.model, &scn, Some(0)).map_err(|e| e.to_string())
    }
}

/// Writes a model's parameters as `weights` (safetensors) and its config `config_file` as the
/// `.yaml` beside them, each through a temporary file renamed into place, so that
/// `StreamLtsDetector::load(weights)` reads them back.
pub fn save(
    store: &crate::train::ParamStore,
    config_file: &Path,
    weights: &Path,
) -> Result<(), StreamLtsError> {
    let bad = |what: String| StreamLtsError::Weights { path: weights.into(), what };
    let tmp = weights.with_extension("safetensors.tmp");
    candle_core::safetensors::save(&store.tensors(), &tmp).map_err(|e| bad(e.to_string()))?;
    std::fs::rename(&tmp, weights).map_err(|e| bad(e.to_string()))?;
    let config =
        std::fs::read(config_file).map_err(|e| bad(format!("{}: {e}", config_file.display())))?;
    sim::export::atomic_write(&weights.with_extension("yaml"), &config)
        .map_err(|e| bad(e.to_string()))
}

/// The model's inputs of one loop frame: every agent's points in the ego sensor frame at
/// `t_aligned`, with its own azimuth table and the map into its sensor frame (at its
/// revolution's end). Agents without a point inside the voxel grid's `range` are left out.
pub type AgentData = (Vec<Vec<[f32; 4]>>, Vec<AzimuthTimeTable>, Vec<usize>);

pub fn frame_inputs(frame: &LoopFrame<'_>, range: &[f32; 6]) -> Result<AgentData, DetectError> {
    let rec = frame.record;
    let (mut points, mut tables, mut present) = (Vec::new(), Vec::new(), Vec::new());
    for (i, pts) in frame.clouds.iter().enumerate().take(rec.agents.len()) {
        let Some(table) = AzimuthTimeTable::from_points(
            pts.iter().map(|p| (p.xyz[0] as f64, p.xyz[1] as f64, p.t)),
            TIME_BINS,
        ) else {
            continue;
        };
        let p = agent_points(frame, i)?;
        let inside = |q: &[f32; 4]| (0..3).all(|k| q[k] >= range[k] && q[k] < range[k + 3]);
        if !p.iter().any(inside) {
            continue;
        }
        points.push(p);
        tables.push(table);
        present.push(i);
    }
    Ok((points, tables, present))
}

/// The model's inputs of a frame from `frame_inputs`' data: each present agent in the ego
/// sensor frame at `t_aligned` (the model frame), with the map into its own sensor frame at
/// its revolution's end (where its queries' azimuths are read).
pub fn model_inputs<'a>(rec: &'a FrameRecord, data: &'a AgentData) -> FrameInputs<'a> {
    let (points, tables, present) = data;
    let model_to_world = FrameMap::from_pose(&rec.ego_pose_aligned);
    let agents = present
        .iter()
        .zip(points)
        .zip(tables)
        .map(|((&i, p), t)| {
            let a = &rec.agents[i];
            AgentInput {
                agent: &a.id,
                points: p,
                times: t,
                model_to_sensor: FrameMap::from_pose(&a.sensor_pose_end)
                    .inverse()
                    .then_after(&model_to_world),
            }
        })
        .collect();
    FrameInputs { t_aligned: rec.t_aligned, model_to_world, agents }
}

impl FrameDetector for StreamLtsDetector {
    type State = StreamMemory;
    fn detect(
        &self,
        frame: &LoopFrame<'_>,
        state: &mut StreamMemory,
    ) -> Result<FrameDetections, DetectError> {
        let rec = frame.record;
        let memory = state.0.get_or_insert_with(|| self.model.new_memory());
        let data = frame_inputs(frame, &self.model.config.backbone.grid.range)?;
        let present = &data.2;
        let id = rec.frame;
        if present.first() != Some(&0) {
            // No ego points: nothing to detect with, and the ego's memory would go stale.
            memory.reset();
            return Ok(FrameDetections::new(id, Vec::new(), Vec::new()));
        }
        let inputs = model_inputs(rec, &data);
        let found = self
            .model
            .detect(&inputs, memory)
            .map_err(|e| DetectError::Frame { frame: id, message: e.to_string() })?;
        Ok(FrameDetections::new(
            id,
            found.iter().map(|d| d.0).collect(),
            found.iter().map(|d| d.1).collect(),
        ))
    }
}
