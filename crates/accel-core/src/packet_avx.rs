//! A leaf's triangle packets tested two at a time with AVX (x86-64 only, chosen at run
//! time with the AVX ray walk): eight triangles in one Möller–Trumbore or watertight
//! test, where the portable tests ([`PacketRay`], `WatertightPacketRay`) run one test
//! per packet of four. Each lane computes what
//! the portable lane computes, operation for operation, so hits, distances and
//! barycentrics are the same bits; the pair's answer is then read as testing the two
//! packets one after the other reads it (the second packet's lanes count only below the
//! first packet's nearest hit), so the walk finds the same hit and counts the same
//! candidates.

#![allow(unsafe_code)]

use crate::Ray;
use crate::bvh::{Avx, MAX_PACKET, TraversalStats};
use crate::packet::{Leaf, LeafTest, PacketRay, RaysOfPacket, TrianglePacket};
use crate::triangle::{Intersector, Triangle, TriangleHit, WatertightRay};
use std::arch::x86_64::{
    __m128, __m256, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _CMP_NEQ_UQ, _mm256_add_ps,
    _mm256_and_ps, _mm256_andnot_ps, _mm256_cmp_ps, _mm256_div_ps, _mm256_movemask_ps, _mm256_mul_ps,
    _mm256_or_ps, _mm256_set_m128, _mm256_set1_ps, _mm256_sub_ps,
};

/// A ray splatted across eight lanes.
pub(crate) struct PacketRay8 {
    origin: [__m256; 3],
    direction: [__m256; 3],
    t_min: __m256,
    four: PacketRay,
}

/// A pair's lanes: bits 0-3 the first packet's, 4-7 the second's.
struct PairHits {
    mask: u32,
    t: [f32; 8],
    u: [f32; 8],
    v: [f32; 8],
}

impl PairHits {
    #[inline(always)]
    fn lane(&self, lane: usize) -> TriangleHit {
        let lane = lane % 8;
        TriangleHit { t: self.t[lane], u: self.u[lane], v: self.v[lane] }
    }

    /// The nearest of the lanes in `mask` nearer than `t_max`, the lowest among equal `t`.
    #[inline(always)]
    fn nearest_below(&self, mask: u32, t_max: f32) -> Option<usize> {
        let mut bits = mask;
        let mut best: Option<usize> = None;
        while bits != 0 {
            let lane = bits.trailing_zeros() as usize % 8;
            bits &= bits - 1;
            let t = self.t[lane];
            if t < t_max && best.is_none_or(|b| t < self.t[b]) {
                best = Some(lane);
            }
        }
        best
    }
}

impl LeafTest for PacketRay8 {
    type Proof = Avx;
    const INTERSECTOR: Intersector = Intersector::MollerTrumbore;

    #[inline(always)]
    fn new(ray: &Ray, _avx: Avx) -> Self {
        // SAFETY: an `Avx` exists only where `is_x86_feature_detected!("avx")` said yes.
        unsafe { prepare(ray) }
    }

    #[inline(always)]
    fn leaf<const ANY: bool, S: TraversalStats>(
        &self,
        packets: &[TrianglePacket],
        t_max: &mut f32,
        stats: &mut S,
    ) -> Option<(TriangleHit, usize, usize)> {
        // SAFETY: a `PacketRay8` is made only by `new`, from an `Avx` proof.
        let pair =
            |a: &TrianglePacket, b: &TrianglePacket, t_max: f32| unsafe { test_pair(self, a, b, t_max) };
        leaf_by_pairs::<ANY, S, _>(packets, t_max, stats, pair, Some(&self.four))
    }

    #[inline(always)]
    fn leaf_of_rays<const ANY: bool>(
        packet: &mut RaysOfPacket<'_, Self>,
        rays: u32,
        leaf: Leaf<'_>,
        reach: &mut [glam::Vec4; MAX_PACKET / 4],
        found: &mut [Option<(TriangleHit, usize, usize)>; MAX_PACKET],
    ) -> bool {
        if !worth_lanes(rays, leaf.count) {
            return false;
        }
        // SAFETY: `packet.proof` is an `Avx`, which exists only where AVX was detected.
        unsafe { leaf_of_rays::<ANY>(packet, rays, leaf, reach, found) }
    }
}

/// Whether testing a leaf of `count` triangles with rays in lanes (a triangle per group of
/// eight rays holding one of `rays`) costs less than ray by ray (a pair of packets per
/// ray, and each ray's splat): so where many of a packet's rays reach the leaf, as
/// primary rays reach large triangles; few rays on a leaf of many triangles are cheaper
/// one by one.
#[inline(always)]
fn worth_lanes(rays: u32, count: usize) -> bool {
    let octets = (0..MAX_PACKET / 8).filter(|o| (rays >> (8 * o)) & 0xff != 0).count();
    count * octets * 4 <= rays.count_ones() as usize * count.div_ceil(8) * 5
}

/// A ray prepared for the watertight test of two packets at once (eight triangles): its
/// shear frame across eight lanes, and as the scalar test takes it (for the rare lane that
/// test decides again).
pub(crate) struct WatertightPacketRay8 {
    /// The origin's coordinates in the frame's order (`kx`, `ky`, `kz`), as the kernel
    /// reads the corners: the permutation is paid once a ray, not once a test.
    origin: [__m256; 3],
    axes: [usize; 3],
    shear: [__m256; 3],
    t_min: __m256,
    /// The ray itself, for the rare lane the scalar test decides again.
    ray: Ray,
}

