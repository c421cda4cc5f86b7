//! The compatibility exports of real (small) scenarios, read the way OpenCOOD and CoSense3D
//! read them: a CAV that leaves the communication range (every agent folder still holds every
//! timestamp) and two RSUs (OpenCOOD's folder order still picks our ego).

use sim::dataset;
use sim::export::{cosense3d, opv2v};
use sim::scenario::Scenario;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Generate `name` with `overrides` (SUMO traffic, LiDAR frames) and both exports; returns the
/// native scenario folder, the OPV2V scenario folder and the CoSense3D meta file.
fn generate(name: &str, overrides: &[&str], out: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let _g = crate::traffic_sumo::lock();
    let file = crate::support::repo("scenarios").join(format!("{name}.yaml"));
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let sc = Scenario::load(&file, &o).expect("scenario loads");
    let (store, _) = sim::traffic::simulate(&sc, None, false).unwrap();
    let env = sim::python_env::PythonEnv::ensure().unwrap();
    let world = sim::world::World::build(&sc, Some(&env.mesh_dir())).unwrap();
    let opts = dataset::Options::split("train", false);
    let s = dataset::write(&sc, &store, &world, out, &opts).unwrap();
    let o = opv2v::export(&s.dir, &out.join("opv2v/train")).unwrap();
    let c = cosense3d::export(&s.dir, &out.join("cosense3d/train")).unwrap();
    (s.dir, o, c)
}

fn frames(dir: &Path) -> Vec<sim::frames::FrameRecord> {
    sim::export::read_frames(dir).unwrap()
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// What BaseDataset builds: every folder's `.yaml` timestamps, each with its `.pcd`.
fn timestamps(folder: &Path) -> BTreeSet<String> {
    let names = listing(folder);
    let stamps: BTreeSet<String> =
        names.iter().filter_map(|n| n.strip_suffix(".yaml").map(String::from)).collect();
    for s in &stamps {
        assert!(names.contains(&format!("{s}.pcd")), "{} has no {s}.pcd", folder.display());
    }
    stamps
}

fn pcd_fields_and_points(path: &Path) -> (String, String, usize) {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes.windows(12).position(|w| w == b"DATA binary\n").expect("binary PCD");
    let head = String::from_utf8(bytes[..end].to_vec()).unwrap();
    let get = |k: &str| head.lines().find(|l| l.starts_with(k)).unwrap().to_string();
    (get("FIELDS"), get("TYPE"), get("POINTS")[7..].parse().unwrap())
}

/// The checks both scenarios share; returns the OPV2V folder of each agent id.
fn check_exports(
    native: &Path,
    opv: &Path,
    meta: &Path,
) -> std::collections::BTreeMap<String, String> {
    let fr = frames(native);
    assert!(!fr.is_empty());
    let all: BTreeSet<String> = fr.iter().map(|f| format!("{:06}", f.frame)).collect();
    let ids = sim::export::roster::agent_ids(&fr);
    let mut records = Vec::new();
    for id in &ids {
        let a = fr.iter().flat_map(|f| &f.agents).find(|a| &a.id == id).unwrap();
        records.push(a.clone());
    }
    let folders = opv2v::agent_folders(&records, &fr[0].ego);
    // OpenCOOD: one folder per agent, every folder every timestamp, the ego picked is ours.
    let on_disk = listing(opv);
    assert_eq!(on_disk.len(), ids.len(), "{on_disk:?}");
    assert_eq!(opv2v::opencood_ego(&on_disk).unwrap(), folders[&fr[0].ego], "{on_disk:?}");
    for folder in &on_disk {
        assert_eq!(timestamps(&opv.join(folder)), all, "folder {folder}");
    }
    for f in &fr {
        for (id, folder) in &folders {
            let stem = opv.join(folder).join(format!("{:06}", f.frame));
            let (fields, types, n) = pcd_fields_and_points(&stem.with_extension("pcd"));
            assert_eq!((fields.as_str(), types.as_str()), ("FIELDS x y z rgb", "TYPE F F F U"));
            let y: serde_norway::Value = serde_norway::from_str(
                &std::fs::read_to_string(stem.with_extension("yaml")).unwrap(),
            )
            .unwrap();
            let native = f.agents.iter().find(|a| &a.id == id);
            assert_eq!(y["contributes"].as_bool(), Some(native.is_some()), "{id} {}", f.frame);
            assert_eq!(n, native.map_or(0, |a| a.num_points), "{id} {}", f.frame);
            for (k, _) in y["vehicles"].as_mapping().unwrap() {
                let o = f.objects.iter().find(|o| Some(o.id as u64) == k.as_u64()).unwrap();
                assert!(!o.class.is_vru() && !o.is_ego, "{:?} in vehicles", o.class);
            }
        }
    }
    // CoSense3D: every agent in every frame (with a vehicle), per-box times, integer classes,
    // clouds with a per-point `timestamp`.
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(meta).unwrap()).unwrap();
    let m = m.as_object().unwrap();
    assert!(!m.is_empty());
    let dir = meta.parent().unwrap();
    for (key, fm) in m {
        let f = fr.iter().find(|f| &format!("{:06}", f.frame) == key).unwrap();
        let agents = fm["agents"].as_object().unwrap();
        assert_eq!(agents.keys().cloned().collect::<BTreeSet<_>>(), ids.iter().cloned().collect());
        let rows = fm["meta"]["bbx_center_global"].as_array().unwrap();
        assert_eq!(fm["meta"]["global_bbox_time"].as_array().unwrap().len(), rows.len());
        for r in rows {
            assert!(r[1].as_u64().is_some_and(|c| c <= 3), "{r}");
        }
        for (id, a) in agents {
            let p = dir.join(a["lidar"]["0"]["filename"].as_str().unwrap());
            match f.agents.iter().find(|x| &x.id == id) {
                Some(native) => {
                    let (fields, _, n) = pcd_fields_and_points(&p);
                    assert_eq!(fields, "FIELDS x y z intensity timestamp");
                    assert_eq!(n, native.num_points);
                }
                // Their PCD reader refuses zero points; an empty `.bin` reads as none.
                None => {
                    assert_eq!(p.extension().unwrap(), "bin", "{}", p.display());
                    assert_eq!(std::fs::metadata(&p).unwrap().len(), 0);
                    assert_eq!(a["contributes"], false);
                }
            }
        }
    }
    folders
}

