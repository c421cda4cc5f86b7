//! Scenario files: typed structs parsed from YAML with serde (unknown keys rejected), `--set`
//! overrides applied on the YAML tree, validation, and path resolution relative to the file.

pub mod control;
pub mod files;

pub use control::{AccParams, ControlSection, EgoControl, Scripted};

use crate::geometry::Pose;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {file}: {source}")]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{file}:{line}:{column}: {message}")]
    Parse { file: PathBuf, line: usize, column: usize, message: String },
    #[error("{file}: {message}")]
    Syntax { file: PathBuf, message: String },
    #[error("{file}: --set {key}: {message}")]
    Override { file: PathBuf, key: String, message: String },
    #[error("{file}: field `{field}`: {message}")]
    Invalid { file: PathBuf, field: String, message: String },
}

fn default_step_length() -> f64 {
    0.05
}
fn default_warmup() -> f64 {
    5.0
}

/// A whole scenario, as in `scenarios/*.yaml`. Defaults are documented in the README.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub seed: u64,
    /// Simulated seconds, from t = 0.
    pub duration: f64,
    /// Seconds of traffic before the first frame.
    #[serde(default = "default_warmup")]
    pub warmup: f64,
    pub traffic: Traffic,
    #[serde(default)]
    pub agents: Vec<Agent>,
    /// The agent whose revolutions define frames (default: the first agent).
    #[serde(default)]
    pub ego: Option<String>,
    #[serde(default)]
    pub lidar: LidarSection,
    #[serde(default)]
    pub world: WorldSection,
    #[serde(default)]
    pub ground_truth: GroundTruthSection,
    #[serde(default)]
    pub communication: Communication,
    #[serde(default)]
    pub perception: PerceptionSection,
    #[serde(default)]
    pub output: Output,
    /// Who drives the ego and scripted events (left out of the resolved YAML when default, so
    /// datasets of scenarios without it keep their bytes).
    #[serde(default, skip_serializing_if = "ControlSection::is_default")]
    pub control: ControlSection,
    /// Directory of the scenario file; relative paths resolve against it.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The file it was read from (for error messages).
    #[serde(skip)]
    pub source: PathBuf,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Engine {
    Sumo,
    /// highway-env (Farama): `env` names the environment, `config` is its configuration dict.
    HighwayEnv,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Traffic {
    pub engine: Engine,
    /// SUMO network (.net.xml); SUMO only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub net: Option<PathBuf>,
    /// highway-env environment id (`highway-v0`, `merge-v0`, ...); highway-env only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<String>,
    /// highway-env configuration dict, merged into the environment's defaults (its keys are
    /// checked against them when the environment starts); highway-env only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<serde_json::Map<String, serde_json::Value>>,
    /// Route files (vehicles with fixed ids, e.g. the CAVs); loaded after `additional`.
    #[serde(default)]
    pub routes: Vec<PathBuf>,
    /// Additional files (vehicle types, polygons).
    #[serde(default)]
    pub additional: Vec<PathBuf>,
    /// Seeded random background demand (randomTrips.py from the eclipse-sumo wheel).
    #[serde(default)]
    pub demand: Option<Demand>,
    #[serde(default = "default_step_length")]
    pub step_length: f64,
}

fn default_period() -> f64 {
    2.0
}
fn default_fringe() -> f64 {
    10.0
}
fn default_prefix() -> String {
    "bg".into()
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Demand {
    /// Mean seconds between departures (randomTrips `--period`).
    #[serde(default = "default_period")]
    pub period: f64,
    #[serde(default = "default_fringe")]
    pub fringe_factor: f64,
    /// Vehicle type (or type distribution) given to every trip, from an `additional` file.
    #[serde(default)]
    pub vtype: Option<String>,
    /// Seconds between pedestrian departures; none when absent.
    #[serde(default)]
    pub pedestrian_period: Option<f64>,
    #[serde(default = "default_prefix")]
    pub prefix: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AgentKind {
    Cav,
    Rsu,
}

/// LiDAR presets by name (their specifications live in `lidar::preset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SensorPreset {
    #[serde(rename = "vlp-16")]
    Vlp16,
    #[serde(rename = "hdl-32e")]
    Hdl32e,
    #[serde(rename = "hdl-64e")]
    Hdl64e,
    #[serde(rename = "os-128")]
    Os128,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Agent {
    pub id: String,
    pub kind: AgentKind,
    /// SUMO id of the carrier vehicle (CAVs).
    #[serde(default)]
    pub vehicle: Option<String>,
    /// Ground position `[x, y, z]` of the pole (RSUs).
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    pub sensor: SensorPreset,
    /// Sensor pose `[x, y, z, roll, pitch, yaw]` in the carrier's box frame, z from the
    /// ground (CAV), or relative to `position` (RSU).
    pub mount: Pose,
    /// Per-sensor overrides of the preset.
    #[serde(default)]
    pub sensor_overrides: SensorOverrides,
    /// Revolution phase in [0, 1/f) seconds; drawn from the seed when absent.
    #[serde(default)]
    pub phase: Option<f64>,
}

/// Optional changes to a preset; absent fields keep the preset's value.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensorOverrides {
    /// Elevation of each channel in degrees (sets the channel count).
    pub elevations_deg: Option<Vec<f64>>,
    pub azimuth_steps: Option<u32>,
    pub frequency: Option<f64>,
    /// true: counter-clockwise seen from above (increasing yaw).
    pub ccw: Option<bool>,
    pub min_range: Option<f64>,
    pub max_range: Option<f64>,
    /// Standard deviation of range noise (m).
    pub range_noise: Option<f64>,
    /// Probability that a return is dropped.
    pub dropout: Option<f64>,
    /// Azimuth (degrees, sensor frame, CCW from x) of a revolution's first column.
    pub start_azimuth_deg: Option<f64>,
}

/// How the scene is posed while a revolution is cast.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timing {
    /// Every column at its own firing time (default).
    Exact,
    /// Scene frozen per 1/N of a revolution (the OPV2Vt approximation).
    Sectors(u32),
    /// One instant per revolution (as CARLA).
    Frozen,
}

impl Serialize for Timing {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Timing::Exact => s.serialize_str("exact"),
            Timing::Frozen => s.serialize_str("frozen"),
            Timing::Sectors(n) => s.serialize_str(&format!("sectors:{n}")),
        }
    }
}

