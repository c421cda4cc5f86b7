//! `tacood bench <target>`: speed measurements, written to `results/` with command, machine, date.

use anyhow::{bail, Context};
use perception::sparse::bench as pb;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Time a part of the pipeline and compare it with a reference implementation.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to benchmark.
    #[arg(value_enum)]
    pub target: Target,
    /// Timed repetitions per layer (the median is reported), after one warm-up run.
    #[arg(long, default_value_t = 7)]
    pub reps: usize,
    /// Rounds alternating ours and PyTorch (each layer keeps its best round).
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Threads on both sides (rayon/candle and PyTorch).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Python venv holding PyTorch; created and filled on first use (pip, about 5 GB).
    #[arg(long, default_value = ".venv-bench")]
    pub venv: PathBuf,
    /// Model config whose backbone is timed as a whole (ours only).
    #[arg(long, default_value = "perception/config/cpu.yaml")]
    pub config: PathBuf,
    /// The single-frame detector timed (safetensors; its config is the .yaml beside them)
    /// [default: the shipped weights].
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Markdown table written here (atomically).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// LiDAR: the caster build to time (default: the widest this CPU runs), e.g. `v3` to see
    /// what an AVX2-only machine gets.
    #[arg(long, value_enum)]
    pub isa: Option<IsaArg>,
}

/// `sim::lidar::caster::Isa` as a command-line value.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum IsaArg {
    /// x86-64 baseline (SSE2).
    Base,
    /// AVX2, FMA, BMI.
    V3,
    /// V3 and the AVX-512 kernels.
    V4,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Target {
    /// Sparse convs (fwd+bwd) and attention against PyTorch CPU on the same kernel maps.
    Perception,
    /// LiDAR ray casting (7 HDL-64E, default intersection, meshes, moving traffic) against
    /// Open3D's RaycastingScene on the same rays and triangles.
    Lidar,
    /// The single-frame detector's inference on one 64-beam, 2048-column scan at +-51.2 m:
    /// voxelisation, network, decoding, NMS (also part of `perception`).
    SingleFrame,
    /// StreamLTS (CPU config) frames of an ego and two cooperators on the bench's street
    /// scans, memory carried (also part of `perception`).
    Streamlts,
    /// The front end of `--config` (its `backbone.kind`) in training mode on the bench's street
    /// scans: forward and backward, parameters, map sizes and this process's peak memory. Run
    /// once per config to compare front ends (results/baselines).
    Backbone,
}

pub fn main(a: Args) -> anyhow::Result<()> {
    if a.reps == 0 || a.threads == 0 || a.rounds == 0 {
        return Err(
            super::BadInput("--reps, --rounds and --threads must be at least 1".into()).into()
        );
    }
    match a.target {
        Target::Perception => perception(&a),
        Target::Lidar => lidar(&a),
        Target::SingleFrame => one_report(&a, "results/bench_single_frame.md", single_frame),
        Target::Backbone => one_report(&a, "results/bench_backbone.md", backbone),
        Target::Streamlts => one_report(&a, "results/bench_streamlts.md", streamlts),
    }
}

