//! Shared scenes for the LiDAR tests: trajectory stores filled programmatically.
#![allow(dead_code)]

use sim::dataset::Options;
use sim::geometry::{Box3, Pose};
use sim::lidar::preset::SensorSpec;
use sim::lidar::rig::{Mounting, SensorRig};
use sim::scenario::{AgentKind, Scenario, SensorOverrides, SensorPreset};
use sim::trajectory::{ObjectClass, ObjectInfo, Sample, TrajectoryStore};
use sim::world::{StaticBlock, Surface, World};
use std::path::{Path, PathBuf};

pub const STEP: f64 = 0.05;

/// Motion of one object: box-centre (x, y) and yaw at time t.
pub type Motion = Box<dyn Fn(f64) -> (f64, f64, f64)>;

pub struct Obj {
    pub name: &'static str,
    pub vclass: &'static str,
    pub size: [f64; 3],
    pub span: (f64, f64),
    pub motion: Motion,
}

/// Sample every object at the store's step (as a traffic source would).
pub fn store_of(objs: &[Obj], t_end: f64) -> TrajectoryStore {
    let mut store = TrajectoryStore::new(STEP);
    let steps = (t_end / STEP).round() as usize;
    for s in 0..=steps {
        let t = s as f64 * STEP;
        for o in objs {
            if t < o.span.0 - 1e-9 || t > o.span.1 + 1e-9 {
                continue;
            }
            let (x, y, yaw) = (o.motion)(t);
            let (x2, y2, _) = (o.motion)(t + 1e-3);
            let speed = ((x2 - x).powi(2) + (y2 - y).powi(2)).sqrt() / 1e-3;
            let [l, w, h] = o.size;
            store.record(
                t,
                |id| ObjectInfo {
                    id,
                    name: o.name.into(),
                    class: ObjectClass::from_vclass(o.vclass),
                    vclass: o.vclass.into(),
                    type_id: o.vclass.into(),
                    length: l,
                    width: w,
                    height: h,
                },
                o.name,
                Sample { t, x, y, z: h / 2.0, yaw, speed },
            );
        }
    }
    store
}

pub fn car(name: &'static str, motion: Motion) -> Obj {
    Obj { name, vclass: "passenger", size: [4.5, 1.8, 1.5], span: (0.0, 10.0), motion }
}

/// A busy intersection: the ego driving east at 15 m/s, cross traffic at up to 20 m/s in both
/// directions, a car turning left (yaw changing), a bus, pedestrians, parked cars.
pub fn busy_objects() -> Vec<Obj> {
    let mut v = vec![
        car("ego", Box::new(|t| (-30.0 + 15.0 * t, -1.6, 0.0))),
        car("oncoming", Box::new(|t| (40.0 - 18.0 * t, 1.6, std::f64::consts::PI))),
        car("north", Box::new(|t| (1.6, -45.0 + 20.0 * t, std::f64::consts::FRAC_PI_2))),
        car("south", Box::new(|t| (-1.6, 35.0 - 12.0 * t, -std::f64::consts::FRAC_PI_2))),
        car("follower", Box::new(|t| (-42.0 + 15.0 * t, -1.6, 0.0))),
        // Circling the junction counter-clockwise on a 12 m radius at 8 m/s (yaw changing).
        car(
            "turner",
            Box::new(|t| {
                let a = -std::f64::consts::FRAC_PI_2 + t * 8.0 / 12.0;
                (12.0 * a.cos(), 12.0 * a.sin(), a + std::f64::consts::FRAC_PI_2)
            }),
        ),
        Obj {
            name: "bus",
            vclass: "bus",
            size: [12.0, 2.5, 3.4],
            span: (0.0, 10.0),
            motion: Box::new(|t| (60.0 - 10.0 * t, 5.0, std::f64::consts::PI)),
        },
        Obj {
            name: "walker",
            vclass: "pedestrian",
            size: [0.5, 0.7, 1.75],
            span: (0.0, 10.0),
            motion: Box::new(|t| (8.0, -8.0 + 1.3 * t, std::f64::consts::FRAC_PI_2)),
        },
        Obj {
            name: "walker2",
            vclass: "pedestrian",
            size: [0.5, 0.7, 1.75],
            span: (0.0, 10.0),
            motion: Box::new(|t| (-7.0 + 1.1 * t, 7.5, 0.0)),
        },
    ];
    for i in 0..6 {
        let x = -25.0 + 9.0 * i as f64;
        v.push(Obj {
            name: ["p0", "p1", "p2", "p3", "p4", "p5"][i],
            vclass: "passenger",
            size: [4.2, 1.8, 1.5],
            span: (0.0, 10.0),
            motion: Box::new(move |_| (x, -6.5, 0.0)),
        });
    }
    v
}

