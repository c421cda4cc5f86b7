//! The fast caster. Columns are cast in parallel, in tasks of consecutive columns handed out
//! in order; inside a column every beam shares the firing time, the optical centre and the
//! plane spanned by the column's azimuth and the sensor's up axis.
//!
//! Per column: the sensor's frame at the column's instant, the ground plane in closed form,
//! then the targets: `upright` for a vertical column plane (the usual mount), `tilted`
//! otherwise; then each beam's nearest hit becomes a point (`measure`) with the ray's own
//! random draw. A task whose predecessors are all in place (`output`) stages each column's
//! points in cache and streams them straight into the scan; any other writes into its
//! worker's buffer, moved into the scan in task order. `Isa` (`crate::isa`, chosen once per
//! process) picks the build of the column path.

use super::column::{Best, Column, Rings, GROUND, NO_HIT};
use super::measure::{diffuse, intensity, Measurement};
use super::output::{Destination, Ordered};
use super::rig::SensorRig;
use super::scan::{Point, Scan};
use super::scene::RevolutionScene;
use super::upright::MeshScratch;
use super::{pose_time, rng, tilted, upright, CastError};
pub use crate::isa::Isa;
use crate::scenario::Timing;
use crate::trajectory::ObjectId;
use crate::world::Surface;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// Columns per task: small enough to balance two threads and keep a task's points in cache
/// until they are moved into place, large enough to make hand-out and moves rare.
const COLUMNS_PER_TASK: u32 = 16;

/// How far (in sine of the tilt) the sensor's up axis may lean and still count as upright.
const UPRIGHT: f64 = 1e-12;

/// Cast revolution `k` into `buffer` (its old contents are dropped, its capacity reused).
pub fn cast(
    scene: &RevolutionScene,
    rig: &SensorRig,
    k: i64,
    timing: Timing,
    seed: u64,
    buffer: Vec<Point>,
) -> Result<Scan, CastError> {
    cast_with(Isa::best(), scene, rig, k, timing, seed, buffer)
}

