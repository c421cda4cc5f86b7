//! The measurement model: range noise of the configured spread, dropout at the configured
//! rate, intensity falling with incidence angle.

use crate::support::*;
use sim::scenario::{SensorOverrides, SensorPreset, Timing};
use std::collections::HashMap;

#[test]
fn noise_and_dropout_follow_the_spec() {
    let store = store_of(&busy_objects(), 10.0);
    let world = busy_world();
    let clean = cav(&store, "ego", 0, spec(SensorPreset::Hdl64e, noiseless()), 0.0);
    let o = SensorOverrides { range_noise: Some(0.05), dropout: Some(0.2), ..Default::default() };
    let noisy = cav(&store, "ego", 0, spec(SensorPreset::Hdl64e, o), 0.0);
    let a = sim::lidar::cast(&world, &store, &clean, 6, Timing::Exact, 11).unwrap();
    let b = sim::lidar::cast(&world, &store, &noisy, 6, Timing::Exact, 11).unwrap();
    let key = |p: &sim::lidar::scan::Point| (p.t.to_bits(), p.ring);
    let range = |p: &sim::lidar::scan::Point| {
        (p.xyz.iter().map(|c| (*c as f64).powi(2)).sum::<f64>()).sqrt()
    };
    let clean_by: HashMap<_, _> = a.points.iter().map(|p| (key(p), range(p))).collect();
    let kept = b.points.len() as f64 / a.points.len() as f64;
    assert!((kept - 0.8).abs() < 0.01, "kept {kept}");
    let d: Vec<f64> = b.points.iter().map(|p| range(p) - clean_by[&key(p)]).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
    assert!(mean.abs() < 0.002 && (sd - 0.05).abs() < 0.002, "mean {mean} sd {sd}");
}

#[test]
fn intensity_falls_with_incidence() {
    // Ground points: incidence grows with range, so intensity must fall along the rings.
    let store = store_of(&[car("ego", Box::new(|_| (0.0, 0.0, 0.0)))], 2.0);
    let world = sim::world::World::flat(0.0);
    let rig = cav(&store, "ego", 0, spec(SensorPreset::Vlp16, noiseless()), 0.0);
    let s = sim::lidar::cast(&world, &store, &rig, 3, Timing::Exact, 1).unwrap();
    let mean_by_ring = |r: u16| {
        let v: Vec<f64> =
            s.points.iter().filter(|p| p.ring == r).map(|p| p.intensity as f64).collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    // Rings 0..6 look down (-15 .. -3 degrees; -1 reaches the ground beyond max range): steeper rings see the ground closer to normal.
    let m: Vec<f64> = (0..7).map(mean_by_ring).collect();
    assert!(m.windows(2).all(|w| w[0] > w[1]), "{m:?}");
}
