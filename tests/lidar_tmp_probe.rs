mod lidar_support;
use lidar_support::*;
use sim::scenario::{SensorPreset, Timing};
#[test]
#[ignore]
fn probe() {
    let store = store_of(&busy_objects(), 10.0);
    let mut world = busy_world();
    for (name, file) in [("car-normal-citrus", "car-normal-citrus"), ("car-minibus-citrus", "car-minibus-citrus"), ("humanResting", "humanResting")] {
        let m = sim::world::mesh::load_obj(std::path::Path::new(&format!(".venv/lib/python3.11/site-packages/sumo/data/3D/{file}.obj"))).unwrap();
        world.models.insert(name, std::sync::Arc::new(m));
    }
    let boxes = busy_world();
    let rig = cav(&store, "ego", 0, spec(SensorPreset::Hdl64e, Default::default()), 0.0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    for (name, w) in [("boxes", &boxes), ("meshes", &world)] {
        pool.install(|| {
            let t = std::time::Instant::now();
            let mut n = 0;
            for k in 0..10 { n += sim::lidar::cast(w, &store, &rig, k, Timing::Exact, 1).unwrap().points.len(); }
            let s = t.elapsed().as_secs_f64();
            eprintln!("{name}: {:.1} M rays/s ({n} pts)", 10.0 * 131072.0 / s / 1e6);
        });
    }
}
