//! Real highway-env (the pinned version, in the project's Python environment) as a traffic
//! source: its y-down plane mirrored into the world, seeded determinism, frame-by-frame stepping
//! equal to highway-env's own `env.step`, clear errors, and LiDAR points on the converted boxes
//! at their own firing times.

use crate::lidar_surface::{check, Violations};
use crate::support::*;
use sim::geometry::wrap_angle;
use sim::scenario::{Scenario, SensorPreset, Timing};
use sim::traffic::{self, convert, highway::HighwaySource, RawPose, TrafficSource};

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let file = repo("scenarios").join(format!("{name}.yaml"));
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::load(&file, &o).expect("shipped scenario loads")
}

#[test]
fn vehicles_land_mirrored_in_the_world() {
    let sc = scenario("highway", &["duration=8"]);
    let mut src = HighwaySource::start(&sc).unwrap();
    let mut last: std::collections::HashMap<String, (f64, f64)> = Default::default();
    let (mut below, mut moves, mut lateral, mut agree) = (0, 0, 0, 0);
    for _ in 0..160 {
        let r = src.step().unwrap();
        assert!(r.objects.iter().any(|o| o.name == "ego"), "the controlled vehicle is `ego`");
        for o in &r.objects {
            let RawPose::HighwayEnv { position, heading } = o.pose else { panic!("{o:?}") };
            let s = convert::sample(r.t, o);
            assert_eq!((s.x, s.y), (position[0], -position[1]), "{}", o.name);
            assert_eq!(s.yaw, wrap_angle(-heading), "{}", o.name);
            let size = (o.length, o.width, o.height, o.vclass.as_str());
            assert_eq!(size, (5.0, 2.0, 1.5, "passenger"));
            assert!((s.z - 0.75).abs() < 1e-12);
            // highway-v0's lanes are at highway-env y = 0, 4, 8: below the x axis in the world.
            if position[1] > 1.0 {
                below += 1;
                assert!(s.y < -1.0, "{}: highway-env y {} is world y {}", o.name, position[1], s.y);
            }
            if let Some((x0, y0)) = last.insert(o.name.clone(), (s.x, s.y)) {
                let (dx, dy) = (s.x - x0, s.y - y0);
                let d = dx.hypot(dy);
                if d > 0.2 {
                    moves += 1;
                    // Everyone drives toward +x, along the world yaw up to the bicycle model's
                    // slip angle, atan(tan(steering) / 2) <= 0.72 rad at highway-env's largest
                    // steering (pi/3); a lane change starts with up to about 0.3 rad.
                    assert!(dx > 0.0, "{} drives toward -x", o.name);
                    let along = (dx * s.yaw.cos() + dy * s.yaw.sin()) / d;
                    assert!(
                        along > 0.72f64.cos(),
                        "{}: motion ({dx}, {dy}) vs yaw {}",
                        o.name,
                        s.yaw
                    );
                    // A lane change toward highway-env's +y moves toward world -y with a
                    // negative yaw: the sign of the lateral motion is the yaw's (but at the ends
                    // of a manoeuvre, where the slip leads the heading).
                    if dy.abs() > 0.02 && s.yaw.abs() > 0.01 {
                        lateral += 1;
                        agree += ((dy < 0.0) == (s.yaw < 0.0)) as usize;
                    }
                }
            }
        }
    }
    assert!(below > 1000, "only {below} states in the lower lanes");
    assert!(moves > 2000, "only {moves} moving steps");
    assert!(lateral > 20, "only {lateral} lane-changing steps: the mirrored yaw was not exercised");
    assert!(
        agree * 10 > lateral * 9,
        "{agree} of {lateral} lateral steps agree with the yaw's sign"
    );
}

#[test]
fn same_seed_same_trajectories_other_seed_different() {
    let run = |seed: &str| {
        let sc = scenario("merge", &["duration=3", "warmup=1", seed]);
        let (store, summary) = traffic::simulate(&sc, None, false).unwrap();
        assert_eq!(summary.objects, 5, "{summary:?}");
        sim::export::trajectories_csv(&store)
    };
    let a = run("seed=1");
    assert_eq!(a, run("seed=1"), "same seed gave different trajectories");
    assert_ne!(a, run("seed=2"), "a different seed gave the same trajectories");
    assert_eq!(a.lines().count(), 1 + 5 * 60);
}

