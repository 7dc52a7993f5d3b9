//! Storage: the node pool (inner nodes and one-entity leaves, with parent links so that a
//! changed leaf can walk up) and the handle table (slot → true box, generation, leaf).
//! Freed nodes and slots go on free lists and are reused first, so a tree under steady
//! churn stops allocating.

use super::{DynamicError, DynamicTlas, EntityHandle};
use crate::{Aabb3, MAX_DEPTH};

/// "No node" / "no parent" / "not in the tree".
pub(super) const NONE: u32 = u32::MAX;

/// Marks a node on the free list (no real node is this tall).
const FREE: u32 = u32::MAX;

/// A node: an inner node has two children; a leaf has `kids == [NONE, NONE]` and names
/// its entity's slot.
#[derive(Clone, Copy, Debug)]
pub(super) struct Node {
    /// The union of the children's boxes; a leaf's stored (fat) box.
    pub(super) bounds: Aabb3,
    pub(super) parent: u32,
    pub(super) kids: [u32; 2],
    /// Levels below (0 for a leaf); [`FREE`] for a node on the free list.
    pub(super) height: u32,
    /// A leaf's entity slot.
    pub(super) slot: u32,
}

impl Node {
    #[inline]
    pub(super) fn is_leaf(&self) -> bool {
        self.kids[0] == NONE
    }

    #[inline]
    pub(super) fn is_used(&self) -> bool {
        self.height != FREE
    }
}

/// One slot of the handle table.
#[derive(Clone, Copy, Debug)]
pub(super) struct Entity {
    /// The true box, which queries test.
    pub(super) bounds: Aabb3,
    pub(super) generation: u32,
    /// Its leaf, or [`NONE`] while the box is invalid (or the slot is free).
    pub(super) leaf: u32,
    pub(super) alive: bool,
}

/// Half the surface area in f64, the extent taken in f64 too: `max - min` in f32
/// overflows for boxes spanning more than `f32::MAX`, and costs must stay finite for the
/// insertion search and the rotations to compare them.
#[inline]
pub(super) fn area(b: &Aabb3) -> f64 {
    if b.is_empty() {
        return 0.0;
    }
    let e = b.max.as_dvec3() - b.min.as_dvec3();
    e.x * e.y + e.y * e.z + e.z * e.x
}

impl DynamicTlas {
    /// The live entity `handle` names.
    #[inline]
    pub(super) fn entity(&self, handle: EntityHandle) -> Option<&Entity> {
        self.entities.get(handle.slot as usize).filter(|e| e.alive && e.generation == handle.generation)
    }

    /// Node `index`, when it is one.
    #[inline]
    pub(super) fn node(&self, index: u32) -> Option<&Node> {
        self.nodes.get(index as usize)
    }

    /// A slot for a new entity (not yet in the tree): a freed one first.
    pub(super) fn new_slot(&mut self, bounds: Aabb3) -> EntityHandle {
        if let Some(slot) = self.free_slots.pop() {
            let e = &mut self.entities[slot as usize];
            // Freed slots had their generation raised when they were freed.
            *e = Entity { bounds, generation: e.generation, leaf: NONE, alive: true };
            return EntityHandle { slot, generation: e.generation };
        }
        let slot = self.entities.len() as u32;
        self.entities.push(Entity { bounds, generation: 0, leaf: NONE, alive: true });
        EntityHandle { slot, generation: 0 }
    }

    /// Frees a slot, raising its generation so that old handles stay dead; a slot whose
    /// generation would wrap around is retired, never reused.
    pub(super) fn free_slot(&mut self, slot: u32) {
        let e = &mut self.entities[slot as usize];
        e.alive = false;
        e.leaf = NONE;
        if let Some(next) = e.generation.checked_add(1) {
            e.generation = next;
            self.free_slots.push(slot);
        }
    }

    /// A new node, reusing a freed one first.
    pub(super) fn new_node(&mut self, node: Node) -> u32 {
        if let Some(index) = self.free_nodes.pop() {
            self.nodes[index as usize] = node;
            return index;
        }
        self.nodes.push(node);
        (self.nodes.len() - 1) as u32
    }

    pub(super) fn free_node(&mut self, index: u32) {
        let n = &mut self.nodes[index as usize];
        n.height = FREE;
        n.parent = NONE;
        n.kids = [NONE, NONE];
        self.free_nodes.push(index);
    }

    /// Checks every invariant: parent and child links agree; every inner box is the union
    /// of its children's and every leaf's box contains its entity's true box; heights are
    /// right and within [`MAX_DEPTH`]; each live valid entity is in exactly one leaf and
    /// nothing else is; the counts add up. For tests and `accel validate`; O(n),
    /// allocates.
    pub fn validate(&self) -> Result<(), DynamicError> {
        let bad = |node: u32, what: &'static str| Err(DynamicError::Invariant { node, what });
        let mut seen = vec![false; self.nodes.len()];
        let mut leaves = 0usize;
        if self.root != NONE {
            let Some(root) = self.node(self.root) else { return bad(self.root, "root out of range") };
            if root.parent != NONE {
                return bad(self.root, "the root has a parent");
            }
            if root.height > MAX_DEPTH {
                return bad(self.root, "deeper than MAX_DEPTH");
            }
            let mut stack = vec![self.root];
            while let Some(i) = stack.pop() {
                let Some(n) = self.node(i) else { return bad(i, "child out of range") };
                if std::mem::replace(&mut seen[i as usize], true) {
                    return bad(i, "reached twice");
                }
                if !n.is_used() {
                    return bad(i, "a free node in the tree");
                }
                if n.is_leaf() {
                    let Some(e) = self.entities.get(n.slot as usize) else {
                        return bad(i, "leaf slot out of range");
                    };
                    if !e.alive || e.leaf != i {
                        return bad(i, "leaf and entity disagree");
                    }
                    if !e.bounds.is_valid() || !super::contains(&n.bounds, &e.bounds) {
                        return bad(i, "leaf box does not hold the entity's box");
                    }
                    if n.height != 0 {
                        return bad(i, "leaf height");
                    }
                    leaves += 1;
                    continue;
                }
                let mut union = Aabb3::EMPTY;
                let mut height = 0;
                for k in n.kids {
                    let Some(kid) = self.node(k) else { return bad(i, "child out of range") };
                    if kid.parent != i {
                        return bad(k, "parent link");
                    }
                    union = union.union(kid.bounds);
                    height = height.max(kid.height.saturating_add(1));
                    stack.push(k);
                }
                if union != n.bounds {
                    return bad(i, "inner box is not the union of its children's");
                }
                if height != n.height {
                    return bad(i, "inner height");
                }
            }
        }
        let used = self.nodes.iter().filter(|n| n.is_used()).count();
        if used != seen.iter().filter(|&&s| s).count() || self.free_nodes.len() + used != self.nodes.len() {
            return bad(NONE, "nodes leaked");
        }
        if leaves * 2 != used + usize::from(leaves > 0) {
            return bad(NONE, "a tree of n leaves has 2n - 1 nodes");
        }
        let live = self.entities.iter().filter(|e| e.alive).count();
        let in_tree = self.entities.iter().filter(|e| e.alive && e.leaf != NONE).count();
        let valid = self.entities.iter().filter(|e| e.alive && e.bounds.is_valid()).count();
        if live != self.live || in_tree != leaves || valid != leaves {
            return bad(NONE, "entity counts");
        }
        Ok(())
    }
}
