//! JSON lines, the one reader and writer of every `.jsonl` file both crates share
//! (`frames.jsonl`, `detections.jsonl`, `events.jsonl`): errors name the file, the line and the
//! field (`objects[2].velocity`), and a file is written atomically.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum JsonlError {
    #[error("cannot read {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}:{line}: {message}", path.display())]
    Line { path: PathBuf, line: usize, message: String },
}

/// The non-blank lines of a JSON-lines file with their 1-based line numbers.
pub fn lines(path: &Path) -> Result<Vec<(usize, String)>, JsonlError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| JsonlError::Io { path: path.to_path_buf(), source })?;
    Ok(numbered(&text).map(|(i, l)| (i, l.to_string())).collect())
}

fn numbered(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(i, l)| (i + 1, l))
}

/// Parse line `line_no` of `path` into `T`, naming the field that failed.
pub fn parse<T: DeserializeOwned>(
    path: &Path,
    line_no: usize,
    line: &str,
) -> Result<T, JsonlError> {
    let de = &mut serde_json::Deserializer::from_str(line);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        // Each line is parsed alone, so serde_json's "line 1" would mislead.
        let inner = e.inner().to_string().replace(" at line 1 column ", " at column ");
        let message = if field == "." { inner } else { format!("field `{field}`: {inner}") };
        JsonlError::Line { path: path.to_path_buf(), line: line_no, message }
    })
}

/// Every line of `path` as a `T`, with its line number.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<Vec<(usize, T)>, JsonlError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| JsonlError::Io { path: path.to_path_buf(), source })?;
    parse_text(path, &text)
}

/// Every line of `text` (the contents of `path`) as a `T`, with its line number.
pub fn parse_text<T: DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<Vec<(usize, T)>, JsonlError> {
    numbered(text).map(|(n, l)| Ok((n, parse(path, n, l)?))).collect()
}

/// One line per item.
pub fn to_string<T: Serialize>(items: impl IntoIterator<Item = T>) -> String {
    let mut s = String::new();
    for item in items {
        s += &serde_json::to_string(&item).expect("a JSON-lines item serialises");
        s.push('\n');
    }
    s
}

/// Write one line per item, atomically.
pub fn write<T: Serialize>(path: &Path, items: impl IntoIterator<Item = T>) -> std::io::Result<()> {
    crate::export::atomic_write(path, to_string(items).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Item {
        frame: u64,
        values: Vec<f64>,
    }

    #[test]
    fn round_trips_and_names_the_line_and_field_of_a_bad_value() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.jsonl");
        let items = [Item { frame: 1, values: vec![0.5] }, Item { frame: 2, values: vec![] }];
        write(&path, &items).unwrap();
        let back: Vec<(usize, Item)> = read(&path).unwrap();
        assert_eq!(back.iter().map(|b| b.0).collect::<Vec<_>>(), [1, 2]);
        assert_eq!(back[1].1, items[1]);
        std::fs::write(
            &path,
            "{\"frame\": 1, \"values\": []}\n\n{\"frame\": 2, \"values\": [\"a\"]}\n",
        )
        .unwrap();
        let err = read::<Item>(&path).unwrap_err().to_string();
        assert!(err.contains("x.jsonl:3:") && err.contains("values[0]"), "{err}");
    }
}
