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
//! seed: 7                              # the sweep's own seed, for `random`
//! random: {n: 4, axes: {communication.range: {uniform: [50, 150], decimals: 0}}}  # drawn rows
//! seeds: [1, 2]
//! ```
//!
//! `random`: the drawn axes (`random.rs`).

pub mod random;

use serde::Deserialize;
use serde_norway::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A sweep or suite file that cannot be used (the user's input: exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("cannot read {file}: {source}")]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{file}: {message}")]
    Invalid { file: PathBuf, message: String },
}

/// A YAML file parsed into `T` (unknown keys refused where `T` says so), and its folder.
pub fn read_yaml<T: serde::de::DeserializeOwned>(file: &Path) -> Result<(T, PathBuf), FileError> {
    let text = std::fs::read_to_string(file)
        .map_err(|source| FileError::Io { file: file.to_path_buf(), source })?;
    let invalid = |message: String| FileError::Invalid { file: file.to_path_buf(), message };
    let parsed = serde_norway::from_str(&text).map_err(|e| match e.location() {
        Some(l) => invalid(format!("line {}, column {}: {e}", l.line(), l.column())),
        None => invalid(e.to_string()),
    })?;
    let dir = file.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    Ok((parsed, dir.to_path_buf()))
}

/// A plot of a sweep: `metric` (a metrics.json scalar, nested keys dotted) against axis `x`,
/// one line per value of axis `group`, each point the mean over seeds with its spread.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    pub metric: String,
    pub x: String,
    #[serde(default)]
    pub group: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    #[serde(default)]
    plots: Vec<PlotSpec>,
    base: PathBuf,
    #[serde(default)]
    set: serde_norway::Mapping,
    #[serde(default)]
    grid: serde_norway::Mapping,
    #[serde(default)]
    zip: serde_norway::Mapping,
    /// Seeds the `random` draws.
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    random: Option<random::RandomSection>,
    #[serde(default)]
    seeds: Vec<u64>,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub index: usize,
    /// (axis, value) in axis order: grid axes, then zip axes, then random axes.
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
    pub plots: Vec<PlotSpec>,
}

/// A YAML value as `--set` takes it.
pub fn scalar(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => serde_norway::to_string(other).unwrap_or_default().trim().to_string(),
    }
}

impl Sweep {
    /// Read, expand and validate: every run's scenario is loaded (base + set + its values) and
    /// the first that the scenario layer refuses is an error naming the sweep file, the run and
    /// its values, before anything runs.
    pub fn load(file: &Path) -> Result<Sweep, FileError> {
        let invalid = |message: String| FileError::Invalid { file: file.to_path_buf(), message };
        let (f, dir): (SweepFile, PathBuf) = read_yaml(file)?;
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
            .collect::<Result<_, FileError>>()?;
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
        // Random: n drawn rows, crossed with the grid and zip like a zip.
        if let Some(r) = &f.random {
            let (drawn, rows) = random::expand(r, f.seed).map_err(|(axis, m)| {
                let at = line_of(file, "random:", axis.as_deref())
                    .map_or(String::new(), |l| format!("line {l}: "));
                invalid(format!("{at}{m}"))
            })?;
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    let drawn = &drawn;
                    rows.iter().map(move |row| {
                        let mut c = c.clone();
                        c.extend(drawn.iter().cloned().zip(row.iter().cloned()));
                        c
                    })
                })
                .collect();
            axes.extend(drawn);
        }
        let sections = |a: &str| {
            let mut s = Vec::new();
            for (name, m) in [("grid", &f.grid), ("zip", &f.zip)] {
                if m.contains_key(a) {
                    s.push(name);
                }
            }
            if f.random.as_ref().is_some_and(|r| r.axes.contains_key(a)) {
                s.push("random");
            }
            s
        };
        for (i, a) in axes.iter().enumerate() {
            if axes[..i].contains(a) {
                return Err(invalid(format!(
                    "axis `{a}` is in {}: each key is one axis",
                    sections(a).join(" and ")
                )));
            }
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
        for (i, p) in f.plots.iter().enumerate() {
            for a in std::iter::once(&p.x).chain(&p.group) {
                if !axes.contains(a) {
                    return Err(invalid(format!(
                        "plots[{i}]: `{a}` is not an axis of the sweep (axes: {})",
                        axes.join(", ")
                    )));
                }
            }
        }
        let sweep = Sweep { file: file.to_path_buf(), base, common, axes, runs, plots: f.plots };
        for r in &sweep.runs {
            sim::scenario::Scenario::load(&sweep.base, &r.overrides(&sweep.common))
                .map_err(|e| invalid(format!("run {} ({}): {e}", r.index, r.folder())))?;
        }
        Ok(sweep)
    }
}

