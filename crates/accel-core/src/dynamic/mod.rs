//! An incremental tree over entity boxes: insert, remove and move one entity at a time,
//! without rebuilding (Bittner's branch-and-bound insertion, as in Box2D's dynamic tree,
//! kept shallow and cheap by local tree rotations).
//!
//! One concept per file: [`pool`] holds the nodes and the handle table, [`insert`] finds
//! a new leaf's best sibling, [`remove`] unlinks a leaf, [`rotate`] refits the path to
//! the root and rotates on the way, [`query`] answers the shape queries.

mod insert;
mod pool;
mod query;
mod remove;
mod rotate;

pub use query::DynamicQueryIter;

use crate::Aabb3;
use pool::{Entity, NONE, Node};
use std::collections::BinaryHeap;

/// A stable name for an entity of a [`DynamicTlas`], valid from [`DynamicTlas::insert`]
/// until [`DynamicTlas::remove`], whatever else is inserted, moved or removed meanwhile.
///
/// A handle is a slot and a generation. A removed entity's slot is reused by a later
/// insert (the most recently freed slot first), with its generation raised, so the old handle stays dead: every method given
/// it answers [`DynamicError::UnknownHandle`] (or `None`) instead of reaching the new
/// entity. A slot whose generation would wrap is retired instead of reused. Handles are
/// only meaningful to the tree that gave them out.
#[derive(Copy, Clone, Eq, PartialEq, Hash, Debug, PartialOrd, Ord)]
pub struct EntityHandle {
    slot: u32,
    generation: u32,
}

impl EntityHandle {
    /// The handle of `slot` at `generation` (for the twin, which follows the same rule).
    #[inline]
    pub(crate) fn from_parts(slot: u32, generation: u32) -> Self {
        Self { slot, generation }
    }

    /// The slot: dense, below the most entities ever alive at once, reused after a
    /// remove (so an index into your own per-entity arrays).
    #[inline]
    pub fn slot(self) -> u32 {
        self.slot
    }

    /// How many times the slot was reused before this handle was given out.
    #[inline]
    pub fn generation(self) -> u32 {
        self.generation
    }
}

/// Why a [`DynamicTlas`] refused an operation or failed [`DynamicTlas::validate`];
/// nothing changed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DynamicError {
    /// The handle was removed, belongs to an older occupant of its slot, or names a slot
    /// this tree never gave out. (A handle carries no tree identity: one from another
    /// tree whose slot and generation match names this tree's entity there.)
    #[error("entity {0:?} is not in the tree")]
    UnknownHandle(EntityHandle),
    /// A fat margin that is not a finite number ≥ 0.
    #[error("the margin must be a finite number >= 0")]
    InvalidMargin,
    /// More entities than a tree can name (2³¹ alive at once).
    #[error("the tree is full")]
    Full,
    /// [`DynamicTlas::validate`] found a broken invariant (a bug in the tree, never the
    /// input's fault).
    #[error("node {node}: {what}")]
    Invariant {
        /// The node where it was found.
        node: u32,
        /// What is wrong.
        what: &'static str,
    },
}

/// Which local rotations a [`DynamicTlas`] makes on the path from a changed leaf to the
/// root. Each rotation swaps a child of a node with a grandchild under its other child,
/// which keeps the node's box and changes one inner box.
///
/// Measured on 10⁵ random inserts, removes and moves over 10⁴ live entities (see
/// `docs/PERFORMANCE.md`): [`Self::Sah`] keeps the SAH cost closest to a fresh SAH
/// build, so it is the default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Rotations {
    /// Kopta et al. 2012: the swap that lowers the changed inner area most, among those
    /// that do not make the subtree taller; a node whose children's heights differ by
    /// more than one is first balanced, so sorted input cannot grow a chain.
    #[default]
    Sah,
    /// Box2D's height balancing only: a node is rotated when its children's heights
    /// differ by more than one.
    Balance,
    /// No rotations (insertion alone decides the shape); for comparison. Depth is still
    /// bounded: a tree past [`MAX_DEPTH`](crate::MAX_DEPTH) is rebuilt balanced.
    None,
}