impl LeafTest for WatertightPacketRay8 {
    type Proof = Avx;
    const INTERSECTOR: Intersector = Intersector::Watertight;

    #[inline(always)]
    fn new(ray: &Ray, avx: Avx) -> Self {
        // SAFETY: an `Avx` exists only where `is_x86_feature_detected!("avx")` said yes.
        unsafe { prepare_watertight(ray, avx) }
    }

    #[inline(always)]
    fn leaf<const ANY: bool, S: TraversalStats>(
        &self,
        packets: &[TrianglePacket],
        t_max: &mut f32,
        stats: &mut S,
    ) -> Option<(TriangleHit, usize, usize)> {
        // SAFETY: a `WatertightPacketRay8` is made only by `new`, from an `Avx` proof.
        let pair = |a: &TrianglePacket, b: &TrianglePacket, t_max: f32| unsafe {
            test_pair_watertight(self, a, b, t_max)
        };
        // A leaf's last odd packet is tested paired with itself: the ray needs no
        // four-lane form, whose making cost more than that test.
        leaf_by_pairs::<ANY, S, PacketRay>(packets, t_max, stats, pair, None)
    }

    #[inline(always)]
    fn leaf_of_rays<const ANY: bool>(
        packet: &mut RaysOfPacket<'_, Self>,
        rays: u32,
        leaf: Leaf<'_>,
        reach: &mut [glam::Vec4; MAX_PACKET / 4],
        found: &mut [Option<(TriangleHit, usize, usize)>; MAX_PACKET],
    ) -> bool {
        // SAFETY: `packet.proof` is an `Avx`, which exists only where AVX was detected.
        worth_lanes(rays, leaf.count)
            && unsafe { watertight_leaf_of_rays::<ANY>(packet, rays, leaf, reach, found) }
    }
}

/// A leaf's packets two at a time by `pair`, the last odd one by `four` (or, without it,
/// by `pair` with itself, its second half unread), read as testing them one after the
/// other reads them (the second packet's lanes count only below the first packet's
/// nearest hit), so the walk finds the same hit and counts the same candidates.
#[inline(always)]
fn leaf_by_pairs<const ANY: bool, S: TraversalStats, F: LeafTest>(
    packets: &[TrianglePacket],
    t_max: &mut f32,
    stats: &mut S,
    pair: impl Fn(&TrianglePacket, &TrianglePacket, f32) -> PairHits,
    four: Option<&F>,
) -> Option<(TriangleHit, usize, usize)> {
    let mut found = None;
    let mut pairs = packets.chunks_exact(2);
    for (at_pair, two) in pairs.by_ref().enumerate() {
        let hits = pair(&two[0], &two[1], *t_max);
        if read_pair::<ANY, S>(&hits, 2 * at_pair, 2, t_max, stats, &mut found) {
            return found;
        }
    }
    if let [last] = pairs.remainder() {
        let at = packets.len() - 1;
        match four {
            Some(four) => {
                if let Some((hit, _, lane)) = four.leaf::<ANY, S>(std::slice::from_ref(last), t_max, stats) {
                    return Some((hit, at, lane));
                }
            }
            None => {
                let hits = pair(last, last, *t_max);
                read_pair::<ANY, S>(&hits, at, 1, t_max, stats, &mut found);
            }
        }
    }
    found
}

/// Reads the first `halves` packets of a pair's `hits` (packets `at` and `at + 1`) in
/// order: the first as if alone, then the second below what the first found (every lane
/// hit is below the `t_max` the pair was tested with). Each packet's hit counts a
/// candidate and becomes `found`; `true` where `ANY` has its hit.
#[inline(always)]
fn read_pair<const ANY: bool, S: TraversalStats>(
    hits: &PairHits,
    at: usize,
    halves: usize,
    t_max: &mut f32,
    stats: &mut S,
    found: &mut Option<(TriangleHit, usize, usize)>,
) -> bool {
    for half in 0..halves {
        let mask = hits.mask & (0xf << (4 * half));
        let lane = if ANY {
            (mask != 0).then(|| mask.trailing_zeros() as usize)
        } else {
            hits.nearest_below(mask, *t_max)
        };
        if let Some(lane) = lane {
            stats.candidate();
            let hit = hits.lane(lane);
            *found = Some((hit, at + half, lane % 4));
            if ANY {
                return true;
            }
            *t_max = hit.t;
        }
    }
    false
}

#[target_feature(enable = "avx")]
#[inline]
fn prepare_watertight(ray: &Ray, _: Avx) -> WatertightPacketRay8 {
    let w = WatertightRay::new(ray);
    let (o, s) = (w.origin.to_array(), w.shear);
    WatertightPacketRay8 {
        origin: w.axes.map(|k| _mm256_set1_ps(o[k % 3])),
        axes: w.axes,
        shear: [s.x, s.y, s.z].map(|v| _mm256_set1_ps(v)),
        t_min: _mm256_set1_ps(w.t_min),
        ray: *ray,
    }
}

