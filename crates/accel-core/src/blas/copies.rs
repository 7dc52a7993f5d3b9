//! The copies of a triangle that [spatial splits](crate::BuildStrategy::Spatial) put in
//! several leaves, and how the queries that list triangles name each one once.
//!
//! A ray query needs nothing of this: a triangle hit in two leaves is hit at the same
//! distance, and the closest hit is the same hit. A shape or pair query that lists what it
//! meets would list such a triangle once per leaf it reaches. Instead, of the copies of a
//! triangle, only the first (in slot order) of those whose leaf the walk reaches reports
//! it: a copy in a later slot asks whether the walk reaches an earlier copy's leaf, by
//! the walk's own node test down the path from the root, and stays silent if so. Whether
//! the triangle touches the shape does not depend on the copy, so exactly one copy
//! reports it, whatever the walk's order or the shape's test.

use crate::bvh::{Bvh, NO_SOURCE};
use crate::query::{Placement, cross_pair_reached};

/// One slot of a triangle held in more than one slot, and the binary leaf holding it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct CopySlot {
    id: u32,
    slot: u32,
    leaf: u32,
}

/// The slots of every triangle held more than once, ordered by id and then slot: empty
/// for a tree without spatial splits. Derived from the tree (made by the build and by a
/// load, never saved), 12 bytes per copy.
#[derive(Clone, Debug, Default)]
pub(crate) struct Copies(Box<[CopySlot]>);

impl Copies {
    /// The copies in `bvh`'s leaves.
    pub(crate) fn of(bvh: &Bvh) -> Self {
        if !bvh.has_spatial_splits() {
            return Self::default();
        }
        let mut all: Vec<CopySlot> = Vec::with_capacity(bvh.indices().len());
        for (leaf, node) in bvh.nodes().iter().enumerate().filter(|(_, n)| n.is_leaf()) {
            for slot in node.leaf_range() {
                let id = bvh.indices()[slot];
                if id != NO_SOURCE {
                    all.push(CopySlot { id, slot: slot as u32, leaf: leaf as u32 });
                }
            }
        }
        all.sort_unstable();
        // Keep the ids named more than once.
        let mut kept = Vec::new();
        for group in all.chunk_by(|a, b| a.id == b.id).filter(|g| g.len() > 1) {
            kept.extend_from_slice(group);
        }
        Self(kept.into_boxed_slice())
    }

    /// Bytes held.
    pub(crate) fn bytes(&self) -> usize {
        std::mem::size_of_val(&*self.0)
    }

    /// The slots of each triangle held more than once, a group per triangle.
    pub(crate) fn groups(&self) -> impl Iterator<Item = Vec<u32>> + '_ {
        self.0.chunk_by(|a, b| a.id == b.id).map(|g| g.iter().map(|c| c.slot).collect())
    }

    /// How many slots hold triangle `id` (1 for one that has no copies).
    pub(crate) fn count_of(&self, id: u32) -> usize {
        self.of_id(id).len().max(1)
    }

    /// The copies of triangle `id` in slot order; empty when it has one slot.
    #[inline]
    fn of_id(&self, id: u32) -> &[CopySlot] {
        let from = self.0.partition_point(|c| c.id < id);
        let to = from + self.0[from..].partition_point(|c| c.id == id);
        &self.0[from..to]
    }

    /// Whether the copy of `id` in `slot` is the one that reports it to a walk through
    /// `node_test` over `bvh`: no copy in an earlier slot sits in a leaf the walk reaches.
    #[inline]
    pub(crate) fn reports(
        &self,
        bvh: &Bvh,
        id: u32,
        slot: usize,
        mut node_test: impl FnMut(&crate::Aabb3) -> bool,
    ) -> bool {
        if self.0.is_empty() {
            return true;
        }
        // The leaf's own box first: the walk reaches no leaf whose box fails its test, and
        // most earlier copies lie elsewhere.
        self.of_id(id).iter().take_while(|c| (c.slot as usize) < slot).all(|c| {
            !node_test(&bvh.nodes()[c.leaf as usize].bounds()) || !bvh.reaches(c.leaf, &mut node_test)
        })
    }

    /// Whether the pair of the copy of `a` in `slot_a` (leaf `leaf_a` of `first`) and the
    /// copy of `b` in `slot_b` (leaf `leaf_b` of `second`, whose copies are `second_copies`)
    /// is the one that reports the pair to a walk of both trees placed by `placement`: no
    /// pair of their copies that comes earlier (by slot of `a`, then slot of `b`) sits in
    /// a pair of leaves the walk reaches.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn reports_pair(
        &self,
        first: &Bvh,
        (a, slot_a, leaf_a): (u32, usize, u32),
        second_copies: &Copies,
        second: &Bvh,
        (b, slot_b, leaf_b): (u32, usize, u32),
        placement: Placement,
    ) -> bool {
        if self.0.is_empty() && second_copies.0.is_empty() {
            return true;
        }
        let one = |leaf: u32, slot: usize| [CopySlot { id: 0, slot: slot as u32, leaf }];
        let (own_a, own_b) = (one(leaf_a, slot_a), one(leaf_b, slot_b));
        let copies_a = match self.of_id(a) {
            [] => &own_a[..],
            copies => copies,
        };
        let copies_b = match second_copies.of_id(b) {
            [] => &own_b[..],
            copies => copies,
        };
        let earlier = |ca: &CopySlot, cb: &CopySlot| (ca.slot as usize, cb.slot as usize) < (slot_a, slot_b);
        // The leaves' own boxes first: the walk reaches no pair of leaves apart.
        let apart = |ca: &CopySlot, cb: &CopySlot| {
            let b = placement.node_bounds(&second.nodes()[cb.leaf as usize].bounds());
            !first.nodes()[ca.leaf as usize].bounds().overlaps(&b)
        };
        !copies_a.iter().any(|ca| {
            copies_b.iter().any(|cb| {
                earlier(ca, cb)
                    && !apart(ca, cb)
                    && cross_pair_reached(first, second, placement, ca.leaf, cb.leaf)
            })
        })
    }
}
