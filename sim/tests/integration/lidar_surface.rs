//! Physical truth of the points: every point on object k lies on k's surface at the point's
//! own time; static points lie inside no object. Exact timing keeps it; frozen breaks it.

use crate::support::*;
use sim::lidar::rig::SensorRig;
use sim::lidar::scan::Scan;
use sim::lidar::undistort::points_to_world;
use sim::scenario::{SensorOverrides, SensorPreset, Timing};
use sim::trajectory::TrajectoryStore;

const TOL: f64 = 0.02;

pub(crate) struct Violations {
    pub off_surface: usize,
    pub static_inside: usize,
    pub object_points: usize,
}

/// Distance from p to the surface of the box (0 on a face), p in world.
fn surface_distance(b: &sim::geometry::Box3, p: [f64; 3]) -> f64 {
    let (s, c) = b.yaw.sin_cos();
    let (dx, dy, dz) = (p[0] - b.x, p[1] - b.y, p[2] - b.z);
    let l = [c * dx + s * dy, -s * dx + c * dy, dz];
    let half = [b.l / 2.0, b.w / 2.0, b.h / 2.0];
    let out: Vec<f64> = (0..3).map(|a| l[a].abs() - half[a]).collect();
    let outside = out.iter().map(|d| d.max(0.0).powi(2)).sum::<f64>().sqrt();
    if outside > 0.0 {
        outside
    } else {
        -out.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
    }
}

pub(crate) fn check(
    scan: &Scan,
    rig: &SensorRig,
    store: &TrajectoryStore,
    meshes: bool,
) -> Violations {
    let world = points_to_world(&scan.points, rig, store).unwrap();
    let mut v = Violations { off_surface: 0, static_inside: 0, object_points: 0 };
    for (p, w) in scan.points.iter().zip(&world) {
        if p.object != 0 {
            v.object_points += 1;
            let b = store.state_at(p.object, p.t).unwrap().bbox;
            // A mesh lies inside its box; a box's points lie on its faces.
            let ok = if meshes { b.contains(*w, TOL) } else { surface_distance(&b, *w) <= TOL };
            v.off_surface += !ok as usize;
        } else {
            let inside = store
                .objects_at(p.t)
                .iter()
                .any(|(info, s)| Some(info.id) != rig.carrier() && s.bbox.contains(*w, -TOL));
            v.static_inside += inside as usize;
        }
    }
    v
}

fn setup() -> (TrajectoryStore, Vec<SensorRig>) {
    let store = store_of(&busy_objects(), 10.0);
    let rigs = vec![
        cav(&store, "ego", 0, spec(SensorPreset::Hdl64e, noiseless()), 0.013),
        cav(
            &store,
            "north",
            1,
            spec(SensorPreset::Vlp16, SensorOverrides { ccw: Some(true), ..noiseless() }),
            0.071,
        ),
        rsu(2, spec(SensorPreset::Os128, noiseless()), [6.0, 6.0, 0.0], 0.042),
    ];
    (store, rigs)
}

#[test]
fn exact_timing_puts_every_point_on_its_objects_surface_at_its_time() {
    let (store, rigs) = setup();
    let world = busy_world();
    for rig in &rigs {
        for k in [3, 11] {
            let scan = sim::lidar::cast(&world, &store, rig, k, Timing::Exact, 5).unwrap();
            let v = check(&scan, rig, &store, false);
            assert!(v.object_points > 200, "{}: only {} object points", rig.agent, v.object_points);
            assert_eq!(
                v.off_surface, 0,
                "{} rev {k}: {} of {} object points off their surface",
                rig.agent, v.off_surface, v.object_points
            );
            assert_eq!(
                v.static_inside, 0,
                "{} rev {k}: {} static points inside an object",
                rig.agent, v.static_inside
            );
        }
    }
}

#[test]
fn exact_timing_with_meshes_keeps_points_inside_their_objects_box() {
    let (store, rigs) = setup();
    let world = world_with_mesh();
    let scan = sim::lidar::cast(&world, &store, &rigs[0], 5, Timing::Exact, 5).unwrap();
    let v = check(&scan, &rigs[0], &store, true);
    assert!(v.object_points > 500);
    assert_eq!((v.off_surface, v.static_inside), (0, 0));
}

#[test]
fn frozen_and_sector_timing_misplace_points_on_moving_objects() {
    let (store, rigs) = setup();
    let world = busy_world();
    let frozen = sim::lidar::cast(&world, &store, &rigs[0], 3, Timing::Frozen, 5).unwrap();
    let v = check(&frozen, &rigs[0], &store, false);
    assert!(
        v.off_surface * 10 > v.object_points,
        "frozen: only {} of {} points off",
        v.off_surface,
        v.object_points
    );
    let sectors = sim::lidar::cast(&world, &store, &rigs[0], 3, Timing::Sectors(20), 5).unwrap();
    let s = check(&sectors, &rigs[0], &store, false);
    assert!(
        s.off_surface > 0 && s.off_surface < v.off_surface,
        "sectors:20 {} vs frozen {}",
        s.off_surface,
        v.off_surface
    );
}