/// The scalar watertight test's arithmetic on packets `a` (lanes 0-3) and `b` (lanes
/// 4-7); lanes whose edge function is exactly zero are decided by the scalar test (in
/// double precision), as the four-lane test decides them.
#[target_feature(enable = "avx")]
#[inline]
fn test_pair_watertight(
    r: &WatertightPacketRay8,
    a: &TrianglePacket,
    b: &TrianglePacket,
    t_max: f32,
) -> PairHits {
    let join = |lo: glam::Vec4, hi: glam::Vec4| {
        _mm256_set_m128(bytemuck::cast::<_, __m128>(hi), bytemuck::cast::<_, __m128>(lo))
    };
    // Each axis loaded where the frame puts it: an index into memory, where permuting
    // registers would spill them.
    let corners = |pa: &[glam::Vec4; 3], pb: &[glam::Vec4; 3]| r.axes.map(|k| join(pa[k % 3], pb[k % 3]));
    let triangles = [corners(&a.v0, &b.v0), corners(&a.v1, &b.v1), corners(&a.v2, &b.v2)];
    let (mut hits, exact_zero) = watertight8(&r.origin, &r.shear, r.t_min, &triangles, _mm256_set1_ps(t_max));
    // Rare: an edge through the ray, or a rounding artefact.
    if exact_zero != 0 {
        redo_pair(&mut hits, exact_zero, [a, b], &r.ray, t_max);
    }
    hits
}

/// Decides the lanes `redo` of a pair's `hits` again with the scalar watertight test.
/// Kept out of line, so that the common path stays small enough for the walk to inline
/// it.
#[cold]
#[inline(never)]
fn redo_pair(hits: &mut PairHits, mut redo: u32, pair: [&TrianglePacket; 2], ray: &Ray, t_max: f32) {
    let ray = &WatertightRay::new(ray);
    while redo != 0 {
        let lane = redo.trailing_zeros() as usize % 8;
        redo &= redo - 1;
        redo_lane(hits, lane, &pair[lane / 4].get(lane % 4), ray, t_max);
    }
}

/// Decides lane `lane` of `hits` again with the scalar watertight test of `triangle` and
/// `ray` below `t_max` (its double-precision path where an edge function is zero). Out of
/// line: it is rare, and inlined it would keep the tests that call it from being inlined.
#[cold]
#[inline(never)]
fn redo_lane(hits: &mut PairHits, lane: usize, triangle: &Triangle, ray: &WatertightRay, t_max: f32) {
    let lane = lane % 8;
    hits.mask &= !(1 << lane);
    if let Some(h) = triangle.intersect_watertight(ray, t_max) {
        hits.mask |= 1 << lane;
        (hits.t[lane], hits.u[lane], hits.v[lane]) = (h.t, h.u, h.v);
    }
}

/// The watertight test's arithmetic on eight lanes, each a ray (`origin`, `shear`, `t_min`
/// to `t_max`) and a triangle (`corners`), with the four-lane test's operations in its
/// order: the lanes hit, and the lanes whose edge function is exactly zero, which the
/// caller decides again with the scalar test. Origins and corners come with their axes in
/// the shear frame's order (`kx`, `ky`, `kz`), which all lanes share.
#[target_feature(enable = "avx")]
#[inline]
fn watertight8(
    origin: &[__m256; 3],
    shear: &[__m256; 3],
    t_min: __m256,
    corners: &[[__m256; 3]; 3],
    t_max: __m256,
) -> (PairHits, u32) {
    let (add, sub, mul) = (_mm256_add_ps, _mm256_sub_ps, _mm256_mul_ps);
    let [kx, ky, kz] = [0, 1, 2];
    let rel = |p: &[__m256; 3]| [0, 1, 2].map(|k| sub(p[k], origin[k]));
    let (va, vb, vc) = (rel(&corners[0]), rel(&corners[1]), rel(&corners[2]));
    let [sx, sy, sz] = *shear;
    let ax = sub(va[kx], mul(sx, va[kz]));
    let ay = sub(va[ky], mul(sy, va[kz]));
    let bx = sub(vb[kx], mul(sx, vb[kz]));
    let by = sub(vb[ky], mul(sy, vb[kz]));
    let cx = sub(vc[kx], mul(sx, vc[kz]));
    let cy = sub(vc[ky], mul(sy, vc[kz]));
    let eu = sub(mul(cx, by), mul(cy, bx));
    let ev = sub(mul(ax, cy), mul(ay, cx));
    let ew = sub(mul(bx, ay), mul(by, ax));
    let zero = _mm256_set1_ps(0.0);
    let (or, and) = (_mm256_or_ps, _mm256_and_ps);
    let eq = |x: __m256| _mm256_cmp_ps::<_CMP_EQ_OQ>(x, zero);
    let exact_zero = _mm256_movemask_ps(or(or(eq(eu), eq(ev)), eq(ew))) as u32;
    // Some edge function negative and some positive, read from the sign bits: in a lane
    // with no edge function zero (the others are decided again by the caller) a sign bit
    // says negative exactly, and a NaN's arbitrary sign is masked by `usable`.
    let mixed = _mm256_andnot_ps(and(and(eu, ev), ew), or(or(eu, ev), ew));
    let det = add(add(eu, ev), ew);
    let abs_det = _mm256_andnot_ps(_mm256_set1_ps(-0.0), det);
    let usable = and(
        _mm256_cmp_ps::<_CMP_NEQ_UQ>(det, zero),
        _mm256_cmp_ps::<_CMP_LT_OQ>(abs_det, _mm256_set1_ps(f32::INFINITY)),
    );
    let inv_det = _mm256_div_ps(_mm256_set1_ps(1.0), det);
    let t =
        mul(add(add(mul(eu, mul(sz, va[kz])), mul(ev, mul(sz, vb[kz]))), mul(ew, mul(sz, vc[kz]))), inv_det);
    let in_range = and(_mm256_cmp_ps::<_CMP_GE_OQ>(t, t_min), _mm256_cmp_ps::<_CMP_LT_OQ>(t, t_max));
    let mask = _mm256_movemask_ps(_mm256_andnot_ps(mixed, and(usable, in_range))) as u32;
    let hits = PairHits {
        mask,
        t: bytemuck::cast(t),
        u: bytemuck::cast(mul(ev, inv_det)),
        v: bytemuck::cast(mul(ew, inv_det)),
    };
    (hits, exact_zero)
}

