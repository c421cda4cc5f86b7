//! Every conv kind against the plain-loop reference (forward and gradients) and against finite
//! differences, on random cell sets; plus the cache and the voxeliser.

use super::cache::out_key;
use super::reference::reference;
use super::*;
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

fn random_cells(rng: &mut ChaCha8Rng, n: usize, extent: [i32; 3], dim: usize) -> Vec<Coord> {
    let mut set = BTreeSet::new();
    while set.len() < n {
        let z = if dim == 3 { rng.random_range(0..extent[2]) } else { 0 };
        set.insert([
            rng.random_range(0..2),
            rng.random_range(0..extent[0]),
            rng.random_range(0..extent[1]),
            z,
        ]);
    }
    // A shuffled order, so nothing relies on sorted rows.
    let mut v: Vec<Coord> = set.into_iter().collect();
    for i in (1..v.len()).rev() {
        v.swap(i, rng.random_range(0..=i));
    }
    v
}

fn random_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

/// One conv of `kind` applied to random features: our result and the reference's, compared
/// cell by cell, forward and backward.
struct Case {
    kind: MapKind,
    dim: usize,
    cells: Vec<Coord>,
    cin: usize,
    cout: usize,
}

impl Case {
    fn run(&self, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dev = Device::Cpu;
        let in_key = match self.kind {
            MapKind::HeightCompress { .. } => CoordKey::voxel(1),
            _ if self.dim == 3 => CoordKey::voxel(1),
            _ => CoordKey::bev(1),
        };
        let cache = MapCache::new(in_key, CoordSet::from_coords(self.cells.iter().copied()));
        // For Up, the input is the coarse set of the random cells and the target the cells.
        let (src_key, fine) = match self.kind {
            MapKind::Up { kernel } => {
                cache.resolve(in_key, MapKind::Down { kernel }).unwrap();
                (out_key(in_key, MapKind::Down { kernel }), Some(self.cells.as_slice()))
            }
            _ => (in_key, None),
        };
        let src_cells = cache.set(src_key).unwrap();
        let x_rows = random_vec(&mut rng, src_cells.len() * self.cin);
        let x_by_cell: BTreeMap<Coord, Vec<f64>> = src_cells
            .coords()
            .iter()
            .zip(x_rows.chunks(self.cin))
            .map(|(c, r)| (*c, r.to_vec()))
            .collect();
        let xv = Var::from_vec(x_rows, (src_cells.len(), self.cin), &dev).unwrap();
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F64, &dev);
        let conv = SparseConv::new(vb, self.cin, self.cout, self.kind, self.dim).unwrap();
        let w: Vec<f64> = conv.weight().flatten_all().unwrap().to_vec1().unwrap();
        let x = SparseTensor::new(xv.as_tensor().clone(), src_key, cache.clone()).unwrap();
        let y = match self.kind {
            MapKind::Up { .. } => conv.forward_to(&x, in_key).unwrap(),
            _ => conv.forward(&x).unwrap(),
        };

        let src_list: Vec<Coord> = src_cells.coords().to_vec();
        let refr = reference(self.kind, self.dim, &src_list, fine);
        let y_ref = refr.forward(&x_by_cell, &w, self.cin, self.cout);
        let ours: Vec<Vec<f64>> = y.features().to_vec2().unwrap();
        assert_eq!(y.len(), y_ref.len(), "{:?}: output set size", self.kind);
        assert!(!refr.triples.is_empty());
        for (c, row) in y.coords().coords().iter().zip(&ours) {
            let want = &y_ref[c];
            for (a, b) in row.iter().zip(want) {
                assert!((a - b).abs() < 1e-9, "{:?} forward at {c:?}: {a} vs {b}", self.kind);
            }
        }

        // Gradients of sum(y * r) against the reference's.
        let r_rows = random_vec(&mut rng, y.len() * self.cout);
        let r_by_cell: BTreeMap<Coord, Vec<f64>> = y
            .coords()
            .coords()
            .iter()
            .zip(r_rows.chunks(self.cout))
            .map(|(c, r)| (*c, r.to_vec()))
            .collect();
        let r = Tensor::from_vec(r_rows, (y.len(), self.cout), &dev).unwrap();
        let loss = (y.features() * &r).unwrap().sum_all().unwrap();
        let grads = loss.backward().unwrap();
        let dx: Vec<Vec<f64>> = grads.get(xv.as_tensor()).unwrap().to_vec2().unwrap();
        let dw: Vec<f64> =
            grads.get(conv.weight()).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        let (dx_ref, dw_ref) = refr.backward(&x_by_cell, &w, &r_by_cell, self.cin, self.cout);
        for (c, row) in src_list.iter().zip(&dx) {
            for (a, b) in row.iter().zip(&dx_ref[c]) {
                assert!((a - b).abs() < 1e-9, "{:?} dx at {c:?}: {a} vs {b}", self.kind);
            }
        }
        for (a, b) in dw.iter().zip(&dw_ref) {
            assert!((a - b).abs() < 1e-9, "{:?} dW: {a} vs {b}", self.kind);
        }
        assert!(dw.iter().any(|v| *v != 0.0));

