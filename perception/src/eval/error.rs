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

/// Parse one JSON line into `T`, naming the field that failed (e.g. `objects[2].velocity`).
pub(crate) fn parse_line<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
    line_no: usize,
    line: &str,
) -> Result<T, InputError> {
    let de = &mut serde_json::Deserializer::from_str(line);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        // Each line is parsed alone, so serde_json's "line 1" would mislead.
        let inner = e.inner().to_string().replace(" at line 1 column ", " at column ");
        let message = if field == "." { inner } else { format!("field `{field}`: {inner}") };
        InputError::Line { path: path.to_path_buf(), line: line_no, message }
    })
}

/// The non-blank lines of a JSON-lines file with their 1-based line numbers.
pub(crate) fn read_lines(path: &std::path::Path) -> Result<Vec<(usize, String)>, InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| InputError::Io { path: path.to_path_buf(), source })?;
    Ok(text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| (i + 1, l.to_string()))
        .collect())
}
