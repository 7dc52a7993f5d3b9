//! Four triangles in SIMD lanes, for the BLAS's wide ray walk: one ray test runs on all
//! four at once — Möller–Trumbore ([`PacketRay`]) or the watertight test
//! ([`WatertightPacketRay`]). Corners are stored as they are, in leaf order, so a leaf's
//! packets sit next to each other in memory and both tests read the same values.
//!
//! Each lane computes exactly what [`Triangle::intersect`] (or
//! [`Triangle::intersect_watertight`]) computes — the same operations in the same order on
//! the same `f32` values — so the packet test answers bit for bit like the scalar one,
//! and swapping one for the other changes no hit.

use crate::bvh::{MAX_PACKET, PacketRays, TraversalStats};
use crate::triangle::{Intersector, Triangle, TriangleHit, WatertightRay};
use crate::{Aabb3, Ray};
use glam::{BVec4A, Vec4};

/// What a lane with no triangle holds: NaN corners, whose determinant is NaN, so the lane
/// never hits.
pub(crate) const EMPTY_LANE: Triangle = Triangle::new(glam::Vec3::NAN, glam::Vec3::NAN, glam::Vec3::NAN);

/// Up to four triangles: per axis, their three corners in lanes (144 bytes). The edges
/// are computed by each test, as the scalar tests compute them: the watertight test needs
/// the corners themselves, so that triangles sharing an edge evaluate it from the same
/// values.
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(16))]
pub(crate) struct TrianglePacket {
    pub(crate) v0: [Vec4; 3],
    pub(crate) v1: [Vec4; 3],
    pub(crate) v2: [Vec4; 3],
}

/// A leaf as the packet walk tests it: its packets, the index of the first, and how many
/// triangles it holds (the slots after them are padding).
#[derive(Clone, Copy)]
pub(crate) struct Leaf<'a> {
    pub(crate) packets: &'a [TrianglePacket],
    pub(crate) first: usize,
    pub(crate) count: usize,
}

/// A ray prepared for testing a leaf's packets.
pub(crate) trait LeafTest {
    /// What making one needs: `()`, or a proof that the CPU has the instructions it uses.
    type Proof: Copy;
    /// The triangle test this is: a walk takes this leaf test only for a BLAS built with
    /// it.
    const INTERSECTOR: Intersector;
    /// Prepares `ray`.
    fn new(ray: &Ray, proof: Self::Proof) -> Self;
    /// Tests a leaf's packets as testing them one by one in order does: for a closest hit
    /// (`!ANY`), each packet's nearest hit below `t_max` lowers it and counts a candidate,
    /// and the last of those is returned; with `ANY`, the first hit lane of the first packet
    /// hit. The hit comes with its packet's place in `packets` and its lane.
    fn leaf<const ANY: bool, S: TraversalStats>(
        &self,
        packets: &[TrianglePacket],
        t_max: &mut f32,
        stats: &mut S,
    ) -> Option<(TriangleHit, usize, usize)>;

    /// The rays of a packet (`rays`, bits of `packet`'s rays) against one leaf at once,
    /// rays in SIMD lanes and the leaf's triangles one after the other: each ray that its
    /// own [`LeafTest::leaf`] would give a hit below its reach in `reach` gets that hit,
    /// bit for bit, in `found` (with its packet's index and its lane), and `reach` lowered
    /// to it (to `-∞` with `ANY`). Returns `false`, doing nothing, where this test has no
    /// such form or the rays are too few for it to gain: the walk then tests the rays one
    /// by one.
    #[inline(always)]
    fn leaf_of_rays<const ANY: bool>(
        _packet: &mut RaysOfPacket<'_, Self>,
        _rays: u32,
        _leaf: Leaf<'_>,
        _reach: &mut [Vec4; MAX_PACKET / 4],
        _found: &mut [Option<(TriangleHit, usize, usize)>; MAX_PACKET],
    ) -> bool
    where
        Self: Sized,
    {
        false
    }
}

