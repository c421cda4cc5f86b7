//! The shipped StreamLTS (`perception/weights/streamlts_cpu.*`) on scenes cast by the real
//! LiDAR (issue 13): a car hidden from the ego by a wall and seen by a cooperator on the far
//! side, and the same car crossing at 15 m/s while the cooperator's scan runs 50 ms off the
//! ego's and reaches it 100 ms late.
//!
//! Each scene is a hand-filled trajectory store (no SUMO) over a flat world with one building
//! block and the wheel's passenger mesh, cast for every agent at its own tick and phase by
//! `sim::dataset::scan_frame` (per-point firing times, objects posed at each column's time),
//! with the frame records of `sim::frames::ground_truth`, then fed frame after frame, memory
//! carried, through `FrameDetector::detect` of `StreamLtsDetector`: the loop's own path
//! (`online.rs`: each agent's points in the ego sensor frame at `t_aligned`, its azimuth table).

use crate::support::*;
use perception::eval::matching::{iou_matrix, match_greedy};
use perception::eval::tp_errors::TpError;
use perception::frame_detector::{FrameDetector, LoopFrame};
use perception::streamlts::online::{StreamLtsDetector, StreamMemory};
use sim::frames::FrameRecord;
use sim::geometry::Box3;
use sim::lidar::scan::Point;
use sim::python_env::PythonEnv;
use sim::trajectory::{ObjectId, TrajectoryStore};
use sim::world::{StaticBlock, Surface, World};
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;

/// Frames (ego revolutions at 10 Hz from the warm-up at 0.5 s); the first `WARM_UP` fill the
/// memory (the model trained on 4-frame windows: 3 warm-up frames) and are not scored.
const FRAMES: usize = 8;
const WARM_UP: usize = 3;

/// The wall: a building block 1 m thick and 4 m high across the ego's view at x = 10 m.
fn wall() -> Box3 {
    Box3 { x: 10.0, y: 0.0, z: 2.0, l: 1.0, w: 20.0, h: 4.0, yaw: 0.0 }
}

/// A scene's frames (record and every agent's cloud, ego first), its trajectories and the
/// target car's id.
struct Scene {
    frames: Vec<(FrameRecord, Vec<Vec<Point>>)>,
    store: TrajectoryStore,
    target: ObjectId,
}

/// The scene: the ego (a CAV parked at the origin facing +x, HDL-64E at 1.8 m, phase 0), the
/// wall, the target car 22 m away behind it (`target(t)`: box centre and yaw) and the
/// cooperator (a CAV parked at (34, 3) facing the wall, HDL-64E at 1.8 m, 12 m from the
/// target's lane) with its phase and the communication latency.
fn cast_scene(target: Motion, coop_phase: f64, latency: f64) -> Scene {
    cast_scene_with(target, coop_phase, latency, &[wall()])
}