#[test]
fn a_cav_leaving_communication_range_keeps_every_timestamp() {
    let tmp = tempfile::tempdir().unwrap();
    // cav2 drives away from the ego (18 m to 23 m over these frames): a 20 m range drops it.
    let (native, opv, meta) = generate(
        "intersection",
        &[
            "duration=16.1",
            "communication.range=20.0",
            "agents=[{id: cav1, kind: cav, vehicle: cav1, sensor: hdl-32e, mount: [0, 0, 1.8, 0, 0, 0]}, {id: cav2, kind: cav, vehicle: cav2, sensor: hdl-32e, mount: [0, 0, 1.8, 0, 0, 0]}]",
        ],
        tmp.path(),
    );
    let fr = frames(&native);
    let has_cav2: Vec<bool> = fr.iter().map(|f| f.agents.iter().any(|a| a.id == "cav2")).collect();
    assert!(has_cav2.first() == Some(&true) && has_cav2.last() == Some(&false), "{has_cav2:?}");
    check_exports(&native, &opv, &meta);
}

#[test]
fn two_rsus_leave_the_ego_folder_first_in_opencoods_order() {
    let tmp = tempfile::tempdir().unwrap();
    let (native, opv, meta) = generate(
        "t-junction",
        &[
            "duration=5.5",
            "agents=[{id: cav1, kind: cav, vehicle: cav1, sensor: hdl-32e, mount: [0, 0, 1.8, 0, 0, 0]}, {id: rsu1, kind: rsu, position: [-110.0, 8.0, 0.0], sensor: hdl-32e, mount: [0, 0, 5.0, 0, 0, 0]}, {id: rsu2, kind: rsu, position: [-100.0, -8.0, 0.0], sensor: hdl-32e, mount: [0, 0, 5.0, 0, 0, 0]}]",
        ],
        tmp.path(),
    );
    let folders = check_exports(&native, &opv, &meta);
    assert_eq!((folders["rsu1"].as_str(), folders["rsu2"].as_str()), ("-1", "-2"));
    assert!(folders["cav1"].starts_with('+'), "{folders:?}");
}
