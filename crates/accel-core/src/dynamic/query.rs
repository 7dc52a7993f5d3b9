//! Shape queries on a [`DynamicTlas`]: the crate's three forms (slice, callback,
//! iterator, each with stats), over the node pool with a fixed stack. Nodes are tested
//! with their stored (fat) boxes, entities with their true ones.

use super::DynamicTlas;
use super::EntityHandle;
use super::pool::NONE;
use crate::query::shape_queries;
use crate::{MAX_DEPTH, NoStats, Shape, TraversalStats};

/// Entries the walk's stack needs: one pending sibling per level, plus the node just
/// pushed (the depth bound holds between operations, see `rotate.rs`).
const STACK_SIZE: usize = MAX_DEPTH as usize + 2;

/// Iterator over the handles a shape query on a [`DynamicTlas`] finds, in traversal
/// order; from [`DynamicTlas::iter`]. The walk lives inside it (a fixed stack, no
/// allocation) and advances as it is advanced.
pub struct DynamicQueryIter<'a, Q: Shape, S: TraversalStats = NoStats> {
    tlas: &'a DynamicTlas,
    shape: Q,
    stack: [u32; STACK_SIZE],
    len: usize,
    stats: S,
}

impl<Q: Shape, S: TraversalStats> DynamicQueryIter<'_, Q, S> {
    /// The walk's counts so far.
    #[inline]
    pub fn stats(&self) -> &S {
        &self.stats
    }
}

impl<Q: Shape, S: TraversalStats> Iterator for DynamicQueryIter<'_, Q, S> {
    type Item = EntityHandle;

    #[inline]
    fn next(&mut self) -> Option<EntityHandle> {
        let Self { tlas, shape, stack, len, stats } = self;
        while *len > 0 {
            *len -= 1;
            let index = stack[*len];
            let node = &tlas.nodes[index as usize];
            stats.node();
            if !shape.may_touch(&node.bounds) {
                continue;
            }
            if S::RECORDS_NODES {
                stats.entered(index);
            }
            if node.is_leaf() {
                stats.leaf();
                stats.primitive_test();
                let e = &tlas.entities[node.slot as usize];
                if shape.touches_box(&e.bounds) {
                    stats.candidate();
                    return Some(EntityHandle { slot: node.slot, generation: e.generation });
                }
                continue;
            }
            // Right first, so the left child is walked first.
            stack[*len] = node.kids[1];
            stack[*len + 1] = node.kids[0];
            *len += 2;
        }
        None
    }
}

impl DynamicTlas {
    shape_queries! {
        id: EntityHandle,
        stats: TraversalStats,
        no_stats: crate::NoStats,
        iter: DynamicQueryIter<'_, Q>,
        iter_with_stats: DynamicQueryIter<'_, Q, S>,
        what: "handles of the entities whose true boxes",
    }

    /// The one walk behind the slice and callback forms: the iterator, run to the end or
    /// until `f` says stop.
    #[inline]
    fn visit<Q: Shape, S: TraversalStats>(
        &self,
        shape: &Q,
        stats: &mut S,
        mut f: impl FnMut(EntityHandle) -> bool,
    ) {
        for handle in self.walk(shape, stats) {
            if !f(handle) {
                return;
            }
        }
    }

    #[inline]
    fn walk<Q: Shape, S: TraversalStats>(&self, shape: Q, stats: S) -> DynamicQueryIter<'_, Q, S> {
        let mut stack = [0u32; STACK_SIZE];
        // An invalid shape, or an empty tree, walks nothing.
        let len = usize::from(self.root != NONE && shape.is_valid());
        stack[0] = self.root;
        DynamicQueryIter { tlas: self, shape, stack, len, stats }
    }
}