pub fn busy_world() -> World {
    let mut w = World::flat(0.0);
    for (x, y, l, wd, h) in [
        (-20.0, 20.0, 14.0, 12.0, 12.0),
        (22.0, 22.0, 16.0, 16.0, 20.0),
        (22.0, -22.0, 12.0, 18.0, 8.0),
        (-22.0, -22.0, 14.0, 10.0, 15.0),
    ] {
        w.statics.push(StaticBlock::solid(
            Box3 { x, y, z: h / 2.0, l, w: wd, h, yaw: 0.1 },
            Surface::Building,
        ));
    }
    w
}

pub fn spec(preset: SensorPreset, o: SensorOverrides) -> SensorSpec {
    SensorSpec::preset(preset).with_overrides(&o).unwrap()
}

pub fn noiseless() -> SensorOverrides {
    SensorOverrides { range_noise: Some(0.0), ..Default::default() }
}

pub fn cav(
    store: &TrajectoryStore,
    vehicle: &str,
    index: usize,
    spec: SensorSpec,
    phase: f64,
) -> SensorRig {
    SensorRig {
        agent: format!("cav{index}"),
        kind: AgentKind::Cav,
        index,
        spec,
        mount: Pose { z: 1.9, ..Default::default() },
        mounting: Mounting::Carrier(store.id_of(vehicle).unwrap()),
        phase,
    }
}

pub fn rsu(index: usize, spec: SensorSpec, at: [f64; 3], phase: f64) -> SensorRig {
    SensorRig {
        agent: format!("rsu{index}"),
        kind: AgentKind::Rsu,
        index,
        spec,
        mount: Pose { z: 4.0, ..Default::default() },
        mounting: Mounting::Fixed(Pose {
            x: at[0],
            y: at[1],
            z: at[2] + 4.0,
            ..Default::default()
        }),
        phase,
    }
}

/// A small car-like OBJ (body and cabin, y up, front towards +z) standing in for the wheel's
/// meshes, so mesh tests run without the Python environment.
pub const CAR_OBJ: &str = "\
v -1 0 -2\nv 1 0 -2\nv 1 0 2\nv -1 0 2\nv -1 1 -2\nv 1 1 -2\nv 1 1 2\nv -1 1 2\n\
v -0.8 1 -1.2\nv 0.8 1 -1.2\nv 0.8 1 0.6\nv -0.8 1 0.6\nv -0.7 1.7 -1.0\nv 0.7 1.7 -1.0\nv 0.7 1.7 0.3\nv -0.7 1.7 0.3\n\
f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 2 6 7 3\nf 3 7 8 4\nf 4 8 5 1\n\
f 13 16 15 14\nf 9 13 14 10\nf 10 14 15 11\nf 11 15 16 12\nf 12 16 13 9\n";

pub fn world_with_mesh() -> World {
    let mut w = busy_world();
    let m = sim::world::mesh::parse_obj(CAR_OBJ, "test-car.obj").unwrap();
    w.models.insert("car-normal-citrus", std::sync::Arc::new(m));
    w
}

/// A scenario of three agents over `busy_objects` (its network is a stub: the store is
/// filled by hand, SUMO never runs).
pub const BUSY_YAML: &str = "name: busy\nseed: 3\nduration: 3.0\nwarmup: 2.0\n\
traffic: {engine: sumo, net: net.net.xml}\n\
agents:\n\
  - {id: ego, kind: cav, vehicle: ego, sensor: hdl-64e, mount: [0, 0, 1.9, 0, 0, 0]}\n\
  - {id: north, kind: cav, vehicle: north, sensor: vlp-16, mount: [0.5, 0, 1.8, 0, 0, 0]}\n\
  - {id: pole, kind: rsu, position: [6, 6, 0], sensor: os-128, mount: [0, 0, 5, 0, 0, 0.7]}\n\
lidar: {defaults: {azimuth_steps: 400}}\n\
communication: {latency: 0.05, range: 100}\n";

pub fn busy_scenario(dir: &Path, overrides: &[String]) -> Scenario {
    std::fs::write(dir.join("net.net.xml"), "<net/>").unwrap();
    std::fs::write(dir.join("busy.yaml"), BUSY_YAML).unwrap();
    Scenario::load(&dir.join("busy.yaml"), overrides).unwrap()
}

/// Dataset options of the tests: split `train`, quiet.
pub fn dataset_opts() -> Options {
    Options { split: "train".into(), progress: false, render: false, points: true }
}

/// `rel` from the repository root (the scenarios, the perception configs). This file is
/// compiled into `sim`'s tests and the root crate's, so the root is the manifest's folder or
/// the one above it, whichever holds `scenarios/`.
pub fn repo(rel: &str) -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let root = if here.join("scenarios").is_dir() { here.to_path_buf() } else { here.join("..") };
    root.join(rel)
}

/// Every file under `root` (path relative to it, bytes), sorted by path.
pub fn files(root: &Path) -> Vec<(String, Vec<u8>)> {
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
