//! What is wrong with an input file, said with the file, the line and the field.

use std::path::PathBuf;

/// A ground-truth or detections file that cannot be used. Always the user's input (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("cannot read {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}:{line}: {message}", path.display())]
    Line { path: PathBuf, line: usize, message: String },
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
}

impl From<sim::jsonl::JsonlError> for InputError {
    fn from(e: sim::jsonl::JsonlError) -> Self {
        match e {
            sim::jsonl::JsonlError::Io { path, source } => InputError::Io { path, source },
            sim::jsonl::JsonlError::Line { path, line, message } => {
                InputError::Line { path, line, message }
            }
        }
    }
}
