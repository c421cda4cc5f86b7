//! Rays against a vehicle mesh: a shared unit-box model scaled to the object's box. Any ray
//! goes through parry's mesh search (`mesh_hit`: the reference, and tilted columns); the beams
//! of one vertical column that enter one box share one pass over the triangles the column
//! plane can cut (the index's list for the plane's trace, `column_mesh`), each cut solved in
//! the plane in closed form.

use crate::geometry::Box3;
use crate::world::mesh_index::{Listing, MeshIndex, Trace};
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};

/// A beam of a vertical column that enters a meshed box: its ring's constants, the range to
/// beat, and the triangle that beats it (`NO_TRIANGLE` while none).
#[derive(Debug, Clone, Copy)]
pub struct Beam {
    pub ring: usize,
    pub tan: f64,
    pub cos: f64,
    pub sin: f64,
    pub best: f64,
    pub triangle: u32,
}

pub const NO_TRIANGLE: u32 = u32::MAX;

/// Per-query buffers: the beams' tans, contiguous (for the branch-free counts in
/// `cut_triangle`).
#[derive(Default)]
pub struct Scratch {
    tans: Vec<f64>,
    /// Test the listings eight at a time (AVX-512).
    wide: bool,
}

impl Scratch {
    /// The listings tested eight at a time where `wide` and the CPU has AVX-512F.
    pub fn new(wide: bool) -> Scratch {
        #[cfg(target_arch = "x86_64")]
        let wide = wide && std::arch::is_x86_feature_detected!("avx512f");
        #[cfg(not(target_arch = "x86_64"))]
        let wide = false;
        Scratch { tans: Vec::new(), wide }
    }
}

/// Slack on a segment's parameter: a beam through the point two triangles share hits both.
const SEGMENT_SLACK: f64 = 1e-9;
/// Listings tested between two updates of how far the beams can still reach.
const CHUNK: usize = 16;

/// The beams (ascending tan) of one vertical column against a unit-box mesh scaled to `b`, in
/// the column plane: `ol` is the optical centre and `hl` the column's (unit, horizontal)
/// direction in the box frame, `[s0, s1]` the trace's horizontal span over the footprint.
/// The index lists the triangles the plane can cut, in the order they begin along the trace;
/// each listing that straddles the plane and spans the heights the beams still reach gives a
/// segment in the plane (horizontal distance, height), and each beam, a ray in the plane,
/// takes its nearest crossing (on an exact tie, the lower triangle index). Stops once the
/// listings begin beyond where any beam can still find a nearer one.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn column_mesh(index: &MeshIndex, b: &Box3, ol: [f64; 3], hl: [f64; 3], s0: f64, s1: f64, beams: &mut [Beam], scratch: &mut Scratch) {
    if beams.is_empty() {
        return;
    }
    let s = [b.l, b.w, b.h];
    // The trace in unit space: q + t e, t = horizontal distance.
    let q = [ol[0] / s[0], ol[1] / s[1]];
    let e = [hl[0] / s[0], hl[1] / s[1]];
    let Some(trace) = Trace::new(q, e) else { return };
    let list = index.along(&trace);
    if list.is_empty() {
        return;
    }
    scratch.tans.clear();
    scratch.tans.extend(beams.iter().map(|b| b.tan));
    let ta = s0.max(0.0);
    // Along the trace (unit space): the point at horizontal distance t lies at q_along + t e_len.
    let (q_along, e_len) = (trace.dir[0] * q[0] + trace.dir[1] * q[1], e[0].hypot(e[1]));
    let tris = &index.tris;
    let mut pass = [Cut::default(); CHUNK];
    let inv_len = 1.0 / e_len;
    for chunk in list.chunks(CHUNK) {
        // The chunk's triangles begin no nearer than `start` along the trace.
        let start = hi(ta, (chunk[0].key as f64 - index.turn - q_along) * inv_len - 1e-9);
        // How far (horizontally) the beams still in play can find a nearer surface, and the
        // least and greatest tan among them: a beam whose best hit is nearer is done.
        let (mut reach, mut tan_lo, mut tan_hi) = (f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for b in beams.iter() {
            let r = lo(b.best * b.cos, s1);
            if r >= start {
                reach = hi(reach, r);
                tan_lo = lo(tan_lo, b.tan);
                tan_hi = hi(tan_hi, b.tan);
            }
        }
        if !(reach >= start) {
            return;
        }
        let test = PlaneTest { normal: trace.normal, offset: trace.offset, dir: trace.dir, q_along, inv_len, height: s[2], centre_z: ol[2], start, reach, tan_lo, tan_hi };
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `wide` is only set where the CPU has AVX-512F (`Scratch::for_isa`).
        let k = if scratch.wide { unsafe { test.pass_avx512(chunk, tris, &mut pass) } } else { test.pass(chunk, tris, &mut pass) };
        #[cfg(not(target_arch = "x86_64"))]
        let k = test.pass(chunk, tris, &mut pass);
        for c in &pass[..k] {
            cut_triangle(c, &scratch.tans, beams);
        }
    }
}