/// `cast` with the variant compiled for `isa` (which the CPU must run: see `Isa::available`).
pub fn cast_with(
    isa: Isa,
    scene: &RevolutionScene,
    rig: &SensorRig,
    k: i64,
    timing: Timing,
    seed: u64,
    mut buffer: Vec<Point>,
) -> Result<Scan, CastError> {
    let spec = &rig.spec;
    let rings = Rings::new(&spec.elevations);
    let n = rings.len();
    let tasks = spec.azimuth_steps.div_ceil(COLUMNS_PER_TASK) as usize;
    let out = Ordered::new(&mut buffer, tasks, COLUMNS_PER_TASK as usize * n);
    let rev = Revolution {
        column: column_fn(isa),
        scene,
        rig,
        k,
        timing,
        rings: &rings,
        measurement: Measurement::new(spec),
        draws: rng::RayDraws::new(seed, rng::MEASUREMENT, rig.index as u64, k),
        looks: Looks::new(scene),
        azimuths: spec.azimuth_sin_cos(),
    };
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let failure: Mutex<Option<CastError>> = Mutex::new(None);
    let workers = rayon::current_num_threads().clamp(1, tasks.max(1));
    rayon::scope(|s| {
        for _ in 0..workers {
            s.spawn(|_| {
                let mut scratch = Scratch {
                    best: Best::new(n),
                    stage: vec![MaybeUninit::uninit(); n],
                    mesh: MeshScratch::new(isa),
                    finish: Finish::new(n),
                };
                let mut own = vec![MaybeUninit::<Point>::uninit(); COLUMNS_PER_TASK as usize * n];
                loop {
                    let c = next.fetch_add(1, Ordering::Relaxed);
                    if c >= tasks {
                        break;
                    }
                    let dest = out.claim(c);
                    let direct = matches!(dest, Destination::Direct(_));
                    let mut w = match dest {
                        Destination::Direct(d) => Writer { points: d, len: 0, stream: true },
                        Destination::Own => Writer { points: &mut own, len: 0, stream: false },
                    };
                    if !stop.load(Ordering::Relaxed) {
                        let j0 = c as u32 * COLUMNS_PER_TASK;
                        for j in j0..(j0 + COLUMNS_PER_TASK).min(spec.azimuth_steps) {
                            if let Err(e) = (rev.column)(&rev, j, &mut scratch, &mut w) {
                                stop.store(true, Ordering::Relaxed);
                                failure.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert(e);
                                w.len = 0;
                                break;
                            }
                        }
                    }
                    let len = w.len;
                    if direct {
                        super::output::fence();
                        out.submit_direct(c, len);
                    } else {
                        // SAFETY: `finish` initialised the first len slots.
                        out.submit(c, unsafe {
                            std::slice::from_raw_parts(own.as_ptr() as *const Point, len)
                        });
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    let len = out.len();
    // SAFETY: every task finished, so the first len slots hold initialised points, in order.
    unsafe { buffer.set_len(len) };
    Ok(Scan {
        agent: rig.agent.clone(),
        revolution: k,
        scan_start: rig.revolution_start(k),
        scan_end: rig.revolution_end(k),
        points: buffer,
    })
}

/// Where a task's points go (straight into the scan, or the worker's own buffer, hot in
/// cache) and how many there are so far (the first `len` slots are initialised).
struct Writer<'a> {
    points: &'a mut [MaybeUninit<Point>],
    len: usize,
    /// Straight into the scan: each column's points are staged in cache, then streamed.
    stream: bool,
}

/// What every column of one revolution shares.
struct Revolution<'a> {
    /// `cast_column` compiled for the CPU's instruction set.
    column: ColumnFn,
    scene: &'a RevolutionScene<'a>,
    rig: &'a SensorRig,
    k: i64,
    timing: Timing,
    rings: &'a Rings,
    measurement: Measurement,
    draws: rng::RayDraws,
    looks: Looks,
    /// Each column's azimuth, as (sin, cos).
    azimuths: std::sync::Arc<[(f64, f64)]>,
}

/// Object id and reflectivity by what a beam hit, at `hit.wrapping_add(2)`: `GROUND`, `NO_HIT`,
/// then the targets.
struct Looks {
    object: Vec<ObjectId>,
    reflectivity: Vec<f64>,
}

impl Looks {
    fn new(scene: &RevolutionScene) -> Looks {
        let mut object = vec![0, 0];
        let mut reflectivity = vec![Surface::Ground.reflectivity(), 0.0];
        for t in &scene.targets {
            object.push(t.id);
            reflectivity.push(t.surface.reflectivity());
        }
        Looks { object, reflectivity }
    }
}

/// Per-beam values of the measurement passes.
struct Finish {
    bits: Vec<u64>,
    z: Vec<f64>,
    keep: Vec<bool>,
    range: Vec<f64>,
    diffuse: Vec<f32>,
    intensity: Vec<f32>,
    object: Vec<ObjectId>,
}

impl Finish {
    fn new(n: usize) -> Finish {
        // Whole groups of eight for the eight-wide pass.
        let g = n.div_ceil(8) * 8;
        Finish {
            bits: vec![0; g],
            z: vec![0.0; g],
            keep: vec![false; n],
            range: vec![0.0; n],
            diffuse: vec![0.0; n],
            intensity: vec![0.0; n],
            object: vec![0; n],
        }
    }
}

/// Per-worker buffers.
struct Scratch {
    best: Best,
    /// One column's points, before they are streamed into the scan.
    stage: Vec<MaybeUninit<Point>>,
    mesh: MeshScratch,
    finish: Finish,
}

type ColumnFn = fn(&Revolution, u32, &mut Scratch, &mut Writer) -> Result<(), CastError>;

/// The builds of `cast_column` (chosen at run time, see `crate::isa`). The hot path is inlined
/// into each, so its loops can use the wider vectors; Rust never fuses a multiply and an add on
/// its own, so every variant computes the same bits (tested). (Compiling the column path for
/// AVX-512 alone measured no faster than AVX2.) V3 and V4 add hand-written kernels: mesh
/// listings and their cuts, and the measurement pass, four (AVX2) or eight (AVX-512) at a time.
fn column_fn(isa: Isa) -> ColumnFn {
    assert!(isa.is_available(), "{isa:?} is not available in this process: {:?}", Isa::available());
    match isa {
        Isa::Base => cast_column::<1>,
        #[cfg(target_arch = "x86_64")]
        Isa::V3 => |r, j, s, w| {
            // SAFETY: `column_fn` asserts V3 is available: the CPU has its features.
            unsafe { cast_column_v3(r, j, s, w) }
        },
        #[cfg(target_arch = "x86_64")]
        Isa::V4 => |r, j, s, w| {
            // SAFETY: `column_fn` asserts V4 is available: the CPU has its features.
            unsafe { cast_column_v4(r, j, s, w) }
        },
        #[cfg(not(target_arch = "x86_64"))]
        Isa::V3 | Isa::V4 => cast_column::<1>,
    }
}

/// The column path compiled for x86-64-v3, with the AVX2 measurement pass (`finish_avx2`).
///
/// # Safety
/// The CPU must have AVX2, FMA, BMI1, BMI2, LZCNT and POPCNT (`Isa::V3.cpu_has()`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
unsafe fn cast_column_v3(
    rev: &Revolution,
    j: u32,
    scratch: &mut Scratch,
    w: &mut Writer,
) -> Result<(), CastError> {
    cast_column::<4>(rev, j, scratch, w)
}

/// V3, and the measurement pass eight beams at a time with AVX-512 (`finish_avx512`).
///
/// # Safety
/// The CPU must have the V4 features (`Isa::V4.cpu_has()`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
unsafe fn cast_column_v4(
    rev: &Revolution,
    j: u32,
    scratch: &mut Scratch,
    w: &mut Writer,
) -> Result<(), CastError> {
    cast_column::<8>(rev, j, scratch, w)
}

#[inline(always)]
fn cast_column<const LANES: usize>(
    rev: &Revolution,
    j: u32,
    scratch: &mut Scratch,
    w: &mut Writer,
) -> Result<(), CastError> {
    let Revolution { scene, rig, k, timing, rings, .. } = *rev;
    let spec = &rig.spec;
    let t_fire = rig.column_time(k, j);
    let t_pose = pose_time(timing, rig, k, j);
    let f = scene.sensor.frame_at(scene.store, t_pose)?;
    let o = f.origin;
    let (sa, ca) = rev.azimuths[j as usize];
    let u = f.rotate([ca, sa, 0.0]);
    let v = [f.rot[0][2], f.rot[1][2], f.rot[2][2]];
    let best = &mut scratch.best;

    // The ground plane, every beam at once (zipped slices, no bounds checks and no branch:
    // the loop vectorises).
    let (gz, max_range) = (scene.world.ground_z, spec.max_range);
    let n = rings.len();
    if u[2] == 0.0 && v[2] == 1.0 {
        // A level sensor (the usual mount on flat ground): beam i climbs by its ring's sine,
        // so the ground is one multiply a beam.
        let h = gz - o[2];
        let per_beam = best.range[..n]
            .iter_mut()
            .zip(&mut best.target[..n])
            .zip(&mut best.cos[..n])
            .zip(rings.sin[..n].iter().zip(&rings.inv_sin[..n]));
        for (((range, target), cos), (rs, inv)) in per_beam {
            let r = h * inv;
            let hit = (*rs < 0.0) & (r >= 0.0) & (r < max_range);
            *range = if hit { r } else { max_range };
            *target = if hit { GROUND } else { NO_HIT };
            *cos = -rs;
        }
    } else {
        let per_beam = best.range[..n]
            .iter_mut()
            .zip(&mut best.target[..n])
            .zip(&mut best.cos[..n])
            .zip(rings.cos[..n].iter().zip(&rings.sin[..n]));
        for (((range, target), cos), (rc, rs)) in per_beam {
            let dz = rc * u[2] + rs * v[2];
            let r = (gz - o[2]) / dz;
            let hit = (dz < 0.0) & (r >= 0.0) & (r < max_range);
            *range = if hit { r } else { max_range };
            *target = if hit { GROUND } else { NO_HIT };
            *cos = -dz;
        }
    }

    let column = Column { o, u, v, t_pose, max_range: spec.max_range };
    if u[2].abs() <= UPRIGHT && v[0].abs() <= UPRIGHT && v[1].abs() <= UPRIGHT {
        let norm = u[0].hypot(u[1]);
        upright::cast(scene, rings, &column, [u[0] / norm, u[1] / norm], best, &mut scratch.mesh);
    } else {
        tilted::cast(scene, rings, &spec.elevations, &column, best);
    }

    if w.stream {
        let stage = &mut scratch.stage[..n];
        let mut k = 0;
        finish::<LANES>(
            rev,
            j,
            t_fire,
            [ca, sa],
            &scratch.best,
            &mut scratch.finish,
            stage,
            &mut k,
        );
        // SAFETY: `finish` initialised the first k staged slots.
        super::output::stream(&mut w.points[w.len..w.len + k], unsafe {
            std::slice::from_raw_parts(stage.as_ptr() as *const Point, k)
        });
        w.len += k;
    } else {
        finish::<LANES>(
            rev,
            j,
            t_fire,
            [ca, sa],
            &scratch.best,
            &mut scratch.finish,
            &mut w.points[w.len..w.len + n],
            &mut w.len,
        );
    }
    Ok(())
}

/// Each beam's hit to a point, as `Measurement::point` does it, in passes over the beams:
/// what was hit, with the ray's draw (dropout and noise) where the model has any; the range
/// attenuation of the intensity (f32 arithmetic only: it vectorises); then the points, written
/// branch-free one after the other (a lost beam's slot is overwritten).
// The column's state, passed apart so each borrow stays its own (a struct would tie them).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn finish<const LANES: usize>(
    rev: &Revolution,
    j: u32,
    t: f64,
    [ca, sa]: [f64; 2],
    best: &Best,
    f: &mut Finish,
    dst: &mut [MaybeUninit<Point>],
    len: &mut usize,
) {
    #[cfg(target_arch = "x86_64")]
    match LANES {
        // SAFETY: eight lanes only in `cast_column_v4`, which runs where the CPU has AVX-512.
        8 => return unsafe { finish_avx512(rev, j, t, [ca, sa], best, f, dst, len) },
        // SAFETY: four lanes only in `cast_column_v3`, which runs where the CPU has AVX2.
        4 => return unsafe { finish_avx2(rev, j, t, [ca, sa], best, f, dst, len) },
        _ => {}
    }
    let (rings, m, looks) = (rev.rings, &rev.measurement, &rev.looks);
    let n = rings.len();
    ray_draws(rev, j, f, n);
    let (bits, z) = (&f.bits[..n], &f.z[..n]);
    // What was hit (index clamped into the tables: no bounds check, so the loop vectorises;
    // every index is in range already).
    let (refl, obj) = (&looks.reflectivity[..], &looks.object[..]);
    let last = refl.len().min(obj.len()) - 1;
    let per_beam = best.range[..n]
        .iter()
        .zip(&best.target[..n])
        .zip(&best.cos[..n])
        .zip(bits.iter().zip(z.iter()));
    let out = f.keep[..n]
        .iter_mut()
        .zip(f.range[..n].iter_mut())
        .zip(f.diffuse[..n].iter_mut().zip(f.object[..n].iter_mut()));
    for ((((range, target), cos), (bits, z)), ((keep, noisy), (dif, object))) in per_beam.zip(out) {
        let hit = (target.wrapping_add(2) as usize).min(last);
        *keep = (*target != NO_HIT) & m.keeps(*range, *bits);
        *noisy = m.noisy_range(*range, *z);
        *dif = diffuse(refl[hit], *cos);
        *object = obj[hit];
    }
    for ((v, dif), range) in f.intensity.iter_mut().zip(&f.diffuse).zip(&best.range) {
        *v = intensity(*dif, *range as f32);
    }
    let dst = &mut dst[..n];
    // Every per-beam slice cut to n: no bounds checks in the loop.
    let (range, cos, sin, inten, object, keep) = (
        &f.range[..n],
        &rings.cos[..n],
        &rings.sin[..n],
        &f.intensity[..n],
        &f.object[..n],
        &f.keep[..n],
    );
    let mut k = 0;
    for i in 0..n {
        let r = range[i];
        let c = cos[i];
        dst[k.min(n - 1)].write(Point {
            xyz: [(r * (c * ca)) as f32, (r * (c * sa)) as f32, (r * sin[i]) as f32],
            intensity: inten[i],
            t,
            ring: i as u16,
            object: object[i],
        });
        k += keep[i] as usize;
    }
    *len += k;
}

/// The rays' draws of column `j` into `f.bits` and `f.z` (dropout in the low half, noise in the
/// high), each pass one loop over the `n` beams; all 1s and no noise where the model takes no
/// draw (never dropped, no noise). Inlined, so each build vectorises it for its own CPU.
#[inline(always)]
fn ray_draws(rev: &Revolution, j: u32, f: &mut Finish, n: usize) {
    let m = &rev.measurement;
    let (bits, z) = (&mut f.bits[..n], &mut f.z[..n]);
    if m.draws() {
        rev.draws.fill(j, bits);
    } else {
        bits.fill(u64::MAX);
    }
    if m.has_noise() {
        m.normal().draw_high(bits, z);
    } else {
        z.fill(0.0);
    }
}

/// The point layout the vector passes write whole (`finish_avx2`, `finish_avx512`): x, y, z and
/// intensity in the first 16 bytes, then t, then ring (u16, a padding u16) and a 32-bit object.
#[cfg(target_arch = "x86_64")]
const _: () = assert!(
    std::mem::size_of::<Point>() == 32
        && std::mem::offset_of!(Point, t) == 16
        && std::mem::offset_of!(Point, ring) == 24
        && std::mem::offset_of!(Point, object) == 28
        && std::mem::size_of::<ObjectId>() == 4
);

/// `finish`, four beams at a time with AVX2, after `ray_draws` (the compiler's vectorised loop:
/// a hand-written AVX2 hash and table look-up measured slower on Zen 3): the same operations on
/// the same values, so the same points bit for bit (tested:
/// `every_instruction_set_variant_casts_the_same_bits`). Each group's points are
/// assembled in registers and written one after the other (a lost beam's slot is overwritten).
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[inline]
#[target_feature(enable = "avx2")]
fn finish_avx2(
    rev: &Revolution,
    j: u32,
    t: f64,
    [ca, sa]: [f64; 2],
    best: &Best,
    f: &mut Finish,
    dst: &mut [MaybeUninit<Point>],
    len: &mut usize,
) {
    use std::arch::x86_64::*;
    let (rings, m, looks) = (rev.rings, &rev.measurement, &rev.looks);
    let n = rings.len();
    let dst = &mut dst[..n];
    let (min_range, max_range, sigma, drop_below) = m.limits();
    ray_draws(rev, j, f, n);
    let last = (looks.reflectivity.len().min(looks.object.len()) - 1) as i32;
    let pd = _mm256_set1_pd;
    let (zero, one) = (_mm256_setzero_pd(), pd(1.0));
    let (ca4, sa4, t_bits) = (pd(ca), pd(sa), _mm256_set1_epi64x(t.to_bits() as i64));
    let (drop4, low32) = (_mm256_set1_epi64x(drop_below as i64), _mm256_set1_epi64x(0xFFFF_FFFF));
    let mut k = 0usize;
    let mut i0 = 0;
    while i0 < n {
        let count = (n - i0).min(4);
        let lanes = (1u32 << count) - 1;
        let c = count as i32;
        let m64 = _mm256_cmpgt_epi64(_mm256_set1_epi64x(c as i64), _mm256_setr_epi64x(0, 1, 2, 3));
        let m32 = _mm_cmpgt_epi32(_mm_set1_epi32(c), _mm_setr_epi32(0, 1, 2, 3));
        // SAFETY: the masks keep every read inside the beams' slices, which hold n.
        let ld = |v: &[f64]| unsafe { _mm256_maskload_pd(v.as_ptr().add(i0), m64) };
        let (range, cos, rcos, rsin, z) =
            (ld(&best.range), ld(&best.cos), ld(&rings.cos), ld(&rings.sin), ld(&f.z));
        // SAFETY: as above.
        let (target, bits) = unsafe {
            (
                _mm_maskload_epi32(best.target.as_ptr().add(i0) as *const i32, m32),
                _mm256_maskload_epi64(f.bits.as_ptr().add(i0) as *const i64, m64),
            )
        };
        // What was hit, as `finish` clamps it into the tables.
        let hit = _mm_min_epu32(_mm_add_epi32(target, _mm_set1_epi32(2)), _mm_set1_epi32(last));
        let missed = _mm_cmpeq_epi32(target, _mm_set1_epi32(super::column::NO_HIT as i32));
        // The low 32 bits of a draw against the threshold (both below 2^32 + 1: signed is exact).
        let dropped = _mm256_cmpgt_epi64(drop4, _mm256_and_si256(bits, low32));
        let keep = lanes
            & !(_mm_movemask_ps(_mm_castsi128_ps(missed)) as u32)
            & _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(range, pd(min_range))) as u32
            & _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(range, pd(max_range))) as u32
            & !(_mm256_movemask_pd(_mm256_castsi256_pd(dropped)) as u32);
        let noise_m = if sigma > 0.0 { _mm256_mul_pd(pd(sigma), z) } else { zero };
        let noisy = _mm256_max_pd(_mm256_add_pd(range, noise_m), zero);
        // Table lookups one by one (gathers are slower on some AVX2 CPUs).
        let mut h = [0u32; 4];
        // SAFETY: h holds four u32.
        unsafe { _mm_storeu_si128(h.as_mut_ptr() as *mut __m128i, hit) };
        // Every hit index is at most `last`, inside both tables.
        let (rf, ob) = (&looks.reflectivity, &looks.object);
        let refl = _mm256_setr_pd(
            rf[h[0] as usize],
            rf[h[1] as usize],
            rf[h[2] as usize],
            rf[h[3] as usize],
        );
        let object = _mm_setr_epi32(
            ob[h[0] as usize] as i32,
            ob[h[1] as usize] as i32,
            ob[h[2] as usize] as i32,
            ob[h[3] as usize] as i32,
        );
        // cos.clamp(0, 1): below 0 -> 0, then above 1 -> 1 (keeps -0 as clamp does).
        let cl = _mm256_blendv_pd(cos, zero, _mm256_cmp_pd::<_CMP_LT_OQ>(cos, zero));
        let cl = _mm256_blendv_pd(cl, one, _mm256_cmp_pd::<_CMP_GT_OQ>(cl, one));
        let dif = _mm256_cvtpd_ps(_mm256_mul_pd(refl, cl));
        let r32 = _mm256_zextps128_ps256(_mm256_cvtpd_ps(range));
        let inten = _mm_mul_ps(
            dif,
            _mm256_castps256_ps128(super::measure::exp_neg_avx2(_mm256_mul_ps(
                _mm256_xor_ps(r32, _mm256_set1_ps(-0.0)),
                _mm256_set1_ps(super::measure::INTENSITY_FALLOFF),
            ))),
        );
        let x = _mm256_cvtpd_ps(_mm256_mul_pd(noisy, _mm256_mul_pd(rcos, ca4)));
        let y = _mm256_cvtpd_ps(_mm256_mul_pd(noisy, _mm256_mul_pd(rcos, sa4)));
        let zc = _mm256_cvtpd_ps(_mm256_mul_pd(noisy, rsin));
        // First halves (x, y, z, intensity) of points 0..4, a 4 x 4 transpose.
        let (xy_lo, xy_hi) = (_mm_unpacklo_ps(x, y), _mm_unpackhi_ps(x, y));
        let (zi_lo, zi_hi) = (_mm_unpacklo_ps(zc, inten), _mm_unpackhi_ps(zc, inten));
        let heads: [__m128; 4] = [
            _mm_movelh_ps(xy_lo, zi_lo),
            _mm_movehl_ps(zi_lo, xy_lo),
            _mm_movelh_ps(xy_hi, zi_hi),
            _mm_movehl_ps(zi_hi, xy_hi),
        ];
        // Second halves: t, then ring (u16, the padding zero) and object.
        let ring = _mm256_add_epi64(_mm256_set1_epi64x(i0 as i64), _mm256_setr_epi64x(0, 1, 2, 3));
        let tail = _mm256_or_si256(ring, _mm256_slli_epi64::<32>(_mm256_cvtepu32_epi64(object)));
        let (even, odd) =
            (_mm256_unpacklo_epi64(t_bits, tail), _mm256_unpackhi_epi64(t_bits, tail));
        let tails: [__m128i; 4] = [
            _mm256_castsi256_si128(even),
            _mm256_castsi256_si128(odd),
            _mm256_extracti128_si256::<1>(even),
            _mm256_extracti128_si256::<1>(odd),
        ];
        for l in 0..count {
            // SAFETY: k <= i0 + l < n = dst.len(): the slot is in the slice.
            unsafe {
                let at = dst.as_mut_ptr().add(k) as *mut u8;
                _mm_storeu_ps(at as *mut f32, heads[l]);
                _mm_storeu_si128(at.add(16) as *mut __m128i, tails[l]);
            }
            k += ((keep >> l) & 1) as usize;
        }
        i0 += 4;
    }
    *len += k;
}

/// `finish`, eight beams at a time in one pass: the same operations on the same values, so
/// the same points bit for bit (tested: `every_instruction_set_variant_casts_the_same_bits`).
/// Each group's points are assembled in registers and written one after the other (a lost
/// beam's slot is overwritten).
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[inline]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw,avx2")]
fn finish_avx512(
    rev: &Revolution,
    j: u32,
    t: f64,
    [ca, sa]: [f64; 2],
    best: &Best,
    f: &mut Finish,
    dst: &mut [MaybeUninit<Point>],
    len: &mut usize,
) {
    use std::arch::x86_64::*;
    let (rings, m, looks) = (rev.rings, &rev.measurement, &rev.looks);
    let n = rings.len();
    let (min_range, max_range, sigma, drop_below) = m.limits();
    let (draws, noise) = (m.draws(), m.has_noise());
    let last = (looks.reflectivity.len().min(looks.object.len()) - 1) as u32;
    let pd = _mm512_set1_pd;
    let (zero, one) = (_mm512_setzero_pd(), pd(1.0));
    let (ca8, sa8, t_bits) = (pd(ca), pd(sa), _mm512_set1_epi64(t.to_bits() as i64));
    // The draws first, in a pass of their own: its groups are independent, so the hashes'
    // products and the table gathers of several groups are in flight at once.
    let groups = n.div_ceil(8);
    if draws {
        for g in 0..groups {
            let bits = rev.draws.bits_avx512(j, 8 * g);
            // SAFETY: the scratch slices hold 8 * groups lanes (`Finish::new`).
            unsafe {
                _mm512_storeu_si512(f.bits.as_mut_ptr().add(8 * g) as *mut _, bits);
                _mm512_storeu_pd(
                    f.z.as_mut_ptr().add(8 * g),
                    if noise { m.normal().draw_high_avx512(bits) } else { zero },
                );
            }
        }
    }
    let mut k = 0usize;
    let mut i0 = 0;
    while i0 < n {
        let lanes: __mmask8 = ((1u32 << (n - i0).min(8)) - 1) as u8;
        let ld = |v: &[f64]| {
            // SAFETY: the mask keeps every read inside the beams' slices, which hold n.
            unsafe { _mm512_maskz_loadu_pd(lanes, v.as_ptr().add(i0)) }
        };
        let (range, cos, rcos, rsin) =
            (ld(&best.range), ld(&best.cos), ld(&rings.cos), ld(&rings.sin));
        // SAFETY: as above.
        let target =
            unsafe { _mm256_maskz_loadu_epi32(lanes, best.target.as_ptr().add(i0) as *const i32) };
        let (bits, z) = if draws {
            // SAFETY: as the loads above (the scratch slices hold whole groups).
            unsafe {
                (
                    _mm512_loadu_si512(f.bits.as_ptr().add(i0) as *const _),
                    _mm512_loadu_pd(f.z.as_ptr().add(i0)),
                )
            }
        } else {
            (_mm512_set1_epi64(-1), zero)
        };
        // What was hit, as `finish` clamps it into the tables.
        let hit = _mm256_min_epu32(
            _mm256_add_epi32(target, _mm256_set1_epi32(2)),
            _mm256_set1_epi32(last as i32),
        );
        let keep = lanes
            & !_mm256_cmpeq_epu32_mask(target, _mm256_set1_epi32(super::column::NO_HIT as i32))
            & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(range, pd(min_range))
            & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(range, pd(max_range))
            & _mm512_cmpge_epu64_mask(
                _mm512_and_si512(bits, _mm512_set1_epi64(0xFFFF_FFFF)),
                _mm512_set1_epi64(drop_below as i64),
            );
        let noise_m = if sigma > 0.0 { _mm512_mul_pd(pd(sigma), z) } else { zero };
        let noisy = _mm512_max_pd(_mm512_add_pd(range, noise_m), zero);
        // SAFETY: every hit index is at most `last`, inside both tables.
        let (refl, object) = unsafe {
            (
                _mm512_i32gather_pd::<8>(hit, looks.reflectivity.as_ptr()),
                _mm256_i32gather_epi32::<4>(looks.object.as_ptr() as *const i32, hit),
            )
        };
        // cos.clamp(0, 1): below 0 -> 0, then above 1 -> 1 (keeps -0 as clamp does).
        let cl = _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_LT_OQ>(cos, zero), cos, zero);
        let cl = _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(cl, one), cl, one);
        let dif = _mm512_cvtpd_ps(_mm512_mul_pd(refl, cl));
        let r32 = _mm512_cvtpd_ps(range);
        let inten = _mm256_mul_ps(
            dif,
            super::measure::exp_neg_avx2(_mm256_mul_ps(
                _mm256_xor_ps(r32, _mm256_set1_ps(-0.0)),
                _mm256_set1_ps(super::measure::INTENSITY_FALLOFF),
            )),
        );
        let x = _mm512_cvtpd_ps(_mm512_mul_pd(noisy, _mm512_mul_pd(rcos, ca8)));
        let y = _mm512_cvtpd_ps(_mm512_mul_pd(noisy, _mm512_mul_pd(rcos, sa8)));
        let zc = _mm512_cvtpd_ps(_mm512_mul_pd(noisy, rsin));
        // First halves (x, y, z, intensity) of points 0..8: p0 = [0 | 4], p1 = [1 | 5], ...
        let (xy_lo, xy_hi) = (_mm256_unpacklo_ps(x, y), _mm256_unpackhi_ps(x, y));
        let (zi_lo, zi_hi) = (_mm256_unpacklo_ps(zc, inten), _mm256_unpackhi_ps(zc, inten));
        let cast = |a: __m256, b: __m256, hi: bool| {
            let (a, b) = (_mm256_castps_pd(a), _mm256_castps_pd(b));
            _mm256_castpd_ps(if hi { _mm256_unpackhi_pd(a, b) } else { _mm256_unpacklo_pd(a, b) })
        };
        let p = [
            cast(xy_lo, zi_lo, false),
            cast(xy_lo, zi_lo, true),
            cast(xy_hi, zi_hi, false),
            cast(xy_hi, zi_hi, true),
        ];
        let heads: [__m128; 8] = [
            _mm256_castps256_ps128(p[0]),
            _mm256_castps256_ps128(p[1]),
            _mm256_castps256_ps128(p[2]),
            _mm256_castps256_ps128(p[3]),
            _mm256_extractf128_ps::<1>(p[0]),
            _mm256_extractf128_ps::<1>(p[1]),
            _mm256_extractf128_ps::<1>(p[2]),
            _mm256_extractf128_ps::<1>(p[3]),
        ];
        // Second halves: t, then ring (u16, the padding zero) and object.
        let ring = _mm512_add_epi64(
            _mm512_set1_epi64(i0 as i64),
            _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7),
        );
        let tail = _mm512_or_si512(ring, _mm512_slli_epi64::<32>(_mm512_cvtepu32_epi64(object)));
        let (even, odd) =
            (_mm512_unpacklo_epi64(t_bits, tail), _mm512_unpackhi_epi64(t_bits, tail));
        let tails: [__m128i; 8] = [
            _mm512_extracti32x4_epi32::<0>(even),
            _mm512_extracti32x4_epi32::<0>(odd),
            _mm512_extracti32x4_epi32::<1>(even),
            _mm512_extracti32x4_epi32::<1>(odd),
            _mm512_extracti32x4_epi32::<2>(even),
            _mm512_extracti32x4_epi32::<2>(odd),
            _mm512_extracti32x4_epi32::<3>(even),
            _mm512_extracti32x4_epi32::<3>(odd),
        ];
        let count = (n - i0).min(8);
        for l in 0..count {
            // SAFETY: k <= i0 + l < n = dst.len(): the slot is in the slice.
            unsafe {
                let at = dst.as_mut_ptr().add(k) as *mut u8;
                _mm_storeu_ps(at as *mut f32, heads[l]);
                _mm_storeu_si128(at.add(16) as *mut __m128i, tails[l]);
            }
            k += ((keep >> l) & 1) as usize;
        }
        i0 += 8;
    }
    *len += k;
}