        // Central finite differences of the same loss at a few entries of x and W.
        let loss_at = |xs: &Tensor, ws: &Tensor| -> f64 {
            let xt = SparseTensor::new(xs.clone(), src_key, cache.clone()).unwrap();
            let r2 =
                cache.resolve(if fine.is_some() { in_key } else { src_key }, self.kind).unwrap();
            let f = conv_op::sparse_conv(xt.features(), ws, r2.map).unwrap();
            (f * &r).unwrap().sum_all().unwrap().to_scalar().unwrap()
        };
        let eps = 1e-5;
        let bump = |t: &Tensor, i: usize, e: f64| -> Tensor {
            let mut v: Vec<f64> = t.flatten_all().unwrap().to_vec1().unwrap();
            v[i] += e;
            Tensor::from_vec(v, t.shape(), &dev).unwrap()
        };
        let xt = xv.as_tensor();
        let wt = conv.weight();
        for _ in 0..6 {
            let i = rng.random_range(0..xt.elem_count());
            let fd =
                (loss_at(&bump(xt, i, eps), wt) - loss_at(&bump(xt, i, -eps), wt)) / (2.0 * eps);
            let an = dx[i / self.cin][i % self.cin];
            assert!((fd - an).abs() < 1e-6, "{:?} dx[{i}] fd {fd} vs {an}", self.kind);
            let j = rng.random_range(0..wt.elem_count());
            let fd =
                (loss_at(xt, &bump(wt, j, eps)) - loss_at(xt, &bump(wt, j, -eps))) / (2.0 * eps);
            assert!((fd - dw[j]).abs() < 1e-6, "{:?} dW[{j}] fd {fd} vs {}", self.kind, dw[j]);
        }
    }
}

fn cells3(seed: u64, n: usize) -> Vec<Coord> {
    random_cells(&mut ChaCha8Rng::seed_from_u64(seed), n, [9, 8, 6], 3)
}

fn cells2(seed: u64, n: usize) -> Vec<Coord> {
    random_cells(&mut ChaCha8Rng::seed_from_u64(seed), n, [12, 10, 1], 2)
}

#[test]
fn submanifold_3d_matches_reference() {
    Case {
        kind: MapKind::Submanifold { kernel: 3 },
        dim: 3,
        cells: cells3(1, 180),
        cin: 3,
        cout: 4,
    }
    .run(10);
}

#[test]
fn submanifold_2d_matches_reference() {
    Case {
        kind: MapKind::Submanifold { kernel: 3 },
        dim: 2,
        cells: cells2(2, 90),
        cin: 4,
        cout: 3,
    }
    .run(11);
}

#[test]
fn downsample_kernel_2_and_3_match_reference() {
    Case { kind: MapKind::Down { kernel: 2 }, dim: 3, cells: cells3(3, 150), cin: 3, cout: 5 }
        .run(12);
    Case { kind: MapKind::Down { kernel: 3 }, dim: 3, cells: cells3(4, 150), cin: 2, cout: 3 }
        .run(13);
    Case { kind: MapKind::Down { kernel: 3 }, dim: 2, cells: cells2(5, 60), cin: 2, cout: 3 }
        .run(14);
}

#[test]
fn transposed_upsample_matches_reference() {
    Case { kind: MapKind::Up { kernel: 2 }, dim: 3, cells: cells3(6, 150), cin: 4, cout: 3 }
        .run(15);
    Case { kind: MapKind::Up { kernel: 3 }, dim: 3, cells: cells3(7, 150), cin: 3, cout: 2 }
        .run(16);
}

#[test]
fn dilating_2d_matches_reference_and_grows_the_set() {
    Case { kind: MapKind::Dilate { kernel: 3 }, dim: 2, cells: cells2(8, 40), cin: 3, cout: 4 }
        .run(17);
}

