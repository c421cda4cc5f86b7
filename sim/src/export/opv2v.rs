//! The OPV2V layout as OpenCOOD reads it, converted from a native scenario folder:
//! `<out>/<scenario>/<agent>/<frame:06d>.pcd` and `<frame:06d>.yaml`.
//!
//! What OpenCOOD's `BaseDataset` and `pcd_utils.pcd_to_np` expect, and what this writes:
//! - The PCD is read by Open3D, which keeps only `x y z` and a colour field named `rgb`; OpenCOOD
//!   takes the intensity from the first colour channel. So: binary `FIELDS x y z rgb`,
//!   `TYPE F F F U`, sensor frame in CARLA axes (y mirrored), the intensity in [0, 1] packed as a
//!   grey colour (8 bits per channel: OpenCOOD yields `round(255 i) / 255`).
//! - Every agent folder holds every timestamp (OpenCOOD applies its own `COM_RANGE`): an agent
//!   that did not contribute to a frame has an empty cloud and its pose there (see `roster`).
//! - Folder names are numbers: a CAV's carrier object id, -1, -2, ... for RSUs (OpenCOOD's
//!   `int(cav_id) < 0` marks infrastructure). OpenCOOD takes the first folder in string order
//!   as the ego, moving one leading negative folder to the end; where that would not pick our
//!   ego (a second RSU, or a carrier id that sorts after another, "12" < "3"), the ego's folder
//!   is `+<carrier id>`: '+' sorts before '-' and digits, and `int()` reads the same id.
//! - `lidar_pose` (sensor) and `true_ego_pos` (carrier at ground level) are CARLA
//!   `[x, y, z, roll, yaw, pitch]` in degrees, at the end of the agent's revolution (the ego's
//!   at `t_aligned`); `ego_speed` in km/h.
//! - `vehicles`: every vehicle (car, truck, bus, motorcycle: the paper's classes) at the frame's
//!   `t_aligned` (time-aligned labels, as OPV2Vt), except the ego's carrier (never ground truth
//!   of its frames) and the agent's own; `speed` km/h. Pedestrians and bicycles are left out:
//!   OpenCOOD trains every entry of `vehicles` as a car.
//! - Extra keys OpenCOOD ignores: `timestamp` (= t_aligned), `scan_start`, `scan_end`,
//!   `contributes` (false where the cloud is empty).

