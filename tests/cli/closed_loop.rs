//! `tacood run` end to end on a small real scenario: SUMO, LiDAR frames, reference detectors,
//! scoring; and `tacood eval` re-scoring what `run` wrote.

use std::path::Path;
use std::process::Command;

fn tacood<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_tacood")).args(args).output().unwrap();
    assert!(out.status.success(), "tacood {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `tacood run` of the intersection's seconds 15 to 20 into `out`, quietly, with `extra`.
fn short_run(out: &Path, extra: &[&str]) -> Vec<String> {
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/intersection.yaml");
    let (sc, out) = (sc.display().to_string(), out.display().to_string());
    let args = ["run", &sc, "--out", &out, "--quiet", "--set", "warmup=15", "--set", "duration=20"];
    args.iter().chain(extra).map(|s| s.to_string()).collect()
}

/// Every file under `dir`.
fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out.sort();
    out
}

fn metrics(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap()
}

#[test]
fn oracles_bound_the_time_alignment_problem_and_eval_rescores_identically() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let common = short_run(&out, &["--set", "communication.latency=0.1"]);
    let common: Vec<&str> = common.iter().map(String::as_str).collect();
    let mut ap7 = std::collections::BTreeMap::new();
    let mut frames = std::collections::BTreeMap::new();
    for model in ["oracle-aligned", "oracle-observed", "oracle-extrapolated"] {
        let setting = format!("perception.model={model}");
        let stdout = tacood(&[&common[..], &["--set", &setting]].concat());
        let m = metrics(&out);
        assert_eq!(m["model"], model);
        assert!(m["num_gt"].as_u64().unwrap() > 20, "too few objects to mean anything: {m}");
        ap7.insert(model, m["AP@0.7"].as_f64().unwrap());
        assert!(stdout.contains("frames/s"), "{stdout}");
        assert!(m["frames_per_second"].as_f64().unwrap() > 0.0, "{m}");
        assert!(m["realtime_factor"].as_f64().unwrap() > 0.0, "{m}");
        frames.insert(model, std::fs::read(out.join("run/intersection/frames.jsonl")).unwrap());
    }
    // Every model sees the same frames (the loop is deterministic), and without
    // `output.points` no point cloud is written.
    assert_eq!(frames["oracle-aligned"], frames["oracle-observed"]);
    assert_eq!(frames["oracle-aligned"], frames["oracle-extrapolated"]);
    let pcds = walk(&out).into_iter().filter(|p| p.extension().is_some_and(|e| e == "pcd")).count();
    assert_eq!(pcds, 0, "point clouds written without output.points");
    assert_eq!(ap7["oracle-aligned"], 100.0);
    // Ignoring sub-frame time costs AP at 0.7; a perfect constant-velocity model recovers it.
    assert!(ap7["oracle-observed"] < 90.0, "{ap7:?}");
    assert!(ap7["oracle-extrapolated"] > ap7["oracle-observed"] + 10.0, "{ap7:?}");

    // Re-scoring the last detections with `tacood eval` gives the same numbers.
    let data = out.join("run/intersection");
    let again = dir.path().join("again");
    tacood(&[
        "eval",
        "--data",
        data.to_str().unwrap(),
        "--detections",
        out.join("detections.jsonl").to_str().unwrap(),
        "--range=-51.2,-51.2,-3,51.2,51.2,1",
        "--out",
        again.to_str().unwrap(),
    ]);
    let (a, b) = (metrics(&out), metrics(&again));
    for k in ["AP@0.3", "AP@0.5", "AP@0.7", "num_gt", "num_pred"] {
        assert_eq!(a[k], b[k], "{k}");
    }
    assert!(out.join("pr_curve.png").is_file() && out.join("trajectories.csv").is_file());
}

