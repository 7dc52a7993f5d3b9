//! Which binary nodes become wide nodes: the cut of least SAH cost.
//!
//! A wide view is a choice of binary inner nodes to keep as wide nodes (the root always),
//! each holding as lanes the nodes just below it that are leaves or kept wide nodes, at
//! most [`WIDTH`]. Its leaves are fixed (a lane each), so by the SAH the choice costs the
//! sum of its wide nodes' surface areas: the chance that a ray enters each one, times the
//! one eight-lane test it takes there. Opening the widest child first until a node is
//! full approximates that and leaves many nodes near the bottom holding two or three
//! lanes; this module finds the least sum exactly, by dynamic programming over the binary
//! tree (as Ylitie et al. 2017 collapse to compressed wide trees), in one backward sweep
//! over the nodes: for every node and every lane budget `i` from 1 to `WIDTH`, the least
//! cost of its subtree when it fills at most `i` lanes of the wide node above it.

use super::wide::WIDTH;
use super::{Bvh, NodeKind};

/// How one binary node's subtree spreads over lanes.
#[derive(Clone, Copy, Default)]
struct Spread {
    /// Per lane budget `i` (entry `i - 1`): the lanes its left child's subtree fills when
    /// the node's subtree fills at most `i` (its right child's fills the rest), or 0 when
    /// the node takes one lane itself.
    in_lanes: [u8; WIDTH],
    /// The lanes of its own wide node (it is kept as one) that its left child's subtree
    /// fills; its right child's fill the rest of the `WIDTH`.
    own: u8,
}

/// The least-cost cut of a binary tree into wide nodes: per binary node, how its subtree
/// spreads over lanes.
pub(super) struct WideCut {
    spread: Vec<Spread>,
}

impl WideCut {
    /// The cut of `bvh` whose wide nodes' surface areas sum least. `lane_only(node)`: the
    /// node must be one lane (a leaf, or a subtree the view tests as one leaf), never a
    /// wide node nor opened.
    pub(super) fn of(bvh: &Bvh, lane_only: impl Fn(u32) -> bool) -> Self {
        let nodes = &bvh.nodes[..];
        let mut spread = vec![Spread::default(); nodes.len()];
        // Per node and lane budget `i` (entry `i - 1`): the least summed area of the wide
        // nodes its subtree keeps when it fills at most `i` lanes above it.
        let mut cost = vec![[0f32; WIDTH]; nodes.len()];
        // Children are stored after their parents: one backward sweep has both children's
        // costs ready at each node.
        for b in (0..nodes.len()).rev() {
            let NodeKind::Inner { left, right } = nodes[b].kind() else { continue };
            if lane_only(b as u32) {
                continue;
            }
            let (l, r) = (&cost[left as usize], &cost[right as usize]);
            // The least cost of spreading over at most `i` lanes, `k` of them the left
            // child's: ties go to the lower `k`.
            let spread_over = |i: usize| {
                (1..i)
                    .map(|k| (l[k - 1] + r[i - k - 1], k))
                    .fold((f32::INFINITY, 0), |best, c| if c.0 < best.0 { c } else { best })
            };
            let (below_own, own) = spread_over(WIDTH);
            let bounds = nodes[b].bounds();
            let area = if bounds.is_valid() { bounds.half_area() } else { 0.0 };
            let as_wide = area + below_own;
            let mut here = Spread { in_lanes: [0; WIDTH], own: own as u8 };
            let mut costs = [as_wide; WIDTH];
            for i in 2..=WIDTH {
                let (c, k) = spread_over(i);
                // Spreading is no dearer: the lanes stay in the node above, and the node
                // one fewer.
                if c <= as_wide {
                    (costs[i - 1], here.in_lanes[i - 1]) = (c, k as u8);
                }
            }
            (cost[b], spread[b]) = (costs, here);
        }
        Self { spread }
    }

    /// The lanes of `binary`'s wide node, left to right (the binary tree's order), into
    /// `out`: how many. `binary` must be an inner node the cut keeps.
    pub(super) fn lanes(&self, bvh: &Bvh, binary: u32, out: &mut [u32; WIDTH]) -> usize {
        let mut n = 0;
        if let NodeKind::Inner { left, right } = bvh.nodes[binary as usize].kind() {
            let own = usize::from(self.spread[binary as usize].own);
            self.spread_into(bvh, left, own, out, &mut n);
            self.spread_into(bvh, right, WIDTH - own, out, &mut n);
        }
        n
    }

