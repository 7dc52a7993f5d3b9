//! Coherent rays walked together: a packet of rays that leave from about one place in
//! about one direction (a camera's tile of pixels) shares one walk of the wide tree.
//! Inner nodes are tested once for the whole packet, against the interval that bounds
//! every ray's slab test (a [`Frustum`]); only the leaf lanes the frustum reaches are
//! tested ray by ray — all the packet's rays in SIMD lanes against the one box, with the
//! single ray's own lane test — just before those rays test the leaf. So each ray tests
//! the leaves a single walk would reach (and a few more that the single walk's order
//! would have cut off) with the same arithmetic, and finds the same nearest `t`.

use super::stack::FixedStack;
use super::wide::{
    GROUPS, PACKET_LANES, WIDTH, WalkStack, WideBvh, WideNode, enter_nearest, lanes_in_order, pop_within,
};
use crate::Ray;
use crate::ray::EXIT_SCALE;
use glam::{BVec4A, Mat4, Vec4};
use std::ops::Range;

/// Bounds on every slab test of a packet's rays: per axis, the origin's coordinate that
/// makes the near plane's distance smallest and the far plane's largest, and the range of
/// the inverse direction. Made only for rays whose inverse directions are finite and share
/// their signs, so that each plane's distance is monotone in the origin and linear in the
/// inverse, and the bound is reached at the range's ends.
pub(crate) struct Frustum {
    near_side: [usize; 3],
    near_origin: [Vec4; 3],
    far_origin: [Vec4; 3],
    inv_low: [Vec4; 3],
    inv_high: [Vec4; 3],
    inv_far_low: [Vec4; 3],
    inv_far_high: [Vec4; 3],
    t_min: Vec4,
}

impl Frustum {
    /// The frustum of `rays`, or `None` when they do not share the signs of their
    /// directions (or one has a zero component), or there are none: those are walked one
    /// by one.
    #[cfg(test)]
    pub(crate) fn new(rays: &[Ray]) -> Option<Self> {
        Self::of(&PacketRays::<{ MAX_PACKET / 4 }>::new(rays))
    }

    /// The frustum of a packet's rays, already in lanes (`None` as for `new`): the
    /// bounds are reductions over the lanes (those past the last ray repeat it).
    #[inline(always)]
    pub(crate) fn of<const G: usize>(rays: &PacketRays<G>) -> Option<Self> {
        if rays.len == 0 {
            return None;
        }
        let full = (1u32 << (4 * G)) - 1;
        let mut negative = [0u32; 3];
        let (mut o_low, mut o_high) = ([Vec4::INFINITY; 3], [Vec4::NEG_INFINITY; 3]);
        let (mut i_low, mut i_high) = ([Vec4::INFINITY; 3], [Vec4::NEG_INFINITY; 3]);
        let mut t_min = Vec4::INFINITY;
        for g in 0..G {
            for a in 0..3 {
                let inv = rays.inv[a][g];
                if !inv.is_finite_mask().all() {
                    return None;
                }
                negative[a] |= inv.is_negative_bitmask() << (4 * g);
                o_low[a] = o_low[a].min(rays.origin[a][g]);
                o_high[a] = o_high[a].max(rays.origin[a][g]);
                i_low[a] = i_low[a].min(inv);
                i_high[a] = i_high[a].max(inv);
            }
            t_min = t_min.min(rays.t_min[g]);
        }
        if negative.iter().any(|&m| m != 0 && m != full) {
            return None;
        }
        let side = |axis: usize| (negative[axis] != 0) as usize;
        let (o_low, o_high) = (o_low.map(Vec4::min_element), o_high.map(Vec4::max_element));
        let (i_low, i_high) = (i_low.map(Vec4::min_element), i_high.map(Vec4::max_element));
        // A positive direction meets the min plane first: its distance `(lo - o) · inv`
        // falls as `o` grows, so the highest origin bounds it from below, and the lowest
        // bounds the far (max) plane's from above; a negative direction the other way.
        let pick = |axis: usize, near: bool| {
            let high = (side(axis) == 0) == near;
            Vec4::splat(if high { o_high[axis] } else { o_low[axis] })
        };
        Some(Self {
            near_side: [side(0), side(1), side(2)],
            near_origin: [pick(0, true), pick(1, true), pick(2, true)],
            far_origin: [pick(0, false), pick(1, false), pick(2, false)],
            inv_low: i_low.map(Vec4::splat),
            inv_high: i_high.map(Vec4::splat),
            inv_far_low: i_low.map(|i| Vec4::splat(i * EXIT_SCALE)),
            inv_far_high: i_high.map(|i| Vec4::splat(i * EXIT_SCALE)),
            t_min: Vec4::splat(t_min.min_element()),
        })
    }

