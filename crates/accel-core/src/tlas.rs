//! The entity TLAS: a BVH over entity boxes answering shape queries.

use crate::bvh::{BuildError, BuildParams, Bvh, TraversalStats};
use crate::file::Slab;
use crate::query::{
    Placement, QueryIter, QueryResult, SliceSink, Slots, cross_leaf_pairs, self_leaf_pairs, shape_queries,
    slot_pairs, visit_slots,
};
use crate::update::{UpdateAction, UpdateError, UpdatePolicy, UpdateReport};

mod stored;
use crate::{Aabb3, Affine3A, NoStats, Shape};

/// A BVH over entity bounding boxes (field entities and geometry instances alike, in one
/// type). Entity ids are the boxes' indices in the slice it was built from.
///
/// It answers every [`Shape`] — a point (boxes that contain it), an [`Aabb3`] (boxes
/// that overlap it), a [`Capsule`](crate::Capsule) (boxes within its radius of its
/// segment), or one of yours — in three forms that allocate nothing: into a slice
/// ([`Self::query`], with a [`QueryResult`]), through a callback
/// ([`Self::for_each`]) and as an iterator ([`Self::iter`]), each with a `_with_stats`
/// twin. Ids come in traversal order; sort them if you need them ordered. Entities with
/// invalid boxes (NaN, infinite, empty) are never returned, and an invalid shape (a NaN
/// point) returns nothing. Boundaries count: touching is overlapping.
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
/// let r = tlas.query(Vec3::splat(0.75), &mut out);
/// let mut ids = out[..r.count].to_vec();
/// ids.sort();
/// assert_eq!(ids, [0, 1]);
/// assert!(!r.truncated);
/// let far: Vec<u32> = tlas.iter(Aabb3::new(Vec3::splat(4.0), Vec3::splat(5.0))).collect();
/// assert_eq!(far, [2]);
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct EntityTlas {
    bvh: Bvh,
    /// Entity boxes in slot order, so leaves read them contiguously.
    slot_bounds: Slab<Aabb3>,
    /// The entities the build left out (invalid boxes), in order: with the slots' ids
    /// they name every entity once, so a saved TLAS's entity count ([`Self::len`]) is
    /// bounded by what its file holds. Usually empty.
    excluded: Slab<u32>,
}

impl crate::query::iter_sealed::Sealed for EntityTlas {}

impl Slots for EntityTlas {
    #[inline]
    fn slot_bvh(&self) -> &Bvh {
        &self.bvh
    }
    #[inline]
    fn slot_touches<Q: Shape>(&self, slot: usize, shape: &Q) -> bool {
        shape.touches_box(&self.slot_bounds[slot])
    }
}

impl EntityTlas {
    /// Builds the TLAS over `bounds` (entity `i` has box `bounds[i]`).
    pub fn build(bounds: &[Aabb3], params: &BuildParams) -> Result<Self, BuildError> {
        let bvh = Bvh::build(bounds, params)?;
        let slot_bounds = bvh.indices().iter().map(|&i| bounds[i as usize]).collect();
        // What `Bvh::build` leaves out.
        let excluded: Vec<u32> =
            (0..bounds.len() as u32).filter(|&i| !bounds[i as usize].is_valid()).collect();
        Ok(Self { bvh, slot_bounds, excluded: excluded.into() })
    }

    /// Follows moved entities (entity `i` now has box `bounds[i]`) as `policy` says; the
    /// per-frame entry point of a moving scene. Allocates only when it rebuilds.
    ///
    /// Entities may come and go: when `bounds` has a different length than the TLAS was
    /// built over, every policy builds a fresh tree over `bounds` and reports
    /// [`UpdateAction::Resized`] (a refit can only follow the entities it has). Where
    /// entities appear and disappear every frame, a [`DynamicTlas`](crate::DynamicTlas)
    /// inserts and removes them without a rebuild.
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
    /// assert_eq!(tlas.iter(Vec3::splat(99.5)).collect::<Vec<_>>(), [27]);
    /// // Ten entities leave: even a refit policy follows, by building afresh.
    /// let report = tlas.update(&moved[..90], UpdatePolicy::Refit)?;
    /// assert_eq!(report.action, UpdateAction::Resized);
    /// assert_eq!(tlas.len(), 90);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn update(&mut self, bounds: &[Aabb3], policy: UpdatePolicy) -> Result<UpdateReport, UpdateError> {
        policy.check()?;
        if bounds.len() != self.len() || self.gains_excluded(bounds) {
            // Entities came or went — or one left out of the build for an invalid box has a
            // valid one now, which a refit cannot take in: a refit keeps the tree's
            // entities, so every policy builds afresh. For entities that come and go every
            // frame, see `DynamicTlas`.
            *self = Self::build(bounds, &self.bvh.params().clone())?;
            return Ok(UpdateReport {
                action: UpdateAction::Resized,
                sah_cost: self.bvh.sah_cost(),
                sah_growth: self.bvh.sah_growth(),
            });
        }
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

