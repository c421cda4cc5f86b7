//! Fixtures and timings for `tacood bench perception`: ray-cast scans of a street scene voxelised
//! at 0.4 m give fixed kernel maps; each layer is timed forward and forward+backward, and the maps
//! are exported (`.npy`) so a PyTorch script runs the same gather-matmul-scatter on them.

use super::cache::MapCache;
use super::conv_op::sparse_conv;
use super::coords::CoordKey;
use super::maps::{KernelMap, MapKind};
use super::voxelize::{voxelize, VoxelGrid};
use crate::nn::MultiHeadAttention;
use candle_core::{DType, Device, Result, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// The grid of the bench scene (z range [-3, 1] m like the model's).
pub const GRID: VoxelGrid =
    VoxelGrid { range: [-51.2, -51.2, -3.0, 51.2, 51.2, 1.0], voxel_size: [0.4, 0.4, 0.4] };

/// Where the bench's sensors stand in the street scene (x, y); one scan each, batched like the
/// agents of a cooperative frame.
pub const SENSORS: [[f32; 2]; 6] =
    [[0.0, 0.0], [22.0, 1.5], [-26.0, -2.0], [1.5, 30.0], [-2.0, -19.0], [-45.0, 2.0]];

/// Scans of a four-way intersection (corner buildings, seeded cars, poles and bushes) by rotating
/// 64-beam LiDARs 1.8 m above the ground at `SENSORS`; points `[x, y, z, intensity]` in each
/// sensor's frame.
pub fn street_scans(seed: u64) -> Vec<Vec<[f32; 4]>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Axis-aligned boxes [xmin, ymin, zmin, xmax, ymax, zmax] in the world (ground z 0).
    let mut boxes: Vec<[f32; 6]> = Vec::new();
    for (sx, sy) in [(1.0f32, 1.0f32), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
        let (a, b) = (12.0f32, 90.0f32);
        boxes.push([
            (sx * a).min(sx * b),
            (sy * a).min(sy * b),
            0.0,
            (sx * a).max(sx * b),
            (sy * a).max(sy * b),
            14.0,
        ]);
    }
    for _ in 0..60 {
        let along = rng.random_range(-90.0f32..90.0);
        let lane = rng.random_range(-10.0f32..10.0);
        let (l, w, h) = (
            rng.random_range(3.8f32..5.2),
            rng.random_range(1.7f32..2.0),
            rng.random_range(1.4f32..1.9),
        );
        let (cx, cy, lx, ly) =
            if rng.random_bool(0.5) { (along, lane, l, w) } else { (lane, along, w, l) };
        boxes.push([cx - lx / 2.0, cy - ly / 2.0, 0.0, cx + lx / 2.0, cy + ly / 2.0, h]);
    }
    for _ in 0..80 {
        let along = rng.random_range(-90.0f32..90.0);
        let side = if rng.random_bool(0.5) { 11.0 } else { -11.0 };
        let (cx, cy) = if rng.random_bool(0.5) { (along, side) } else { (side, along) };
        let (s, h) = (rng.random_range(0.2f32..1.2), rng.random_range(0.8f32..5.0));
        boxes.push([cx - s / 2.0, cy - s / 2.0, 0.0, cx + s / 2.0, cy + s / 2.0, h]);
    }
    SENSORS
        .iter()
        .map(|&[x, y]| {
            // Boxes in this sensor's frame (sensor 1.8 m above the ground, axes as the world's).
            let local: Vec<[f32; 6]> = boxes
                .iter()
                .map(|b| [b[0] - x, b[1] - y, b[2] - 1.8, b[3] - x, b[4] - y, b[5] - 1.8])
                .collect();
            scan(&local, &mut rng)
        })
        .collect()
}

