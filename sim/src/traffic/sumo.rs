//! SUMO through libsumo, in an interpreter embedded with pyo3 (no TraCI sockets).
//! libsumo holds global state, so there is at most one simulation per process.

use super::{RawObject, RawPose, StepResult, TrafficError, TrafficSource};
use crate::python_env::PythonEnv;
use crate::scenario::Scenario;
use crate::trajectory::EventKind;
use pyo3::prelude::*;
use pyo3::types::PyModule;
use std::io::{BufRead, Seek};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

static RUNNING: AtomicBool = AtomicBool::new(false);
const BRIDGE: &str = include_str!("../../python/sumo_bridge.py");

type ObjTuple = (String, String, String, f64, f64, f64, f64, f64, f64, f64, f64, f64);
type Events = (Vec<String>, Vec<String>, Vec<String>, Vec<String>, Vec<String>);

pub struct SumoSource {
    bridge: Py<PyModule>,
    step_length: f64,
    time: f64,
    with_persons: bool,
    error_log: PathBuf,
    error_log_pos: u64,
}

fn py_err(py: Python<'_>, e: PyErr) -> TrafficError {
    // The exception's message, not a traceback: libsumo's messages are SUMO's own.
    let (ty, msg) = super::embed::describe(py, &e);
    if ty.contains("TraCI") {
        TrafficError::Sumo(msg)
    } else {
        TrafficError::Python(format!("{ty}: {msg}"))
    }
}

impl SumoSource {
    /// Start SUMO for the scenario; logs and generated demand go to `work_dir`.
    pub fn start(sc: &Scenario, work_dir: &Path) -> Result<SumoSource, TrafficError> {
        if RUNNING.swap(true, Ordering::SeqCst) {
            return Err(TrafficError::Sumo(
                "libsumo already runs a simulation in this process (one per process; run scenarios as separate processes)".into(),
            ));
        }
        let started = Self::start_inner(sc, work_dir);
        if started.is_err() {
            RUNNING.store(false, Ordering::SeqCst);
        }
        started
    }

    fn start_inner(sc: &Scenario, work_dir: &Path) -> Result<SumoSource, TrafficError> {
        let env = PythonEnv::ensure()?;
        let net = sc
            .traffic
            .net
            .as_deref()
            .ok_or_else(|| TrafficError::Sumo("the scenario has no `traffic.net`".into()))?;
        let mut routes: Vec<PathBuf> = sc.traffic.routes.iter().map(|p| sc.resolve(p)).collect();
        let mut with_persons = false;
        if let Some(d) = &sc.traffic.demand {
            routes.extend(super::demand::generate(sc, d, &env, work_dir)?);
            with_persons = d.pedestrian_period.is_some();
        }
        let message_log = work_dir.join("sumo-messages.log");
        let error_log = work_dir.join("sumo-warnings.log");
        let mut args: Vec<String> = vec![
            "sumo".into(),
            "--net-file".into(),
            sc.resolve(net).to_string_lossy().into_owned(),
            "--step-length".into(),
            sc.traffic.step_length.to_string(),
            "--seed".into(),
            sc.seed.to_string(),
            "--begin".into(),
            "0".into(),
            "--no-step-log".into(),
            "true".into(),
            "--message-log".into(),
            message_log.to_string_lossy().into_owned(),
            "--error-log".into(),
            error_log.to_string_lossy().into_owned(),
            "--collision.action".into(),
            "warn".into(),
            "--collision.check-junctions".into(),
            "true".into(),
            // A collision is a real overlap of the boxes, not a violated minimum gap.
            "--collision.mingap-factor".into(),
            "0".into(),
            "--ignore-route-errors".into(),
            "true".into(),
        ];
        if !routes.is_empty() {
            args.push("--route-files".into());
            args.push(routes.iter().map(|p| p.to_string_lossy()).collect::<Vec<_>>().join(","));
        }
        if !sc.traffic.additional.is_empty() {
            args.push("--additional-files".into());
            args.push(
                sc.traffic
                    .additional
                    .iter()
                    .map(|p| sc.resolve(p).to_string_lossy().into_owned())
                    .collect::<Vec<_>>()
                    .join(","),
            );
        }
        Python::attach(|py| -> Result<SumoSource, TrafficError> {
            let module = super::embed::load_bridge(
                py,
                &env,
                BRIDGE,
                c"sumo_bridge.py",
                c"tacood_sumo_bridge",
            )?;
            module.getattr("start").and_then(|f| f.call1((args,))).map_err(|e| py_err(py, e))?;
            Ok(SumoSource {
                bridge: module.unbind(),
                step_length: sc.traffic.step_length,
                time: 0.0,
                with_persons,
                error_log,
                error_log_pos: 0,
            })
        })
    }

