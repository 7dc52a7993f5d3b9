//! Coherent rays walked together: a packet of rays that leave from about one place in
//! about one direction (a camera's tile of pixels) shares one walk of the wide tree.
//! Inner nodes are tested once for the whole packet, against the interval that bounds
//! every ray's slab test (a [`Frustum`]); only the nodes whose leaves the frustum reaches
//! are tested ray by ray, with the single ray's own lane test, before that ray's leaf
//! test. So each ray tests the leaves a single walk would reach (and a few more that the
//! frustum could not rule out) with the same arithmetic, and finds the same nearest `t`.

use super::stack::FixedStack;
use super::wide::{
    GROUPS, PACKET_LANES, WIDTH, WalkStack, WideBvh, WideNode, enter_nearest, lanes_in_order, pop_within,
};
use crate::Ray;
use crate::ray::EXIT_SCALE;
use glam::Vec4;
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
    /// directions (or one has a zero component): those are walked one by one.
    pub(crate) fn new(rays: &[Ray]) -> Option<Self> {
        let first = rays.first()?;
        let negative = |r: &Ray, axis: usize| r.inv_direction[axis].is_sign_negative();
        let mut o_low = first.origin;
        let mut o_high = first.origin;
        let mut i_low = first.inv_direction;
        let mut i_high = first.inv_direction;
        let mut t_min = first.t_min;
        for r in rays {
            if !r.inv_direction.is_finite() || (0..3).any(|a| negative(r, a) != negative(first, a)) {
                return None;
            }
            o_low = o_low.min(r.origin);
            o_high = o_high.max(r.origin);
            i_low = i_low.min(r.inv_direction);
            i_high = i_high.max(r.inv_direction);
            t_min = t_min.min(r.t_min);
        }
        let side = |axis: usize| negative(first, axis) as usize;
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
            inv_low: [i_low.x, i_low.y, i_low.z].map(Vec4::splat),
            inv_high: [i_high.x, i_high.y, i_high.z].map(Vec4::splat),
            inv_far_low: [i_low.x, i_low.y, i_low.z].map(|i| Vec4::splat(i * EXIT_SCALE)),
            inv_far_high: [i_high.x, i_high.y, i_high.z].map(|i| Vec4::splat(i * EXIT_SCALE)),
            t_min: Vec4::splat(t_min),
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
/// same bits). The rays share their directions' signs (a [`Frustum`] was made of them).
pub(crate) struct PacketRays<const G: usize> {
    origin: [[Vec4; G]; 3],
    inv: [[Vec4; G]; 3],
    inv_far: [[Vec4; G]; 3],
    t_min: [Vec4; G],
}

impl<const G: usize> PacketRays<G> {
    /// Rays of the packet; lanes past `rays.len()` repeat its last ray (and with no ray
    /// at all, every lane is zero: callers walk only packets that made a [`Frustum`]).
    pub(crate) fn new(rays: &[Ray]) -> Self {
        let mut lanes = Self {
            origin: [[Vec4::ZERO; G]; 3],
            inv: [[Vec4::ZERO; G]; 3],
            inv_far: [[Vec4::ZERO; G]; 3],
            t_min: [Vec4::ZERO; G],
        };
        let Some(last) = rays.last() else { return lanes };
        for lane in 0..4 * G {
            let r = rays.get(lane).unwrap_or(last);
            let (g, k) = (lane / 4 % G, lane % 4);
            for a in 0..3 {
                lanes.origin[a][g][k] = r.origin[a];
                lanes.inv[a][g][k] = r.inv_direction[a];
                lanes.inv_far[a][g][k] = r.inv_direction[a] * EXIT_SCALE;
            }
            lanes.t_min[g][k] = r.t_min;
        }
        lanes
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

/// The rays of a packet that reach a node's leaves: per ray, the leaf lanes its own lane
/// test hits and its entry distances into them. What a packet walk hands its owner at
/// each node with leaves.
pub(crate) struct LeafStep<'a> {
    node: &'a WideNode,
    /// Bit `r` set: ray `r` hits one of the node's leaves.
    pub(crate) rays: u32,
    lanes: [u32; MAX_PACKET],
    near: [[f32; WIDTH]; MAX_PACKET],
}

/// The most rays a packet holds (a [`LeafStep`] keeps per-ray lanes for this many): the
/// batches hand their rays over this many at a time.
pub(crate) const MAX_PACKET: usize = 16;

impl LeafStep<'_> {
    /// Ray `r`'s leaves nearest first, as `(entry distance, packets, primitive count)`.
    #[inline(always)]
    pub(crate) fn leaves_of(&self, r: usize) -> impl Iterator<Item = (f32, Range<usize>, u32)> + '_ {
        let r = r % MAX_PACKET;
        let mut order = [0usize; WIDTH];
        let k = lanes_in_order(self.lanes[r], &self.near[r], &mut order);
        (0..k).map(move |i| {
            let lane = order[i];
            (self.near[r][lane], self.packets(lane), self.node.count[lane] as u32)
        })
    }

    /// The node's leaf lanes any ray hits, nearest first (by the nearest entry of its
    /// rays), each with the rays that hit it.
    #[inline(always)]
    pub(crate) fn by_lane(&self) -> impl Iterator<Item = (u32, Range<usize>, u32)> + '_ {
        let mut rays = [0u32; WIDTH];
        let mut nearest = [f32::INFINITY; WIDTH];
        let mut bits = self.rays;
        while bits != 0 {
            let r = bits.trailing_zeros() as usize % MAX_PACKET;
            bits &= bits - 1;
            let mut lanes = self.lanes[r];
            while lanes != 0 {
                let lane = lanes.trailing_zeros() as usize % WIDTH;
                lanes &= lanes - 1;
                rays[lane] |= 1 << r;
                nearest[lane] = nearest[lane].min(self.near[r][lane]);
            }
        }
        let mask = (0..WIDTH).filter(|&l| rays[l] != 0).fold(0u32, |m, l| m | 1 << l);
        let mut order = [0usize; WIDTH];
        let k = lanes_in_order(mask, &nearest, &mut order);
        (0..k).map(move |i| {
            let lane = order[i];
            (rays[lane], self.packets(lane), self.node.count[lane] as u32)
        })
    }

    /// The packets of leaf lane `lane`.
    #[inline(always)]
    fn packets(&self, lane: usize) -> Range<usize> {
        let first = (-(self.node.child[lane] as i64) - 1) as usize;
        first..first + (self.node.count[lane] as usize).div_ceil(PACKET_LANES)
    }
}

