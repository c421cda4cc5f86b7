//! The compatibility exports read the way their loaders read them: OpenCOOD (`BaseDataset`'s
//! folder order and key accesses, Open3D's PCD reader feeding `pcd_utils.pcd_to_np`) and
//! CoSense3D (`LoadLidarPoints` / `LoadAnnotations`), and round trips back to our boxes.

use super::roster::{self, ListedAgent};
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

fn object(id: u32, class: ObjectClass, b: Box3, is_ego: bool) -> ObjectRecord {
    // The ego frame differs from the world one, so a box in the wrong frame shows.
    let in_ego = Box3 { x: b.x - 5.0, y: b.y + 3.0, yaw: b.yaw - 0.4, ..b };
    ObjectRecord {
        id,
        name: format!("v{id}"),
        class,
        is_ego,
        box_aligned: b,
        box_aligned_ego: in_ego,
        velocity: [3.0, 4.0],
        velocity_ego: [4.0, 3.0],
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
    let walker = Box3 { x: 8.0, y: 2.0, z: 0.9, l: 0.5, w: 0.5, h: 1.8, yaw: 1.0 };
    let truck = Box3 { x: -15.0, y: 4.0, z: 1.5, l: 8.0, w: 2.5, h: 3.0, yaw: 0.1 };
    FrameRecord {
        frame: 7,
        t_aligned: 0.7,
        aligned: Aligned::ScanEnd,
        ego: "cav1".into(),
        ego_pose_aligned: Pose { x: 5.0, y: -3.0, z: 1.8, roll: 0.0, pitch: 0.0, yaw: 0.4 },
        agents: vec![
            agent("cav1", AgentKind::Cav, Some(3)),
            agent("cav2", AgentKind::Cav, Some(12)),
            agent("rsu1", AgentKind::Rsu, None),
        ],
        objects: vec![
            object(3, ObjectClass::Car, ego, true),
            object(9, ObjectClass::Car, other, false),
            object(12, ObjectClass::Truck, truck, false),
            object(20, ObjectClass::Pedestrian, walker, false),
        ],
    }
}

fn listed(f: &FrameRecord) -> Vec<ListedAgent> {
    f.agents.iter().map(|a| ListedAgent { record: a.clone(), contributes: true }).collect()
}

fn close(a: &Box3, b: &Box3) -> bool {
    <[f64; 7]>::from(*a).iter().zip(<[f64; 7]>::from(*b).iter()).all(|(x, y)| (x - y).abs() < 1e-9)
}

fn points() -> Vec<Point> {
    vec![
        Point { xyz: [1.5, 2.25, -0.5], intensity: 0.75, t: 10.61, ring: 3, object: 9 },
        Point { xyz: [-10.0, 0.125, 1.0], intensity: 0.1, t: 10.69, ring: 60, object: 0 },
        Point { xyz: [3.0, -4.0, 0.5], intensity: 1.0, t: 10.7, ring: 1, object: 0 },
    ]
}

/// A PCD's header as PCD readers parse it: `(fields, sizes, types, points, data offset)`.
fn header(bytes: &[u8]) -> (Vec<String>, Vec<usize>, Vec<String>, usize, usize) {
    let end = bytes.windows(12).position(|w| w == b"DATA binary\n").expect("binary PCD") + 12;
    let text = std::str::from_utf8(&bytes[..end]).unwrap();
    let line = |key: &str| -> Vec<String> {
        let l = text.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("{key}"));
        l.split_whitespace().skip(1).map(String::from).collect()
    };
    let sizes = line("SIZE").iter().map(|s| s.parse().unwrap()).collect();
    (line("FIELDS"), sizes, line("TYPE"), line("POINTS")[0].parse().unwrap(), end)
}

/// Open3D's reading of a 4-byte `rgb` field (FilePCD.cpp `UnpackBinaryPCDColor`): the bytes
/// in BGR order, each /255; OpenCOOD's intensity is the first channel (red, byte 2).
fn open3d_red(rgb: [u8; 4]) -> f64 {
    rgb[2] as f64 / 255.0
}