/// A packet's rays as its walk tests leaves with them: as given, in lanes, and each
/// ray's leaf test `P`, prepared when the ray first needs it (many rays of a packet
/// carried into an instance reach no leaf).
pub(crate) struct RaysOfPacket<'a, P: LeafTest> {
    pub(crate) rays: &'a [Ray],
    pub(crate) lanes: &'a PacketRays<{ MAX_PACKET / 4 }>,
    pub(crate) proof: P::Proof,
    prepared: [Option<P>; MAX_PACKET],
}

impl<'a, P: LeafTest> RaysOfPacket<'a, P> {
    /// The packet of `rays` (at most [`MAX_PACKET`], at least one), `lanes` holding them.
    #[inline(always)]
    pub(crate) fn new(rays: &'a [Ray], lanes: &'a PacketRays<{ MAX_PACKET / 4 }>, proof: P::Proof) -> Self {
        Self { rays, lanes, proof, prepared: std::array::from_fn(|_| None) }
    }

    /// Ray `r`'s leaf test (the last ray's past the packet's end).
    #[inline(always)]
    pub(crate) fn prepared(&mut self, r: usize) -> &P {
        let (rays, proof) = (self.rays, self.proof);
        self.prepared[r % MAX_PACKET].get_or_insert_with(|| P::new(&rays[r.min(rays.len() - 1)], proof))
    }
}

impl LeafTest for PacketRay {
    type Proof = ();
    const INTERSECTOR: Intersector = Intersector::MollerTrumbore;

    #[inline(always)]
    fn new(ray: &Ray, _: ()) -> Self {
        PacketRay::new(ray)
    }

    #[inline(always)]
    fn leaf<const ANY: bool, S: TraversalStats>(
        &self,
        packets: &[TrianglePacket],
        t_max: &mut f32,
        stats: &mut S,
    ) -> Option<(TriangleHit, usize, usize)> {
        leaf_by_packets::<ANY, S>(packets, t_max, stats, |p, t_max| self.test(p, t_max))
    }
}

/// A leaf's packets one after the other, by `test`, as [`LeafTest::leaf`] says.
#[inline(always)]
fn leaf_by_packets<const ANY: bool, S: TraversalStats>(
    packets: &[TrianglePacket],
    t_max: &mut f32,
    stats: &mut S,
    test: impl Fn(&TrianglePacket, f32) -> PacketHits,
) -> Option<(TriangleHit, usize, usize)> {
    let mut found = None;
    for (at, packet) in packets.iter().enumerate() {
        let hits = test(packet, *t_max);
        if let Some(lane) = if ANY { hits.first() } else { hits.nearest() } {
            stats.candidate();
            let hit = hits.lane(lane);
            if ANY {
                return Some((hit, at, lane));
            }
            *t_max = hit.t;
            found = Some((hit, at, lane));
        }
    }
    found
}

/// A ray prepared for the watertight test ([`Triangle::intersect_watertight`]) of four
/// triangles at once: its shear frame splatted across lanes. `P` is the proof type of the
/// walk it serves (the test itself is portable).
pub(crate) struct WatertightPacketRay<P = ()> {
    /// The origin's coordinates in the frame's order (`kx`, `ky`, `kz`).
    origin: [Vec4; 3],
    axes: [usize; 3],
    shear: [Vec4; 3],
    t_min: Vec4,
    prepared: WatertightRay,
    proof: std::marker::PhantomData<P>,
}

impl<P: Copy> LeafTest for WatertightPacketRay<P> {
    type Proof = P;
    const INTERSECTOR: Intersector = Intersector::Watertight;

    #[inline(always)]
    fn new(ray: &Ray, _: P) -> Self {
        let prepared = WatertightRay::new(ray);
        let (o, s) = (prepared.origin.to_array(), prepared.shear);
        Self {
            origin: prepared.axes.map(|k| Vec4::splat(o[k % 3])),
            axes: prepared.axes,
            shear: [Vec4::splat(s.x), Vec4::splat(s.y), Vec4::splat(s.z)],
            t_min: Vec4::splat(prepared.t_min),
            prepared,
            proof: std::marker::PhantomData,
        }
    }