#[test]
fn height_compression_matches_reference() {
    Case {
        kind: MapKind::HeightCompress { levels: 6 },
        dim: 2,
        cells: cells3(9, 200),
        cin: 3,
        cout: 4,
    }
    .run(18);
}

#[test]
fn large_set_spans_several_gemm_chunks() {
    // More pairs per offset than one gather block holds, and an identity centre offset.
    let cells = random_cells(&mut ChaCha8Rng::seed_from_u64(19), 2500, [24, 24, 4], 3);
    Case { kind: MapKind::Submanifold { kernel: 3 }, dim: 3, cells, cin: 2, cout: 3 }.run(20);
}

#[test]
fn f32_matches_f64() {
    // Widths 5/6 take the generic row copies; 16/32, 64/64 and 32/16 the 512-bit gathers where
    // this process has V4 (every variant against the generic kernels: `conv_op::tests`) and the
    // fused row kernels where it has V3 (`row_gemm::tests`).
    let cells = cells3(21, 300);
    let cache = MapCache::new(CoordKey::voxel(1), CoordSet::from_coords(cells));
    let map = cache.resolve(CoordKey::voxel(1), MapKind::Submanifold { kernel: 3 }).unwrap().map;
    for (cin, cout) in [(5, 6), (16, 32), (64, 64), (32, 16)] {
        let x = crate::nn::seeded::randn(112, 0.0, 1.0, (300, cin), candle_core::DType::F64);
        let w = crate::nn::seeded::randn(113, 0.0, 1.0, (27, cin, cout), candle_core::DType::F64);
        let r = crate::nn::seeded::randn(114, 0.0, 1.0, (300, cout), candle_core::DType::F64);
        let run = |dt: DType| -> Vec<Vec<f64>> {
            let (xv, wv) = (
                Var::from_tensor(&x.to_dtype(dt).unwrap()).unwrap(),
                Var::from_tensor(&w.to_dtype(dt).unwrap()).unwrap(),
            );
            let y = conv_op::sparse_conv(xv.as_tensor(), wv.as_tensor(), map.clone()).unwrap();
            let g = (&y * r.to_dtype(dt).unwrap()).unwrap().sum_all().unwrap().backward().unwrap();
            [&y, g.get(xv.as_tensor()).unwrap(), g.get(wv.as_tensor()).unwrap()]
                .iter()
                .map(|t| t.to_dtype(DType::F64).unwrap().flatten_all().unwrap().to_vec1().unwrap())
                .collect()
        };
        let (a, b) = (run(DType::F64), run(DType::F32));
        for (u, v) in a.iter().zip(&b) {
            let err = u.iter().zip(v).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
            assert!(err < 1e-3, "{cin}->{cout}: f32 vs f64 max error {err}");
        }
    }
}

#[test]
fn maps_are_built_once_per_key_and_kind() {
    let cache = MapCache::new(CoordKey::voxel(1), CoordSet::from_coords(cells3(22, 100)));
    let a = cache.resolve(CoordKey::voxel(1), MapKind::Submanifold { kernel: 3 }).unwrap();
    let b = cache.resolve(CoordKey::voxel(1), MapKind::Submanifold { kernel: 3 }).unwrap();
    assert!(Arc::ptr_eq(&a.map, &b.map));
    let up = cache.resolve(CoordKey::voxel(1), MapKind::Up { kernel: 2 }).unwrap();
    // Up reuses (and caches) the down map it transposes.
    assert_eq!(cache.num_maps(), 3);
    let down = cache.resolve(CoordKey::voxel(1), MapKind::Down { kernel: 2 }).unwrap();
    assert_eq!(*up.map, down.map.transposed());
    assert_eq!(down.out_key, CoordKey::voxel(2));
}

#[test]
fn wrong_input_set_is_an_error() {
    let cache = MapCache::new(CoordKey::voxel(1), CoordSet::from_coords(cells3(23, 50)));
    let x = SparseTensor::new(
        Tensor::zeros((50, 2), DType::F32, &Device::Cpu).unwrap(),
        CoordKey::voxel(1),
        cache.clone(),
    )
    .unwrap();
    let vb = VarBuilder::zeros(DType::F32, &Device::Cpu);
    let dil = SparseConv::new(vb.clone(), 2, 2, MapKind::Dilate { kernel: 3 }, 2).unwrap();
    assert!(dil.forward(&x).is_err(), "dilating a 3-D set must fail");
    let up = SparseConv::new(vb.clone(), 2, 2, MapKind::Up { kernel: 2 }, 3).unwrap();
    assert!(
        up.forward_to(&x, CoordKey::voxel(1)).is_err(),
        "up-sampling from the fine set itself must fail"
    );
    let hc = SparseConv::new(vb, 2, 2, MapKind::HeightCompress { levels: 3 }, 3).unwrap();
    assert!(hc.forward(&x).is_err(), "z levels beyond the kernel must fail");
    assert!(SparseTensor::new(
        Tensor::zeros((49, 2), DType::F32, &Device::Cpu).unwrap(),
        CoordKey::voxel(1),
        cache
    )
    .is_err());
}

