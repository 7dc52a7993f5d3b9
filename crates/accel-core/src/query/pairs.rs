//! Overlapping pairs: one tree against itself (every unordered pair of primitives once, no
//! primitive with itself) or against a second tree placed by a relative transform. Both
//! descend the two trees together on a fixed stack of node pairs, so a pair of subtrees
//! whose boxes are apart is never opened, and neither allocates.

use crate::bvh::{Bvh, BvhNode, MAX_DEPTH, TraversalStats};
use crate::{Aabb3, Affine3A};
use std::ops::Range;

/// Pending node pairs of a self walk. A step on a node with itself pushes three pairs
/// (left with left, right with right, left with right) and goes on with one (two left
/// behind), a step on two nodes pushes two and goes on with one (one left behind); along
/// any path from the root the pending entries add up to about `2 · MAX_DEPTH + 1`. The
/// size below leaves room to spare.
const SELF_STACK: usize = 4 * MAX_DEPTH as usize + 8;

/// Pending node pairs of a walk over two trees: one per step, `2 · MAX_DEPTH` steps.
const CROSS_STACK: usize = 2 * MAX_DEPTH as usize + 4;

/// How the second tree's boxes are carried into the first tree's space.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Placement {
    /// Both trees in one space: boxes compare as they are.
    Same,
    /// The second tree's space to the first's.
    Affine(Affine3A),
}

impl Placement {
    /// `Same` for the identity, so that the common case compares boxes exactly and fast.
    pub(crate) fn of(first_from_second: &Affine3A) -> Self {
        if *first_from_second == Affine3A::IDENTITY {
            Placement::Same
        } else {
            Placement::Affine(*first_from_second)
        }
    }

    /// A box holding `b` carried into the first tree's space, padded so that rounding
    /// never makes it smaller than the exact tests of the leaves see it.
    #[inline]
    pub(crate) fn node_bounds(&self, b: &Aabb3) -> Aabb3 {
        match self {
            Placement::Same => *b,
            Placement::Affine(m) => placed_box(b, m),
        }
    }
}

/// The box of `b` under `m` by centre and half extent (the tight box of the transformed
/// box), widened by a relative 2⁻¹⁶ of every term that went into it — the size, and the
/// centre and translation before they were added (their sum may cancel to near zero while
/// its rounding does not) — to cover rounding. Empty and invalid boxes stay empty.
#[inline]
fn placed_box(b: &Aabb3, m: &Affine3A) -> Aabb3 {
    if !b.is_valid() {
        return Aabb3::EMPTY;
    }
    // Halves first: `min + max` overflows for boxes near f32's limit.
    let local = b.min * 0.5 + b.max * 0.5;
    let half = b.max * 0.5 - b.min * 0.5;
    let centre = m.transform_point3(local);
    let (c0, c1, c2) = (m.matrix3.x_axis.abs(), m.matrix3.y_axis.abs(), m.matrix3.z_axis.abs());
    let reach = glam::Vec3::from(c0 * half.x + c1 * half.y + c2 * half.z);
    let terms = glam::Vec3::from(c0 * local.x.abs() + c1 * local.y.abs() + c2 * local.z.abs())
        + glam::Vec3::from(m.translation.abs());
    let pad = (reach + terms) * (1.0 / 65_536.0);
    Aabb3::new(centre - reach - pad, centre + reach + pad)
}

/// Every pair of leaves of `bvh` whose boxes overlap, a leaf with itself included (as
/// `(range, range)`, for the pairs inside it): `leaves(a, b, stats)` returns `true` to
/// stop. Node pairs tested count as nodes.
pub(crate) fn self_leaf_pairs<S: TraversalStats>(
    bvh: &Bvh,
    stats: &mut S,
    mut leaves: impl FnMut(Range<usize>, Range<usize>, &mut S) -> bool,
) {
    let nodes = bvh.nodes();
    let mut stack = [(0u32, 0u32); SELF_STACK];
    let mut len = 1;
    while len > 0 {
        len -= 1;
        let (a, b) = stack[len];
        let (na, nb) = (&nodes[a as usize], &nodes[b as usize]);
        if a == b {
            if na.is_leaf() {
                stats.leaf();
                if leaves(na.leaf_range(), na.leaf_range(), stats) {
                    return;
                }
            } else {
                let (l, r) = (na.left as u32, na.right as u32);
                stack[len] = (l, r);
                stack[len + 1] = (r, r);
                stack[len + 2] = (l, l);
                len += 3;
            }
            continue;
        }
        stats.node();
        if !na.bounds().overlaps(&nb.bounds()) {
            continue;
        }
        if na.is_leaf() && nb.is_leaf() {
            stats.leaf();
            if leaves(na.leaf_range(), nb.leaf_range(), stats) {
                return;
            }
        } else {
            let (first, second) = open((a, na), (b, nb), nb.bounds().half_area());
            stack[len] = second;
            stack[len + 1] = first;
            len += 2;
        }
    }
}

