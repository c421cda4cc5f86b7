//! Sweeps (`tacood sweep SWEEP.yaml`): a base scenario, overrides for every run, and axes over
//! any dotted `--set` key, expanded into an explicit, index-addressable run list; each run is a
//! separate `tacood run` process (libsumo is one simulation per process), its folder complete
//! once `result.json` is written, last and atomically; then one table of every run's metrics.
//!
//! ```yaml
//! base: ../intersection.yaml          # relative to the sweep file
//! set: {duration: 20}                  # applied to every run
//! grid: {communication.latency: [0.0, 0.1], perception.model: [oracle-observed, oracle-extrapolated]}
//! zip: {agents.0.sensor: [vlp-16, hdl-64e], agents.1.sensor: [vlp-16, hdl-64e]}   # varied together
//! seeds: [1, 2]
//! ```

use serde::Deserialize;
use serde_norway::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("cannot read sweep {file}: {source}")]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{file}: {message}")]
    Invalid { file: PathBuf, message: String },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    base: PathBuf,
    #[serde(default)]
    set: serde_norway::Mapping,
    #[serde(default)]
    grid: serde_norway::Mapping,
    #[serde(default)]
    zip: serde_norway::Mapping,
    #[serde(default)]
    seeds: Vec<u64>,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub index: usize,
    /// (axis, value) in axis order: grid axes, then zip axes.
    pub values: Vec<(String, String)>,
    pub seed: Option<u64>,
}

impl Run {
    /// Its folder name: index and values, e.g. `003-perception.model=oracle-observed_seed=2`
    /// (no commas: SUMO splits its file lists at them).
    pub fn folder(&self) -> String {
        let mut parts: Vec<String> = self.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
        if let Some(s) = self.seed {
            parts.push(format!("seed={s}"));
        }
        let name: String = parts
            .join("_")
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || "-_.=+".contains(c) { c } else { '+' })
            .collect();
        format!("{:03}-{name}", self.index)
    }

    /// The `--set` overrides of this run (after the sweep's `set`).
    pub fn overrides(&self, common: &[String]) -> Vec<String> {
        let mut o = common.to_vec();
        o.extend(self.values.iter().map(|(k, v)| format!("{k}={v}")));
        if let Some(s) = self.seed {
            o.push(format!("seed={s}"));
        }
        o
    }
}

#[derive(Debug, Clone)]
pub struct Sweep {
    pub file: PathBuf,
    pub base: PathBuf,
    /// The sweep's `set`, as `key=value`.
    pub common: Vec<String>,
    pub axes: Vec<String>,
    pub runs: Vec<Run>,
}

fn scalar(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => serde_norway::to_string(other).unwrap_or_default().trim().to_string(),
    }
}