#[test]
fn voxelize_features_and_mean() {
    let grid = voxelize::VoxelGrid {
        range: [-4.0, -4.0, -3.0, 4.0, 4.0, 1.0],
        voxel_size: [0.4, 0.4, 0.4],
    };
    assert_eq!(grid.dims(), [20, 20, 10]);
    let a: Vec<[f32; 4]> = vec![
        [0.1, 0.1, -0.1, 0.5],
        [0.3, 0.2, -0.15, 0.7],
        [3.9, -3.9, 0.9, 1.0],
        [9.0, 0.0, 0.0, 1.0],
    ];
    let b: Vec<[f32; 4]> = vec![[0.1, 0.1, -0.1, 0.2]];
    let v = voxelize::voxelize(&grid, &[&a, &b]);
    // The out-of-range point is dropped; the two close points share a voxel; batch 1 is apart.
    assert_eq!(v.num_points(), 4);
    assert_eq!(v.num_voxels(), 3);
    assert_eq!(v.assignment.point_voxel, vec![0, 0, 1, 2]);
    let set = v.cache.set(CoordKey::voxel(1)).unwrap();
    assert_eq!(set.coords()[0], [0, 10, 10, 7]);
    assert_eq!(set.coords()[2], [1, 10, 10, 7]);
    let f = &v.point_features;
    let p0 = &f[0..7];
    assert!((p0[0] - 4.1 / 8.0).abs() < 1e-6 && (p0[2] - 2.9 / 4.0).abs() < 1e-6 && p0[3] == 0.5);
    // Offsets to the voxel mean of the first two points are opposite.
    for a in 0..3 {
        assert!((f[4 + a] + f[7 + 4 + a]).abs() < 1e-6);
    }
    assert!((f[4] - (-0.1)).abs() < 1e-6);
    assert!(
        f[2 * 7 + 4..2 * 7 + 7].iter().all(|d| d.abs() < 1e-6),
        "a lone point is its voxel's mean"
    );
}

