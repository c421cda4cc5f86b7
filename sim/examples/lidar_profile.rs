//! Times the fast caster on the `tacood bench lidar` scene without the Open3D side, for
//! profiling (`perf record`): `cargo run --release -p sim --example lidar_profile [reps] [exact|frozen[1|2]]`.
//! Run from the repository root with TACOOD_PYTHON_ENV pointing at a venv with libsumo.
//! Prints wall time and CPU time (all threads, from /proc) per ray: on a shared machine the CPU
//! time of one thread is the steadier figure. `NO_MESH=1` casts the vehicles as boxes.

use sim::lidar::bench::BenchScene;
use sim::scenario::Timing;
use std::path::Path;

/// CPU time of all this process's threads (ns), from the scheduler's statistics.
fn cpu_ns() -> u64 {
    std::fs::read_dir("/proc/self/task")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter_map(|e| std::fs::read_to_string(e.path().join("schedstat")).ok())
                .filter_map(|s| s.split_whitespace().next().and_then(|v| v.parse::<u64>().ok()))
                .sum()
        })
        .unwrap_or(0)
}

fn main() -> anyhow::Result<()> {
    let reps: usize = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(20);
    let only: Option<String> = std::env::args().nth(2);
    // FRESH=1: a fresh point buffer for every scan (page faults included).
    let fresh = std::env::var_os("FRESH").is_some();
    let t = 15.0;
    let sc = sim::scenario::Scenario::load(
        Path::new("scenarios/intersection.yaml"),
        &[format!("duration={}", t + 1.0)],
    )?;
    let (store, _) = sim::traffic::simulate(&sc, None, false)?;
    let env = sim::python_env::PythonEnv::ensure()?;
    let mut world = sim::world::World::build(&sc, Some(&env.mesh_dir()))?;
    if std::env::var_os("NO_MESH").is_some() {
        world.models.clear();
    }
    let mut scene = BenchScene::new(&sc, store, world, t)?;
    let scans = scene.cast_all(Timing::Exact)?;
    let points: usize = scans.iter().map(|s| s.points.len()).sum();
    let objects: usize =
        scans.iter().map(|s| s.points.iter().filter(|p| p.object != 0).count()).sum();
    eprintln!(
        "{} rigs, {} rays, {} points ({} on objects), {} statics, {} tracks",
        scene.rigs.len(),
        scene.rays(),
        points,
        objects,
        scene.world.statics.len(),
        scene.store.tracks.len()
    );
    let run = |name: &str,
               timing: Timing,
               threads: usize,
               scene: &BenchScene|
     -> anyhow::Result<()> {
        if only.as_deref().is_some_and(|o| o != name && o != format!("{name}{threads}")) {
            return Ok(());
        }
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
        let rays = scene.rays() as f64 * reps as f64;
        let (cpu, wall, fastest) = pool.install(|| -> anyhow::Result<(u64, f64, f64)> {
            let mut scans = scene.cast_all(timing)?;
            let (c0, w0) = (cpu_ns(), std::time::Instant::now());
            let mut fastest = f64::INFINITY;
            for _ in 0..reps {
                let t = std::time::Instant::now();
                scans = std::hint::black_box(if fresh {
                    scene.cast_all(timing)?
                } else {
                    scene.recast_all(timing, scans)?
                });
                fastest = fastest.min(t.elapsed().as_secs_f64());
            }
            Ok((cpu_ns() - c0, w0.elapsed().as_secs_f64(), fastest))
        })?;
        let per = scene.rays() as f64;
        println!(
            "{name:>8} {threads} thr: {:6.2} ns/ray wall, {:6.2} ns/ray CPU, fastest {:6.2} ns/ray ({:6.1} M rays/s)",
            wall * 1e9 / rays,
            cpu as f64 / rays,
            fastest * 1e9 / per,
            per / fastest / 1e6
        );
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