impl Sweep {
    /// Read, expand and validate: every run's scenario is loaded (base + set + its values) and
    /// the first that the scenario layer refuses is an error naming the sweep file, the run and
    /// its values, before anything runs.
    pub fn load(file: &Path) -> Result<Sweep, SweepError> {
        let invalid = |message: String| SweepError::Invalid { file: file.to_path_buf(), message };
        let text = std::fs::read_to_string(file)
            .map_err(|source| SweepError::Io { file: file.to_path_buf(), source })?;
        let f: SweepFile = serde_norway::from_str(&text).map_err(|e| match e.location() {
            Some(l) => invalid(format!("line {}, column {}: {e}", l.line(), l.column())),
            None => invalid(e.to_string()),
        })?;
        let dir = file.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let base = if f.base.is_absolute() { f.base.clone() } else { dir.join(&f.base) };
        let key = |k: &Value, section: &str| match k {
            Value::String(s) => Ok(s.clone()),
            other => Err(invalid(format!("{section}: axis {other:?} is not a dotted key"))),
        };
        let list = |v: &Value, section: &str, k: &str| match v {
            Value::Sequence(s) if !s.is_empty() => Ok(s.iter().map(scalar).collect::<Vec<_>>()),
            _ => Err(invalid(format!("{section}.{k}: expected a non-empty list of values"))),
        };
        let common: Vec<String> = f
            .set
            .iter()
            .map(|(k, v)| Ok(format!("{}={}", key(k, "set")?, scalar(v))))
            .collect::<Result<_, SweepError>>()?;
        // Grid: the cartesian product, the first axis slowest.
        let mut axes = Vec::new();
        let mut combos: Vec<Vec<(String, String)>> = vec![vec![]];
        for (k, v) in &f.grid {
            let k = key(k, "grid")?;
            let values = list(v, "grid", &k)?;
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    values.iter().map(move |v| {
                        let mut c = c.clone();
                        c.push((String::new(), v.clone()));
                        c
                    })
                })
                .collect();
            for c in &mut combos {
                if let Some(last) = c.last_mut().filter(|l| l.0.is_empty()) {
                    last.0 = k.clone();
                }
            }
            axes.push(k);
        }
        // Zip: rows varied together, crossed with the grid.
        let mut zip: Vec<(String, Vec<String>)> = Vec::new();
        for (k, v) in &f.zip {
            let k = key(k, "zip")?;
            zip.push((k.clone(), list(v, "zip", &k)?));
        }
        if let Some((k0, v0)) = zip.first() {
            if let Some((k, v)) = zip.iter().find(|(_, v)| v.len() != v0.len()) {
                return Err(invalid(format!(
                    "zip: `{k}` has {} values but `{k0}` has {}: zipped axes vary together",
                    v.len(),
                    v0.len()
                )));
            }
            let rows = v0.len();
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    let zip = &zip;
                    (0..rows).map(move |r| {
                        let mut c = c.clone();
                        c.extend(zip.iter().map(|(k, v)| (k.clone(), v[r].clone())));
                        c
                    })
                })
                .collect();
            axes.extend(zip.iter().map(|(k, _)| k.clone()));
        }
        let seeds: Vec<Option<u64>> = if f.seeds.is_empty() {
            vec![None]
        } else {
            f.seeds.iter().copied().map(Some).collect()
        };
        let mut runs = Vec::new();
        for c in &combos {
            for s in &seeds {
                runs.push(Run { index: runs.len(), values: c.clone(), seed: *s });
            }
        }
        let sweep = Sweep { file: file.to_path_buf(), base, common, axes, runs };
        for r in &sweep.runs {
            sim::scenario::Scenario::load(&sweep.base, &r.overrides(&sweep.common))
                .map_err(|e| invalid(format!("run {} ({}): {e}", r.index, r.folder())))?;
        }
        Ok(sweep)
    }
}

/// A finished run's `result.json`.
#[derive(Debug, Clone, serde::Serialize, Deserialize, PartialEq)]
pub struct RunResult {
    /// `ok`, `failed` or `timeout`.
    pub status: String,
    pub exit_code: Option<i32>,
    pub seconds: f64,
}

