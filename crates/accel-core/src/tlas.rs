//! The entity TLAS: a BVH over entity boxes answering point and box queries.

use crate::Aabb3;
use crate::bvh::{
    BuildError, BuildParams, Bvh, NoStats, OverlapIter, OverlapWalker, PrimitiveBoxes, TraversalStats,
};
use crate::query::{QueryResult, SliceSink};
use glam::Vec3;

/// A BVH over entity bounding boxes (the specification's FieldTLAS and GeometryTLAS in one
/// type). Entity ids are the boxes' indices in the slice it was built from.
///
/// Every query comes in three forms that allocate nothing: into a slice (returns a
/// [`QueryResult`]), through a callback, and as an iterator. Ids come in traversal order;
/// sort them if you need them ordered. Entities with invalid boxes (NaN, infinite, empty)
/// are never returned, and a NaN query point or box returns nothing.
///
/// ```
/// use accel_core::{Aabb3, BuildParams, EntityTlas, Vec3};
/// let boxes = [
///     Aabb3::new(Vec3::ZERO, Vec3::ONE),
///     Aabb3::new(Vec3::splat(0.5), Vec3::splat(2.0)),
///     Aabb3::new(Vec3::splat(5.0), Vec3::splat(6.0)),
/// ];
/// let tlas = EntityTlas::build(&boxes, &BuildParams::median())?;
/// let mut out = [0u32; 8];
/// let r = tlas.query_point(Vec3::splat(0.75), &mut out);
/// let mut ids = out[..r.count].to_vec();
/// ids.sort();
/// assert_eq!(ids, [0, 1]);
/// assert!(!r.truncated);
/// let far: Vec<u32> = tlas.iter_aabb(Aabb3::new(Vec3::splat(4.0), Vec3::splat(5.0))).collect();
/// assert_eq!(far, [2]);
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct EntityTlas {
    bvh: Bvh,
    /// Entity boxes in slot order, so leaves read them contiguously.
    slot_bounds: Vec<Aabb3>,
}

impl PrimitiveBoxes for EntityTlas {
    #[inline]
    fn bvh(&self) -> &Bvh {
        &self.bvh
    }
    #[inline]
    fn slot_bounds(&self, slot: usize) -> Aabb3 {
        self.slot_bounds[slot]
    }
}

impl EntityTlas {
    /// Builds the TLAS over `bounds` (entity `i` has box `bounds[i]`).
    pub fn build(bounds: &[Aabb3], params: &BuildParams) -> Result<Self, BuildError> {
        let bvh = Bvh::build(bounds, params)?;
        let slot_bounds = bvh.indices().iter().map(|&i| bounds[i as usize]).collect();
        Ok(Self { bvh, slot_bounds })
    }

    /// The underlying BVH (for statistics, validation and drawing).
    #[inline]
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// Entities the TLAS was built over (invalid ones included).
    #[inline]
    pub fn len(&self) -> usize {
        self.bvh.input_count()
    }

    /// True when built over no entities.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Ids of entities whose box contains `p` (boundary included), into `out`.
    #[inline]
    pub fn query_point(&self, p: Vec3, out: &mut [u32]) -> QueryResult {
        self.query_box_into(Aabb3::new(p, p), out, &mut NoStats)
    }

    /// [`Self::query_point`], counting the traversal into `stats`.
    #[inline]
    pub fn query_point_with_stats<S: TraversalStats>(
        &self,
        p: Vec3,
        out: &mut [u32],
        stats: &mut S,
    ) -> QueryResult {
        self.query_box_into(Aabb3::new(p, p), out, stats)
    }

    /// Calls `f` with the id of every entity whose box contains `p`.
    #[inline]
    pub fn for_each_point(&self, p: Vec3, f: impl FnMut(u32)) {
        self.for_each_box(Aabb3::new(p, p), f, &mut NoStats);
    }

    /// Iterates the ids of entities whose box contains `p`.
    #[inline]
    pub fn iter_point(&self, p: Vec3) -> OverlapIter<'_, Self> {
        OverlapIter::new(self, Aabb3::new(p, p))
    }

    /// Ids of entities whose box overlaps `query` (touching counts), into `out`.
    #[inline]
    pub fn query_aabb(&self, query: Aabb3, out: &mut [u32]) -> QueryResult {
        self.query_box_into(query, out, &mut NoStats)
    }

    /// [`Self::query_aabb`], counting the traversal into `stats`.
    #[inline]
    pub fn query_aabb_with_stats<S: TraversalStats>(
        &self,
        query: Aabb3,
        out: &mut [u32],
        stats: &mut S,
    ) -> QueryResult {
        self.query_box_into(query, out, stats)
    }

    /// Calls `f` with the id of every entity whose box overlaps `query`.
    #[inline]
    pub fn for_each_aabb(&self, query: Aabb3, f: impl FnMut(u32)) {
        self.for_each_box(query, f, &mut NoStats);
    }

    /// [`Self::for_each_aabb`], counting the traversal into `stats`.
    #[inline]
    pub fn for_each_aabb_with_stats<S: TraversalStats>(
        &self,
        query: Aabb3,
        f: impl FnMut(u32),
        stats: &mut S,
    ) {
        self.for_each_box(query, f, stats);
    }

    /// Iterates the ids of entities whose box overlaps `query`.
    #[inline]
    pub fn iter_aabb(&self, query: Aabb3) -> OverlapIter<'_, Self> {
        OverlapIter::new(self, query)
    }

    #[inline]
    fn for_each_box<S: TraversalStats>(&self, query: Aabb3, mut f: impl FnMut(u32), stats: &mut S) {
        self.visit_box(query, stats, |id| {
            f(id);
            true
        });
    }

    #[inline]
    fn query_box_into<S: TraversalStats>(&self, query: Aabb3, out: &mut [u32], stats: &mut S) -> QueryResult {
        let mut sink = SliceSink::new(out);
        self.visit_box(query, stats, |id| sink.push(id));
        sink.finish()
    }

    /// The one overlap walk behind every form: `f` gets each id and returns whether to go on.
    #[inline]
    fn visit_box<S: TraversalStats>(&self, query: Aabb3, stats: &mut S, mut f: impl FnMut(u32) -> bool) {
        let mut walker = OverlapWalker::new();
        let ids = self.bvh.indices();
        while let Some(slot) = walker.next_slot(
            &self.bvh,
            &mut |b: &Aabb3| b.overlaps(&query),
            &mut |slot| self.slot_bounds[slot].overlaps(&query),
            stats,
        ) {
            if !f(ids[slot]) {
                return;
            }
        }
    }
}