#[test]
fn opv2v_pcd_is_x_y_z_rgb_and_the_intensity_is_the_first_colour_channel() {
    let pts = points();
    let bytes = opv2v::pcd_bytes(&pts);
    let (fields, sizes, types, n, start) = header(&bytes);
    // Open3D keeps x, y, z and a colour named `rgb`/`rgba` only; `intensity` is dropped.
    assert_eq!(fields, ["x", "y", "z", "rgb"]);
    assert_eq!(types, ["F", "F", "F", "U"]);
    assert_eq!(sizes, [4, 4, 4, 4]);
    assert_eq!(n, pts.len());
    assert_eq!(bytes.len() - start, 16 * n);
    for (i, p) in pts.iter().enumerate() {
        let r = &bytes[start + 16 * i..start + 16 * (i + 1)];
        let f = |k: usize| f32::from_le_bytes(r[4 * k..4 * k + 4].try_into().unwrap());
        assert_eq!([f(0), f(1), f(2)], [p.xyz[0], -p.xyz[1], p.xyz[2]], "CARLA axes");
        let red = open3d_red(r[12..16].try_into().unwrap());
        assert!((red - p.intensity as f64).abs() <= 0.5 / 255.0 + 1e-7, "{red} vs {}", p.intensity);
    }
    // A real PCD reader agrees on the layout.
    let reader = pcd_rs::DynReader::from_bytes(&bytes).unwrap();
    let rows: Vec<pcd_rs::DynRecord> = reader.collect::<Result<_, _>>().unwrap();
    assert_eq!(rows.len(), pts.len());
}

