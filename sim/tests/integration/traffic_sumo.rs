//! Real SUMO (libsumo, in process) on the shipped small scenarios. libsumo holds global state,
//! so the tests of this file take turns through one lock.

use sim::geometry::angle_diff;
use sim::scenario::Scenario;
use sim::traffic::{self, convert, sumo::SumoSource, TrafficSource};

use std::sync::Mutex;

static SUMO: Mutex<()> = Mutex::new(());

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let file = crate::support::repo("scenarios").join(format!("{name}.yaml"));
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::load(&file, &o).expect("shipped scenario loads")
}

pub(crate) fn lock() -> std::sync::MutexGuard<'static, ()> {
    SUMO.lock().unwrap_or_else(|e| e.into_inner())
}

#[test]
fn box_centre_matches_sumo_lane_geometry() {
    let _g = lock();
    let sc = scenario("intersection", &["duration=20"]);
    let dir = tempfile::tempdir().unwrap();
    let mut src = SumoSource::start(&sc, dir.path()).unwrap();
    let mut checked = 0;
    for _ in 0..300 {
        let r = src.step().unwrap();
        for o in &r.objects {
            if o.vclass == "pedestrian" {
                continue;
            }
            let s = convert::sample(r.t, o);
            let traffic::RawPose::Sumo { front: sumo_front, .. } = o.pose else {
                panic!("SUMO reports SUMO poses")
            };
            let Some([front, back]) = src.vehicle_front_back(&o.name).unwrap() else { continue };
            let along = ((front[0] - back[0]).powi(2) + (front[1] - back[1]).powi(2)).sqrt();
            // Only where SUMO's back point is a full length behind on a straight piece of lane.
            if (along - o.length).abs() > 1e-3 {
                continue;
            }
            let (cx, cy) = ((front[0] + back[0]) / 2.0, (front[1] + back[1]) / 2.0);
            assert!(
                (s.x - cx).abs() < 0.02 && (s.y - cy).abs() < 0.02,
                "{}: ours ({}, {}) sumo ({cx}, {cy})",
                o.name,
                s.x,
                s.y
            );
            let heading = (front[1] - back[1]).atan2(front[0] - back[0]);
            assert!(
                angle_diff(s.yaw, heading).abs() < 0.01,
                "{}: yaw {} vs {heading}",
                o.name,
                s.yaw
            );
            assert!((s.z - (sumo_front[2] + o.height / 2.0)).abs() < 1e-9);
            checked += 1;
        }
    }
    assert!(checked > 500, "only {checked} vehicle states checked");
}

#[test]
fn interpolation_is_exact_at_steps_and_continuous_between() {
    let _g = lock();
    // The roundabout makes headings sweep through +-pi.
    let sc = scenario("roundabout", &["duration=40"]);
    let (store, _) = traffic::simulate(&sc, None, false).unwrap();
    let dt = store.step_length;
    let mut wraps = 0;
    for tr in &store.tracks {
        for w in tr.samples.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b.t - a.t > 1.5 * dt {
                continue;
            }
            let sa = store.state_at(tr.info.id, a.t).unwrap();
            assert_eq!((sa.bbox.x, sa.bbox.y, sa.bbox.z, sa.bbox.yaw), (a.x, a.y, a.z, a.yaw));
            if (a.yaw - b.yaw).abs() > std::f64::consts::PI {
                wraps += 1;
            }
            let step_move = ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt();
            let step_turn = angle_diff(a.yaw, b.yaw).abs();
            let mut prev = sa;
            for k in 1..=10 {
                let t = a.t + (b.t - a.t) * k as f64 / 10.0;
                let s = store.state_at(tr.info.id, t).unwrap();
                let moved =
                    ((s.bbox.x - prev.bbox.x).powi(2) + (s.bbox.y - prev.bbox.y).powi(2)).sqrt();
                assert!(
                    moved <= step_move / 10.0 + 1e-9,
                    "{} jumps {moved} m at t={t}",
                    tr.info.name
                );
                let turned = angle_diff(prev.bbox.yaw, s.bbox.yaw).abs();
                assert!(
                    turned <= step_turn / 10.0 + 1e-9,
                    "{} turns {turned} rad at t={t}",
                    tr.info.name
                );
                prev = s;
            }
            assert_eq!(prev.bbox.yaw, store.state_at(tr.info.id, b.t).unwrap().bbox.yaw);
        }
    }
    assert!(wraps > 0, "no heading crossed +-pi: the wrap-around case was not exercised");
    // Outside the simulated span: a clear error.
    let err = store.state_at(1, store.t_end + 1.0).unwrap_err();
    assert!(err.to_string().contains("not present"), "{err}");
}

#[test]
fn same_seed_same_trajectories_other_seed_different() {
    let _g = lock();
    let run = |seed: &str| {
        let sc = scenario("t-junction", &["duration=30", seed]);
        let (store, _) = traffic::simulate(&sc, None, false).unwrap();
        sim::export::trajectories_csv(&store)
    };
    let a = run("seed=1");
    let b = run("seed=1");
    let c = run("seed=2");
    assert!(a.lines().count() > 1000, "too little traffic: {} rows", a.lines().count());
    assert_eq!(a, b, "same seed gave different trajectories");
    assert_ne!(a, c, "a different seed gave the same trajectories");
}

#[test]
fn cavs_cross_their_junction() {
    let _g = lock();
    let sc = scenario("intersection", &[]);
    let (store, summary) = traffic::simulate(&sc, None, false).unwrap();
    assert!(summary.by_class.get("pedestrian").copied().unwrap_or(0) > 0, "{summary:?}");
    for a in sc.agents.iter().filter(|a| a.vehicle.is_some()) {
        let id = store.id_of(a.vehicle.as_ref().unwrap()).expect("cav is simulated");
        let tr = store.track(id).unwrap();
        let near = tr.samples.iter().any(|s| s.x.abs() < 15.0 && s.y.abs() < 15.0);
        assert!(near, "{} never reaches the junction", a.id);
    }
}