/// What one chunk's listings are tested against: the column plane's trace (unit space), the
/// scaling back to horizontal distance and height, and the stretch and fan of beams in play.
struct PlaneTest {
    normal: [f64; 2],
    offset: f64,
    dir: [f64; 2],
    q_along: f64,
    inv_len: f64,
    height: f64,
    centre_z: f64,
    start: f64,
    reach: f64,
    tan_lo: f64,
    tan_hi: f64,
}

impl PlaneTest {
    /// Branch-free: each vertex's signed distance to the plane (unit space: the plane's
    /// metric distance times a positive constant), horizontal distance along it (exact for
    /// the points of the plane, so it interpolates along an edge to the cut) and height above
    /// the optical centre; kept (into `pass`, in order; their number returned) are the
    /// triangles that straddle the plane and, over the stretch of the trace they cover, span
    /// heights the fan of beams in play reaches.
    #[inline(always)]
    fn pass(&self, chunk: &[Listing], tris: &[[[f64; 3]; 3]], pass: &mut [Cut; CHUNK]) -> usize {
        let mut k = 0;
        for l in chunk {
            let v = &tris[l.tri as usize];
            let d = v.map(|v| self.normal[0] * v[0] + self.normal[1] * v[1] - self.offset);
            let t = v.map(|v| (self.dir[0] * v[0] + self.dir[1] * v[1] - self.q_along) * self.inv_len);
            let z = v.map(|v| v[2] * self.height - self.centre_z);
            let straddles = (lo(lo(d[0], d[1]), d[2]) <= 0.0) & (hi(hi(d[0], d[1]), d[2]) >= 0.0);
            let (t0, t1) = (hi(lo(lo(t[0], t[1]), t[2]), self.start) - 1e-9, lo(hi(hi(t[0], t[1]), t[2]), self.reach) + 1e-9);
            let (z0, z1) = (lo(lo(z[0], z[1]), z[2]), hi(hi(z[0], z[1]), z[2]));
            let (fan_lo, fan_hi) = (lo(t0 * self.tan_lo, t1 * self.tan_lo), hi(t0 * self.tan_hi, t1 * self.tan_hi));
            let slack = 1e-9 * (1.0 + hi(z0.abs(), z1.abs()));
            pass[k] = Cut { tri: l.tri, d, t, z };
            k += (straddles & (t0 <= t1) & (z1 >= fan_lo - slack) & (z0 <= fan_hi + slack)) as usize;
        }
        k
    }

