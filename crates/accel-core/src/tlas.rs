//! The entity TLAS: a BVH over entity boxes answering shape queries.

use crate::bvh::{BuildError, BuildParams, Bvh, TraversalStats};
use crate::query::{QueryIter, Slots, shape_queries, visit_slots};
use crate::update::{UpdateAction, UpdateError, UpdatePolicy, UpdateReport};
use crate::{Aabb3, Shape};

/// A BVH over entity bounding boxes (field entities and geometry instances alike, in one
/// type). Entity ids are the boxes' indices in the slice it was built from.
///
/// It answers every [`Shape`] — a point (boxes that contain it), an [`Aabb3`] (boxes
/// that overlap it), a [`Capsule`](crate::Capsule) (boxes within its radius of its
/// segment), or one of yours — in three forms that allocate nothing: into a slice
/// ([`Self::query`], with a [`QueryResult`](crate::QueryResult)), through a callback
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
    slot_bounds: Vec<Aabb3>,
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
        Ok(Self { bvh, slot_bounds })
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
        if bounds.len() != self.len() {
            // Entities came or went: a refit keeps the tree's entities, so every policy
            // builds afresh over the new ones (ids are indices, so they are renumbered
            // anyway). For entities that come and go every frame, see `DynamicTlas`.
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
