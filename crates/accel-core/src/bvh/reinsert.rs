//! Reinsertion: after a build, subtrees are taken out and put back where they cost least
//! (Bittner, Hapala & Havran 2013, "Fast insertion-based optimization of bounding volume
//! hierarchies"). A move takes node `N` from under its parent `P` (the sibling takes `P`'s
//! place), searches the tree for the node `X` whose new shared parent with `N` adds least
//! area — branch and bound, best-first on the area the ancestors of `X` would grow by —
//! and keeps the move only when it lowers the SAH cost. Leaves and their primitives never
//! change, only the inner nodes above them, so the cost change of a move is exact: the
//! inner areas removed minus the inner areas added.
//!
//! The searches of a round run in batches of [`SEARCH_BATCH`] candidates against one state
//! of the tree — each search sees the tree as it would be with its node taken out, without
//! changing it, so a batch runs on rayon's threads — and the moves are then made one by
//! one, each checked again on the tree as it is by then (an earlier move may have changed
//! it). A search is bounded from the start by what taking its node out saves. Moves never
//! take a leaf deeper than [`MAX_DEPTH`]. Deterministic: batches are a fixed size and
//! moves are made in order, so the same input gives the same tree at any thread count.

use super::whole_leaves::{WholeLeaves, split_layout};
use super::{BvhNode, MAX_DEPTH, NodeKind};
use crate::Aabb3;
use crate::parallel;
use glam::Vec3A;
use std::cmp::Ordering;

const NONE: u32 = u32::MAX;

/// A node's box in SIMD lanes: the searches take unions and areas of boxes millions of
/// times a round, two instructions a union where [`Aabb3`]'s three scalar lanes take six.
/// Its [`area`] is [`super::half_area_f64`]'s, bit for bit, so the moves are the same.
#[derive(Clone, Copy, PartialEq)]
struct Box3A {
    min: Vec3A,
    max: Vec3A,
}

impl Box3A {
    const EMPTY: Self = Self { min: Vec3A::INFINITY, max: Vec3A::NEG_INFINITY };

    fn of(b: &Aabb3) -> Self {
        Self { min: b.min.into(), max: b.max.into() }
    }

    fn to_aabb(self) -> Aabb3 {
        Aabb3::new(self.min.into(), self.max.into())
    }

    #[inline(always)]
    fn union(self, o: Self) -> Self {
        Self { min: self.min.min(o.min), max: self.max.max(o.max) }
    }
}

/// `xy + yz + zx` of the box's extent in `f64`; 0 for an empty box (some `min > max`, or
/// NaN), as [`Aabb3::extent`] has it.
#[inline(always)]
fn area(b: &Box3A) -> f64 {
    if !b.min.cmple(b.max).all() {
        return 0.0;
    }
    let e = (b.max - b.min).as_dvec3();
    e.x * e.y + e.y * e.z + e.z * e.x
}

/// Each round tries the largest `1 / CANDIDATE_SHARE` of the nodes by area: on the
/// kitchen scene (many objects in one tree) a tenth keeps most of the SAH gain of trying
/// them all, in a fraction of the time.
const CANDIDATE_SHARE: usize = 10;

/// A probing round (the default SAH build's) tries the worst-placed hundredth of the
/// nodes ...
const PROBE_SHARE: usize = 100;

/// ... and calls for a full round when it saved at least this share of the SAH cost.
const PROBE_GAIN: f64 = 0.01;

/// A probe over a tree whose leaves are still whole ([`WholeLeaves`]) finds less to move
/// than one over the same tree with them split: at this share it calls for the probe
/// over the split tree, which decides. A tree whose whole-leaf probe finds less keeps
/// them whole, and no round runs.
const COARSE_PROBE_GAIN: f64 = PROBE_GAIN / 2.0;

/// The tree with parent links, edited in place; laid out again at the end.
struct Tree {
    boxes: Vec<Box3A>,
    /// Each node's [`area`], kept with its box: a search reads a node's area where it
    /// would otherwise compute it from the box.
    areas: Vec<f64>,
    parent: Vec<u32>,
    /// Children of inner nodes; `[NONE, NONE]` for leaves.
    kids: Vec<[u32; 2]>,
    /// A leaf's slot range (start, count).
    leaf: Vec<(u32, u32)>,
    /// Levels below the node (0 for a leaf).
    height: Vec<u32>,
    root: u32,
}