    /// Per axis, the side (0: min, 1: max) of the plane the rays meet first.
    #[inline(always)]
    pub(crate) fn near_side(&self) -> &[usize; 3] {
        &self.near_side
    }

    /// Lower bounds of the lanes' entry distances over the packet's rays, and the lanes
    /// that some ray may hit within `t_max` (the packet's largest): a lane left out is
    /// missed by every ray's lane test. Rounding is monotone, so the bound computed in
    /// `f32` bounds each ray's computed distance, not only its exact one.
    #[inline(always)]
    pub(crate) fn entries(&self, n: &WideNode, t_max: f32) -> ([f32; WIDTH], u32) {
        let mut t_near = [0.0f32; WIDTH];
        let mut hits = 0u32;
        for g in 0..GROUPS {
            let mut near = self.t_min;
            let mut far = Vec4::splat(t_max);
            for k in 0..3 {
                let side = self.near_side[k] & 1;
                let d_near = n.planes[k][side][g] - self.near_origin[k];
                let d_far = n.planes[k][side ^ 1][g] - self.far_origin[k];
                near = (d_near * self.inv_low[k]).min(d_near * self.inv_high[k]).max(near);
                far = far.min((d_far * self.inv_far_low[k]).max(d_far * self.inv_far_high[k]));
            }
            t_near[4 * g..4 * g + 4].copy_from_slice(&near.to_array());
            hits |= near.cmple(far).bitmask() << (4 * g);
        }
        (t_near, hits)
    }
}

/// Rays in lanes, four to a group: each ray's slab test of one box, for all of them at
/// once, with the operations of the single ray's lane test in the same order (so the
/// same bits). Made once per packet, in one pass over the rays: the coherence test
/// ([`PacketRays::coherent`]) and the [`Frustum`] read the lanes too. The walks need the
/// rays to share their directions' signs (a [`Frustum`] was made of them).
pub(crate) struct PacketRays<const G: usize> {
    origin: [[Vec4; G]; 3],
    direction: [[Vec4; G]; 3],
    inv: [[Vec4; G]; 3],
    inv_far: [[Vec4; G]; 3],
    t_min: [Vec4; G],
    /// The rays' own reaches (`-∞` in lanes past the last ray).
    t_max: [Vec4; G],
    /// Bit `r` set: ray `r` is valid ([`Ray::is_valid`]).
    valid: u32,
    /// Rays in the packet (the lanes past them repeat the last).
    len: usize,
}

impl<const G: usize> PacketRays<G> {
    /// Rays of the packet (at most `4 · G` are taken); lanes past `rays.len()` repeat its
    /// last ray, except for their reach (with no ray at all, every lane is zero: no
    /// [`Frustum`] is made of it).
    pub(crate) fn new(rays: &[Ray]) -> Self {
        let rays = &rays[..rays.len().min(4 * G)];
        let mut lanes = Self {
            origin: [[Vec4::ZERO; G]; 3],
            direction: [[Vec4::ZERO; G]; 3],
            inv: [[Vec4::ZERO; G]; 3],
            inv_far: [[Vec4::ZERO; G]; 3],
            t_min: [Vec4::ZERO; G],
            t_max: [Vec4::NEG_INFINITY; G],
            valid: 0,
            len: rays.len(),
        };
        let Some(last) = rays.last() else { return lanes };
        let finite = Vec4::is_finite_mask;
        // Four rays at a time, each a matrix column, turned into lanes by a transpose:
        // writing a `Vec4`'s lanes one by one costs a stall per lane read back.
        for g in 0..G {
            let four = [0, 1, 2, 3].map(|k| rays.get(4 * g + k).unwrap_or(last));
            let o = transposed(four.map(|r| r.origin.extend(0.0)));
            let d = transposed(four.map(|r| r.direction().extend(0.0)));
            let i = transposed(four.map(|r| r.inv_direction.extend(0.0)));
            let [low, high, _] = transposed(four.map(|r| Vec4::new(r.t_min, r.t_max, 0.0, 0.0)));
            for a in 0..3 {
                lanes.origin[a][g] = o[a];
                lanes.direction[a][g] = d[a];
                lanes.inv[a][g] = i[a];
                lanes.inv_far[a][g] = i[a] * EXIT_SCALE;
            }
            let present = BVec4A::new(
                4 * g < rays.len(),
                4 * g + 1 < rays.len(),
                4 * g + 2 < rays.len(),
                4 * g + 3 < rays.len(),
            );
            let high = Vec4::select(present, high, Vec4::NEG_INFINITY);
            lanes.t_min[g] = low;
            lanes.t_max[g] = high;
            // `Ray::is_valid` in lanes (past the last ray, `t_max = -∞` fails it).
            let usable =
                finite(o[0]) & finite(o[1]) & finite(o[2]) & finite(d[0]) & finite(d[1]) & finite(d[2]);
            let zero = d[0].cmpeq(Vec4::ZERO) & d[1].cmpeq(Vec4::ZERO) & d[2].cmpeq(Vec4::ZERO);
            let range = low.cmpge(Vec4::ZERO) & low.cmplt(high);
            lanes.valid |= ((usable & range).bitmask() & !zero.bitmask()) << (4 * g);
        }
        lanes
    }

