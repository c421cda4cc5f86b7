//! The fast column caster against the plain per-ray parry caster, on a busy scene.

use crate::support::*;
use sim::scenario::{SensorOverrides, SensorPreset, Timing};

fn compare(world: &sim::world::World, timing: Timing) {
    let store = store_of(&busy_objects(), 10.0);
    // An upright pole unit: the sensor sits right above its own pole (origin inside a footprint).
    let mut world = world.clone();
    let pole = sim::geometry::Box3 { x: -9.0, y: 9.0, z: 1.875, l: 0.3, w: 0.3, h: 3.75, yaw: 0.0 };
    world.statics.push(sim::world::StaticBlock::solid(pole, sim::world::Surface::Pole));
    let world = &world;
    let o = SensorOverrides { azimuth_steps: Some(450), ..Default::default() };
    let mut tilted = cav(&store, "north", 2, spec(SensorPreset::Hdl32e, o.clone()), 0.07);
    // A tilted mount: the column's beams then span a plane that is not vertical.
    tilted.mount =
        sim::geometry::Pose { x: 1.0, y: 0.3, z: 1.8, roll: 0.05, pitch: -0.12, yaw: 0.4 };
    let mut rsu_tilted = rsu(1, spec(SensorPreset::Os128, o.clone()), [6.0, -10.0, 0.0], 0.05);
    if let sim::lidar::rig::Mounting::Fixed(p) = &mut rsu_tilted.mounting {
        p.pitch = 0.2;
        p.yaw = 2.3;
    }
    let rsu_upright = rsu(3, spec(SensorPreset::Hdl64e, o.clone()), [-9.0, 9.0, 0.0], 0.03);
    let rigs = [
        cav(&store, "ego", 0, spec(SensorPreset::Hdl64e, o.clone()), 0.02),
        rsu_tilted,
        tilted,
        rsu_upright,
    ];
    for rig in &rigs {
        let fast = sim::lidar::cast(world, &store, rig, 4, timing, 3).unwrap();
        let slow = sim::lidar::reference::cast(world, &store, rig, 4, timing, 3).unwrap();
        let key = |p: &sim::lidar::scan::Point| (p.t.to_bits(), p.ring);
        let mut s = std::collections::HashMap::new();
        for p in &slow.points {
            s.insert(key(p), *p);
        }
        let mut mismatched = 0;
        for p in &fast.points {
            match s.get(&key(p)) {
                Some(q)
                    if q.object == p.object
                        && (0..3).all(|a| (q.xyz[a] - p.xyz[a]).abs() < 1e-3) => {}
                _ => mismatched += 1,
            }
        }
        mismatched += slow.points.len().abs_diff(fast.points.len());
        eprintln!("{}: {mismatched} of {} points differ", rig.agent, slow.points.len());
        assert!(fast.points.iter().any(|p| p.object != 0));
        // Grazing hits on box edges may fall either way between the two algorithms.
        assert!(
            mismatched * 100_000 <= slow.points.len(),
            "{}: {mismatched} of {} points differ",
            rig.agent,
            slow.points.len()
        );
    }
}

#[test]
fn fast_caster_matches_reference_on_boxes() {
    compare(&busy_world(), Timing::Exact);
}

#[test]
fn fast_caster_matches_reference_on_meshes_and_sectors() {
    compare(&world_with_mesh(), Timing::Sectors(8));
}

/// Every instruction-set variant of the caster this CPU runs gives the same scan, bit for bit
/// (meshes, moving traffic, noise and dropout on).
#[test]
fn every_instruction_set_variant_casts_the_same_bits() {
    use sim::lidar::caster::cast_with;
    let store = store_of(&busy_objects(), 10.0);
    let world = world_with_mesh();
    let o = SensorOverrides {
        azimuth_steps: Some(900),
        dropout: Some(0.1),
        range_noise: Some(0.02),
        ..Default::default()
    };
    // Seven beams: the four- and eight-wide passes end on a part group.
    let seven = SensorOverrides {
        elevations_deg: Some(vec![-15.0, -11.0, -7.0, -3.0, 1.0, 5.0, 9.0]),
        ..o.clone()
    };
    let rigs = [
        cav(&store, "ego", 0, spec(SensorPreset::Hdl64e, o.clone()), 0.02),
        rsu(1, spec(SensorPreset::Os128, o), [-9.0, 9.0, 0.0], 0.03),
        cav(&store, "follower", 2, spec(SensorPreset::Vlp16, seven), 0.05),
    ];
    let isas = sim::isa::variants_for_test("every_instruction_set_variant_casts_the_same_bits");
    // V3 and V4 add kernels of their own (mesh tests, measurement pass), four and eight wide.
    for rig in &rigs {
        let scene = sim::lidar::scene::RevolutionScene::new(&world, &store, rig, 4);
        let scans: Vec<_> = isas
            .iter()
            .map(|&isa| cast_with(isa, &scene, rig, 4, Timing::Exact, 3, Vec::new()).unwrap())
            .collect();
        assert!(
            scans[0].points.iter().filter(|p| p.object != 0).count() > 100,
            "{}: few object points",
            rig.agent
        );
        // Bit for bit (== on floats would let -0 pass for +0).
        let bits = |s: &sim::lidar::scan::Scan| -> Vec<[u64; 6]> {
            s.points
                .iter()
                .map(|p| {
                    [
                        p.xyz[0].to_bits() as u64,
                        p.xyz[1].to_bits() as u64,
                        p.xyz[2].to_bits() as u64,
                        p.intensity.to_bits() as u64,
                        p.t.to_bits(),
                        (p.ring as u64) << 32 | p.object as u64,
                    ]
                })
                .collect()
        };
        for (isa, s) in isas.iter().zip(&scans) {
            assert!(
                bits(s) == bits(&scans[0]),
                "{}: {isa:?} differs from {:?}",
                rig.agent,
                isas[0]
            );
        }
    }
}