/// [`LeafTest::leaf_of_rays`] for the watertight test, as [`leaf_of_rays`] does for
/// Möller–Trumbore, where the rays share the axis of their largest direction component
/// (coherent rays mostly do); `false` where they do not. A lane whose edge function is
/// exactly zero is decided by the scalar test with that ray's own frame, as its own test
/// decides it.
#[target_feature(enable = "avx")]
#[inline]
fn watertight_leaf_of_rays<const ANY: bool>(
    packet: &mut RaysOfPacket<'_, WatertightPacketRay8>,
    rays: u32,
    leaf: Leaf<'_>,
    reach: &mut [glam::Vec4; MAX_PACKET / 4],
    found: &mut [Option<(TriangleHit, usize, usize)>; MAX_PACKET],
) -> bool {
    let (lanes, all) = (packet.lanes, packet.rays);
    let first_ray = rays.trailing_zeros() as usize % MAX_PACKET;
    let frame = WatertightRay::new(&all[first_ray.min(all.len() - 1)]);
    let axes = frame.axes;
    let [kx, ky, kz] = axes.map(|k| k % 3);
    // Every ray of the test in the first ray's frame: `kz` its largest |direction|
    // component, by `WatertightRay::new`'s own rule in lanes (ties to the lower axis).
    // The sign of `d[kz]`, which swaps `kx` and `ky`, need not agree: the swap negates
    // every edge function and the determinant exactly, which leaves `t`, `u`, `v` and
    // the inside test's bits as they are.
    let zero = _mm256_set1_ps(0.0);
    let in_frame = |octet: usize| {
        let d = lanes.directions().map(|axis| octet_of(&axis, octet));
        let abs = d.map(|x| _mm256_andnot_ps(_mm256_set1_ps(-0.0), x));
        let ge = |a: usize, b: usize| _mm256_cmp_ps::<_CMP_GE_OQ>(abs[a], abs[b]);
        let x_largest = _mm256_and_ps(ge(0, 1), ge(0, 2));
        let y_largest = _mm256_andnot_ps(x_largest, ge(1, 2));
        let every = _mm256_cmp_ps::<_CMP_EQ_OQ>(zero, zero);
        let z_largest = _mm256_andnot_ps(_mm256_or_ps(x_largest, y_largest), every);
        let largest = [x_largest, y_largest, z_largest][kz];
        let active = (rays >> (8 * octet)) & 0xff;
        (_mm256_movemask_ps(largest) as u32 & active) == active
    };
    if !(0..MAX_PACKET / 8).all(|octet| (rays >> (8 * octet)) & 0xff == 0 || in_frame(octet)) {
        return false;
    }
    // Per group: origins, `t_min`, and the shear `(d[kx] / d[kz], d[ky] / d[kz], 1 / d[kz])`
    // as `WatertightRay::new` divides (a correctly rounded division gives the scalar bits).
    let group = |octet: usize| {
        let d = lanes.directions().map(|axis| octet_of(&axis, octet));
        let shear = [
            _mm256_div_ps(d[kx], d[kz]),
            _mm256_div_ps(d[ky], d[kz]),
            _mm256_div_ps(_mm256_set1_ps(1.0), d[kz]),
        ];
        let origins = lanes.origins();
        (axes.map(|k| octet_of(&origins[k % 3], octet)), shear, octet_of(lanes.t_mins(), octet))
    };
    let test = |octet: usize,
                g: &([__m256; 3], [__m256; 3], __m256),
                corners: &[[__m256; 3]; 3],
                t_max: &[f32; 8],
                triangle: &dyn Fn() -> Triangle| {
        let (origin, shear, t_min) = g;
        let (mut hits, exact_zero) = watertight8(origin, shear, *t_min, corners, bytemuck::cast(*t_max));
        let mut redo = exact_zero & (rays >> (8 * octet)) & 0xff;
        while redo != 0 {
            let i = redo.trailing_zeros() as usize % 8;
            redo &= redo - 1;
            let ray = &all[(8 * octet + i).min(all.len() - 1)];
            redo_lane(&mut hits, i, &triangle(), &WatertightRay::new(ray), t_max[i]);
        }
        hits
    };
    leaf_in_lanes::<ANY, _>(rays, leaf, axes, reach, found, group, test);
    true
}

/// A group of eight of a packet's rays (lanes `2 · octet` and `2 · octet + 1`, four each)
/// as one AVX register.
#[target_feature(enable = "avx")]
#[inline]
fn octet_of(axis: &[glam::Vec4; MAX_PACKET / 4], octet: usize) -> __m256 {
    let (lo, hi) = (axis[(2 * octet) % (MAX_PACKET / 4)], axis[(2 * octet + 1) % (MAX_PACKET / 4)]);
    _mm256_set_m128(bytemuck::cast::<_, __m128>(hi), bytemuck::cast::<_, __m128>(lo))
}

