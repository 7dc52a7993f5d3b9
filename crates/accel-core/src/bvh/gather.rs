//! Gathering small subtrees into single leaves, and aligning the leaves to packets: a
//! triangle BLAS's binary tree ends where its wide view's leaves end, so that the tree
//! keeps no nodes that no ray walk reads, and its slots are its packet lanes, so that no
//! map between the two is stored.
//!
//! The wide view never opens a subtree of at most [`RAY_LEAF_GATHER`] primitives: it tests
//! all of them together, four to a SIMD packet. The binary nodes below such a subtree's
//! root steer only the binary walks (shape, pair and point queries), which a leaf of a few
//! triangles serves as well, while they make two thirds of a BLAS's nodes: a third of its
//! memory and of its file, and of the checks a load runs. Gathering them keeps the slots,
//! their order and every box the wide view is made from, so the wide view stays the same,
//! lane for lane.

use super::wide::{NO_SOURCE, RAY_LEAF_GATHER};
use super::{Bvh, BvhNode, NodeKind};

impl Bvh {
    /// Makes every subtree of at most `limit` primitives (below an inner node of more) one
    /// leaf of its slots, with its root's box, and renumbers the nodes depth first as
    /// every build lays them out; the slots and their order stay. The build's SAH cost
    /// becomes the gathered tree's, the reference of [`Bvh::sah_growth`].
    pub(crate) fn gather_leaves(&mut self, limit: usize) {
        let below = primitives_below(self);
        let old = &self.nodes[..];
        let mut nodes: Vec<BvhNode> = Vec::with_capacity(old.len());
        // Depth first, left first: (old index, its depth, where its parent waits for the
        // index of its right child). The left child always comes right after its parent.
        let mut pending: Vec<(u32, u32, Option<usize>)> = vec![(0, 0, None)];
        let (mut covered, mut deepest) = (0u32, 0u32);
        while let Some((at, depth, parent)) = pending.pop() {
            let here = nodes.len();
            if let Some(parent) = parent {
                nodes[parent].right = here as i32;
            }
            let node = old[at as usize];
            match node.kind() {
                NodeKind::Inner { left, right } if below[at as usize] as usize > limit => {
                    nodes.push(BvhNode::inner(node.bounds(), here as u32 + 1, 0));
                    pending.push((right, depth + 1, Some(here)));
                    pending.push((left, depth + 1, None));
                }
                kind => {
                    // A leaf, or a small subtree: its slots are the next `below` ones, as
                    // every build hands them out leaf by leaf in this order.
                    debug_assert!(
                        !matches!(kind, NodeKind::Leaf(ref slots) if slots.start != covered as usize),
                        "node {at}'s slots are not in depth-first order"
                    );
                    let count = below[at as usize];
                    nodes.push(BvhNode::leaf(node.bounds(), covered, count));
                    covered += count;
                    deepest = deepest.max(depth);
                }
            }
        }
        debug_assert_eq!(covered as usize, self.indices.len());
        // A third or so of the room reserved is used: the tree keeps only what it holds.
        nodes.shrink_to_fit();
        self.nodes = nodes.into();
        self.max_depth = deepest;
        self.build_sah_cost = self.sah_cost_on_threads();
    }
}

impl Bvh {
    /// Starts every leaf's slots at a multiple of `block`, leaf after leaf in the order
    /// they hold them, with [`NO_SOURCE`] in the slots before each leaf's start and after
    /// the last leaf up to a multiple of `block`. A triangle BLAS aligns its tree to its
    /// packets: slot `s` is then lane `s % 4` of packet `s / 4`, which its binary walks, its
    /// hits and its saved files read without a map. The nodes, their order and their boxes
    /// stay; the slots of each leaf keep their order.
    pub(crate) fn align_leaves(&mut self, block: usize) {
        let old = &self.indices[..];
        let mut indices: Vec<u32> = Vec::with_capacity(old.len() + old.len() / 2);
        let mut nodes = self.nodes.to_vec();
        for node in nodes.iter_mut().filter(|n| n.is_leaf()) {
            let slots = node.leaf_range();
            indices.resize(indices.len().next_multiple_of(block), NO_SOURCE);
            *node = BvhNode::leaf(node.bounds(), indices.len() as u32, slots.len() as u32);
            indices.extend_from_slice(&old[slots]);
        }
        indices.resize(indices.len().next_multiple_of(block), NO_SOURCE);
        indices.shrink_to_fit();
        self.nodes = nodes.into();
        self.indices = indices.into();
    }
}