    /// Whether an entity the build left out (its box was invalid) has a valid box in
    /// `bounds`: more valid boxes than valid ones in the tree. One pass, no allocation.
    fn gains_excluded(&self, bounds: &[Aabb3]) -> bool {
        if self.bvh.excluded() == 0 {
            return false;
        }
        let valid = bounds.iter().filter(|b| b.is_valid()).count();
        let in_tree = self.bvh.indices().iter().filter(|&&id| bounds[id as usize].is_valid()).count();
        valid > in_tree
    }

    /// Refits to moved entities (entity `i` now has box `bounds[i]`), keeping the tree's
    /// topology; no allocation. See [`Bvh::refit`].
    pub fn refit(&mut self, bounds: &[Aabb3]) -> Result<(), UpdateError> {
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

    shape_queries! {
        id: u32,
        stats: TraversalStats,
        no_stats: crate::NoStats,
        iter: QueryIter<'_, Self, Q>,
        iter_with_stats: QueryIter<'_, Self, Q, S>,
        what: "ids of the entities whose boxes",
    }

    /// Calls `f(a, b)` for every pair of entities whose boxes overlap (touching counts),
    /// `a < b`, each pair once and no entity with itself: the broadphase of a physics step.
    /// The tree is walked against itself, so subtrees apart are never opened; the order is
    /// the walk's, the same on every call. Allocates nothing.
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildParams, EntityTlas, Vec3};
    /// let boxes: Vec<Aabb3> = (0..10).map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 1.5))).collect();
    /// let tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
    /// let mut pairs = Vec::new();
    /// tlas.for_each_pair(|a, b| pairs.push((a, b)));
    /// pairs.sort();
    /// // Each box reaches its neighbour's corner, no further.
    /// assert_eq!(pairs, (0..9).map(|i| (i, i + 1)).collect::<Vec<_>>());
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    #[inline]
    pub fn for_each_pair(&self, f: impl FnMut(u32, u32)) {
        self.for_each_pair_with_stats(f, &mut NoStats);
    }

    /// [`Self::for_each_pair`], counting the walk into `stats`: node pairs tested as
    /// nodes, leaf pairs as leaves, entity pairs tested and found as primitive tests and
    /// candidates.
    #[inline]
    pub fn for_each_pair_with_stats<S: TraversalStats>(&self, mut f: impl FnMut(u32, u32), stats: &mut S) {
        self.visit_pairs(stats, |a, b| {
            f(a, b);
            false
        });
    }

    /// The pairs of [`Self::for_each_pair`] written to the front of `out`; the
    /// [`QueryResult`] says how many, and whether `out` was too small for them all (the
    /// walk stops when it is full).
    #[inline]
    pub fn pairs(&self, out: &mut [(u32, u32)]) -> QueryResult {
        self.pairs_with_stats(out, &mut NoStats)
    }

    /// [`Self::pairs`], counting the walk into `stats`.
    #[inline]
    pub fn pairs_with_stats<S: TraversalStats>(&self, out: &mut [(u32, u32)], stats: &mut S) -> QueryResult {
        let mut sink = SliceSink::new(out);
        self.visit_pairs(stats, |a, b| !sink.push((a, b)));
        sink.finish()
    }

    /// Calls `f(a, b)` for every entity `a` of this TLAS and `b` of `other` whose boxes
    /// overlap, `other` being placed in this TLAS's space by `self_from_other` (the
    /// identity when both are in one space). Under a rotation the test is exact — box
    /// against turned box ([`Aabb3::overlaps_placed`]) — not of the turned box's bounds.
    /// The order is the walk's, the same on every call. Allocates nothing.
    ///
    /// ```
    /// use accel_core::{Aabb3, Affine3A, BuildParams, EntityTlas, Vec3};
    /// let unit = Aabb3::new(Vec3::ZERO, Vec3::ONE);
    /// let row: Vec<Aabb3> = (0..4).map(|i| Aabb3::new(unit.min + Vec3::X * 2.0 * i as f32, unit.max + Vec3::X * 2.0 * i as f32)).collect();
    /// let a = EntityTlas::build(&row, &BuildParams::sah())?;
    /// let b = EntityTlas::build(&[unit], &BuildParams::sah())?;
    /// // b's box moved to x = 4.5..5.5: it overlaps a's boxes 2 (4..5), not 3 (6..7).
    /// let mut found = Vec::new();
    /// a.for_each_pair_between(&b, &Affine3A::from_translation(Vec3::new(4.5, 0.0, 0.0)), |i, j| found.push((i, j)));
    /// assert_eq!(found, [(2, 0)]);
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    #[inline]
    pub fn for_each_pair_between(
        &self,
        other: &EntityTlas,
        self_from_other: &Affine3A,
        f: impl FnMut(u32, u32),
    ) {
        self.for_each_pair_between_with_stats(other, self_from_other, f, &mut NoStats);
    }

