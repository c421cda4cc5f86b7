//! Fixed (parameter-free) sinusoidal encodings of TempFusion's inputs, computed from data:
//! the NeRF-style encoding of the motion vector `[vx, vy, age, E(3x4)]`, and the DETR-style
//! sine embeddings of BEV positions and of ages.

use candle_core::{Device, Result, Tensor};

/// Length of the motion vector: velocity (2), age (1), relative pose (12).
pub const MOTION_LEN: usize = 15;

/// Units that bring each motion component near [-1, 1]: velocities per 10 m/s, ages per
/// 0.1 s (one revolution), pose translations per 10 m.
const VELOCITY_UNIT: f64 = 10.0;
const AGE_UNIT: f64 = 0.1;
const TRANSLATION_UNIT: f64 = 10.0;

/// `[vx, vy, age, E]` of one query in the units above.
pub fn motion_vector(velocity: [f64; 2], age: f64, pose: &[f64; 12]) -> [f64; MOTION_LEN] {
    let mut m = [0.0; MOTION_LEN];
    m[0] = velocity[0] / VELOCITY_UNIT;
    m[1] = velocity[1] / VELOCITY_UNIT;
    m[2] = age / AGE_UNIT;
    for (i, v) in pose.iter().enumerate() {
        // Columns 3, 7, 11 of the row-major 3x4 are the translation.
        m[3 + i] = if i % 4 == 3 { v / TRANSLATION_UNIT } else { *v };
    }
    m
}

/// Width of `nerf` for `n` inputs and `freqs` frequencies.
pub fn nerf_width(n: usize, freqs: usize) -> usize {
    n * (1 + 2 * freqs)
}

/// Rows of `[x, sin(2^k x), cos(2^k x) for k < freqs]` per input value, as `[rows, width]`.
pub fn nerf(rows: &[[f64; MOTION_LEN]], freqs: usize, device: &Device) -> Result<Tensor> {
    let w = nerf_width(MOTION_LEN, freqs);
    let mut out = Vec::with_capacity(rows.len() * w);
    for r in rows {
        out.extend(r.iter().map(|&x| x as f32));
        for k in 0..freqs {
            let f = (1u64 << k) as f64;
            out.extend(r.iter().map(|&x| (f * x).sin() as f32));
            out.extend(r.iter().map(|&x| (f * x).cos() as f32));
        }
    }
    Tensor::from_vec(out, (rows.len(), w), device)
}

/// `[sin, cos]` pairs of `x / 10000^(2i/dim)` for `i < dim/2` (DETR).
fn sine(x: f64, dim: usize, out: &mut Vec<f32>) {
    for i in 0..dim / 2 {
        let a = x / 10000f64.powf(2.0 * i as f64 / dim as f64);
        out.push(a.sin() as f32);
        out.push(a.cos() as f32);
    }
}

/// Width of `sine_position` for `per_axis` sine channels per axis.
pub fn position_width(per_axis: usize) -> usize {
    2 * (per_axis / 2) * 2 + 2
}

/// Embedding of BEV positions in metres: per axis the DETR sine ladder from a shortest period
/// of `period` metres up (10000 times longer), so that objects a metre apart differ clearly and
/// the whole range stays unambiguous; then x and y themselves (per 10 m), so that the
/// displacement between two embedded positions is linear in them (the sines alone would need a
/// product to turn a difference into metres).
pub fn sine_position(
    xy: &[[f64; 2]],
    period: f64,
    per_axis: usize,
    device: &Device,
) -> Result<Tensor> {
    let w = position_width(per_axis);
    let mut out = Vec::with_capacity(xy.len() * w);
    let k = std::f64::consts::TAU / period;
    for p in xy {
        sine(k * p[0], per_axis, &mut out);
        sine(k * p[1], per_axis, &mut out);
        out.push((p[0] / 10.0) as f32);
        out.push((p[1] / 10.0) as f32);
    }
    Tensor::from_vec(out, (xy.len(), w), device)
}

/// Sine embedding `[n, dim]` of ages in revolutions (0.1 s), scaled so that 1 ms apart stays
/// distinguishable at the highest frequency.
pub fn sine_time(ages: &[f64], dim: usize, device: &Device) -> Result<Tensor> {
    let mut out = Vec::with_capacity(ages.len() * dim);
    for a in ages {
        sine(100.0 * a / AGE_UNIT, dim, &mut out);
    }
    Tensor::from_vec(out, (ages.len(), (dim / 2) * 2), device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings_have_their_widths_and_separate_nearby_inputs() {
        let dev = Device::Cpu;
        let pose = [1.0, 0.0, 0.0, 5.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let a = motion_vector([10.0, -5.0], 0.05, &pose);
        assert_eq!((a[0], a[1], a[2], a[6]), (1.0, -0.5, 0.5, 0.5));
        let b = motion_vector([10.0, -5.0], 0.06, &pose);
        let e = nerf(&[a, b], 4, &dev).unwrap();
        assert_eq!(e.dims(), &[2, nerf_width(MOTION_LEN, 4)]);
        let d: f32 = (e.get(0).unwrap() - e.get(1).unwrap())
            .unwrap()
            .abs()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert!(d > 0.1, "10 ms apart, the encodings differ by {d}");
        let p = sine_position(&[[0.0, 0.0], [0.8, 0.0]], 4.0, 32, &dev).unwrap();
        assert_eq!(p.dims(), &[2, position_width(32)]);
        let t = sine_time(&[0.1, 0.101], 32, &dev).unwrap();
        let d: f32 = (t.get(0).unwrap() - t.get(1).unwrap())
            .unwrap()
            .abs()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert!(t.dims() == [2, 32] && d > 0.1, "1 ms apart: {d}");
    }
}