/// Every pair of leaves, one of `first` and one of `second` placed by `placement`, whose
/// boxes overlap: `leaves([node a, node b], slots a, slots b, stats)` returns `true` to
/// stop.
pub(crate) fn cross_leaf_pairs<S: TraversalStats>(
    first: &Bvh,
    second: &Bvh,
    placement: Placement,
    stats: &mut S,
    mut leaves: impl FnMut([u32; 2], Range<usize>, Range<usize>, &mut S) -> bool,
) {
    let (na_all, nb_all) = (first.nodes(), second.nodes());
    let mut stack = [(0u32, 0u32); CROSS_STACK];
    let mut len = 1;
    while len > 0 {
        len -= 1;
        let (a, b) = stack[len];
        let (na, nb) = (&na_all[a as usize], &nb_all[b as usize]);
        stats.node();
        let placed = placement.node_bounds(&nb.bounds());
        if !na.bounds().overlaps(&placed) {
            continue;
        }
        if na.is_leaf() && nb.is_leaf() {
            stats.leaf();
            if leaves([a, b], na.leaf_range(), nb.leaf_range(), stats) {
                return;
            }
        } else {
            let (first, second) = open((a, na), (b, nb), placed.half_area());
            stack[len] = second;
            stack[len + 1] = first;
            len += 2;
        }
    }
}

/// Whether [`cross_leaf_pairs`] reaches the pair of leaves `leaf_a` of `first` and
/// `leaf_b` of `second`: the walk's own steps, followed down the one path that leads to
/// that pair (the layouts are depth first, so each step's child is found by index).
pub(crate) fn cross_pair_reached(
    first: &Bvh,
    second: &Bvh,
    placement: Placement,
    leaf_a: u32,
    leaf_b: u32,
) -> bool {
    let (na_all, nb_all) = (first.nodes(), second.nodes());
    let toward = |node: &BvhNode, target: u32| {
        if target >= node.right as u32 { node.right as u32 } else { node.left as u32 }
    };
    let (mut a, mut b) = (0u32, 0u32);
    loop {
        let (na, nb) = (&na_all[a as usize], &nb_all[b as usize]);
        let placed = placement.node_bounds(&nb.bounds());
        if !na.bounds().overlaps(&placed) {
            return false;
        }
        if na.is_leaf() && nb.is_leaf() {
            return (a, b) == (leaf_a, leaf_b);
        }
        // `open` never opens a leaf: it opens `a` exactly when its first pair moves `a`.
        let ((next_a, _), _) = open((a, na), (b, nb), placed.half_area());
        if next_a != a {
            a = toward(na, leaf_a);
        } else {
            b = toward(nb, leaf_b);
        }
    }
}

/// The two pairs a pair of nodes (not both leaves) opens into: the inner one's children
/// with the other node, or of two inner ones the larger's (the pair's overlap shrinks
/// fastest so); `b_area` is the second node's area as the first's space sees it.
#[inline]
fn open((a, na): (u32, &BvhNode), (b, nb): (u32, &BvhNode), b_area: f32) -> ((u32, u32), (u32, u32)) {
    let open_a = nb.is_leaf() || (!na.is_leaf() && na.bounds().half_area() >= b_area);
    if open_a {
        ((na.left as u32, b), (na.right as u32, b))
    } else {
        ((a, nb.left as u32), (a, nb.right as u32))
    }
}

/// The pairs of slots of two leaves that pass `test`, as `(first slot, second slot)`;
/// with `same_leaf` (a leaf of one tree paired with itself), each unordered pair once and
/// no slot with itself. Leaves of two trees may have equal slot ranges: only the caller
/// knows whether they are one leaf.
#[inline]
pub(crate) fn slot_pairs<S: TraversalStats>(
    a: Range<usize>,
    b: Range<usize>,
    same_leaf: bool,
    stats: &mut S,
    mut test: impl FnMut(usize, usize) -> bool,
    mut found: impl FnMut(usize, usize) -> bool,
) -> bool {
    for i in a {
        let from = if same_leaf { i + 1 } else { b.start };
        for j in from..b.end {
            stats.primitive_test();
            if test(i, j) {
                stats.candidate();
                if found(i, j) {
                    return true;
                }
            }
        }
    }
    false
}