    /// Appends the lanes `node`'s subtree fills with a budget of `lanes`.
    fn spread_into(&self, bvh: &Bvh, node: u32, lanes: usize, out: &mut [u32; WIDTH], n: &mut usize) {
        // Depth first, left first, on a stack of (node, budget): the budgets pending sum
        // to at most `lanes`, each at least 1, so `WIDTH` entries suffice.
        let mut pending = [(0u32, 0usize); WIDTH];
        let mut top = 1;
        pending[0] = (node, lanes);
        while top > 0 {
            top -= 1;
            let (v, budget) = pending[top];
            let k = match bvh.nodes[v as usize].kind() {
                NodeKind::Inner { left, right } if budget >= 2 => {
                    let k = usize::from(self.spread[v as usize].in_lanes[budget - 1]);
                    if k > 0 {
                        pending[top] = (right, budget - k);
                        pending[top + 1] = (left, k);
                        top += 2;
                    }
                    k
                }
                _ => 0,
            };
            if k == 0 {
                out[*n] = v;
                *n += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Aabb3, BuildParams, Vec3};
    use proptest::prelude::*;

    fn area(bvh: &Bvh, node: u32) -> f64 {
        let b = bvh.nodes[node as usize].bounds();
        if b.is_valid() { f64::from(b.half_area()) } else { 0.0 }
    }

    /// The least summed area of the wide nodes below the root over every choice of inner
    /// nodes to keep (each kept node holding at most `WIDTH` lanes): by brute force, every
    /// subset tried.
    fn least(bvh: &Bvh) -> f64 {
        let inner: Vec<u32> =
            (1..bvh.nodes.len() as u32).filter(|&i| !bvh.nodes[i as usize].is_leaf()).collect();
        assert!(inner.len() < 16, "{} inner nodes", inner.len());
        let mut best = f64::INFINITY;
        for mask in 0u32..1 << inner.len() {
            let kept =
                |v: u32| v == 0 || inner.iter().position(|&i| i == v).is_some_and(|k| mask & (1 << k) != 0);
            // Lanes of kept node `w`: the nodes below it that are leaves or kept.
            let lanes = |w: u32| {
                let mut n = 0;
                let mut pending = vec![w];
                while let Some(v) = pending.pop() {
                    match bvh.nodes[v as usize].kind() {
                        NodeKind::Inner { left, right } if v == w || !kept(v) => {
                            pending.extend([left, right])
                        }
                        _ => n += 1,
                    }
                }
                n
            };
            let wide: Vec<u32> =
                std::iter::once(0).chain(inner.iter().copied().filter(|&v| kept(v))).collect();
            if wide.iter().all(|&w| lanes(w) <= WIDTH) {
                best = best.min(wide.iter().skip(1).map(|&w| area(bvh, w)).sum());
            }
        }
        best
    }

    /// The summed area of the wide nodes the cut keeps below `binary` (a kept node).
    fn kept(bvh: &Bvh, cut: &WideCut, binary: u32) -> f64 {
        let mut lanes = [0u32; WIDTH];
        let n = cut.lanes(bvh, binary, &mut lanes);
        lanes[..n]
            .iter()
            .filter(|&&l| !bvh.nodes[l as usize].is_leaf())
            .map(|&l| area(bvh, l) + kept(bvh, cut, l))
            .sum()
    }

    proptest! {
        /// The cut costs what brute force finds least, its wide nodes hold at most `WIDTH`
        /// lanes, and the lanes of all of them together reach every leaf once, in order.
        #[test]
        fn the_cut_is_the_least_and_covers_every_leaf(
            points in proptest::collection::vec((-50.0f32..50.0, -50.0f32..50.0, -50.0f32..50.0), 2..14),
            size in prop_oneof![Just(0.0f32), Just(0.5), Just(20.0)],
        ) {
            let boxes: Vec<Aabb3> = points
                .iter()
                .map(|&(x, y, z)| Aabb3::new(Vec3::new(x, y, z), Vec3::new(x, y, z) + Vec3::splat(size)))
                .collect();
            let bvh = Bvh::build(&boxes, &BuildParams::sah().with_max_leaf_size(1)).unwrap();
            prop_assume!(!bvh.root().is_leaf());
            let cut = WideCut::of(&bvh, |_| false);
            let best = least(&bvh);
            let got = kept(&bvh, &cut, 0);
            prop_assert!((got - best).abs() <= 1e-4 * best.max(1.0), "cut {} least {}", got, best);
            // The leaves, in the order the wide nodes reach them depth first.
            let mut leaves = Vec::new();
            let mut pending = vec![0u32];
            while let Some(w) = pending.pop() {
                let mut lanes = [0u32; WIDTH];
                let n = cut.lanes(&bvh, w, &mut lanes);
                prop_assert!((2..=WIDTH).contains(&n));
                prop_assert!(lanes[..n].windows(2).all(|p| p[0] < p[1]), "lanes in tree order");
                for &l in lanes[..n].iter().rev() {
                    if bvh.nodes[l as usize].is_leaf() { leaves.push(l) } else { pending.push(l) }
                }
            }
            let all: Vec<u32> = (0..bvh.nodes.len() as u32).filter(|&i| bvh.nodes[i as usize].is_leaf()).collect();
            leaves.sort_unstable();
            prop_assert_eq!(leaves, all);
        }
    }
}