/// The voxeliser's one-pass table (a grid small enough) and its fallback (a grid too large for
/// a table over all of it) both give, bit for bit, what a plain map-based voxeliser gives:
/// voxels in order of first point, each point's voxel, and the features with f64 means.
#[test]
fn voxelize_matches_a_plain_map_reference() {
    fn reference(
        grid: &voxelize::VoxelGrid,
        clouds: &[&[[f32; 4]]],
    ) -> (Vec<Coord>, Vec<u32>, Vec<f32>) {
        let dims = grid.dims();
        let (mut rows, mut coords, mut point_voxel) = (BTreeMap::new(), Vec::new(), Vec::new());
        let mut kept = Vec::new();
        for (b, cloud) in clouds.iter().enumerate() {
            for p in cloud.iter() {
                let v: [f32; 3] =
                    std::array::from_fn(|a| (p[a] - grid.range[a]) / grid.voxel_size[a]);
                if !(0..3).all(|a| v[a] >= 0.0 && (v[a].floor() as i32) < dims[a]) {
                    continue;
                }
                let c = [b as i32, v[0] as i32, v[1] as i32, v[2] as i32];
                let r = *rows.entry(c).or_insert_with(|| {
                    coords.push(c);
                    coords.len() as u32 - 1
                });
                point_voxel.push(r);
                kept.push(*p);
            }
        }
        let mut sums = vec![[0f64; 4]; coords.len()];
        for (p, &r) in kept.iter().zip(&point_voxel) {
            for a in 0..3 {
                sums[r as usize][a] += f64::from(p[a]);
            }
            sums[r as usize][3] += 1.0;
        }
        let mut f = Vec::new();
        for (p, &r) in kept.iter().zip(&point_voxel) {
            let s = sums[r as usize];
            for (a, &x) in p[..3].iter().enumerate() {
                f.push((x - grid.range[a]) / (grid.range[a + 3] - grid.range[a]));
            }
            f.push(p[3]);
            for a in 0..3 {
                f.push((f64::from(p[a]) - s[a] / s[3]) as f32);
            }
        }
        (coords, point_voxel, f)
    }
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let clouds: Vec<Vec<[f32; 4]>> = (0..2)
        .map(|_| {
            (0..20000)
                .map(|_| {
                    // Clustered so voxels hold several points, some points outside the range.
                    let c = [rng.random_range(-12..12) as f32, rng.random_range(-12..12) as f32];
                    [
                        c[0] + rng.random_range(-0.3..0.3),
                        c[1] + rng.random_range(-0.3..0.3),
                        rng.random_range(-3.5..1.5),
                        rng.random_range(0.0..1.0),
                    ]
                })
                .collect()
        })
        .collect();
    let refs: Vec<&[[f32; 4]]> = clouds.iter().map(|c| c.as_slice()).collect();
    let grids = [
        voxelize::VoxelGrid { range: [-10.0, -10.0, -3.0, 10.0, 10.0, 1.0], voxel_size: [0.4; 3] },
        // 2 x 1000 x 1000 x 200 cells: no table over the whole grid.
        voxelize::VoxelGrid { range: [-10.0, -10.0, -3.0, 10.0, 10.0, 1.0], voxel_size: [0.02; 3] },
    ];
    for grid in &grids {
        let v = voxelize::voxelize(grid, &refs);
        let (coords, point_voxel, features) = reference(grid, &refs);
        assert!(point_voxel.len() > 20000 && point_voxel.len() < 40000, "some points dropped");
        assert!(coords.len() < point_voxel.len(), "voxels shared");
        assert_eq!(v.cache.set(CoordKey::voxel(1)).unwrap().coords(), &coords[..]);
        assert_eq!(v.assignment.point_voxel, point_voxel);
        assert_eq!(
            v.assignment.counts.iter().map(|&n| n as usize).sum::<usize>(),
            point_voxel.len()
        );
        let same = v.point_features.iter().zip(&features).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same && v.point_features.len() == features.len());
    }
}

#[test]
fn scatter_mean_forward_and_gradient() {
    let a = Arc::new(scatter_mean::Assignment::new(vec![1, 0, 1, 1], 3));
    let x = Var::from_vec(vec![1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], (4, 2), &Device::Cpu)
        .unwrap();
    let y = scatter_mean::scatter_mean(x.as_tensor(), a).unwrap();
    assert_eq!(
        y.to_vec2::<f64>().unwrap(),
        vec![vec![3.0, 4.0], vec![13.0 / 3.0, 16.0 / 3.0], vec![0.0, 0.0]]
    );
    let r = Tensor::from_vec(vec![1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0], (3, 2), &Device::Cpu).unwrap();
    let g = (y * r).unwrap().sum_all().unwrap().backward().unwrap();
    let dx = g.get(x.as_tensor()).unwrap().to_vec2::<f64>().unwrap();
    assert_eq!(dx[1], vec![1.0, 2.0]);
    assert!((dx[0][0] - 1.0).abs() < 1e-12 && (dx[3][1] - 4.0 / 3.0).abs() < 1e-12);
}

#[test]
fn results_are_bit_identical_across_thread_counts() {
    let cells = random_cells(&mut ChaCha8Rng::seed_from_u64(24), 3000, [30, 30, 5], 3);
    let cache = MapCache::new(CoordKey::voxel(1), CoordSet::from_coords(cells));
    let map = cache.resolve(CoordKey::voxel(1), MapKind::Submanifold { kernel: 3 }).unwrap().map;
    let dev = Device::Cpu;
    let x = Var::randn(0f32, 1.0, (3000, 8), &dev).unwrap();
    let w = Var::randn(0f32, 1.0, (27, 8, 8), &dev).unwrap();
    let r = crate::nn::seeded::randn(115, 0.0, 1.0, (3000, 8), candle_core::DType::F32);
    let run = |threads: usize| -> Vec<Vec<f32>> {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let y = conv_op::sparse_conv(x.as_tensor(), w.as_tensor(), map.clone()).unwrap();
            let g = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
            [&y, g.get(x.as_tensor()).unwrap(), g.get(w.as_tensor()).unwrap()]
                .iter()
                .map(|t| t.flatten_all().unwrap().to_vec1().unwrap())
                .collect()
        })
    };
    assert_eq!(run(1), run(3));
}
