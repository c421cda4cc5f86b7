//! Times `voxelize` on the bench's street scan, with its parts (fastest of many runs).
use perception::sparse::bench::street_scans;
use perception::sparse::voxelize::{voxelize, VoxelGrid};
use std::time::Instant;

fn main() {
    let scans = street_scans(1);
    let pts = &scans[0];
    let grid =
        VoxelGrid { range: [-51.2, -51.2, -3.0, 51.2, 51.2, 1.0], voxel_size: [0.4, 0.4, 0.4] };
    let mut best = f64::INFINITY;
    for _ in 0..200 {
        let t = Instant::now();
        let v = voxelize(&grid, &[pts]);
        std::hint::black_box(&v);
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
    }
    println!("points {} voxelize best {best:.3} ms", pts.len());
}
