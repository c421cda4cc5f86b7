//! The dataset writer: layout, ground truth against the trajectory store, determinism,
//! refusal of a complete dataset and resumption of an interrupted one.

use crate::support::*;
use sim::dataset::{self, DatasetError};

/// Equal up to JSON's decimal round trip.
fn close(a: sim::geometry::Box3, b: sim::geometry::Box3) -> bool {
    let (a, b): ([f64; 7], [f64; 7]) = (a.into(), b.into());
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + x.abs()))
}

#[test]
fn layout_ground_truth_determinism_and_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = busy_scenario(tmp.path(), &[]);
    let store = store_of(&busy_objects(), 10.0);
    let world = busy_world();
    let out_a = tmp.path().join("a");
    let s = dataset::write(&sc, &store, &world, &out_a, &dataset_opts()).unwrap();
    let dir = out_a.join("train/busy");
    assert_eq!(s.dir, dir);
    assert!(s.frames >= 9, "{}", s.frames);
    for f in ["scenario.yaml", "trajectories.csv", "frames.jsonl", "manifest.jsonl"] {
        assert!(dir.join(f).is_file(), "{f}");
    }

    let rigs = sim::lidar::rig::SensorRig::from_scenario(&sc, &store).unwrap();
    let text = std::fs::read_to_string(dir.join("frames.jsonl")).unwrap();
    let mut frames = 0;
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        for key in ["frame", "t_aligned", "aligned", "ego", "agents", "objects"] {
            assert!(v.get(key).is_some(), "frames.jsonl misses `{key}`");
        }
        let rec: sim::frames::FrameRecord = serde_json::from_value(v).unwrap();
        frames += 1;
        let ego = &rec.agents[0];
        assert_eq!(ego.id, "ego");
        assert_eq!(rec.t_aligned, ego.scan_end, "aligned at the ego's scan end");
        for a in &rec.agents[1..] {
            assert!(
                a.scan_end <= rec.t_aligned - a.latency + 1e-9,
                "{} ends after t_aligned - latency",
                a.id
            );
            assert!(
                a.scan_end + a.scan_end - a.scan_start > rec.t_aligned - a.latency,
                "{} is not the latest revolution",
                a.id
            );
        }
        let ego_pose = rigs[0].pose_at(&store, rec.t_aligned).unwrap();
        assert_eq!(rec.objects.len(), store.objects_at(rec.t_aligned).len());
        for o in &rec.objects {
            let st = store.state_at(o.id, rec.t_aligned).unwrap();
            assert!(close(o.box_aligned, st.bbox), "{:?} vs {:?}", o.box_aligned, st.bbox);
            assert!(close(o.box_aligned_ego, st.bbox.in_frame(&ego_pose)));
            assert_eq!(o.is_ego, o.name == "ego");
            for ob in &o.observed {
                assert!(close(ob.bbox, store.state_at(o.id, ob.time).unwrap().bbox));
            }
        }
        // Observation counts agree with the PCDs.
        for a in &rec.agents {
            let pts = dataset::pcd::decode(&std::fs::read(dir.join(&a.pcd)).unwrap()).unwrap();
            assert_eq!(pts.len(), a.num_points);
            assert!(pts.iter().all(|p| p.t >= a.scan_start && p.t < a.scan_end));
            let obs = sim::lidar::scan::observations(&pts);
            for (id, n) in &obs {
                let o = rec.objects.iter().find(|o| o.id == *id);
                if let Some(o) = o {
                    let ob = o
                        .observed
                        .iter()
                        .find(|ob| ob.agent == a.id)
                        .expect("hit object has an observation");
                    assert_eq!(ob.num_points, n.num_points);
                    assert!((ob.time - n.mean_time).abs() < 1e-12);
                }
            }
        }
    }
    assert_eq!(frames, s.frames);
    assert!(text.contains("\"observed\":[{"), "some object is observed");

    // Same scenario and seed: byte-identical files.
    let out_b = tmp.path().join("b");
    dataset::write(&sc, &store, &world, &out_b, &dataset_opts()).unwrap();
    let a_files = files(&dir);
    assert_eq!(a_files, files(&out_b.join("train/busy")));

    // A complete dataset is refused, untouched.
    let e = dataset::write(&sc, &store, &world, &out_a, &dataset_opts()).unwrap_err();
    assert!(matches!(e, DatasetError::AlreadyComplete(_)), "{e}");
    assert_eq!(files(&dir), a_files);

    // Interrupted (no frames.jsonl, a PCD missing): resumed to the same bytes.
    std::fs::remove_file(dir.join("frames.jsonl")).unwrap();
    std::fs::remove_file(dir.join("ego/000025.pcd")).unwrap();
    let r = dataset::write(&sc, &store, &world, &out_a, &dataset_opts()).unwrap();
    assert_eq!(r.revolutions_cast, 1);
    assert_eq!(files(&dir), a_files);

    // The manifest records every PCD's size and checksum, in frame order.
    let pcds: Vec<&(String, Vec<u8>)> = a_files.iter().filter(|f| f.0.ends_with(".pcd")).collect();
    let manifest = std::fs::read_to_string(dir.join("manifest.jsonl")).unwrap();
    assert_eq!(manifest.lines().count(), pcds.len());
    for (name, bytes) in &pcds {
        let line = format!(
            "{{\"file\":\"{name}\",\"bytes\":{},\"xxh3\":\"{:016x}\"}}",
            bytes.len(),
            dataset::manifest::checksum(bytes)
        );
        assert!(manifest.lines().any(|l| l == line), "{line} not in the manifest");
    }

    // Resume verifies what it reuses: a PCD cut short yet self-consistent (a valid header for
    // fewer points) and one visibly corrupt are both cast again, to the same bytes.
    std::fs::remove_file(dir.join("frames.jsonl")).unwrap();
    let short = dir.join(&pcds[0].0);
    let pts = dataset::pcd::decode(&pcds[0].1).unwrap();
    assert!(pts.len() >= 2);
    std::fs::write(&short, dataset::pcd::encode(&pts[..pts.len() / 2])).unwrap();
    let corrupt = dir.join(&pcds[1].0);
    std::fs::write(&corrupt, &pcds[1].1[..pcds[1].1.len() - 7]).unwrap();
    let r = dataset::write(&sc, &store, &world, &out_a, &dataset_opts()).unwrap();
    assert_eq!((r.revolutions_cast, r.revolutions_resumed), (2, pcds.len() - 2));
    assert_eq!(files(&dir), a_files);

    // A partial dataset of another scenario is refused.
    std::fs::remove_file(dir.join("frames.jsonl")).unwrap();
    let other = busy_scenario(tmp.path(), &["seed=4".into()]);
    assert!(matches!(
        dataset::write(&other, &store, &world, &out_a, &dataset_opts()),
        Err(DatasetError::Mismatch { .. })
    ));
}

