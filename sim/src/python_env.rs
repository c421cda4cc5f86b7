//! The project-local Python environment holding libsumo, eclipse-sumo, sumolib and highway-env
//! (pinned in `python/requirements.txt`). Created on first use with visible progress, reused
//! afterwards, completed when tacood made it from requirements that have changed since.
//!
//! Location: `$TACOOD_PYTHON_ENV` if set (an existing environment is used as it is when it
//! already imports libsumo), else `.venv` at the workspace root. The interpreter that creates it
//! is `$TACOOD_PYTHON`, else `python3`; it must be the CPython version the binary embeds.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The pinned requirements, compiled in so an installed binary knows what it needs.
pub const REQUIREMENTS: &str = include_str!("../../python/requirements.txt");

#[derive(Debug, thiserror::Error)]
pub enum PythonEnvError {
    #[error("cannot run the Python interpreter `{python}` to create {venv}: {source} (set TACOOD_PYTHON to a CPython 3.11 interpreter)")]
    NoInterpreter { python: String, venv: PathBuf, source: std::io::Error },
    #[error(
        "{step} failed for the Python environment {venv} (exit {code:?}); its output is in {log}"
    )]
    Step { step: String, venv: PathBuf, code: Option<i32>, log: PathBuf },
    #[error("Python environment {venv}: {message}")]
    Broken { venv: PathBuf, message: String },
    #[error("Python environment {venv}: {source}")]
    Io { venv: PathBuf, source: std::io::Error },
    #[error("{message}: tacood makes a Python environment only in an absent or empty folder, or completes an existing virtual environment; set TACOOD_PYTHON_ENV to one of those (or unset it for the project's .venv)")]
    NotAnEnvironment { venv: PathBuf, message: String },
}

/// A ready environment.
#[derive(Debug, Clone)]
pub struct PythonEnv {
    pub root: PathBuf,
    pub python: PathBuf,
    /// Its site-packages directory (what the embedded interpreter adds to `sys.path`).
    pub site_packages: PathBuf,
    /// `major.minor` of its interpreter.
    pub version: String,
}

impl PythonEnv {
    /// The SUMO installation inside the eclipse-sumo wheel (bin/, tools/, data/).
    pub fn sumo_home(&self) -> PathBuf {
        self.site_packages.join("sumo")
    }

    /// Vehicle and pedestrian meshes shipped by the wheel.
    pub fn mesh_dir(&self) -> PathBuf {
        self.sumo_home().join("data").join("3D")
    }

    pub fn sumo_tool(&self, name: &str) -> PathBuf {
        self.sumo_home().join("tools").join(name)
    }

    pub fn sumo_bin(&self, name: &str) -> PathBuf {
        self.sumo_home().join("bin").join(name)
    }

    /// The default environment, created if needed.
    pub fn ensure() -> Result<PythonEnv, PythonEnvError> {
        Self::ensure_at(&default_location())
    }

    /// The environment at `root`, created (or completed) if needed. Safe to call from several
    /// processes at once: creation is serialised by a lock file beside it.
    pub fn ensure_at(root: &Path) -> Result<PythonEnv, PythonEnvError> {
        if let Some(env) = Self::ready(root) {
            return Ok(env);
        }
        may_create(root)?;
        let io = |source| PythonEnvError::Io { venv: root.to_path_buf(), source };
        if let Some(parent) = root.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        let lock_path = root.with_extension("lock");
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(io)?;
        lock.lock().map_err(io)?;
        // Another process may have finished it while we waited.
        if let Some(env) = Self::ready(root) {
            return Ok(env);
        }
        let created = Self::create(root);
        let _ = lock.unlock();
        created
    }

    /// Install more pinned packages (e.g. for a benchmark) into this environment, once.
    pub fn ensure_extra(&self, tag: &str, packages: &[&str]) -> Result<(), PythonEnvError> {
        let marker = self.root.join(format!(".tacood-extra-{tag}"));
        let want = packages.join("\n");
        if std::fs::read_to_string(&marker).is_ok_and(|s| s == want) {
            return Ok(());
        }
        let mut args = vec!["-m", "pip", "install", "--disable-pip-version-check"];
        args.extend_from_slice(packages);
        run_step(&self.root, &self.python, &args, &format!("pip install {}", packages.join(" ")))?;
        std::fs::write(&marker, want)
            .map_err(|source| PythonEnvError::Io { venv: self.root.clone(), source })
    }

