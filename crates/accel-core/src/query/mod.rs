//! The one query API every structure shares: shapes ([`Shape`]) answered in three forms
//! that allocate nothing — into a slice (with a [`QueryResult`]), through a callback, and
//! as an iterator — each with a `_with_stats` twin that counts the walk.

mod batch;
mod iter;
mod nearest;
mod pairs;
mod shape;

pub(crate) use batch::{MIN_PACKET_RAYS, PACKET_RAYS, coherent, may_be_coherent};
pub use iter::QueryIter;
pub(crate) use iter::{Slots, sealed as iter_sealed, visit_slots};
pub use nearest::{ClosestPoint, Nearest};
pub(crate) use nearest::{box_distance_squared, nearest_walk, search_radius_squared};
pub(crate) use pairs::{Placement, cross_leaf_pairs, cross_pair_reached, self_leaf_pairs, slot_pairs};
pub use shape::Shape;

/// Outcome of a query that writes ids into a caller-provided slice.
///
/// `count` ids were written to the front of the slice. When `truncated` is true the slice
/// was full and at least one more result exists: the query stopped there rather than drop
/// results silently. Nothing is ever written past the slice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryResult {
    /// Ids written.
    pub count: usize,
    /// True when more results existed than the slice could hold.
    pub truncated: bool,
}

/// Pushes ids into a fixed slice, noting overflow.
pub(crate) struct SliceSink<'a, T> {
    out: &'a mut [T],
    result: QueryResult,
}

impl<'a, T> SliceSink<'a, T> {
    #[inline]
    pub(crate) fn new(out: &'a mut [T]) -> Self {
        Self { out, result: QueryResult::default() }
    }

    /// Stores `id`; returns `false` (and marks truncation) when the slice is full.
    #[inline]
    pub(crate) fn push(&mut self, id: T) -> bool {
        match self.out.get_mut(self.result.count) {
            Some(slot) => {
                *slot = id;
                self.result.count += 1;
                true
            }
            None => {
                self.result.truncated = true;
                false
            }
        }
    }

    #[inline]
    pub(crate) fn finish(self) -> QueryResult {
        self.result
    }
}

/// The shape-query methods of a structure, written once: `query`, `for_each` and `iter`,
/// each with its `_with_stats` twin, all around the structure's own
/// `fn visit<Q: Shape, S>(&self, shape: &Q, stats: &mut S, f: impl FnMut(Id) -> bool)`
/// (which must return at once for an invalid shape) and `fn walk<Q, S>(&self, shape: Q,
/// stats: S) -> Iter` (the structure's iterator).
macro_rules! shape_queries {
    (
        id: $id:ty,
        stats: $stats:path,
        no_stats: $no:expr,
        iter: $iter:ty,
        iter_with_stats: $iter_s:ty,
        what: $what:literal $(,)?
    ) => {
        #[doc = concat!("The ", $what, " that touch `shape` (a point, an [`Aabb3`](crate::Aabb3), a [`Capsule`](crate::Capsule) or any [`Shape`](crate::Shape)), written to the front of `out` in traversal order. The [`QueryResult`](crate::QueryResult) says how many, and whether `out` was too small for them all.")]
        #[inline]
        pub fn query<Q: $crate::Shape>(&self, shape: Q, out: &mut [$id]) -> $crate::QueryResult {
            self.query_with_stats(shape, out, &mut $no)
        }

        /// [`Self::query`], counting the walk into `stats`.
        #[inline]
        pub fn query_with_stats<Q: $crate::Shape, S: $stats>(
            &self,
            shape: Q,
            out: &mut [$id],
            stats: &mut S,
        ) -> $crate::QueryResult {
            let mut sink = $crate::query::SliceSink::new(out);
            self.visit(&shape, stats, |id| sink.push(id));
            sink.finish()
        }

        #[doc = concat!("Calls `f` with each of the ", $what, " that touch `shape`, in traversal order.")]
        #[inline]
        pub fn for_each<Q: $crate::Shape>(&self, shape: Q, f: impl FnMut($id)) {
            self.for_each_with_stats(shape, f, &mut $no);
        }

        /// [`Self::for_each`], counting the walk into `stats`.
        #[inline]
        pub fn for_each_with_stats<Q: $crate::Shape, S: $stats>(
            &self,
            shape: Q,
            mut f: impl FnMut($id),
            stats: &mut S,
        ) {
            self.visit(&shape, stats, |id| {
                f(id);
                true
            });
        }

        #[doc = concat!("Iterates the ", $what, " that touch `shape`, in traversal order; the walk advances as the iterator does, so stopping early saves the rest.")]
        #[inline]
        pub fn iter<Q: $crate::Shape>(&self, shape: Q) -> $iter {
            self.walk(shape, $no)
        }

        /// [`Self::iter`], counting the walk into `stats`: pass `&mut stats` to read the
        /// counts once the iterator is dropped, or an owned sink and read the iterator's
        /// `stats()`.
        #[inline]
        pub fn iter_with_stats<Q: $crate::Shape, S: $stats>(&self, shape: Q, stats: S) -> $iter_s {
            self.walk(shape, stats)
        }
    };
}
pub(crate) use shape_queries;