/// `cast_scene` with other building blocks than the wall.
fn cast_scene_with(target: Motion, coop_phase: f64, latency: f64, walls: &[Box3]) -> Scene {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("net.net.xml"), "<net/>").unwrap();
    let duration = 0.5 + FRAMES as f64 * 0.1;
    let yaml = format!(
        "name: wall\nseed: 11\nduration: {duration}\nwarmup: 0.5\n\
         traffic: {{engine: sumo, net: net.net.xml}}\n\
         agents:\n\
         \x20 - {{id: ego, kind: cav, vehicle: ego, sensor: hdl-64e, mount: [0, 0, 1.8, 0, 0, 0], phase: 0.0}}\n\
         \x20 - {{id: coop, kind: cav, vehicle: coop, sensor: hdl-64e, mount: [0, 0, 1.8, 0, 0, 0], phase: {coop_phase}}}\n\
         lidar: {{timing: exact}}\n\
         communication: {{latency: {latency}, range: 100}}\n"
    );
    let sc = sim::scenario::Scenario::from_str(&yaml, &tmp.path().join("wall.yaml"), &[]).unwrap();
    let objs = vec![
        car("ego", Box::new(|_| (0.0, 0.0, 0.0))),
        car("coop", Box::new(|_| (34.0, 3.0, PI))),
        car("target", target),
    ];
    let store = store_of(&objs, duration + 0.5);
    let mut world = World::flat(0.0);
    for w in walls {
        world.statics.push(StaticBlock::solid(*w, Surface::Building));
    }
    // The generated datasets' passenger mesh (the eclipse-sumo wheel's), as `World::build`
    // loads it.
    let env = PythonEnv::ensure().expect("the project's Python environment (the car mesh)");
    let mesh = sim::world::mesh::load_obj(&env.mesh_dir().join("car-normal-citrus.obj")).unwrap();
    world.models.insert("car-normal-citrus", std::sync::Arc::new(mesh));

    let rigs = sim::lidar::rig::SensorRig::from_scenario(&sc, &store).unwrap();
    let plans = sim::frames::plan_frames(&sc, &rigs, &store).unwrap();
    assert_eq!(plans.len(), FRAMES);
    let mut frames = Vec::new();
    for plan in &plans {
        assert_eq!(plan.contributions.len(), 2, "the cooperator contributes to every frame");
        let none = vec![None; plan.contributions.len()];
        let scans =
            sim::dataset::scan_frame(&sc, &world, &store, &rigs, plan, &none, &mut Vec::new())
                .unwrap();
        let rec = sim::frames::ground_truth(&rigs, &store, plan, &scans.stats).unwrap();
        frames.push((rec, scans.clouds));
    }
    let target = store.id_of("target").unwrap();
    Scene { frames, store, target }
}

/// The shipped weights, or `TACOOD_STREAMLTS_WEIGHTS` (a `.safetensors` with its `.yaml`
/// beside it) to hold a trained candidate to the same scenes.
fn detector() -> StreamLtsDetector {
    let w = match std::env::var_os("TACOOD_STREAMLTS_WEIGHTS") {
        Some(p) => std::path::PathBuf::from(p),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/streamlts_cpu.safetensors"),
    };
    StreamLtsDetector::load(&w).unwrap_or_else(|e| panic!("{}: {e}", w.display()))
}

/// Every frame in order through the loop's detector, memory carried; `clouds` chooses what of
/// each frame's clouds (ego first) the model gets. Detections: (box, score) by descending score.
fn detect(
    det: &StreamLtsDetector,
    scene: &Scene,
    clouds: impl Fn(&[Vec<Point>]) -> Vec<Vec<Point>>,
) -> Vec<Vec<(Box3, f64)>> {
    let mut memory = StreamMemory::default();
    scene
        .frames
        .iter()
        .map(|(rec, c)| {
            let clouds = clouds(c);
            let frame = LoopFrame { record: rec, clouds: &clouds, store: &scene.store };
            let d = det.detect(&frame, &mut memory).unwrap();
            d.boxes.into_iter().zip(d.scores).collect()
        })
        .collect()
}

/// The target's aligned box (ego sensor frame at `t_aligned`) in `rec`.
fn aligned(rec: &FrameRecord, target: ObjectId) -> Box3 {
    rec.objects.iter().find(|o| o.id == target).unwrap().box_aligned_ego
}

/// The detection matched to the target (conventions.md "Detection scoring" 3: detections in
/// descending score take the unmatched ground truth of highest rotated BEV IoU, every
/// non-ego object of the frame competing), if any at IoU >= 0.5.
fn matched(rec: &FrameRecord, dets: &[(Box3, f64)], target: ObjectId) -> Option<Box3> {
    let gts: Vec<&sim::frames::ObjectRecord> = rec.objects.iter().filter(|o| !o.is_ego).collect();
    let gt_boxes: Vec<Box3> = gts.iter().map(|o| o.box_aligned_ego).collect();
    let preds: Vec<Box3> = dets.iter().map(|d| d.0).collect();
    let m = match_greedy(&iou_matrix(&preds, &gt_boxes), gt_boxes.len(), 0.5);
    let t = gts.iter().position(|o| o.id == target).unwrap();
    m.iter().position(|g| *g == Some(t)).map(|i| preds[i])
}