impl WideBvh {
    /// The walk of a packet of `4 · G` rays (at most [`MAX_PACKET`]) and their reaches
    /// `t_max` (lowered by `leaves` as they find hits; `-∞` for a lane without a ray or a
    /// ray that is done). At every node whose leaves some ray reaches, `leaves` gets those
    /// rays and their leaves ([`LeafStep`]) and tests them.
    #[inline(always)]
    pub(crate) fn traverse_packet<const G: usize>(
        &self,
        frustum: &Frustum,
        rays: &PacketRays<G>,
        t_max: &mut [Vec4; G],
        mut leaves: impl FnMut(&LeafStep<'_>, &mut [Vec4; G]),
    ) {
        const { assert!(4 * G <= MAX_PACKET) };
        let reach =
            |t_max: &[Vec4; G]| t_max.iter().map(|t| t.max_element()).fold(f32::NEG_INFINITY, f32::max);
        let mut packet_reach = reach(t_max);
        let mut stack: WalkStack = FixedStack::new();
        let mut current = 0usize;
        loop {
            let node = &self.nodes[current];
            let (t_near, hits) = frustum.entries(node, packet_reach);
            let leaf_lanes = hits & node.leaf_lanes;
            if leaf_lanes != 0 {
                let mut step =
                    LeafStep { node, rays: 0, lanes: [0; MAX_PACKET], near: [[0.0; WIDTH]; MAX_PACKET] };
                let mut bits = leaf_lanes;
                while bits != 0 {
                    let lane = bits.trailing_zeros() as usize % WIDTH;
                    bits &= bits - 1;
                    let (entries, mut hit_rays) = rays.lane_entries(&frustum.near_side, node, lane, t_max);
                    step.rays |= hit_rays;
                    while hit_rays != 0 {
                        let r = hit_rays.trailing_zeros() as usize % (4 * G);
                        hit_rays &= hit_rays - 1;
                        step.lanes[r] |= 1 << lane;
                        step.near[r][lane] = entries[r / 4 % G][r % 4];
                    }
                }
                if step.rays != 0 {
                    leaves(&step, t_max);
                    packet_reach = reach(t_max);
                }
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
