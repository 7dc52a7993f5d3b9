//! The walk up from a changed node: each ancestor's box and height are recomputed from
//! its children, and the node is rotated on the way (see [`Rotations`]).
//!
//! A rotation at node `A` swaps one child `X` with a grandchild `Y` under the other child
//! `Z`: `A(X, Z(Y, W))` becomes `A(Y, Z(X, W))`. `A`'s box is unchanged, so the SAH sum
//! changes by exactly `A(X ∪ W) − A(Z)`; Box2D's height-balancing rotation is the same
//! swap with `Y` the taller grandchild, so one primitive serves both policies.
//!
//! Depth: after every public operation the tree is checked, and one whose deepest leaf
//! is past [`MAX_DEPTH`] is rebuilt balanced (median splits: depth ⌈log₂ n⌉ ≤ 31). An
//! operation raises the depth by one at most before the check, and no query runs in
//! between, so query stacks sized from `MAX_DEPTH` never overflow.

use super::pool::{NONE, Node, area};
use super::{DynamicTlas, Rotations};
use crate::{Aabb3, MAX_DEPTH};

/// A possible swap at a node.
#[derive(Clone, Copy)]
struct Swap {
    /// Which child of `A` is `X` (the other is `Z`).
    x_side: usize,
    /// Which child of `Z` is `Y` (the other is `W`).
    y_side: usize,
    /// `A`'s height after the swap.
    height: u32,
    /// The change in the SAH sum.
    delta: f64,
}

impl DynamicTlas {
    /// Recomputes boxes and heights from `node` up to the root, rotating each node.
    pub(super) fn refit_up(&mut self, mut node: u32) {
        while node != NONE {
            self.refit_node(node);
            self.rotate(node);
            node = self.nodes[node as usize].parent;
        }
    }

    /// An inner node's box and height from its children's.
    #[inline]
    fn refit_node(&mut self, node: u32) {
        let [a, b] = self.nodes[node as usize].kids;
        let (na, nb) = (self.nodes[a as usize], self.nodes[b as usize]);
        let n = &mut self.nodes[node as usize];
        n.bounds = na.bounds.union(nb.bounds);
        n.height = 1 + na.height.max(nb.height);
    }

    /// Makes the rotation at `a` that its policy calls for, if any.
    fn rotate(&mut self, a: u32) {
        if self.rotations == Rotations::None {
            return;
        }
        let node = self.nodes[a as usize];
        let [h0, h1] = node.kids.map(|k| self.nodes[k as usize].height);
        let unbalanced = h0.abs_diff(h1) > 1;
        if !unbalanced && self.rotations == Rotations::Balance {
            return;
        }
        let mut best: Option<Swap> = None;
        for x_side in 0..2 {
            let x = self.nodes[node.kids[x_side] as usize];
            let z = self.nodes[node.kids[1 - x_side] as usize];
            if z.is_leaf() {
                continue;
            }
            for y_side in 0..2 {
                let y = self.nodes[z.kids[y_side] as usize];
                let w = self.nodes[z.kids[1 - y_side] as usize];
                let z_height = 1 + x.height.max(w.height);
                let swap = Swap {
                    x_side,
                    y_side,
                    height: 1 + y.height.max(z_height),
                    delta: area(&x.bounds.union(w.bounds)) - area(&z.bounds),
                };
                // Balancing wants the shortest result, then the cheapest; otherwise the
                // cheapest that does not make the subtree taller.
                let better = match best {
                    None => true,
                    Some(b) if unbalanced => (swap.height, swap.delta) < (b.height, b.delta),
                    Some(b) => swap.delta < b.delta,
                };
                if better && (unbalanced || swap.height <= node.height) {
                    best = Some(swap);
                }
            }
        }
        let Some(swap) = best else { return };
        let keep = if unbalanced {
            swap.height <= node.height
        } else {
            // Only a real gain: a rounding-level "gain" would swap back and forth.
            swap.delta < -1e-9 * area(&node.bounds)
        };
        if keep {
            self.apply(a, swap);
        }
    }

    /// Makes `swap` at `a`.
    fn apply(&mut self, a: u32, swap: Swap) {
        let kids = self.nodes[a as usize].kids;
        let (x, z) = (kids[swap.x_side], kids[1 - swap.x_side]);
        let y = self.nodes[z as usize].kids[swap.y_side];
        self.nodes[a as usize].kids[swap.x_side] = y;
        self.nodes[z as usize].kids[swap.y_side] = x;
        self.nodes[y as usize].parent = a;
        self.nodes[x as usize].parent = z;
        self.refit_node(z);
        self.refit_node(a);
    }

    /// The depth safety net (see the module docs).
    pub(super) fn keep_depth(&mut self) {
        if self.depth() > MAX_DEPTH {
            self.rebuild_balanced();
            self.rebalances += 1;
        }
    }

    /// Rebuilds the inner nodes over the current leaves by median splits.
    fn rebuild_balanced(&mut self) {
        let mut leaves = Vec::new();
        for (i, n) in self.nodes.iter().enumerate() {
            if n.is_used() && n.is_leaf() {
                leaves.push(i as u32);
            } else if n.is_used() {
                self.free_nodes.push(i as u32);
            }
        }
        for &i in &self.free_nodes {
            let n = &mut self.nodes[i as usize];
            n.height = u32::MAX;
            n.parent = NONE;
            n.kids = [NONE, NONE];
        }
        self.root = if leaves.is_empty() { NONE } else { self.build_balanced(&mut leaves) };
        if let Some(root) = self.nodes.get_mut(self.root as usize) {
            root.parent = NONE;
        }
    }

    fn build_balanced(&mut self, leaves: &mut [u32]) -> u32 {
        if let [leaf] = leaves {
            return *leaf;
        }
        let centre = |n: &Node| n.bounds.centroid();
        let spread = leaves.iter().fold(Aabb3::EMPTY, |b, &i| b.grow(centre(&self.nodes[i as usize])));
        let axis = spread.largest_axis();
        let mid = leaves.len() / 2;
        leaves.select_nth_unstable_by(mid, |&p, &q| {
            centre(&self.nodes[p as usize])[axis].total_cmp(&centre(&self.nodes[q as usize])[axis])
        });
        let (left, right) = leaves.split_at_mut(mid);
        let kids = [self.build_balanced(left), self.build_balanced(right)];
        let parent = self.new_node(Node { bounds: Aabb3::EMPTY, parent: NONE, kids, height: 0, slot: NONE });
        for k in kids {
            self.nodes[k as usize].parent = parent;
        }
        self.refit_node(parent);
        parent
    }
}
