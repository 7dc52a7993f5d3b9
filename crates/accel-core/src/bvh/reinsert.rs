//! Reinsertion: after a build, subtrees are taken out and put back where they cost least
//! (Bittner, Hapala & Havran 2013, "Fast insertion-based optimization of bounding volume
//! hierarchies"). A move takes node `N` from under its parent `P` (the sibling takes `P`'s
//! place), searches the tree for the node `X` whose new shared parent with `N` adds least
//! area — branch and bound, best-first on the area the ancestors of `X` would grow by —
//! and keeps the move only when it lowers the SAH cost. Leaves and their primitives never
//! change, only the inner nodes above them, so the cost change of a move is exact: the
//! inner areas removed minus the inner areas added.
//!
//! Moves never take a leaf deeper than [`MAX_DEPTH`]. Sequential and deterministic: the
//! same input gives the same tree at any thread count.

use super::{BvhNode, MAX_DEPTH, NodeKind};
use crate::Aabb3;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

const NONE: u32 = u32::MAX;

/// Each round tries the largest `1 / CANDIDATE_SHARE` of the nodes by area: on the
/// kitchen scene (57k triangles in one tree) a tenth keeps most of the gain of trying
/// them all (SAH cost 54.4 → 43.1, against 42.5 with every node) at a fifth of the time.
const CANDIDATE_SHARE: usize = 10;

/// Half the surface area in f64: f32 products overflow for coordinates past 1e19.
fn area(b: &Aabb3) -> f64 {
    let e = b.extent().as_dvec3();
    e.x * e.y + e.y * e.z + e.z * e.x
}

/// The tree with parent links, edited in place; laid out again at the end.
struct Tree {
    boxes: Vec<Aabb3>,
    parent: Vec<u32>,
    /// Children of inner nodes; `[NONE, NONE]` for leaves.
    kids: Vec<[u32; 2]>,
    /// A leaf's slot range (start, count).
    leaf: Vec<(u32, u32)>,
    /// Levels below the node (0 for a leaf).
    height: Vec<u32>,
    root: u32,
}

/// A search entry: a node and the area its ancestors would grow by if `N` joined it.
#[derive(Clone, Copy)]
struct Candidate {
    induced: f64,
    node: u32,
    depth: u32,
}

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
    /// Smallest induced cost first (a max-heap of reversed order); ties by node index so
    /// the search is deterministic.
    fn cmp(&self, other: &Self) -> Ordering {
        other.induced.total_cmp(&self.induced).then(other.node.cmp(&self.node))
    }
}

/// A node waiting to be written: its old index, which child link of which written parent
/// to point at it (`(parent, is_right)`), and its depth.
struct Pending {
    node: u32,
    link: Option<(usize, bool)>,
    depth: u32,
}

impl Tree {
    fn from_nodes(nodes: &[BvhNode]) -> Self {
        let n = nodes.len();
        let mut t = Tree {
            boxes: nodes.iter().map(BvhNode::bounds).collect(),
            parent: vec![NONE; n],
            kids: vec![[NONE, NONE]; n],
            leaf: vec![(0, 0); n],
            height: vec![0; n],
            root: 0,
        };
        for (i, node) in nodes.iter().enumerate() {
            match node.kind() {
                NodeKind::Inner { left, right } => {
                    t.kids[i] = [left, right];
                    t.parent[left as usize] = i as u32;
                    t.parent[right as usize] = i as u32;
                }
                NodeKind::Leaf(range) => t.leaf[i] = (range.start as u32, range.len() as u32),
            }
        }
        // Children follow parents: one backward pass gives every height.
        for i in (0..n).rev() {
            if let [l, r] = t.kids[i]
                && l != NONE
            {
                t.height[i] = 1 + t.height[l as usize].max(t.height[r as usize]);
            }
        }
        t
    }