    #[inline(always)]
    fn leaf<const ANY: bool, S: TraversalStats>(
        &self,
        packets: &[TrianglePacket],
        t_max: &mut f32,
        stats: &mut S,
    ) -> Option<(TriangleHit, usize, usize)> {
        leaf_by_packets::<ANY, S>(packets, t_max, stats, |p, t_max| self.test(p, t_max))
    }
}

impl<P> WatertightPacketRay<P> {
    /// The watertight test on the four lanes for `t_min <= t < t_max`, each lane the
    /// scalar test's operations in its order; a lane whose edge function is exactly zero
    /// is decided again by the scalar test (in double precision, as it does).
    #[inline(always)]
    pub(crate) fn test(&self, p: &TrianglePacket, t_max: f32) -> PacketHits {
        // Each axis read where the frame puts it (an index into memory, not into
        // registers); the origin is stored in that order.
        let frame = self.axes.map(|k| k % 3);
        let rel = |v: &[Vec4; 3]| [0, 1, 2].map(|i| v[frame[i]] - self.origin[i]);
        let (a, b, c) = (rel(&p.v0), rel(&p.v1), rel(&p.v2));
        let [kx, ky, kz] = [0, 1, 2];
        let [sx, sy, sz] = self.shear;
        let ax = a[kx] - sx * a[kz];
        let ay = a[ky] - sy * a[kz];
        let bx = b[kx] - sx * b[kz];
        let by = b[ky] - sy * b[kz];
        let cx = c[kx] - sx * c[kz];
        let cy = c[ky] - sy * c[kz];
        let eu = cx * by - cy * bx;
        let ev = ax * cy - ay * cx;
        let ew = bx * ay - by * ax;
        let zero = Vec4::ZERO;
        let exact_zero = (eu.cmpeq(zero) | ev.cmpeq(zero) | ew.cmpeq(zero)).bitmask();
        let negative = eu.cmplt(zero) | ev.cmplt(zero) | ew.cmplt(zero);
        let positive = eu.cmpgt(zero) | ev.cmpgt(zero) | ew.cmpgt(zero);
        let det = eu + ev + ew;
        let usable = det.cmpne(zero) & det.abs().cmplt(Vec4::INFINITY);
        let inv_det = Vec4::ONE / det;
        let t = (eu * (sz * a[kz]) + ev * (sz * b[kz]) + ew * (sz * c[kz])) * inv_det;
        let in_range = t.cmpge(self.t_min) & t.cmplt(Vec4::splat(t_max));
        let mut hits = PacketHits {
            mask: (!(negative & positive) & usable & in_range).bitmask(),
            t,
            u: ev * inv_det,
            v: ew * inv_det,
        };
        // Rare: an edge through the ray, or a rounding artefact; the scalar test's own
        // double-precision decision, lane by lane.
        if exact_zero != 0 {
            self.redo(&mut hits, exact_zero, p, t_max);
        }
        hits
    }

    /// Decides the lanes `redo` of `hits` again with the scalar test. Out of line: it is
    /// rare, and inlined it would keep the test from being inlined into the walk.
    #[cold]
    #[inline(never)]
    fn redo(&self, hits: &mut PacketHits, mut redo: u32, p: &TrianglePacket, t_max: f32) {
        while redo != 0 {
            let lane = redo.trailing_zeros() as usize % 4;
            redo &= redo - 1;
            let tri = Triangle::new(
                glam::Vec3::new(p.v0[0][lane], p.v0[1][lane], p.v0[2][lane]),
                glam::Vec3::new(p.v1[0][lane], p.v1[1][lane], p.v1[2][lane]),
                glam::Vec3::new(p.v2[0][lane], p.v2[1][lane], p.v2[2][lane]),
            );
            hits.mask &= !(1 << lane);
            if let Some(h) = tri.intersect_watertight(&self.prepared, t_max) {
                hits.mask |= 1 << lane;
                hits.t[lane] = h.t;
                hits.u[lane] = h.u;
                hits.v[lane] = h.v;
            }
        }
    }
}

