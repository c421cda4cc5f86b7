//! The fixed scene of `tacood bench lidar` and what it measures: seven HDL-64E on the default
//! intersection (its CAVs and four corner poles), meshes, moving SUMO traffic; plus an export
//! of one frozen instant (triangles and rays) for an external ray caster to cast the same rays.

use super::preset::SensorSpec;
use super::rig::{Mounting, SensorRig};
use super::scan::Scan;
use crate::geometry::{Box3, Pose};
use crate::scenario::{AgentKind, Scenario, SensorOverrides, SensorPreset, Timing};
use crate::trajectory::TrajectoryStore;
use crate::world::{Shape, World};
use std::io::Write;
use std::path::Path;

pub struct BenchScene {
    pub world: World,
    pub store: TrajectoryStore,
    pub rigs: Vec<SensorRig>,
    /// The revolution every rig casts; all rigs share phase 0, so it starts at `instant`.
    pub revolution: i64,
    pub instant: f64,
    /// The caster build every cast uses (`Isa::best()` unless set).
    pub isa: super::caster::Isa,
}

/// Poles at the four corners of the junction at the origin.
const POLE_CORNERS: [[f64; 2]; 4] = [[12.0, -12.0], [12.0, 12.0], [-12.0, 12.0], [-12.0, -12.0]];

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("bench scene: {0}")]
    Scene(String),
    #[error(transparent)]
    Cast(#[from] super::CastError),
}

impl BenchScene {
    /// Every CAV of `sc` present around `t` and the four poles, all HDL-64E, phase 0.
    pub fn new(
        sc: &Scenario,
        store: TrajectoryStore,
        world: World,
        t: f64,
    ) -> Result<BenchScene, BenchError> {
        let spec = SensorSpec::preset(SensorPreset::Hdl64e)
            .with_overrides(&SensorOverrides::default())
            .expect("preset is valid");
        let revolution = (t * spec.frequency).round() as i64;
        let mut rigs = Vec::new();
        for a in sc.agents.iter().filter(|a| a.kind == AgentKind::Cav) {
            let Some(id) = a.vehicle.as_deref().and_then(|v| store.id_of(v)) else { continue };
            rigs.push(SensorRig {
                agent: a.id.clone(),
                kind: AgentKind::Cav,
                index: rigs.len(),
                spec: spec.clone(),
                mount: a.mount,
                mounting: Mounting::Carrier(id),
                phase: 0.0,
            });
        }
        for (i, c) in POLE_CORNERS.iter().enumerate() {
            let pose = Pose { x: c[0], y: c[1], z: 5.0, ..Default::default() };
            rigs.push(SensorRig {
                agent: format!("pole{}", i + 1),
                kind: AgentKind::Rsu,
                index: rigs.len(),
                spec: spec.clone(),
                mount: Pose { z: 5.0, ..Default::default() },
                mounting: Mounting::Fixed(pose),
                phase: 0.0,
            });
        }
        rigs.retain(|r| r.present_during(&store, revolution));
        if rigs.len() < 5 {
            return Err(BenchError::Scene(format!(
                "only {} sensors present at t = {t}",
                rigs.len()
            )));
        }
        let instant = rigs[0].revolution_start(revolution);
        Ok(BenchScene { world, store, rigs, revolution, instant, isa: super::caster::Isa::best() })
    }

    pub fn rays(&self) -> u64 {
        self.rigs.iter().map(|r| r.spec.azimuth_steps as u64 * r.spec.channels() as u64).sum()
    }

    /// One revolution of every rig.
    pub fn cast_all(&self, timing: Timing) -> Result<Vec<Scan>, BenchError> {
        self.recast_all(timing, Vec::new())
    }

    /// `cast_all` into the point buffers of `previous` scans (as a pipeline that hands its
    /// finished scans back would): their memory is reused, no fresh pages are faulted in.
    pub fn recast_all(&self, timing: Timing, previous: Vec<Scan>) -> Result<Vec<Scan>, BenchError> {
        use rayon::prelude::*;
        let mut spare: Vec<Vec<super::scan::Point>> =
            previous.into_iter().map(|s| s.points).collect();
        spare.resize_with(self.rigs.len(), Vec::new);
        self.rigs
            .par_iter()
            .zip(spare)
            .map(|(r, buffer)| {
                let scene = super::scene::RevolutionScene::new(
                    &self.world,
                    &self.store,
                    r,
                    self.revolution,
                );
                Ok(super::caster::cast_with(
                    self.isa,
                    &scene,
                    r,
                    self.revolution,
                    timing,
                    0,
                    buffer,
                )?)
            })
            .collect()
    }

