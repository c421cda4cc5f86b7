//! Times the fast caster on the `tacood bench lidar` scene without the Open3D side, for
//! profiling (`perf record`): `cargo run --release -p sim --example lidar_profile [reps]`.
//! Run from the repository root with TACOOD_PYTHON_ENV pointing at a venv with libsumo.

use sim::lidar::bench::BenchScene;
use sim::scenario::Timing;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let reps: usize = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(20);
    let only: Option<String> = std::env::args().nth(2);
    let t = 15.0;
    let sc = sim::scenario::Scenario::load(Path::new("scenarios/intersection.yaml"), &[format!("duration={}", t + 1.0)])?;
    let (store, _) = sim::traffic::simulate(&sc, None, false)?;
    let env = sim::python_env::PythonEnv::ensure()?;
    let world = sim::world::World::build(&sc, Some(&env.mesh_dir()))?;
    let mut scene = BenchScene::new(&sc, store, world, t)?;
    let scans = scene.cast_all(Timing::Exact)?;
    let points: usize = scans.iter().map(|s| s.points.len()).sum();
    let objects: usize = scans.iter().map(|s| s.points.iter().filter(|p| p.object != 0).count()).sum();
    eprintln!("{} rigs, {} rays, {} points ({} on objects), {} statics, {} tracks", scene.rigs.len(), scene.rays(), points, objects, scene.world.statics.len(), scene.store.tracks.len());
    let run = |name: &str, timing: Timing, threads: usize, scene: &BenchScene| -> anyhow::Result<()> {
        if only.as_deref().is_some_and(|o| o != name) {
            return Ok(());
        }
        let ns = 1e9 / scene.rays_per_second(timing, threads, reps)?;
        println!("{name:>8} {threads} thr: {:6.2} ns/ray/thread  {:6.1} M rays/s", ns * threads as f64, 1e3 / ns);
        Ok(())
    };
    run("exact", Timing::Exact, 1, &scene)?;
    run("exact", Timing::Exact, 2, &scene)?;
    for r in &mut scene.rigs {
        r.spec.range_noise = 0.0;
        r.spec.dropout = 0.0;
    }
    run("frozen", Timing::Frozen, 1, &scene)?;
    run("frozen", Timing::Frozen, 2, &scene)?;
    Ok(())
}