/// Each node's parent (`NONE` for the root) from the children of every node: every node
/// has at most one parent, so the stores never meet, and on rayon's threads (with the
/// `parallel` feature) they go through relaxed atomics, which is safe code.
fn parents(kids: &[[u32; 2]]) -> Vec<u32> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
        let parent: Vec<AtomicU32> = parallel::map_indices(kids.len(), |_| AtomicU32::new(NONE));
        kids.par_iter().with_min_len(parallel::MIN_TASK).enumerate().for_each(|(i, pair)| {
            for &k in pair.iter().filter(|&&k| k != NONE) {
                if let Some(slot) = parent.get(k as usize) {
                    slot.store(i as u32, Relaxed);
                }
            }
        });
        parent.into_par_iter().with_min_len(parallel::MIN_TASK).map(AtomicU32::into_inner).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        let mut parent = vec![NONE; kids.len()];
        for (i, pair) in kids.iter().enumerate() {
            for &k in pair.iter().filter(|&&k| k != NONE) {
                if let Some(slot) = parent.get_mut(k as usize) {
                    *slot = i as u32;
                }
            }
        }
        parent
    }
}

/// A search entry: a node and the area its ancestors would grow by if `N` joined it.
#[derive(Clone, Copy)]
struct Candidate {
    induced: f64,
    node: u32,
    depth: u32,
}

impl Candidate {
    /// Whether `self` is searched after `other`: larger induced cost, ties by larger node
    /// index (entries are distinct nodes, so the order is total and the search
    /// deterministic).
    #[inline(always)]
    fn later_than(&self, other: &Self) -> bool {
        self.induced.total_cmp(&other.induced).then(self.node.cmp(&other.node)) == Ordering::Greater
    }
}

/// A search's open entries, sorted so that the next to search is last. A search holds a
/// few dozen, and a new entry, which costs at least what the entry just taken off did,
/// lands near the cheap end: inserting it from there moves a few entries, and taking the
/// next one off moves none, where a binary heap sifts through its levels at both. Entries
/// come off in the order of [`Candidate::later_than`], reversed, whatever the order they
/// went in. Reused from search to search, so it allocates only while it grows to its
/// largest.
#[derive(Default)]
struct Frontier {
    entries: Vec<Candidate>,
}

impl Frontier {
    fn clear(&mut self) {
        self.entries.clear();
    }

    fn push(&mut self, c: Candidate) {
        // From the cheap end, past the entries to be searched before it.
        self.entries.push(c);
        let e = &mut self.entries[..];
        let mut at = e.len() - 1;
        while at > 0 && c.later_than(&e[at - 1]) {
            e[at] = e[at - 1];
            at -= 1;
        }
        e[at] = c;
    }