    /// The frozen instant for an external caster: `triangles.bin` (f32 x,y,z of 3 vertices per
    /// triangle), `owners.bin` (i32 object id per triangle, 0 static), `rays_<i>.bin` (f32 origin
    /// and unit direction per ray, in our firing order) and `meta.json` (per rig: carrier id).
    pub fn export_instant(&self, dir: &Path) -> std::io::Result<usize> {
        let mut tris: Vec<[[f32; 3]; 3]> = Vec::new();
        let mut owners: Vec<i32> = Vec::new();
        let g = self.world.ground_z as f32;
        let e = 2000.0f32;
        let gq = [[-e, -e, g], [e, -e, g], [e, e, g], [-e, e, g]];
        tris.extend([[gq[0], gq[1], gq[2]], [gq[0], gq[2], gq[3]]]);
        owners.extend([0, 0]);
        for s in &self.world.statics {
            push_shape(&s.shape, &s.bbox, 0, &mut tris, &mut owners);
        }
        for (info, st) in self.store.objects_at(self.instant) {
            push_shape(
                &self.world.shape_of(info),
                &st.bbox,
                info.id as i32,
                &mut tris,
                &mut owners,
            );
        }
        let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("triangles.bin"))?);
        for t in &tris {
            for v in t {
                for c in v {
                    f.write_all(&c.to_le_bytes())?;
                }
            }
        }
        f.flush()?;
        std::fs::write(
            dir.join("owners.bin"),
            owners.iter().flat_map(|o| o.to_le_bytes()).collect::<Vec<u8>>(),
        )?;
        let mut meta = Vec::new();
        for (i, r) in self.rigs.iter().enumerate() {
            let pose = r.pose_at(&self.store, self.instant).map_err(std::io::Error::other)?;
            let iso = pose.isometry();
            let mut f =
                std::io::BufWriter::new(std::fs::File::create(dir.join(format!("rays_{i}.bin")))?);
            for j in 0..r.spec.azimuth_steps {
                let az = r.spec.column_azimuth(j);
                for ring in 0..r.spec.channels() {
                    let d = iso.rotation * nalgebra::Vector3::from(r.spec.beam_direction(ring, az));
                    for c in [pose.x, pose.y, pose.z, d.x, d.y, d.z] {
                        f.write_all(&(c as f32).to_le_bytes())?;
                    }
                }
            }
            f.flush()?;
            meta.push(serde_json::json!({"agent": r.agent, "carrier": r.carrier().map_or(-1, |c| c as i64),
                "columns": r.spec.azimuth_steps, "channels": r.spec.channels(), "min_range": r.spec.min_range, "max_range": r.spec.max_range}));
        }
        std::fs::write(
            dir.join("meta.json"),
            serde_json::to_vec(&meta).map_err(std::io::Error::other)?,
        )?;
        Ok(tris.len())
    }
}

/// The triangles of `shape` placed at `b`.
fn push_shape(
    shape: &Shape,
    b: &Box3,
    owner: i32,
    tris: &mut Vec<[[f32; 3]; 3]>,
    owners: &mut Vec<i32>,
) {
    let Shape::Mesh(m) = shape else { return push_box(b, owner, tris, owners) };
    let (s, c) = b.yaw.sin_cos();
    let vs = m.mesh.vertices();
    for t in m.mesh.indices() {
        tris.push(t.map(|i| {
            let v = vs[i as usize];
            let (x, y, z) = (v.x as f64 * b.l, v.y as f64 * b.w, v.z as f64 * b.h);
            [(b.x + c * x - s * y) as f32, (b.y + s * x + c * y) as f32, (b.z + z) as f32]
        }));
        owners.push(owner);
    }
}

fn push_box(b: &Box3, owner: i32, tris: &mut Vec<[[f32; 3]; 3]>, owners: &mut Vec<i32>) {
    let (s, c) = b.yaw.sin_cos();
    let corner = |i: usize| {
        let (x, y, z) = (
            if i & 1 == 1 { b.l / 2.0 } else { -b.l / 2.0 },
            if i & 2 == 2 { b.w / 2.0 } else { -b.w / 2.0 },
            if i & 4 == 4 { b.h / 2.0 } else { -b.h / 2.0 },
        );
        [(b.x + c * x - s * y) as f32, (b.y + s * x + c * y) as f32, (b.z + z) as f32]
    };
    // The six faces as corner-index quads.
    for q in [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]] {
        tris.push([corner(q[0]), corner(q[1]), corner(q[2])]);
        tris.push([corner(q[0]), corner(q[2]), corner(q[3])]);
        owners.extend([owner, owner]);
    }
}

/// Per-ray range of a frozen scan in our firing order (NaN where no return), for comparison
/// with an external caster. Needs noise and dropout off to be a pure geometric answer.
pub fn ranges(scan: &Scan, rig: &SensorRig) -> Vec<f32> {
    let n = rig.spec.channels();
    let mut out = vec![f32::NAN; rig.spec.azimuth_steps as usize * n];
    let dt = 1.0 / (rig.spec.azimuth_steps as f64 * rig.spec.frequency);
    for p in &scan.points {
        let j = ((p.t - scan.scan_start) / dt).round() as usize;
        let r = (p.xyz[0].powi(2) + p.xyz[1].powi(2) + p.xyz[2].powi(2)).sqrt();
        out[j * n + p.ring as usize] = r;
    }
    out
}