    /// Per axis, the rays' origins in lanes.
    #[inline(always)]
    pub(crate) fn origins(&self) -> &[[Vec4; G]; 3] {
        &self.origin
    }

    /// Per axis, the rays' directions in lanes.
    #[inline(always)]
    pub(crate) fn directions(&self) -> &[[Vec4; G]; 3] {
        &self.direction
    }

    /// The rays' `t_min` in lanes.
    #[inline(always)]
    pub(crate) fn t_mins(&self) -> &[Vec4; G] {
        &self.t_min
    }

    /// The rays' reaches, in lanes (`-∞` past the last ray): where a walk starts.
    #[inline(always)]
    pub(crate) fn reach(&self) -> [Vec4; G] {
        self.t_max
    }

    /// Whether the rays are worth walking as one packet: all valid, their directions
    /// within `max_sine` (the sine of the angle) of the first ray's and on its side, their
    /// origins within `max_origin_spread` of each other. A test of speed, not of
    /// correctness: the packet walk answers exactly for any rays that make a [`Frustum`].
    #[inline(always)]
    pub(crate) fn coherent(&self, max_sine: f32, max_origin_spread: f32) -> bool {
        if self.len == 0 || self.valid != (1u32 << self.len) - 1 {
            return false;
        }
        let d0 = [0, 1, 2].map(|a| Vec4::splat(self.direction[a][0][0]));
        let d0_squared = d0[0] * d0[0] + d0[1] * d0[1] + d0[2] * d0[2];
        let spread = Vec4::splat(max_sine * max_sine);
        let (mut low, mut high) = ([Vec4::INFINITY; 3], [Vec4::NEG_INFINITY; 3]);
        for g in 0..G {
            let [x, y, z] = [0, 1, 2].map(|a| self.direction[a][g]);
            let dot = x * d0[0] + y * d0[1] + z * d0[2];
            let cross = [y * d0[2] - z * d0[1], z * d0[0] - x * d0[2], x * d0[1] - y * d0[0]];
            let cross_squared = cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2];
            // |d × d0|² ≤ s² |d|² |d0|²: no square root, no normalising.
            let squared = x * x + y * y + z * z;
            let apart = cross_squared.cmpgt(spread * squared * d0_squared) | dot.cmple(Vec4::ZERO);
            if apart.any() {
                return false;
            }
            for a in 0..3 {
                low[a] = low[a].min(self.origin[a][g]);
                high[a] = high[a].max(self.origin[a][g]);
            }
        }
        let span = glam::Vec3::from_array([0, 1, 2].map(|a| high[a].max_element() - low[a].min_element()));
        span.length() <= max_origin_spread
    }

    /// The rays (as a bitmask) that hit `b` within their `t_max`, each by the test
    /// [`Ray::intersect_aabb`] makes, bit for bit.
    #[inline(always)]
    pub(crate) fn box_hits(&self, near_side: &[usize; 3], b: &crate::Aabb3, t_max: &[Vec4; G]) -> u32 {
        let sides = [b.min, b.max];
        let near_planes = [0, 1, 2].map(|a| Vec4::splat(sides[near_side[a] & 1][a]));
        let far_planes = [0, 1, 2].map(|a| Vec4::splat(sides[(near_side[a] ^ 1) & 1][a]));
        self.hits_of(&near_planes, &far_planes, t_max).1
    }

    /// The rays (as a bitmask) whose own lane test hits lane `lane` of `n` within their
    /// `t_max`, bit for bit as each single walk's.
    #[inline(always)]
    pub(crate) fn lane_hits(
        &self,
        near_side: &[usize; 3],
        n: &WideNode,
        lane: usize,
        t_max: &[Vec4; G],
    ) -> u32 {
        self.lane_entries(near_side, n, lane, t_max).1
    }

    /// Every ray's entry distance into lane `lane` of `n` and the bitmask of the rays that
    /// hit it within their `t_max`.
    #[inline(always)]
    fn lane_entries(
        &self,
        near_side: &[usize; 3],
        n: &WideNode,
        lane: usize,
        t_max: &[Vec4; G],
    ) -> ([Vec4; G], u32) {
        let (group, k) = (lane / 4 % GROUPS, lane % 4);
        let plane = |axis: usize, side: usize| Vec4::splat(n.planes[axis][side & 1][group][k]);
        let near_planes = [plane(0, near_side[0]), plane(1, near_side[1]), plane(2, near_side[2])];
        let far_planes = [plane(0, near_side[0] ^ 1), plane(1, near_side[1] ^ 1), plane(2, near_side[2] ^ 1)];
        self.hits_of(&near_planes, &far_planes, t_max)
    }

    /// The slab test of every ray against one box given by its near and far planes.
    #[inline(always)]
    fn hits_of(
        &self,
        near_planes: &[Vec4; 3],
        far_planes: &[Vec4; 3],
        t_max: &[Vec4; G],
    ) -> ([Vec4; G], u32) {
        let mut entries = [Vec4::ZERO; G];
        let mut hits = 0u32;
        for g in 0..G {
            let mut near = self.t_min[g];
            let mut far = Vec4::INFINITY;
            for a in 0..3 {
                near = ((near_planes[a] - self.origin[a][g]) * self.inv[a][g]).max(near);
                far = ((far_planes[a] - self.origin[a][g]) * self.inv_far[a][g]).min(far);
            }
            let far = far.min(t_max[g]);
            entries[g] = near;
            hits |= near.cmple(far).bitmask() << (4 * g);
        }
        (entries, hits)
    }
}