/// The trained single-frame detector in the loop, from the shipped weights: it writes
/// detections for every frame and scores them. The bound is what the shipped model reaches on
/// this short window with a margin (results/single_frame/README.md), far above an untrained
/// head (which scores nothing above 0.5). Online detection equals batch detection: `tacood
/// detect` over the point clouds the loop wrote gives the same detections, byte for byte.
#[test]
fn the_shipped_single_frame_detector_runs_in_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args =
        short_run(&out, &["--set", "perception.model=single-frame", "--set", "output.points=true"]);
    let stdout = tacood(&args);
    let batch = dir.path().join("batch.jsonl");
    tacood(&[
        "detect",
        "--data",
        out.join("run/intersection").to_str().unwrap(),
        "--out",
        batch.to_str().unwrap(),
    ]);
    // The loop detects exactly what `tacood detect` computes from the dataset it wrote, byte
    // for byte: the detectors pose their points with the trajectories as trajectories.csv
    // holds them (the recorder's store rounded as the file writes it). With the unrounded
    // store, the ego's centre (SUMO's front - l/2) lay 1e-14 m off the file's 4 decimals, the
    // points on the sensor's y axis (x ~ 0) moved by 1e-14 m, some f64 voxel means then
    // rounded the f32 offsets `x - mean` one ulp apart, and about 1 box in 291 differed by 1e-7.
    assert_same_detections(&batch, &out.join("detections.jsonl"));
    assert!(stdout.contains("SingleFrame"), "{stdout}");
    let m = metrics(&out);
    assert_eq!(m["model"], "single-frame");
    assert_eq!(m["classes"], "vehicle");
    let dets = std::fs::read_to_string(out.join("detections.jsonl")).unwrap();
    assert_eq!(dets.lines().count() as u64, m["num_frames"].as_u64().unwrap());
    let ap5 = m["AP@0.5"].as_f64().unwrap();
    assert!(ap5 >= SHIPPED_AP50_BOUND, "AP@0.5 {ap5} below {SHIPPED_AP50_BOUND}: {m}");
}

/// AP@0.5 of the shipped weights on the window above (77.8 at step 16000), less a margin.
const SHIPPED_AP50_BOUND: f64 = 70.0;

/// The online pipeline (`generate`) writes the same bytes as the batch path (`generate
/// --batch`: the whole traffic first, then every frame): dataset, PCDs and frames.jsonl.
#[test]
fn online_generate_writes_the_batch_dataset_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/t-junction.yaml");
    let mut trees = Vec::new();
    for mode in ["online", "batch"] {
        let out = dir.path().join(mode);
        let mut args = vec!["generate", sc.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend(["--quiet", "--set", "warmup=8", "--set", "duration=10"]);
        if mode == "batch" {
            args.push("--batch");
        }
        tacood(&args);
        let files: Vec<(std::path::PathBuf, Vec<u8>)> = walk(&out)
            .into_iter()
            .map(|p| (p.strip_prefix(&out).unwrap().to_path_buf(), std::fs::read(&p).unwrap()))
            .collect();
        trees.push(files);
    }
    let pcds = trees[0].iter().filter(|(p, _)| p.extension().is_some_and(|e| e == "pcd")).count();
    assert!(pcds >= 20, "too few frames to mean anything: {pcds} PCDs");
    assert_eq!(trees[0].len(), trees[1].len());
    for ((pa, a), (pb, b)) in trees[0].iter().zip(&trees[1]) {
        assert_eq!(pa, pb);
        assert!(a == b, "{} differs between the online and the batch path", pa.display());
    }
}

