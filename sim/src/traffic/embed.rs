//! The interpreter embedded with pyo3 that the bridges run in: checked against the project's
//! Python environment, its site-packages on `sys.path`, a bridge module compiled from source
//! that tacood carries (so an installed binary needs no Python files of its own).

use super::TrafficError;
use crate::python_env::PythonEnv;
use pyo3::prelude::*;
use pyo3::types::PyModule;
use std::ffi::{CStr, CString};

/// An exception's type name and message (not a traceback).
pub fn describe(py: Python<'_>, e: &PyErr) -> (String, String) {
    let msg = e.value(py).to_string();
    let ty = e.get_type(py).name().map(|n| n.to_string()).unwrap_or_default();
    (ty, msg)
}

/// A Python error as a traffic error.
pub fn python_error(py: Python<'_>, e: PyErr) -> TrafficError {
    let (ty, msg) = describe(py, &e);
    TrafficError::Python(format!("{ty}: {msg}"))
}

/// Load `code` as module `name` (shown as `file` in tracebacks) into the embedded interpreter,
/// after checking it is the environment's Python version and putting the environment's
/// packages on its path.
pub fn load_bridge<'py>(
    py: Python<'py>,
    env: &PythonEnv,
    code: &str,
    file: &CStr,
    name: &CStr,
) -> Result<Bound<'py, PyModule>, TrafficError> {
    let err = |e| python_error(py, e);
    let sys = py.import("sys").map_err(err)?;
    let info: (u32, u32) = sys
        .getattr("version_info")
        .and_then(|v| {
            v.get_item(0)?.extract::<u32>().and_then(|a| Ok((a, v.get_item(1)?.extract::<u32>()?)))
        })
        .map_err(err)?;
    let embedded = format!("{}.{}", info.0, info.1);
    if embedded != env.version {
        return Err(TrafficError::Python(format!(
            "the embedded interpreter is Python {embedded} but the environment {} is Python {}; point TACOOD_PYTHON_ENV to a {embedded} environment",
            env.root.display(),
            env.version
        )));
    }
    let sp = env.site_packages.to_string_lossy().into_owned();
    let path = sys.getattr("path").map_err(err)?;
    if !path.contains(&sp).map_err(err)? {
        path.call_method1("insert", (0, sp)).map_err(err)?;
    }
    // numpy (libsumo and highway-env import it) starts an OpenBLAS thread per core, which
    // spins for a while after its start: on a small machine it takes a core from the world's
    // build and the caster. The bridges do no linear algebra large enough for a thread; a
    // user's own setting stands.
    let environ = py.import("os").and_then(|os| os.getattr("environ")).map_err(err)?;
    environ.call_method1("setdefault", ("OPENBLAS_NUM_THREADS", "1")).map_err(err)?;
    let code = CString::new(code).expect("bridge has no NUL");
    PyModule::from_code(py, &code, file, name).map_err(err)
}