/// Per node, the primitives in the leaves below it.
pub(super) fn primitives_below(bvh: &Bvh) -> Vec<u32> {
    let mut below = vec![0u32; bvh.nodes.len()];
    // Children are stored after their parents: one backward sweep sums every node.
    for i in (0..bvh.nodes.len()).rev() {
        below[i] = match bvh.nodes[i].kind() {
            NodeKind::Leaf(slots) => slots.len() as u32,
            NodeKind::Inner { left, right } => {
                let count = |k: u32| below.get(k as usize).copied().unwrap_or(0);
                count(left) + count(right)
            }
        };
    }
    below
}

/// The leaf size a gathered tree may hold: its build's largest leaf, or
/// [`RAY_LEAF_GATHER`] where that is smaller.
pub(crate) fn gathered_leaf_size(max_leaf_size: u32) -> u32 {
    max_leaf_size.max(RAY_LEAF_GATHER as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{PACKET_LANES, WideBvh};
    use crate::{Aabb3, BuildParams, Vec3};
    use proptest::prelude::*;

    fn boxes(points: &[(f32, f32, f32)], size: f32) -> Vec<Aabb3> {
        points
            .iter()
            .map(|&(x, y, z)| {
                let p = Vec3::new(x, y, z);
                Aabb3::new(p, p + Vec3::splat(size))
            })
            .collect()
    }

    /// Up to 300 boxes (points, small boxes or large overlapping ones) and median or SAH
    /// parameters with a largest leaf of 1 to 11.
    fn tree_input() -> impl Strategy<Value = (Vec<Aabb3>, BuildParams)> {
        (
            proptest::collection::vec((-50.0f32..50.0, -50.0f32..50.0, -50.0f32..50.0), 0..300),
            prop_oneof![Just(0.0f32), Just(0.5), Just(20.0)],
            any::<bool>(),
            1u32..12,
        )
            .prop_map(|(points, size, median, leaf)| {
                let params = if median { BuildParams::median() } else { BuildParams::sah() };
                (boxes(&points, size), params.with_max_leaf_size(leaf))
            })
    }

    proptest! {
        /// Gathering keeps a valid tree over the same slots in the same order, holds no
        /// inner node of at most the limit, and leaves the wide view as it was but for
        /// the binary node numbers it names.
        #[test]
        fn gathering_keeps_the_slots_and_the_wide_view((boxes, params) in tree_input()) {
            let leaf = params.max_leaf_size;
            let built = Bvh::build(&boxes, &params).unwrap();
            let mut gathered = built.clone();
            gathered.gather_leaves(RAY_LEAF_GATHER);
            gathered.validate(&boxes).unwrap();
            prop_assert_eq!(&gathered.indices[..], &built.indices[..]);
            let below = primitives_below(&gathered);
            for (i, node) in gathered.nodes.iter().enumerate() {
                if node.is_leaf() {
                    prop_assert!(node.leaf_range().len() as u32 <= gathered_leaf_size(leaf));
                } else {
                    prop_assert!(below[i] as usize > RAY_LEAF_GATHER, "node {} of {}", i, below[i]);
                }
            }
            prop_assert!(gathered.max_depth <= built.max_depth);
            let (a, b) = (WideBvh::gathered(&built), WideBvh::gathered(&gathered));
            prop_assert!(a.same_lanes(&b));
        }

        /// Aligning a gathered tree to packets keeps its nodes, boxes and each leaf's ids in
        /// order, starts every leaf at a multiple of four with padding (and only padding)
        /// between, and gives a wide view of the same lanes whose leaves name, lane for
        /// lane, the ids the unaligned view's do.
        #[test]
        fn aligning_keeps_the_leaves_and_the_wide_view((boxes, params) in tree_input()) {
            let mut gathered = Bvh::build(&boxes, &params).unwrap();
            gathered.gather_leaves(RAY_LEAF_GATHER);
            let mut aligned = gathered.clone();
            aligned.align_leaves(PACKET_LANES);
            aligned.validate(&boxes).unwrap();
            prop_assert_eq!(aligned.nodes.len(), gathered.nodes.len());
            prop_assert_eq!(aligned.indices.len() % PACKET_LANES, 0);
            prop_assert_eq!(aligned.primitive_count(), gathered.primitive_count());
            let mut held = vec![false; aligned.indices.len()];
            for (a, g) in aligned.nodes.iter().zip(gathered.nodes.iter()) {
                let bits = |b: Aabb3| [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z].map(f32::to_bits);
                prop_assert_eq!(bits(a.bounds()), bits(g.bounds()));
                prop_assert_eq!(a.is_leaf(), g.is_leaf());
                if a.is_leaf() {
                    let (ra, rg) = (a.leaf_range(), g.leaf_range());
                    prop_assert!(ra.start % PACKET_LANES == 0 || ra.is_empty());
                    prop_assert_eq!(&aligned.indices[ra.clone()], &gathered.indices[rg]);
                    held[ra].iter_mut().for_each(|h| *h = true);
                } else {
                    prop_assert_eq!((a.left, a.right), (g.left, g.right));
                }
            }
            for (slot, &id) in aligned.indices.iter().enumerate() {
                prop_assert_eq!(id == NO_SOURCE, !held[slot], "slot {}", slot);
            }
            // Padding: less than a packet per leaf.
            let leaves = aligned.nodes.iter().filter(|n| n.is_leaf()).count();
            prop_assert!(aligned.indices.len() < aligned.primitive_count() + PACKET_LANES * leaves.max(1));
            let (listed, lanes) = (WideBvh::gathered(&gathered), WideBvh::from_aligned_bvh(&aligned));
            prop_assert_eq!(listed.nodes.len(), lanes.nodes.len());
            for (n, (a, b)) in listed.nodes.iter().zip(lanes.nodes.iter()).enumerate() {
                prop_assert_eq!(bytemuck::bytes_of(&a.planes), bytemuck::bytes_of(&b.planes), "node {}", n);
                prop_assert_eq!((a.leaf_lanes, a.count), (b.leaf_lanes, b.count), "node {}", n);
                for lane in (0..8).filter(|l| a.leaf_lanes & (1 << l) != 0) {
                    let first = |c: i32| (-(i64::from(c)) - 1) as usize;
                    let count = usize::from(a.count[lane]);
                    let ids = |w: &WideBvh, bvh: &Bvh, c: i32| -> Vec<u32> {
                        w.leaf_slots(first(c), count).map(|s| bvh.indices[s]).collect()
                    };
                    prop_assert_eq!(
                        ids(&listed, &gathered, a.child[lane]),
                        ids(&lanes, &aligned, b.child[lane]),
                        "node {} lane {}", n, lane
                    );
                }
            }
        }
    }

    /// A tree too small to split stays one leaf; one that gathers into its root becomes one.
    #[test]
    fn a_small_tree_gathers_into_its_root() {
        let boxes = boxes(&[(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (6.0, 0.0, 0.0), (9.0, 1.0, 0.0)], 1.0);
        let mut bvh = Bvh::build(&boxes, &BuildParams::sah().with_max_leaf_size(1)).unwrap();
        assert!(bvh.nodes.len() > 1);
        bvh.gather_leaves(RAY_LEAF_GATHER);
        assert_eq!(bvh.nodes.len(), 1);
        assert_eq!(bvh.root().leaf_range(), 0..4);
        assert_eq!(bvh.max_depth, 0);
        bvh.validate(&boxes).unwrap();
    }
}