/// StreamLTS in the loop (`perception.model: streamlts`) from the shipped weights (no
/// `perception.weights`): every frame gets a detection line, the frames hold the ego and its
/// cooperators, the loop's speed is reported, and the AP is what the shipped model reaches on
/// this window with a margin (68.1 measured; an untrained fusion scores near 0).
#[test]
fn streamlts_runs_in_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let weights = root.join("perception/weights/streamlts_cpu.safetensors");
    let config = root.join("perception/config/streamlts_cpu.yaml");
    let out = dir.path().join("run");
    let mut args =
        short_run(&out, &["--set", "perception.model=streamlts", "--set", "output.points=true"]);
    args.extend(["--set".into(), "duration=17".into()]);
    tacood(&args);
    let m = metrics(&out);
    assert_eq!(m["model"], "streamlts");
    assert!(m["frames_per_second"].as_f64().unwrap() > 0.0, "{m}");
    assert!(m["AP@0.5"].as_f64().unwrap() > 45.0, "{m}");
    let dets = std::fs::read_to_string(out.join("detections.jsonl")).unwrap();
    let n = m["num_frames"].as_u64().unwrap();
    assert!(n >= 15, "{m}");
    assert_eq!(dets.lines().count() as u64, n);
    let frames = sim::frames::read_frames(&out.join("run/intersection/frames.jsonl")).unwrap();
    assert!(frames.iter().all(|(_, f)| f.agents.len() >= 2), "cooperators missing");
    // Batch: `tacood detect` over what the loop wrote runs the front ends once per frame and
    // the fusion with its memory frame by frame, as sequence training and held-out scoring do;
    // it detects what the loop detected.
    let data = out.join("run/intersection");
    let batch = dir.path().join("batch.jsonl");
    let (d, b) = (data.display().to_string(), batch.display().to_string());
    tacood(&["detect", "--data", &d, "--weights", &weights.display().to_string(), "--out", &b]);
    assert_same_detections(&batch, &out.join("detections.jsonl"));

    // Sequence training on that dataset: two steps, then resumed to three; it writes the
    // weights `perception.weights` takes and a score per held-out latency.
    let text = std::fs::read_to_string(&config).unwrap();
    let cut = text.find("sequence:").unwrap();
    let cfg = format!(
        "{}sequence:\n  single_frame_weights: {}\n  window: 3\n  latency_frames: [0, 1]\n  \
         eval_latency_frames: [0, 1]\n  train: [{d}]\n  val: [{d}]\n",
        text[..cut].replace("checkpoint_every: 250", "checkpoint_every: 1"),
        root.join("perception/weights/single_frame_cpu.safetensors").display()
    );
    let cfg_path = dir.path().join("seq.yaml");
    std::fs::write(&cfg_path, cfg).unwrap();
    let run = dir.path().join("train");
    let r = run.display().to_string();
    let c = cfg_path.display().to_string();
    tacood(&["train", "--config", &c, "--out", &r, "--steps", "2"]);
    let more = tacood(&["train", "--config", &c, "--out", &r, "--steps", "3", "--resume"]);
    assert!(more.contains("resumed from step 2"), "{more}");
    let log = std::fs::read_to_string(run.join("train_log.csv")).unwrap();
    assert_eq!(log.lines().count(), 4, "{log}");
    assert!(log.lines().next().unwrap().contains("gqdet.center"), "{log}");
    assert!(metrics(&run)["AP@0.5"].is_number(), "{}", metrics(&run));
    let m100: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run.join("metrics_latency100.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(m100["latency_ms"], 100);
    // The trained weights detect in `tacood detect` what training's held-out pass detected.
    let again = dir.path().join("again.jsonl");
    let w2 = run.join("streamlts.safetensors").display().to_string();
    let a = again.display().to_string();
    tacood(&["detect", "--data", &d, "--weights", &w2, "--out", &a]);
    assert_same_detections(&again, &run.join("detections.jsonl"));
}

/// Two detections files hold the same frames with the same boxes and scores, byte for byte.
fn assert_same_detections(a: &Path, b: &Path) {
    let (a, b) = (std::fs::read_to_string(a).unwrap(), std::fs::read_to_string(b).unwrap());
    assert_eq!(a.lines().count(), b.lines().count(), "frame counts differ");
    for (x, y) in a.lines().zip(b.lines()) {
        assert_eq!(x, y, "detections differ");
    }
}