/// The first three rows of the matrix with `columns`: four rays' vectors (one a column)
/// as three lanes of x, y and z.
#[inline(always)]
fn transposed(columns: [Vec4; 4]) -> [Vec4; 3] {
    let t = Mat4::from_cols(columns[0], columns[1], columns[2], columns[3]).transpose();
    [t.x_axis, t.y_axis, t.z_axis]
}

/// The most rays a packet holds: the batches hand their rays over this many at a time.
pub(crate) const MAX_PACKET: usize = 16;

/// The leaf in lane `lane` of `node`: its packets, and how many primitives it holds.
#[inline(always)]
pub(crate) fn leaf_packets(node: &WideNode, lane: usize) -> (Range<usize>, usize) {
    let first = (-(node.child[lane] as i64) - 1) as usize;
    let count = node.count[lane] as usize;
    (first..first + count.div_ceil(PACKET_LANES), count)
}

impl WideBvh {
    /// The walk of a packet of `4 · G` rays (at most [`MAX_PACKET`]) and their reaches
    /// `t_max` (lowered by `leaves` as they find hits; `-∞` for a lane without a ray or a
    /// ray that is done). At every node whose leaves the frustum may reach, `leaves` gets
    /// the node and those leaf lanes, nearest first by the frustum's bound; it finds each
    /// lane's rays ([`PacketRays::lane_hits`], just before testing the lane, so with the
    /// reaches the lanes before it left) and tests them.
    #[inline(always)]
    pub(crate) fn traverse_packet<const G: usize>(
        &self,
        frustum: &Frustum,
        t_max: &mut [Vec4; G],
        mut leaves: impl FnMut(&WideNode, &[usize], &mut [Vec4; G]),
    ) {
        const { assert!(4 * G <= MAX_PACKET) };
        let reach =
            |t_max: &[Vec4; G]| t_max.iter().map(|t| t.max_element()).fold(f32::NEG_INFINITY, f32::max);
        let mut packet_reach = reach(t_max);
        let mut stack: WalkStack = FixedStack::new();
        // The node array once (see `WideBvh::traverse_ray`).
        let nodes: &[WideNode] = &self.nodes;
        let mut current = 0usize;
        loop {
            let node = &nodes[current];
            let (t_near, hits) = frustum.entries(node, packet_reach);
            let leaf_lanes = hits & node.leaf_lanes;
            if leaf_lanes != 0 {
                let mut order = [0usize; WIDTH];
                let k = lanes_in_order(leaf_lanes, &t_near, &mut order);
                leaves(node, &order[..k], t_max);
                packet_reach = reach(t_max);
            }
            let inner = hits & !node.leaf_lanes;
            if inner != 0 {
                let mut order = [0usize; WIDTH];
                let k = lanes_in_order(inner, &t_near, &mut order);
                if let Some(child) =
                    enter_nearest(node, &order[..k], &t_near, |t| t <= packet_reach, &mut stack)
                {
                    current = child;
                    continue;
                }
            }
            let Some(child) = pop_within(&mut stack, |t| t <= packet_reach) else { return };
            current = child;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::wide::{LaneTest, WideRayTest};
    use crate::generate::SplitMix64;
    use glam::Vec3;

    /// Up to 16 rays around one, sharing its directions' signs: from one origin or from
    /// origins spread a little, directions on grid values too, ranges of their own.
    fn packet_around(rng: &mut SplitMix64, base: &Ray) -> Vec<Ray> {
        let n = 1 + (rng.next_u64() % 16) as usize;
        let d = base.direction();
        let spread_origin = rng.next_u64().is_multiple_of(2);
        let mut rays = vec![*base];
        while rays.len() < n {
            let jitter = Vec3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), rng.range(-0.3, 0.3));
            let dir = Vec3::select(d.cmplt(Vec3::ZERO), -(d + jitter).abs(), (d + jitter).abs());
            let origin = if spread_origin { base.origin + jitter } else { base.origin };
            let ray = Ray::with_range(origin, dir, base.t_min * rng.range(0.5, 1.0), base.t_max);
            if ray.is_valid() && Frustum::new(&[*base, ray]).is_some() {
                rays.push(ray);
            }
        }
        rays
    }