/// The line (1-based) of `key` in the file's `section`, for an error's position.
fn line_of(file: &Path, section: &str, key: Option<&str>) -> Option<usize> {
    let text = std::fs::read_to_string(file).ok()?;
    let start = text.lines().position(|l| l.trim_start().starts_with(section))?;
    let Some(key) = key else { return Some(start + 1) };
    text.lines().enumerate().skip(start).find(|(_, l)| l.contains(key)).map(|(i, _)| i + 1)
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

/// Every run's metrics (flattened scalars), None for a run without metrics.json.
pub fn run_metrics(sweep: &Sweep, out: &Path) -> Vec<Option<BTreeMap<String, String>>> {
    sweep
        .runs
        .iter()
        .map(|r| {
            let text =
                std::fs::read_to_string(out.join("runs").join(r.folder()).join("metrics.json"))
                    .ok()?;
            let v: serde_json::Value = serde_json::from_str(&text).ok()?;
            let mut m = BTreeMap::new();
            scalars(&v, "", &mut m);
            Some(m)
        })
        .collect()
}

/// The metrics summarised over seeds: per combination of axis values, mean and sample standard
/// deviation of each of `metrics` (Markdown).
pub fn summary(sweep: &Sweep, out: &Path, metrics: &[&str]) -> String {
    let all = run_metrics(sweep, out);
    let mut groups: BTreeMap<Vec<String>, Vec<&BTreeMap<String, String>>> = BTreeMap::new();
    let mut order = Vec::new();
    for (r, m) in sweep.runs.iter().zip(&all) {
        let key: Vec<String> = r.values.iter().map(|(_, v)| v.clone()).collect();
        if !groups.contains_key(&key) {
            order.push(key.clone());
        }
        let g = groups.entry(key).or_default();
        if let Some(m) = m {
            g.push(m);
        }
    }
    let mut md = format!("| {} | runs | {} |\n", sweep.axes.join(" | "), metrics.join(" | "));
    md += &format!("|{}\n", "---|".repeat(sweep.axes.len() + 1 + metrics.len()));
    for key in order {
        let ms = &groups[&key];
        let cells: Vec<String> = metrics
            .iter()
            .map(|k| match mean_sd(ms.iter().filter_map(|m| m.get(*k)?.parse::<f64>().ok())) {
                Some((mean, Some(sd))) => format!("{mean:.3} ± {sd:.3}"),
                Some((mean, None)) => format!("{mean:.3}"),
                None => "-".into(),
            })
            .collect();
        md += &format!("| {} | {} | {} |\n", key.join(" | "), ms.len(), cells.join(" | "));
    }
    md
}

/// A plotted point: x, mean, standard deviation.
type MeanPoint = (f64, f64, f64);

/// Mean and (with two values or more) sample standard deviation.
fn mean_sd(v: impl Iterator<Item = f64>) -> Option<(f64, Option<f64>)> {
    let v: Vec<f64> = v.collect();
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = (v.len() > 1)
        .then(|| (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    Some((mean, sd))
}

/// The PNG of `plot`: the mean over seeds (and runs of other axes) of its metric against its
/// x axis, one line per group value, error bars of one standard deviation.
pub fn plot_png(sweep: &Sweep, out: &Path, plot: &PlotSpec) -> Result<Vec<u8>, String> {
    use plotters::prelude::*;
    let all = run_metrics(sweep, out);
    let value_of =
        |r: &Run, axis: &str| r.values.iter().find(|(k, _)| k == axis).map(|(_, v)| v.clone());
    let mut xs: Vec<String> = Vec::new();
    let mut lines: BTreeMap<String, BTreeMap<usize, Vec<f64>>> = BTreeMap::new();
    for (r, m) in sweep.runs.iter().zip(&all) {
        let Some(x) = value_of(r, &plot.x) else { continue };
        let xi = xs.iter().position(|v| *v == x).unwrap_or_else(|| {
            xs.push(x.clone());
            xs.len() - 1
        });
        let group = plot.group.as_ref().and_then(|g| value_of(r, g)).unwrap_or_default();
        if let Some(v) = m.as_ref().and_then(|m| m.get(&plot.metric)?.parse::<f64>().ok()) {
            lines.entry(group).or_default().entry(xi).or_default().push(v);
        }
    }
    let numeric: Option<Vec<f64>> = xs.iter().map(|x| x.parse().ok()).collect();
    let xpos = |i: usize| numeric.as_ref().map_or(i as f64, |n| n[i]);
    let (x0, x1) = (0..xs.len())
        .map(xpos)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let (x0, x1) =
        if x1 > x0 { (x0 - 0.05 * (x1 - x0), x1 + 0.05 * (x1 - x0)) } else { (x0 - 1.0, x0 + 1.0) };
    let stats: Vec<(String, Vec<MeanPoint>)> = lines
        .iter()
        .map(|(g, pts)| {
            let p = pts
                .iter()
                .filter_map(|(xi, v)| {
                    let (m, sd) = mean_sd(v.iter().copied())?;
                    Some((xpos(*xi), m, sd.unwrap_or(0.0)))
                })
                .collect();
            (g.clone(), p)
        })
        .collect();
    let ymax = stats
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.1 + q.2))
        .fold(0.0f64, f64::max)
        .max(1e-9)
        * 1.1;
    let ymin = stats.iter().flat_map(|(_, p)| p.iter().map(|q| q.1 - q.2)).fold(0.0f64, f64::min);
    const SIZE: (u32, u32) = (800, 560);
    let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let err = |e: &dyn std::fmt::Display| e.to_string();
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{} against {}", plot.metric, plot.x), ("sans-serif", 22))
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, ymin..ymax)
            .map_err(|e| err(&e))?;
        // A categorical axis is labelled with its values at 0, 1, 2, ...
        let label = |v: &f64| {
            let i = v.round();
            match &numeric {
                Some(_) => format!("{v}"),
                None if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < xs.len() => {
                    xs[i as usize].clone()
                }
                None => String::new(),
            }
        };
        let mut mesh = chart.configure_mesh();
        if numeric.is_none() {
            mesh.x_labels(xs.len().max(2) * 4 - 3);
        }
        mesh.x_label_formatter(&label)
            .x_desc(plot.x.as_str())
            .y_desc(plot.metric.as_str())
            .draw()
            .map_err(|e| err(&e))?;
        let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
        for ((g, pts), color) in stats.iter().zip(colors.iter().cycle()) {
            let color = *color;
            let label = if g.is_empty() { plot.metric.clone() } else { g.clone() };
            chart
                .draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), color.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|p| {
                    ErrorBar::new_vertical(p.0, p.1 - p.2, p.1, p.1 + p.2, color.filled(), 8)
                }))
                .map_err(|e| err(&e))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    perception::eval::plot::encode_png(rgb, SIZE).map_err(|e| e.to_string())
}

