//! `tacood run`: the closed loop online. Each traffic step is recorded, every frame it
//! completes is cast, detected by `perception.model` (its memory carried between frames),
//! written (ground truth always, point clouds when `output.points`), scored and, with
//! `control.ego: acc`, acted on by the ego's controller before the next step. Writes into the
//! output folder: `trajectories.csv`, `summary.json`, `events.jsonl`, SUMO's logs under `sumo/`,
//! the frames under `run/<name>/`, `detections.jsonl`, `metrics.json` (AP, the loop's speed,
//! the ego's safety), `pr_curve.png`, `bev.png`, `loop.csv` and `loop.png`.

use super::acc::{Acc, EgoShape};
use super::safety::{Monitor, SafetyMetrics};
use super::sinks::{Busiest, Disk, Scorer};
use super::{Frame, LoopError, Pipeline};
use perception::detector::inference::TrainedDetector;
use perception::eval::{self, EvalConfig, EvalRange, FrameDetections, Metrics};
use perception::frame_detector::{FrameDetector, Oracle};
use perception::streamlts::online::StreamLtsDetector;
use serde_json::json;
use sim::dataset::Options;
use sim::scenario::{EgoControl, ModelKind, Scenario};
use sim::traffic::{Command, RunSummary};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What one loop produced.
#[derive(Debug)]
pub struct LoopReport {
    /// The scenario folder of the frames.
    pub dataset: PathBuf,
    pub traffic: RunSummary,
    pub generated: sim::dataset::Summary,
    pub frames: usize,
    pub metrics: Option<Metrics>,
    pub safety: Option<SafetyMetrics>,
    pub speed: LoopSpeed,
}

/// How fast the loop ran.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct LoopSpeed {
    pub wall_seconds: f64,
    pub frames_per_second: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    pub cast_seconds: f64,
    pub detect_seconds: f64,
}

/// Run the loop of `sc` into `out` with the scenario's model.
pub fn run(sc: &Scenario, out: &Path, progress: bool) -> Result<LoopReport, LoopError> {
    match sc.perception.model {
        ModelKind::SingleFrame => {
            let detector = TrainedDetector::load(&sc.perception.weights_file(sc))?;
            run_with(sc, out, progress, &detector)
        }
        ModelKind::StreamLts => {
            let detector = StreamLtsDetector::load(&sc.perception.weights_file(sc))?;
            run_with(sc, out, progress, &detector)
        }
        ModelKind::External => {
            let p = &sc.perception;
            let detector = super::external::External::start(&p.command, &sc.base_dir, p.timeout)?;
            run_with(sc, out, progress, &detector)
        }
        model => run_with(sc, out, progress, &Oracle(model)),
    }
}

/// The frame handler: detector, sinks and the controller's perception.
struct Handler<'d, D: FrameDetector> {
    detector: &'d D,
    state: D::State,
    disk: Disk,
    scorer: Scorer,
    busiest: Busiest,
    acc: Option<Acc>,
    ego_vehicle: Option<String>,
    score_threshold: f64,
    detect_seconds: f64,
}

impl<D: FrameDetector> Handler<'_, D> {
    fn frame(&mut self, f: Frame<'_>) -> Result<(), LoopError> {
        let started = Instant::now();
        let dets = self.detector.detect(&f.loop_frame(), &mut self.state)?;
        self.detect_seconds += started.elapsed().as_secs_f64();
        self.disk.frame(&f)?;
        self.scorer.frame(f.record, &dets);
        self.busiest.frame(&f, &dets);
        if let (Some(acc), Some(v)) = (self.acc.as_mut(), self.ego_vehicle.as_deref()) {
            // The ego's own speed then (odometry, not perception).
            let speed = f
                .store
                .id_of(v)
                .and_then(|id| f.store.state_at(id, f.record.t_aligned).ok())
                .map_or(0.0, |s| s.speed);
            acc.perceive(f.record.t_aligned, &dets, speed, self.score_threshold);
        }
        Ok(())
    }
}

/// A run folder of another scenario is never overwritten: refused before anything runs.
fn claim(sc: &Scenario, out: &Path, run_dir: &Path) -> Result<(), LoopError> {
    let mine = Scenario { perception: Default::default(), ..sc.clone() }.resolved_yaml();
    let theirs = run_dir.join("scenario.yaml");
    match std::fs::read_to_string(&theirs) {
        Ok(y) if y != mine => Err(LoopError::Output {
            path: out.to_path_buf(),
            message: format!(
                "holds the run of another scenario ({} differs); remove it or choose another --out",
                theirs.display()
            ),
        }),
        // The same scenario: its frames are deterministic, so the run starts afresh (or
        // resumes the point clouds already written, when asked for them).
        Ok(_) if run_dir.join("frames.jsonl").exists() => {
            let fj = run_dir.join("frames.jsonl");
            std::fs::remove_file(&fj).map_err(|source| LoopError::Io { path: fj, source })
        }
        _ => Ok(()),
    }
}

