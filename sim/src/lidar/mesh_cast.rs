//! Rays against a vehicle mesh: a shared unit-box model scaled to the object's box. Any ray
//! goes through parry's mesh search (`mesh_hit`: the reference, and tilted columns); the beams
//! of one vertical column that enter one box share one pass over the triangles the column
//! plane can cut (the index's list for the plane's trace, `column_mesh`), each cut solved in
//! the plane in closed form.

use crate::geometry::Box3;
use crate::isa::Isa;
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

/// Per-query buffers: the beams in play for the chunk at hand.
#[derive(Default)]
pub struct Scratch {
    play: Vec<u32>,
    /// How the listings and their cuts are tested: one, four (AVX2) or eight (AVX-512) at a
    /// time.
    isa: Isa,
}

impl Scratch {
    /// The kernels of `isa` where this process may use them, else the widest it may (every
    /// build up to `Isa::best` is available).
    pub fn new(isa: Isa) -> Scratch {
        Scratch { play: Vec::new(), isa: Isa::best().min(isa) }
    }
}

/// Slack on a segment's parameter: a beam through the point two triangles share hits both.
const SEGMENT_SLACK: f64 = 1e-9;
/// Listings tested between two updates of how far the beams can still reach.
const CHUNK: usize = 32;

/// The beams (ascending tan) of one vertical column against a unit-box mesh scaled to `b`, in
/// the column plane: `ol` is the optical centre and `hl` the column's (unit, horizontal)
/// direction in the box frame, `[s0, s1]` the trace's horizontal span over the footprint.
/// The index lists the triangles the plane can cut, in the order they begin along the trace;
/// each listing that straddles the plane and spans the heights the beams still reach gives a
/// segment in the plane (horizontal distance, height), and each beam in play, a ray in the
/// plane, takes its nearest crossing (on an exact tie, the lower triangle index: the result
/// does not depend on the order the segments are tested in). Stops once the listings begin
/// beyond where any beam can still find a nearer one.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn column_mesh(
    index: &MeshIndex,
    b: &Box3,
    ol: [f64; 3],
    hl: [f64; 3],
    s0: f64,
    s1: f64,
    beams: &mut [Beam],
    scratch: &mut Scratch,
) {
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
    let ta = s0.max(0.0);
    // Along the trace (unit space): the point at horizontal distance t lies at q_along + t e_len.
    let (q_along, e_len) = (trace.dir[0] * q[0] + trace.dir[1] * q[1], e[0].hypot(e[1]));
    let tris = &index.tris;
    let mut segments = Segments::default();
    let inv_len = 1.0 / e_len;
    for chunk in list.chunks(CHUNK) {
        // The chunk's triangles begin no nearer than `start` along the trace.
        let start = hi(ta, (chunk[0].key as f64 - index.turn - q_along) * inv_len - 1e-9);
        // How far (horizontally) the beams still in play can find a nearer surface, and the
        // least and greatest tan among them: a beam whose best hit is nearer is done.
        let (mut reach, mut tan_lo, mut tan_hi) =
            (f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        scratch.play.clear();
        for (i, b) in beams.iter().enumerate() {
            let r = lo(b.best * b.cos, s1);
            if r >= start {
                reach = hi(reach, r);
                tan_lo = lo(tan_lo, b.tan);
                tan_hi = hi(tan_hi, b.tan);
                scratch.play.push(i as u32);
            }
        }
        if !(reach >= start) {
            return;
        }
        let test = PlaneTest {
            normal: trace.normal,
            offset: trace.offset,
            dir: trace.dir,
            q_along,
            inv_len,
            height: s[2],
            centre_z: ol[2],
            start,
            reach,
            tan_lo,
            tan_hi,
        };
        match scratch.isa {
            // SAFETY: `Scratch::new` keeps an instruction set only where this process may use
            // it (the CPU has its features).
            #[cfg(target_arch = "x86_64")]
            Isa::V4 => unsafe {
                test.pass_avx512(chunk, tris, &mut segments);
                segments.cut_avx512(&scratch.play, beams);
            },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Isa::V3 => unsafe {
                test.pass_avx2(chunk, tris, &mut segments);
                segments.cut_avx2(&scratch.play, beams);
            },
            _ => {
                test.pass(chunk, tris, &mut segments);
                segments.cut(&scratch.play, beams);
            }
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

/// The segments one chunk's triangles cut from the column plane, as the beams are tested
/// against them (one array per quantity, so eight at a time load as vectors). Segment
/// `a + u (c - a)` in (horizontal distance, height), both ends scaled by `scale > 0`:
/// `a`, `d = c - a`, `cross = a x d` and the triangle.
#[derive(Default)]
#[repr(C, align(64))]
struct Segments {
    a0: [f64; CHUNK],
    a1: [f64; CHUNK],
    d0: [f64; CHUNK],
    d1: [f64; CHUNK],
    scale: [f64; CHUNK],
    cross: [f64; CHUNK],
    tri: [u32; CHUNK],
    n: usize,
}

impl PlaneTest {
    /// Branch-free: each vertex's signed distance to the plane (unit space: the plane's
    /// metric distance times a positive constant), horizontal distance along it (exact for
    /// the points of the plane, so it interpolates along an edge to the cut) and height above
    /// the optical centre; kept (their segments into `out`, in order) are the triangles that
    /// straddle the plane and, over the stretch of the trace they cover, span heights the fan
    /// of beams in play reaches.
    #[inline(always)]
    fn pass(&self, chunk: &[Listing], tris: &[[[f64; 3]; 3]], out: &mut Segments) {
        out.n = 0;
        for l in chunk {
            let v = &tris[l.tri as usize];
            let d = v.map(|v| self.normal[0] * v[0] + self.normal[1] * v[1] - self.offset);
            let t =
                v.map(|v| (self.dir[0] * v[0] + self.dir[1] * v[1] - self.q_along) * self.inv_len);
            let z = v.map(|v| v[2] * self.height - self.centre_z);
            let straddles = (lo(lo(d[0], d[1]), d[2]) <= 0.0) & (hi(hi(d[0], d[1]), d[2]) >= 0.0);
            let (t0, t1) = (
                hi(lo(lo(t[0], t[1]), t[2]), self.start) - 1e-9,
                lo(hi(hi(t[0], t[1]), t[2]), self.reach) + 1e-9,
            );
            let (z0, z1) = (lo(lo(z[0], z[1]), z[2]), hi(hi(z[0], z[1]), z[2]));
            let (fan_lo, fan_hi) =
                (lo(t0 * self.tan_lo, t1 * self.tan_lo), hi(t0 * self.tan_hi, t1 * self.tan_hi));
            let slack = 1e-9 * (1.0 + hi(z0.abs(), z1.abs()));
            if straddles & (t0 <= t1) & (z1 >= fan_lo - slack) & (z0 <= fan_hi + slack) {
                out.push(l.tri, d, t, z);
            }
        }
    }

    /// `pass`, eight listings at a time (the same operations in the same order: the same
    /// segments, bit for bit, tested).
    ///
    /// # Safety
    /// The CPU must have AVX-512 F, DQ and VL, and AVX2 (`Isa::V4.cpu_has()`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2")]
    unsafe fn pass_avx512(&self, chunk: &[Listing], tris: &[[[f64; 3]; 3]], out: &mut Segments) {
        use std::arch::x86_64::*;
        const _: () = assert!(
            std::mem::size_of::<Listing>() == 8 && std::mem::size_of::<[[f64; 3]; 3]>() == 72
        );
        let set = _mm512_set1_pd;
        let (n0, n1, off) = (set(self.normal[0]), set(self.normal[1]), set(self.offset));
        let (d0, d1, qa, inv) =
            (set(self.dir[0]), set(self.dir[1]), set(self.q_along), set(self.inv_len));
        let (hz, cz) = (set(self.height), set(self.centre_z));
        let (start, reach, tlo, thi) =
            (set(self.start), set(self.reach), set(self.tan_lo), set(self.tan_hi));
        let (eps, one, zero) = (set(1e-9), set(1.0), _mm512_setzero_pd());
        let base = tris.as_ptr() as *const f64;
        out.n = 0;
        for group in chunk.chunks(8) {
            let lanes: __mmask8 = ((1u32 << group.len()) - 1) as u8;
            // The listings' triangle indices (low halves of 8-byte listings), times 9 doubles.
            // SAFETY: `lanes` masks the load to the group's listings.
            let raw = unsafe { _mm512_maskz_loadu_epi64(lanes, group.as_ptr() as *const i64) };
            let tri = _mm512_cvtepi64_epi32(raw);
            let idx = _mm256_mullo_epi32(tri, _mm256_set1_epi32(9));
            // SAFETY: every unmasked index is a triangle of `tris` (listings index the mesh).
            let at = |c: i32| unsafe {
                _mm512_mask_i32gather_pd::<8>(
                    zero,
                    lanes,
                    _mm256_add_epi32(idx, _mm256_set1_epi32(c)),
                    base,
                )
            };
            let (x, y, zv) = ([at(0), at(3), at(6)], [at(1), at(4), at(7)], [at(2), at(5), at(8)]);
            let d: [__m512d; 3] = std::array::from_fn(|i| {
                _mm512_sub_pd(_mm512_add_pd(_mm512_mul_pd(n0, x[i]), _mm512_mul_pd(n1, y[i])), off)
            });
            let t: [__m512d; 3] = std::array::from_fn(|i| {
                _mm512_mul_pd(
                    _mm512_sub_pd(
                        _mm512_add_pd(_mm512_mul_pd(d0, x[i]), _mm512_mul_pd(d1, y[i])),
                        qa,
                    ),
                    inv,
                )
            });
            let z: [__m512d; 3] =
                std::array::from_fn(|i| _mm512_sub_pd(_mm512_mul_pd(zv[i], hz), cz));
            let (mn, mx) = (
                |a: &[__m512d; 3]| _mm512_min_pd(_mm512_min_pd(a[0], a[1]), a[2]),
                |a: &[__m512d; 3]| _mm512_max_pd(_mm512_max_pd(a[0], a[1]), a[2]),
            );
            let straddles = _mm512_cmp_pd_mask::<_CMP_LE_OQ>(mn(&d), zero)
                & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(mx(&d), zero);
            let t0 = _mm512_sub_pd(_mm512_max_pd(mn(&t), start), eps);
            let t1 = _mm512_add_pd(_mm512_min_pd(mx(&t), reach), eps);
            let (z0, z1) = (mn(&z), mx(&z));
            let fan_lo = _mm512_min_pd(_mm512_mul_pd(t0, tlo), _mm512_mul_pd(t1, tlo));
            let fan_hi = _mm512_max_pd(_mm512_mul_pd(t0, thi), _mm512_mul_pd(t1, thi));
            let slack = _mm512_mul_pd(
                eps,
                _mm512_add_pd(one, _mm512_max_pd(_mm512_abs_pd(z0), _mm512_abs_pd(z1))),
            );
            // Which side of the plane each vertex lies on (d >= 0), and the vertex alone on
            // its side (`Segments::push`'s choice, by masks).
            let side = d.map(|v| _mm512_cmp_pd_mask::<_CMP_GE_OQ>(v, zero));
            let (eq01, eq02) = (!(side[0] ^ side[1]), !(side[0] ^ side[2]));
            let lone2 = eq01;
            let lone1 = !eq01 & eq02;
            let lone0 = !eq01 & !eq02;
            let keep = lanes
                & straddles
                & !(eq01 & eq02)
                & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(t0, t1)
                & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(z1, _mm512_sub_pd(fan_lo, slack))
                & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(z0, _mm512_add_pd(fan_hi, slack));
            if keep == 0 {
                continue;
            }
            // lone, and the other two (p, q) = (1, 2), (0, 2) or (0, 1).
            let pick_l = |v: &[__m512d; 3]| {
                _mm512_mask_blend_pd(lone0, _mm512_mask_blend_pd(lone1, v[2], v[1]), v[0])
            };
            let pick_p = |v: &[__m512d; 3]| _mm512_mask_blend_pd(lone0, v[0], v[1]);
            let pick_q = |v: &[__m512d; 3]| _mm512_mask_blend_pd(lone2, v[2], v[1]);
            let side_l = (lone0 & side[0]) | (lone1 & side[1]) | (lone2 & side[2]);
            let sign = _mm512_mask_blend_pd(side_l, set(-1.0), one);
            let (dl, tl, zl) = (_mm512_mul_pd(pick_l(&d), sign), pick_l(&t), pick_l(&z));
            let end = |dk: __m512d, tk: __m512d, zk: __m512d| {
                let dk = _mm512_mul_pd(dk, sign);
                [
                    _mm512_sub_pd(_mm512_mul_pd(dl, tk), _mm512_mul_pd(dk, tl)),
                    _mm512_sub_pd(_mm512_mul_pd(dl, zk), _mm512_mul_pd(dk, zl)),
                    _mm512_sub_pd(dl, dk),
                ]
            };
            let ea = end(pick_p(&d), pick_p(&t), pick_p(&z));
            let ec = end(pick_q(&d), pick_q(&t), pick_q(&z));
            let a = [_mm512_mul_pd(ea[0], ec[2]), _mm512_mul_pd(ea[1], ec[2])];
            let c = [_mm512_mul_pd(ec[0], ea[2]), _mm512_mul_pd(ec[1], ea[2])];
            let scale = _mm512_mul_pd(ea[2], ec[2]);
            let dv = [_mm512_sub_pd(c[0], a[0]), _mm512_sub_pd(c[1], a[1])];
            let cross = _mm512_sub_pd(_mm512_mul_pd(a[0], dv[1]), _mm512_mul_pd(a[1], dv[0]));
            let n = out.n;
            // SAFETY: at most 8 of a group are stored from n, and n + 8 <= CHUNK as a chunk
            // holds at most CHUNK listings, in groups of 8.
            unsafe {
                _mm512_mask_compressstoreu_pd(out.a0.as_mut_ptr().add(n), keep, a[0]);
                _mm512_mask_compressstoreu_pd(out.a1.as_mut_ptr().add(n), keep, a[1]);
                _mm512_mask_compressstoreu_pd(out.d0.as_mut_ptr().add(n), keep, dv[0]);
                _mm512_mask_compressstoreu_pd(out.d1.as_mut_ptr().add(n), keep, dv[1]);
                _mm512_mask_compressstoreu_pd(out.scale.as_mut_ptr().add(n), keep, scale);
                _mm512_mask_compressstoreu_pd(out.cross.as_mut_ptr().add(n), keep, cross);
                _mm256_mask_compressstoreu_epi32(
                    out.tri.as_mut_ptr().add(n) as *mut i32,
                    keep,
                    tri,
                );
            }
            out.n = n + keep.count_ones() as usize;
        }
    }

    /// `pass`, four listings at a time with AVX2 (the same operations in the same order: the
    /// same segments, bit for bit, tested). Where AVX-512 compresses the kept lanes into `out`,
    /// this copies them lane by lane.
    ///
    /// # Safety
    /// The CPU must have AVX2 (`Isa::V3.cpu_has()`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn pass_avx2(&self, chunk: &[Listing], tris: &[[[f64; 3]; 3]], out: &mut Segments) {
        use std::arch::x86_64::*;
        let set = _mm256_set1_pd;
        let (add, sub, mul) =
            (|a, b| _mm256_add_pd(a, b), |a, b| _mm256_sub_pd(a, b), |a, b| _mm256_mul_pd(a, b));
        let (n0, n1, off) = (set(self.normal[0]), set(self.normal[1]), set(self.offset));
        let (d0, d1, qa, inv) =
            (set(self.dir[0]), set(self.dir[1]), set(self.q_along), set(self.inv_len));
        let (hz, cz) = (set(self.height), set(self.centre_z));
        let (start, reach, tlo, thi) =
            (set(self.start), set(self.reach), set(self.tan_lo), set(self.tan_hi));
        let (eps, one, zero) = (set(1e-9), set(1.0), _mm256_setzero_pd());
        let (ge, le) =
            (|a, b| _mm256_cmp_pd::<_CMP_GE_OQ>(a, b), |a, b| _mm256_cmp_pd::<_CMP_LE_OQ>(a, b));
        let (and, or, not) = (
            |a, b| _mm256_and_pd(a, b),
            |a, b| _mm256_or_pd(a, b),
            |a| _mm256_xor_pd(a, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))),
        );
        let base = tris.as_ptr() as *const f64;
        assert!(!tris.is_empty(), "a listing indexes a triangle");
        out.n = 0;
        for group in chunk.chunks(4) {
            // The listings' triangles, times 9 doubles; lanes past the group read triangle 0
            // and are dropped by `lanes`.
            let mut tri = [0u32; 4];
            for (t, l) in tri.iter_mut().zip(group) {
                *t = l.tri;
            }
            let lanes = (1u32 << group.len()) - 1;
            // The four triangles' nine coordinates, lane by triangle: two rows of four loaded
            // from each and transposed (gathers are slower on some AVX2 CPUs), the last alone.
            // SAFETY: every index is a triangle of `tris` (listings index the mesh; padding 0),
            // and each holds nine doubles.
            let at = |i: usize| unsafe { base.add(tri[i] as usize * 9) };
            let row = |o: usize| -> [__m256d; 4] {
                // SAFETY: as above (o + 4 <= 9).
                std::array::from_fn(|i| unsafe { _mm256_loadu_pd(at(i).add(o)) })
            };
            let transpose = |r: [__m256d; 4]| -> [__m256d; 4] {
                let (t0, t1) = (_mm256_unpacklo_pd(r[0], r[1]), _mm256_unpackhi_pd(r[0], r[1]));
                let (t2, t3) = (_mm256_unpacklo_pd(r[2], r[3]), _mm256_unpackhi_pd(r[2], r[3]));
                [
                    _mm256_permute2f128_pd::<0x20>(t0, t2),
                    _mm256_permute2f128_pd::<0x20>(t1, t3),
                    _mm256_permute2f128_pd::<0x31>(t0, t2),
                    _mm256_permute2f128_pd::<0x31>(t1, t3),
                ]
            };
            // [x0 y0 z0 x1] and [y1 z1 x2 y2] of each triangle, then z2.
            let [x0, y0, z0, x1] = transpose(row(0));
            let [y1, z1, x2, y2] = transpose(row(4));
            // SAFETY: as above.
            let z2 = unsafe {
                _mm256_setr_pd(*at(0).add(8), *at(1).add(8), *at(2).add(8), *at(3).add(8))
            };
            let (x, y, zv) = ([x0, x1, x2], [y0, y1, y2], [z0, z1, z2]);
            let d: [__m256d; 3] =
                std::array::from_fn(|i| sub(add(mul(n0, x[i]), mul(n1, y[i])), off));
            let t: [__m256d; 3] =
                std::array::from_fn(|i| mul(sub(add(mul(d0, x[i]), mul(d1, y[i])), qa), inv));
            let z: [__m256d; 3] = std::array::from_fn(|i| sub(mul(zv[i], hz), cz));
            let (mn, mx) = (
                |a: &[__m256d; 3]| _mm256_min_pd(_mm256_min_pd(a[0], a[1]), a[2]),
                |a: &[__m256d; 3]| _mm256_max_pd(_mm256_max_pd(a[0], a[1]), a[2]),
            );
            let straddles = and(le(mn(&d), zero), ge(mx(&d), zero));
            let t0 = sub(_mm256_max_pd(mn(&t), start), eps);
            let t1 = add(_mm256_min_pd(mx(&t), reach), eps);
            let (z0, z1) = (mn(&z), mx(&z));
            let fan_lo = _mm256_min_pd(mul(t0, tlo), mul(t1, tlo));
            let fan_hi = _mm256_max_pd(mul(t0, thi), mul(t1, thi));
            let abs = |v| _mm256_andnot_pd(set(-0.0), v);
            let slack = mul(eps, add(one, _mm256_max_pd(abs(z0), abs(z1))));
            // Which side of the plane each vertex lies on (d >= 0), and the vertex alone on
            // its side (`Segments::push`'s choice, by masks).
            let side = d.map(|v| ge(v, zero));
            let (x01, x02) = (_mm256_xor_pd(side[0], side[1]), _mm256_xor_pd(side[0], side[2]));
            let lone2 = not(x01);
            let lone1 = _mm256_andnot_pd(x02, x01);
            let lone0 = and(x01, x02);
            let cond = and(
                and(and(straddles, or(x01, x02)), le(t0, t1)),
                and(ge(z1, sub(fan_lo, slack)), le(z0, add(fan_hi, slack))),
            );
            let keep = lanes & _mm256_movemask_pd(cond) as u32;
            if keep == 0 {
                continue;
            }
            // lone, and the other two (p, q) = (1, 2), (0, 2) or (0, 1).
            let blend = |a, b, m| _mm256_blendv_pd(a, b, m);
            let pick_l = |v: &[__m256d; 3]| blend(blend(v[2], v[1], lone1), v[0], lone0);
            let pick_p = |v: &[__m256d; 3]| blend(v[0], v[1], lone0);
            let pick_q = |v: &[__m256d; 3]| blend(v[2], v[1], lone2);
            let side_l = or(or(and(lone0, side[0]), and(lone1, side[1])), and(lone2, side[2]));
            let sign = blend(set(-1.0), one, side_l);
            let (dl, tl, zl) = (mul(pick_l(&d), sign), pick_l(&t), pick_l(&z));
            let end = |dk: __m256d, tk: __m256d, zk: __m256d| {
                let dk = mul(dk, sign);
                [sub(mul(dl, tk), mul(dk, tl)), sub(mul(dl, zk), mul(dk, zl)), sub(dl, dk)]
            };
            let ea = end(pick_p(&d), pick_p(&t), pick_p(&z));
            let ec = end(pick_q(&d), pick_q(&t), pick_q(&z));
            let a = [mul(ea[0], ec[2]), mul(ea[1], ec[2])];
            let c = [mul(ec[0], ea[2]), mul(ec[1], ea[2])];
            let scale = mul(ea[2], ec[2]);
            let dv = [sub(c[0], a[0]), sub(c[1], a[1])];
            let cross = sub(mul(a[0], dv[1]), mul(a[1], dv[0]));
            let mut v = [[0.0f64; 4]; 6];
            for (dst, src) in v.iter_mut().zip([a[0], a[1], dv[0], dv[1], scale, cross]) {
                // SAFETY: each row holds four doubles.
                unsafe { _mm256_storeu_pd(dst.as_mut_ptr(), src) };
            }
            let mut bits = keep;
            while bits != 0 {
                let l = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let n = out.n;
                out.a0[n] = v[0][l];
                out.a1[n] = v[1][l];
                out.d0[n] = v[2][l];
                out.d1[n] = v[3][l];
                out.scale[n] = v[4][l];
                out.cross[n] = v[5][l];
                out.tri[n] = tri[l];
                out.n = n + 1;
            }
        }
    }
}

impl Segments {
    /// The segment triangle `tri` cuts from the plane, given its vertices' signed distances
    /// `d` to it, horizontal distances `t` and heights `z`; nothing when no vertex lies
    /// strictly on the other side from the rest (d >= 0 counts as one side).
    #[inline(always)]
    fn push(&mut self, tri: u32, d: [f64; 3], t: [f64; 3], z: [f64; 3]) {
        let side = d.map(|d| d >= 0.0);
        if side[0] == side[1] && side[1] == side[2] {
            return;
        }
        // The vertex alone on its side, and the other two: the plane cuts the edges from it.
        let lone = if side[0] == side[1] {
            2
        } else if side[0] == side[2] {
            1
        } else {
            0
        };
        let (p, q) = [(1, 2), (0, 2), (0, 1)][lone];
        let sign = if side[lone] { 1.0 } else { -1.0 };
        // End e = (X, Z) / W with W = |d_lone - d_other| > 0.
        let dl = d[lone] * sign;
        let end = |o: usize| {
            let dk = d[o] * sign;
            [dl * t[o] - dk * t[lone], dl * z[o] - dk * z[lone], dl - dk]
        };
        let (ea, ec) = (end(p), end(q));
        // Scaled by W_a W_c (> 0): A = a W_a W_c, C = c W_a W_c.
        let (a, c) = ([ea[0] * ec[2], ea[1] * ec[2]], [ec[0] * ea[2], ec[1] * ea[2]]);
        let dv = [c[0] - a[0], c[1] - a[1]];
        let n = self.n;
        self.a0[n] = a[0];
        self.a1[n] = a[1];
        self.d0[n] = dv[0];
        self.d1[n] = dv[1];
        self.scale[n] = ea[2] * ec[2];
        self.cross[n] = a[0] * dv[1] - a[1] * dv[0];
        self.tri[n] = tri;
        self.n = n + 1;
    }

    /// Each beam in play (indices into `beams`) against every segment: where it crosses one
    /// nearer than its best, that becomes its best. No division unless a beam passes.
    #[inline(always)]
    fn cut(&self, play: &[u32], beams: &mut [Beam]) {
        for &i in play {
            let beam = &mut beams[i as usize];
            for s in 0..self.n {
                // Beam (cos, sin) r meets a + u d at r = cross(a, d) / den, u = num / den.
                let den = beam.cos * self.d1[s] - beam.sin * self.d0[s];
                let num = self.a0[s] * beam.sin - self.a1[s] * beam.cos;
                // With den's sign folded in: u in [-slack, 1 + slack], range in (0, best].
                let (den, num, cross) = if den < 0.0 {
                    (-den, -num, -self.cross[s])
                } else {
                    (den, num, self.cross[s])
                };
                let scaled = self.scale[s] * den;
                let inside = (num >= -SEGMENT_SLACK * den)
                    & (num <= (1.0 + SEGMENT_SLACK) * den)
                    & (cross > 0.0)
                    & (den > 0.0);
                if inside & (cross <= beam.best * scaled * (1.0 + 1e-12)) {
                    beam.take(cross / scaled, self.tri[s]);
                }
            }
        }
    }

    /// `cut`, eight segments at a time (the same operations: the same bits, tested).
    ///
    /// # Safety
    /// The CPU must have AVX-512 F, DQ and VL, and AVX2 (`Isa::V4.cpu_has()`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2")]
    unsafe fn cut_avx512(&self, play: &[u32], beams: &mut [Beam]) {
        use std::arch::x86_64::*;
        let set = _mm512_set1_pd;
        let (zero, lo_slack, hi_slack, tie) =
            (_mm512_setzero_pd(), set(-SEGMENT_SLACK), set(1.0 + SEGMENT_SLACK), set(1.0 + 1e-12));
        let mut g = 0;
        while g < self.n {
            let lanes: __mmask8 = ((1u32 << (self.n - g).min(8)) - 1) as u8;
            // SAFETY: g + 8 <= CHUNK (n <= CHUNK, g a multiple of 8 below n); lanes past n are
            // masked off.
            let load = |a: &[f64; CHUNK]| unsafe { _mm512_loadu_pd(a.as_ptr().add(g)) };
            let (a0, a1, d0, d1, scale, cross) = (
                load(&self.a0),
                load(&self.a1),
                load(&self.d0),
                load(&self.d1),
                load(&self.scale),
                load(&self.cross),
            );
            for &i in play {
                let beam = &mut beams[i as usize];
                let (c, s) = (set(beam.cos), set(beam.sin));
                let den = _mm512_sub_pd(_mm512_mul_pd(c, d1), _mm512_mul_pd(s, d0));
                let num = _mm512_sub_pd(_mm512_mul_pd(a0, s), _mm512_mul_pd(a1, c));
                let flip = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(den, zero);
                // -x as 0 - x would turn -0 into +0: negate by the sign bit, as scalar `-` does.
                let den = _mm512_mask_xor_pd(den, flip, den, set(-0.0));
                let num = _mm512_mask_xor_pd(num, flip, num, set(-0.0));
                let cr = _mm512_mask_xor_pd(cross, flip, cross, set(-0.0));
                let scaled = _mm512_mul_pd(scale, den);
                let pass = lanes
                    & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(num, _mm512_mul_pd(lo_slack, den))
                    & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(num, _mm512_mul_pd(hi_slack, den))
                    & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(cr, zero)
                    & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(den, zero)
                    & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(
                        cr,
                        _mm512_mul_pd(_mm512_mul_pd(set(beam.best), scaled), tie),
                    );
                if pass == 0 {
                    continue;
                }
                let mut range = [0.0f64; 8];
                // SAFETY: range holds 8 doubles.
                unsafe { _mm512_storeu_pd(range.as_mut_ptr(), _mm512_div_pd(cr, scaled)) };
                let mut bits = pass;
                while bits != 0 {
                    let k = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    beam.take(range[k], self.tri[g + k]);
                }
            }
            g += 8;
        }
    }

    /// `cut`, four segments at a time with AVX2 (the same operations: the same bits, tested).
    ///
    /// # Safety
    /// The CPU must have AVX2 (`Isa::V3.cpu_has()`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn cut_avx2(&self, play: &[u32], beams: &mut [Beam]) {
        use std::arch::x86_64::*;
        let set = _mm256_set1_pd;
        let (sub, mul) = (|a, b| _mm256_sub_pd(a, b), |a, b| _mm256_mul_pd(a, b));
        let (zero, lo_slack, hi_slack, tie, neg) = (
            _mm256_setzero_pd(),
            set(-SEGMENT_SLACK),
            set(1.0 + SEGMENT_SLACK),
            set(1.0 + 1e-12),
            set(-0.0),
        );
        let mut g = 0;
        while g < self.n {
            let lanes = (1u32 << (self.n - g).min(4)) - 1;
            // SAFETY: g + 4 <= CHUNK (n <= CHUNK, a multiple of 4, and g a multiple of 4 below
            // n); lanes past n are dropped by `lanes`.
            let load = |a: &[f64; CHUNK]| unsafe { _mm256_loadu_pd(a.as_ptr().add(g)) };
            let (a0, a1, d0, d1, scale, cross) = (
                load(&self.a0),
                load(&self.a1),
                load(&self.d0),
                load(&self.d1),
                load(&self.scale),
                load(&self.cross),
            );
            for &i in play {
                let beam = &mut beams[i as usize];
                let (c, s) = (set(beam.cos), set(beam.sin));
                let den = sub(mul(c, d1), mul(s, d0));
                let num = sub(mul(a0, s), mul(a1, c));
                // -x as 0 - x would turn -0 into +0: negate by the sign bit, as scalar `-` does.
                let flip = _mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(den, zero), neg);
                let (den, num, cr) = (
                    _mm256_xor_pd(den, flip),
                    _mm256_xor_pd(num, flip),
                    _mm256_xor_pd(cross, flip),
                );
                let scaled = mul(scale, den);
                let ok = _mm256_and_pd(
                    _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_GE_OQ>(num, mul(lo_slack, den)),
                        _mm256_cmp_pd::<_CMP_LE_OQ>(num, mul(hi_slack, den)),
                    ),
                    _mm256_and_pd(
                        _mm256_and_pd(
                            _mm256_cmp_pd::<_CMP_GT_OQ>(cr, zero),
                            _mm256_cmp_pd::<_CMP_GT_OQ>(den, zero),
                        ),
                        _mm256_cmp_pd::<_CMP_LE_OQ>(cr, mul(mul(set(beam.best), scaled), tie)),
                    ),
                );
                let pass = lanes & _mm256_movemask_pd(ok) as u32;
                if pass == 0 {
                    continue;
                }
                let mut range = [0.0f64; 4];
                // SAFETY: range holds 4 doubles.
                unsafe { _mm256_storeu_pd(range.as_mut_ptr(), _mm256_div_pd(cr, scaled)) };
                let mut bits = pass;
                while bits != 0 {
                    let k = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    beam.take(range[k], self.tri[g + k]);
                }
            }
            g += 4;
        }
    }
}