    /// How badly node `i` seems placed (Bittner et al. 2013's combined measure): its area,
    /// times how much larger it is than its children together and than its smaller child.
    /// A leaf counts by its area alone.
    fn inefficiency(&self, i: u32) -> f64 {
        let a = area(&self.boxes[i as usize]);
        if self.is_leaf(i) {
            return a;
        }
        let [l, r] = self.kids[i as usize];
        let (al, ar) = (area(&self.boxes[l as usize]), area(&self.boxes[r as usize]));
        let sum = if al + ar > 0.0 { a / (al + ar) } else { 1.0 };
        let min = if al.min(ar) > 0.0 { a / al.min(ar) } else { 1.0 };
        a * sum * min
    }

    fn is_leaf(&self, i: u32) -> bool {
        self.kids[i as usize][0] == NONE
    }

    /// Recomputes boxes and heights from `i` up to the root.
    fn refit_up(&mut self, mut i: u32) {
        while i != NONE {
            let [l, r] = self.kids[i as usize];
            self.boxes[i as usize] = self.boxes[l as usize].union(self.boxes[r as usize]);
            self.height[i as usize] = 1 + self.height[l as usize].max(self.height[r as usize]);
            i = self.parent[i as usize];
        }
    }

    /// Σ of areas from `i` up to the root.
    fn path_area(&self, mut i: u32) -> f64 {
        let mut sum = 0.0;
        while i != NONE {
            sum += area(&self.boxes[i as usize]);
            i = self.parent[i as usize];
        }
        sum
    }

    /// Puts `child` where `old` was under `old`'s parent (or at the root).
    fn replace_child(&mut self, old: u32, child: u32) {
        let up = self.parent[old as usize];
        self.parent[child as usize] = up;
        if up == NONE {
            self.root = child;
        } else {
            let kids = &mut self.kids[up as usize];
            if kids[0] == old {
                kids[0] = child;
            } else {
                kids[1] = child;
            }
        }
    }

    /// Takes `n` out: its sibling takes its parent's place. Returns the freed parent.
    fn remove(&mut self, n: u32) -> u32 {
        let p = self.parent[n as usize];
        let [l, r] = self.kids[p as usize];
        let sibling = if l == n { r } else { l };
        self.replace_child(p, sibling);
        let up = self.parent[sibling as usize];
        self.refit_up(up);
        p
    }

    /// Makes `p` the parent of `x` and `n`, in `x`'s place.
    fn insert(&mut self, n: u32, x: u32, p: u32) {
        self.replace_child(x, p);
        self.kids[p as usize] = [x, n];
        self.parent[x as usize] = p;
        self.parent[n as usize] = p;
        self.refit_up(p);
    }

    /// The node next to which `n` (already removed) adds least area, and that area
    /// (the new parent's plus what its ancestors grow by); `None` if no node keeps every
    /// leaf within [`MAX_DEPTH`].
    fn best_place(&self, n: u32, heap: &mut BinaryHeap<Candidate>) -> Option<(u32, f64)> {
        let nb = self.boxes[n as usize];
        let n_area = area(&nb);
        let n_height = self.height[n as usize];
        let mut best: Option<(u32, f64)> = None;
        heap.clear();
        heap.push(Candidate { induced: 0.0, node: self.root, depth: 0 });
        while let Some(Candidate { induced, node, depth }) = heap.pop() {
            let bound = best.map_or(f64::INFINITY, |(_, c)| c);
            if induced + n_area >= bound {
                break;
            }
            let joined = area(&self.boxes[node as usize].union(nb));
            let cost = induced + joined;
            let deepest = depth + 1 + n_height.max(self.height[node as usize]);
            if cost < bound && deepest <= MAX_DEPTH {
                best = Some((node, cost));
            }
            if !self.is_leaf(node) {
                let below = induced + joined - area(&self.boxes[node as usize]);
                if below + n_area < best.map_or(f64::INFINITY, |(_, c)| c) {
                    for child in self.kids[node as usize] {
                        heap.push(Candidate { induced: below, node: child, depth: depth + 1 });
                    }
                }
            }
        }
        best
    }

