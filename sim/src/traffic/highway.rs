//! highway-env (Farama; pinned in `python/requirements.txt`) as a traffic source, in the
//! embedded interpreter. One `step` is one highway-env simulation frame (`simulation_frequency
//! = 1/traffic.step_length`); its state crosses into Rust as one array (the bridge:
//! `sim/python/highway_bridge.py`).
//!
//! Vehicles have no ids in highway-env: they are numbered by object identity in order of first
//! appearance, the environment's controlled vehicles first, and named `ego` (its first
//! controlled vehicle), `ego<i>` (further controlled ones) and `v<i>`. Every highway-env
//! vehicle is a car-sized box; its class (and so its height) follows from its length.

use super::embed::{describe, load_bridge};
use super::{Command, RawObject, RawPose, StepResult, TrafficError, TrafficSource, VehicleView};
use crate::geometry::Box3;
use crate::python_env::PythonEnv;
use crate::scenario::Scenario;
use crate::trajectory::EventKind;
use crate::world::net::Lane;
use pyo3::buffer::PyBuffer;
use pyo3::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

const BRIDGE: &str = include_str!("../../python/highway_bridge.py");
/// Columns of the bridge's per-step array: id, x, y, heading, speed, length, width, crashed,
/// controlled.
const COLUMNS: usize = 9;
/// Vehicles of at least this length (m) are trucks; shorter ones cars.
const TRUCK_LENGTH: f64 = 7.5;
/// Box heights (m) per class: highway-env's vehicles are flat.
const CAR_HEIGHT: f64 = 1.5;
const TRUCK_HEIGHT: f64 = 3.5;
/// Height (m) of the road's static obstacles (merge-v0's block at the end of its ramp).
pub const OBSTACLE_HEIGHT: f64 = 1.2;
/// highway-env's `Vehicle.MAX_SPEED` (m/s): how far the traffic can get in a scenario.
const MAX_SPEED: f64 = 40.0;

/// The class and box height of a highway-env vehicle of this length.
pub fn class_of(length: f64) -> (&'static str, f64) {
    if length >= TRUCK_LENGTH {
        ("truck", TRUCK_HEIGHT)
    } else {
        ("passenger", CAR_HEIGHT)
    }
}

/// The name of vehicle `id`.
pub fn vehicle_name(id: u32, controlled: bool) -> String {
    match (controlled, id) {
        (true, 0) => "ego".into(),
        (true, i) => format!("ego{i}"),
        (false, i) => format!("v{i}"),
    }
}

/// The id a vehicle name stands for.
pub fn vehicle_id(name: &str) -> Option<u32> {
    if name == "ego" {
        return Some(0);
    }
    name.strip_prefix("ego").or_else(|| name.strip_prefix('v'))?.parse().ok()
}

pub struct HighwaySource {
    /// The bridge's object for this environment (its methods step and command it).
    bridge: Py<PyAny>,
    file: PathBuf,
    frequency: u32,
    steps: u64,
    /// Vehicles of the last step, by id, with their names.
    present: BTreeMap<u32, String>,
    crashed: BTreeSet<u32>,
}

/// What the world needs of the road: lane centre lines (world frame) and static obstacles.
#[derive(Debug, Clone, Default)]
pub struct RoadStatics {
    pub lanes: Vec<Lane>,
    pub obstacles: Vec<Box3>,
}

impl HighwaySource {
    /// Make the scenario's environment and reset it with the scenario's seed.
    pub fn start(sc: &Scenario) -> Result<HighwaySource, TrafficError> {
        let env = PythonEnv::ensure()?;
        let frequency = (1.0 / sc.traffic.step_length).round() as u32;
        let bridge = Python::attach(|py| -> Result<Py<PyAny>, TrafficError> {
            let m = load_bridge(py, &env, BRIDGE, c"highway_bridge.py", c"tacood_highway_bridge")?;
            let config = serde_json::Value::Object(sc.traffic.config.clone().unwrap_or_default());
            let args = (
                sc.traffic.env.clone().unwrap_or_default(),
                config.to_string(),
                sc.seed,
                frequency,
                env.root.display().to_string(),
            );
            let b = m.getattr("start").and_then(|f| f.call1(args));
            Ok(b.map_err(|e| bridge_error(py, &sc.source, e))?.unbind())
        })?;
        Ok(HighwaySource {
            bridge,
            file: sc.source.clone(),
            frequency,
            steps: 0,
            present: BTreeMap::new(),
            crashed: BTreeSet::new(),
        })
    }

    /// The road of the environment as it starts: lanes sampled every `spacing` m within the
    /// distance its traffic can cover in the scenario, and its obstacles.
    pub fn statics(&self, sc: &Scenario, spacing: f64) -> Result<RoadStatics, TrafficError> {
        type Lanes = Vec<(Vec<(f64, f64)>, f64)>;
        type Objects = Vec<(f64, f64, f64, f64, f64)>;
        let margin = MAX_SPEED * sc.duration + 100.0;
        let (lanes, objects): (Lanes, Objects) =
            self.call("statics", (spacing, margin), |r| r.extract())?;
        let world = super::convert::world_from_highway;
        Ok(RoadStatics {
            lanes: lanes
                .into_iter()
                .map(|(pts, width)| Lane {
                    shape: pts.into_iter().map(|(x, y)| world([x, y])).collect(),
                    width,
                })
                .collect(),
            obstacles: objects
                .into_iter()
                .map(|(x, y, heading, l, w)| {
                    let [x, y] = world([x, y]);
                    let yaw = super::convert::yaw_from_highway_heading(heading);
                    Box3 { x, y, z: OBSTACLE_HEIGHT / 2.0, l, w, h: OBSTACLE_HEIGHT, yaw }
                })
                .collect(),
        })
    }