/// Bit for bit, so that packets with empty (NaN) lanes equal their copies.
impl PartialEq for TrianglePacket {
    fn eq(&self, other: &Self) -> bool {
        let bits =
            |p: &Self| [p.v0, p.v1, p.v2].map(|axes| axes.map(|lanes| lanes.to_array().map(f32::to_bits)));
        bits(self) == bits(other)
    }
}

impl TrianglePacket {
    /// A packet of the given triangles; lanes without one (`None`) never hit.
    pub(crate) fn new(lanes: [Option<&Triangle>; 4]) -> Self {
        let mut p = Self { v0: [Vec4::ZERO; 3], v1: [Vec4::ZERO; 3], v2: [Vec4::ZERO; 3] };
        for (lane, t) in lanes.iter().enumerate() {
            p.set(lane, t.unwrap_or(&EMPTY_LANE));
        }
        p
    }

    /// Puts `t` in `lane`.
    pub(crate) fn set(&mut self, lane: usize, t: &Triangle) {
        for axis in 0..3 {
            self.v0[axis][lane] = t.v0[axis];
            self.v1[axis][lane] = t.v1[axis];
            self.v2[axis][lane] = t.v2[axis];
        }
    }

    /// The triangle in `lane`, its corners exactly as [`Self::set`] stored them.
    #[inline]
    pub(crate) fn get(&self, lane: usize) -> Triangle {
        let corner = |v: &[Vec4; 3]| glam::Vec3::new(v[0][lane], v[1][lane], v[2][lane]);
        Triangle::new(corner(&self.v0), corner(&self.v1), corner(&self.v2))
    }

    /// Per lane, [`Triangle::is_usable`] of its triangle, computed for the four together:
    /// a loaded file's packets are checked with it. Most triangles are far from
    /// degenerate, and [`Self::clearly_not_degenerate`] shows that in `f32` on all four
    /// lanes in a few instructions; only a packet with a lane it cannot settle runs the
    /// exact test (in `f64`) of [`Triangle::is_degenerate`].
    pub(crate) fn usable_lanes(&self) -> [bool; 4] {
        // In range: every coordinate finite and within the limit (NaN fails the test).
        let limit = Vec4::splat(Triangle::MAX_COORDINATE);
        let mut in_range = BVec4A::splat(true);
        for v in [&self.v0, &self.v1, &self.v2] {
            for axis in v {
                in_range &= axis.abs().cmple(limit);
            }
        }
        let (in_range, clear) = (in_range.bitmask(), self.clearly_not_degenerate().bitmask());
        if in_range & !clear == 0 {
            return std::array::from_fn(|lane| in_range & (1 << lane) != 0);
        }
        // The packet is its corners per axis per lane: `[[[f32; 4]; 3]; 3]`, as stored.
        let degenerate: [bool; 4] = crate::triangle::degenerate_lanes(bytemuck::cast_ref(self));
        std::array::from_fn(|lane| in_range & (1 << lane) != 0 && !degenerate[lane])
    }