impl Beam {
    /// A crossing of triangle `t` at `range`: taken when nearer (an exact tie goes to the lower
    /// triangle index; a surface other than this mesh keeps a tie).
    #[inline(always)]
    fn take(&mut self, range: f64, t: u32) {
        let nearer = (range < self.best)
            | ((range == self.best) & (self.triangle != NO_TRIANGLE) & (t < self.triangle));
        if range > 0.0 && nearer {
            self.best = range;
            self.triangle = t;
        }
    }
}

/// The lesser and greater of two numbers that are not NaN: one `minsd`/`maxsd` each, where
/// `f64::min`/`max` also order NaN.
#[inline(always)]
fn lo(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn hi(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

/// |cos| of the incidence of a beam (local direction `d`) on triangle `t` of a mesh scaled to `b`.
pub fn triangle_incidence(index: &MeshIndex, t: u32, b: &Box3, d: [f64; 3]) -> f64 {
    let n = index.normals[t as usize];
    // Normals map with the inverse transpose of the scaling.
    let m = [n[0] / b.l, n[1] / b.w, n[2] / b.h];
    let norm = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
    if norm > 0.0 {
        (m[0] * d[0] + m[1] * d[1] + m[2] * d[2]).abs() / norm
    } else {
        1.0
    }
}

/// First hit of a local-frame ray on a unit-box mesh scaled to `b`: range and |cos incidence|.
/// The scaling is linear, so the ray parameter is the same in the unit space.
pub(crate) fn mesh_hit(
    mesh: &parry3d::shape::TriMesh,
    b: &Box3,
    o: [f64; 3],
    d: [f64; 3],
    max: f64,
) -> Option<(f64, f64)> {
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
    let cos =
        if norm > 0.0 { (nl[0] * d[0] + nl[1] * d[1] + nl[2] * d[2]).abs() / norm } else { 1.0 };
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
                s +=
                    &format!("f {} {} {} {}\n", v(i, k), v(i, k + 1), v(i + 1, k + 1), v(i + 1, k));
            }
        }
        s
    }

    /// The column cut finds, beam for beam, the hit of parry's per-ray mesh search: same
    /// misses, ranges within float rounding of the f32 search, same incidence.
    #[test]
    fn column_cut_matches_per_beam_search() {
        // The wider kernels are compared only where this process may use them.
        let isas = crate::isa::variants_for_test("mesh_cast::column_cut_matches_per_beam_search");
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
                        Beam {
                            ring: i,
                            tan: sin / cos,
                            cos,
                            sin,
                            best: 100.0,
                            triangle: NO_TRIANGLE,
                        }
                    })
                    .collect();
                column_mesh(
                    &model.index,
                    &b,
                    ol,
                    hl,
                    f64::NEG_INFINITY,
                    100.0,
                    &mut beams,
                    &mut Scratch::new(Isa::Base),
                );
                // The four- and eight-wide tests (where this process has V3, V4) find the
                // same, bit for bit.
                for &isa in &isas[1..] {
                    let mut wide: Vec<Beam> = beams
                        .iter()
                        .map(|e| Beam { best: 100.0, triangle: NO_TRIANGLE, ..*e })
                        .collect();
                    column_mesh(
                        &model.index,
                        &b,
                        ol,
                        hl,
                        f64::NEG_INFINITY,
                        100.0,
                        &mut wide,
                        &mut Scratch::new(isa),
                    );
                    assert!(
                        beams.iter().zip(&wide).all(|(a, w)| a.best.to_bits() == w.best.to_bits()
                            && a.triangle == w.triangle),
                        "{isa:?}, azimuth {az}"
                    );
                }
                for e in &beams {
                    let d = [e.cos * hl[0], e.cos * hl[1], e.sin];
                    let want = mesh_hit(&model.mesh, &b, ol, d, 100.0);
                    let got = (e.triangle != NO_TRIANGLE)
                        .then(|| (e.best, triangle_incidence(&model.index, e.triangle, &b, d)));
                    match (got, want) {
                        (Some(g), Some(w)) => {
                            assert!(
                                (g.0 - w.0).abs() < 1e-4 && (g.1 - w.1).abs() < 1e-3,
                                "azimuth {az}, ring {}: {g:?} vs {w:?}",
                                e.ring
                            );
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