    /// Call a bridge function and read its result with `read`.
    fn call<T>(
        &self,
        name: &str,
        args: impl for<'py> pyo3::call::PyCallArgs<'py>,
        read: impl for<'py> FnOnce(&Bound<'py, PyAny>) -> PyResult<T>,
    ) -> Result<T, TrafficError> {
        Python::attach(|py| {
            self.bridge
                .bind(py)
                .call_method1(name, args)
                .and_then(|r| read(&r))
                .map_err(|e| bridge_error(py, &self.file, e))
        })
    }

    fn id(&self, vehicle: &str) -> Result<u32, TrafficError> {
        vehicle_id(vehicle).ok_or_else(|| TrafficError::HighwayEnv {
            file: self.file.clone(),
            message: format!(
                "no highway-env vehicle `{vehicle}` (they are named ego, ego<i> and v<i>)"
            ),
        })
    }
}

/// The bridge's `ScenarioError` names the scenario's field; anything else is Python's own.
fn bridge_error(py: Python<'_>, file: &std::path::Path, e: PyErr) -> TrafficError {
    let (ty, message) = describe(py, &e);
    if ty == "ScenarioError" {
        TrafficError::HighwayEnv { file: file.to_path_buf(), message }
    } else {
        TrafficError::Python(format!("highway-env: {ty}: {message}"))
    }
}

impl TrafficSource for HighwaySource {
    fn step(&mut self) -> Result<StepResult, TrafficError> {
        let rows: Vec<f64> = Python::attach(|py| {
            let a = self.bridge.bind(py).call_method0("frame");
            let a = a.map_err(|e| bridge_error(py, &self.file, e))?;
            PyBuffer::<f64>::get(&a)
                .and_then(|b| b.to_vec(py))
                .map_err(|e| bridge_error(py, &self.file, e))
        })?;
        if !rows.len().is_multiple_of(COLUMNS) {
            return Err(TrafficError::Python(format!(
                "highway-env bridge: a state of {} values is not rows of {COLUMNS}",
                rows.len()
            )));
        }
        self.steps += 1;
        let t = self.steps as f64 / self.frequency as f64;
        let mut objects = Vec::with_capacity(rows.len() / COLUMNS);
        let mut events = Vec::new();
        let mut now = BTreeMap::new();
        for r in rows.chunks_exact(COLUMNS) {
            let id = r[0] as u32;
            let name = vehicle_name(id, r[8] != 0.0);
            let (vclass, height) = class_of(r[5]);
            if !self.present.contains_key(&id) {
                events.push((name.clone(), EventKind::Departed));
            }
            if r[7] != 0.0 && self.crashed.insert(id) {
                events.push((name.clone(), EventKind::Collision));
            }
            now.insert(id, name.clone());
            objects.push(RawObject {
                name,
                vclass: vclass.into(),
                type_id: "highway-env".into(),
                length: r[5],
                width: r[6],
                height,
                pose: RawPose::HighwayEnv { position: [r[1], r[2]], heading: r[3] },
                speed: r[4],
            });
        }
        for (id, name) in &self.present {
            if !now.contains_key(id) {
                events.push((name.clone(), EventKind::Arrived));
            }
        }
        self.present = now;
        Ok(StepResult { t, objects, events, warnings: Vec::new() })
    }

    fn step_length(&self) -> f64 {
        1.0 / self.frequency as f64
    }

    fn time(&self) -> f64 {
        self.steps as f64 / self.frequency as f64
    }

    fn take_control(&mut self, vehicle: &str) -> Result<(), TrafficError> {
        let id = self.id(vehicle)?;
        self.call("take_control", (id,), |_| Ok(()))
    }

    fn apply(&mut self, command: &Command) -> Result<(), TrafficError> {
        match command {
            Command::Speed { vehicle, speed } => {
                let id = self.id(vehicle)?;
                self.call("set_speed", (id, *speed), |_| Ok(()))
            }
            Command::SlowDown { vehicle, speed, duration } => {
                let id = self.id(vehicle)?;
                self.call("slow_down", (id, *speed, *duration), |_| Ok(()))
            }
        }
    }

    fn view(&self, vehicle: &str) -> Result<Option<VehicleView>, TrafficError> {
        let Some(id) = vehicle_id(vehicle) else { return Ok(None) };
        let v: Option<(f64, f64, f64)> = self.call("view", (id,), |r| r.extract())?;
        Ok(v.map(|(speed, limit, driven)| VehicleView {
            speed,
            allowed_speed: if limit >= 0.0 { limit } else { speed },
            driven,
            route_length: None,
            signal: None,
        }))
    }
}

impl Drop for HighwaySource {
    fn drop(&mut self) {
        Python::attach(|py| {
            let _ = self.bridge.bind(py).call_method0("close");
        });
    }
}

/// The road of the scenario's environment (its own instance, reset with the same seed, so the
/// world can be built before the traffic runs).
pub fn road_statics(sc: &Scenario, spacing: f64) -> Result<RoadStatics, TrafficError> {
    HighwaySource::start(sc)?.statics(sc, spacing)
}