/// A run that stops part way (its writer dropped without `finish`, as when the loop fails)
/// leaves no frames.jsonl, and a manifest that names only PCDs in place with the bytes it
/// records (the writer thread appends a line only after its file is renamed into place, and
/// drains its queue before the folder's lock goes). The resume reads every one of them back
/// and ends with the same bytes as an uninterrupted run.
#[test]
fn a_run_stopped_part_way_resumes_from_what_its_manifest_names() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = busy_scenario(tmp.path(), &[]);
    let store = store_of(&busy_objects(), 10.0);
    let world = busy_world();
    let whole = tmp.path().join("whole");
    dataset::write(&sc, &store, &world, &whole, &dataset_opts()).unwrap();
    let expected = files(&whole.join("train/busy"));

    let out = tmp.path().join("stopped");
    let rigs = sim::lidar::rig::SensorRig::from_scenario(&sc, &store).unwrap();
    let plans = sim::frames::plan_frames(&sc, &rigs, &store).unwrap();
    assert!(plans.len() >= 4, "{}", plans.len());
    let mut writer = dataset::DiskWriter::open(&sc, &out, &dataset_opts()).unwrap();
    let dir = writer.dir().to_path_buf();
    let mut written = 0;
    for plan in &plans[..plans.len() / 2] {
        let on_disk = vec![None; plan.contributions.len()];
        let scans =
            dataset::scan_frame(&sc, &world, &store, &rigs, plan, &on_disk, &mut Vec::new())
                .unwrap();
        let record = sim::frames::ground_truth(&rigs, &store, plan, &scans.stats).unwrap();
        writer.frame(&rigs, &store, plan, &scans, &record).unwrap();
        written += plan.contributions.len();
    }
    drop(writer);
    assert!(!dir.join("frames.jsonl").exists());
    let manifest = std::fs::read_to_string(dir.join("manifest.jsonl")).unwrap();
    assert_eq!(manifest.lines().count(), written);
    for line in manifest.lines() {
        let e: dataset::manifest::Entry = serde_json::from_str(line).unwrap();
        assert!(e.matches(&std::fs::read(dir.join(&e.file)).unwrap()), "{line}");
    }

    let r = dataset::write(&sc, &store, &world, &out, &dataset_opts()).unwrap();
    assert_eq!(r.revolutions_resumed, written);
    assert_eq!(files(&dir), expected);
}