    fn marker(root: &Path) -> PathBuf {
        root.join(".tacood-requirements")
    }

    fn ready(root: &Path) -> Option<PythonEnv> {
        let python = venv_python(root);
        if !python.is_file() {
            return None;
        }
        match std::fs::read_to_string(Self::marker(root)) {
            Ok(m) if m == REQUIREMENTS => {}
            // Made by tacood from other requirements (e.g. before highway-env was added):
            // completed by installing the current ones into it.
            Ok(_) => return None,
            // A user-provided environment is used as is if it has what we need.
            Err(_) if !imports_libsumo(&python) => return None,
            Err(_) => {}
        }
        Self::describe(root, &python).ok()
    }

    fn describe(root: &Path, python: &Path) -> Result<PythonEnv, PythonEnvError> {
        let out = Command::new(python)
            .args(["-c", "import sys, sysconfig; print(sysconfig.get_paths()['purelib']); print('%d.%d' % sys.version_info[:2])"])
            .output()
            .map_err(|source| PythonEnvError::Io { venv: root.to_path_buf(), source })?;
        let text = String::from_utf8_lossy(&out.stdout);
        let mut lines = text.lines();
        match (lines.next(), lines.next()) {
            (Some(sp), Some(v)) if out.status.success() => Ok(PythonEnv {
                root: root.to_path_buf(),
                python: python.to_path_buf(),
                site_packages: PathBuf::from(sp),
                version: v.to_string(),
            }),
            _ => Err(PythonEnvError::Broken {
                venv: root.to_path_buf(),
                message: format!(
                    "its interpreter did not report its paths: {}",
                    String::from_utf8_lossy(&out.stderr)
                ),
            }),
        }
    }

    fn create(root: &Path) -> Result<PythonEnv, PythonEnvError> {
        let python = std::env::var("TACOOD_PYTHON")
            .ok()
            .filter(|p| !p.is_empty())
            .unwrap_or_else(|| "python3".into());
        if !venv_python(root).is_file() {
            eprintln!(
                "tacood: creating the Python environment {} (first use only)",
                root.display()
            );
            let status = Command::new(&python).args(["-m", "venv"]).arg(root).status().map_err(
                |source| PythonEnvError::NoInterpreter {
                    python: python.clone(),
                    venv: root.to_path_buf(),
                    source,
                },
            )?;
            if !status.success() {
                return Err(PythonEnvError::Step {
                    step: format!("`{python} -m venv`"),
                    venv: root.to_path_buf(),
                    code: status.code(),
                    log: root.to_path_buf(),
                });
            }
        }
        let vpy = venv_python(root);
        let reqs: Vec<&str> = REQUIREMENTS
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .collect();
        let mut args = vec!["-m", "pip", "install", "--disable-pip-version-check"];
        args.extend_from_slice(&reqs);
        run_step(root, &vpy, &args, &format!("pip install {}", reqs.join(" ")))?;
        std::fs::write(Self::marker(root), REQUIREMENTS)
            .map_err(|source| PythonEnvError::Io { venv: root.to_path_buf(), source })?;
        Self::describe(root, &vpy)
    }
}

/// Whether tacood may make (or complete) an environment at `root`: absent, an empty folder, or
/// already a virtual environment (`pyvenv.cfg`). Anything else holds the user's own files and is
/// refused rather than turned into an environment.
fn may_create(root: &Path) -> Result<(), PythonEnvError> {
    let io = |source| PythonEnvError::Io { venv: root.to_path_buf(), source };
    let refuse = |what: &str| PythonEnvError::NotAnEnvironment {
        venv: root.to_path_buf(),
        message: format!("the Python environment {} {what}", root.display()),
    };
    match std::fs::metadata(root) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(io(source)),
        Ok(m) if !m.is_dir() => Err(refuse("is a file, not a folder")),
        Ok(_) if root.join("pyvenv.cfg").is_file() => Ok(()),
        Ok(_) => match std::fs::read_dir(root).map_err(io)?.next() {
            None => Ok(()),
            Some(_) => Err(refuse(
                "is a folder with files of its own and no pyvenv.cfg: not a virtual environment",
            )),
        },
    }
}

