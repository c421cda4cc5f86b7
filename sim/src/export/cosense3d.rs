//! CoSense3D meta JSON (`<out>/<scenario>.json`) and point clouds
//! (`<out>/<scenario>/<agent>/<frame:06d>.pcd`), converted from a native scenario folder, as
//! CoSense3D's `TemporalCosenseDataset` with its OPV2Vt config and its `LoadLidarPoints` /
//! `LoadAnnotations` pipeline read them, with `data_path` = `meta_path` = `<out>`.
//!
//! `{frame: {"agents": {id: {type, pose, time, lidar: {"0": {pose, time, time_start, filename}},
//! gt_boxes, gt_boxes_time, num_pts, contributes}}, "meta": {ego_id, ego_lidar_pose,
//! global_bbox_time, bbx_center_global, bbx_velo_global}}}`, our right-handed frame, metres,
//! radians, poses `[x, y, z, roll, pitch, yaw]` (R = Rz Ry Rx, as their `pose_to_transformation`).
//! - Boxes are `[id, class, x, y, z, l, w, h, roll, pitch, yaw]`, `class` an integer id of their
//!   `CenterPoints` benchmark (0 car, 1 truck, 2 bus, 3 motorcycle); vehicles only (the paper's
//!   classes: the OPV2Vt pipeline is class-agnostic and would train anything listed as a car).
//! - `bbx_center_global`: every vehicle but the ego's carrier at `t_aligned`, in the ego's LiDAR
//!   frame at `t_aligned` (= the ego's `lidar.0.pose`; StreamLTS applies only an identity
//!   transform to them), as their converters write it. `global_bbox_time`: one `t_aligned` per box.
//! - `bbx_velo_global`: `[vx, vy]` in the same ego frame, in km/h: the loader divides by 3.6 and
//!   so yields our m/s.
//! - `gt_boxes`: each agent's observed vehicles (with points) in its sensor frame at their own
//!   observation times (`gt_boxes_time`), `num_pts` their point counts; no `velos`, so the
//!   loader yields zero local velocities.
//! - The point clouds are binary PCD `x y z intensity timestamp` (F4 F4 F4 F4 F8), sensor frame,
//!   `timestamp` each point's absolute firing time (s): the loader's per-point `time`.
//! - Every agent is listed in every frame (see `roster`): their sequence loader keeps a
//!   sequence's first-frame agents for the whole sequence. A non-contributing agent has
//!   `contributes: false` and an empty cloud, an empty `<frame>.bin` (their PCD reader refuses
//!   zero points, their `.bin` branch yields none); their `com_range` decides whether it is used.
//! - A frame with no vehicle is left out: the loader indexes `global_bbox_time[0]` and the
//!   columns of `bbx_center_global`, which an empty frame does not have.

use super::roster::{self, ListedAgent};
use super::{atomic_write, ExportError};
use crate::dataset::pcd;
use crate::frames::FrameRecord;
use crate::geometry::Box3;
use crate::lidar::scan::Point;
use crate::trajectory::ObjectClass;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// CoSense3D's integer class id (its `CenterPoints` benchmark), None for the classes left out.
pub fn class_id(class: ObjectClass) -> Option<u32> {
    match class {
        ObjectClass::Car => Some(0),
        ObjectClass::Truck => Some(1),
        ObjectClass::Bus => Some(2),
        ObjectClass::Motorcycle => Some(3),
        ObjectClass::Bicycle | ObjectClass::Pedestrian => None,
    }
}

fn box_row(id: u32, class: u32, b: &Box3) -> Value {
    json!([id, class, b.x, b.y, b.z, b.l, b.w, b.h, 0.0, 0.0, b.yaw])
}

/// The cloud of an agent's frame, relative to the meta file's folder: a PCD, or where the agent
/// did not contribute an empty `.bin` (their PCD reader refuses a cloud of zero points; their
/// `.bin` branch reads an empty file as no points).
pub fn cloud_name(
    scenario: &str,
    agent: &str,
    frame: crate::frames::FrameId,
    contributes: bool,
) -> String {
    let ext = if contributes { "pcd" } else { "bin" };
    format!("{scenario}/{agent}/{frame:06}.{ext}")
}

/// Binary PCD with `x y z intensity timestamp` (F4 F4 F4 F4 F8), sensor frame.
pub fn pcd_bytes(points: &[Point]) -> Vec<u8> {
    let n = points.len();
    let header = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity timestamp\nSIZE 4 4 4 4 8\nTYPE F F F F F\nCOUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    );
    let mut out = Vec::with_capacity(header.len() + 24 * n);
    out.extend_from_slice(header.as_bytes());
    for p in points {
        for c in [p.xyz[0], p.xyz[1], p.xyz[2], p.intensity] {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out.extend_from_slice(&p.t.to_le_bytes());
    }
    out
}

