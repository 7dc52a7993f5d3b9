//! Four triangles in SIMD lanes, for the BLAS's wide ray walk: one ray test runs on all
//! four at once — Möller–Trumbore ([`PacketRay`]) or the watertight test
//! ([`WatertightPacketRay`]). Corners are stored as they are, in leaf order, so a leaf's
//! packets sit next to each other in memory and both tests read the same values.
//!
//! Each lane computes exactly what [`Triangle::intersect`] (or
//! [`Triangle::intersect_watertight`]) computes — the same operations in the same order on
//! the same `f32` values — so the packet test answers bit for bit like the scalar one,
//! and swapping one for the other changes no hit.

use crate::Ray;
use crate::bvh::TraversalStats;
use crate::triangle::{Intersector, Triangle, TriangleHit, WatertightRay};
use glam::{BVec4A, Vec4};

/// What a lane with no triangle holds: NaN corners, whose determinant is NaN, so the lane
/// never hits.
const EMPTY_LANE: Triangle = Triangle::new(glam::Vec3::NAN, glam::Vec3::NAN, glam::Vec3::NAN);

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
    origin: [Vec4; 3],
    axes: [usize; 3],
    shear: [Vec4; 3],
    t_min: Vec4,
    pub(crate) prepared: WatertightRay,
    proof: std::marker::PhantomData<P>,
}

impl<P: Copy> LeafTest for WatertightPacketRay<P> {
    type Proof = P;
    const INTERSECTOR: Intersector = Intersector::Watertight;

    #[inline(always)]
    fn new(ray: &Ray, _: P) -> Self {
        let prepared = WatertightRay::new(ray);
        let o = prepared.origin;
        let s = prepared.shear;
        Self {
            origin: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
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
        let [kx, ky, kz] = self.axes.map(|k| k % 3);
        let rel = |v: &[Vec4; 3]| [v[0] - self.origin[0], v[1] - self.origin[1], v[2] - self.origin[2]];
        let (a, b, c) = (rel(&p.v0), rel(&p.v1), rel(&p.v2));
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
        let mut redo = exact_zero;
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
        hits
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
}
