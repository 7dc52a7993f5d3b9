//! Iterative overlap walks on fixed-size stacks (ray walks are the wide view's: `wide.rs`).

use super::{Bvh, MAX_DEPTH, TraversalStats};
use crate::Aabb3;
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

    /// A walk with nothing left: what an invalid query shape gets.
    #[inline]
    pub(crate) fn finished() -> Self {
        Self { stack: [0u32; STACK_SIZE], len: 0, leaf: 0..0 }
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
            // so that the left child is visited first.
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
    /// Whether an overlap walk through `node_test` reaches node `target`: every node on
    /// the path from the root to it passes. The layout is depth first (a right child
    /// follows its sibling's whole subtree), so the path is found by comparing indices.
    pub(crate) fn reaches(&self, target: u32, mut node_test: impl FnMut(&Aabb3) -> bool) -> bool {
        let mut at = 0u32;
        loop {
            let node = &self.nodes[at as usize];
            if !node_test(&node.bounds()) {
                return false;
            }
            if at == target {
                return true;
            }
            if node.is_leaf() {
                return false;
            }
            at = if target >= node.right as u32 { node.right as u32 } else { node.left as u32 };
        }
    }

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
}