    /// The next entry to search: the one of least induced cost.
    fn pop(&mut self) -> Option<Candidate> {
        self.entries.pop()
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
    /// The tree of `nodes`; the per-node arrays are filled on rayon's threads (with the
    /// `parallel` feature), the heights in one backward pass (children follow parents).
    fn from_nodes(nodes: &[BvhNode]) -> Self {
        let (kids, leaf) = parallel::map_unzip(nodes, |node| match node.kind() {
            NodeKind::Inner { left, right } => ([left, right], (0, 0)),
            NodeKind::Leaf(range) => ([NONE, NONE], (range.start as u32, range.len() as u32)),
        });
        let parent = parents(&kids);
        let mut height = vec![0u32; nodes.len()];
        for i in (0..nodes.len()).rev() {
            if let [l, r] = kids[i]
                && l != NONE
            {
                height[i] = 1 + height[l as usize].max(height[r as usize]);
            }
        }
        let boxes = parallel::map(nodes, |n| Box3A::of(&n.bounds()));
        let areas = parallel::map(&boxes, area);
        Tree { boxes, areas, parent, kids, leaf, height, root: 0 }
    }

    /// How badly node `i` seems placed (Bittner et al. 2013's combined measure): its area,
    /// times how much larger it is than its children together and than its smaller child.
    /// A leaf counts by its area alone.
    fn inefficiency(&self, i: u32) -> f64 {
        let areas = &self.areas;
        let a = areas[i as usize];
        if self.is_leaf(i) {
            return a;
        }
        let [l, r] = self.kids[i as usize];
        let (al, ar) = (areas[l as usize], areas[r as usize]);
        let sum = if al + ar > 0.0 { a / (al + ar) } else { 1.0 };
        let min = if al.min(ar) > 0.0 { a / al.min(ar) } else { 1.0 };
        a * sum * min
    }

    /// Writes node `i`'s box, and its area with it.
    fn set_box(&mut self, i: u32, b: Box3A) {
        self.boxes[i as usize] = b;
        self.areas[i as usize] = area(&b);
    }

    fn is_leaf(&self, i: u32) -> bool {
        self.kids[i as usize][0] == NONE
    }

    /// Recomputes boxes and heights from `i` up to the root, stopping at the first node
    /// whose box and height come out as they were: its ancestors depend only on it and
    /// their other children, so they are right already. (Not writing the unchanged nodes
    /// near the root also keeps them in other threads' caches between batches.)
    fn refit_up(&mut self, mut i: u32) {
        while i != NONE {
            let [l, r] = self.kids[i as usize];
            let b = self.boxes[l as usize].union(self.boxes[r as usize]);
            let h = 1 + self.height[l as usize].max(self.height[r as usize]);
            if self.boxes[i as usize] == b && self.height[i as usize] == h {
                return;
            }
            self.set_box(i, b);
            self.height[i as usize] = h;
            i = self.parent[i as usize];
        }
    }

    /// The SAH cost times the root's area: inner areas plus leaf areas times their
    /// primitive counts (`C_t = C_i = 1`, as the builder counts).
    fn sah_sum(&self) -> f64 {
        parallel::sum_by_chunks(self.boxes.len(), |i| {
            let a = self.areas[i];
            if self.is_leaf(i as u32) { a * self.leaf[i].1 as f64 } else { a }
        })
    }

    /// Σ of areas from `i` up to the root.
    fn path_area(&self, mut i: u32) -> f64 {
        let mut sum = 0.0;
        while i != NONE {
            sum += self.areas[i as usize];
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
        // `p` comes from elsewhere, so its stored box says nothing here: written first.
        self.set_box(p, self.boxes[x as usize].union(self.boxes[n as usize]));
        self.height[p as usize] = 1 + self.height[x as usize].max(self.height[n as usize]);
        self.refit_up(self.parent[p as usize]);
    }

    /// The node next to which `n` adds least area once taken out, searched on the tree as
    /// it stands (so that several searches can run at once): `n`'s subtree is skipped, its
    /// sibling stands where its parent is, and its ancestors count with their boxes
    /// without it — the costs the search would see after [`Self::remove`]. `None` when no
    /// place costs less than taking `n` out saves, or none keeps every leaf within
    /// [`MAX_DEPTH`] (heights are those with `n` in place, never below the real ones).
    fn best_place(&self, n: u32, open: &mut Frontier) -> Option<u32> {
        let p = self.parent[n as usize];
        if p == NONE || self.parent[p as usize] == NONE {
            return None;
        }
        let [l, r] = self.kids[p as usize];
        let sibling = if l == n { r } else { l };
        // The ancestors above `p`, root first, each with its box and area without `n`.
        let mut chain = [(NONE, Box3A::EMPTY, 0.0); MAX_DEPTH as usize + 2];
        let mut len = 0;
        let (mut below, mut without) = (p, self.boxes[sibling as usize]);
        let mut a = self.parent[p as usize];
        while a != NONE && len < chain.len() {
            let [l, r] = self.kids[a as usize];
            let other = if l == below { r } else { l };
            without = without.union(self.boxes[other as usize]);
            chain[len] = (a, without, area(&without));
            len += 1;
            below = a;
            a = self.parent[a as usize];
        }
        chain[..len].reverse();
        // What taking `n` out saves (its parent, and what the ancestors shrink by): no place
        // costing more is worth finding, so it bounds the search from the start.
        let saved = self.areas[p as usize]
            + chain[..len].iter().map(|&(a, _, without)| self.areas[a as usize] - without).sum::<f64>();
        let nb = self.boxes[n as usize];
        let n_area = area(&nb);
        let n_height = self.height[n as usize];
        let mut best: Option<(u32, f64)> = None;
        let limit = |best: Option<(u32, f64)>| best.map_or(saved, |(_, c)| c);
        open.clear();
        open.push(Candidate { induced: 0.0, node: self.root, depth: 0 });
        while let Some(Candidate { induced, node, depth }) = open.pop() {
            let bound = limit(best);
            if induced + n_area >= bound {
                break;
            }
            let on_chain = (depth as usize) < len && chain[depth as usize].0 == node;
            let (b, b_area) = if on_chain {
                let (_, without, area) = chain[depth as usize];
                (without, area)
            } else {
                (self.boxes[node as usize], self.areas[node as usize])
            };
            let joined = area(&b.union(nb));
            let cost = induced + joined;
            let deepest = depth + 1 + n_height.max(self.height[node as usize]);
            if cost < bound && deepest <= MAX_DEPTH {
                best = Some((node, cost));
            }
            let below = induced + joined - b_area;
            if self.is_leaf(node) || below + n_area >= limit(best) {
                continue;
            }
            // `p` goes with `n`: its other child takes its place.
            for child in self.kids[node as usize].map(|c| if c == p { sibling } else { c }) {
                open.push(Candidate { induced: below, node: child, depth: depth + 1 });
            }
        }
        best.map(|(x, _)| x).filter(|&x| x != sibling)
    }

    /// Moves `n` next to `x` if that still lowers the SAH cost, the gain counted exactly on
    /// the tree as it is now (earlier moves may have changed it since `x` was found);
    /// returns the inner area saved, or `None` with the tree as it was.
    fn move_next_to(&mut self, n: u32, x: u32) -> Option<f64> {
        let p = self.parent[n as usize];
        if p == NONE || x == p || x == n {
            return None;
        }
        let [l, r] = self.kids[p as usize];
        let sibling = if l == n { r } else { l };
        if x == sibling {
            return None;
        }
        let grand = self.parent[p as usize];
        // What taking `n` out saves: its parent, and what the ancestors shrink by.
        let before = self.areas[p as usize] + self.path_area(grand);
        let freed = self.remove(n);
        let saved = before - self.path_area(grand);
        let nb = self.boxes[n as usize];
        // The cost of the new parent and of its ancestors' growth, and the depth of `x`;
        // `x` must not have come to lie under `n`.
        let mut cost = area(&self.boxes[x as usize].union(nb));
        let mut depth = 0u32;
        let mut a = self.parent[x as usize];
        let mut under_n = false;
        while a != NONE {
            under_n |= a == n;
            cost += area(&self.boxes[a as usize].union(nb)) - self.areas[a as usize];
            depth += 1;
            a = self.parent[a as usize];
        }
        let deepest = depth + 1 + self.height[n as usize].max(self.height[x as usize]);
        // Demand a real gain, so rounding cannot make moves go round in circles.
        if !under_n && deepest <= MAX_DEPTH && cost < saved - 1e-9 * saved.abs() {
            self.insert(n, x, freed);
            Some(saved - cost)
        } else {
            self.insert(n, sibling, freed);
            None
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
                out[parent].link_child(is_right, at);
            }
            let b = self.boxes[i as usize].to_aabb();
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

/// Runs reinsertion over the tree in `nodes` / `indices` and lays it out again: with
/// `passes > 0`, up to that many rounds (fewer when a round moves nothing); with no passes
/// and `probe`, one probing round over the worst-placed `1 / PROBE_SHARE` of the nodes,
/// followed by one full round when the probe lowered the SAH cost by at least
/// `PROBE_GAIN` (below that, the tree is left exactly as it was). Each round tries nodes
/// below the root's children, worst first.
///
/// With `leaves`, the tree's whole leaves are split first wherever rounds run, so that
/// they run on the tree a build that split them makes, numbered as it numbers it: at once
/// with `passes > 0` (or for a tree too small to probe); with the probe, only once a
/// probe over the tree as built finds at least `COARSE_PROBE_GAIN`, and then the probe
/// over the split tree decides as above (the first probe's moves are dropped, and the tree
/// as built stays exactly as it was when the second finds too little).
///
/// Returns the new depth of the deepest leaf, or `None` when the tree was left as it was.
pub(super) fn optimize(
    nodes: &mut Vec<BvhNode>,
    indices: &mut Vec<u32>,
    passes: u32,
    probe: bool,
    leaves: Option<WholeLeaves<'_>>,
) -> Option<u32> {
    if passes == 0 && !probe {
        return None;
    }
    // Nothing to split where no leaf is larger than a split would leave it.
    let mut leaves = leaves.filter(|l| {
        nodes
            .iter()
            .any(|n| matches!(n.kind(), NodeKind::Leaf(range) if range.len() > l.larger_than as usize))
    });
    let mut split_depth = None;
    // Rounds that run for sure, or a tree too small to probe, start from the split tree.
    if (passes > 0 || nodes.len() < 5)
        && let Some(leaves) = leaves.take()
    {
        let depth;
        (*nodes, *indices, depth) = split_layout(nodes, indices, leaves);
        split_depth = Some(depth);
    }
    if nodes.len() < 5 {
        return split_depth;
    }
    let mut tree = Tree::from_nodes(nodes);
    let mut rounds = Rounds::new(nodes.len());
    if passes == 0 {
        let before = tree.sah_sum();
        let (moved, gain) = rounds.run(&mut tree, PROBE_SHARE);
        // Too little to gain: the tree stays exactly as built, and is not laid out again.
        let threshold = if leaves.is_some() { COARSE_PROBE_GAIN } else { PROBE_GAIN };
        if moved == 0 || gain < threshold * before {
            return split_depth;
        }
        if let Some(leaves) = leaves {
            let (split, split_indices, _) = split_layout(nodes, indices, leaves);
            let mut split_tree = Tree::from_nodes(&split);
            let before = split_tree.sah_sum();
            let (moved, gain) = rounds.run(&mut split_tree, PROBE_SHARE);
            if moved == 0 || gain < PROBE_GAIN * before {
                return None;
            }
            // The split tree's leaves name the split slots.
            (tree, *indices) = (split_tree, split_indices);
        }
        rounds.run(&mut tree, CANDIDATE_SHARE);
    }
    for _ in 0..passes {
        if rounds.run(&mut tree, CANDIDATE_SHARE).0 == 0 {
            break;
        }
    }
    Some(tree.write(nodes, indices))
}

/// Candidates whose new places are searched together on one state of the tree (on rayon's
/// threads where available, see [`parallel::search_then_apply`]) before they move one by
/// one, each move checked again then. A fixed size, so the tree is the same at any thread
/// count.
const SEARCH_BATCH: usize = 128;

/// Nodes scored per task when a round picks its candidates.
const SCORE_CHUNK: usize = 8192;

/// Scratch reused by every round: the candidates in the order they are tried (each
/// thread's search frontier lives for one round's batches).
struct Rounds {
    order: Vec<(f64, u32)>,
}

impl Rounds {
    fn new(nodes: usize) -> Self {
        Self { order: Vec::with_capacity(nodes) }
    }

    /// One round over the worst-placed `1 / share` of the nodes: how many moved, and the
    /// SAH sum they saved together (in the units of [`Tree::sah_sum`]).
    fn run(&mut self, tree: &mut Tree, share: usize) -> (usize, f64) {
        let candidate = |i: u32| {
            let p = tree.parent[i as usize];
            (p != NONE && tree.parent[p as usize] != NONE).then(|| (tree.inefficiency(i), i))
        };
        // Highest score first, ties by index: a total order, so the worst `share` is one
        // set, which each chunk's own worst `keep` (at least that many) must contain.
        let by_score = |a: &(f64, u32), b: &(f64, u32)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
        let nodes = tree.boxes.len();
        let keep = nodes.div_ceil(share);
        let chunks: Vec<usize> = (0..nodes.div_ceil(SCORE_CHUNK)).collect();
        let scored = parallel::map_tasks(&chunks, |&c| {
            let range = (c * SCORE_CHUNK) as u32..((c + 1) * SCORE_CHUNK).min(nodes) as u32;
            let mut worst: Vec<(f64, u32)> = range.filter_map(candidate).collect();
            let candidates = worst.len();
            if keep < worst.len() {
                worst.select_nth_unstable_by(keep, by_score);
                worst.truncate(keep);
            }
            (candidates, worst)
        });
        let order = &mut self.order;
        order.clear();
        let mut candidates = 0;
        for (count, worst) in scored {
            candidates += count;
            order.extend(worst);
        }
        let share = candidates.div_ceil(share);
        if share < order.len() {
            order.select_nth_unstable_by(share, by_score);
            order.truncate(share);
        }
        order.sort_unstable_by(by_score);
        let (mut moved, mut gain) = (0usize, 0.0);
        // Each batch's places are searched on one state of the tree; the moves follow one
        // by one, each checked again on the tree as it is then.
        parallel::search_then_apply(
            tree,
            order,
            SEARCH_BATCH,
            Frontier::default,
            |tree, &(_, n), open| tree.best_place(n, open).unwrap_or(NONE),
            |tree, batch, places| {
                for (&(_, n), &x) in batch.iter().zip(places) {
                    if let Some(saved) = (x != NONE).then(|| tree.move_next_to(n, x)).flatten() {
                        moved += 1;
                        gain += saved;
                    }
                }
            },
        );
        (moved, gain)
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::generate::{SplitMix64, random_boxes};

    proptest::proptest! {
        /// Pushes and pops in any interleaving, with induced costs that tie (a few values,
        /// zero among them): each pop is the least entry by (induced cost, node) of those
        /// pushed and not yet popped, as a scan over them finds it.
        #[test]
        fn the_frontier_pops_the_least_entry(
            steps in proptest::collection::vec((0u8..4, proptest::bool::ANY), 0..200),
        ) {
            let mut open = Frontier::default();
            let mut held: Vec<Candidate> = Vec::new();
            for (i, &(cost, pop)) in steps.iter().enumerate() {
                if pop {
                    let least = held
                        .iter()
                        .enumerate()
                        .min_by(|(_, a), (_, b)| a.induced.total_cmp(&b.induced).then(a.node.cmp(&b.node)))
                        .map(|(i, _)| i);
                    let want = least.map(|i| held.swap_remove(i));
                    let got = open.pop();
                    proptest::prop_assert_eq!(got.map(|c| (c.induced.to_bits(), c.node)), want.map(|c| (c.induced.to_bits(), c.node)));
                } else {
                    // Node ids distinct, as a search's are, and out of order (37 is a unit
                    // modulo the prime 211, past the longest run); the costs repeat.
                    let node = (i as u32 * 37) % 211;
                    let c = Candidate { induced: f64::from(cost) * 0.5, node, depth: 0 };
                    open.push(c);
                    held.push(c);
                }
            }
        }
    }

    /// A balanced tree over `boxes` in a shuffled order, leaves of up to `leaf_size`, laid
    /// out as a build lays its tree out (parents first): the worst kind of tree, which any
    /// reinsertion round improves by far more than 1%.
    pub(in crate::bvh) fn shuffled_tree(
        boxes: &[Aabb3],
        seed: u64,
        leaf_size: usize,
    ) -> (Vec<BvhNode>, Vec<u32>) {
        fn node(
            boxes: &[Aabb3],
            ids: &[u32],
            [lo, hi, leaf_size]: [usize; 3],
            out: &mut Vec<BvhNode>,
        ) -> u32 {
            let at = out.len();
            let b = ids[lo..hi].iter().fold(Aabb3::EMPTY, |b, &i| b.union(boxes[i as usize]));
            out.push(BvhNode::leaf(b, lo as u32, (hi - lo) as u32));
            if hi - lo > leaf_size {
                let mid = lo + (hi - lo) / 2;
                let l = node(boxes, ids, [lo, mid, leaf_size], out);
                let r = node(boxes, ids, [mid, hi, leaf_size], out);
                out[at] = BvhNode::inner(b, l, r);
            }
            at as u32
        }
        let mut rng = SplitMix64::new(seed);
        let mut ids: Vec<u32> = (0..boxes.len() as u32).collect();
        for i in (1..ids.len()).rev() {
            ids.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
        }
        let mut nodes = Vec::new();
        node(boxes, &ids, [0, ids.len(), leaf_size.max(1)], &mut nodes);
        (nodes, ids)
    }

    fn probe_only(nodes: &[BvhNode]) -> f64 {
        let mut tree = Tree::from_nodes(nodes);
        let mut rounds = Rounds::new(nodes.len());
        rounds.run(&mut tree, PROBE_SHARE);
        tree.sah_sum()
    }

    /// The searches' area is the tree's (`half_area_f64`), bit for bit: on boxes with grid
    /// values, signed zeros, flat and inverted sides and NaN, so that moves are chosen as
    /// the cost the tree reports says.
    #[test]
    fn the_lane_area_is_the_trees_area() {
        let mut rng = SplitMix64::new(21);
        let pick = |rng: &mut SplitMix64| match rng.next_u64() % 6 {
            0 => 0.0,
            1 => -0.0,
            2 => rng.range(-3.0, 3.0).round(),
            3 if rng.next_u64().is_multiple_of(8) => f32::NAN,
            _ => rng.range(-1e3, 1e3),
        };
        let (mut empty, mut full) = (0, 0);
        for _ in 0..20_000 {
            let p = |rng: &mut SplitMix64| glam::Vec3::new(pick(rng), pick(rng), pick(rng));
            let b = Aabb3::new(p(&mut rng), p(&mut rng));
            let (want, got) = (super::super::half_area_f64(&b), area(&Box3A::of(&b)));
            assert_eq!(got.to_bits(), want.to_bits(), "{b:?}");
            assert_eq!(
                Box3A::of(&b).to_aabb().min.to_array().map(f32::to_bits),
                b.min.to_array().map(f32::to_bits)
            );
            if b.is_empty() {
                empty += 1
            } else if want > 0.0 {
                full += 1
            }
        }
        assert!(empty > 1000 && full > 1000, "{empty} empty, {full} with area: too few of a kind");
    }

    #[test]
    fn a_probe_that_gains_calls_for_a_full_round() {
        let boxes = random_boxes(2000, 100.0, 2.0, 9);
        let (mut nodes, mut ids) = shuffled_tree(&boxes, 4, 1);
        let before = Tree::from_nodes(&nodes).sah_sum();
        let probed = probe_only(&nodes);
        assert!(probed < before * (1.0 - PROBE_GAIN), "the probe gains {before} -> {probed}");
        optimize(&mut nodes, &mut ids, 0, true, None).unwrap();
        let after = Tree::from_nodes(&nodes).sah_sum();
        assert!(after < probed * 0.99, "a full round follows: {probed} -> {after}");
        let mut sorted = ids.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..2000).collect::<Vec<u32>>(), "every primitive kept");
    }

    #[test]
    fn a_probe_that_gains_little_stops() {
        let boxes = random_boxes(2000, 100.0, 2.0, 9);
        let bvh =
            crate::Bvh::build(&boxes, &crate::BuildParams::sah().with_reinsertion_probe(false)).unwrap();
        let (mut nodes, mut ids) = (bvh.nodes().to_vec(), bvh.indices().to_vec());
        let before = Tree::from_nodes(&nodes).sah_sum();
        let probed = probe_only(&nodes);
        assert!(probed > before * (1.0 - PROBE_GAIN), "SAH splits well: {before} -> {probed}");
        assert_eq!(optimize(&mut nodes, &mut ids, 0, true, None), None);
        assert_eq!((&nodes[..], &ids[..]), (bvh.nodes(), bvh.indices()), "the tree stays as built");
    }
}