#[cfg(test)]
mod tests {
    use crate::geometry::{Box3, Pose};
    use crate::lidar::preset::SensorSpec;
    use crate::lidar::rig::{Mounting, SensorRig};
    use crate::scenario::{AgentKind, SensorPreset, Timing};
    use crate::trajectory::TrajectoryStore;
    use crate::world::{StaticBlock, Surface, World};

    /// Tasks finish in whatever order the threads take them, and the point buffer is reused
    /// with stale contents: the scan is the same point for point (each task's points go
    /// straight to their place, or to the task's own slots and are moved later).
    #[test]
    fn scan_does_not_depend_on_threads_or_a_reused_buffer() {
        let mut world = World::flat(0.0);
        for (x, y, h) in [(-12.0, 8.0, 6.0), (15.0, 3.0, 10.0), (2.0, -14.0, 4.0), (3.0, 4.0, 1.5)]
        {
            world.statics.push(StaticBlock::solid(
                Box3 { x, y, z: h / 2.0, l: 4.0, w: 3.0, h, yaw: 0.2 },
                Surface::Building,
            ));
        }
        let store = TrajectoryStore::new(0.05);
        let spec = SensorSpec::preset(SensorPreset::Hdl64e);
        let rig = SensorRig {
            agent: "rsu".into(),
            kind: AgentKind::Rsu,
            index: 0,
            spec,
            mount: Pose::default(),
            mounting: Mounting::Fixed(Pose { z: 2.5, ..Default::default() }),
            phase: 0.0,
        };
        let cast = |threads: usize, buffer: Vec<crate::lidar::scan::Point>| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                crate::lidar::cast_into(&world, &store, &rig, 3, Timing::Exact, 11, buffer).unwrap()
            })
        };
        let one = cast(1, Vec::new());
        assert!(
            one.points.len() > 50_000 && one.points.len() < 64 * rig.spec.azimuth_steps as usize
        );
        for threads in [2, 3, 7] {
            assert_eq!(cast(threads, Vec::new()), one, "{threads} threads");
            // A buffer full of stale points (this scan's, reversed).
            let stale = cast(threads, Vec::new()).points.into_iter().rev().collect();
            assert_eq!(cast(threads, stale), one, "{threads} threads, reused buffer");
        }
    }
}