    /// `pass`, eight listings at a time (the same operations in the same order: the same
    /// bits, tested).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2")]
    unsafe fn pass_avx512(&self, chunk: &[Listing], tris: &[[[f64; 3]; 3]], pass: &mut [Cut; CHUNK]) -> usize {
        use std::arch::x86_64::*;
        const _: () = assert!(std::mem::size_of::<Listing>() == 8 && std::mem::size_of::<[[f64; 3]; 3]>() == 72);
        let set = _mm512_set1_pd;
        let (n0, n1, off) = (set(self.normal[0]), set(self.normal[1]), set(self.offset));
        let (d0, d1, qa, inv) = (set(self.dir[0]), set(self.dir[1]), set(self.q_along), set(self.inv_len));
        let (hz, cz) = (set(self.height), set(self.centre_z));
        let (start, reach, tlo, thi) = (set(self.start), set(self.reach), set(self.tan_lo), set(self.tan_hi));
        let (eps, one, zero) = (set(1e-9), set(1.0), _mm512_setzero_pd());
        let base = tris.as_ptr() as *const f64;
        let mut k = 0;
        for group in chunk.chunks(8) {
            let lanes: __mmask8 = ((1u32 << group.len()) - 1) as u8;
            // The listings' triangle indices (low halves of 8-byte listings), times 9 doubles.
            // SAFETY: `lanes` masks the load to the group's listings.
            let raw = unsafe { _mm512_maskz_loadu_epi64(lanes, group.as_ptr() as *const i64) };
            let idx = _mm256_mullo_epi32(_mm512_cvtepi64_epi32(raw), _mm256_set1_epi32(9));
            // SAFETY: every unmasked index is a triangle of `tris` (listings index the mesh).
            let at = |c: i32| unsafe { _mm512_mask_i32gather_pd::<8>(zero, lanes, _mm256_add_epi32(idx, _mm256_set1_epi32(c)), base) };
            let (x, y, zv) = ([at(0), at(3), at(6)], [at(1), at(4), at(7)], [at(2), at(5), at(8)]);
            let d: [__m512d; 3] = std::array::from_fn(|i| _mm512_sub_pd(_mm512_add_pd(_mm512_mul_pd(n0, x[i]), _mm512_mul_pd(n1, y[i])), off));
            let t: [__m512d; 3] = std::array::from_fn(|i| _mm512_mul_pd(_mm512_sub_pd(_mm512_add_pd(_mm512_mul_pd(d0, x[i]), _mm512_mul_pd(d1, y[i])), qa), inv));
            let z: [__m512d; 3] = std::array::from_fn(|i| _mm512_sub_pd(_mm512_mul_pd(zv[i], hz), cz));
            let (mn, mx) = (|a: &[__m512d; 3]| _mm512_min_pd(_mm512_min_pd(a[0], a[1]), a[2]), |a: &[__m512d; 3]| _mm512_max_pd(_mm512_max_pd(a[0], a[1]), a[2]));
            let straddles = _mm512_cmp_pd_mask::<_CMP_LE_OQ>(mn(&d), zero) & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(mx(&d), zero);
            let t0 = _mm512_sub_pd(_mm512_max_pd(mn(&t), start), eps);
            let t1 = _mm512_add_pd(_mm512_min_pd(mx(&t), reach), eps);
            let (z0, z1) = (mn(&z), mx(&z));
            let fan_lo = _mm512_min_pd(_mm512_mul_pd(t0, tlo), _mm512_mul_pd(t1, tlo));
            let fan_hi = _mm512_max_pd(_mm512_mul_pd(t0, thi), _mm512_mul_pd(t1, thi));
            let slack = _mm512_mul_pd(eps, _mm512_add_pd(one, _mm512_max_pd(_mm512_abs_pd(z0), _mm512_abs_pd(z1))));
            let keep = lanes
                & straddles
                & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(t0, t1)
                & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(z1, _mm512_sub_pd(fan_lo, slack))
                & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(z0, _mm512_add_pd(fan_hi, slack));
            if keep == 0 {
                continue;
            }
            let lane = |v: __m512d| {
                let mut a = [0.0f64; 8];
                // SAFETY: a holds 8 doubles.
                unsafe { _mm512_storeu_pd(a.as_mut_ptr(), v) };
                a
            };
            let (dl, tl, zl) = (d.map(lane), t.map(lane), z.map(lane));
            let mut bits = keep;
            while bits != 0 {
                let i = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                pass[k] = Cut { tri: group[i].tri, d: [dl[0][i], dl[1][i], dl[2][i]], t: [tl[0][i], tl[1][i], tl[2][i]], z: [zl[0][i], zl[1][i], zl[2][i]] };
                k += 1;
            }
        }
        k
    }
}