/// The one loop of both rays-in-lanes forms: for each group of eight rays with some of
/// `rays`, `group(octet)` prepares its lanes and `test` tests them against each of the
/// leaf's triangles in turn (its corners splatted, axis `axes[i]` as the `i`th; the
/// rays' reaches so far; `triangle` gives the triangle itself, for a scalar redo). A ray takes a hit only strictly below
/// what it has (with `ANY`, then reaches nothing more), so of equal distances it keeps
/// the first in leaf order; rays outside `rays` reach nothing, their lane test having
/// missed the leaf, and are left as they were.
#[target_feature(enable = "avx")]
#[inline]
fn leaf_in_lanes<const ANY: bool, G>(
    rays: u32,
    leaf: Leaf<'_>,
    axes: [usize; 3],
    reach: &mut [glam::Vec4; MAX_PACKET / 4],
    found: &mut [Option<(TriangleHit, usize, usize)>; MAX_PACKET],
    group: impl Fn(usize) -> G,
    test: impl Fn(usize, &G, &[[__m256; 3]; 3], &[f32; 8], &dyn Fn() -> Triangle) -> PairHits,
) {
    let Leaf { packets, first, count } = leaf;
    let count = count.min(packets.len() * 4);
    for octet in 0..MAX_PACKET / 8 {
        let active = (rays >> (8 * octet)) & 0xff;
        if active == 0 {
            continue;
        }
        let lanes = group(octet);
        let lane_of = |i: usize| ((2 * octet + i / 4) % (MAX_PACKET / 4), i % 4);
        let mut t_max = [f32::NEG_INFINITY; 8];
        for (i, t) in t_max.iter_mut().enumerate().filter(|(i, _)| active >> i & 1 == 1) {
            let (g, k) = lane_of(i);
            *t = reach[g][k];
        }
        for slot in 0..count {
            let (p, lane) = (&packets[slot / 4], slot % 4);
            let splat = |corner: &[glam::Vec4; 3]| axes.map(|k| _mm256_set1_ps(corner[k % 3][lane]));
            let corners = [splat(&p.v0), splat(&p.v1), splat(&p.v2)];
            let hits = test(octet, &lanes, &corners, &t_max, &|| p.get(lane));
            let mut bits = hits.mask & active;
            while bits != 0 {
                let i = bits.trailing_zeros() as usize % 8;
                bits &= bits - 1;
                found[(8 * octet + i) % MAX_PACKET] = Some((hits.lane(i), first + slot / 4, lane));
                t_max[i] = if ANY { f32::NEG_INFINITY } else { hits.t[i] };
            }
        }
        for (i, t) in t_max.iter().enumerate().filter(|(i, _)| active >> i & 1 == 1) {
            let (g, k) = lane_of(i);
            reach[g][k] = *t;
        }
    }
}

#[target_feature(enable = "avx")]
#[inline]
fn prepare(ray: &Ray) -> PacketRay8 {
    let (o, d) = (ray.origin, ray.direction());
    PacketRay8 {
        origin: [o.x, o.y, o.z].map(|v| _mm256_set1_ps(v)),
        direction: [d.x, d.y, d.z].map(|v| _mm256_set1_ps(v)),
        t_min: _mm256_set1_ps(ray.t_min),
        four: PacketRay::new(ray),
    }
}

/// The portable test's arithmetic on packets `a` (lanes 0-3) and `b` (lanes 4-7).
#[target_feature(enable = "avx")]
#[inline]
fn test_pair(r: &PacketRay8, a: &TrianglePacket, b: &TrianglePacket, t_max: f32) -> PairHits {
    let join = |lo: glam::Vec4, hi: glam::Vec4| {
        _mm256_set_m128(bytemuck::cast::<_, __m128>(hi), bytemuck::cast::<_, __m128>(lo))
    };
    let corners = |pa: &[glam::Vec4; 3], pb: &[glam::Vec4; 3]| [0, 1, 2].map(|k| join(pa[k], pb[k]));
    let triangles = [corners(&a.v0, &b.v0), corners(&a.v1, &b.v1), corners(&a.v2, &b.v2)];
    moller_trumbore8(&r.origin, &r.direction, r.t_min, &triangles, _mm256_set1_ps(t_max))
}

