//! The whole backbone on a synthetic scene: output sets, and a gradient for every parameter.

use super::*;
use crate::sparse::voxelize::voxelize;
use crate::sparse::{CoordKey, Space};
use candle_core::{DType, Device};
use candle_nn::VarMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn config_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config").join(name)
}

fn small_config() -> Config {
    let mut cfg = Config::from_yaml_file(&config_path("cpu.yaml")).unwrap();
    cfg.grid.range = [-12.8, -12.8, -3.0, 12.8, 12.8, 1.0];
    cfg.point_channels = 4;
    cfg.enc_channels = 4;
    cfg.local_channels = 6;
    cfg.global_channels = 5;
    cfg
}

/// A ground plane and a few box-shaped clusters (cars), two batch entries.
fn scene(seed: u64) -> Vec<Vec<[f32; 4]>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..2)
        .map(|_| {
            let mut pts = Vec::new();
            for _ in 0..1500 {
                pts.push([
                    rng.random_range(-12.0..12.0),
                    rng.random_range(-12.0..12.0),
                    -1.8,
                    rng.random_range(0.0..1.0),
                ]);
            }
            for _ in 0..4 {
                let (cx, cy) = (rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
                for _ in 0..300 {
                    pts.push([
                        cx + rng.random_range(-2.0..2.0),
                        cy + rng.random_range(-0.9..0.9),
                        rng.random_range(-1.8..-0.3),
                        rng.random_range(0.0..1.0),
                    ]);
                }
            }
            pts
        })
        .collect()
}

#[test]
fn shipped_configs_parse() {
    let cpu = Config::from_yaml_file(&config_path("cpu.yaml")).unwrap();
    let paper = Config::from_yaml_file(&config_path("paper.yaml")).unwrap();
    assert_eq!(paper.enc_channels, 64);
    assert_eq!(cpu.grid.dims()[2], 10, "z range [-3, 1] m at 0.4 m");
    assert_eq!((cpu.z_levels(2), cpu.z_levels(8)), (5, 2));
}

#[test]
fn unknown_field_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.yaml");
    let text = std::fs::read_to_string(config_path("cpu.yaml"))
        .unwrap()
        .replace("enc_channels", "enc_chanels");
    std::fs::write(&p, text).unwrap();
    let e = Config::from_yaml_file(&p).unwrap_err().to_string();
    assert!(e.contains("enc_chanels") && e.contains("m.yaml"), "{e}");
}

/// `small_config` with the encoder `kind` (pillars: one z level).
fn config_of(kind: Kind) -> Config {
    let mut cfg = small_config();
    cfg.kind = kind;
    if kind == Kind::Pillars {
        cfg.grid.voxel_size[2] = 4.0;
    }
    cfg.validate(Path::new("test.yaml")).unwrap();
    cfg
}

#[test]
fn pillars_need_one_z_level() {
    let mut cfg = small_config();
    cfg.kind = Kind::Pillars;
    let e = cfg.validate(Path::new("m.yaml")).unwrap_err().to_string();
    assert!(
        e.contains("m.yaml") && e.contains("backbone.grid") && e.contains("one z level"),
        "{e}"
    );
}

#[test]
fn forward_shapes_and_every_parameter_gets_a_gradient() {
    for kind in [Kind::Minkunet, Kind::Pillars, Kind::Voxelnet] {
        forward_shapes_and_gradients(kind);
    }
}

fn forward_shapes_and_gradients(kind: Kind) {
    let cfg = config_of(kind);
    let clouds = scene(1);
    let refs: Vec<&[[f32; 4]]> = clouds.iter().map(|c| c.as_slice()).collect();
    let vox = voxelize(&cfg.grid, &refs);
    let vm = VarMap::new();
    let dev = Device::Cpu;
    let net = Backbone::new(VarBuilder::from_varmap(&vm, DType::F32, &dev), &cfg).unwrap();
    let out = net.forward(&vox, &dev, true).unwrap();

    assert_eq!(out.local.key(), CoordKey { stride: 2, space: Space::Bev { dilations: 3 } });
    assert_eq!(out.global.key(), CoordKey::bev(8));
    assert_eq!(out.local.channels(), 6);
    assert_eq!(out.global.channels(), 5);
    // Dilation grows the local map; every BEV cell lies inside the grid at its stride.
    let p_tilde = vox.cache.set(CoordKey::bev(2)).unwrap();
    assert!(out.local.len() > p_tilde.len());
    let dims = cfg.grid.dims();
    for c in out.global.coords().coords() {
        assert!(
            c[1] >= 0
                && c[1] < (dims[0] + 7) / 8
                && c[2] >= 0
                && c[2] < (dims[1] + 7) / 8
                && c[3] == 0
        );
    }

    let loss = (out.local.features().sqr().unwrap().mean_all().unwrap()
        + out.global.features().sin().unwrap().mean_all().unwrap())
    .unwrap();
    let grads = loss.backward().unwrap();
    let vars = vm.data().lock().unwrap();
    let mut trainable = 0;
    for (name, var) in vars.iter() {
        if name.contains("running_") {
            assert!(grads.get(var.as_tensor()).is_none(), "{name} is a statistic, not a parameter");
            continue;
        }
        trainable += 1;
        let g = grads
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("{kind:?}: {name} has no gradient"));
        let n: f32 = g.abs().unwrap().sum_all().unwrap().to_scalar().unwrap();
        assert!(n > 0.0, "{kind:?}: {name} has an all-zero gradient");
    }
    assert!(trainable > 20, "{kind:?}: only {trainable} parameters");
    let prefix = format!("{kind:?}.").to_lowercase();
    assert!(vars.keys().any(|n| n.starts_with(&prefix)), "{kind:?}: no parameter under {prefix}");
}

#[test]
fn evaluation_is_deterministic() {
    for kind in [Kind::Minkunet, Kind::Pillars, Kind::Voxelnet] {
        evaluation_is_deterministic_with(kind);
    }
}

fn evaluation_is_deterministic_with(kind: Kind) {
    let cfg = config_of(kind);
    let clouds = scene(2);
    let refs: Vec<&[[f32; 4]]> = clouds.iter().map(|c| c.as_slice()).collect();
    let vm = VarMap::new();
    let dev = Device::Cpu;
    let net = Backbone::new(VarBuilder::from_varmap(&vm, DType::F32, &dev), &cfg).unwrap();
    let run = || -> Vec<f32> {
        net.forward(&voxelize(&cfg.grid, &refs), &dev, false)
            .unwrap()
            .local
            .features()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap()
    };
    assert_eq!(run(), run());
}