/// StreamLTS's CPU config, its backbone and RoI head from the shipped single-frame weights and
/// its fusion as initialised (the time does not depend on the values), loaded as constants as
/// `tacood run` loads a model; frames of an ego and two cooperators: the last line
/// (`streamlts_frames_per_second=`) and a Markdown report.
fn streamlts(a: &Args) -> anyhow::Result<(String, String)> {
    use perception::streamlts::{bench, model::StreamLts, online};
    // The repository's config wherever the bench is started (as the shipped weights are found).
    let config =
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/perception/config/streamlts_cpu.yaml"));
    let sf = PathBuf::from(sim::scenario::SHIPPED_SINGLE_FRAME_WEIGHTS);
    let (_, store) = StreamLts::from_single_frame(&config, &sf, 1)?;
    let dir = sim::cleanup::temp_folder("bench-weights")
        .context("creating a temporary folder for the weights")?;
    let weights = dir.path().join("streamlts.safetensors");
    online::save(&store, &config, &weights)?;
    let det = online::StreamLtsDetector::load(&weights)?;
    let agents = 3;
    eprintln!("timing StreamLTS: {agents} agents, {} frames after 3 warm-up frames ...", a.reps);
    let times = bench::time_frames(&det.model, agents, 3, a.reps)?;
    let sorted = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v
    };
    let t = sorted(&times.total);
    let median = t[t.len() / 2];
    let fe = sorted(&times.front_ends)[t.len() / 2];
    let rest: Vec<f64> = times.total.iter().zip(&times.front_ends).map(|(a, b)| a - b).collect();
    let rest = sorted(&rest)[t.len() / 2];
    let fps = 1.0 / median;
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let tf = &det.model.config.streamlts.temp_fusion;
    let report = format!(
        "# StreamLTS inference\n\n- command: `{command}`\n- machine: {}\n- date: {}\n- threads: {}\n- model: {} (K_roi {}, K_q {}, T {}, d_model {}), backbone and RoI head from {}\n- input: an ego and {} cooperators, each a 64-beam, 2048-column scan of the bench's street scene, memory carried (full from the 4th frame)\n- timing: the median of {} frames after 3 warm-up frames; range {:.1}-{:.1} ms\n\n| per frame, median | ms |\n|---|---|\n| the agents' front ends (voxelise, backbone, RoI head, top-K; side by side), timed again alone | {:.1} |\n| the rest (TempFusion per agent, SpatialFusion, GQDet, NMS): per frame, total minus front ends | {:.1} |\n| total (the frame, as `tacood run` runs it) | {:.1} |\n\nstreamlts_frames_per_second={:.2}\n",
        machine(),
        date(),
        a.threads,
        config.display(),
        tf.k_roi,
        tf.k_q,
        tf.frames,
        tf.d_model,
        sf.display(),
        agents - 1,
        a.reps,
        t[0] * 1e3,
        t[t.len() - 1] * 1e3,
        fe * 1e3,
        rest * 1e3,
        median * 1e3,
        fps,
    );
    Ok((format!("streamlts_frames_per_second={fps:.2}"), report))
}

/// The front end of `--config` in training mode: the last line (`backbone_train_step_ms=`) and
/// a Markdown report. The peak memory is this process's (`VmHWM`), which did nothing else.
fn backbone(a: &Args) -> anyhow::Result<(String, String)> {
    let cfg = perception::backbone::Config::from_yaml_file(&a.config)
        .map_err(|e| super::BadInput(e.to_string()))?;
    eprintln!("timing the {:?} front end of {} ...", cfg.kind, a.config.display());
    let p = pb::profile_backbone(&cfg, a.reps)?;
    let peak = perception::train::memory::peak_rss_bytes()
        .map_or("n/a".to_string(), |b| format!("{:.1}", b as f64 / (1024.0 * 1024.0)));
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let t = p.timing;
    let report = format!(
        "# Front end in training mode\n\n- command: `{command}`\n- machine: {}\n- date: {}\n- threads: {}\n- config: {} (`backbone.kind: {}`, grid {:?}, voxel {:?})\n- input: the bench's street scans (batch of one scan), a fresh process\n- timing: the median of {} runs after a warm-up\n\n| | |\n|---|---|\n| trainable parameters | {} |\n| input cells (stride 1) | {} |\n| P^l cells (after DilationConv) | {} |\n| P~g cells | {} |\n| forward, ms (voxelise, maps, point MLP, encoder, DilationConv) | {:.1} |\n| forward + backward, ms | {:.1} |\n| peak memory of the process (VmHWM), MiB | {peak} |\n\nbackbone_train_step_ms={:.2}\n",
        machine(),
        date(),
        a.threads,
        a.config.display(),
        format!("{:?}", cfg.kind).to_lowercase(),
        cfg.grid.range,
        cfg.grid.voxel_size,
        a.reps,
        p.parameters,
        p.input_cells,
        p.local_cells,
        p.global_cells,
        t.forward_ms,
        t.total_ms,
        t.total_ms,
    );
    Ok((format!("backbone_train_step_ms={:.2}", t.total_ms), report))
}

