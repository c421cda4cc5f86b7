//! Motion distortion against the analytic answer: a sensor driving at constant speed towards a
//! wall sees, in its own frame, the wall at x = X - x_sensor(t_column): a slanted wall.

use crate::support::*;
use sim::geometry::Box3;
use sim::lidar::undistort::points_to_world;
use sim::scenario::{SensorOverrides, SensorPreset, Timing};
use sim::world::{StaticBlock, Surface, World};

#[test]
fn distorted_points_match_the_analytic_wall_and_undistort_onto_it() {
    let v = 20.0;
    let objs = vec![car("ego", Box::new(move |t| (v * t, 0.0, 0.0)))];
    let store = store_of(&objs, 5.0);
    let wall_x = 80.0;
    let mut world = World::flat(0.0);
    world.statics.push(StaticBlock::solid(
        Box3 { x: wall_x + 1.0, y: 0.0, z: 15.0, l: 2.0, w: 200.0, h: 30.0, yaw: 0.0 },
        Surface::Building,
    ));
    let spec = spec(
        SensorPreset::Vlp16,
        SensorOverrides { range_noise: Some(0.0), max_range: Some(150.0), ..Default::default() },
    );
    let rig = cav(&store, "ego", 0, spec.clone(), 0.03);
    let k = 10;
    let scan = sim::lidar::cast(&world, &store, &rig, k, Timing::Exact, 2).unwrap();
    // Sensor x at time t: box centre x + mount x (0); the front face of the wall is at wall_x.
    let mut wall_points = 0;
    let world_pts = points_to_world(&scan.points, &rig, &store).unwrap();
    let end_pose = rig.pose_at(&store, scan.scan_end).unwrap();
    let (mut naive_error, mut expected_naive): (f64, f64) = (0.0, 0.0);
    for (p, w) in scan.points.iter().zip(&world_pts) {
        if p.object != 0 || p.xyz[2] < -1.8 || (p.xyz[0] as f64) < 1.0 {
            continue;
        }
        let expected_x = wall_x - v * p.t;
        if ((p.xyz[0] as f64) - expected_x).abs() > 0.5 {
            continue; // ground or another surface
        }
        wall_points += 1;
        assert!(
            ((p.xyz[0] as f64) - expected_x).abs() < 2e-4,
            "x {} vs analytic {expected_x} at t={}",
            p.xyz[0],
            p.t
        );
        assert!((w[0] - wall_x).abs() < 2e-4, "undistorted x {}", w[0]);
        let naive = end_pose.transform_point([p.xyz[0] as f64, p.xyz[1] as f64, p.xyz[2] as f64]);
        naive_error = naive_error.max((naive[0] - wall_x).abs());
        expected_naive = expected_naive.max(v * (scan.scan_end - p.t));
    }
    assert!(wall_points > 500, "{wall_points}");
    // One pose (the scan end's) for the whole revolution is off by v * (t_end - t).
    assert!(expected_naive > 0.5 * v / spec.frequency);
    assert!((naive_error - expected_naive).abs() < 1e-3, "{naive_error} vs {expected_naive}");
}
