//! A 4-wide view of a binary BVH for ray traversal: each node holds the boxes of up to
//! four children in SIMD lanes, so one step tests four boxes at once and loads two cache
//! lines instead of four. It is derived from the binary tree after every build (and
//! refitted from it, without allocating); the binary tree stays the one source of truth.

use super::stack::FixedStack;
use super::{Bvh, MAX_DEPTH, NodeKind, TraversalStats};
use crate::Ray;
use crate::ray::EXIT_WIDENING;
use glam::{BVec4A, Vec4};
use std::ops::Range;

/// Stack entries a wide walk can need: every step pops one entry and pushes at most four.
const STACK_SIZE: usize = 3 * MAX_DEPTH as usize + 8;

/// No binary node behind this lane.
const NO_SOURCE: u32 = u32::MAX;

/// Up to four children, in lanes: 128 bytes, two cache lines, aligned to them. Empty lanes
/// hold the empty box, which every ray misses.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
struct Node4 {
    min_x: Vec4,
    min_y: Vec4,
    min_z: Vec4,
    max_x: Vec4,
    max_y: Vec4,
    max_z: Vec4,
    /// Per lane, the spec's encoding: `>= 0` a child `Node4`, `< 0` a leaf starting at slot
    /// `-child - 1`.
    child: [i32; 4],
    /// Per lane, a leaf's primitive count.
    count: [u32; 4],
}

impl Node4 {
    const EMPTY: Self = Self {
        min_x: Vec4::INFINITY,
        min_y: Vec4::INFINITY,
        min_z: Vec4::INFINITY,
        max_x: Vec4::NEG_INFINITY,
        max_y: Vec4::NEG_INFINITY,
        max_z: Vec4::NEG_INFINITY,
        child: [-1; 4],
        count: [0; 4],
    };

    /// Lanes in use (those with a non-empty box), for statistics only.
    #[inline(always)]
    fn lanes(&self) -> u32 {
        self.min_x.cmple(self.max_x).bitmask().count_ones()
    }

    fn set_bounds(&mut self, lane: usize, bvh: &Bvh, node: u32) {
        let n = &bvh.nodes[node as usize];
        self.min_x[lane] = n.min.x;
        self.min_y[lane] = n.min.y;
        self.min_z[lane] = n.min.z;
        self.max_x[lane] = n.max.x;
        self.max_y[lane] = n.max.y;
        self.max_z[lane] = n.max.z;
    }
}

/// The 4-wide nodes; node 0 is the root.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Wide4 {
    nodes: Vec<Node4>,
    /// Per node and lane, the binary node it mirrors (for refits), or `NO_SOURCE`; kept
    /// apart so traversal loads only what it tests.
    sources: Vec<[u32; 4]>,
    /// Per node, the binary inner node it was collapsed from (`NO_SOURCE` for a root that
    /// is a leaf), for walks that record the nodes they enter.
    origins: Vec<u32>,
}

impl Wide4 {
    /// Collapses `bvh`: every wide node takes a binary node's children and keeps opening
    /// the inner child of largest surface area until it holds four.
    pub(crate) fn from_bvh(bvh: &Bvh) -> Self {
        let capacity = bvh.nodes.len() / 2 + 1;
        let mut wide = Self {
            nodes: Vec::with_capacity(capacity),
            sources: Vec::with_capacity(capacity),
            origins: Vec::with_capacity(capacity),
        };
        let root = bvh.root();
        if root.is_leaf() {
            let mut n = Node4::EMPTY;
            let mut source = [NO_SOURCE; 4];
            if !root.leaf_range().is_empty() {
                n.set_bounds(0, bvh, 0);
                n.child[0] = root.left;
                n.count[0] = root.right as u32;
                source[0] = 0;
            }
            wide.nodes.push(n);
            wide.sources.push(source);
            wide.origins.push(NO_SOURCE);
        } else {
            wide.collapse(bvh, 0);
        }
        wide.nodes.shrink_to_fit();
        wide.sources.shrink_to_fit();
        wide.origins.shrink_to_fit();
        wide
    }

    fn collapse(&mut self, bvh: &Bvh, binary: u32) -> i32 {
        let index = self.nodes.len();
        self.nodes.push(Node4::EMPTY);
        self.sources.push([NO_SOURCE; 4]);
        self.origins.push(binary);
        let mut kids = [0u32; 4];
        let mut n = 0;
        if let NodeKind::Inner { left, right } = bvh.nodes[binary as usize].kind() {
            kids[0] = left;
            kids[1] = right;
            n = 2;
        }
        while n < 4 {
            let widest = (0..n).filter(|&k| !bvh.nodes[kids[k] as usize].is_leaf()).max_by(|&a, &b| {
                let area = |k: usize| bvh.nodes[kids[k] as usize].bounds().half_area();
                area(a).total_cmp(&area(b)).then(b.cmp(&a))
            });
            let Some(k) = widest else { break };
            if let NodeKind::Inner { left, right } = bvh.nodes[kids[k] as usize].kind() {
                kids[k] = left;
                kids[n] = right;
                n += 1;
            }
        }
        let mut node = Node4::EMPTY;
        for (lane, &kid) in kids[..n].iter().enumerate() {
            node.set_bounds(lane, bvh, kid);
            self.sources[index][lane] = kid;
            let b = &bvh.nodes[kid as usize];
            if b.is_leaf() {
                node.child[lane] = b.left;
                node.count[lane] = b.right as u32;
            } else {
                node.child[lane] = self.collapse(bvh, kid);
            }
        }
        self.nodes[index] = node;
        index as i32
    }

