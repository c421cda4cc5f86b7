//! The OPV2V layout as OpenCOOD reads it, converted from a native scenario folder:
//! `<out>/<scenario>/<agent_id>/<frame:06d>.pcd` (ASCII `x y z intensity`, sensor frame, CARLA
//! axes) and `<frame:06d>.yaml` (`lidar_pose`, `true_ego_pos`, `ego_speed` (km/h), `vehicles`).
//!
//! Agent folders are numeric, as OpenCOOD parses them: a CAV's carrier object id, and -1, -2, ...
//! for RSUs (the V2XSet convention). `vehicles` holds every other object's box at the frame's
//! `t_aligned` (time-aligned labels, as OPV2Vt); `timestamp`, `scan_start` and `scan_end` are
//! extra keys OpenCOOD ignores.

use super::carla::{box_from_carla, box_to_carla, pose_to_carla, CarlaBox};
use super::{atomic_write, ExportError};
use crate::dataset::pcd;
use crate::frames::{AgentRecord, FrameRecord};
use crate::geometry::{Box3, Pose};
use crate::scenario::AgentKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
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
}

/// The numeric folder name of each agent.
pub fn agent_folders(agents: &[AgentRecord]) -> BTreeMap<String, i64> {
    let mut rsu = 0;
    agents
        .iter()
        .map(|a| {
            let n = match (a.kind, a.carrier) {
                (AgentKind::Cav, Some(c)) => c as i64,
                _ => {
                    rsu -= 1;
                    rsu
                }
            };
            (a.id.clone(), n)
        })
        .collect()
}

/// ASCII PCD with `x y z intensity`, y mirrored into CARLA's axes.
pub fn ascii_pcd(points: &[crate::lidar::scan::Point]) -> String {
    let n = points.len();
    let mut s = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n"
    );
    for p in points {
        writeln!(s, "{} {} {} {}", p.xyz[0], -p.xyz[1], p.xyz[2], p.intensity).unwrap();
    }
    s
}

fn carrier_pose(a: &AgentRecord) -> Pose {
    // The mount is the sensor's pose in the carrier's ground-level box frame.
    let iso = a.sensor_pose_end.isometry() * a.mount.isometry().inverse();
    match a.kind {
        AgentKind::Cav => Pose::from_isometry(&iso),
        AgentKind::Rsu => Pose { z: a.sensor_pose_end.z - a.mount.z, ..a.sensor_pose_end },
    }
}

/// One agent's yaml for one frame.
pub fn frame_yaml(frame: &FrameRecord, agent: &AgentRecord) -> Opv2vFrame {
    let mut vehicles = BTreeMap::new();
    let mut ego_speed = 0.0;
    for o in &frame.objects {
        let speed = 3.6 * o.velocity[0].hypot(o.velocity[1]);
        if Some(o.id) == agent.carrier {
            ego_speed = speed;
            continue;
        }
        vehicles.insert(o.id as i64, Opv2vVehicle { bbox: box_to_carla(&o.box_aligned), speed });
    }
    Opv2vFrame {
        lidar_pose: pose_to_carla(&agent.sensor_pose_end),
        true_ego_pos: pose_to_carla(&carrier_pose(agent)),
        ego_speed,
        vehicles,
        timestamp: frame.t_aligned,
        scan_start: agent.scan_start,
        scan_end: agent.scan_end,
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
    for f in &frames {
        let folders = agent_folders(&f.agents);
        for a in &f.agents {
            let dir = dest.join(folders[&a.id].to_string());
            let src = data.join(&a.pcd);
            let bytes = std::fs::read(&src).map_err(|e| ExportError::io(&src, e))?;
            let points = pcd::decode(&bytes)
                .map_err(|e| ExportError::Format { path: src.clone(), message: e.to_string() })?;
            let pcd_path = dir.join(format!("{:06}.pcd", f.frame));
            atomic_write(&pcd_path, ascii_pcd(&points).as_bytes())
                .map_err(|e| ExportError::io(&pcd_path, e))?;
            let yaml = serde_norway::to_string(&frame_yaml(f, a)).expect("yaml serialises");
            let yaml_path = dir.join(format!("{:06}.yaml", f.frame));
            atomic_write(&yaml_path, yaml.as_bytes())
                .map_err(|e| ExportError::io(&yaml_path, e))?;
        }
    }
    Ok(dest)
}