    /// Tries to move `n`; true if the tree got cheaper.
    fn reinsert(&mut self, n: u32, heap: &mut BinaryHeap<Candidate>) -> bool {
        let p = self.parent[n as usize];
        if p == NONE {
            return false;
        }
        let [l, r] = self.kids[p as usize];
        let sibling = if l == n { r } else { l };
        let grand = self.parent[p as usize];
        // What taking `n` out saves: its parent, and what the ancestors shrink by.
        let before = area(&self.boxes[p as usize]) + self.path_area(grand);
        let freed = self.remove(n);
        let saved = before - self.path_area(grand);
        match self.best_place(n, heap) {
            // Demand a real gain, so rounding cannot make moves go round in circles.
            Some((x, cost)) if cost < saved - 1e-9 * saved.abs() && x != sibling => {
                self.insert(n, x, freed);
                true
            }
            _ => {
                self.insert(n, sibling, freed);
                false
            }
        }
    }

    /// Writes the tree back in depth-first order (children after parents), the leaves'
    /// slots in the same order. Returns the depth of the deepest leaf.
    fn write(&self, nodes: &mut Vec<BvhNode>, indices: &mut Vec<u32>) -> u32 {
        let old_indices = std::mem::take(indices);
        indices.reserve(old_indices.len());
        let mut out: Vec<BvhNode> = Vec::with_capacity(nodes.len());
        let mut max_depth = 0;
        let mut stack = vec![Pending { node: self.root, link: None, depth: 0 }];
        while let Some(Pending { node: i, link, depth }) = stack.pop() {
            let at = out.len();
            if let Some((parent, is_right)) = link {
                if is_right {
                    out[parent].right = at as i32;
                } else {
                    out[parent].left = at as i32;
                }
            }
            let b = self.boxes[i as usize];
            if self.is_leaf(i) {
                let (start, count) = self.leaf[i as usize];
                let new_start = indices.len() as u32;
                indices.extend_from_slice(&old_indices[start as usize..(start + count) as usize]);
                out.push(BvhNode::leaf(b, new_start, count));
                max_depth = max_depth.max(depth);
            } else {
                out.push(BvhNode::inner(b, 0, 0));
                let [l, r] = self.kids[i as usize];
                // Left is popped first, so it lands right after its parent.
                stack.push(Pending { node: r, link: Some((at, true)), depth: depth + 1 });
                stack.push(Pending { node: l, link: Some((at, false)), depth: depth + 1 });
            }
        }
        *nodes = out;
        max_depth
    }
}

/// Runs up to `passes` rounds of reinsertion over the tree in `nodes` / `indices` (fewer
/// when a round moves nothing) and lays it out again. Each round tries the largest nodes
/// below the root's children, largest first. Returns the new depth of the deepest leaf,
/// or `None` when there was nothing to do (no passes, or a tree too small to change).
pub(super) fn optimize(nodes: &mut Vec<BvhNode>, indices: &mut Vec<u32>, passes: u32) -> Option<u32> {
    if passes == 0 || nodes.len() < 5 {
        return None;
    }
    let mut tree = Tree::from_nodes(nodes);
    let mut heap = BinaryHeap::new();
    let mut order: Vec<(f64, u32)> = Vec::with_capacity(nodes.len());
    for _ in 0..passes {
        order.clear();
        order.extend(
            (0..nodes.len() as u32)
                .filter(|&i| {
                    let p = tree.parent[i as usize];
                    p != NONE && tree.parent[p as usize] != NONE
                })
                .map(|i| (tree.inefficiency(i), i)),
        );
        // Highest score first, ties by index: a total order, so selecting the share and
        // sorting only it gives the order a full sort would.
        let by_score = |a: &(f64, u32), b: &(f64, u32)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
        let share = order.len().div_ceil(CANDIDATE_SHARE);
        if share < order.len() {
            order.select_nth_unstable_by(share, by_score);
            order.truncate(share);
        }
        order.sort_unstable_by(by_score);
        let mut moved = 0usize;
        for &(_, n) in &order {
            if tree.reinsert(n, &mut heap) {
                moved += 1;
            }
        }
        if moved == 0 {
            break;
        }
    }
    Some(tree.write(nodes, indices))
}