/// Recall of the target over the scored frames.
fn recall(scene: &Scene, dets: &[Vec<(Box3, f64)>]) -> f64 {
    let hits = scene.frames[WARM_UP..]
        .iter()
        .zip(&dets[WARM_UP..])
        .filter(|((rec, _), d)| matched(rec, d, scene.target).is_some())
        .count();
    hits as f64 / (FRAMES - WARM_UP) as f64
}

/// Per frame: the target's points per agent and the detections within 6 m of it.
fn describe(scene: &Scene, dets: &[Vec<(Box3, f64)>], what: &str) {
    for ((rec, clouds), d) in scene.frames.iter().zip(dets) {
        let g = aligned(rec, scene.target);
        let hits: Vec<usize> =
            clouds.iter().map(|c| c.iter().filter(|p| p.object == scene.target).count()).collect();
        let near: Vec<String> = d
            .iter()
            .filter(|(b, _)| (b.x - g.x).hypot(b.y - g.y) < 6.0)
            .map(|(b, s)| {
                format!(
                    "({:.2},{:.2}) yaw {:.2} s {s:.2} iou {:.2}",
                    b.x,
                    b.y,
                    b.yaw,
                    perception::boxes::rotated_bev_iou(b, &g)
                )
            })
            .collect();
        eprintln!(
            "{what} frame {}: target ({:.2},{:.2}) points per agent {hits:?}; near: {near:?}",
            rec.frame, g.x, g.y
        );
    }
}

/// A parked car behind the wall: the ego sees none of its points, the cooperator ~1,460.
/// Fails if the fusion ignored the cooperator (fused recall ~0), if the ego saw through the
/// wall or the detector invented the car from the wall (ego-only recall > 0), or if the fused
/// box came from anything but the cooperator's points on the car, e.g. its other points or
/// the memory (recall with those points removed > 0). A control without the wall checks that
/// the ego alone finds this car when it sees it (so its zero behind the wall is the wall's).
#[test]
#[ignore = "a model target the shipped weights miss: the fused box is found (stages 4 and 7: \
            score 0.59-0.75, 0.0-0.3 m off) but TempFusion's LQDet turns its yaw 77-89 degrees \
            off (IoU 0.25-0.27), recall 0; ego-only 0 and points removed 0 hold, the no-wall \
            control (1.0 with stage 3) gets 0 (IoU 0.40-0.51, 0.5-0.9 m off laterally); \
            relative yaw codes (stage 3q, not shipped: AP@0.7 halves) pass it, a heading \
            embedding does not (results/streamlts/README.md, 'Physical tests', 'Relative yaw \
            codes', 'Session 12', 'Session 17')"]
fn a_car_hidden_by_a_wall_is_found_through_the_cooperator_only() {
    let started = std::time::Instant::now();
    let parked = || -> Motion { Box::new(|_| (22.0, 0.0, FRAC_PI_2)) };
    let scene = cast_scene(parked(), 0.03, 0.0);
    let open = cast_scene_with(parked(), 0.03, 0.0, &[]);
    for (rec, clouds) in &scene.frames {
        let on = |i: usize| clouds[i].iter().filter(|p| p.object == scene.target).count();
        assert_eq!(on(0), 0, "frame {}: the ego sees through the wall", rec.frame);
        assert!(on(1) > 500, "frame {}: the cooperator sees {} points of it", rec.frame, on(1));
    }
    let det = detector();
    let target = scene.target;
    let fused = detect(&det, &scene, |c| c.to_vec());
    let ego_only = detect(&det, &scene, |c| c[..1].to_vec());
    let without = detect(&det, &scene, |c| {
        let mut c = c.to_vec();
        c[1].retain(|p| p.object != target);
        c
    });
    let control = detect(&det, &open, |c| c[..1].to_vec());
    let r = [&fused, &ego_only, &without].map(|d| recall(&scene, d));
    let r_control = recall(&open, &control);
    describe(&scene, &fused, "fused");
    describe(&open, &control, "no wall, ego only");
    eprintln!(
        "recall@0.5 over the last {} frames: ego-only {:.2}, fused {:.2}, cooperator's points \
         on the car removed {:.2}; no wall, ego only {r_control:.2} ({:.1} s)",
        FRAMES - WARM_UP,
        r[1],
        r[0],
        r[2],
        started.elapsed().as_secs_f64()
    );
    assert!(r_control >= 0.8, "the ego alone misses the car it sees: recall {r_control}");
    assert_eq!(r[1], 0.0, "ego-only recall behind the wall");
    assert_eq!(r[2], 0.0, "recall without the cooperator's points on the car");
    assert!(r[0] >= 0.8, "fused recall {}", r[0]);
}

