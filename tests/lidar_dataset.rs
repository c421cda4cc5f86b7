//! The dataset writer: layout, ground truth against the trajectory store, determinism,
//! refusal of a complete dataset and resumption of an interrupted one.

mod lidar_support;

use lidar_support::*;
use sim::dataset::{self, DatasetError, Options};
use sim::scenario::Scenario;
use std::path::Path;

const YAML: &str = "name: busy\nseed: 3\nduration: 3.0\nwarmup: 2.0\n\
traffic: {engine: sumo, net: net.net.xml}\n\
agents:\n\
  - {id: ego, kind: cav, vehicle: ego, sensor: hdl-64e, mount: [0, 0, 1.9, 0, 0, 0]}\n\
  - {id: north, kind: cav, vehicle: north, sensor: vlp-16, mount: [0.5, 0, 1.8, 0, 0, 0]}\n\
  - {id: pole, kind: rsu, position: [6, 6, 0], sensor: os-128, mount: [0, 0, 5, 0, 0, 0.7]}\n\
lidar: {defaults: {azimuth_steps: 400}}\n\
communication: {latency: 0.05, range: 100}\n";

fn scenario(dir: &Path, overrides: &[String]) -> Scenario {
    std::fs::write(dir.join("net.net.xml"), "<net/>").unwrap();
    std::fs::write(dir.join("busy.yaml"), YAML).unwrap();
    Scenario::load(&dir.join("busy.yaml"), overrides).unwrap()
}

/// Equal up to JSON's decimal round trip.
fn close(a: sim::geometry::Box3, b: sim::geometry::Box3) -> bool {
    let (a, b): ([f64; 7], [f64; 7]) = (a.into(), b.into());
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + x.abs()))
}

fn opts() -> Options {
    Options { split: "train".into(), progress: false, render: false }
}

fn files(root: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(root).unwrap().display().to_string(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn layout_ground_truth_determinism_and_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario(tmp.path(), &[]);
    let store = store_of(&busy_objects(), 10.0);
    let world = busy_world();
    let out_a = tmp.path().join("a");
    let s = dataset::write(&sc, &store, &world, &out_a, &opts()).unwrap();
    let dir = out_a.join("train/busy");
    assert_eq!(s.dir, dir);
    assert!(s.frames >= 9, "{}", s.frames);
    for f in ["scenario.yaml", "trajectories.csv", "frames.jsonl"] {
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
    dataset::write(&sc, &store, &world, &out_b, &opts()).unwrap();
    let a_files = files(&dir);
    assert_eq!(a_files, files(&out_b.join("train/busy")));

    // A complete dataset is refused, untouched.
    let e = dataset::write(&sc, &store, &world, &out_a, &opts()).unwrap_err();
    assert!(matches!(e, DatasetError::AlreadyComplete(_)), "{e}");
    assert_eq!(files(&dir), a_files);

    // Interrupted (no frames.jsonl, a PCD missing): resumed to the same bytes.
    std::fs::remove_file(dir.join("frames.jsonl")).unwrap();
    std::fs::remove_file(dir.join("ego/000025.pcd")).unwrap();
    let r = dataset::write(&sc, &store, &world, &out_a, &opts()).unwrap();
    assert_eq!(r.revolutions_cast, 1);
    assert_eq!(files(&dir), a_files);

    // A partial dataset of another scenario is refused.
    std::fs::remove_file(dir.join("frames.jsonl")).unwrap();
    let other = scenario(tmp.path(), &["seed=4".into()]);
    assert!(matches!(
        dataset::write(&other, &store, &world, &out_a, &opts()),
        Err(DatasetError::Mismatch { .. })
    ));
}

#[test]
fn a_different_seed_changes_the_noise() {
    let tmp = tempfile::tempdir().unwrap();
    let store = store_of(&busy_objects(), 10.0);
    let world = busy_world();
    let a = scenario(tmp.path(), &[]);
    let b = scenario(tmp.path(), &["seed=4".into()]);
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

/// `tacood render` on a dataset on disk: one PNG per agent and a fused one for each frame
/// asked for, detections drawn in red only where given (and above the score threshold), and
/// an unknown frame refused naming the file and the frames there are.
#[test]
fn render_draws_saved_frames_and_detections() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario(tmp.path(), &[]);
    let s = dataset::write(
        &sc,
        &store_of(&busy_objects(), 10.0),
        &busy_world(),
        &tmp.path().join("d"),
        &opts(),
    )
    .unwrap();
    let recs = sim::export::read_frames(&s.dir).unwrap();
    let f = &recs[recs.len() / 2];
    let render = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_tacood"))
            .arg("render")
            .arg(&s.dir)
            .args(args)
            .output()
            .unwrap()
    };
    let red = |png: &Path| {
        image::open(png).unwrap().to_rgb8().pixels().filter(|p| p.0 == [255, 40, 40]).count()
    };

    let plain = tmp.path().join("plain");
    let run = render(&[
        "--frames",
        &format!("{},{}", recs[0].frame, f.frame),
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    for r in [&recs[0], f] {
        for name in f.agents.iter().map(|a| a.id.as_str()).chain(["fused"]) {
            assert!(
                plain.join(format!("{:06}_{name}.png", r.frame)).is_file(),
                "frame {} {name}",
                r.frame
            );
        }
    }
    assert_eq!(red(&plain.join(format!("{:06}_fused.png", f.frame))), 0);

    // A 4 m detection 6 m ahead of the ego, scored above and below the threshold.
    let dets = tmp.path().join("dets.jsonl");
    std::fs::write(&dets, format!("{{\"frame\":{},\"boxes\":[[6,0,0,4,2,1.5,0],[-6,0,0,4,2,1.5,0]],\"scores\":[0.9,0.3]}}\n", f.frame)).unwrap();
    let drawn = tmp.path().join("drawn");
    let run = render(&[
        "--frames",
        &f.frame.to_string(),
        "--detections",
        dets.to_str().unwrap(),
        "--out",
        drawn.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let n = red(&drawn.join(format!("{:06}_fused.png", f.frame)));
    // One box outline at 0.1 m a pixel: about 2 * (40 + 20) pixels; the low-scoring one not drawn.
    assert!((80..=200).contains(&n), "{n} red pixels");

    let run = render(&["--frames", "99999"]);
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("frame 99999") && err.contains("frames.jsonl"), "{err}");
}
