//! Round trips through the compatibility exports: a box written and read back through each
//! format ends where it started; the OPV2V PCD is read by a real PCD reader (pcd-rs).

use super::{cosense3d, opv2v};
use crate::frames::{AgentRecord, FrameRecord, ObjectRecord, ObservedRecord};
use crate::geometry::{Box3, Pose};
use crate::lidar::scan::Point;
use crate::scenario::{AgentKind, Aligned};
use crate::trajectory::ObjectClass;

fn agent(id: &str, kind: AgentKind, carrier: Option<u32>) -> AgentRecord {
    let pose = Pose { x: 5.0, y: -3.0, z: 1.8, roll: 0.0, pitch: 0.0, yaw: 0.4 };
    AgentRecord {
        id: id.into(),
        kind,
        carrier,
        sensor: "hdl-64e".into(),
        mount: Pose { z: 1.8, ..Default::default() },
        revolution: 7,
        scan_start: 0.6,
        scan_end: 0.7,
        latency: 0.0,
        sensor_pose_start: pose,
        sensor_pose_end: pose,
        num_points: 1,
        pcd: format!("{id}/000007.pcd"),
    }
}

fn object(id: u32, b: Box3, is_ego: bool) -> ObjectRecord {
    ObjectRecord {
        id,
        name: format!("v{id}"),
        class: ObjectClass::Car,
        is_ego,
        box_aligned: b,
        box_aligned_ego: b,
        velocity: [3.0, 4.0],
        velocity_ego: [3.0, 4.0],
        observed: vec![ObservedRecord {
            agent: "cav1".into(),
            bbox: b,
            box_sensor: b,
            time: 0.65,
            velocity: [3.0, 4.0],
            num_points: 12,
        }],
    }
}

fn frame() -> FrameRecord {
    let other = Box3 { x: 20.0, y: -7.5, z: 0.75, l: 4.5, w: 1.8, h: 1.5, yaw: -2.8 };
    let ego = Box3 { x: 5.0, y: -3.0, z: 0.75, l: 4.6, w: 1.85, h: 1.5, yaw: 0.4 };
    FrameRecord {
        frame: 7,
        t_aligned: 0.7,
        aligned: Aligned::ScanEnd,
        ego: "cav1".into(),
        ego_pose_aligned: Pose { x: 5.0, y: -3.0, z: 1.8, roll: 0.0, pitch: 0.0, yaw: 0.4 },
        agents: vec![agent("cav1", AgentKind::Cav, Some(3)), agent("rsu1", AgentKind::Rsu, None)],
        objects: vec![object(3, ego, true), object(9, other, false)],
    }
}

fn close(a: &Box3, b: &Box3) -> bool {
    <[f64; 7]>::from(*a).iter().zip(<[f64; 7]>::from(*b).iter()).all(|(x, y)| (x - y).abs() < 1e-9)
}

#[test]
fn opv2v_yaml_round_trips_boxes_and_excludes_the_agents_own_carrier() {
    let f = frame();
    assert_eq!(opv2v::agent_folders(&f.agents).values().copied().collect::<Vec<_>>(), vec![3, -1]);
    let y = serde_norway::to_string(&opv2v::frame_yaml(&f, &f.agents[0])).unwrap();
    let back = opv2v::read_vehicles(&y).unwrap();
    assert_eq!(back.keys().copied().collect::<Vec<_>>(), vec![9], "{y}");
    assert!(close(&back[&9], &f.objects[1].box_aligned), "{:?}", back[&9]);
    assert!(y.contains("ego_speed: 18.0"), "5 m/s is 18 km/h: {y}");
    // The RSU carries nothing: it lists both vehicles.
    let y = serde_norway::to_string(&opv2v::frame_yaml(&f, &f.agents[1])).unwrap();
    assert_eq!(opv2v::read_vehicles(&y).unwrap().len(), 2);
}

#[test]
fn opv2v_pcd_is_read_by_a_real_pcd_reader_in_carla_axes() {
    let pts = [
        Point { xyz: [1.5, 2.25, -0.5], intensity: 0.75, t: 0.61, ring: 3, object: 9 },
        Point { xyz: [-10.0, 0.125, 1.0], intensity: 0.1, t: 0.69, ring: 60, object: 0 },
    ];
    let text = opv2v::ascii_pcd(&pts);
    let reader = pcd_rs::DynReader::from_bytes(text.as_bytes()).unwrap();
    let names: Vec<String> = reader.meta().field_defs.iter().map(|f| f.name.clone()).collect();
    assert_eq!(names, ["x", "y", "z", "intensity"]);
    let rows: Vec<pcd_rs::DynRecord> = reader.collect::<Result<_, _>>().unwrap();
    assert_eq!(rows.len(), 2);
    for (r, p) in rows.iter().zip(&pts) {
        let v: Vec<f32> = r.0.iter().map(|f| f.to_value::<f32>().unwrap()).collect();
        assert_eq!(v, vec![p.xyz[0], -p.xyz[1], p.xyz[2], p.intensity]);
    }
}

#[test]
fn cosense3d_meta_round_trips_aligned_boxes_and_keeps_local_labels() {
    let f = frame();
    let meta = cosense3d::frame_meta(&f, "../data/");
    let text = serde_json::to_string(&serde_json::json!({"000007": meta})).unwrap();
    let back = cosense3d::read_global_boxes(&text).unwrap();
    assert_eq!(back.len(), 1);
    let (id, b) = back[0].1[0];
    assert_eq!((back[0].1.len(), id), (1, 9), "the ego's carrier is not a global box");
    assert!(close(&b, &f.objects[1].box_aligned));
    assert_eq!(meta["meta"]["global_bbox_time"], 0.7);
    assert_eq!(meta["agents"]["cav1"]["lidar"]["0"]["filename"], "../data/cav1/000007.pcd");
    // cav1's own carrier is not among its labels; the other car is, at its observation time.
    assert_eq!(meta["agents"]["cav1"]["gt_boxes"].as_array().unwrap().len(), 1);
    assert_eq!(meta["agents"]["cav1"]["gt_boxes_time"][0], 0.65);
}