#[test]
fn frame_stepping_is_highway_envs_own_env_step() {
    // The bridge against plain `env.step(idle)`: the states after each decision, bit for bit,
    // on highway-v0 and on intersection-v1 (which spawns and removes vehicles per decision).
    let env = sim::python_env::PythonEnv::ensure().unwrap();
    let code = r#"
import json, numpy as np, highway_bridge as hb
for env_id, cfg in [("highway-v0", {"vehicles_count": 8}), ("intersection-v1", {})]:
    ref = hb.reference(env_id, json.dumps(cfg), 5, 20, 4)
    b = hb.start(env_id, json.dumps(cfg), 5, 20, "")
    got = [b.frame() for _ in range(4 * b.period)][b.period - 1::b.period]
    b.close()
    same = all(a.shape == b.shape and np.array_equal(a, b) for a, b in zip(ref, got))
    print(env_id, "same" if same else "DIFFERENT", [len(a) for a in got])
"#;
    let out = std::process::Command::new(&env.python)
        .args(["-c", code])
        .env("PYTHONPATH", repo("sim/python"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(text.matches(" same ").count(), 2, "{text}");
    // intersection-v1 spawned during the run: its vehicle count changed between decisions.
    let counts = text.lines().find(|l| l.starts_with("intersection")).unwrap();
    let counts: Vec<&str> =
        counts.split('[').nth(1).unwrap().trim_end_matches(']').split(", ").collect();
    assert!(counts.windows(2).any(|w| w[0] != w[1]), "{text}");
}

#[test]
fn bad_environment_and_config_are_named() {
    let err = |o: &[&str]| HighwaySource::start(&scenario("highway", o)).err().unwrap().to_string();
    let e = err(&["traffic.env=highwey-v0"]);
    assert!(
        e.contains("highway.yaml")
            && e.contains("traffic.env")
            && e.contains("highwey-v0")
            && e.contains("highway-v0"),
        "{e}"
    );
    let e = err(&["traffic.config.vehicle_count=3"]);
    assert!(e.contains("traffic.config.vehicle_count") && e.contains("vehicles_count"), "{e}");
    let e = err(&["traffic.config.vehicles_count=many"]);
    assert!(e.contains("traffic.config") && e.contains("highway-v0"), "{e}");
    let e = err(&["traffic.config.simulation_frequency=15"]);
    assert!(e.contains("traffic.step_length"), "{e}");
}

#[test]
fn points_hit_the_converted_boxes_at_their_own_times() {
    // merge-v0: its static obstacle is in the world, the merging car cuts across lanes.
    let sc = scenario("merge", &["duration=4", "warmup=1"]);
    let (store, _) = traffic::simulate(&sc, None, false).unwrap();
    let world = sim::world::World::build(&sc, None).unwrap();
    let obstacle = world
        .statics
        .iter()
        .find(|b| (b.bbox.x - 310.0).abs() < 1e-9)
        .expect("the ramp's obstacle");
    assert_eq!((obstacle.bbox.y, obstacle.bbox.l), (-8.0, 2.0));
    assert!(world.statics.len() > 1, "no roadside blocks");
    let rigs = [
        cav(&store, "ego", 0, spec(SensorPreset::Hdl64e, noiseless()), 0.013),
        cav(&store, "v4", 1, spec(SensorPreset::Hdl32e, noiseless()), 0.061),
    ];
    for rig in &rigs {
        for k in [12, 25] {
            let scan = sim::lidar::cast(&world, &store, rig, k, Timing::Exact, 5).unwrap();
            let Violations { off_surface, static_inside, object_points } =
                check(&scan, rig, &store, false);
            assert!(object_points > 100, "{}: only {object_points} object points", rig.agent);
            assert_eq!(
                (off_surface, static_inside),
                (0, 0),
                "{} rev {k} of {object_points}",
                rig.agent
            );
        }
    }
}
