//! Seeded random demand with the `randomTrips.py` the eclipse-sumo wheel ships.

use super::TrafficError;
use crate::python_env::PythonEnv;
use crate::scenario::{Demand, Scenario};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Write `<dir>/demand.rou.xml` (and `<dir>/demand.persons.xml` when pedestrians are asked for)
/// for the scenario's seed; return the files to load.
pub fn generate(
    sc: &Scenario,
    d: &Demand,
    env: &PythonEnv,
    dir: &Path,
) -> Result<Vec<PathBuf>, TrafficError> {
    // randomTrips runs inside `dir`, so every path it gets is absolute.
    let abs = |p: &Path| std::path::absolute(p).map_err(TrafficError::Io);
    let dir = &abs(dir)?;
    let net = sc.traffic.net.as_deref().ok_or_else(|| {
        TrafficError::Demand("random demand needs the SUMO network `traffic.net`".into())
    })?;
    let net = abs(&sc.resolve(net))?;
    let additional = sc
        .traffic
        .additional
        .iter()
        .map(|p| abs(&sc.resolve(p)).map(|a| a.to_string_lossy().into_owned()))
        .collect::<Result<Vec<_>, _>>()?;
    let mut files = Vec::new();
    let vehicles = dir.join("demand.rou.xml");
    let mut args = common_args(sc, &net, &vehicles, &d.prefix, d.period);
    args.push(format!("--fringe-factor={}", d.fringe_factor));
    args.push("--validate".into());
    // Validation routes the trips with duarouter; its output stays in the work folder.
    args.push(format!("--route-file={}", dir.join("demand.routes.xml").display()));
    if !additional.is_empty() {
        args.push(format!("--additional-files={}", additional.join(",")));
    }
    if let Some(vtype) = &d.vtype {
        args.push(format!("--trip-attributes=type=\"{vtype}\""));
    }
    // The two runs are independent (each its own seeded output and side files): side by side.
    let mut runs = vec![(spawn(env, &args, dir), "vehicles")];
    files.push(vehicles);
    if let Some(p) = d.pedestrian_period {
        let persons = dir.join("demand.persons.xml");
        let mut args = common_args(sc, &net, &persons, &format!("{}ped", d.prefix), p);
        args.push("--pedestrians".into());
        args.push("--max-distance=150".into());
        runs.push((spawn(env, &args, dir), "pedestrians"));
        files.push(persons);
    }
    // Every run is waited for (none is left running), then the first failure is reported.
    let done: Vec<Result<(), TrafficError>> =
        runs.into_iter().map(|(child, what)| child.and_then(|c| finish(c, what))).collect();
    done.into_iter().collect::<Result<Vec<()>, _>>()?;
    Ok(files)
}

fn common_args(sc: &Scenario, net: &Path, out: &Path, prefix: &str, period: f64) -> Vec<String> {
    vec![
        format!("--net-file={}", net.display()),
        format!("--output-trip-file={}", out.display()),
        format!("--seed={}", sc.seed),
        "--begin=0".into(),
        format!("--end={}", sc.duration),
        format!("--period={period}"),
        format!("--prefix={prefix}"),
    ]
}

fn spawn(
    env: &PythonEnv,
    args: &[String],
    dir: &Path,
) -> Result<(std::process::Child, PathBuf), TrafficError> {
    let script = env.sumo_tool("randomTrips.py");
    // randomTrips and duarouter leave side files in their working folder: keep them in `dir`.
    let child = crate::process::die_with_parent(&mut Command::new(&env.python))
        .arg(&script)
        .args(args)
        .current_dir(dir)
        .env("SUMO_HOME", env.sumo_home())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| TrafficError::Demand(format!("cannot run {}: {e}", script.display())))?;
    Ok((child, script))
}

fn finish((child, script): (std::process::Child, PathBuf), what: &str) -> Result<(), TrafficError> {
    let out = child
        .wait_with_output()
        .map_err(|e| TrafficError::Demand(format!("cannot run {}: {e}", script.display())))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last =
            err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim().to_string();
        return Err(TrafficError::Demand(format!("randomTrips.py ({what}) failed: {last}")));
    }
    Ok(())
}
