//! CoSense3D meta JSON (`<out>/<scenario>.json`), converted from a native scenario folder.
//!
//! `{frame: {"agents": {id: {type, pose, time, lidar: {"0": {pose, time, time_start, filename}},
//! gt_boxes, gt_boxes_time, num_pts}}, "meta": {ego_id, ego_lidar_pose, global_bbox_time,
//! bbx_center_global, bbx_velo_global}}}`. Boxes are `[id, class, x, y, z, l, w, h, roll,
//! pitch, yaw]` in our right-handed frame (radians): `bbx_center_global` time-aligned at
//! `global_bbox_time` (= t_aligned) in the world, `gt_boxes` each agent's observed boxes in its
//! sensor frame at their own observation times (`gt_boxes_time`). Poses are `[x, y, z, roll,
//! pitch, yaw]`; `filename` points at the native PCD, relative to the meta file's folder.

use super::{atomic_write, ExportError};
use crate::frames::FrameRecord;
use crate::geometry::Box3;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn box_row(id: u32, class: &str, b: &Box3) -> Value {
    json!([id, class, b.x, b.y, b.z, b.l, b.w, b.h, 0.0, 0.0, b.yaw])
}

/// The meta of one frame; `pcd_prefix` is prepended to each agent's PCD path.
pub fn frame_meta(f: &FrameRecord, pcd_prefix: &str) -> Value {
    let mut agents = serde_json::Map::new();
    for a in &f.agents {
        let mut boxes = Vec::new();
        let mut times = Vec::new();
        let mut pts = Vec::new();
        for o in f.objects.iter().filter(|o| Some(o.id) != a.carrier) {
            for ob in o.observed.iter().filter(|ob| ob.agent == a.id && ob.num_points > 0) {
                boxes.push(box_row(o.id, o.class.as_str(), &ob.box_sensor));
                times.push(ob.time);
                pts.push(ob.num_points);
            }
        }
        agents.insert(
            a.id.clone(),
            json!({
                "type": a.kind,
                "pose": a.sensor_pose_end,
                "time": a.scan_end,
                "lidar": {"0": {"pose": a.sensor_pose_end, "time": a.scan_end, "time_start": a.scan_start, "filename": format!("{pcd_prefix}{}", a.pcd)}},
                "gt_boxes": boxes,
                "gt_boxes_time": times,
                "num_pts": pts,
            }),
        );
    }
    let scored: Vec<_> = f.objects.iter().filter(|o| !o.is_ego).collect();
    json!({
        "agents": agents,
        "meta": {
            "ego_id": f.ego,
            "ego_lidar_pose": f.ego_pose_aligned,
            "global_bbox_time": f.t_aligned,
            "bbx_center_global": scored.iter().map(|o| box_row(o.id, o.class.as_str(), &o.box_aligned)).collect::<Vec<_>>(),
            "bbx_velo_global": scored.iter().map(|o| o.velocity).collect::<Vec<_>>(),
        }
    })
}

/// One frame's time-aligned world boxes of a meta file: its key and `(id, box)` per object.
pub type GlobalBoxes = (String, Vec<(u32, Box3)>);

/// Time-aligned world boxes of every frame of a meta file, by frame key.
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

/// Convert the native scenario folder `data` into `<out>/<scenario>.json`; returns its path.
pub fn export(data: &Path, out: &Path) -> Result<PathBuf, ExportError> {
    let frames = super::read_frames(data)?;
    let name = data
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into());
    std::fs::create_dir_all(out).map_err(|e| ExportError::io(out, e))?;
    let abs_data = std::path::absolute(data).map_err(|e| ExportError::io(data, e))?;
    let abs_out = std::path::absolute(out).map_err(|e| ExportError::io(out, e))?;
    let prefix = relative(&abs_out, &abs_data);
    let mut all = serde_json::Map::new();
    for f in &frames {
        all.insert(format!("{:06}", f.frame), frame_meta(f, &prefix));
    }
    let path = out.join(format!("{name}.json"));
    let text = serde_json::to_string(&Value::Object(all)).expect("json serialises");
    atomic_write(&path, text.as_bytes()).map_err(|e| ExportError::io(&path, e))?;
    Ok(path)
}

/// `to` relative to `from` as a prefix ending in `/` (both absolute).
fn relative(from: &Path, to: &Path) -> String {
    let (f, t): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut s = String::new();
    for _ in common..f.len() {
        s.push_str("../");
    }
    for c in &t[common..] {
        s.push_str(&c.as_os_str().to_string_lossy());
        s.push('/');
    }
    s
}