/// `exe run BASE --out DIR --set ...` as its own process (it dies with this one), its log in
/// `DIR/log.txt`, killed past `timeout` seconds; `DIR/result.json` written last, atomically.
pub fn run_process(
    exe: &Path,
    base: &Path,
    overrides: &[String],
    dir: &Path,
    timeout: f64,
) -> std::io::Result<RunResult> {
    std::fs::create_dir_all(dir)?;
    let _ = std::fs::remove_file(dir.join("result.json"));
    let log = std::fs::File::create(dir.join("log.txt"))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("run").arg(base).arg("--out").arg(dir).arg("--quiet");
    for o in overrides {
        cmd.arg("--set").arg(o);
    }
    let started = std::time::Instant::now();
    let mut child = sim::process::die_with_parent(&mut cmd)
        .stdin(std::process::Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()?;
    let (status, exit_code) = loop {
        if let Some(st) = child.try_wait()? {
            break (if st.success() { "ok" } else { "failed" }, st.code());
        }
        if started.elapsed().as_secs_f64() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            break ("timeout", None);
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    let result =
        RunResult { status: status.into(), exit_code, seconds: started.elapsed().as_secs_f64() };
    let json = serde_json::to_string_pretty(&result).expect("result serialises") + "\n";
    sim::export::atomic_write(&dir.join("result.json"), json.as_bytes())?;
    Ok(result)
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

    #[test]
    fn random_axes_draw_seeded_rows_validated_like_the_others() {
        let dir = tempfile::tempdir().unwrap();
        let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
        let base = repo.join("scenarios/t-junction.yaml");
        let file = dir.path().join("r.yaml");
        let write = |seed: u64, random: &str| {
            std::fs::write(
                &file,
                format!(
                    "base: {}\nseed: {seed}\ngrid: {{perception.model: [oracle-aligned, oracle-observed]}}\nrandom:\n  n: 5\n  axes:\n{random}seeds: [1, 2]\n",
                    base.display()
                ),
            )
            .unwrap();
        };
        let axes = "    communication.latency: {uniform: [0.05, 0.25], decimals: 2}\n    traffic.demand.period: {integers: [1, 3]}\n    agents.0.sensor: {choice: [vlp-16, hdl-32e, os-128]}\n";
        write(7, axes);
        let s = Sweep::load(&file).unwrap();
        assert_eq!(s.runs.len(), 2 * 5 * 2);
        assert_eq!(
            s.axes,
            [
                "perception.model",
                "communication.latency",
                "traffic.demand.period",
                "agents.0.sensor"
            ]
        );
        // Each grid point gets the same five rows; seeds vary fastest.
        let rows: Vec<Vec<String>> =
            s.runs.iter().map(|r| r.values[1..].iter().map(|v| v.1.clone()).collect()).collect();
        assert_eq!(rows[0], rows[1]);
        assert_eq!(rows[..10], rows[10..]);
        let mut seen = std::collections::BTreeSet::new();
        for row in rows.iter().step_by(2) {
            let latency: f64 = row[0].parse().unwrap();
            assert!((0.05..=0.25).contains(&latency) && row[0].len() == 4, "{row:?}");
            assert!(["1", "2", "3"].contains(&row[1].as_str()), "{row:?}");
            assert!(["vlp-16", "hdl-32e", "os-128"].contains(&row[2].as_str()), "{row:?}");
            seen.insert(row.clone());
        }
        assert!(seen.len() > 1, "five draws gave one row: {seen:?}");
        // Deterministic: the same file, the same runs; another sweep seed, other draws.
        assert_eq!(Sweep::load(&file).unwrap().runs, s.runs);
        write(8, axes);
        assert_ne!(Sweep::load(&file).unwrap().runs, s.runs);
        // Invalid draws name the file, the line and the axis; so does a value the scenario
        // refuses (a negative latency), as for grid and zip.
        write(7, "    communication.latency: {uniform: [0.3, 0.1]}\n");
        let e = Sweep::load(&file).unwrap_err().to_string();
        assert!(
            e.contains("r.yaml")
                && e.contains("line 7")
                && e.contains("random.axes.communication.latency")
                && e.contains("lo <= hi"),
            "{e}"
        );
        write(7, "    communication.latency: {uniform: [0.1, 0.3], step: 2}\n");
        let e = Sweep::load(&file).unwrap_err().to_string();
        assert!(e.contains("line 7") && e.contains("unknown field `step`"), "{e}");
        write(7, "    communication.latency: {uniform: [-0.5, -0.1]}\n");
        let e = Sweep::load(&file).unwrap_err().to_string();
        assert!(e.contains("run 0") && e.contains("communication.latency"), "{e}");
        write(7, "    perception.model: {choice: [oracle-aligned]}\n");
        let e = Sweep::load(&file).unwrap_err().to_string();
        assert!(
            e.contains("`perception.model`") && e.contains("grid") && e.contains("random"),
            "{e}"
        );
    }
}