fn scan(boxes: &[[f32; 6]], rng: &mut ChaCha8Rng) -> Vec<[f32; 4]> {
    let (beams, columns) = (64, 2048);
    let mut points = Vec::with_capacity(beams * columns);
    for b in 0..beams {
        let elev = (-24.8f32 + (26.8 * b as f32) / (beams - 1) as f32).to_radians();
        for c in 0..columns {
            let az = std::f32::consts::TAU * c as f32 / columns as f32;
            let d = [elev.cos() * az.cos(), elev.cos() * az.sin(), elev.sin()];
            let mut t = if d[2] < 0.0 { -1.8 / d[2] } else { f32::INFINITY };
            for bx in boxes {
                if let Some(tb) = ray_box(d, bx) {
                    t = t.min(tb);
                }
            }
            if t.is_finite() && t < 120.0 {
                points.push([t * d[0], t * d[1], t * d[2], rng.random_range(0.0..1.0)]);
            }
        }
    }
    points
}

/// Entry distance of a ray from the origin into an axis-aligned box (slab test).
fn ray_box(d: [f32; 3], b: &[f32; 6]) -> Option<f32> {
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for a in 0..3 {
        let inv = 1.0 / d[a];
        let (mut n, mut f) = (b[a] * inv, b[a + 3] * inv);
        if n > f {
            std::mem::swap(&mut n, &mut f);
        }
        t0 = t0.max(n);
        t1 = t1.min(f);
    }
    (t0 <= t1 && t0 > 0.0).then_some(t0)
}

/// One timed sparse conv layer.
pub struct ConvCase {
    pub name: String,
    pub map: Arc<KernelMap>,
    pub c_in: usize,
    pub c_out: usize,
}

/// The layers of the bench on the scene's maps: submanifold 3-D at strides 1 (32->32) and 2
/// (64->64), and a dilating 2-D 3x3 conv on the stride-2 BEV cells (64->64).
pub fn conv_cases(seed: u64) -> std::result::Result<Vec<ConvCase>, super::SparseError> {
    let scans = street_scans(seed);
    let refs: Vec<&[[f32; 4]]> = scans.iter().map(|s| s.as_slice()).collect();
    let vox = voxelize(&GRID, &refs);
    let cache: &Arc<MapCache> = &vox.cache;
    let subm = MapKind::Submanifold { kernel: 3 };
    let s1 = cache.resolve(CoordKey::voxel(1), subm)?;
    cache.resolve(CoordKey::voxel(1), MapKind::Down { kernel: 2 })?;
    let s2 = cache.resolve(CoordKey::voxel(2), subm)?;
    cache.resolve(CoordKey::voxel(2), MapKind::HeightCompress { levels: 5 })?;
    let dil = cache.resolve(CoordKey::bev(2), MapKind::Dilate { kernel: 3 })?;
    let case = |name: &str, map: Arc<KernelMap>, c_in, c_out| ConvCase {
        name: format!("{name} {}->{} cells {c_in}->{c_out}", map.n_in, map.n_out),
        map,
        c_in,
        c_out,
    };
    Ok(vec![
        case("submanifold 3-D s1", s1.map, 32, 32),
        case("submanifold 3-D s2", s2.map, 64, 64),
        case("dilating 2-D 3x3", dil.map, 64, 64),
    ])
}

/// Median forward and forward+backward times in milliseconds.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    pub forward_ms: f64,
    pub total_ms: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_it(reps: usize, mut f: impl FnMut(bool) -> Result<()>) -> Result<Timing> {
    f(true)?;
    let mut fwd = Vec::with_capacity(reps);
    let mut tot = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        f(false)?;
        fwd.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        f(true)?;
        tot.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(Timing { forward_ms: median(fwd), total_ms: median(tot) })
}