use super::carla::{box_from_carla, box_to_carla, pose_to_carla, CarlaBox};
use super::roster::{self, ListedAgent};
use super::{atomic_write, ExportError};
use crate::dataset::pcd;
use crate::frames::{AgentRecord, FrameRecord};
use crate::geometry::{Box3, Pose};
use crate::scenario::AgentKind;
use crate::trajectory::ClassGroup;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Opv2vVehicle {
    #[serde(flatten)]
    pub bbox: CarlaBox,
    /// km/h.
    pub speed: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Opv2vFrame {
    pub lidar_pose: [f64; 6],
    pub true_ego_pos: [f64; 6],
    pub ego_speed: f64,
    pub vehicles: BTreeMap<i64, Opv2vVehicle>,
    pub timestamp: f64,
    pub scan_start: f64,
    pub scan_end: f64,
    pub contributes: bool,
}

/// The folder name of each agent (ids in `agents` order, the ego `ego`).
pub fn agent_folders(agents: &[AgentRecord], ego: &str) -> BTreeMap<String, String> {
    let mut rsu = 0;
    let mut names: BTreeMap<String, String> = agents
        .iter()
        .map(|a| {
            let n = match (a.kind, a.carrier) {
                (AgentKind::Cav, Some(c)) => c.to_string(),
                _ => {
                    rsu -= 1;
                    rsu.to_string()
                }
            };
            (a.id.clone(), n)
        })
        .collect();
    let folders: Vec<String> = names.values().cloned().collect();
    if let Some(e) = names.get_mut(ego) {
        if opencood_ego(&folders).as_deref() != Some(e.as_str()) {
            *e = format!("+{e}");
        }
    }
    names
}

/// The folder OpenCOOD's `BaseDataset` makes the ego: the first in string order, after moving a
/// leading negative one to the end.
pub fn opencood_ego(folders: &[String]) -> Option<String> {
    let mut sorted = folders.to_vec();
    sorted.sort();
    let negative = |s: &String| s.parse::<i64>().map(|v| v < 0).unwrap_or(false);
    if sorted.first().is_some_and(negative) {
        sorted.rotate_left(1);
    }
    sorted.into_iter().next()
}

/// The 32-bit `rgb` value OpenCOOD reads an intensity from: grey, 8 bits a channel.
pub fn pack_intensity(intensity: f32) -> u32 {
    let v = (intensity.clamp(0.0, 1.0) * 255.0).round() as u32;
    (v << 16) | (v << 8) | v
}

/// Binary PCD with `x y z rgb` (`F F F U`), y mirrored into CARLA's axes.
pub fn pcd_bytes(points: &[crate::lidar::scan::Point]) -> Vec<u8> {
    let n = points.len();
    let header = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    );
    let mut out = Vec::with_capacity(header.len() + 16 * n);
    out.extend_from_slice(header.as_bytes());
    for p in points {
        for c in [p.xyz[0], -p.xyz[1], p.xyz[2]] {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out.extend_from_slice(&pack_intensity(p.intensity).to_le_bytes());
    }
    out
}

fn carrier_pose(a: &AgentRecord, sensor: &Pose) -> Pose {
    // The mount is the sensor's pose in the carrier's ground-level box frame.
    let iso = sensor.isometry() * a.mount.isometry().inverse();
    match a.kind {
        AgentKind::Cav => Pose::from_isometry(&iso),
        AgentKind::Rsu => Pose { z: sensor.z - a.mount.z, ..*sensor },
    }
}

/// One agent's yaml for one frame.
pub fn frame_yaml(frame: &FrameRecord, agent: &ListedAgent) -> Opv2vFrame {
    let a = &agent.record;
    // The ego's boxes are ours in its frame at t_aligned (its scan end unless `scan_mid`).
    let sensor = if a.id == frame.ego { frame.ego_pose_aligned } else { a.sensor_pose_end };
    let mut vehicles = BTreeMap::new();
    let mut ego_speed = 0.0;
    for o in &frame.objects {
        let speed = 3.6 * o.velocity[0].hypot(o.velocity[1]);
        if Some(o.id) == a.carrier {
            ego_speed = speed;
            continue;
        }
        if o.is_ego || !ClassGroup::Vehicle.contains(o.class) {
            continue;
        }
        vehicles.insert(o.id as i64, Opv2vVehicle { bbox: box_to_carla(&o.box_aligned), speed });
    }
    Opv2vFrame {
        lidar_pose: pose_to_carla(&sensor),
        true_ego_pos: pose_to_carla(&carrier_pose(a, &sensor)),
        ego_speed,
        vehicles,
        timestamp: frame.t_aligned,
        scan_start: a.scan_start,
        scan_end: a.scan_end,
        contributes: agent.contributes,
    }
}

/// The boxes of an OPV2V yaml in our frame, as OpenCOOD would build them.
pub fn read_vehicles(yaml: &str) -> Result<BTreeMap<i64, Box3>, serde_norway::Error> {
    let f: Opv2vFrame = serde_norway::from_str(yaml)?;
    Ok(f.vehicles.iter().map(|(k, v)| (*k, box_from_carla(&v.bbox))).collect())
}

/// Convert the native scenario folder `data` into `<out>/<scenario>/`; returns that folder.
pub fn export(data: &Path, out: &Path) -> Result<PathBuf, ExportError> {
    let frames = super::read_frames(data)?;
    let name = data
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into());
    let dest = out.join(&name);
    let listed = roster::every_agent_every_frame(&frames, data)?;
    let Some(first) = listed.first() else { return Ok(dest) };
    let records: Vec<AgentRecord> = first.iter().map(|a| a.record.clone()).collect();
    if records[0].kind != AgentKind::Cav {
        return Err(ExportError::Format {
            path: data.join("frames.jsonl"),
            message: format!(
                "the ego `{}` is an RSU: OpenCOOD always takes a vehicle's folder as the ego; \
                 make a CAV the scenario's ego (its `ego` field) to export OPV2V",
                records[0].id
            ),
        });
    }
    let folders = agent_folders(&records, &frames[0].ego);
    for (f, agents) in frames.iter().zip(&listed) {
        for a in agents {
            let dir = dest.join(&folders[&a.record.id]);
            let points = if a.contributes {
                let src = data.join(&a.record.pcd);
                let bytes = std::fs::read(&src).map_err(|e| ExportError::io(&src, e))?;
                pcd::decode(&bytes).map_err(|e| ExportError::Format {
                    path: src.clone(),
                    message: e.to_string(),
                })?
            } else {
                Vec::new()
            };
            let pcd_path = dir.join(format!("{:06}.pcd", f.frame));
            atomic_write(&pcd_path, &pcd_bytes(&points))
                .map_err(|e| ExportError::io(&pcd_path, e))?;
            let yaml = serde_norway::to_string(&frame_yaml(f, a)).expect("yaml serialises");
            let yaml_path = dir.join(format!("{:06}.yaml", f.frame));
            atomic_write(&yaml_path, yaml.as_bytes())
                .map_err(|e| ExportError::io(&yaml_path, e))?;
        }
    }
    Ok(dest)
}
