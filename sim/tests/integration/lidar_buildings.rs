//! Buildings from a SUMO polygon file are their outlines extruded, not the outlines' enclosing
//! rectangles: every point the sensors return off the ground lies on a wall or roof of some
//! outline's prism, the fast caster agrees with the per-ray reference on them, and casting the
//! rectangles instead puts points where the outlines have none (so the test can fail).

use crate::support::*;
use sim::lidar::rig::SensorRig;
use sim::lidar::undistort::points_to_world;
use sim::scenario::{Scenario, SensorPreset, Timing};
use sim::trajectory::TrajectoryStore;
use sim::world::buildings::{from_poly_file, Footprint};
use sim::world::{Shape, World};

const TOL: f64 = 0.02;
const POLY: &str = "intersection/buildings.poly.xml";

fn scenario() -> Scenario {
    Scenario::load(&repo("scenarios/intersection.yaml"), &[format!("world.buildings={POLY}")])
        .unwrap()
}

fn footprints() -> Vec<Footprint> {
    from_poly_file(&repo("scenarios").join(POLY)).unwrap()
}

/// Distance (2-D) from p to the outline's boundary.
fn edge_distance(outline: &[[f64; 2]], p: [f64; 2]) -> f64 {
    (0..outline.len())
        .map(|i| {
            let (a, b) = (outline[i], outline[(i + 1) % outline.len()]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let s =
                (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            (p[0] - a[0] - s * dx).hypot(p[1] - a[1] - s * dy)
        })
        .fold(f64::INFINITY, f64::min)
}

fn inside(outline: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut c = false;
    for i in 0..outline.len() {
        let (a, b) = (outline[i], outline[(i + 1) % outline.len()]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
        {
            c = !c;
        }
    }
    c
}

/// On a wall (within TOL of the outline, between ground and roof) or on the roof.
fn on_prism(f: &Footprint, p: [f64; 3]) -> bool {
    let q = [p[0], p[1]];
    let wall = edge_distance(&f.outline, q) <= TOL && p[2] <= f.height + TOL;
    let roof = (p[2] - f.height).abs() <= TOL
        && (inside(&f.outline, q) || edge_distance(&f.outline, q) <= TOL);
    wall || roof
}

/// Static points off the ground that lie on no outline's prism.
fn off_prisms(world: &World, rigs: &[SensorRig], store: &TrajectoryStore) -> (usize, usize) {
    let fs = footprints();
    let (mut n, mut bad) = (0, 0);
    for rig in rigs {
        let scan = sim::lidar::cast(world, store, rig, 2, Timing::Exact, 5).unwrap();
        for (p, w) in scan.points.iter().zip(points_to_world(&scan.points, rig, store).unwrap()) {
            // Ground and the RSU poles aside.
            if p.object != 0
                || w[2] < 0.05
                || world
                    .statics
                    .iter()
                    .any(|s| s.surface == sim::world::Surface::Pole && s.bbox.contains(w, TOL))
            {
                continue;
            }
            n += 1;
            bad += !fs.iter().any(|f| on_prism(f, w)) as usize;
        }
    }
    (n, bad)
}

fn rigs() -> Vec<SensorRig> {
    vec![
        rsu(0, spec(SensorPreset::Hdl64e, noiseless()), [2.0, -3.0, 0.0], 0.01),
        rsu(1, spec(SensorPreset::Os128, noiseless()), [27.0, 31.0, -3.5], 0.02),
        rsu(2, spec(SensorPreset::Vlp16, noiseless()), [20.0, -28.0, -3.0], 0.03),
    ]
}

#[test]
fn outlines_are_extruded_and_rectangles_stay_boxes() {
    let fs = footprints();
    // The grass polygon is not a building.
    assert_eq!(
        fs.iter().map(|f| f.id.as_str()).collect::<Vec<_>>(),
        ["l_block", "pentagon", "rectangle", "u_block"]
    );
    let world = World::build(&scenario(), None).unwrap();
    let buildings: Vec<_> =
        world.statics.iter().filter(|s| s.surface == sim::world::Surface::Building).collect();
    assert_eq!(buildings.len(), 4);
    let meshed: Vec<bool> = buildings.iter().map(|s| matches!(s.shape, Shape::Mesh(_))).collect();
    assert_eq!(meshed, [true, true, false, true]);
    // Each block is its outline's enclosing rectangle, as high as the building.
    let l = &buildings[0].bbox;
    assert!(
        (l.l * l.w - 26.0 * 26.0).abs() < 1e-6
            && (l.h - 18.0).abs() < 1e-12
            && (l.z - 9.0).abs() < 1e-12,
        "{l:?}"
    );
}

#[test]
fn points_lie_on_the_outlines_prisms_not_their_rectangles() {
    let store = TrajectoryStore::new(0.05);
    let world = World::build(&scenario(), None).unwrap();
    let (n, bad) = off_prisms(&world, &rigs(), &store);
    eprintln!("outlines: {bad} of {n} building points off the prisms");
    assert!(n > 20_000, "{n}");
    assert!(bad * 100_000 <= n, "{bad} of {n} building points lie on no outline's prism");

    // The same outlines cast as their rectangles: the notches of the L and the U fill in.
    let mut boxes = world.clone();
    for s in &mut boxes.statics {
        s.shape = Shape::Box;
    }
    let (n2, bad2) = off_prisms(&boxes, &rigs(), &store);
    eprintln!("rectangles: {bad2} of {n2} building points off the prisms");
    assert!(bad2 > 1000, "{bad2} of {n2}");
}

#[test]
fn fast_caster_matches_reference_on_prisms() {
    let store = TrajectoryStore::new(0.05);
    let world = World::build(&scenario(), None).unwrap();
    let o = sim::scenario::SensorOverrides { azimuth_steps: Some(600), ..noiseless() };
    let mut tilted = rsu(3, spec(SensorPreset::Hdl32e, o.clone()), [22.0, 2.0, -1.0], 0.0);
    if let sim::lidar::rig::Mounting::Fixed(p) = &mut tilted.mounting {
        p.pitch = 0.15;
        p.yaw = 0.8;
    }
    for rig in [rsu(4, spec(SensorPreset::Hdl64e, o), [2.0, -3.0, 0.0], 0.0), tilted] {
        let fast = sim::lidar::cast(&world, &store, &rig, 1, Timing::Exact, 3).unwrap();
        let slow = sim::lidar::reference::cast(&world, &store, &rig, 1, Timing::Exact, 3).unwrap();
        let key = |p: &sim::lidar::scan::Point| (p.t.to_bits(), p.ring);
        let s: std::collections::HashMap<_, _> = slow.points.iter().map(|p| (key(p), *p)).collect();
        let differ = fast
            .points
            .iter()
            .filter(|p| {
                !s.get(&key(p)).is_some_and(|q| (0..3).all(|a| (q.xyz[a] - p.xyz[a]).abs() < 1e-3))
            })
            .count()
            + slow.points.len().abs_diff(fast.points.len());
        eprintln!("{}: {differ} of {} points differ", rig.agent, slow.points.len());
        assert!(
            differ * 100_000 <= slow.points.len(),
            "{}: {differ} of {} points differ",
            rig.agent,
            slow.points.len()
        );
    }
}