/// Möller–Trumbore on eight lanes, each a ray (`origin`, `direction`, `t_min` to
/// `t_max`) and a triangle (`corners`: per corner, per axis), with the portable test's
/// operations in its order (so the same bits): eight triangles against one ray splatted
/// across the lanes (a leaf's packets two at a time), or one triangle splatted against
/// eight rays (a packet's rays).
#[target_feature(enable = "avx")]
#[inline]
fn moller_trumbore8(
    origin: &[__m256; 3],
    direction: &[__m256; 3],
    t_min: __m256,
    corners: &[[__m256; 3]; 3],
    t_max: __m256,
) -> PairHits {
    let [dx, dy, dz] = *direction;
    let (add, sub, mul) = (_mm256_add_ps, _mm256_sub_ps, _mm256_mul_ps);
    let [v0, v1, v2] = corners;
    let [v0x, v0y, v0z] = *v0;
    // The edges as the scalar test computes them: `v1 - v0`, `v2 - v0`.
    let [e1x, e1y, e1z] = [0, 1, 2].map(|k| sub(v1[k], v0[k]));
    let [e2x, e2y, e2z] = [0, 1, 2].map(|k| sub(v2[k], v0[k]));
    let px = sub(mul(dy, e2z), mul(e2y, dz));
    let py = sub(mul(dz, e2x), mul(e2z, dx));
    let pz = sub(mul(dx, e2y), mul(e2x, dy));
    let det = add(add(mul(e1x, px), mul(e1y, py)), mul(e1z, pz));
    let one = _mm256_set1_ps(1.0);
    let inv_det = _mm256_div_ps(one, det);
    let sx = sub(origin[0], v0x);
    let sy = sub(origin[1], v0y);
    let sz = sub(origin[2], v0z);
    let u = mul(add(add(mul(sx, px), mul(sy, py)), mul(sz, pz)), inv_det);
    let qx = sub(mul(sy, e1z), mul(e1y, sz));
    let qy = sub(mul(sz, e1x), mul(e1z, sx));
    let qz = sub(mul(sx, e1y), mul(e1x, sy));
    let v = mul(add(add(mul(dx, qx), mul(dy, qy)), mul(dz, qz)), inv_det);
    let t = mul(add(add(mul(e2x, qx), mul(e2y, qy)), mul(e2z, qz)), inv_det);
    let zero = _mm256_set1_ps(0.0);
    let abs_det = _mm256_andnot_ps(_mm256_set1_ps(-0.0), det);
    let usable = _mm256_and_ps(
        _mm256_cmp_ps::<_CMP_NEQ_UQ>(det, zero),
        _mm256_cmp_ps::<_CMP_LT_OQ>(abs_det, _mm256_set1_ps(f32::INFINITY)),
    );
    let inside = _mm256_and_ps(
        _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(u, zero), _mm256_cmp_ps::<_CMP_LE_OQ>(u, one)),
        _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(v, zero), _mm256_cmp_ps::<_CMP_LE_OQ>(add(u, v), one)),
    );
    let in_range =
        _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(t, t_min), _mm256_cmp_ps::<_CMP_LT_OQ>(t, t_max));
    let mask = _mm256_movemask_ps(_mm256_and_ps(_mm256_and_ps(usable, inside), in_range)) as u32;
    PairHits { mask, t: bytemuck::cast(t), u: bytemuck::cast(u), v: bytemuck::cast(v) }
}