/// A triangle the plane cuts: its vertices' signed distances to the plane, horizontal
/// distances along it and heights.
#[derive(Clone, Copy, Default)]
struct Cut {
    tri: u32,
    d: [f64; 3],
    t: [f64; 3],
    z: [f64; 3],
}

/// A cut triangle against the beams: its segment in the plane, and each beam whose elevation
/// lies between the segment's ends crossing it. The ends are kept homogeneous (each scaled by
/// its positive interpolation denominator), so the per-beam tests take no division: a beam's
/// range is divided out only where it passes them.
#[inline(always)]
fn cut_triangle(c: &Cut, tans: &[f64], beams: &mut [Beam]) {
    let side = c.d.map(|d| d >= 0.0);
    if side[0] == side[1] && side[1] == side[2] {
        return;
    }
    // The vertex alone on its side, and the other two: the plane cuts the edges from it.
    let lone = if side[0] == side[1] { 2 } else if side[0] == side[2] { 1 } else { 0 };
    let (p, q) = [(1, 2), (0, 2), (0, 1)][lone];
    let sign = if side[lone] { 1.0 } else { -1.0 };
    // End e = (X, Z) / W with W = |d_lone - d_other| > 0.
    let end = |o: usize| {
        let (dl, dk) = (c.d[lone] * sign, c.d[o] * sign);
        [dl * c.t[o] - dk * c.t[lone], dl * c.z[o] - dk * c.z[lone], dl - dk]
    };
    let (ea, ec) = (end(p), end(q));
    // Scaled by W_a W_c (> 0): A = a W_a W_c, C = c W_a W_c.
    let (a, cc) = ([ea[0] * ec[2], ea[1] * ec[2]], [ec[0] * ea[2], ec[1] * ea[2]]);
    let scale = ea[2] * ec[2];
    let d = [cc[0] - a[0], cc[1] - a[1]];
    // Only the beams whose elevation lies between the segment's ends (seen from the centre).
    let (first, last) = if beams.len() > 4 && ea[0] > 0.0 && ec[0] > 0.0 {
        let (ta, tc) = (ea[1] / ea[0], ec[1] / ec[0]);
        let (l, h) = (lo(ta, tc), hi(ta, tc));
        let slack = 1e-9 * (1.0 + hi(h.abs(), l.abs()));
        below(tans, l - slack, h + slack)
    } else {
        (0, beams.len())
    };
    let t = c.tri;
    // Beam (cos, sin) r meets a + u (c - a) at r = cross(a, d) / den, u = num / den.
    let cross_a = a[0] * d[1] - a[1] * d[0];
    for beam in &mut beams[first..last] {
        let den = beam.cos * d[1] - beam.sin * d[0];
        let num = a[0] * beam.sin - a[1] * beam.cos;
        // With den's sign folded in: u in [-slack, 1 + slack], range in (0, best].
        let (den, num, cross) = if den < 0.0 { (-den, -num, -cross_a) } else { (den, num, cross_a) };
        let inside = (num >= -SEGMENT_SLACK * den) & (num <= (1.0 + SEGMENT_SLACK) * den) & (cross > 0.0);
        if !(inside & (den > 0.0) & (cross <= beam.best * (scale * den) * (1.0 + 1e-12))) {
            continue;
        }
        let range = cross / (scale * den);
        let nearer = (range < beam.best) | ((range == beam.best) & (beam.triangle != NO_TRIANGLE) & (t < beam.triangle));
        if range > 0.0 && nearer {
            beam.best = range;
            beam.triangle = t;
        }
    }
}