/// A PCD the writer thread cannot write (its name is taken by a folder) fails the run with
/// that file's path; no frames.jsonl is written and no temporary is left.
#[test]
fn a_failed_pcd_write_fails_the_run_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = busy_scenario(tmp.path(), &[]);
    let store = store_of(&busy_objects(), 10.0);
    let world = busy_world();
    let out = tmp.path().join("out");
    let dir = out.join("train/busy");
    std::fs::create_dir_all(dir.join("ego/000025.pcd/taken")).unwrap();
    let e = dataset::write(&sc, &store, &world, &out, &dataset_opts()).unwrap_err();
    assert!(matches!(&e, DatasetError::Io { path, .. } if path.ends_with("ego/000025.pcd")), "{e}");
    assert!(!dir.join("frames.jsonl").exists());
    let temporaries = files(&dir).into_iter().filter(|(n, _)| n.contains(".tmp")).count();
    assert_eq!(temporaries, 0);
}

#[test]
fn a_different_seed_changes_the_noise() {
    let tmp = tempfile::tempdir().unwrap();
    let store = store_of(&busy_objects(), 10.0);
    let world = busy_world();
    let a = busy_scenario(tmp.path(), &[]);
    let b = busy_scenario(tmp.path(), &["seed=4".into()]);
    let ra = sim::lidar::rig::SensorRig::from_scenario(&a, &store).unwrap();
    let sa = sim::lidar::cast(&world, &store, &ra[0], 25, a.lidar.timing, a.seed).unwrap();
    let sb = sim::lidar::cast(&world, &store, &ra[0], 25, b.lidar.timing, b.seed).unwrap();
    assert_eq!(sa.points.len(), sb.points.len());
    assert_ne!(sa.points, sb.points);
}

#[test]
fn casting_does_not_depend_on_the_thread_count() {
    let store = store_of(&busy_objects(), 10.0);
    let world = world_with_mesh();
    let rig =
        cav(&store, "ego", 0, spec(sim::scenario::SensorPreset::Hdl64e, Default::default()), 0.01);
    let cast = |threads| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            sim::lidar::cast(&world, &store, &rig, 9, sim::scenario::Timing::Exact, 5).unwrap()
        })
    };
    let one = cast(1);
    assert_eq!(dataset::pcd::encode(&one.points), dataset::pcd::encode(&cast(3).points));
}