    /// New lines of SUMO's warning/error log since the last call.
    fn new_warnings(&mut self) -> Vec<String> {
        let Ok(mut f) = std::fs::File::open(&self.error_log) else { return vec![] };
        if f.seek(std::io::SeekFrom::Start(self.error_log_pos)).is_err() {
            return vec![];
        }
        let mut out = Vec::new();
        let mut reader = std::io::BufReader::new(f);
        let mut line = String::new();
        while let Ok(n) = reader.read_line(&mut line) {
            if n == 0 || !line.ends_with('\n') {
                break;
            }
            self.error_log_pos += n as u64;
            let l = line.trim();
            if !l.is_empty() {
                out.push(l.strip_prefix("Warning: ").unwrap_or(l).to_string());
            }
            line.clear();
        }
        out
    }

    /// SUMO's own geometry for a vehicle (front from getPosition, back from the lane shape at
    /// lane position - length): `(front, back)` in the network frame; None where the back is
    /// not on the vehicle's current lane.
    pub fn vehicle_front_back(&self, name: &str) -> Result<Option<[[f64; 2]; 2]>, TrafficError> {
        Python::attach(|py| {
            let r: Option<(f64, f64, f64, f64, f64, f64, String)> = self
                .bridge
                .bind(py)
                .getattr("vehicle_back_centre")
                .and_then(|f| f.call1((name,)))
                .and_then(|v| v.extract())
                .map_err(|e| py_err(py, e))?;
            Ok(r.map(|r| [[r.0, r.1], [r.2, r.3]]))
        })
    }
}

impl SumoSource {
    /// Call a bridge function whose result is not needed.
    fn call_unit(
        &self,
        name: &str,
        args: impl for<'py> pyo3::call::PyCallArgs<'py>,
    ) -> Result<(), TrafficError> {
        Python::attach(|py| {
            self.bridge
                .bind(py)
                .getattr(name)
                .and_then(|f| f.call1(args))
                .map(|_| ())
                .map_err(|e| py_err(py, e))
        })
    }
}

impl TrafficSource for SumoSource {
    fn take_control(&mut self, vehicle: &str) -> Result<(), TrafficError> {
        self.call_unit("take_control", (vehicle,))
    }

    fn apply(&mut self, command: &super::Command) -> Result<(), TrafficError> {
        match command {
            super::Command::Speed { vehicle, speed } => {
                self.call_unit("set_speed", (vehicle.as_str(), *speed))
            }
            super::Command::SlowDown { vehicle, speed, duration } => {
                self.call_unit("slow_down", (vehicle.as_str(), *speed, *duration))
            }
        }
    }

    fn view(&self, vehicle: &str) -> Result<Option<super::VehicleView>, TrafficError> {
        let v: Option<(f64, f64, f64, f64, f64, String)> = Python::attach(|py| {
            self.bridge
                .bind(py)
                .getattr("view")
                .and_then(|f| f.call1((vehicle,)))
                .and_then(|v| v.extract())
                .map_err(|e| py_err(py, e))
        })?;
        Ok(v.map(|v| super::VehicleView {
            speed: v.0,
            allowed_speed: v.1,
            driven: v.2,
            route_length: (v.3 >= 0.0).then_some(v.3),
            signal: (v.4 >= 0.0).then(|| (v.4, v.5.chars().next().unwrap_or('?'))),
        }))
    }

    fn step(&mut self) -> Result<StepResult, TrafficError> {
        let (t, objs, ev) =
            Python::attach(|py| -> Result<(f64, Vec<ObjTuple>, Events), TrafficError> {
                self.bridge
                    .bind(py)
                    .getattr("step")
                    .and_then(|f| f.call1((self.with_persons,)))
                    .and_then(|v| v.extract())
                    .map_err(|e| py_err(py, e))
            })?;
        self.time = t;
        let objects = objs
            .into_iter()
            .map(|o| RawObject {
                name: o.0,
                vclass: o.1,
                type_id: o.2,
                length: o.3,
                width: o.4,
                height: o.5,
                pose: RawPose::Sumo { front: [o.6, o.7, o.8], angle_deg: o.9 },
                speed: o.10,
            })
            .collect();
        let mut events = Vec::new();
        let kinds = [
            EventKind::Departed,
            EventKind::Arrived,
            EventKind::TeleportStart,
            EventKind::TeleportEnd,
            EventKind::Collision,
        ];
        for (names, kind) in [ev.0, ev.1, ev.2, ev.3, ev.4].into_iter().zip(kinds) {
            events.extend(names.into_iter().map(|n| (n, kind)));
        }
        Ok(StepResult { t, objects, events, warnings: self.new_warnings() })
    }

    fn step_length(&self) -> f64 {
        self.step_length
    }

    fn time(&self) -> f64 {
        self.time
    }
}

impl Drop for SumoSource {
    fn drop(&mut self) {
        Python::attach(|py| {
            let _ = self.bridge.bind(py).getattr("close").and_then(|f| f.call0());
        });
        RUNNING.store(false, Ordering::SeqCst);
    }
}