    /// The frustum never leaves out a lane that one of its rays hits, and its entry bound
    /// is at most that ray's entry (so the packet walk reaches every leaf a single walk
    /// reaches); the rays in lanes compute each ray's own lane test, bit for bit.
    #[test]
    fn the_frustum_bounds_every_ray_and_the_lanes_test_each_ray_as_alone() {
        let mut rng = SplitMix64::new(5);
        let (mut packets, mut ray_hits, mut culled) = (0, 0, 0);
        for _ in 0..100_000 {
            let ((base, node, t_max), _) = super::super::wide::tests::random_case_with_boxes(&mut rng);
            let Some(_) = Frustum::new(&[base]) else { continue };
            let rays = packet_around(&mut rng, &base);
            let frustum = Frustum::new(&rays).expect("the rays share their signs");
            packets += 1;
            let (bound, reached) = frustum.entries(&node, t_max);
            let lanes = PacketRays::<4>::new(&rays);
            let reach = [Vec4::splat(t_max); 4];
            let mut any = 0;
            for lane in 0..WIDTH {
                let (entries, hit_rays) = lanes.lane_entries(&frustum.near_side, &node, lane, &reach);
                for (r, ray) in rays.iter().enumerate() {
                    let (want_t, want_mask) = WideRayTest::new(ray, ()).entries(&node, t_max);
                    let hit = want_mask >> lane & 1 == 1;
                    assert_eq!(hit_rays >> r & 1 == 1, hit, "ray {r} lane {lane}: {ray:?}");
                    if hit {
                        assert_eq!(entries[r / 4][r % 4].to_bits(), want_t[lane].to_bits());
                        assert!(reached >> lane & 1 == 1, "lane {lane} culled but ray {r} hits it: {ray:?}");
                        assert!(
                            bound[lane] <= want_t[lane],
                            "bound {} > entry {}",
                            bound[lane],
                            want_t[lane]
                        );
                        ray_hits += 1;
                        any |= 1 << lane;
                    }
                }
            }
            culled += (!reached & 0xff).count_ones();
            assert_eq!(any & !reached, 0);
        }
        assert!(packets > 5_000 && ray_hits > 10_000, "{packets} packets, {ray_hits} hits: too few");
        assert!(culled > 10_000, "{culled} lanes culled: the frustum must also rule lanes out");
    }

    /// Rays that disagree on a sign, or run along an axis, make no frustum.
    #[test]
    fn only_rays_sharing_their_signs_make_a_frustum() {
        let a = Ray::new(Vec3::ZERO, Vec3::new(1.0, 2.0, -3.0));
        let b = Ray::new(Vec3::ONE, Vec3::new(0.5, 1.0, -0.1));
        assert!(Frustum::new(&[a, b]).is_some());
        assert!(Frustum::new(&[a, Ray::new(Vec3::ZERO, Vec3::new(1.0, -2.0, -3.0))]).is_none());
        assert!(Frustum::new(&[a, Ray::new(Vec3::ZERO, Vec3::new(1.0, 0.0, -3.0))]).is_none());
        assert!(Frustum::new(&[a, Ray::new(Vec3::ZERO, Vec3::new(1.0, -0.0, -3.0))]).is_none());
        assert!(Frustum::new(&[]).is_none());
    }
}
