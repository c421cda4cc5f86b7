//! `tacood generate` end to end on the default scenario (real SUMO, the wheel's meshes).

use std::path::Path;
use std::process::Command;

fn tacood(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tacood")).args(args).output().unwrap()
}

#[test]
fn generate_writes_the_dataset_renders_and_refuses_a_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/intersection.yaml");
    let sc = sc.to_str().unwrap();
    let args = [
        "generate",
        sc,
        "--out",
        out,
        "--split",
        "val",
        "--render",
        "--quiet",
        "--set",
        "warmup=11.0",
        "--set",
        "duration=11.35",
        "--set",
        "ground_truth.aligned=scan_mid",
    ];
    let r = tacood(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let d = dir.path().join("val/intersection");
    let text = std::fs::read_to_string(d.join("frames.jsonl")).unwrap();
    let frames: Vec<serde_json::Value> =
        text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert!(frames.len() >= 2, "{} frames", frames.len());
    for f in &frames {
        assert_eq!(f["aligned"], "scan_mid");
        let a0 = &f["agents"][0];
        let mid = 0.5 * (a0["scan_start"].as_f64().unwrap() + a0["scan_end"].as_f64().unwrap());
        assert!((f["t_aligned"].as_f64().unwrap() - mid).abs() < 1e-9);
        assert!(f["agents"].as_array().unwrap().len() >= 2, "cooperators contribute");
        for a in f["agents"].as_array().unwrap() {
            let pcd = std::fs::read(d.join(a["pcd"].as_str().unwrap())).unwrap();
            let pts = sim::dataset::pcd::decode(&pcd).unwrap();
            assert_eq!(pts.len() as u64, a["num_points"].as_u64().unwrap());
            assert!(pts.len() > 50_000);
        }
        let frame = f["frame"].as_i64().unwrap();
        assert!(d.join(format!("render/{frame:06}_fused.png")).is_file());
        assert!(d.join(format!("render/{frame:06}_cav1.png")).is_file());
        // Objects carry points (meshes and the generated buildings are in the world).
        assert!(f["objects"].as_array().unwrap().iter().any(|o| o["observed"]
            .as_array()
            .unwrap()
            .iter()
            .any(|ob| ob["num_points"].as_u64().unwrap() > 0)));
    }
    for f in ["scenario.yaml", "trajectories.csv"] {
        assert!(d.join(f).is_file());
    }
    loader_points_lie_on_their_objects_in_the_aligned_ego_frame(&d);
    let again = tacood(&args);
    assert_eq!(again.status.code(), Some(2));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("already holds a complete dataset"), "{err}");
}

/// The detector's data loader moves each point into the ego sensor frame at `t_aligned` with the
/// sensor pose at the point's own time (ego-motion compensation; object motion stays): a point on
/// object k then lies on k's box at the point's time, expressed in that frame. Poses come from
/// the dataset's own trajectories.csv.
fn loader_points_lie_on_their_objects_in_the_aligned_ego_frame(d: &Path) {
    let ds = perception::train::dataset::FrameDataset::open(
        &[d.to_path_buf()],
        perception::train::dataset::EgoMotion::Compensate,
        perception::train::dataset::Agents::Ego,
    )
    .unwrap();
    let store = sim::export::read_trajectories_csv(&d.join("trajectories.csv")).unwrap();
    let recs = sim::export::read_frames(d).unwrap();
    assert_eq!(ds.len(), recs.len());
    for (i, rec) in recs.iter().enumerate() {
        let sample = ds.load(i).unwrap();
        let ego = rec.agents.iter().find(|a| a.id == rec.ego).unwrap();
        let raw = sim::dataset::pcd::decode(&std::fs::read(d.join(&ego.pcd)).unwrap()).unwrap();
        assert_eq!(raw.len(), sample.points.len());
        let (mut on, mut n) = (0usize, 0usize);
        for (p, q) in raw.iter().zip(&sample.points).filter(|(p, _)| p.object != 0) {
            let b = store.state_at(p.object, p.t).unwrap().bbox.in_frame(&rec.ego_pose_aligned);
            n += 1;
            // 10 cm: five standard deviations of the HDL-64E's 2 cm range noise.
            on +=
                usize::from(b.contains([f64::from(q[0]), f64::from(q[1]), f64::from(q[2])], 0.10));
        }
        assert!(n > 100, "frame {}: only {n} object points", rec.frame);
        assert!(
            on as f64 >= 0.999 * n as f64,
            "frame {}: {on} of {n} object points on their boxes",
            rec.frame
        );
    }
}

/// A write that fails part way (here: the file size limit, as a full disk would) exits with an
/// error naming the file and leaves no temporary file behind.
#[cfg(unix)]
#[test]
fn a_failed_write_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/intersection.yaml");
    // The size limit in 512-byte blocks (1 MB): below one scan's PCD. SIGXFSZ ignored, so the
    // write returns an error instead of killing the process.
    let script = format!(
        "trap '' XFSZ; ulimit -f 2000; exec '{}' generate '{}' --out '{}' --quiet --set warmup=11.0 --set duration=11.35",
        env!("CARGO_BIN_EXE_tacood"),
        sc.display(),
        dir.path().display()
    );
    let r = Command::new("sh").arg("-c").arg(&script).output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success() && err.contains(".pcd") && err.contains("too large"), "{err}");
    let mut files = Vec::new();
    let mut stack = vec![dir.path().to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p)
            } else {
                files.push(p)
            }
        }
    }
    let temporaries: Vec<_> = files
        .iter()
        .filter(|p| p.file_name().unwrap().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(temporaries.is_empty(), "left behind: {temporaries:?}");
}