/// `$TACOOD_PYTHON_ENV` (when set and not empty), else `<workspace>/.venv`.
pub fn default_location() -> PathBuf {
    match std::env::var_os("TACOOD_PYTHON_ENV").filter(|p| !p.is_empty()) {
        Some(p) => PathBuf::from(p),
        None => {
            Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("sim/ has a parent").join(".venv")
        }
    }
}

fn venv_python(root: &Path) -> PathBuf {
    root.join("bin").join("python")
}

fn imports_libsumo(python: &Path) -> bool {
    Command::new(python)
        .args(["-c", "import libsumo, sumolib"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Run one set-up step with a spinner showing its latest output line; full output to a log.
fn run_step(root: &Path, python: &Path, args: &[&str], what: &str) -> Result<(), PythonEnvError> {
    let log_path = root.join("tacood-setup.log");
    let io = |source| PythonEnvError::Io { venv: root.to_path_buf(), source };
    let mut log = std::fs::File::create(&log_path).map_err(io)?;
    let spinner = indicatif::ProgressBar::new_spinner();
    spinner.set_style(
        indicatif::ProgressStyle::with_template("{spinner} [{elapsed}] {wide_msg}").unwrap(),
    );
    spinner.enable_steady_tick(std::time::Duration::from_millis(200));
    spinner.set_message(what.to_string());
    let mut child = Command::new(python)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(io)?;
    let stderr = child.stderr.take().unwrap();
    let err_thread = std::thread::spawn(move || {
        BufReader::new(stderr).lines().map_while(Result::ok).collect::<Vec<_>>().join("\n")
    });
    for line in BufReader::new(child.stdout.take().unwrap()).lines().map_while(Result::ok) {
        use std::io::Write;
        let _ = writeln!(log, "{line}");
        spinner.set_message(format!("{what}: {}", line.trim()));
    }
    let status = child.wait().map_err(io)?;
    let err_text = err_thread.join().unwrap_or_default();
    {
        use std::io::Write;
        let _ = writeln!(log, "{err_text}");
    }
    spinner.finish_and_clear();
    if status.success() {
        eprintln!("tacood: {what}: done");
        Ok(())
    } else {
        eprintln!("{err_text}");
        Err(PythonEnvError::Step {
            step: what.to_string(),
            venv: root.to_path_buf(),
            code: status.code(),
            log: log_path,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An ordinary folder or a file named as the environment is refused, untouched, with a
    /// message naming it; an empty folder or an existing venv may be made into one.
    #[test]
    fn only_an_empty_folder_or_a_venv_becomes_an_environment() {
        let tmp = tempfile::tempdir().unwrap();
        let plain = tmp.path().join("plain");
        std::fs::create_dir(&plain).unwrap();
        std::fs::write(plain.join("notes.txt"), "mine").unwrap();
        let e = PythonEnv::ensure_at(&plain).unwrap_err();
        assert!(matches!(e, PythonEnvError::NotAnEnvironment { .. }), "{e}");
        let msg = e.to_string();
        assert!(msg.contains(&plain.display().to_string()) && msg.contains("pyvenv.cfg"), "{msg}");
        let names: Vec<_> =
            std::fs::read_dir(&plain).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["notes.txt"], "the folder was changed");

        let file = tmp.path().join("env.txt");
        std::fs::write(&file, "x").unwrap();
        let msg = PythonEnv::ensure_at(&file).unwrap_err().to_string();
        assert!(msg.contains(&format!("{} is a file", file.display())), "{msg}");
        assert!(!tmp.path().join("env.lock").exists(), "a lock file was left beside it");

        let empty = tmp.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        assert!(may_create(&empty).is_ok() && may_create(&tmp.path().join("absent")).is_ok());
        std::fs::write(plain.join("pyvenv.cfg"), "home = /usr/bin\n").unwrap();
        assert!(may_create(&plain).is_ok());
    }
}
