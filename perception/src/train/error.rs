//! Errors of training: tensors, files, checkpoints.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    #[error("i/o on {path}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("checkpoint {path}: {what}")]
    BadCheckpoint { path: PathBuf, what: String },
    #[error("plot {path}: {what}")]
    Plot { path: PathBuf, what: String },
    /// A `train:` setting that does not fit the model (the caller names the config file).
    #[error("{0}")]
    Config(String),
}

impl TrainError {
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> TrainError {
        let path = path.into();
        move |source| TrainError::Io { path, source }
    }
}

pub type Result<T> = std::result::Result<T, TrainError>;
