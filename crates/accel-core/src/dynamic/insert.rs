//! Insertion: the new leaf `L` becomes the sibling of the node `X` that adds least to the
//! SAH sum — the area of the new parent `L ∪ X` plus what every ancestor of `X` grows by
//! (Bittner, Hapala & Havran 2013; Box2D's dynamic tree). Branch and bound, best first:
//! below a node, nothing can cost less than `A(L)` plus the growth already paid on the
//! way down, so subtrees whose bound is no better than the best found are skipped.

use super::DynamicTlas;
use super::pool::{NONE, Node, area};
use std::cmp::Ordering;

/// A node to look at, with the growth its ancestors pay if `L` goes below it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Candidate {
    /// `A(L) + inherited`: the least any placement at or below the node can cost.
    bound: f64,
    inherited: f64,
    node: u32,
}

// Ordered so that `BinaryHeap` (a max-heap) pops the smallest bound first.
impl PartialEq for Candidate {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Candidate {}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> Ordering {
        other.bound.total_cmp(&self.bound).then(other.node.cmp(&self.node))
    }
}

impl DynamicTlas {
    /// Puts the entity in `slot` (valid box, not in the tree) into a new leaf.
    pub(super) fn insert_leaf(&mut self, slot: u32) {
        let fat = self.fat(&self.entities[slot as usize].bounds);
        let leaf = self.new_node(Node { bounds: fat, parent: NONE, kids: [NONE, NONE], height: 0, slot });
        self.entities[slot as usize].leaf = leaf;
        if self.root == NONE {
            self.root = leaf;
            return;
        }
        let sibling = self.best_sibling(&fat);
        let old_parent = self.nodes[sibling as usize].parent;
        let bounds = fat.union(self.nodes[sibling as usize].bounds);
        let height = self.nodes[sibling as usize].height + 1;
        let parent =
            self.new_node(Node { bounds, parent: old_parent, kids: [sibling, leaf], height, slot: NONE });
        self.nodes[sibling as usize].parent = parent;
        self.nodes[leaf as usize].parent = parent;
        if old_parent == NONE {
            self.root = parent;
        } else {
            let kids = &mut self.nodes[old_parent as usize].kids;
            let k = usize::from(kids[1] == sibling);
            kids[k] = parent;
        }
        self.refit_up(parent);
    }

    /// The node whose new parent with a leaf of box `fat` costs least.
    fn best_sibling(&mut self, fat: &crate::Aabb3) -> u32 {
        let leaf_area = area(fat);
        let mut best = self.root;
        let mut best_cost = f64::INFINITY;
        let mut heap = std::mem::take(&mut self.heap);
        heap.clear();
        heap.push(Candidate { bound: leaf_area, inherited: 0.0, node: self.root });
        while let Some(c) = heap.pop() {
            if c.bound >= best_cost {
                // Best first: nothing left can beat the best.
                break;
            }
            let n = &self.nodes[c.node as usize];
            let direct = area(&fat.union(n.bounds));
            let cost = direct + c.inherited;
            if cost < best_cost {
                best_cost = cost;
                best = c.node;
            }
            if !n.is_leaf() {
                let inherited = c.inherited + direct - area(&n.bounds);
                let bound = leaf_area + inherited;
                if bound < best_cost {
                    for node in n.kids {
                        heap.push(Candidate { bound, inherited, node });
                    }
                }
            }
        }
        self.heap = heap;
        best
    }
}