pub fn run_with<D: FrameDetector>(
    sc: &Scenario,
    out: &Path,
    progress: bool,
    detector: &D,
) -> Result<LoopReport, LoopError> {
    // The frames depend on everything but the perception section.
    let sim_sc = Scenario { perception: Default::default(), ..sc.clone() };
    let opts =
        Options { split: "run".into(), progress: false, render: false, points: sc.output.points };
    let run_dir = sim::dataset::scenario_dir(sc, out, "run")?;
    claim(sc, out, &run_dir)?;
    let disk = Disk::open(&sim_sc, out, &opts)?;
    // What a `kill -9` of an earlier run cut off mid-write beside the run's files (those in
    // the run's dataset folder the dataset writer removes).
    sim::cleanup::remove_dead_temporaries(out);
    let recorded = disk.writer.resume();
    let mut pipe = Pipeline::start(sc, Some(&out.join("sumo")))?;
    let started = Instant::now();
    let ego_agent = sc.ego_agent();
    let ego_vehicle = ego_agent.and_then(|a| a.vehicle.clone());
    let mut h = Handler {
        detector,
        state: D::State::default(),
        disk,
        scorer: Scorer::default(),
        busiest: Busiest::default(),
        acc: None,
        ego_vehicle: ego_vehicle.clone(),
        score_threshold: sc.perception.score_threshold,
        detect_seconds: 0.0,
    };
    let acc_on = sc.control.ego == EgoControl::Acc;
    let mut monitor =
        Monitor::new(ego_vehicle.as_deref().unwrap_or(""), sc.control.acc.corridor_half_width);
    // Per scripted event: started, held.
    let mut scripted = vec![(false, false); sc.control.scripted.len()];
    let dt = sc.traffic.step_length;
    let bar = sim::traffic::step_bar(pipe.total_steps(), progress, "steps");
    bar.set_message("loop");
    let resume = move |rigs: &[sim::lidar::rig::SensorRig], plan: &sim::frames::FramePlan| {
        recorded.reusable(rigs, plan)
    };
    let on_disk: Option<super::OnDisk<'_>> = sc.output.points.then_some(&resume);
    let looped = (|| -> Result<(), LoopError> {
        while !pipe.done() {
            pipe.step(on_disk, &mut |f| h.frame(f))?;
            let t = pipe.time();
            let view = match &ego_vehicle {
                Some(v) => pipe.source_mut().view(v)?,
                None => None,
            };
            let mut decision = None;
            if let (true, Some(v), Some(view)) = (acc_on, &ego_vehicle, &view) {
                if h.acc.is_none() {
                    let id = pipe.store().id_of(v).expect("the ego is in the network");
                    let info = &pipe.store().track(id).expect("known id").info;
                    let mount = ego_agent.map(|a| a.mount).unwrap_or_default();
                    h.acc = Some(Acc::new(
                        sc.control.acc.clone(),
                        EgoShape { length: info.length, width: info.width, mount },
                    ));
                }
                let acc = h.acc.as_mut().expect("made above");
                // The ACC drives from the first frame on (SUMO drives the warm-up, in which
                // there is nothing perceived to act on).
                if acc.perceived() {
                    if !acc.in_control {
                        pipe.source_mut().take_control(v)?;
                        acc.in_control = true;
                    }
                    let d = acc.decide(t, dt, view);
                    let c = Command::Speed { vehicle: v.clone(), speed: d.speed };
                    pipe.source_mut().apply(&c)?;
                    decision = Some(d);
                }
            }
            for (s, (started, held)) in sc.control.scripted.iter().zip(&mut scripted) {
                if *started && (*held || !s.hold) {
                    continue;
                }
                let present = pipe.source_mut().view(&s.vehicle)?.is_some();
                if !*started && t + 1e-9 >= s.at && present {
                    let c = Command::SlowDown {
                        vehicle: s.vehicle.clone(),
                        speed: s.speed,
                        duration: s.duration,
                    };
                    pipe.source_mut().apply(&c)?;
                    *started = true;
                } else if *started && t + 1e-9 >= s.at + s.duration && present {
                    let c = Command::Speed { vehicle: s.vehicle.clone(), speed: s.speed };
                    pipe.source_mut().apply(&c)?;
                    *held = true;
                }
            }
            monitor.observe(pipe.store(), view.as_ref(), decision.as_ref());
            bar.inc(1);
        }
        pipe.finish(on_disk, &mut |f| h.frame(f))?;
        Ok(())
    })();
    bar.finish_and_clear();
    if let Err(e) = looped {
        // What was scored so far is kept.
        let dets_path = out.join("detections.jsonl");
        eval::write_detections(&dets_path, &h.scorer.detections)
            .map_err(|source| LoopError::Io { path: dets_path, source })?;
        let metrics = score(sc, &h.scorer.truth, &h.scorer.detections);
        let extra = [("complete", json!(false)), ("error", json!(e.to_string()))];
        let path = out.join("metrics.json");
        metrics.write_json(&path, &extra).map_err(|source| LoopError::Io { path, source })?;
        return Err(e);
    }
    let wall = started.elapsed().as_secs_f64();
    let traffic = pipe.recorder.summary(sc, started);
    let store = pipe.store();
    write(out, "trajectories.csv", sim::export::trajectories_csv(store).as_bytes())?;
    write(
        out,
        "summary.json",
        serde_json::to_string_pretty(&traffic).expect("summary").as_bytes(),
    )?;
    write(out, "events.jsonl", sim::jsonl::to_string(&store.events).as_bytes())?;
    let frames = pipe.frames;
    let speed = LoopSpeed {
        wall_seconds: wall,
        frames_per_second: frames as f64 / wall.max(1e-9),
        realtime_factor: sc.duration / wall.max(1e-9),
        cast_seconds: pipe.cast_seconds,
        detect_seconds: h.detect_seconds,
    };
    let Handler { disk, scorer, busiest, .. } = h;
    let generated = disk.finish(store)?;
    let has_ego_vehicle = ego_vehicle.is_some() && !monitor.rows().is_empty();
    if has_ego_vehicle {
        write(out, "loop.csv", monitor.csv().as_bytes())?;
        write(out, "loop.png", &monitor.plot_png().map_err(LoopError::Plot)?)?;
    }
    let safety = has_ego_vehicle.then(|| monitor.metrics().clone());
    if sc.agents.is_empty() {
        return Ok(LoopReport {
            dataset: run_dir,
            traffic,
            generated,
            frames,
            metrics: None,
            safety,
            speed,
        });
    }
    let dets_path = out.join("detections.jsonl");
    eval::write_detections(&dets_path, &scorer.detections)
        .map_err(|source| LoopError::Io { path: dets_path, source })?;
    let metrics = score(sc, &scorer.truth, &scorer.detections);
    let mut extra = vec![
        ("model", json!(sc.perception.model)),
        ("latency", json!(sc.communication.latency)),
        ("scenario", json!(sc.name)),
        ("control", json!(sc.control.ego)),
        ("complete", json!(true)),
        ("frames_per_second", json!(speed.frames_per_second)),
        ("realtime_factor", json!(speed.realtime_factor)),
        ("loop", serde_json::to_value(speed).expect("speed")),
    ];
    if let Some(s) = &safety {
        extra.push(("safety", serde_json::to_value(s).expect("safety")));
    }
    let path = out.join("metrics.json");
    metrics.write_json(&path, &extra).map_err(|source| LoopError::Io { path, source })?;
    let png = eval::plot::pr_plot_png(&metrics).map_err(|e| LoopError::Plot(e.to_string()))?;
    write(out, "pr_curve.png", &png)?;
    if let Some(png) = busiest.render(store)? {
        write(out, "bev.png", &png)?;
    }
    Ok(LoopReport {
        dataset: run_dir,
        traffic,
        generated,
        frames,
        metrics: Some(metrics),
        safety,
        speed,
    })
}

/// The scenario's scoring (`perception.eval_range`, `classes`, `score_threshold`).
pub fn score(sc: &Scenario, truth: &[eval::GtFrame], dets: &[FrameDetections]) -> Metrics {
    let pairs = eval::pair_frames(truth, dets).expect("every detected frame has its truth");
    let r = sc.perception.eval_range;
    let mut cfg = EvalConfig {
        range: EvalRange { min: [r[0], r[1], r[2]], max: [r[3], r[4], r[5]] },
        classes: sc.perception.classes,
        ..EvalConfig::default()
    };
    cfg.nms.score_threshold = sc.perception.score_threshold;
    eval::evaluate(&pairs, &cfg)
}

fn write(out: &Path, name: &str, bytes: &[u8]) -> Result<(), LoopError> {
    let path = out.join(name);
    sim::export::atomic_write(&path, bytes).map_err(|source| LoopError::Io { path, source })
}