/// `open3d.io.read_point_cloud` itself, where the test's Python env has Open3D
/// (`TACOOD_OPEN3D_PYTHON`, else the product's environment: `TACOOD_PYTHON_ENV` or the
/// workspace's `.venv`, never created here); skipped cleanly without it.
#[test]
fn opv2v_pcd_through_open3d_where_installed() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let python =
        std::env::var_os("TACOOD_OPEN3D_PYTHON").map(std::path::PathBuf::from).or_else(|| {
            let env = std::env::var_os("TACOOD_PYTHON_ENV")
                .map(std::path::PathBuf::from)
                .unwrap_or_else(|| root.join(".venv"));
            Some(env.join("bin/python")).filter(|p| p.is_file())
        });
    let Some(python) = python else {
        println!("SKIPPED: no Python environment with open3d");
        return;
    };
    let has = std::process::Command::new(&python).args(["-c", "import open3d"]).output();
    if !has.is_ok_and(|o| o.status.success()) {
        println!("SKIPPED: open3d is not importable by {}", python.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("000007.pcd");
    let pts = points();
    std::fs::write(&path, opv2v::pcd_bytes(&pts)).unwrap();
    // What OpenCOOD's pcd_to_np does: points, then the first colour channel as intensity.
    let script = "import sys, numpy as np, open3d as o3d\n\
        p = o3d.io.read_point_cloud(sys.argv[1])\n\
        a = np.hstack((np.asarray(p.points), np.asarray(p.colors)[:, :1]))\n\
        print(a.shape[0], a.shape[1])\n\
        [print(*r) for r in a.tolist()]";
    let out = std::process::Command::new(&python)
        .args(["-c", script, path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(format!("{} 4", pts.len()).as_str()));
    for (l, p) in lines.zip(&pts) {
        let v: Vec<f64> = l.split_whitespace().map(|s| s.parse().unwrap()).collect();
        let want = [p.xyz[0] as f64, -p.xyz[1] as f64, p.xyz[2] as f64];
        for k in 0..3 {
            assert!((v[k] - want[k]).abs() < 1e-6, "{v:?} vs {want:?}");
        }
        assert!((v[3] - p.intensity as f64).abs() <= 0.5 / 255.0 + 1e-7, "{v:?}");
    }
}

#[test]
fn opv2v_yaml_lists_vehicles_only_and_neither_the_ego_nor_the_agents_own_carrier() {
    let f = frame();
    let agents = listed(&f);
    let y = serde_norway::to_string(&opv2v::frame_yaml(&f, &agents[0])).unwrap();
    // OpenCOOD's key accesses: lidar_pose (6), vehicles with location/center/extent/angle.
    let v: serde_norway::Value = serde_norway::from_str(&y).unwrap();
    assert_eq!(v["lidar_pose"].as_sequence().unwrap().len(), 6);
    for (_, o) in v["vehicles"].as_mapping().unwrap() {
        for k in ["location", "center", "extent", "angle"] {
            assert_eq!(o[k].as_sequence().map(|s| s.len()), Some(3), "{k}: {y}");
        }
    }
    let back = opv2v::read_vehicles(&y).unwrap();
    // No pedestrian (20): OpenCOOD trains every entry as a car.
    assert_eq!(back.keys().copied().collect::<Vec<_>>(), vec![9, 12], "{y}");
    assert!(close(&back[&9], &f.objects[1].box_aligned), "{:?}", back[&9]);
    assert!(y.contains("ego_speed: 18.0"), "5 m/s is 18 km/h: {y}");
    // Another agent does not list the ego's carrier (never ground truth of its frames).
    let y2 = serde_norway::to_string(&opv2v::frame_yaml(&f, &agents[1])).unwrap();
    assert_eq!(opv2v::read_vehicles(&y2).unwrap().keys().copied().collect::<Vec<_>>(), vec![9]);
    let y3 = serde_norway::to_string(&opv2v::frame_yaml(&f, &agents[2])).unwrap();
    assert_eq!(opv2v::read_vehicles(&y3).unwrap().len(), 2);
}

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn opencood_takes_our_ego_folder_with_two_rsus_and_any_carrier_ids() {
    // OpenCOOD's own rule on the plain names: a second RSU, or "12" < "3", would win.
    assert_eq!(opv2v::opencood_ego(&names(&["-1", "-2", "3", "4"])).unwrap(), "-2");
    assert_eq!(opv2v::opencood_ego(&names(&["-1", "3", "12"])).unwrap(), "12");
    assert_eq!(opv2v::opencood_ego(&names(&["-1", "2", "4", "7"])).unwrap(), "2");
    let mut f = frame();
    let cases: [(Vec<AgentRecord>, &str); 3] = [
        (vec![agent("cav1", AgentKind::Cav, Some(2)), agent("rsu1", AgentKind::Rsu, None)], "2"),
        (
            vec![
                agent("cav1", AgentKind::Cav, Some(3)),
                agent("cav2", AgentKind::Cav, Some(12)),
                agent("rsu1", AgentKind::Rsu, None),
            ],
            "+3",
        ),
        (
            vec![
                agent("cav1", AgentKind::Cav, Some(2)),
                agent("rsu1", AgentKind::Rsu, None),
                agent("rsu2", AgentKind::Rsu, None),
            ],
            "+2",
        ),
    ];
    for (agents, ego_folder) in cases {
        f.agents = agents;
        let folders = opv2v::agent_folders(&f.agents, "cav1");
        assert_eq!(folders["cav1"], ego_folder, "{folders:?}");
        let all: Vec<String> = folders.values().cloned().collect();
        assert_eq!(opv2v::opencood_ego(&all).unwrap(), ego_folder, "{folders:?}");
        // The names still parse as OpenCOOD parses them: RSUs negative, CAVs their ids.
        for a in &f.agents {
            let n: i64 = folders[&a.id].parse().unwrap();
            assert_eq!(n < 0, a.kind == AgentKind::Rsu);
        }
    }
}

#[test]
fn every_agent_is_listed_in_every_frame_with_an_empty_cloud_where_it_did_not_contribute() {
    let mut a = frame();
    a.agents.truncate(1);
    let mut b = frame();
    b.frame = 8;
    b.t_aligned = 0.8;
    b.agents[1].carrier = Some(1);
    b.agents[2].sensor_pose_end.x = 40.0;
    let frames = vec![a, b];
    let dir = tempfile::tempdir().unwrap();
    assert!(roster::every_agent_every_frame(&frames, dir.path()).is_err(), "no trajectories.csv");
    // cav2 misses frame 7: its pose there comes from its carrier's trajectory (x = 10 t).
    let mut store = crate::trajectory::TrajectoryStore::new(0.05);
    for k in 0..=20 {
        let t = k as f64 * 0.05;
        let info = |id| crate::trajectory::ObjectInfo {
            id,
            name: "c".into(),
            class: ObjectClass::Car,
            vclass: "passenger".into(),
            type_id: "cav".into(),
            length: 4.0,
            width: 2.0,
            height: 1.5,
        };
        let sample =
            crate::trajectory::Sample { t, x: 10.0 * t, y: 0.0, z: 0.75, yaw: 0.0, speed: 10.0 };
        store.record(t, info, "c", sample);
    }
    super::write_trajectories_csv(&store, &dir.path().join("trajectories.csv")).unwrap();
    let listed = roster::every_agent_every_frame(&frames, dir.path()).unwrap();
    let ids = |l: &[ListedAgent]| l.iter().map(|a| a.record.id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&listed[0]), ["cav1", "cav2", "rsu1"]);
    assert_eq!(ids(&listed[1]), ["cav1", "cav2", "rsu1"]);
    assert_eq!(
        listed.iter().map(|l| l.iter().map(|a| a.contributes).collect()).collect::<Vec<Vec<_>>>(),
        [vec![true, false, false], vec![true, true, true]]
    );
    // The RSU keeps its mount; cav2 sits on its carrier at t_aligned = 0.7, with no points.
    assert_eq!(listed[0][2].record.sensor_pose_end.x, 40.0);
    let cav2 = &listed[0][1].record;
    assert_eq!((cav2.num_points, cav2.scan_end), (0, 0.7));
    assert!((cav2.sensor_pose_end.x - 7.0).abs() < 1e-9, "{:?}", cav2.sensor_pose_end);
    assert!((cav2.sensor_pose_end.z - 1.8).abs() < 1e-9, "{:?}", cav2.sensor_pose_end);
}

#[test]
fn cosense3d_meta_is_what_load_annotations_indexes() {
    let f = frame();
    let meta = cosense3d::frame_meta(&f, &listed(&f), "s").unwrap();
    let m = &meta["meta"];
    let rows = m["bbx_center_global"].as_array().unwrap();
    // `global_bbox_time[0]`: one time per box.
    assert_eq!(m["global_bbox_time"].as_array().unwrap().len(), rows.len());
    assert_eq!(m["global_bbox_time"][0], 0.7);
    // Vehicles only, integer class ids (their class-aware mode casts column 1 to int).
    let ids: Vec<(u64, u64)> =
        rows.iter().map(|r| (r[0].as_u64().unwrap(), r[1].as_u64().unwrap())).collect();
    assert_eq!(ids, [(9, 0), (12, 1)]);
    // In the ego's LiDAR frame at t_aligned (StreamLTS applies an identity to them).
    let text = serde_json::to_string(&serde_json::json!({"000007": meta})).unwrap();
    let back = cosense3d::read_global_boxes(&text).unwrap();
    assert!(close(&back[0].1[0].1, &f.objects[1].box_aligned_ego));
    // km/h: the loader divides by 3.6.
    let v = &m["bbx_velo_global"][0];
    assert!((v[0].as_f64().unwrap() / 3.6 - 4.0).abs() < 1e-12, "{v}");
    assert!((v[1].as_f64().unwrap() / 3.6 - 3.0).abs() < 1e-12, "{v}");
    let a = &meta["agents"]["cav1"];
    assert_eq!(a["lidar"]["0"]["filename"], "s/cav1/000007.pcd");
    let mut agents = listed(&f);
    agents[2].contributes = false;
    let m2 = cosense3d::frame_meta(&f, &agents, "s").unwrap();
    assert_eq!(m2["agents"]["rsu1"]["lidar"]["0"]["filename"], "s/rsu1/000007.bin");
    assert_eq!(m2["agents"]["rsu1"]["contributes"], false);
    assert_eq!(a["lidar"]["0"]["pose"].as_array().unwrap().len(), 6);
    // cav1's own carrier is not among its labels; the pedestrian neither; the others are, at
    // their observation times, one num_pts each.
    assert_eq!(a["gt_boxes"].as_array().unwrap().len(), 2);
    assert_eq!(a["gt_boxes"][0].as_array().unwrap().len(), 11);
    assert_eq!(a["gt_boxes_time"][0], 0.65);
    assert_eq!(a["num_pts"].as_array().unwrap().len(), 2);
    // A frame with nothing to label cannot be indexed by the loader: left out.
    let mut empty = frame();
    empty.objects.retain(|o| o.is_ego || o.class == ObjectClass::Pedestrian);
    assert!(cosense3d::frame_meta(&empty, &listed(&empty), "s").is_none());
}

#[test]
fn cosense3d_pcd_carries_each_points_time_as_timestamp() {
    let pts = points();
    let bytes = cosense3d::pcd_bytes(&pts);
    let (fields, sizes, types, n, start) = header(&bytes);
    // LoadLidarPoints reads `timestamp` as the per-point time, `intensity` by name.
    assert_eq!(fields, ["x", "y", "z", "intensity", "timestamp"]);
    assert_eq!(sizes, [4, 4, 4, 4, 8]);
    assert_eq!(types, ["F", "F", "F", "F", "F"]);
    assert_eq!(n, pts.len());
    for (i, p) in pts.iter().enumerate() {
        let r = &bytes[start + 24 * i..start + 24 * (i + 1)];
        let f = |k: usize| f32::from_le_bytes(r[4 * k..4 * k + 4].try_into().unwrap());
        assert_eq!([f(0), f(1), f(2), f(3)], [p.xyz[0], p.xyz[1], p.xyz[2], p.intensity]);
        assert_eq!(f64::from_le_bytes(r[16..24].try_into().unwrap()), p.t);
    }
}
