//! Per-point time: inside the revolution, monotone along the rotation, each point's azimuth
//! that of its column, revolutions at `phase + k/f`, asynchronous sensors.

use crate::support::*;
use sim::scenario::{SensorOverrides, SensorPreset, Timing};

#[test]
fn times_lie_in_the_revolution_and_follow_the_rotation() {
    let store = store_of(&busy_objects(), 10.0);
    let world = busy_world();
    for (ccw, phase) in [(false, 0.0123), (true, 0.0871)] {
        let spec =
            spec(SensorPreset::Hdl32e, SensorOverrides { ccw: Some(ccw), ..Default::default() });
        let n = spec.azimuth_steps as f64;
        let f = spec.frequency;
        let rig = cav(&store, "ego", 0, spec.clone(), phase);
        let k = 7;
        let scan = sim::lidar::cast(&world, &store, &rig, k, Timing::Exact, 1).unwrap();
        assert!((scan.scan_start - (phase + k as f64 / f)).abs() < 1e-12);
        assert!((scan.scan_end - (phase + (k + 1) as f64 / f)).abs() < 1e-12);
        assert!(scan.points.len() > 10_000);
        assert!(
            scan.points.windows(2).all(|w| w[0].t <= w[1].t),
            "times not monotone in firing order"
        );
        let mut last_column = 0;
        for p in &scan.points {
            assert!(
                p.t >= scan.scan_start && p.t < scan.scan_end,
                "t={} outside [{}, {})",
                p.t,
                scan.scan_start,
                scan.scan_end
            );
            let j = ((p.t - scan.scan_start) * n * f).round();
            assert!(((p.t - scan.scan_start) * n * f - j).abs() < 1e-6, "time between columns");
            let j = j as u32;
            assert!(j >= last_column);
            last_column = j;
            // In the sensor frame a point lies along its beam: its azimuth is its column's.
            let az = (p.xyz[1] as f64).atan2(p.xyz[0] as f64);
            let d = sim::geometry::angle_diff(spec.column_azimuth(j), az).abs();
            let horizontal = ((p.xyz[0] as f64).powi(2) + (p.xyz[1] as f64).powi(2)).sqrt();
            assert!(
                d * horizontal < 1e-3,
                "point azimuth {az} differs from column {j}'s {}",
                spec.column_azimuth(j)
            );
        }
        // The rotation direction: azimuth decreases over time for a clockwise sensor.
        let a1 = spec.column_azimuth(1) - spec.column_azimuth(0);
        assert_eq!(a1 > 0.0, ccw);
    }
}

#[test]
fn seeded_phases_are_asynchronous_and_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("net.net.xml"), "<net/>").unwrap();
    let yaml = "name: t\nseed: 9\nduration: 5\nwarmup: 1\ntraffic: {engine: sumo, net: net.net.xml}\nagents:\n  - {id: a, kind: rsu, position: [0, 0, 0], sensor: vlp-16, mount: [0, 0, 4, 0, 0, 0]}\n  - {id: b, kind: rsu, position: [9, 0, 0], sensor: hdl-64e, mount: [0, 0, 4, 0, 0, 0]}\n  - {id: c, kind: rsu, position: [0, 9, 0], sensor: vlp-16, mount: [0, 0, 4, 0, 0, 0], phase: 0.025}\n";
    let file = dir.path().join("s.yaml");
    std::fs::write(&file, yaml).unwrap();
    let sc = sim::scenario::Scenario::load(&file, &[]).unwrap();
    let store = store_of(&[], 5.0);
    let r1 = sim::lidar::rig::SensorRig::from_scenario(&sc, &store).unwrap();
    let r2 = sim::lidar::rig::SensorRig::from_scenario(&sc, &store).unwrap();
    assert_eq!(
        r1.iter().map(|r| r.phase).collect::<Vec<_>>(),
        r2.iter().map(|r| r.phase).collect::<Vec<_>>()
    );
    assert!(r1.iter().all(|r| (0.0..r.spec.period()).contains(&r.phase)));
    assert_ne!(r1[0].phase, r1[1].phase);
    assert_eq!(r1[2].phase, 0.025);
    let other = sim::scenario::Scenario::load(&file, &["seed=10".into()]).unwrap();
    let r3 = sim::lidar::rig::SensorRig::from_scenario(&other, &store).unwrap();
    assert_ne!(r1[0].phase, r3[0].phase);
    // A phase outside [0, 1/f) is refused when the scenario loads, naming the field.
    let bad = sim::scenario::Scenario::load(&file, &["agents.2.phase=0.2".into()]).unwrap_err();
    assert!(bad.to_string().contains("agents[2].phase"), "{bad}");
}

#[test]
fn nearest_azimuth_time_is_when_the_beam_sweeps_the_object() {
    let store = store_of(&busy_objects(), 10.0);
    let spec = spec(SensorPreset::Vlp16, SensorOverrides::default());
    let rig = cav(&store, "ego", 0, spec.clone(), 0.01);
    let k = 20;
    for name in ["oncoming", "p2", "walker", "bus"] {
        let id = store.id_of(name).unwrap();
        let t = sim::frames::truth::nearest_azimuth_time(&rig, &store, id, k).unwrap();
        assert!(t >= rig.revolution_start(k) && t < rig.revolution_end(k));
        let b = store.state_at(id, t).unwrap().bbox;
        let p = rig.pose_at(&store, t).unwrap().inverse_transform_point([b.x, b.y, b.z]);
        let j = ((t - rig.revolution_start(k)) * spec.azimuth_steps as f64 * spec.frequency).round()
            as u32;
        let step = 2.0 * std::f64::consts::PI / spec.azimuth_steps as f64;
        // Within a step of the bearing (both move while the beam sweeps).
        assert!(
            sim::geometry::angle_diff(spec.column_azimuth(j), p[1].atan2(p[0])).abs() <= step,
            "{name}"
        );
    }
}

#[test]
fn a_cooperator_that_never_appears_is_left_out_but_a_missing_ego_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("net.net.xml"), "<net/>").unwrap();
    let yaml = "name: t\nduration: 5\nwarmup: 1\ntraffic: {engine: sumo, net: net.net.xml}\nagents:\n  - {id: a, kind: cav, vehicle: ego, sensor: vlp-16, mount: [0, 0, 2, 0, 0, 0]}\n  - {id: b, kind: cav, vehicle: ghost, sensor: vlp-16, mount: [0, 0, 2, 0, 0, 0]}\n";
    let file = dir.path().join("s.yaml");
    std::fs::write(&file, yaml).unwrap();
    let store = store_of(&busy_objects(), 5.0);
    let sc = sim::scenario::Scenario::load(&file, &[]).unwrap();
    let rigs = sim::lidar::rig::SensorRig::from_scenario(&sc, &store).unwrap();
    assert_eq!(rigs.iter().map(|r| r.agent.as_str()).collect::<Vec<_>>(), ["a"]);
    assert!(!sim::frames::plan_frames(&sc, &rigs, &store).unwrap().is_empty());
    let ghost_ego = sim::scenario::Scenario::load(&file, &["ego=b".into()]).unwrap();
    let e = sim::lidar::rig::SensorRig::from_scenario(&ghost_ego, &store).unwrap_err().to_string();
    assert!(e.contains("ghost") && e.contains("never appears"), "{e}");
}