impl<'de> Deserialize<'de> for Timing {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Timing::parse(&s).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "invalid timing `{s}`, expected `exact`, `frozen` or `sectors:N` with N >= 1"
            ))
        })
    }
}

impl Timing {
    pub fn parse(s: &str) -> Option<Timing> {
        match s {
            "exact" => Some(Timing::Exact),
            "frozen" => Some(Timing::Frozen),
            _ => s.strip_prefix("sectors:")?.parse().ok().filter(|n| *n >= 1).map(Timing::Sectors),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarSection {
    pub timing: Timing,
    /// Overrides applied to every sensor (an agent's own overrides win).
    pub defaults: SensorOverrides,
}

impl Default for LidarSection {
    fn default() -> Self {
        LidarSection { timing: Timing::Exact, defaults: SensorOverrides::default() }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct WorldSection {
    /// SUMO polygon file with buildings; simple blocks clear of the roads when absent.
    pub buildings: Option<PathBuf>,
    /// Vehicle meshes (from the eclipse-sumo wheel) instead of boxes.
    pub meshes: Option<bool>,
    /// Seeded blocks clear of the lanes where `buildings` is absent: on by default for SUMO
    /// networks (around their junctions), off for highway-env (along its lanes when on).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub blocks: Option<bool>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Aligned {
    /// End of the ego's revolution (the paper's definition).
    #[default]
    ScanEnd,
    /// Middle of the ego's revolution (the reference code's OPV2Vt choice).
    ScanMid,
}

#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct GroundTruthSection {
    pub aligned: Aligned,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Communication {
    /// Seconds between a cooperator's revolution end and its use at the ego.
    pub latency: f64,
    /// Metres beyond which agents do not share.
    pub range: f64,
}

impl Default for Communication {
    fn default() -> Self {
        Communication { latency: 0.0, range: 100.0 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    #[default]
    OracleAligned,
    OracleObserved,
    OracleExtrapolated,
    /// The trained single-frame detector on the ego's frames (`perception.weights`).
    SingleFrame,
    /// StreamLTS (`perception.weights`: a model file with its `streamlts_*.yaml` config beside
    /// it) on the ego and its cooperators, memory carried from frame to frame.
    #[serde(rename = "streamlts")]
    StreamLts,
    /// No detections at all: the blind lower bound of a closed-loop study.
    None,
    /// A user's program (`perception.command`) speaking the JSON-lines protocol of the README
    /// ("External detectors") on its stdin and stdout.
    External,
}

/// The largest scenario file read, bytes (a scenario is a page of YAML; this stops a wrong
/// argument such as a binary or `/dev/zero` from being read into memory without end).
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// The longest scenario accepted, seconds.
pub const MAX_DURATION: f64 = 3600.0;

/// The shipped weights of the single-frame detector (its config is the `.yaml` beside them).
pub const SHIPPED_SINGLE_FRAME_WEIGHTS: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/../perception/weights/single_frame_cpu.safetensors");

/// Where StreamLTS's CPU-config weights are looked for when `perception.weights` is not given.
pub const SHIPPED_STREAMLTS_WEIGHTS: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/../perception/weights/streamlts_cpu.safetensors");

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionSection {
    pub model: ModelKind,
    /// Evaluation range `[x0, y0, z0, x1, y1, z1]` in the ego frame at `t_aligned`.
    pub eval_range: [f64; 6],
    pub score_threshold: f64,
    /// The class group scored (`vehicle` by default, as the paper; `vru`, `all`).
    pub classes: crate::trajectory::ClassGroup,
    /// The learned model's weights (safetensors) with its config as `<same stem>.yaml` beside
    /// them; the shipped ones when absent.
    pub weights: Option<PathBuf>,
    /// The external detector's command line (`model: external`): program and arguments; a
    /// relative program path with a `/` resolves against the scenario's folder.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub command: Vec<String>,
    /// Seconds the external detector may take for one frame.
    #[serde(skip_serializing_if = "is_default_timeout")]
    pub timeout: f64,
}

/// The external detector's default time per frame, seconds.
pub const DEFAULT_EXTERNAL_TIMEOUT: f64 = 30.0;

fn is_default_timeout(t: &f64) -> bool {
    *t == DEFAULT_EXTERNAL_TIMEOUT
}

impl PerceptionSection {
    /// The weights file `model` reads, resolved against the scenario's folder.
    pub fn weights_file(&self, sc: &Scenario) -> PathBuf {
        let shipped = match self.model {
            ModelKind::StreamLts => SHIPPED_STREAMLTS_WEIGHTS,
            _ => SHIPPED_SINGLE_FRAME_WEIGHTS,
        };
        self.weights.as_deref().map_or_else(|| PathBuf::from(shipped), |w| sc.resolve(w))
    }
}

impl Default for PerceptionSection {
    fn default() -> Self {
        PerceptionSection {
            model: ModelKind::OracleAligned,
            eval_range: [-51.2, -51.2, -3.0, 51.2, 51.2, 1.0],
            score_threshold: 0.5,
            classes: crate::trajectory::ClassGroup::Vehicle,
            weights: None,
            command: Vec::new(),
            timeout: DEFAULT_EXTERNAL_TIMEOUT,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Default output directory (relative to the working directory) when `--out` is not given.
    pub dir: PathBuf,
    /// `tacood run` also writes every frame's point clouds (PCDs) beside its frames.jsonl.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub points: bool,
}

impl Default for Output {
    fn default() -> Self {
        Output { dir: PathBuf::from("out"), points: false }
    }
}

impl Scenario {
    /// Read, parse, override and validate a scenario file.
    pub fn load(file: &Path, overrides: &[String]) -> Result<Scenario, ScenarioError> {
        use std::io::Read;
        let io = |source| ScenarioError::Io { file: file.to_path_buf(), source };
        let mut bytes = Vec::new();
        std::fs::File::open(file)
            .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
            .map_err(io)?;
        let syntax = |message: String| ScenarioError::Syntax { file: file.to_path_buf(), message };
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(syntax(format!(
                "larger than {} MiB: not a scenario (a YAML file of a few kB)",
                MAX_FILE_BYTES >> 20
            )));
        }
        let text = String::from_utf8(bytes)
            .map_err(|_| syntax("not a text file: a scenario is YAML (UTF-8 text)".into()))?;
        Self::from_str(&text, file, overrides)
    }

    /// Parse scenario text as if read from `file`.
    pub fn from_str(
        text: &str,
        file: &Path,
        overrides: &[String],
    ) -> Result<Scenario, ScenarioError> {
        // Parse the text itself first so that errors carry the file's line and column.
        let mut sc: Scenario = serde_norway::from_str(text).map_err(|e| yaml_error(file, &e))?;
        if !overrides.is_empty() {
            let mut tree: serde_norway::Value =
                serde_norway::from_str(text).map_err(|e| yaml_error(file, &e))?;
            for o in overrides {
                apply_override(&mut tree, o).map_err(|message| ScenarioError::Override {
                    file: file.to_path_buf(),
                    key: o.clone(),
                    message,
                })?;
            }
            sc = serde_path_to_error::deserialize(tree).map_err(|e| ScenarioError::Override {
                file: file.to_path_buf(),
                key: overrides.join(" "),
                message: format!("field `{}`: {}", e.path(), e.inner()),
            })?;
        }
        sc.source = file.to_path_buf();
        sc.base_dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
        if sc.base_dir.as_os_str().is_empty() {
            sc.base_dir = PathBuf::from(".");
        }
        sc.validate()?;
        Ok(sc)
    }

    /// A path from the file, resolved against the scenario's directory.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    fn invalid(&self, field: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.source.clone(),
            field: field.into(),
            message: message.into(),
        }
    }

    fn validate(&self) -> Result<(), ScenarioError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.duration) && self.duration <= MAX_DURATION) {
            return Err(self.invalid(
                "duration",
                format!(
                    "expected seconds in (0, {MAX_DURATION}] (an hour of 10 Hz frames of four \
                     sensors is about 200 GB of point clouds), got {}",
                    self.duration
                ),
            ));
        }
        if !(self.warmup >= 0.0 && self.warmup < self.duration) {
            return Err(self.invalid(
                "warmup",
                format!("expected 0 <= warmup < duration ({}), got {}", self.duration, self.warmup),
            ));
        }
        if !pos(self.traffic.step_length) || self.traffic.step_length > 1.0 {
            return Err(self.invalid(
                "traffic.step_length",
                format!("expected seconds in (0, 1], got {}", self.traffic.step_length),
            ));
        }
        let check_file = |field: String, p: &Path| -> Result<(), ScenarioError> {
            let r = self.resolve(p);
            if r.is_file() {
                Ok(())
            } else {
                Err(self.invalid(
                    &field,
                    format!(
                        "file not found: {} (paths are relative to the scenario file)",
                        r.display()
                    ),
                ))
            }
        };
        self.check_engine()?;
        if let Some(net) = &self.traffic.net {
            check_file("traffic.net".into(), net)?;
        }
        for (i, r) in self.traffic.routes.iter().enumerate() {
            check_file(format!("traffic.routes[{i}]"), r)?;
        }
        for (i, r) in self.traffic.additional.iter().enumerate() {
            check_file(format!("traffic.additional[{i}]"), r)?;
        }
        if let Some(b) = &self.world.buildings {
            check_file("world.buildings".into(), b)?;
        }
        if self.perception.model == ModelKind::External && self.perception.command.is_empty() {
            return Err(self.invalid(
                "perception.command",
                "`model: external` needs the detector's command line, e.g. [python3, detector.py]",
            ));
        }
        if !(self.perception.timeout.is_finite() && self.perception.timeout > 0.0) {
            return Err(self.invalid(
                "perception.timeout",
                format!("expected seconds > 0, got {}", self.perception.timeout),
            ));
        }
        if matches!(self.perception.model, ModelKind::SingleFrame | ModelKind::StreamLts) {
            let w = self.perception.weights_file(self);
            let field = "perception.weights";
            for f in [w.clone(), w.with_extension("yaml")] {
                if !f.is_file() {
                    return Err(self.invalid(
                        field,
                        format!(
                            "file not found: {} (a learned model needs its weights, \
                             .safetensors, and its config, .yaml, side by side)",
                            f.display()
                        ),
                    ));
                }
            }
        }
        if let Some(d) = &self.traffic.demand {
            if !pos(d.period) {
                return Err(self.invalid(
                    "traffic.demand.period",
                    format!("expected seconds > 0, got {}", d.period),
                ));
            }
            if d.pedestrian_period.is_some_and(|p| !pos(p)) {
                return Err(
                    self.invalid("traffic.demand.pedestrian_period", "expected seconds > 0")
                );
            }
        }
        // SUMO's network bounds (highway-env has no network file).
        let net = self.traffic.net.as_deref().map(|n| self.resolve(n));
        let bounds = match &net {
            Some(n) => files::net_bounds(n).map_err(|m| self.invalid("traffic.net", m))?,
            None => None,
        };
        let routes = self.route_ids()?;
        let mut seen = std::collections::HashSet::new();
        for (i, a) in self.agents.iter().enumerate() {
            if !seen.insert(a.id.as_str()) {
                return Err(self.invalid(
                    &format!("agents[{i}].id"),
                    format!("duplicate agent id `{}`", a.id),
                ));
            }
            match a.kind {
                AgentKind::Cav if a.vehicle.is_none() => {
                    return Err(self.invalid(
                        &format!("agents[{i}].vehicle"),
                        "a cav needs `vehicle: <SUMO vehicle id>`",
                    ))
                }
                AgentKind::Rsu if a.position.is_none() => {
                    return Err(self.invalid(
                        &format!("agents[{i}].position"),
                        "an rsu needs `position: [x, y, z]`",
                    ))
                }
                _ => {}
            }
            let spec = crate::lidar::preset::agent_spec(self, a).map_err(|e| {
                let field = format!("agents[{i}].sensor_overrides.{}", e.field);
                self.invalid(&field, format!("{} (after lidar.defaults)", e.message))
            })?;
            if let Some(p) = a.phase {
                if !(p.is_finite() && p >= 0.0 && p < spec.period()) {
                    return Err(self.invalid(
                        &format!("agents[{i}].phase"),
                        format!(
                            "expected seconds in [0, {}) (one revolution), got {p}",
                            spec.period()
                        ),
                    ));
                }
            }
            let m: [f64; 6] = a.mount.into();
            if m.iter().any(|v| !v.is_finite()) {
                return Err(self.invalid(
                    &format!("agents[{i}].mount"),
                    format!("expected finite [x, y, z, roll, pitch, yaw], got {m:?}"),
                ));
            }
            if a.position.is_some_and(|p| p.iter().any(|v| !v.is_finite())) {
                return Err(self.invalid(
                    &format!("agents[{i}].position"),
                    "expected finite [x, y, z] metres",
                ));
            }
            if let (AgentKind::Rsu, Some(b), Some(p), Some(n)) = (a.kind, bounds, a.position, &net)
            {
                self.check_in_sight(i, p, b, spec.max_range, n)?;
            }
            if let (AgentKind::Cav, Some(ids), Some(v)) = (a.kind, &routes, &a.vehicle) {
                self.check_defined(i, v, ids)?;
            }
        }
        if let Some(e) = &self.ego {
            if !self.agents.iter().any(|a| &a.id == e) {
                return Err(self.invalid("ego", format!("no agent with id `{e}`")));
            }
        }
        let c = &self.communication;
        if !(c.latency.is_finite() && c.latency >= 0.0) {
            return Err(self.invalid("communication.latency", "expected seconds >= 0"));
        }
        if !(c.range.is_finite() && c.range >= 0.0) {
            return Err(self.invalid("communication.range", "expected metres >= 0"));
        }
        let p = &self.perception;
        if !(0.0..=1.0).contains(&p.score_threshold) {
            return Err(self.invalid(
                "perception.score_threshold",
                format!("expected a score in [0, 1], got {}", p.score_threshold),
            ));
        }
        let r = p.eval_range;
        if r.iter().any(|v| !v.is_finite()) || (0..3).any(|k| r[k] >= r[k + 3]) {
            return Err(self.invalid(
                "perception.eval_range",
                format!("expected finite [x0, y0, z0, x1, y1, z1] with each min below its max, got {r:?}"),
            ));
        }
        self.control.check().map_err(|(field, message)| self.invalid(&field, message))?;
        if self.control.ego == EgoControl::Acc
            && self.ego_agent().is_none_or(|a| a.kind != AgentKind::Cav)
        {
            return Err(self.invalid(
                "control.ego",
                "`acc` drives the ego's vehicle: the ego agent must be a cav",
            ));
        }
        Ok(())
    }

    /// Each engine's own keys, present; the other engine's, absent.
    fn check_engine(&self) -> Result<(), ScenarioError> {
        let t = &self.traffic;
        match t.engine {
            Engine::Sumo => {
                if t.net.is_none() {
                    return Err(
                        self.invalid("traffic.net", "the sumo engine needs `net: <file>.net.xml`")
                    );
                }
                for (field, given) in [("env", t.env.is_some()), ("config", t.config.is_some())] {
                    if given {
                        return Err(self.invalid(
                            &format!("traffic.{field}"),
                            "a highway-env key: the sumo engine does not take it",
                        ));
                    }
                }
            }
            Engine::HighwayEnv => {
                if t.env.as_deref().is_none_or(str::is_empty) {
                    return Err(self.invalid(
                        "traffic.env",
                        "the highway-env engine needs an environment id, e.g. `env: highway-v0`",
                    ));
                }
                let sumo_only = [
                    ("net", t.net.is_some()),
                    ("routes", !t.routes.is_empty()),
                    ("additional", !t.additional.is_empty()),
                    ("demand", t.demand.is_some()),
                ];
                if let Some((field, _)) = sumo_only.iter().find(|(_, given)| *given) {
                    return Err(self.invalid(
                        &format!("traffic.{field}"),
                        "a SUMO key: the highway-env engine does not take it (its traffic comes from `env` and `config`)",
                    ));
                }
                let hz = 1.0 / t.step_length;
                if (hz - hz.round()).abs() > 1e-6 {
                    return Err(self.invalid(
                        "traffic.step_length",
                        format!(
                            "highway-env simulates at a whole number of Hz (its simulation_frequency = 1/step_length, e.g. 0.05 for 20 Hz), got {} ({hz} Hz)",
                            t.step_length
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The vehicle ids the route files define (`None` without route files: the CAVs' vehicles
    /// then come from elsewhere, e.g. the demand, and are looked for when the traffic runs).
    fn route_ids(&self) -> Result<Option<files::RouteIds>, ScenarioError> {
        if self.traffic.routes.is_empty() {
            return Ok(None);
        }
        let mut ids = files::RouteIds::default();
        for (i, r) in self.traffic.routes.iter().enumerate() {
            ids.read(&self.resolve(r))
                .map_err(|m| self.invalid(&format!("traffic.routes[{i}]"), m))?;
        }
        Ok(Some(ids))
    }

    /// An RSU stands where its sensor reaches the network: within its range of the bounds.
    fn check_in_sight(
        &self,
        i: usize,
        p: [f64; 3],
        b: [f64; 4],
        reach: f64,
        net: &Path,
    ) -> Result<(), ScenarioError> {
        let (x, y) = ([b[0] - reach, b[2] + reach], [b[1] - reach, b[3] + reach]);
        if (x[0]..=x[1]).contains(&p[0]) && (y[0]..=y[1]).contains(&p[1]) {
            return Ok(());
        }
        Err(self.invalid(
            &format!("agents[{i}].position"),
            format!(
                "[{}, {}] is out of the network's sight: the network spans x in [{}, {}], y in \
                 [{}, {}] (convBoundary of {}) and this RSU's sensor reaches {reach} m, so \
                 expected x in [{}, {}] and y in [{}, {}]",
                p[0],
                p[1],
                b[0],
                b[2],
                b[1],
                b[3],
                net.display(),
                x[0],
                x[1],
                y[0],
                y[1]
            ),
        ))
    }

    /// A CAV rides a vehicle the route files define, or one of the demand's (`<prefix><n>`).
    fn check_defined(
        &self,
        i: usize,
        vehicle: &str,
        ids: &files::RouteIds,
    ) -> Result<(), ScenarioError> {
        let demand = self.traffic.demand.as_ref().map(|d| d.prefix.as_str());
        let from_demand = demand.is_some_and(|p| {
            vehicle
                .strip_prefix(p)
                .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        });
        if ids.defines(vehicle) || from_demand {
            return Ok(());
        }
        let mut known: Vec<String> = ids.vehicles.iter().take(10).cloned().collect();
        known.extend(ids.flows.iter().take(5).map(|f| format!("{f}.<n>")));
        if let Some(p) = demand {
            known.push(format!("{p}<n> (the demand)"));
        }
        Err(self.invalid(
            &format!("agents[{i}].vehicle"),
            format!(
                "no vehicle `{vehicle}` in the route files (traffic.routes); expected one of: {}",
                if known.is_empty() { "none defined".to_string() } else { known.join(", ") }
            ),
        ))
    }

    /// The ego agent (the explicit `ego`, else the first agent).
    pub fn ego_agent(&self) -> Option<&Agent> {
        match &self.ego {
            Some(e) => self.agents.iter().find(|a| &a.id == e),
            None => self.agents.first(),
        }
    }

    /// The scenario with every default filled and paths made absolute, as YAML.
    pub fn resolved_yaml(&self) -> String {
        let mut sc = self.clone();
        let abs =
            |p: &Path| std::path::absolute(self.resolve(p)).unwrap_or_else(|_| self.resolve(p));
        sc.traffic.net = self.traffic.net.as_ref().map(|p| abs(p));
        sc.traffic.routes = self.traffic.routes.iter().map(|p| abs(p)).collect();
        sc.traffic.additional = self.traffic.additional.iter().map(|p| abs(p)).collect();
        sc.world.buildings = self.world.buildings.as_ref().map(|p| abs(p));
        sc.perception.weights = self.perception.weights.as_ref().map(|p| abs(p));
        serde_norway::to_string(&sc).expect("scenario serialises")
    }
}

fn yaml_error(file: &Path, e: &serde_norway::Error) -> ScenarioError {
    match e.location() {
        Some(loc) => {
            // serde_norway appends " at line L column C"; the location is in our prefix instead.
            let msg = e.to_string();
            let message = match msg.rfind(" at line ") {
                Some(i) => msg[..i].to_string(),
                None => msg,
            };
            ScenarioError::Parse {
                file: file.to_path_buf(),
                line: loc.line(),
                column: loc.column(),
                message,
            }
        }
        None => ScenarioError::Syntax { file: file.to_path_buf(), message: e.to_string() },
    }
}

/// Apply `dotted.key=value` to a YAML tree; list elements are addressed by index
/// (`agents.0.sensor=hdl-32e`), the value is parsed as YAML.
fn apply_override(tree: &mut serde_norway::Value, spec: &str) -> Result<(), String> {
    use serde_norway::Value;
    let (key, value) = spec.split_once('=').ok_or("expected `dotted.key=value`")?;
    let value: Value =
        serde_norway::from_str(value).map_err(|e| format!("value is not YAML: {e}"))?;
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("empty component in key `{key}`"));
    }
    let mut node = tree;
    for (depth, part) in parts.iter().enumerate() {
        let last = depth + 1 == parts.len();
        let here = parts[..depth].join(".");
        node = match node {
            Value::Mapping(m) => {
                let k = Value::String(part.to_string());
                if last {
                    m.insert(k, value);
                    return Ok(());
                }
                m.entry(k).or_insert_with(|| Value::Mapping(Default::default()))
            }
            Value::Sequence(s) => {
                let i: usize = part
                    .parse()
                    .map_err(|_| format!("`{here}` is a list: expected an index, got `{part}`"))?;
                let len = s.len();
                let slot = s
                    .get_mut(i)
                    .ok_or(format!("`{here}` has {len} elements, index {i} is out of range"))?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            Value::Null => {
                *node = Value::Mapping(Default::default());
                let Value::Mapping(m) = node else { unreachable!() };
                let k = Value::String(part.to_string());
                if last {
                    m.insert(k, value);
                    return Ok(());
                }
                m.entry(k).or_insert_with(|| Value::Mapping(Default::default()))
            }
            _ => return Err(format!("`{here}` is a scalar, it has no field `{part}`")),
        };
    }
    Ok(())
}