/// Measured figures of one bench run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    pub sensors: usize,
    pub rays_per_revolution_set: u64,
    pub triangles: usize,
    pub threads: usize,
    /// Our caster, exact timing (each column at its own time, moving traffic), rays/s.
    pub exact_single: f64,
    pub exact_all: f64,
    /// Our caster on the frozen instant (the rays Open3D casts), rays/s.
    pub frozen_single: f64,
    pub frozen_all: f64,
    pub open3d_version: String,
    pub open3d_single: f64,
    pub open3d_all: f64,
    pub open3d_build_seconds: f64,
    /// Fraction of rays where Open3D and we agree (both miss, or hit within 1 cm).
    pub agreement: f64,
}

/// The Open3D side, compiled in so the bench runs from any directory.
const OPEN3D_SCRIPT: &str = include_str!("open3d_raycast.py");
pub const OPEN3D_PACKAGES: [&str; 2] = ["open3d-cpu==0.20.0", "numpy"];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

impl BenchScene {
    /// Median rays/s over `reps` casts of every rig (after one warm-up), on `threads` threads.
    /// Each cast reuses the point buffers of the one before (as `generate` does).
    pub fn rays_per_second(
        &self,
        timing: Timing,
        threads: usize,
        reps: usize,
    ) -> Result<f64, BenchError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| BenchError::Scene(e.to_string()))?;
        pool.install(|| {
            let mut scans = self.cast_all(timing)?;
            let mut secs = Vec::new();
            for _ in 0..reps.max(1) {
                let t = std::time::Instant::now();
                scans = std::hint::black_box(self.recast_all(timing, scans)?);
                secs.push(t.elapsed().as_secs_f64());
            }
            Ok(self.rays() as f64 / median(secs))
        })
    }

    /// Time ours and Open3D on the same rays and triangles; `python` has open3d and numpy.
    pub fn compare_open3d(
        &mut self,
        python: &Path,
        threads: usize,
        reps: usize,
    ) -> Result<Report, BenchError> {
        let io = |e: std::io::Error| BenchError::Scene(e.to_string());
        let exact_single = self.rays_per_second(Timing::Exact, 1, reps)?;
        let exact_all = self.rays_per_second(Timing::Exact, threads, reps)?;
        for r in &mut self.rigs {
            r.spec.range_noise = 0.0;
            r.spec.dropout = 0.0;
        }
        let frozen_single = self.rays_per_second(Timing::Frozen, 1, reps)?;
        let frozen_all = self.rays_per_second(Timing::Frozen, threads, reps)?;
        // Removed on every exit path (an error on the way included).
        let work = crate::cleanup::temp_folder("bench-lidar").map_err(io)?;
        let dir = work.path().to_path_buf();
        let triangles = self.export_instant(&dir).map_err(io)?;
        for (i, scan) in self.cast_all(Timing::Frozen)?.iter().enumerate() {
            let r = ranges(scan, &self.rigs[i]);
            std::fs::write(
                dir.join(format!("ours_{i}.bin")),
                r.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>(),
            )
            .map_err(io)?;
        }
        let script = dir.join("open3d_raycast.py");
        std::fs::write(&script, OPEN3D_SCRIPT).map_err(io)?;
        let run = |n: usize| -> Result<serde_json::Value, BenchError> {
            let out = std::process::Command::new(python)
                .arg(&script)
                .arg(&dir)
                .arg(reps.max(1).to_string())
                .arg(n.to_string())
                .output()
                .map_err(io)?;
            if !out.status.success() {
                return Err(BenchError::Scene(format!(
                    "the Open3D script failed:\n{}",
                    String::from_utf8_lossy(&out.stderr)
                )));
            }
            serde_json::from_slice(&out.stdout)
                .map_err(|e| BenchError::Scene(format!("Open3D output: {e}")))
        };
        let rate = |v: &serde_json::Value| {
            let s = v["sensors"].as_array().cloned().unwrap_or_default();
            let rays: f64 = s.iter().map(|x| x["rays"].as_f64().unwrap_or(0.0)).sum();
            let secs: f64 = s.iter().map(|x| x["seconds"].as_f64().unwrap_or(f64::NAN)).sum();
            rays / secs
        };
        let single = run(1)?;
        let all = run(threads)?;
        let sensors = all["sensors"].as_array().cloned().unwrap_or_default();
        let agreement = sensors
            .iter()
            .map(|x| x["agree"].as_f64().unwrap_or(0.0) * x["rays"].as_f64().unwrap_or(0.0))
            .sum::<f64>()
            / sensors.iter().map(|x| x["rays"].as_f64().unwrap_or(0.0)).sum::<f64>();
        drop(work);
        Ok(Report {
            sensors: self.rigs.len(),
            rays_per_revolution_set: self.rays(),
            triangles,
            threads,
            exact_single,
            exact_all,
            frozen_single,
            frozen_all,
            open3d_version: all["open3d"].as_str().unwrap_or("?").to_string(),
            open3d_single: rate(&single),
            open3d_all: rate(&all),
            open3d_build_seconds: sensors
                .iter()
                .map(|x| x["build_seconds"].as_f64().unwrap_or(0.0))
                .sum(),
            agreement,
        })
    }
}