/// The meta of one frame (every agent in `agents`), None where it has no vehicle.
pub fn frame_meta(f: &FrameRecord, agents: &[ListedAgent], scenario: &str) -> Option<Value> {
    let vehicles: Vec<_> = f
        .objects
        .iter()
        .filter(|o| !o.is_ego)
        .filter_map(|o| class_id(o.class).map(|c| (o, c)))
        .collect();
    if vehicles.is_empty() {
        return None;
    }
    let mut out = serde_json::Map::new();
    for la in agents {
        let a = &la.record;
        let pose = if a.id == f.ego { f.ego_pose_aligned } else { a.sensor_pose_end };
        let (mut boxes, mut times, mut pts) = (Vec::new(), Vec::new(), Vec::new());
        for (o, c) in vehicles.iter().filter(|(o, _)| Some(o.id) != a.carrier) {
            for ob in o.observed.iter().filter(|ob| ob.agent == a.id && ob.num_points > 0) {
                boxes.push(box_row(o.id, *c, &ob.box_sensor));
                times.push(ob.time);
                pts.push(ob.num_points);
            }
        }
        out.insert(
            a.id.clone(),
            json!({
                "type": a.kind,
                "pose": pose,
                "time": a.scan_end,
                "lidar": {"0": {"pose": pose, "time": a.scan_end, "time_start": a.scan_start,
                                "filename": cloud_name(scenario, &a.id, f.frame, la.contributes)}},
                "gt_boxes": boxes,
                "gt_boxes_time": times,
                "num_pts": pts,
                "contributes": la.contributes,
            }),
        );
    }
    Some(json!({
        "agents": out,
        "meta": {
            "ego_id": f.ego,
            "ego_lidar_pose": f.ego_pose_aligned,
            "global_bbox_time": vec![f.t_aligned; vehicles.len()],
            "bbx_center_global": vehicles.iter().map(|(o, c)| box_row(o.id, *c, &o.box_aligned_ego)).collect::<Vec<_>>(),
            "bbx_velo_global": vehicles.iter().map(|(o, _)| [3.6 * o.velocity_ego[0], 3.6 * o.velocity_ego[1]]).collect::<Vec<_>>(),
        }
    }))
}

/// One frame's time-aligned boxes of a meta file (ego frame): its key and `(id, box)` per object.
pub type GlobalBoxes = (String, Vec<(u32, Box3)>);

/// Time-aligned boxes (ego frame at `t_aligned`) of every frame of a meta file, by frame key.
pub fn read_global_boxes(text: &str) -> Result<Vec<GlobalBoxes>, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let frames = v.as_object().ok_or("expected an object of frames")?;
    frames
        .iter()
        .map(|(k, f)| {
            let rows = f["meta"]["bbx_center_global"]
                .as_array()
                .ok_or(format!("frame {k}: no meta.bbx_center_global"))?;
            let boxes = rows
                .iter()
                .map(|r| {
                    let n = |i: usize| {
                        r[i].as_f64().ok_or(format!("frame {k}: box field {i} is not a number"))
                    };
                    Ok((
                        n(0)? as u32,
                        Box3 {
                            x: n(2)?,
                            y: n(3)?,
                            z: n(4)?,
                            l: n(5)?,
                            w: n(6)?,
                            h: n(7)?,
                            yaw: n(10)?,
                        },
                    ))
                })
                .collect::<Result<Vec<_>, String>>()?;
            Ok((k.clone(), boxes))
        })
        .collect()
}

/// Convert the native scenario folder `data` into `<out>/<scenario>.json` and
/// `<out>/<scenario>/`; returns the meta file's path.
pub fn export(data: &Path, out: &Path) -> Result<PathBuf, ExportError> {
    let frames = super::read_frames(data)?;
    let name = data
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into());
    let listed = roster::every_agent_every_frame(&frames, data)?;
    let mut all = serde_json::Map::new();
    for (f, agents) in frames.iter().zip(&listed) {
        let Some(meta) = frame_meta(f, agents, &name) else { continue };
        for a in agents {
            let path = out.join(cloud_name(&name, &a.record.id, f.frame, a.contributes));
            let bytes = if a.contributes {
                let src = data.join(&a.record.pcd);
                let bytes = std::fs::read(&src).map_err(|e| ExportError::io(&src, e))?;
                let points = pcd::decode(&bytes).map_err(|e| ExportError::Format {
                    path: src.clone(),
                    message: e.to_string(),
                })?;
                pcd_bytes(&points)
            } else {
                Vec::new()
            };
            atomic_write(&path, &bytes).map_err(|e| ExportError::io(&path, e))?;
        }
        all.insert(format!("{:06}", f.frame), meta);
    }
    let path = out.join(format!("{name}.json"));
    let text = serde_json::to_string(&Value::Object(all)).expect("json serialises");
    atomic_write(&path, text.as_bytes()).map_err(|e| ExportError::io(&path, e))?;
    Ok(path)
}