/// A BVH over entity boxes that changes one entity at a time: [`insert`](Self::insert)
/// gives a stable [`EntityHandle`], [`set_bounds`](Self::set_bounds) moves an entity,
/// [`remove`](Self::remove) takes it out, each in time proportional to the tree's depth
/// (plus the insertion search), never a rebuild. The tree for entities that appear and
/// disappear all the time, where an [`EntityTlas`](crate::EntityTlas) would rebuild.
///
/// It answers every [`Shape`](crate::Shape) like an `EntityTlas` does — into a slice
/// ([`Self::query`]), through a callback ([`Self::for_each`]), as an iterator
/// ([`Self::iter`]), each with a `_with_stats` twin, none allocating — reporting handles
/// in traversal order. Leaves hold one entity each.
///
/// **Fat margin.** [`Self::with_margin`] stores each box grown by a margin, so a move
/// that stays inside the stored box leaves the tree alone (no search, no refit).
/// Queries still test the true box, so results are exact either way. The tree's own
/// figures ([`Self::sah_cost`]) are of the stored boxes.
///
/// **Invalid boxes** (NaN, infinite, empty: [`Aabb3::is_valid`]) are kept by their
/// handle but stay out of the tree: no query returns them and they cost nothing; moving
/// the entity to a valid box puts it back.
///
/// **Depth.** Rotations ([`Rotations`]) keep the tree near balanced; should any sequence
/// push a leaf past [`MAX_DEPTH`](crate::MAX_DEPTH), the tree is rebuilt balanced (a
/// safety net: never seen on random or sorted input), so query stacks cannot overflow.
///
/// ```
/// use accel_core::{reference, Aabb3, DynamicTlas, Vec3};
/// let unit = |x: f32| Aabb3::new(Vec3::splat(x), Vec3::splat(x + 1.0));
/// let mut tlas = DynamicTlas::with_margin(0.5)?;
/// let a = tlas.insert(unit(0.0))?;
/// let b = tlas.insert(unit(0.5))?;
/// let c = tlas.insert(unit(10.0))?;
/// let mut out = [a; 8];
/// let r = tlas.query(Vec3::splat(0.75), &mut out);
/// let mut hits = out[..r.count].to_vec();
/// hits.sort();
/// assert_eq!(hits, [a, b]);
///
/// // A small move stays inside c's fat box; the query tests the true box.
/// tlas.set_bounds(c, unit(10.25))?;
/// assert_eq!(tlas.iter(Vec3::splat(10.1)).count(), 0);
/// assert_eq!(tlas.iter(Vec3::splat(11.2)).collect::<Vec<_>>(), [c]);
///
/// assert_eq!(tlas.remove(a)?, unit(0.0));
/// assert!(tlas.remove(a).is_err()); // removed handles stay dead
/// assert_eq!(tlas.len(), 2);
///
/// // The brute-force twin answers the same.
/// let mut twin = reference::DynamicTlas::new();
/// let (b2, c2) = (twin.insert(unit(0.5)), twin.insert(unit(10.25)));
/// assert_eq!(twin.query(Vec3::splat(0.75)), [b2]);
/// assert_eq!(twin.query(Vec3::splat(11.2)), [c2]);
/// # Ok::<(), accel_core::DynamicError>(())
/// ```
#[derive(Clone, Debug)]
pub struct DynamicTlas {
    nodes: Vec<Node>,
    free_nodes: Vec<u32>,
    entities: Vec<Entity>,
    free_slots: Vec<u32>,
    root: u32,
    live: usize,
    margin: f32,
    rotations: Rotations,
    /// The insertion search's queue, kept between inserts so that they do not allocate
    /// once it has grown.
    heap: BinaryHeap<insert::Candidate>,
    rebalances: u64,
}

impl Default for DynamicTlas {
    fn default() -> Self {
        Self::new()
    }
}

/// Entities a tree may hold at once: nodes (two per entity) are named by `u32`, with
/// `u32::MAX` kept for "none".
const MAX_ENTITIES: usize = 1 << 31;

impl DynamicTlas {
    /// An empty tree storing true boxes (margin 0) with [`Rotations::Sah`].
    pub fn new() -> Self {
        Self {
            nodes: Vec::new(),
            free_nodes: Vec::new(),
            entities: Vec::new(),
            free_slots: Vec::new(),
            root: NONE,
            live: 0,
            margin: 0.0,
            rotations: Rotations::default(),
            heap: BinaryHeap::new(),
            rebalances: 0,
        }
    }

