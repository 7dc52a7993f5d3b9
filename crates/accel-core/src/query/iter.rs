//! The iterator form of a one-level structure's shape queries.

use super::Shape;
use crate::bvh::{Bvh, NoStats, OverlapWalker, TraversalStats};

/// What a one-level structure (an [`EntityTlas`](crate::EntityTlas), a
/// [`TriangleBlas`](crate::TriangleBlas)) gives a shape walk: its BVH, and the exact test
/// of the primitive in a slot. Sealed: it names the structures [`QueryIter`] walks.
pub trait Slots: sealed::Sealed {
    /// The structure's BVH.
    #[doc(hidden)]
    fn slot_bvh(&self) -> &Bvh;
    /// Whether the primitive in `slot` touches `shape`.
    #[doc(hidden)]
    fn slot_touches<Q: Shape>(&self, slot: usize, shape: &Q) -> bool;
}

pub(crate) mod sealed {
    /// Keeps [`super::Slots`] to this crate's structures.
    pub trait Sealed {}
}

/// The overlap walk behind the slice and callback forms of a one-level structure: `f` gets
/// each id and returns whether to go on. An invalid shape walks nothing.
#[inline]
pub(crate) fn visit_slots<P: Slots, Q: Shape, S: TraversalStats>(
    structure: &P,
    shape: &Q,
    stats: &mut S,
    f: impl FnMut(u32) -> bool,
) {
    if shape.is_valid() {
        structure.slot_bvh().visit_ids(
            |b| shape.may_touch(b),
            |slot| structure.slot_touches(slot, shape),
            stats,
            f,
        );
    }
}

/// Iterator over the ids that a shape query on a one-level structure finds, in
/// traversal order; from [`EntityTlas::iter`](crate::EntityTlas::iter) and
/// [`TriangleBlas::iter`](crate::TriangleBlas::iter). The walk lives inside it (a fixed
/// stack, no allocation) and advances as it is advanced.
pub struct QueryIter<'a, P: Slots, Q: Shape, S: TraversalStats = NoStats> {
    structure: &'a P,
    shape: Q,
    walker: OverlapWalker,
    stats: S,
}

impl<'a, P: Slots, Q: Shape, S: TraversalStats> QueryIter<'a, P, Q, S> {
    #[inline]
    pub(crate) fn new(structure: &'a P, shape: Q, stats: S) -> Self {
        let walker = if shape.is_valid() { OverlapWalker::new() } else { OverlapWalker::finished() };
        Self { structure, shape, walker, stats }
    }

    /// The walk's counts so far.
    #[inline]
    pub fn stats(&self) -> &S {
        &self.stats
    }
}

impl<P: Slots, Q: Shape, S: TraversalStats> Iterator for QueryIter<'_, P, Q, S> {
    type Item = u32;

    #[inline]
    fn next(&mut self) -> Option<u32> {
        let Self { structure, shape, walker, stats } = self;
        let bvh = structure.slot_bvh();
        let slot = walker.next_slot(
            bvh,
            &mut |b| shape.may_touch(b),
            &mut |slot| structure.slot_touches(slot, &*shape),
            stats,
        )?;
        Some(bvh.indices()[slot])
    }
}