/// A target that makes one report: run it on `--threads`, write its Markdown to `--out` (else
/// `default`), print where, then its last line.
fn one_report(
    a: &Args,
    default: &str,
    target: fn(&Args) -> anyhow::Result<(String, String)>,
) -> anyhow::Result<()> {
    set_threads(a.threads)?;
    let (line, report) = target(a)?;
    let path = a.out.clone().unwrap_or_else(|| PathBuf::from(default));
    write_report(&path, &report)?;
    println!("results: {}", path.display());
    println!("{line}");
    Ok(())
}

fn set_threads(threads: usize) -> anyhow::Result<()> {
    std::env::set_var("RAYON_NUM_THREADS", threads.to_string());
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .context("setting up the rayon thread pool")
}

fn write_report(path: &Path, report: &str) -> anyhow::Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    sim::export::atomic_write(path, report.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// Times the single-frame detector on the bench's first street scan: the last line
/// (`single_frame_forward_ms=`) and a Markdown report with the stage breakdown.
fn single_frame(a: &Args) -> anyhow::Result<(String, String)> {
    let weights = a
        .weights
        .clone()
        .unwrap_or_else(|| PathBuf::from(sim::scenario::SHIPPED_SINGLE_FRAME_WEIGHTS));
    let det = perception::detector::inference::TrainedDetector::load(&weights)
        .map_err(|e| super::BadInput(format!("--weights {}: {e}", weights.display())))?;
    let scan = pb::street_scans(1).swap_remove(0);
    eprintln!("timing the single-frame detector on a scan of {} points ...", scan.len());
    let t = det.time_detect(&scan, a.reps)?;
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let report = format!(
        "# Single-frame detector inference\n\n- command: `{command}`\n- machine: {}\n- date: {}\n- threads: {}\n- weights: {}\n- input: one 64-beam, 2048-column scan of the bench's street scene ({} points), grid {:?}\n- timing: the median of {} runs (by total) after a warm-up\n\n| stage | ms |\n|---|---|\n| voxelise | {:.2} |\n| network (kernel maps, point MLP, MinkUnet, DilationConv, head) | {:.2} |\n| decode (scores, filter, boxes) | {:.2} |\n| NMS | {:.2} |\n| total | {:.2} |\n\nsingle_frame_forward_ms={:.2}\n",
        machine(),
        date(),
        a.threads,
        weights.display(),
        scan.len(),
        det.config.backbone.grid.range,
        a.reps,
        t.voxelise_ms,
        t.network_ms,
        t.decode_ms,
        t.nms_ms,
        t.total_ms(),
        t.total_ms(),
    );
    Ok((format!("single_frame_forward_ms={:.2}", t.total_ms()), report))
}

/// The PyTorch side, compiled in so the bench runs from any directory.
const TORCH_SCRIPT: &str = include_str!("../../perception/bench/sparse_bench.py");
const TORCH_VERSION: &str = "2.13.0";

fn perception(a: &Args) -> anyhow::Result<()> {
    // Same thread count for our kernels (rayon), candle's matmul (reads RAYON_NUM_THREADS) and torch.
    set_threads(a.threads)?;
    let (single_frame_line, single_frame_report) = single_frame(a)?;
    let (streamlts_line, streamlts_report) = streamlts(a)?;
    let cfg = perception::backbone::Config::from_yaml_file(&a.config)
        .map_err(|e| super::BadInput(e.to_string()))?;
    let python = ensure_torch(&a.venv)?;
    // Other work on the machine skews both sides (PyTorch's OpenMP threads the most): recorded.
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default();

    eprintln!("building kernel maps of the street scene ...");
    let cases = pb::conv_cases(1)?;
    let dir = sim::cleanup::temp_folder("bench-maps")
        .context("creating a temporary folder for the maps")?;
    pb::export_cases(&cases, dir.path()).context("exporting the kernel maps")?;
    let script = dir.path().join("sparse_bench.py");
    std::fs::write(&script, TORCH_SCRIPT).context("writing the PyTorch script")?;

    // Rounds alternate our side and PyTorch's, and each layer keeps its fastest round, so load
    // from other work on the machine (2 shared cores) skews neither side more than the other.
    let best = |a: &mut Option<pb::Timing>, t: pb::Timing| {
        *a = Some(match *a {
            Some(b) => pb::Timing {
                forward_ms: b.forward_ms.min(t.forward_ms),
                total_ms: b.total_ms.min(t.total_ms),
            },
            None => t,
        })
    };
    let mut ours = vec![None; cases.len()];
    let mut theirs = vec![None; cases.len()];
    let (mut our_att, mut their_att, mut backbone) = (None, None, None);
    let mut torch_version = String::new();
    let mut torch_threads = serde_json::Value::Null;
    for round in 1..=a.rounds {
        for (c, o) in cases.iter().zip(&mut ours) {
            eprintln!("round {round}/{}: ours: {}", a.rounds, c.name);
            best(o, pb::time_conv(c, a.reps)?);
        }
        eprintln!("round {round}/{}: ours: attention", a.rounds);
        best(&mut our_att, pb::time_attention(a.reps)?);
        eprintln!("round {round}/{}: ours: whole backbone of {}", a.rounds, a.config.display());
        best(&mut backbone, pb::time_backbone(&cfg, a.reps)?);

        eprintln!("round {round}/{}: PyTorch: same layers ...", a.rounds);
        let out = Command::new(&python)
            .arg(&script)
            .arg(dir.path())
            .arg(a.reps.to_string())
            .arg(a.threads.to_string())
            .env("OMP_NUM_THREADS", a.threads.to_string())
            .env("MKL_NUM_THREADS", a.threads.to_string())
            .output()
            .with_context(|| format!("running {}", python.display()))?;
        if !out.status.success() {
            bail!("the PyTorch bench failed:\n{}", String::from_utf8_lossy(&out.stderr));
        }
        let torch: serde_json::Value = serde_json::from_slice(&out.stdout)
            .context("reading the PyTorch bench's JSON output")?;
        let timing = |v: &serde_json::Value| -> anyhow::Result<pb::Timing> {
            let f = |k: &str| v[k].as_f64().with_context(|| format!("PyTorch output lacks {k}"));
            Ok(pb::Timing { forward_ms: f("forward_ms")?, total_ms: f("total_ms")? })
        };
        let convs = torch["convs"].as_array().context("PyTorch output lacks convs")?;
        if convs.len() != cases.len() {
            bail!("PyTorch timed {} conv layers, we timed {}", convs.len(), cases.len());
        }
        for (t, v) in theirs.iter_mut().zip(convs) {
            best(t, timing(v)?);
        }
        best(&mut their_att, timing(&torch["attention"])?);
        torch_version = torch["torch"].as_str().unwrap_or("?").to_string();
        torch_threads = torch["threads"].clone();
    }
    let (voxels, backbone) = (pb::bench_voxels(&cfg), backbone.context("no rounds")?);
    let ours: Vec<pb::Timing> = ours.into_iter().collect::<Option<_>>().context("no rounds")?;
    let theirs: Vec<pb::Timing> = theirs.into_iter().collect::<Option<_>>().context("no rounds")?;
    let (our_att, their_att) = (our_att.context("no rounds")?, their_att.context("no rounds")?);

    let mut table = String::from(
        "| layer | pairs | ours fwd (ms) | ours fwd+bwd (ms) | PyTorch fwd (ms) | PyTorch fwd+bwd (ms) | ours / PyTorch (fwd+bwd) |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    let row = |name: &str, pairs: String, o: &pb::Timing, t: &pb::Timing| {
        format!(
            "| {name} | {pairs} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} |\n",
            o.forward_ms,
            o.total_ms,
            t.forward_ms,
            t.total_ms,
            o.total_ms / t.total_ms
        )
    };
    for ((c, o), t) in cases.iter().zip(&ours).zip(&theirs) {
        table += &row(&c.name, c.map.num_pairs().to_string(), o, t);
    }
    let (h, lq, lk, d) = pb::ATTENTION;
    table += &row(
        &format!("attention {h} heads {lq}x{lk} d={d} + projections (PyTorch: SDPA)"),
        "-".into(),
        &our_att,
        &their_att,
    );
    table += &format!(
        "| backbone of {} ({voxels} voxels, voxelisation + maps + point MLP + MinkUnet + DilationConv, train mode) | - | {:.1} | {:.1} | - | - | - |\n",
        a.config.display(),
        backbone.forward_ms,
        backbone.total_ms
    );
    let ours_sum: f64 = ours.iter().map(|t| t.total_ms).sum();
    let theirs_sum: f64 = theirs.iter().map(|t| t.total_ms).sum();
    let ratio = ours_sum / theirs_sum;
    let att_ratio = our_att.total_ms / their_att.total_ms;

    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let report = format!(
        "# Perception layer benchmark\n\n- command: `{command}`\n- machine: {}\n- date: {}\n- threads: {} (ours: rayon + gemm; PyTorch {} with {} threads)\n- scene: {} ray-cast 64-beam scans of a street scene batched, 0.4 m voxels, f32\n- timing: median of {} runs after a warm-up, best of {} rounds that alternate ours and PyTorch\n- load average before the run: {load}\n\n{table}\nSparse convs summed: ours {ours_sum:.1} ms, PyTorch {theirs_sum:.1} ms (fwd+bwd).\n\nsparse_conv_vs_pytorch={ratio:.3}\nattention_vs_sdpa={att_ratio:.3}\n",
        machine(),
        date(),
        a.threads,
        torch_version,
        torch_threads,
        pb::SENSORS.len(),
        a.reps,
        a.rounds,
    );
    let path = a.out.clone().unwrap_or_else(|| PathBuf::from("results/bench_perception.md"));
    let report = format!(
        "{report}\n{}\n{}",
        single_frame_report.replacen("# ", "## ", 1),
        streamlts_report.replacen("# ", "## ", 1)
    );
    write_report(&path, &report)?;
    print!("{table}");
    println!("{single_frame_line}");
    println!("{streamlts_line}");
    println!("attention_vs_sdpa={att_ratio:.3}");
    println!("results: {}", path.display());
    println!("sparse_conv_vs_pytorch={ratio:.3}");
    Ok(())
}

/// The venv's python with PyTorch importable; creates the venv and installs torch on first use.
fn ensure_torch(venv: &Path) -> anyhow::Result<PathBuf> {
    let python = venv.join("bin").join("python");
    let has_torch = |p: &Path| {
        Command::new(p)
            .args(["-c", "import torch, numpy"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    };
    if python.exists() && has_torch(&python) {
        return Ok(python);
    }
    eprintln!(
        "installing PyTorch {TORCH_VERSION} (CPU use of the PyPI build, about 5 GB) into {} ...",
        venv.display()
    );
    if !python.exists() {
        let st = Command::new("python3")
            .args(["-m", "venv"])
            .arg(venv)
            .status()
            .context("running python3 -m venv")?;
        if !st.success() {
            bail!("python3 -m venv {} failed", venv.display());
        }
    }
    // PyPI serves only the CUDA build; it imports only with its CUDA libraries present, and runs on the CPU.
    let st = Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--progress-bar",
            "on",
            &format!("torch=={TORCH_VERSION}"),
            "numpy",
        ])
        .status()
        .context("running pip")?;
    if !st.success() || !has_torch(&python) {
        bail!("installing PyTorch into {} failed (see pip's output above)", venv.display());
    }
    Ok(python)
}

/// The default scenario, simulated up to the bench instant.
const LIDAR_SCENARIO: &str = "scenarios/intersection.yaml";
const LIDAR_INSTANT: f64 = 15.0;

fn lidar(a: &Args) -> anyhow::Result<()> {
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default();
    let sc = sim::scenario::Scenario::load(
        Path::new(LIDAR_SCENARIO),
        &[format!("duration={}", LIDAR_INSTANT + 1.0)],
    )?;
    eprintln!("simulating {LIDAR_SCENARIO} to t = {LIDAR_INSTANT} s ...");
    let (store, _) =
        sim::traffic::simulate(&sc, None, true).context("simulating the bench traffic")?;
    let env = sim::python_env::PythonEnv::ensure().context("preparing the Python environment")?;
    eprintln!(
        "installing {} into {} (first use only) ...",
        sim::lidar::bench::OPEN3D_PACKAGES.join(" "),
        env.root.display()
    );
    env.ensure_extra("open3d", &sim::lidar::bench::OPEN3D_PACKAGES).context("installing Open3D")?;
    let world =
        sim::world::World::build(&sc, Some(&env.mesh_dir())).context("building the bench world")?;
    let mut scene = sim::lidar::bench::BenchScene::new(&sc, store, world, LIDAR_INSTANT)?;
    use sim::lidar::caster::Isa;
    if let Some(i) = a.isa {
        let isa = match i {
            IsaArg::Base => Isa::Base,
            IsaArg::V3 => Isa::V3,
            IsaArg::V4 => Isa::V4,
        };
        if !Isa::available().contains(&isa) {
            return Err(super::BadInput(format!(
                "--isa {isa:?}: this CPU runs {:?}",
                Isa::available()
            ))
            .into());
        }
        scene.isa = isa;
    }
    eprintln!(
        "casting {} sensors x {} rays ...",
        scene.rigs.len(),
        scene.rays() / scene.rigs.len() as u64
    );
    let r = scene
        .compare_open3d(&env.python, a.threads, a.reps)
        .context("(Open3D needs libusb-1.0: apt-get install libusb-1.0-0)")?;
    let m = |v: f64| v / 1e6;
    let table = format!(
        "| caster | timing | 1 thread (M rays/s) | {t} threads (M rays/s) |\n|---|---|---:|---:|\n\
         | ours | exact (each column at its own time, moving traffic) | {:.1} | {:.1} |\n\
         | ours | frozen instant | {:.1} | {:.1} |\n\
         | Open3D {} RaycastingScene | frozen instant, same rays and triangles | {:.1} | {:.1} |\n",
        m(r.exact_single),
        m(r.exact_all),
        m(r.frozen_single),
        m(r.frozen_all),
        r.open3d_version,
        m(r.open3d_single),
        m(r.open3d_all),
        t = a.threads,
    );
    // The goal is stated for the exact per-column posing (with noise and dropout); the frozen
    // instant is the like-for-like comparison of the casting alone.
    let ratio = r.exact_all / r.open3d_all;
    let frozen_ratio = r.frozen_all / r.open3d_all;
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let report = format!(
        "# LiDAR ray casting benchmark\n\n- command: `{command}`\n- machine: {}\n- date: {}\n- scene: {LIDAR_SCENARIO} at t = {LIDAR_INSTANT} s, \
         {} HDL-64E (64 x 2048 rays each, {} rays a revolution set), SUMO meshes, {} triangles in the frozen instant; \
         median of {} runs after a warm-up; Open3D's BVH build ({:.2} s, all sensors) not counted\n- our caster's build: {:?} (of {:?} on this CPU)\n\
         - agreement with Open3D (both miss, or hit within 1 cm): {:.4}%\n- load average at start (the machine is shared): {}\n\n{table}\nfrozen instant against Open3D: {frozen_ratio:.2}x; exact (the figure below): {ratio:.2}x\n\nspeedup_vs_open3d={ratio:.2}\n",
        machine(), date(), r.sensors, r.rays_per_revolution_set, r.triangles, a.reps, r.open3d_build_seconds, scene.isa, Isa::available(), 100.0 * r.agreement, load,
    );
    let path = a.out.clone().unwrap_or_else(|| PathBuf::from("results/bench_lidar.md"));
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    sim::export::atomic_write(&path, report.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    print!("{table}");
    println!("agreement_with_open3d={:.6}", r.agreement);
    println!("results: {}", path.display());
    println!("speedup_vs_open3d={ratio:.2}");
    Ok(())
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let mem_gib = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .next()
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|k| k.parse::<f64>().ok())
        })
        .map(|kib| kib / 1024.0 / 1024.0)
        .unwrap_or(0.0);
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0);
    format!("{cpu} ({}), {cores} cores, {mem_gib:.0} GiB, no GPU", isa_name())
}

/// What the CPU offers, as the figures' machine lines name it (the kernels' own choice, capped
/// by `TACOOD_ISA`, is printed where a bench uses it).
fn isa_name() -> &'static str {
    use sim::isa::Isa;
    if Isa::V4.cpu_has() {
        "AVX-512"
    } else if Isa::V3.cpu_has() {
        "AVX2, no AVX-512"
    } else {
        "no AVX2"
    }
}

fn date() -> String {
    Command::new("date")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}