/// [`LeafTest::leaf_of_rays`] for Möller–Trumbore: the packet's rays eight to a test
/// (two groups of four joined), each triangle splatted across the lanes (see
/// [`leaf_in_lanes`]). Always `true`.
#[target_feature(enable = "avx")]
#[inline]
fn leaf_of_rays<const ANY: bool>(
    packet: &mut RaysOfPacket<'_, PacketRay8>,
    rays: u32,
    leaf: Leaf<'_>,
    reach: &mut [glam::Vec4; MAX_PACKET / 4],
    found: &mut [Option<(TriangleHit, usize, usize)>; MAX_PACKET],
) -> bool {
    let lanes = packet.lanes;
    let group = |octet: usize| {
        let origin = lanes.origins().map(|axis| octet_of(&axis, octet));
        let direction = lanes.directions().map(|axis| octet_of(&axis, octet));
        (origin, direction, octet_of(lanes.t_mins(), octet))
    };
    let test = |_: usize,
                g: &([__m256; 3], [__m256; 3], __m256),
                corners: &[[__m256; 3]; 3],
                t_max: &[f32; 8],
                _: &dyn Fn() -> Triangle| {
        let (origin, direction, t_min) = g;
        moller_trumbore8(origin, direction, *t_min, corners, bytemuck::cast(*t_max))
    };
    leaf_in_lanes::<ANY, _>(rays, leaf, [0, 1, 2], reach, found, group, test);
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::NoStats;
    use crate::bvh::PacketRays;
    use crate::bvh::QueryStats;
    use crate::packet::WatertightPacketRay;
    use crate::triangle::Triangle;
    use glam::Vec3;

    /// Leaves of one to five packets of random triangles (some lanes empty, some
    /// triangles repeated so that distances tie), rays aimed into them: the pairwise AVX
    /// test finds the portable test's hit, place and lane, lowers `t_max` to the same bits
    /// and counts the same candidates, for closest and any hits.
    #[test]
    fn pairs_answer_like_packets_one_by_one() {
        let Some(avx) = Avx::detect() else {
            eprintln!("skipped: this CPU has no AVX");
            return;
        };
        let mut rng = crate::generate::SplitMix64::new(21);
        let v = |rng: &mut crate::generate::SplitMix64| {
            Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0))
        };
        let mut hits = 0;
        for _ in 0..20_000 {
            let count = 1 + (rng.next_u64() % 5) as usize;
            let tris: Vec<Triangle> =
                (0..4 * count).map(|_| Triangle::new(v(&mut rng), v(&mut rng), v(&mut rng))).collect();
            let packets: Vec<TrianglePacket> = (0..count)
                .map(|p| {
                    let lane = |k: usize| {
                        let i = 4 * p + k;
                        // Every seventh slot empty, every fifth a copy of the first triangle.
                        (i % 7 != 6).then(|| if i % 5 == 4 { &tris[0] } else { &tris[i] })
                    };
                    TrianglePacket::new([lane(0), lane(1), lane(2), lane(3)])
                })
                .collect();
            let target = &tris[(rng.next_u64() % tris.len() as u64) as usize];
            let aim = (target.v0 + target.v1 + target.v2) / 3.0;
            let origin = v(&mut rng) * 3.0;
            let ray = Ray::with_range(origin, aim - origin, rng.range(0.0, 0.1), 1.0 + rng.range(0.0, 1.0));
            let t_max = ray.t_max * rng.range(0.5, 1.5);
            let (four, eight) = (PacketRay::new(&ray), PacketRay8::new(&ray, avx));
            let (mut want_stats, mut got_stats) = (QueryStats::default(), QueryStats::default());
            let (mut want_t, mut got_t) = (t_max, t_max);
            let want = four.leaf::<false, _>(&packets, &mut want_t, &mut want_stats);
            let got = eight.leaf::<false, _>(&packets, &mut got_t, &mut got_stats);
            let bits = |h: Option<(TriangleHit, usize, usize)>| {
                h.map(|(h, at, lane)| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), at, lane))
            };
            assert_eq!(bits(got), bits(want), "{ray:?}");
            assert_eq!(got_t.to_bits(), want_t.to_bits());
            assert_eq!(got_stats, want_stats);
            let (mut a, mut b) = (t_max, t_max);
            let any_want = four.leaf::<true, _>(&packets, &mut a, &mut NoStats);
            let any_got = eight.leaf::<true, _>(&packets, &mut b, &mut NoStats);
            assert_eq!(bits(any_got), bits(any_want), "{ray:?}");
            hits += want.is_some() as usize;
        }
        assert!(hits > 5_000, "{hits} hits: too few to mean anything");
    }

    /// A packet's rays in lanes against leaves of one or two packets (empty lanes, copies
    /// of one triangle so that distances tie, a leaf counting fewer triangles than its
    /// lanes), some rays left out, reaches of their own: every ray in the test gets what
    /// its own leaf test gets — hit, packet, lane and reach, bit for bit — and every other
    /// ray is left as it was, for closest and any hits.
    #[test]
    fn rays_in_lanes_answer_like_each_ray_alone() {
        check_rays_in_lanes(29, false, [leaf_of_rays::<false>, leaf_of_rays::<true>]);
    }

    /// The watertight test in lanes, as above, with corners and origins on a coarse grid
    /// half the time (edge functions of exactly zero, decided by each ray's scalar test),
    /// and packets whose rays do not share their frame's axes left to each ray.
    #[test]
    fn watertight_rays_in_lanes_answer_like_each_ray_alone() {
        check_rays_in_lanes(31, true, [watertight_leaf_of_rays::<false>, watertight_leaf_of_rays::<true>]);
    }

    /// A rays-in-lanes leaf test, for closest hits and for any hits: `true` where it
    /// tested in lanes.
    type LanesForm<P> = [for<'a, 'b> unsafe fn(
        &mut RaysOfPacket<'a, P>,
        u32,
        Leaf<'b>,
        &mut [glam::Vec4; MAX_PACKET / 4],
        &mut [Option<(TriangleHit, usize, usize)>; MAX_PACKET],
    ) -> bool; 2];

    /// Leaves and packets of rays for the rays-in-lanes tests (see them), `lanes_form`
    /// testing the chosen rays in lanes (or saying it did not); `grid` puts corners and
    /// origins on a grid for every other case.
    fn check_rays_in_lanes<P: LeafTest<Proof = Avx>>(seed: u64, grid: bool, lanes_form: LanesForm<P>) {
        let Some(avx) = Avx::detect() else {
            eprintln!("skipped: this CPU has no AVX");
            return;
        };
        let mut rng = crate::generate::SplitMix64::new(seed);
        let bits = |h: Option<(TriangleHit, usize, usize)>| {
            h.map(|(h, at, lane)| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), at, lane))
        };
        let (mut hits, mut in_lanes) = (0, 0);
        for case in 0..5_000 {
            let snap = grid && case % 2 == 0;
            let mut v = || {
                let p = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                if snap { (p * 4.0).round() * 0.25 } else { p }
            };
            let packet_count = 1 + case % 2;
            let tris: Vec<Triangle> = (0..4 * packet_count).map(|_| Triangle::new(v(), v(), v())).collect();
            let origin = v() * 3.0;
            let count = 4 * packet_count - (case / 2 % 3);
            let slot = |i: usize| (i % 7 != 6).then(|| if i % 3 == 2 { &tris[0] } else { &tris[i] });
            let packets_of = |upto: usize| -> Vec<TrianglePacket> {
                (0..packet_count)
                    .map(|p| {
                        TrianglePacket::new(
                            [0, 1, 2, 3].map(|k| slot(4 * p + k).filter(|_| 4 * p + k < upto)),
                        )
                    })
                    .collect()
            };
            // The leaf as stored, and as each ray's own test sees it: the slots past
            // `count` hold nothing.
            let (packets, own) = (packets_of(4 * packet_count), packets_of(count));
            // One case in four: rays from the middle along +z and -z alike (one frame
            // axis, both of its signs), which the watertight form must not share.
            let mixed = case % 4 == 1;
            let origin = if mixed { origin * 0.02 } else { origin };
            let rays: Vec<Ray> = (0..MAX_PACKET)
                .map(|k| {
                    if mixed {
                        let side = if k % 2 == 0 { 1.0 } else { -1.0 };
                        let d = Vec3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), side);
                        return Ray::with_range(origin, d, 0.0, 4.0);
                    }
                    let target = &tris[(rng.next_u64() % tris.len() as u64) as usize];
                    // On the grid, half the rays aim at an edge's midpoint.
                    let aim = if snap && k % 2 == 0 {
                        target.v0.lerp(target.v1, 0.5)
                    } else {
                        (target.v0 + target.v1 + target.v2) / 3.0
                            + Vec3::new(rng.range(-0.2, 0.2), rng.range(-0.2, 0.2), rng.range(-0.2, 0.2))
                    };
                    Ray::with_range(origin, aim - origin, rng.range(0.0, 0.1), 1.0 + rng.range(0.0, 2.0))
                })
                .collect();
            let lanes = PacketRays::<{ MAX_PACKET / 4 }>::new(&rays);
            let chosen = (rng.next_u64() as u32) | 1;
            let start: Vec<f32> = rays.iter().map(|r| r.t_max * rng.range(0.5, 1.5)).collect();
            for any in [false, true] {
                let mut reach = [glam::Vec4::ZERO; MAX_PACKET / 4];
                for (i, t) in start.iter().enumerate() {
                    reach[i / 4][i % 4] = *t;
                }
                let mut found = [None; MAX_PACKET];
                let mut packet = RaysOfPacket::<P>::new(&rays, &lanes, avx);
                let leaf = Leaf { packets: &packets, first: 7, count };
                // SAFETY: `avx` proves that this CPU runs AVX.
                let tested =
                    unsafe { lanes_form[any as usize](&mut packet, chosen, leaf, &mut reach, &mut found) };
                in_lanes += tested as usize;
                for (r, ray) in rays.iter().enumerate() {
                    let got_t = reach[r / 4][r % 4];
                    if !tested || chosen >> r & 1 == 0 {
                        assert_eq!(
                            (found[r], got_t.to_bits()),
                            (None, start[r].to_bits()),
                            "ray {r} left out"
                        );
                        continue;
                    }
                    let mut want_t = start[r];
                    let alone = P::new(ray, avx);
                    let want = if any {
                        alone.leaf::<true, _>(&own, &mut want_t, &mut NoStats)
                    } else {
                        alone.leaf::<false, _>(&own, &mut want_t, &mut NoStats)
                    };
                    let want = want.map(|(h, at, lane)| (h, 7 + at, lane));
                    assert_eq!(bits(found[r]), bits(want), "ray {r} (any {any}): {ray:?}");
                    let want_reach = if any && want.is_some() { f32::NEG_INFINITY } else { want_t };
                    assert_eq!(got_t.to_bits(), want_reach.to_bits(), "ray {r} reach");
                    hits += want.is_some() as usize;
                }
            }
        }
        assert!(in_lanes > 2_000, "{in_lanes} packets tested in lanes: too few");
        assert!(hits > 10_000, "{hits} hits: too few to mean anything");
    }

    /// The watertight pairs against the four-lane watertight test, as above, with corners
    /// on a coarse grid half the time (edge functions of exactly zero), and one case in
    /// six scaled down to 1e-20 (edge functions subnormal) or up to 1e19 (edge functions
    /// that overflow to infinity or NaN): the sign-bit test of mixed signs must answer as
    /// the comparisons do.
    #[test]
    fn watertight_pairs_answer_like_packets_one_by_one() {
        let Some(avx) = Avx::detect() else {
            eprintln!("skipped: this CPU has no AVX");
            return;
        };
        let mut rng = crate::generate::SplitMix64::new(23);
        let mut hits = 0;
        for i in 0..20_000 {
            let grid = i % 2 == 0;
            let scale = match i % 12 {
                1 => 1e-20,
                7 => 1e19,
                _ => 1.0,
            };
            let mut v = || {
                let p = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                scale * if grid { (p * 4.0).round() * 0.25 } else { p }
            };
            let count = 1 + i % 5;
            let tris: Vec<Triangle> = (0..4 * count).map(|_| Triangle::new(v(), v(), v())).collect();
            let packets: Vec<TrianglePacket> = (0..count)
                .map(|p| {
                    let lane = |k: usize| (k != 3 || p % 2 == 0).then(|| &tris[4 * p + k]);
                    TrianglePacket::new([lane(0), lane(1), lane(2), lane(3)])
                })
                .collect();
            let target = &tris[i % tris.len()];
            let aim =
                if grid { target.v0.lerp(target.v1, 0.5) } else { (target.v0 + target.v1 + target.v2) / 3.0 };
            let origin = v() * 3.0;
            let ray = Ray::with_range(origin, aim - origin, 0.0, 2.0);
            let four = <WatertightPacketRay<Avx> as LeafTest>::new(&ray, avx);
            let eight = WatertightPacketRay8::new(&ray, avx);
            let bits = |h: Option<(TriangleHit, usize, usize)>| {
                h.map(|(h, at, lane)| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), at, lane))
            };
            for any in [false, true] {
                let (mut a, mut b) = (2.0f32, 2.0f32);
                let (mut sa, mut sb) = (QueryStats::default(), QueryStats::default());
                let (want, got) = if any {
                    (
                        four.leaf::<true, _>(&packets, &mut a, &mut sa),
                        eight.leaf::<true, _>(&packets, &mut b, &mut sb),
                    )
                } else {
                    (
                        four.leaf::<false, _>(&packets, &mut a, &mut sa),
                        eight.leaf::<false, _>(&packets, &mut b, &mut sb),
                    )
                };
                assert_eq!(bits(got), bits(want), "{ray:?}");
                assert_eq!((a.to_bits(), sa), (b.to_bits(), sb));
                hits += want.is_some() as usize;
            }
        }
        assert!(hits > 5_000, "{hits} hits: too few to mean anything");
    }
}