/// The car crosses behind the wall at 15 m/s (seen by the cooperator only); the cooperator's
/// revolutions start 50 ms after the ego's and reach it 100 ms late, so its points are
/// 150-250 ms old: the car it saw lies ~3 m behind where it is at `t_aligned`. Fails if the
/// fused box were drawn where the cooperator observed the car (the age of its points ignored,
/// or the box placed at their time): that is > 0.5 m from the aligned box (asserted, else the
/// test would prove nothing).
#[test]
#[ignore = "a model target the shipped weights miss: no fused box above 0.5 for this \
            cooperator-only car at 15 m/s, 150 ms late (stages 3, 4 and 7 alike; with the \
            zero-padded SpatialFusion the best row scored 0.25-0.40, 1.5-2.5 m behind the aligned \
            centre, the observed one 3.0 m; results/streamlts/README.md, 'Physical tests')"]
fn a_late_misaligned_cooperator_gives_the_box_at_the_aligned_time() {
    let started = std::time::Instant::now();
    let v = 15.0;
    let scene = cast_scene(Box::new(move |t| (22.0, -12.0 + v * t, FRAC_PI_2)), 0.05, 0.1);
    let det = detector();
    let fused = detect(&det, &scene, |c| c.to_vec());
    describe(&scene, &fused, "fused");
    let mut worst: f64 = 0.0;
    for ((rec, clouds), d) in scene.frames.iter().zip(&fused).skip(WARM_UP) {
        assert_eq!(clouds[0].iter().filter(|p| p.object == scene.target).count(), 0);
        let coop = &rec.agents[1];
        assert!((rec.t_aligned - coop.scan_end - 0.15).abs() < 1e-6, "the cooperator's scan");
        let o = rec.objects.iter().find(|o| o.id == scene.target).unwrap();
        let g = o.box_aligned_ego;
        let seen = o.observed.iter().find(|s| s.agent == "coop").unwrap();
        assert!(seen.num_points > 500, "the cooperator sees {} points", seen.num_points);
        let obs = seen.bbox.in_frame(&rec.ego_pose_aligned);
        let obs_off = (obs.x - g.x).hypot(obs.y - g.y);
        assert!(obs_off > 0.5, "observed only {obs_off} m from the aligned box");
        // The car's fused box: the best-scoring detection near both its positions.
        let mid = [(g.x + obs.x) / 2.0, (g.y + obs.y) / 2.0];
        let b = d.iter().find(|(b, _)| (b.x - mid[0]).hypot(b.y - mid[1]) < 4.0).map(|d| d.0);
        let Some(b) = b else {
            eprintln!(
                "frame {}: observed {:.3} s before t_aligned, {obs_off:.2} m off; no fused box",
                rec.frame,
                rec.t_aligned - seen.time
            );
            worst = f64::INFINITY;
            continue;
        };
        let (to_aligned, to_observed) =
            ((b.x - g.x).hypot(b.y - g.y), (b.x - obs.x).hypot(b.y - obs.y));
        let e = TpError::of(&b, &g);
        eprintln!(
            "frame {}: observed {:.3} s before t_aligned, {obs_off:.2} m off; fused box \
             {to_aligned:.2} m from the aligned centre (longitudinal {:.2}, lateral {:.2}), \
             {to_observed:.2} m from the observed one",
            rec.frame,
            rec.t_aligned - seen.time,
            e.longitudinal,
            e.lateral
        );
        assert!(to_aligned < to_observed, "frame {}: the box is the observed one", rec.frame);
        worst = worst.max(to_aligned);
    }
    eprintln!(
        "worst distance to the aligned centre {worst:.2} m ({:.1} s)",
        started.elapsed().as_secs_f64()
    );
    assert!(worst <= 0.3, "fused box {worst:.2} m from the aligned centre");
}