/// Times `y = conv(x)` and its backward for `loss = sum(y * r)` (f32).
pub fn time_conv(case: &ConvCase, reps: usize) -> Result<Timing> {
    let dev = Device::Cpu;
    let x = Var::randn(0f32, 1.0, (case.map.n_in, case.c_in), &dev)?;
    let w = Var::randn(0f32, 0.1, (case.map.volume(), case.c_in, case.c_out), &dev)?;
    let r = crate::nn::seeded::randn(
        116,
        0.0,
        1.0,
        (case.map.n_out, case.c_out),
        candle_core::DType::F32,
    );
    time_it(reps, |backward| {
        let y = sparse_conv(x.as_tensor(), w.as_tensor(), case.map.clone())?;
        let loss = (y * &r)?.sum_all()?;
        if backward {
            let g = loss.backward()?;
            debug_assert!(g.get(w.as_tensor()).is_some());
        } else {
            loss.to_scalar::<f32>()?;
        }
        Ok(())
    })
}

/// Attention sizes of the bench: 4 heads, 1280 queries, 1792 keys, d_model 128.
pub const ATTENTION: (usize, usize, usize, usize) = (4, 1280, 1792, 128);

/// Times multi-head attention with its four projections, forward and backward.
pub fn time_attention(reps: usize) -> Result<Timing> {
    let (heads, lq, lk, d) = ATTENTION;
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let att = MultiHeadAttention::new(VarBuilder::from_varmap(&vm, DType::F32, &dev), d, heads)?;
    let q = Var::randn(0f32, 1.0, (1, lq, d), &dev)?;
    let kv = Var::randn(0f32, 1.0, (1, lk, d), &dev)?;
    let r = crate::nn::seeded::randn(117, 0.0, 1.0, (1, lq, d), candle_core::DType::F32);
    time_it(reps, |backward| {
        let loss =
            (att.forward(q.as_tensor(), kv.as_tensor(), kv.as_tensor(), None)? * &r)?.sum_all()?;
        if backward {
            loss.backward()?;
        } else {
            loss.to_scalar::<f32>()?;
        }
        Ok(())
    })
}

/// Stride-1 voxels of the bench scans in the grid of `cfg`.
pub fn bench_voxels(cfg: &crate::backbone::Config) -> usize {
    let scans = street_scans(1);
    let refs: Vec<&[[f32; 4]]> = scans.iter().map(|s| s.as_slice()).collect();
    voxelize(&cfg.grid, &refs).num_voxels()
}

/// Point clouds, `[x, y, z, intensity]` each.
type Scans = Vec<Vec<[f32; 4]>>;

/// The bench scans and a freshly initialised backbone of `cfg` (with its variables).
fn bench_backbone(
    cfg: &crate::backbone::Config,
) -> Result<(Scans, VarMap, crate::backbone::Backbone)> {
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
    let net = crate::backbone::Backbone::new(vb, cfg)?;
    Ok((street_scans(1), vm, net))
}

/// Times the whole backbone of `cfg` (training mode) on the bench scans, forward and backward of
/// a loss on both BEV maps.
pub fn time_backbone(cfg: &crate::backbone::Config, reps: usize) -> Result<Timing> {
    let (scans, _, net) = bench_backbone(cfg)?;
    let refs: Vec<&[[f32; 4]]> = scans.iter().map(|s| s.as_slice()).collect();
    let dev = Device::Cpu;
    time_it(reps, |backward| {
        // Voxelising and building the maps is part of every training step.
        let vox = voxelize(&cfg.grid, &refs);
        let out = net.forward(&vox, &dev, true)?;
        let loss =
            (out.local.features().sqr()?.mean_all()? + out.global.features().sqr()?.mean_all()?)?;
        if backward {
            loss.backward()?;
        } else {
            loss.to_scalar::<f32>()?;
        }
        Ok(())
    })
}

/// A backbone's size on the bench scans and its training-mode timing (`profile_backbone`).
#[derive(Debug, Clone, Copy)]
pub struct BackboneProfile {
    pub parameters: usize,
    /// Stride-1 input cells (voxels, or pillars for `kind: pillars`).
    pub input_cells: usize,
    /// Cells of P^l (after DilationConv) and of P~g.
    pub local_cells: usize,
    pub global_cells: usize,
    pub timing: Timing,
}