    /// An empty tree storing each box grown by `margin` on every side, so moves of up to
    /// `margin` leave the tree alone. Fails for a margin that is negative, NaN or
    /// infinite.
    pub fn with_margin(margin: f32) -> Result<Self, DynamicError> {
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(DynamicError::InvalidMargin);
        }
        Ok(Self { margin, ..Self::new() })
    }

    /// This tree with `rotations` for the updates that follow.
    pub fn with_rotations(self, rotations: Rotations) -> Self {
        Self { rotations, ..self }
    }

    /// The fat margin.
    #[inline]
    pub fn margin(&self) -> f32 {
        self.margin
    }

    /// The rotations it makes.
    #[inline]
    pub fn rotations(&self) -> Rotations {
        self.rotations
    }

    /// Entities alive (those with invalid boxes included).
    #[inline]
    pub fn len(&self) -> usize {
        self.live
    }

    /// True when no entity is alive.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.live == 0
    }

    /// The true box of `handle`'s entity, or `None` for a dead handle.
    #[inline]
    pub fn bounds(&self, handle: EntityHandle) -> Option<Aabb3> {
        self.entity(handle).map(|e| e.bounds)
    }

    /// True while `handle` names a live entity.
    #[inline]
    pub fn contains(&self, handle: EntityHandle) -> bool {
        self.entity(handle).is_some()
    }

    /// Every live entity and its true box, in slot order.
    pub fn entities(&self) -> impl Iterator<Item = (EntityHandle, Aabb3)> + '_ {
        self.entities
            .iter()
            .enumerate()
            .filter(|(_, e)| e.alive)
            .map(|(slot, e)| (EntityHandle { slot: slot as u32, generation: e.generation }, e.bounds))
    }

    /// Adds an entity with box `bounds` and returns its handle. An invalid box is kept
    /// (see [`Self::bounds`]) but stays out of the tree and of every query.
    pub fn insert(&mut self, bounds: Aabb3) -> Result<EntityHandle, DynamicError> {
        if self.live >= MAX_ENTITIES {
            return Err(DynamicError::Full);
        }
        let handle = self.new_slot(bounds);
        if bounds.is_valid() {
            self.insert_leaf(handle.slot);
        }
        self.live += 1;
        self.keep_depth();
        Ok(handle)
    }

    /// Takes `handle`'s entity out and returns its box; the handle is dead from then on.
    pub fn remove(&mut self, handle: EntityHandle) -> Result<Aabb3, DynamicError> {
        let entity = *self.entity(handle).ok_or(DynamicError::UnknownHandle(handle))?;
        if entity.leaf != NONE {
            self.remove_leaf(entity.leaf);
        }
        self.free_slot(handle.slot);
        self.live -= 1;
        Ok(entity.bounds)
    }

    /// Moves `handle`'s entity to `bounds`. While the new box stays inside the stored
    /// (fat) box, and that box inside the new one grown by twice the margin (so a
    /// shrinking entity does not keep a needlessly large box), only the true box changes;
    /// otherwise the leaf is taken out and inserted again with a fresh fat box.
    pub fn set_bounds(&mut self, handle: EntityHandle, bounds: Aabb3) -> Result<(), DynamicError> {
        let entity = *self.entity(handle).ok_or(DynamicError::UnknownHandle(handle))?;
        let slot = handle.slot as usize;
        if entity.leaf != NONE && bounds.is_valid() {
            let stored = self.nodes[entity.leaf as usize].bounds;
            if contains(&stored, &bounds) && contains(&self.fat(&bounds).expand(self.margin), &stored) {
                self.entities[slot].bounds = bounds;
                return Ok(());
            }
        }
        if entity.leaf != NONE {
            self.remove_leaf(entity.leaf);
            self.entities[slot].leaf = NONE;
        }
        self.entities[slot].bounds = bounds;
        if bounds.is_valid() {
            self.insert_leaf(handle.slot);
        }
        self.keep_depth();
        Ok(())
    }

    /// Depth of the deepest leaf (root = 0; 0 for an empty tree too); never above
    /// [`MAX_DEPTH`](crate::MAX_DEPTH) between calls.
    #[inline]
    pub fn depth(&self) -> u32 {
        self.node(self.root).map_or(0, |n| n.height)
    }

    /// The SAH cost of the tree, with the formula of [`Bvh::sah_cost`](crate::Bvh::sah_cost)
    /// (`(Σ_inner A + Σ_leaf A · count) / A(root)`, one entity a leaf), so it compares
    /// with a fresh `EntityTlas::build(.., &BuildParams::sah())` over the same boxes.
    pub fn sah_cost(&self) -> f64 {
        let Some(root) = self.node(self.root) else { return 0.0 };
        let root_area = pool::area(&root.bounds);
        if !(root_area > 0.0 && root_area.is_finite()) {
            return 0.0;
        }
        let sum: f64 = self.nodes.iter().filter(|n| n.is_used()).map(|n| pool::area(&n.bounds)).sum();
        sum / root_area
    }

    /// How many times the depth safety net rebuilt the tree (see the type's docs).
    #[inline]
    pub fn rebalances(&self) -> u64 {
        self.rebalances
    }

    /// Bytes held by nodes and the handle table.
    pub fn bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node>()
            + self.entities.capacity() * std::mem::size_of::<Entity>()
            + (self.free_nodes.capacity() + self.free_slots.capacity()) * 4
    }

    /// The bounds of everything in the tree (empty when no valid box is in it).
    #[inline]
    pub fn tree_bounds(&self) -> Aabb3 {
        self.node(self.root).map_or(Aabb3::EMPTY, |n| n.bounds)
    }

    /// The stored box for a valid true box: grown by the margin, unless that overflows
    /// to infinity (huge coordinates), where the true box itself is stored.
    #[inline]
    fn fat(&self, bounds: &Aabb3) -> Aabb3 {
        let fat = bounds.expand(self.margin);
        if fat.is_valid() { fat } else { *bounds }
    }
}

/// `outer ⊇ inner`, for valid boxes.
#[inline]
fn contains(outer: &Aabb3, inner: &Aabb3) -> bool {
    outer.min.cmple(inner.min).all() && outer.max.cmpge(inner.max).all()
}