    /// Copies the boxes of the mirrored binary nodes again after a refit of `bvh`.
    pub(crate) fn refit_from(&mut self, bvh: &Bvh) {
        for (node, sources) in self.nodes.iter_mut().zip(&self.sources) {
            for (lane, &source) in sources.iter().enumerate() {
                if source != NO_SOURCE {
                    node.set_bounds(lane, bvh, source);
                }
            }
        }
    }

    /// Bytes held by the wide nodes.
    pub(crate) fn bytes(&self) -> usize {
        self.nodes.len() * (std::mem::size_of::<Node4>() + std::mem::size_of::<[u32; 4]>() + 4)
    }

    /// The front-to-back ray walk of [`Bvh::traverse_ray`] over the wide nodes: the same
    /// boxes with the same slab test (lane by lane, bit for bit), so the same leaves are
    /// reached; the hits of a node are visited nearest first.
    #[inline]
    pub(crate) fn traverse_ray<S: TraversalStats>(
        &self,
        ray: &Ray,
        mut leaf: impl FnMut(Range<usize>, &mut f32, &mut S) -> bool,
        stats: &mut S,
    ) {
        let test = Wide4RayTest::new(ray);
        let mut t_max = ray.t_max;
        // (inner child, entry distance): leaves never wait on the stack.
        let mut stack: FixedStack<(i32, f32), STACK_SIZE> = FixedStack::new();
        let mut current = 0usize;
        loop {
            if S::RECORDS_NODES && self.origins[current] != NO_SOURCE {
                stats.entered(self.origins[current]);
            }
            let node = &self.nodes[current];
            for _ in 0..node.lanes() {
                stats.node();
            }
            let (t_near, hits) = test.entries(node, t_max);
            // The node's hits, nearest first (insertion sort: at most four).
            let mut order = [(0.0f32, 0usize); 4];
            let mut k = 0;
            let mut bits = hits;
            while bits != 0 {
                let lane = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let t = t_near[lane];
                let mut at = k;
                while at > 0 && order[at - 1].0 > t {
                    order[at] = order[at - 1];
                    at -= 1;
                }
                order[at] = (t, lane);
                k += 1;
            }
            // Leaves are tested at once, nearest first, so a hit shrinks `t_max` before the
            // inner children are even pushed; those go on the stack farthest first.
            let mut inner = [(0i32, 0.0f32); 4];
            let mut n_inner = 0;
            for &(t, lane) in &order[..k] {
                if t > t_max {
                    break;
                }
                let child = node.child[lane];
                if child >= 0 {
                    inner[n_inner] = (child, t);
                    n_inner += 1;
                } else {
                    if S::RECORDS_NODES {
                        stats.entered(self.sources[current][lane]);
                    }
                    stats.leaf();
                    let start = (-(child as i64) - 1) as usize;
                    if leaf(start..start + node.count[lane] as usize, &mut t_max, stats) {
                        return;
                    }
                }
            }
            for &(child, t) in inner[..n_inner].iter().rev() {
                stack.push((child, t));
            }
            loop {
                let Some((child, t_entry)) = stack.pop() else { return };
                if t_entry <= t_max {
                    current = child as usize;
                    break;
                }
            }
        }
    }
}

/// A ray splatted across lanes, with the sign-selected planes as lane masks.
struct Wide4RayTest {
    origin: [Vec4; 3],
    inv: [Vec4; 3],
    negative: [BVec4A; 3],
    t_min: Vec4,
}

impl Wide4RayTest {
    #[inline(always)]
    fn new(ray: &Ray) -> Self {
        let o = ray.origin;
        let i = ray.inv_direction;
        let neg = |v: f32| BVec4A::splat(v.is_sign_negative());
        Self {
            origin: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            inv: [Vec4::splat(i.x), Vec4::splat(i.y), Vec4::splat(i.z)],
            negative: [neg(i.x), neg(i.y), neg(i.z)],
            t_min: Vec4::splat(ray.t_min),
        }
    }

    /// Entry distances of the four lanes and the bitmask of the lanes hit within `t_max`.
    #[inline(always)]
    fn entries(&self, n: &Node4, t_max: f32) -> ([f32; 4], u32) {
        let lo = [n.min_x, n.min_y, n.min_z];
        let hi = [n.max_x, n.max_y, n.max_z];
        let mut near = self.t_min;
        let mut far = Vec4::INFINITY;
        for k in 0..3 {
            let near_plane = Vec4::select(self.negative[k], hi[k], lo[k]);
            let far_plane = Vec4::select(self.negative[k], lo[k], hi[k]);
            // NaN (0 · ∞: the origin on a plane it runs along) must not constrain: as the
            // first operand of SSE max/min it yields the second; f32::max/min ignore it.
            near = ((near_plane - self.origin[k]) * self.inv[k]).max(near);
            far = ((far_plane - self.origin[k]) * self.inv[k]).min(far);
        }
        let far = (far * (Vec4::ONE + Vec4::splat(EXIT_WIDENING).copysign(far))).min(Vec4::splat(t_max));
        (near.to_array(), near.cmple(far).bitmask())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wide_node_is_two_cache_lines() {
        assert_eq!(std::mem::size_of::<Node4>(), 128);
        assert_eq!(std::mem::align_of::<Node4>(), 64);
    }
}