    /// [`Self::for_each_pair_between`], counting the walk into `stats`.
    #[inline]
    pub fn for_each_pair_between_with_stats<S: TraversalStats>(
        &self,
        other: &EntityTlas,
        self_from_other: &Affine3A,
        mut f: impl FnMut(u32, u32),
        stats: &mut S,
    ) {
        self.visit_pairs_between(other, self_from_other, stats, |a, b| {
            f(a, b);
            false
        });
    }

    /// The pairs of [`Self::for_each_pair_between`] written to the front of `out`, with a
    /// [`QueryResult`] as [`Self::pairs`] has.
    #[inline]
    pub fn pairs_between(
        &self,
        other: &EntityTlas,
        self_from_other: &Affine3A,
        out: &mut [(u32, u32)],
    ) -> QueryResult {
        self.pairs_between_with_stats(other, self_from_other, out, &mut NoStats)
    }

    /// [`Self::pairs_between`], counting the walk into `stats`.
    #[inline]
    pub fn pairs_between_with_stats<S: TraversalStats>(
        &self,
        other: &EntityTlas,
        self_from_other: &Affine3A,
        out: &mut [(u32, u32)],
        stats: &mut S,
    ) -> QueryResult {
        let mut sink = SliceSink::new(out);
        self.visit_pairs_between(other, self_from_other, stats, |a, b| !sink.push((a, b)));
        sink.finish()
    }

    /// The self-pair walk behind both forms: `found(a, b)`, `a < b`, returns `true` to stop.
    fn visit_pairs<S: TraversalStats>(&self, stats: &mut S, mut found: impl FnMut(u32, u32) -> bool) {
        let ids = self.bvh.indices();
        self_leaf_pairs(&self.bvh, stats, |a, b, stats| {
            // Two leaves of one tree have one slot range only when they are one leaf.
            let same_leaf = a == b;
            slot_pairs(
                a,
                b,
                same_leaf,
                stats,
                |i, j| self.slot_bounds[i].overlaps(&self.slot_bounds[j]),
                |i, j| {
                    let (x, y) = (ids[i], ids[j]);
                    found(x.min(y), x.max(y))
                },
            )
        });
    }

    /// The walk over two TLASes behind both forms of the pairs between them.
    fn visit_pairs_between<S: TraversalStats>(
        &self,
        other: &EntityTlas,
        self_from_other: &Affine3A,
        stats: &mut S,
        mut found: impl FnMut(u32, u32) -> bool,
    ) {
        let placement = Placement::of(self_from_other);
        let (ids_a, ids_b) = (self.bvh.indices(), other.bvh.indices());
        cross_leaf_pairs(&self.bvh, &other.bvh, placement, stats, |_, a, b, stats| {
            slot_pairs(
                a,
                b,
                false,
                stats,
                |i, j| match placement {
                    Placement::Same => self.slot_bounds[i].overlaps(&other.slot_bounds[j]),
                    Placement::Affine(m) => self.slot_bounds[i].overlaps_placed(&other.slot_bounds[j], &m),
                },
                |i, j| found(ids_a[i], ids_b[j]),
            )
        });
    }

    /// The box of the entity in `slot` (leaf order).
    #[inline]
    pub(crate) fn slot_box(&self, slot: usize) -> &Aabb3 {
        &self.slot_bounds[slot]
    }

    /// The one overlap walk behind the slice and callback forms.
    #[inline]
    fn visit<Q: Shape, S: TraversalStats>(&self, shape: &Q, stats: &mut S, f: impl FnMut(u32) -> bool) {
        visit_slots(self, shape, stats, f);
    }

    #[inline]
    fn walk<Q: Shape, S: TraversalStats>(&self, shape: Q, stats: S) -> QueryIter<'_, Self, Q, S> {
        QueryIter::new(self, shape, stats)
    }
}