/// `time_backbone` with the model's parameter count and its maps' sizes.
pub fn profile_backbone(cfg: &crate::backbone::Config, reps: usize) -> Result<BackboneProfile> {
    let (scans, vm, net) = bench_backbone(cfg)?;
    let refs: Vec<&[[f32; 4]]> = scans.iter().map(|s| s.as_slice()).collect();
    let vox = voxelize(&cfg.grid, &refs);
    let out = net.forward(&vox, &Device::Cpu, false)?;
    // Trainable parameters: the norms' running statistics are not.
    let parameters = vm
        .data()
        .lock()
        .expect("the var map is not poisoned")
        .iter()
        .filter(|(name, _)| !name.contains("running_"))
        .map(|(_, v)| v.elem_count())
        .sum();
    Ok(BackboneProfile {
        parameters,
        input_cells: vox.num_voxels(),
        local_cells: out.local.len(),
        global_cells: out.global.len(),
        timing: time_backbone(cfg, reps)?,
    })
}

/// Writes each case's map as `case{i}_{in,out,start}.npy` (int64) and `cases.json` into `dir`.
pub fn export_cases(cases: &[ConvCase], dir: &Path) -> std::io::Result<()> {
    let mut meta = Vec::new();
    for (i, c) in cases.iter().enumerate() {
        let m = &c.map;
        let mut ins = Vec::with_capacity(m.num_pairs());
        let mut outs = Vec::with_capacity(m.num_pairs());
        let mut start = vec![0i64];
        for k in 0..m.volume() {
            let (a, b) = m.pairs(k);
            ins.extend(a.iter().map(|&v| i64::from(v)));
            outs.extend(b.iter().map(|&v| i64::from(v)));
            start.push(ins.len() as i64);
        }
        write_npy_i64(&dir.join(format!("case{i}_in.npy")), &ins)?;
        write_npy_i64(&dir.join(format!("case{i}_out.npy")), &outs)?;
        write_npy_i64(&dir.join(format!("case{i}_start.npy")), &start)?;
        meta.push(serde_json::json!({
            "name": c.name, "prefix": format!("case{i}"), "n_in": m.n_in, "n_out": m.n_out,
            "c_in": c.c_in, "c_out": c.c_out,
        }));
    }
    let (heads, lq, lk, d) = ATTENTION;
    let all = serde_json::json!({ "convs": meta, "attention": { "heads": heads, "lq": lq, "lk": lk, "d": d } });
    std::fs::write(dir.join("cases.json"), serde_json::to_vec_pretty(&all)?)
}

/// A 1-D little-endian int64 `.npy` (format 1.0).
fn write_npy_i64(path: &Path, v: &[i64]) -> std::io::Result<()> {
    let mut header =
        format!("{{'descr': '<i8', 'fortran_order': False, 'shape': ({},), }}", v.len());
    // Magic (6) + version (2) + length (2) + header + '\n' is padded to a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = Vec::with_capacity(10 + header.len() + 8 * v.len());
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for x in v {
        bytes.extend_from_slice(&x.to_le_bytes());
    }
    std::fs::write(path, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned_and_data_follows() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        write_npy_i64(&p, &[1, -2, 3]).unwrap();
        let b = std::fs::read(p).unwrap();
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(b.len(), 10 + hlen + 24);
        assert_eq!(i64::from_le_bytes(b[10 + hlen + 8..10 + hlen + 16].try_into().unwrap()), -2);
    }

    #[test]
    fn ray_box_hits_the_near_face() {
        let t = ray_box([1.0, 0.0, 0.0], &[5.0, -1.0, -1.0, 6.0, 1.0, 1.0]).unwrap();
        assert!((t - 5.0).abs() < 1e-6);
        assert!(ray_box([-1.0, 0.0, 0.0], &[5.0, -1.0, -1.0, 6.0, 1.0, 1.0]).is_none());
    }
}