/// Every scalar of a metrics.json, nested objects flattened with dots (`safety.collisions`).
pub fn scalars(v: &serde_json::Value, prefix: &str, out: &mut BTreeMap<String, String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                scalars(v, &key, out);
            }
        }
        serde_json::Value::Array(_) => {}
        serde_json::Value::Null => {
            out.insert(prefix.to_string(), String::new());
        }
        serde_json::Value::String(s) => {
            out.insert(prefix.to_string(), s.clone());
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

/// The table of a sweep: one row per run (index, axes, seed, status, then every metric
/// column any run has), as CSV and Markdown.
pub fn tables(sweep: &Sweep, out: &Path) -> (String, String) {
    let mut rows = Vec::new();
    let mut columns = std::collections::BTreeSet::new();
    for r in &sweep.runs {
        let dir = out.join("runs").join(r.folder());
        let status = std::fs::read_to_string(dir.join("result.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<RunResult>(&t).ok())
            .map_or("not run".to_string(), |r| r.status);
        let mut metrics = BTreeMap::new();
        if let Some(m) = std::fs::read_to_string(dir.join("metrics.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        {
            scalars(&m, "", &mut metrics);
        }
        columns.extend(metrics.keys().cloned());
        rows.push((r, status, metrics));
    }
    let mut head: Vec<String> = vec!["index".into()];
    head.extend(sweep.axes.iter().cloned());
    head.extend(["seed".to_string(), "status".to_string()]);
    head.extend(columns.iter().cloned());
    let quote = |s: &str| {
        if s.contains([',', '"', '\n']) {
            format!("\"{}\"", s.replace('"', "\"\""))
        } else {
            s.to_string()
        }
    };
    let mut csv = head.iter().map(|h| quote(h)).collect::<Vec<_>>().join(",") + "\n";
    let mut md = format!("| {} |\n|{}\n", head.join(" | "), "---|".repeat(head.len()));
    for (r, status, metrics) in rows {
        let mut cells = vec![r.index.to_string()];
        cells.extend(sweep.axes.iter().map(|a| {
            r.values.iter().find(|(k, _)| k == a).map_or(String::new(), |(_, v)| v.clone())
        }));
        cells.push(r.seed.map_or(String::new(), |s| s.to_string()));
        cells.push(status);
        cells.extend(columns.iter().map(|c| metrics.get(c).cloned().unwrap_or_default()));
        csv += &(cells.iter().map(|c| quote(c)).collect::<Vec<_>>().join(",") + "\n");
        md += &format!("| {} |\n", cells.join(" | "));
    }
    (csv, md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_zip_and_seeds_expand_into_an_indexed_run_list() {
        let dir = tempfile::tempdir().unwrap();
        let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
        let file = dir.path().join("s.yaml");
        let base = repo.join("scenarios/t-junction.yaml");
        std::fs::write(
            &file,
            format!(
                "base: {}\nset: {{duration: 10}}\ngrid: {{communication.latency: [0.0, 0.1], perception.model: [oracle-aligned, oracle-observed]}}\nzip: {{agents.0.sensor: [vlp-16, hdl-64e], agents.1.sensor: [vlp-16, hdl-32e]}}\nseeds: [1, 2]\n",
                base.display()
            ),
        )
        .unwrap();
        let s = Sweep::load(&file).unwrap();
        assert_eq!(s.runs.len(), 2 * 2 * 2 * 2);
        assert_eq!(
            s.axes,
            ["communication.latency", "perception.model", "agents.0.sensor", "agents.1.sensor"]
        );
        assert_eq!(s.common, ["duration=10"]);
        let r = &s.runs[5];
        assert_eq!(r.index, 5);
        // The first grid axis varies slowest, seeds fastest, zipped axes together.
        assert_eq!(r.values[0].1, "0.0");
        assert_eq!(r.values[1].1, "oracle-observed");
        assert_eq!((r.values[2].1.as_str(), r.values[3].1.as_str()), ("vlp-16", "vlp-16"));
        assert_eq!(r.seed, Some(2));
        assert!(r
            .folder()
            .starts_with("005-communication.latency=0.0_perception.model=oracle-observed"));
        // A value the scenario refuses is an error naming the sweep file, the run and the axis.
        std::fs::write(
            &file,
            format!("base: {}\ngrid: {{communication.latency: [0.1, -1]}}\n", base.display()),
        )
        .unwrap();
        let e = Sweep::load(&file).unwrap_err().to_string();
        assert!(
            e.contains("s.yaml") && e.contains("run 1") && e.contains("communication.latency"),
            "{e}"
        );
        std::fs::write(&file, format!("base: {}\nzip: {{a: [1, 2], b: [1]}}\n", base.display()))
            .unwrap();
        assert!(Sweep::load(&file).unwrap_err().to_string().contains("vary together"));
    }
}