/// The lesser and greater of two numbers that are not NaN: one `minsd`/`maxsd` each, where
/// `f64::min`/`max` also order NaN.
#[inline(always)]
fn lo(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

#[inline(always)]
fn hi(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// For ascending `tans` and `lo <= hi`: the number of tans below `lo` and the number at most
/// `hi`, i.e. `partition_point(|t| t < lo)` and `partition_point(|t| t <= hi)`, counted
/// branch-free (a few beams: cheaper than two binary searches' dependent loads).
#[inline(always)]
fn below(tans: &[f64], lo: f64, hi: f64) -> (usize, usize) {
    let (mut a, mut b) = (0usize, 0usize);
    for t in tans {
        a += (*t < lo) as usize;
        b += (*t <= hi) as usize;
    }
    (a, b)
}

/// |cos| of the incidence of a beam (local direction `d`) on triangle `t` of a mesh scaled to `b`.
pub fn triangle_incidence(index: &MeshIndex, t: u32, b: &Box3, d: [f64; 3]) -> f64 {
    let n = index.normals[t as usize];
    // Normals map with the inverse transpose of the scaling.
    let m = [n[0] / b.l, n[1] / b.w, n[2] / b.h];
    let norm = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
    if norm > 0.0 { (m[0] * d[0] + m[1] * d[1] + m[2] * d[2]).abs() / norm } else { 1.0 }
}

/// First hit of a local-frame ray on a unit-box mesh scaled to `b`: range and |cos incidence|.
/// The scaling is linear, so the ray parameter is the same in the unit space.
pub(crate) fn mesh_hit(mesh: &parry3d::shape::TriMesh, b: &Box3, o: [f64; 3], d: [f64; 3], max: f64) -> Option<(f64, f64)> {
    let hit = mesh.cast_local_ray_and_get_normal(&unit_ray(b, o, d), max as f32, false)?;
    Some(scaled_hit(b, d, &hit))
}

/// A local-frame ray in the unit space of a mesh scaled to `b`.
fn unit_ray(b: &Box3, o: [f64; 3], d: [f64; 3]) -> Ray {
    let s = [b.l, b.w, b.h];
    Ray::new(
        Vector::new((o[0] / s[0]) as f32, (o[1] / s[1]) as f32, (o[2] / s[2]) as f32),
        Vector::new((d[0] / s[0]) as f32, (d[1] / s[1]) as f32, (d[2] / s[2]) as f32),
    )
}

/// Range and |cos incidence| of a unit-space hit of the local direction `d`.
fn scaled_hit(b: &Box3, d: [f64; 3], hit: &parry3d::query::RayIntersection) -> (f64, f64) {
    let s = [b.l, b.w, b.h];
    // Normals map with the inverse transpose of the scaling.
    let nl = [hit.normal.x as f64 / s[0], hit.normal.y as f64 / s[1], hit.normal.z as f64 / s[2]];
    let norm = (nl[0] * nl[0] + nl[1] * nl[1] + nl[2] * nl[2]).sqrt();
    let cos = if norm > 0.0 { (nl[0] * d[0] + nl[1] * d[1] + nl[2] * d[2]).abs() / norm } else { 1.0 };
    (hit.time_of_impact as f64, cos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lidar::scene::to_local;

    /// A UV sphere as OBJ text: hundreds of small triangles, like a vehicle model.
    fn sphere_obj(rings: usize, segments: usize) -> String {
        let mut s = String::new();
        for i in 0..=rings {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            for k in 0..segments {
                let ph = 2.0 * std::f64::consts::PI * k as f64 / segments as f64;
                s += &format!("v {} {} {}\n", th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
            }
        }
        for i in 0..rings {
            for k in 0..segments {
                let v = |i: usize, k: usize| i * segments + k % segments + 1;
                s += &format!("f {} {} {} {}\n", v(i, k), v(i, k + 1), v(i + 1, k + 1), v(i + 1, k));
            }
        }
        s
    }

    #[test]
    fn counts_are_the_partition_points() {
        let tans = [-0.4, -0.2, -0.2, -0.1, 0.0, 0.0, 0.05, 0.3];
        for lo in [-1.0, -0.4, -0.3, -0.2, -0.15, 0.0, 0.01, 0.3, 0.5] {
            for hi in [-0.4, -0.2, -0.1, 0.0, 0.04, 0.3, 1.0] {
                if lo <= hi {
                    assert_eq!(below(&tans, lo, hi), (tans.partition_point(|t| *t < lo), tans.partition_point(|t| *t <= hi)), "{lo} {hi}");
                }
            }
        }
        assert_eq!(below(&[], 0.0, 1.0), (0, 0));
    }

    /// The column cut finds, beam for beam, the hit of parry's per-ray mesh search: same
    /// misses, ranges within float rounding of the f32 search, same incidence.
    #[test]
    fn column_cut_matches_per_beam_search() {
        let model = crate::world::mesh::parse_obj(&sphere_obj(16, 24), "sphere.obj").unwrap();
        let b = Box3 { x: 6.0, y: 1.0, z: 0.75, l: 4.5, w: 1.8, h: 1.5, yaw: 0.3 };
        let (mut hits, mut beams_n, mut differ) = (0, 0, 0);
        for o in [[0.0, 0.0, 1.8], [0.0, 0.0, 0.4], [1.0, -0.5, 4.0]] {
            let ol = to_local(&b, o, true);
            for a in 0..400 {
                let az = -0.25 + 0.8 * a as f64 / 399.0;
                let hl = to_local(&b, [az.cos(), az.sin(), 0.0], false);
                let mut beams: Vec<Beam> = (0..64)
                    .map(|i| {
                        let (sin, cos) = (-25.0 + 27.0 * i as f64 / 63.0f64).to_radians().sin_cos();
                        Beam { ring: i, tan: sin / cos, cos, sin, best: 100.0, triangle: NO_TRIANGLE }
                    })
                    .collect();
                // The eight-wide plane test (where the CPU has it) finds the same, bit for bit.
                let mut wide = beams.clone();
                column_mesh(&model.index, &b, ol, hl, f64::NEG_INFINITY, 100.0, &mut beams, &mut Scratch::new(false));
                column_mesh(&model.index, &b, ol, hl, f64::NEG_INFINITY, 100.0, &mut wide, &mut Scratch::new(true));
                assert!(beams.iter().zip(&wide).all(|(a, w)| a.best.to_bits() == w.best.to_bits() && a.triangle == w.triangle), "azimuth {az}");
                for e in &beams {
                    let d = [e.cos * hl[0], e.cos * hl[1], e.sin];
                    let want = mesh_hit(&model.mesh, &b, ol, d, 100.0);
                    let got = (e.triangle != NO_TRIANGLE).then(|| (e.best, triangle_incidence(&model.index, e.triangle, &b, d)));
                    match (got, want) {
                        (Some(g), Some(w)) => {
                            assert!((g.0 - w.0).abs() < 1e-4 && (g.1 - w.1).abs() < 1e-3, "azimuth {az}, ring {}: {g:?} vs {w:?}", e.ring);
                            hits += 1;
                        }
                        (None, None) => {}
                        _ => differ += 1,
                    }
                    beams_n += 1;
                }
            }
        }
        // Rays grazing a shared edge may fall either way in f32.
        assert!(differ * 20_000 <= beams_n, "{differ} of {beams_n} beams differ");
        assert!(hits > beams_n / 12, "{hits} of {beams_n} beams hit");
    }
}
