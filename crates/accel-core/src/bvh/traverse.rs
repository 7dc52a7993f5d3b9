//! Iterative traversal on fixed-size stacks: overlap walks and front-to-back ray walks.

use super::{Bvh, MAX_DEPTH, TraversalStats};
use crate::ray::RayBoxTest;
use crate::{Aabb3, Ray};
use std::ops::Range;

/// Entries a traversal stack needs: a walk that pops one node and pushes its two children
/// holds at most one pending entry per level plus the node just pushed.
const STACK_SIZE: usize = MAX_DEPTH as usize + 2;

/// A resumable depth-first walk over the nodes whose bounds pass a test. It lives on the
/// caller's stack, so the slice, callback and iterator forms of a query share it without
/// allocating.
#[derive(Clone)]
pub(crate) struct OverlapWalker {
    stack: [u32; STACK_SIZE],
    len: usize,
    leaf: Range<usize>,
}

impl OverlapWalker {
    #[inline]
    pub(crate) fn new() -> Self {
        let mut stack = [0u32; STACK_SIZE];
        stack[0] = 0;
        Self { stack, len: 1, leaf: 0..0 }
    }

    /// The next leaf (as a slot range) whose bounds and ancestors pass `node_test`.
    #[inline]
    pub(crate) fn next_leaf<S: TraversalStats>(
        &mut self,
        bvh: &Bvh,
        node_test: &mut impl FnMut(&Aabb3) -> bool,
        stats: &mut S,
    ) -> Option<Range<usize>> {
        while self.len > 0 {
            self.len -= 1;
            let index = self.stack[self.len];
            let node = &bvh.nodes[index as usize];
            stats.node();
            if !node_test(&node.bounds()) {
                continue;
            }
            if S::RECORDS_NODES {
                stats.entered(index);
            }
            if node.is_leaf() {
                stats.leaf();
                return Some(node.leaf_range());
            }
            // The builder's depth bound keeps `len + 2 <= STACK_SIZE`. Right is pushed first
            // so that the left child is visited first (the specification's order).
            self.stack[self.len] = node.right as u32;
            self.stack[self.len + 1] = node.left as u32;
            self.len += 2;
        }
        None
    }

    /// The next primitive slot that passes `prim_test`, inside a leaf that passes
    /// `node_test`.
    #[inline]
    pub(crate) fn next_slot<S: TraversalStats>(
        &mut self,
        bvh: &Bvh,
        node_test: &mut impl FnMut(&Aabb3) -> bool,
        prim_test: &mut impl FnMut(usize) -> bool,
        stats: &mut S,
    ) -> Option<usize> {
        loop {
            for slot in self.leaf.by_ref() {
                stats.primitive_test();
                if prim_test(slot) {
                    stats.candidate();
                    return Some(slot);
                }
            }
            self.leaf = self.next_leaf(bvh, node_test, stats)?;
        }
    }
}

impl Bvh {
    /// The overlap walk behind every box, point and capsule query: `f` gets the id of each
    /// primitive in a leaf reached through `node_test` that passes `prim_test` (by slot),
    /// and returns whether to go on.
    #[inline]
    pub(crate) fn visit_ids<S: TraversalStats>(
        &self,
        mut node_test: impl FnMut(&Aabb3) -> bool,
        mut prim_test: impl FnMut(usize) -> bool,
        stats: &mut S,
        mut f: impl FnMut(u32) -> bool,
    ) {
        let mut walker = OverlapWalker::new();
        while let Some(slot) = walker.next_slot(self, &mut node_test, &mut prim_test, stats) {
            if !f(self.indices[slot]) {
                return;
            }
        }
    }

    /// Front-to-back ray walk. `leaf` receives each leaf's slot range that the ray reaches
    /// within the current `t_max`, may lower `t_max` (closest hit), and returns `true` to
    /// stop (any hit). Children are tested against the ray before they are entered; the
    /// nearer is entered first and the farther waits on the stack with its entry distance,
    /// so it is skipped once a hit comes closer.
    #[inline]
    pub(crate) fn traverse_ray<S: TraversalStats>(
        &self,
        ray: &Ray,
        mut leaf: impl FnMut(Range<usize>, &mut f32, &mut S) -> bool,
        stats: &mut S,
    ) {
        let mut t_max = ray.t_max;
        let test = RayBoxTest::new(ray);
        stats.node();
        let root = self.root();
        if test.entry(root.min, root.max, t_max).is_none() {
            return;
        }
        let mut stack = [(0u32, 0.0f32); STACK_SIZE];
        let mut len = 0usize;
        let mut current = 0u32;
        loop {
            if S::RECORDS_NODES {
                stats.entered(current);
            }
            let node = &self.nodes[current as usize];
            if node.is_leaf() {
                stats.leaf();
                if leaf(node.leaf_range(), &mut t_max, stats) {
                    return;
                }
            } else {
                let (left, right) = (node.left as u32, node.right as u32);
                stats.node();
                stats.node();
                let (l, r) = (&self.nodes[left as usize], &self.nodes[right as usize]);
                let hit_left = test.entry(l.min, l.max, t_max);
                let hit_right = test.entry(r.min, r.max, t_max);
                match (hit_left, hit_right) {
                    (Some(tl), Some(tr)) => {
                        let (near, far, t_far) = if tl <= tr { (left, right, tr) } else { (right, left, tl) };
                        // At most one pending entry per level: bounded by MAX_DEPTH.
                        stack[len] = (far, t_far);
                        len += 1;
                        current = near;
                        continue;
                    }
                    (Some(_), None) => {
                        current = left;
                        continue;
                    }
                    (None, Some(_)) => {
                        current = right;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            loop {
                if len == 0 {
                    return;
                }
                len -= 1;
                let (next, t_entry) = stack[len];
                if t_entry <= t_max {
                    current = next;
                    break;
                }
            }
        }
    }
}

/// A structure whose BVH slots have boxes and ids: what [`OverlapIter`] walks.
pub trait PrimitiveBoxes {
    /// The BVH.
    fn bvh(&self) -> &Bvh;
    /// Exact bounds of the primitive in `slot`.
    fn slot_bounds(&self, slot: usize) -> Aabb3;
    /// The id reported for the primitive in `slot`.
    #[inline]
    fn slot_id(&self, slot: usize) -> u32 {
        self.bvh().indices[slot]
    }
}

/// Iterator over the ids of primitives whose box overlaps a query box (a point query is
/// the degenerate box `[p, p]`: overlap and containment then coincide). Allocates nothing.
pub struct OverlapIter<'a, P: PrimitiveBoxes> {
    structure: &'a P,
    query: Aabb3,
    walker: OverlapWalker,
}

impl<'a, P: PrimitiveBoxes> OverlapIter<'a, P> {
    /// Starts a walk of `structure` with `query`.
    #[inline]
    pub fn new(structure: &'a P, query: Aabb3) -> Self {
        Self { structure, query, walker: OverlapWalker::new() }
    }
}

impl<P: PrimitiveBoxes> Iterator for OverlapIter<'_, P> {
    type Item = u32;

    #[inline]
    fn next(&mut self) -> Option<u32> {
        let query = self.query;
        let structure = self.structure;
        let slot = self.walker.next_slot(
            structure.bvh(),
            &mut |b: &Aabb3| b.overlaps(&query),
            &mut |slot| structure.slot_bounds(slot).overlaps(&query),
            &mut super::NoStats,
        )?;
        Some(structure.slot_id(slot))
    }
}
