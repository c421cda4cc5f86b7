//! Checkpoints: parameters, optimizer moments and the training position, one folder per step.
//!
//! `<dir>/step-000100/{params.safetensors, optimizer.safetensors, state.json}`, written into a
//! temporary folder and renamed, so a checkpoint folder is either complete or absent.

use super::adamw::AdamW;
use super::error::{Result, TrainError};
use super::params::ParamStore;
use candle_core::Device;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where training stands. Data order and augmentation are functions of (seed, step), so these
/// two numbers are the whole RNG and data-order state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainState {
    pub step: u64,
    pub seed: u64,
}

const PARAMS: &str = "params.safetensors";
const OPTIMIZER: &str = "optimizer.safetensors";
const STATE: &str = "state.json";

fn step_dir(dir: &Path, step: u64) -> PathBuf {
    dir.join(format!("step-{step:06}"))
}

/// Write a checkpoint of `store` and `opt` at `state.step` under `dir`; returns its folder.
pub fn save(dir: &Path, store: &ParamStore, opt: &AdamW, state: &TrainState) -> Result<PathBuf> {
    let final_dir = step_dir(dir, state.step);
    let tmp = dir.join(format!(".step-{:06}.tmp", state.step));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(TrainError::io(&tmp))?;
    }
    std::fs::create_dir_all(&tmp).map_err(TrainError::io(&tmp))?;
    candle_core::safetensors::save(&store.tensors(), tmp.join(PARAMS))?;
    candle_core::safetensors::save(&opt.state(), tmp.join(OPTIMIZER))?;
    let json = serde_json::to_vec_pretty(state).expect("state serialises");
    std::fs::write(tmp.join(STATE), json).map_err(TrainError::io(tmp.join(STATE)))?;
    // The folder rename below is the atomic step; the files inside are written once, in the temp folder.
    if final_dir.exists() {
        std::fs::remove_dir_all(&final_dir).map_err(TrainError::io(&final_dir))?;
    }
    std::fs::rename(&tmp, &final_dir).map_err(TrainError::io(&final_dir))?;
    Ok(final_dir)
}

/// The checkpoint folder of the highest step under `dir`, if any.
pub fn latest(dir: &Path) -> Result<Option<PathBuf>> {
    if !dir.exists() {
        return Ok(None);
    }
    let mut best: Option<(u64, PathBuf)> = None;
    for e in std::fs::read_dir(dir).map_err(TrainError::io(dir))? {
        let e = e.map_err(TrainError::io(dir))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(step) = name.strip_prefix("step-").and_then(|s| s.parse::<u64>().ok()) {
            if best.as_ref().is_none_or(|(b, _)| step > *b) {
                best = Some((step, e.path()));
            }
        }
    }
    Ok(best.map(|(_, p)| p))
}

/// Load the checkpoint in `path` into `store` and `opt` (both already built for the model).
pub fn load(
    path: &Path,
    store: &ParamStore,
    opt: &mut AdamW,
    device: &Device,
) -> Result<TrainState> {
    let bad = |what: String| TrainError::BadCheckpoint { path: path.to_path_buf(), what };
    let text = std::fs::read(path.join(STATE)).map_err(TrainError::io(path.join(STATE)))?;
    let state: TrainState =
        serde_json::from_slice(&text).map_err(|e| bad(format!("{STATE}: {e}")))?;
    let params = candle_core::safetensors::load(path.join(PARAMS), device)?;
    store.load(&params).map_err(|e| bad(format!("{PARAMS}: {e}")))?;
    let moments = candle_core::safetensors::load(path.join(OPTIMIZER), device)?;
    opt.load_state(&moments, state.step).map_err(|e| bad(format!("{OPTIMIZER}: {e}")))?;
    Ok(state)
}
