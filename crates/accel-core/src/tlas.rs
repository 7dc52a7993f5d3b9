//! The entity TLAS: a BVH over entity boxes answering point and box queries.

use crate::bvh::{BuildError, BuildParams, Bvh, NoStats, OverlapIter, PrimitiveBoxes, TraversalStats};
use crate::query::{QueryResult, SliceSink};
use crate::update::{UpdateAction, UpdatePolicy, UpdateReport};
use crate::{Aabb3, Capsule};
use glam::Vec3;

/// A BVH over entity bounding boxes (field entities and geometry instances alike, in one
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

    /// Follows moved entities (entity `i` now has box `bounds[i]`) as `policy` says; the
    /// per-frame entry point of a moving scene. Allocates only when it rebuilds.
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildParams, EntityTlas, UpdateAction, UpdatePolicy, Vec3};
    /// let boxes: Vec<Aabb3> = (0..100).map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 1.0))).collect();
    /// let mut tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
    /// // Every box jumps far from its neighbours in the tree: a refit would fit badly.
    /// let moved: Vec<Aabb3> = (0..100).map(|i| boxes[(i * 37) % 100]).collect();
    /// let report = tlas.update(&moved, UpdatePolicy::Auto { max_sah_growth: 1.5 })?;
    /// assert_eq!(report.action, UpdateAction::Rebuilt);
    /// assert_eq!(report.sah_growth, 1.0);
    /// // Entity 27 now sits where entity 99 was (27 · 37 = 999).
    /// assert_eq!(tlas.iter_point(Vec3::splat(99.5)).collect::<Vec<_>>(), [27]);
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn update(&mut self, bounds: &[Aabb3], policy: UpdatePolicy) -> Result<UpdateReport, BuildError> {
        policy.check()?;
        let rebuild = match policy {
            UpdatePolicy::Rebuild => true,
            UpdatePolicy::Refit => false,
            UpdatePolicy::Auto { max_sah_growth } => {
                self.refit(bounds)?;
                self.bvh.sah_growth() > max_sah_growth
            }
        };
        if rebuild {
            *self = Self::build(bounds, &self.bvh.params().clone())?;
        } else if policy == UpdatePolicy::Refit {
            self.refit(bounds)?;
        }
        Ok(UpdateReport {
            action: if rebuild { UpdateAction::Rebuilt } else { UpdateAction::Refitted },
            sah_cost: self.bvh.sah_cost(),
            sah_growth: self.bvh.sah_growth(),
        })
    }

    /// Refits to moved entities (entity `i` now has box `bounds[i]`), keeping the tree's
    /// topology; no allocation. See [`Bvh::refit`].
    pub fn refit(&mut self, bounds: &[Aabb3]) -> Result<(), BuildError> {
        self.bvh.refit(bounds)?;
        for (slot, &id) in self.bvh.indices().iter().enumerate() {
            // An invalid box (inverted, NaN, infinite) is stored as the canonical empty box,
            // which overlaps nothing, so the entity drops out of every query.
            let b = bounds[id as usize];
            self.slot_bounds[slot] = if b.is_valid() { b } else { Aabb3::EMPTY };
        }
        Ok(())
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

    /// Ids of entities whose box overlaps the envelope of the segment `a → b` with radius
    /// bound `radius` (`Aabb3::from_segment(a, b).expand(radius)`), into `out`: the
    /// swept-segment pruning.
    #[inline]
    pub fn query_segment_envelope(&self, a: Vec3, b: Vec3, radius: f32, out: &mut [u32]) -> QueryResult {
        self.query_box_into(Capsule::new(a, b, radius).envelope(), out, &mut NoStats)
    }

    /// Ids of entities whose box comes within `radius` of the segment `a → b` (exact
    /// segment–box distance), into `out`: a subset of [`Self::query_segment_envelope`].
    #[inline]
    pub fn query_capsule(&self, capsule: &Capsule, out: &mut [u32]) -> QueryResult {
        self.query_capsule_with_stats(capsule, out, &mut NoStats)
    }

    /// [`Self::query_capsule`], counting the traversal into `stats`.
    #[inline]
    pub fn query_capsule_with_stats<S: TraversalStats>(
        &self,
        capsule: &Capsule,
        out: &mut [u32],
        stats: &mut S,
    ) -> QueryResult {
        let mut sink = SliceSink::new(out);
        self.visit_capsule(capsule, stats, |id| sink.push(id));
        sink.finish()
    }

    /// Calls `f` with the id of every entity whose box comes within the capsule's radius of
    /// its segment.
    #[inline]
    pub fn for_each_capsule(&self, capsule: &Capsule, mut f: impl FnMut(u32)) {
        self.visit_capsule(capsule, &mut NoStats, |id| {
            f(id);
            true
        });
    }

    #[inline]
    fn visit_capsule<S: TraversalStats>(&self, capsule: &Capsule, stats: &mut S, f: impl FnMut(u32) -> bool) {
        let envelope = capsule.envelope();
        self.bvh.visit_ids(
            |b| b.overlaps(&envelope) && capsule.may_overlap_node(b),
            |slot| capsule.overlaps_aabb(&self.slot_bounds[slot]),
            stats,
            f,
        );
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
    fn visit_box<S: TraversalStats>(&self, query: Aabb3, stats: &mut S, f: impl FnMut(u32) -> bool) {
        self.bvh.visit_ids(|b| b.overlaps(&query), |slot| self.slot_bounds[slot].overlaps(&query), stats, f);
    }
}