    /// Lanes that [`Triangle::is_degenerate`] certainly calls not degenerate, found in `f32`
    /// (lanes it leaves out may be either). That test asks whether `|e1 × e2| > T`, with
    /// `T = 32 u M L` (`u = 2⁻²⁴`, `M` the largest coordinate's magnitude, `L` the longest
    /// edge). In `f32`, each cross-product component is off by at most `4u` times
    /// `|e1| |e2| ≤ L²` (two rounded edges, a rounded product, a rounded difference), the
    /// vector by `√3 · 4u L² < 7u L²`; and `L ≤ 2√3 M`, so that error is below `0.75 T`. A
    /// computed `|e1 × e2|² > 4 T²` therefore puts the exact length above `1.25 T`. The
    /// bound holds only without overflow or underflow: a lane whose values are not all
    /// finite, or whose `T²` is not a normal number, is left to the exact test.
    #[inline]
    fn clearly_not_degenerate(&self) -> BVec4A {
        let sub = |a: &[Vec4; 3], b: &[Vec4; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let (e1, e2, e3) = (sub(&self.v1, &self.v0), sub(&self.v2, &self.v0), sub(&self.v2, &self.v1));
        let cross =
            [e1[1] * e2[2] - e2[1] * e1[2], e1[2] * e2[0] - e2[2] * e1[0], e1[0] * e2[1] - e2[0] * e1[1]];
        let length2 = |v: &[Vec4; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        let area2 = length2(&cross);
        let longest2 = length2(&e1).max(length2(&e2)).max(length2(&e3));
        let mut magnitude = Vec4::ZERO;
        for v in [&self.v0, &self.v1, &self.v2] {
            for axis in v {
                magnitude = magnitude.max(axis.abs());
            }
        }
        let t = magnitude * (16.0 * f32::EPSILON);
        let threshold2 = t * t * longest2;
        area2.cmplt(Vec4::INFINITY)
            & threshold2.cmpge(Vec4::splat(f32::MIN_POSITIVE))
            & area2.cmpgt(threshold2 * 4.0)
    }

    /// Lanes whose triangle's bounds `outer` [holds](crate::bvh::holds) (bit `k` for lane
    /// `k`), for the four at once: inside it, or a box no test passes (empty, NaN or
    /// infinite).
    pub(crate) fn lanes_held_by(&self, outer: &Aabb3) -> u32 {
        let mut valid = BVec4A::splat(true);
        let mut inside = BVec4A::splat(true);
        let limit = Vec4::splat(f32::MAX);
        for axis in 0..3 {
            let (a, b, c) = (self.v0[axis], self.v1[axis], self.v2[axis]);
            let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
            valid &= lo.cmple(hi) & lo.abs().cmple(limit) & hi.abs().cmple(limit);
            inside &= lo.cmpge(Vec4::splat(outer.min[axis])) & hi.cmple(Vec4::splat(outer.max[axis]));
        }
        (!valid | inside).bitmask()
    }

    /// Whether `lane` holds [`EMPTY_LANE`], bit for bit: a padding lane that no ray can hit.
    pub(crate) fn is_empty_lane(&self, lane: usize) -> bool {
        let nan = EMPTY_LANE.v0.x.to_bits();
        [&self.v0, &self.v1, &self.v2].iter().all(|v| v.iter().all(|axis| axis[lane].to_bits() == nan))
    }

    /// The edges `v1 - v0` and `v2 - v0`, per axis, as [`Triangle::intersect`] computes
    /// them.
    #[inline(always)]
    pub(crate) fn edges(&self) -> ([Vec4; 3], [Vec4; 3]) {
        let e = |v: &[Vec4; 3]| [v[0] - self.v0[0], v[1] - self.v0[1], v[2] - self.v0[2]];
        (e(&self.v1), e(&self.v2))
    }
}

/// A ray splatted across lanes for [`TrianglePacket`] tests.
pub(crate) struct PacketRay {
    origin: [Vec4; 3],
    direction: [Vec4; 3],
    t_min: Vec4,
}

impl PacketRay {
    #[inline(always)]
    pub(crate) fn new(ray: &Ray) -> Self {
        let (o, d) = (ray.origin, ray.direction());
        Self {
            origin: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            direction: [Vec4::splat(d.x), Vec4::splat(d.y), Vec4::splat(d.z)],
            t_min: Vec4::splat(ray.t_min),
        }
    }

    /// Möller–Trumbore on the four lanes for `t_min <= t < t_max`: the lanes hit (as a
    /// bitmask) and their `t`, `u`, `v`.
    #[inline(always)]
    pub(crate) fn test(&self, p: &TrianglePacket, t_max: f32) -> PacketHits {
        let [dx, dy, dz] = self.direction;
        let ([e1x, e1y, e1z], [e2x, e2y, e2z]) = p.edges();
        // p = d × e2, det = e1 · p, written as glam's `Vec3::cross` and `Vec3::dot` are.
        let px = dy * e2z - e2y * dz;
        let py = dz * e2x - e2z * dx;
        let pz = dx * e2y - e2x * dy;
        let det = e1x * px + e1y * py + e1z * pz;
        let inv_det = Vec4::ONE / det;
        let sx = self.origin[0] - p.v0[0];
        let sy = self.origin[1] - p.v0[1];
        let sz = self.origin[2] - p.v0[2];
        let u = (sx * px + sy * py + sz * pz) * inv_det;
        // q = s × e1.
        let qx = sy * e1z - e1y * sz;
        let qy = sz * e1x - e1z * sx;
        let qz = sx * e1y - e1x * sy;
        let v = (dx * qx + dy * qy + dz * qz) * inv_det;
        let t = (e2x * qx + e2y * qy + e2z * qz) * inv_det;
        // Every comparison is false on NaN, as the scalar test's are.
        let usable: BVec4A = det.cmpne(Vec4::ZERO) & det.abs().cmplt(Vec4::INFINITY);
        let inside =
            u.cmpge(Vec4::ZERO) & u.cmple(Vec4::ONE) & v.cmpge(Vec4::ZERO) & (u + v).cmple(Vec4::ONE);
        let in_range = t.cmpge(self.t_min) & t.cmplt(Vec4::splat(t_max));
        PacketHits { mask: (usable & inside & in_range).bitmask(), t, u, v }
    }
}

/// The lanes of a packet a ray hits.
pub(crate) struct PacketHits {
    /// Bit `k` set: lane `k` is hit.
    pub(crate) mask: u32,
    pub(crate) t: Vec4,
    pub(crate) u: Vec4,
    pub(crate) v: Vec4,
}

impl PacketHits {
    /// The hit in `lane`.
    #[inline(always)]
    pub(crate) fn lane(&self, lane: usize) -> TriangleHit {
        TriangleHit { t: self.t[lane], u: self.u[lane], v: self.v[lane] }
    }

    /// The lowest hit lane, or `None`.
    #[inline(always)]
    pub(crate) fn first(&self) -> Option<usize> {
        (self.mask != 0).then(|| self.mask.trailing_zeros() as usize)
    }

    /// The nearest hit lane, the lowest among equal `t` (what testing the lanes one by one
    /// with a shrinking `t_max` keeps), or `None`.
    #[inline(always)]
    pub(crate) fn nearest(&self) -> Option<usize> {
        let mut bits = self.mask;
        let mut best: Option<usize> = None;
        while bits != 0 {
            let lane = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            if best.is_none_or(|b| self.t[lane] < self.t[b]) {
                best = Some(lane);
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn lcg(state: &mut u64) -> f32 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    /// Random triangles and rays aimed at a point of one of them (a third of them at an
    /// edge or a corner, where rounding decides); with `grid`, corners and origins on a
    /// coarse grid, so that edges through the ray's shear axis give exact zeros.
    fn check_lanes(
        grid: bool,
        packet_test: impl Fn(&Ray, &TrianglePacket, f32) -> PacketHits,
        scalar: impl Fn(&Triangle, &Ray, f32) -> Option<TriangleHit>,
    ) -> usize {
        let mut s = 7u64;
        let v = |s: &mut u64| {
            let p = Vec3::new(lcg(s), lcg(s), lcg(s));
            if grid { (p * 4.0).round() * 0.25 } else { p }
        };
        let mut hits = 0;
        for _ in 0..20_000 {
            let tris: Vec<Triangle> =
                (0..4).map(|_| Triangle::new(v(&mut s), v(&mut s), v(&mut s))).collect();
            let packet = TrianglePacket::new([Some(&tris[0]), Some(&tris[1]), Some(&tris[2]), None]);
            let target = &tris[(lcg(&mut s).abs() * 2.99) as usize];
            let (mut a, mut b) = (lcg(&mut s).abs(), lcg(&mut s).abs());
            match (lcg(&mut s) * 3.0) as i32 {
                1 => a = 0.0,
                2 => (a, b) = (1.0 - b, b),
                _ => {}
            }
            let aim = target.v0 + (target.v1 - target.v0) * a * (1.0 - b) + (target.v2 - target.v0) * b;
            let origin = v(&mut s) * 2.0;
            let ray = Ray::with_range(origin, aim - origin, lcg(&mut s).abs() * 0.1, 1.0 + lcg(&mut s).abs());
            let t_max = ray.t_max * (0.5 + lcg(&mut s).abs());
            let got = packet_test(&ray, &packet, t_max);
            for (lane, tri) in tris.iter().enumerate().take(3) {
                let want = scalar(tri, &ray, t_max);
                let lane_hit = (got.mask >> lane) & 1 == 1;
                assert_eq!(lane_hit, want.is_some(), "lane {lane}: {tri:?} {ray:?}");
                if let Some(w) = want {
                    hits += 1;
                    let g = got.lane(lane);
                    assert_eq!(
                        (g.t.to_bits(), g.u.to_bits(), g.v.to_bits()),
                        (w.t.to_bits(), w.u.to_bits(), w.v.to_bits())
                    );
                }
            }
            assert_eq!(got.mask & 0b1000, 0, "an empty lane hit");
        }
        hits
    }

    /// Every lane answers bit for bit like `Triangle::intersect`, hits and misses.
    #[test]
    fn lanes_answer_exactly_like_the_scalar_test() {
        for grid in [false, true] {
            let hits =
                check_lanes(grid, |r, p, t| PacketRay::new(r).test(p, t), |tri, r, t| tri.intersect(r, t));
            assert!(hits > 5_000, "too few hits to mean anything: {hits}");
        }
    }

    /// Every lane answers bit for bit like `Triangle::intersect_watertight`, hits and
    /// misses, exact-zero edges (decided in double precision) included.
    #[test]
    fn watertight_lanes_answer_exactly_like_the_scalar_test() {
        for grid in [false, true] {
            let hits = check_lanes(
                grid,
                |r, p, t| <WatertightPacketRay as LeafTest>::new(r, ()).test(p, t),
                |tri, r, t| tri.intersect_watertight(&WatertightRay::new(r), t),
            );
            assert!(hits > 5_000, "too few hits to mean anything: {hits}");
        }
    }

    #[test]
    fn nearest_keeps_the_lowest_lane_among_equal_distances() {
        let quad =
            Triangle::new(Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
        let far = Triangle::new(quad.v0 - Vec3::Z, quad.v1 - Vec3::Z, quad.v2 - Vec3::Z);
        let packet = TrianglePacket::new([Some(&far), Some(&quad), Some(&quad), Some(&far)]);
        let ray = Ray::new(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z);
        let hits = PacketRay::new(&ray).test(&packet, f32::INFINITY);
        assert_eq!(hits.mask, 0b1111);
        assert_eq!(hits.nearest(), Some(1));
        assert_eq!(hits.lane(1).t, 5.0);
        assert_eq!(PacketRay::new(&ray).test(&packet, 5.5).mask, 0b0110);
        assert_eq!(PacketRay::new(&ray).test(&packet, 5.0).mask, 0);
    }

    /// Triangles for the loader's lane checks: ordinary ones at many scales, slivers whose
    /// height lies within a factor of ten of the degeneracy threshold (where the fast test
    /// must step aside), repeated corners, coordinates near the range limit and past it,
    /// infinities and NaNs.
    fn lane_triangle() -> impl proptest::strategy::Strategy<Value = Triangle> {
        use proptest::prelude::*;
        let p = || (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z));
        let scale = prop_oneof![
            Just(1e-30f32),
            Just(1e-19),
            Just(1e-6),
            Just(1.0),
            Just(1e6),
            Just(1e19),
            Just(Triangle::MAX_COORDINATE),
            Just(Triangle::MAX_COORDINATE * 2.0)
        ];
        let odd = prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY), Just(f32::MAX)];
        prop_oneof![
            3 => (p(), p(), p(), scale.clone()).prop_map(|(a, b, c, s)| Triangle::new(a * s, b * s, c * s)),
            3 => (p(), p(), 0.0f32..1.0, p(), 0.1f32..10.0, scale.clone()).prop_map(|(a, b, f, n, k, s)| {
                let (a, b) = (a * s, b * s);
                let magnitude = a.abs().max(b.abs()).max_element();
                let height = k * 16.0 * f32::EPSILON * magnitude;
                Triangle::new(a, b, a.lerp(b, f) + n.normalize_or(Vec3::Z) * height)
            }),
            1 => (p(), p(), scale).prop_map(|(a, b, s)| Triangle::new(a * s, b * s, a * s)),
            1 => (p(), p(), p(), odd, 0usize..9).prop_map(|(a, b, c, x, at)| {
                let mut t = Triangle::new(a, b, c);
                bytemuck::cast_mut::<Triangle, [f32; 9]>(&mut t)[at] = x;
                t
            }),
            1 => Just(EMPTY_LANE),
        ]
    }

    proptest::proptest! {
        /// The loader's four-lane usability test answers as `Triangle::is_usable` does,
        /// lane by lane, at the threshold too: its `f32` shortcut never accepts a
        /// triangle the exact test calls degenerate.
        #[test]
        fn usable_lanes_agree_with_the_scalar_test(tris in proptest::array::uniform4(lane_triangle())) {
            let packet = TrianglePacket::new(tris.each_ref().map(Some));
            let usable = packet.usable_lanes();
            let clear = packet.clearly_not_degenerate().bitmask();
            for (lane, t) in tris.iter().enumerate() {
                let got = packet.get(lane);
                proptest::prop_assert_eq!(bytemuck::bytes_of(&got), bytemuck::bytes_of(t));
                proptest::prop_assert_eq!(usable[lane], t.is_usable(), "lane {}: {:?}", lane, t);
                if clear & (1 << lane) != 0 {
                    proptest::prop_assert!(!t.is_degenerate(), "lane {}: {:?}", lane, t);
                }
            }
        }

        /// The four-lane containment test answers as `holds` does for every lane a loaded
        /// packet may keep: usable triangles and the empty lane.
        #[test]
        fn lanes_held_by_agrees_with_holds(
            tris in proptest::array::uniform4(lane_triangle()),
            a in (-2.0f32..2.0, -2.0f32..2.0, -2.0f32..2.0),
            b in (-2.0f32..2.0, -2.0f32..2.0, -2.0f32..2.0),
            s in proptest::prop_oneof![proptest::strategy::Just(1e-6f32), proptest::strategy::Just(1.0), proptest::strategy::Just(1e6)],
        ) {
            let outer = Aabb3::from_segment(Vec3::from(a) * s, Vec3::from(b) * s);
            let packet = TrianglePacket::new(tris.each_ref().map(Some));
            let held = packet.lanes_held_by(&outer);
            for (lane, t) in tris.iter().enumerate() {
                if t.is_usable() || packet.is_empty_lane(lane) {
                    proptest::prop_assert_eq!(held & (1 << lane) != 0, crate::bvh::holds(&outer, &t.bounds()));
                }
            }
        }
    }

    /// The lane kernel behind `is_degenerate` computes what the same test written with
    /// glam's double-precision vectors computes, on ordinary triangles and slivers.
    #[test]
    fn the_degeneracy_kernel_is_the_vector_formula() {
        let reference = |t: &Triangle| {
            let (a, b, c) = (t.v0.as_dvec3(), t.v1.as_dvec3(), t.v2.as_dvec3());
            let (e1, e2, e3) = (b - a, c - a, c - b);
            let area2 = e1.cross(e2).length_squared();
            let longest2 = e1.length_squared().max(e2.length_squared()).max(e3.length_squared());
            let magnitude = a.abs().max(b.abs()).max(c.abs()).max_element();
            let min_height = 16.0 * f32::EPSILON as f64 * magnitude;
            area2.partial_cmp(&(min_height * min_height * longest2)) != Some(std::cmp::Ordering::Greater)
        };
        let mut rng = crate::generate::SplitMix64::new(5);
        let (mut degenerate, mut not) = (0, 0);
        for _ in 0..100_000 {
            let mut p = || Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            let (a, b, n) = (p(), p(), p());
            let height = rng.range(0.0, 40.0) * f32::EPSILON * a.abs().max(b.abs()).max_element();
            let t = Triangle::new(a, b, a.lerp(b, 0.5) + n.normalize_or(Vec3::Z) * height);
            assert_eq!(t.is_degenerate(), reference(&t), "{t:?}");
            if reference(&t) { degenerate += 1 } else { not += 1 }
        }
        assert!(degenerate > 1000 && not > 1000, "{degenerate} degenerate, {not} not");
    }
}
