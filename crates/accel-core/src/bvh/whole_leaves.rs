//! Leaves a build kept whole, split afterwards: the builder leaves nodes of a few
//! primitives unsplit where a BLAS gathers them into one leaf anyway
//! ([`super::build::build`]), but reinsertion rounds move leaves, and small leaves are
//! what they move best (a wall's triangle taken out of a group of small ones). So once
//! rounds will run ([`super::reinsert::optimize`]), every leaf of more than a block is
//! split as the builder would have split it, and the tree laid out as that build lays it
//! out.

use super::{BvhNode, NodeKind};

/// How a build splits a leaf it kept whole.
pub(super) trait LeafSplitter {
    /// For each leaf of `leaves` (its first slot, its slot count and its depth; in slot
    /// order, apart), orders its slots in `indices` and makes its subtree: root first,
    /// child indices local to it, leaf starts global slots. A subtree of one node leaves
    /// the leaf as it is. The subtrees come in the leaves' order.
    fn split_all(&self, indices: &mut [u32], leaves: &[(usize, usize, u32)]) -> Vec<Vec<BvhNode>>;
}

/// The leaves to split — those of more than `larger_than` primitives — and the splitter
/// that splits them.
pub(super) struct WholeLeaves<'a> {
    pub(super) larger_than: u32,
    pub(super) splitter: &'a dyn LeafSplitter,
}

/// A node still to be written by [`split_layout`]: of the tree as built, or (with `sub`) of
/// the subtree that replaces whole leaf number `sub`; with the link of its parent that is
/// to point at it.
struct Pending {
    node: u32,
    sub: Option<u32>,
    link: Option<(usize, bool)>,
    depth: u32,
}

/// The tree of `nodes` / `indices` with its whole leaves split and laid out again, as a
/// build that split them lays its tree out (depth first, left first, the leaves' slots in
/// the same order): its nodes, its slots, and the depth of its deepest leaf.
///
/// One walk over the nodes finds the leaves, one writes the tree with each leaf's subtree
/// in its place; the boxes are the build's, copied as they are.
pub(super) fn split_layout(
    nodes: &[BvhNode],
    indices: &[u32],
    leaves: WholeLeaves<'_>,
) -> (Vec<BvhNode>, Vec<u32>, u32) {
    let WholeLeaves { larger_than, splitter } = leaves;
    if nodes.is_empty() {
        return (Vec::new(), indices.to_vec(), 0);
    }
    // The leaves with their depths (the builder's guard needs the depth), in slot order,
    // as the splitter takes them; `split_at[node]` names each one's subtree.
    let mut whole: Vec<(u32, usize, usize, u32)> = Vec::new();
    let mut pending = vec![(0u32, 0u32)];
    while let Some((node, depth)) = pending.pop() {
        match nodes[node as usize].kind() {
            NodeKind::Leaf(range) => {
                if range.len() > larger_than as usize {
                    whole.push((node, range.start, range.len(), depth));
                }
            }
            NodeKind::Inner { left, right } => {
                pending.push((right, depth + 1));
                pending.push((left, depth + 1));
            }
        }
    }
    whole.sort_unstable_by_key(|&(_, start, ..)| start);
    let ranges: Vec<(usize, usize, u32)> =
        whole.iter().map(|&(_, start, len, depth)| (start, len, depth)).collect();
    let mut split_indices = indices.to_vec();
    let subtrees = splitter.split_all(&mut split_indices, &ranges);
    let mut split_at = vec![u32::MAX; nodes.len()];
    let mut added = 0;
    for (k, (&(node, ..), sub)) in whole.iter().zip(&subtrees).enumerate() {
        if sub.len() > 1 {
            split_at[node as usize] = k as u32;
            added += sub.len() - 1;
        }
    }

    let mut out: Vec<BvhNode> = Vec::with_capacity(nodes.len() + added);
    let mut out_indices: Vec<u32> = Vec::with_capacity(split_indices.len());
    let mut max_depth = 0;
    let mut stack = vec![Pending { node: 0, sub: None, link: None, depth: 0 }];
    while let Some(Pending { node, sub, link, depth }) = stack.pop() {
        let at = out.len();
        if let Some((parent, is_right)) = link {
            out[parent].link_child(is_right, at);
        }
        // A leaf kept whole gives way to the root of its subtree.
        let (sub, node) = match sub {
            None if split_at[node as usize] != u32::MAX => (Some(split_at[node as usize]), 0),
            kept => (kept, node),
        };
        let n = match sub {
            Some(k) => &subtrees[k as usize][node as usize],
            None => &nodes[node as usize],
        };
        match n.kind() {
            NodeKind::Leaf(range) => {
                let new_start = out_indices.len() as u32;
                out_indices.extend_from_slice(&split_indices[range.clone()]);
                out.push(BvhNode::leaf(n.bounds(), new_start, range.len() as u32));
                max_depth = max_depth.max(depth);
            }
            NodeKind::Inner { left, right } => {
                out.push(BvhNode::inner(n.bounds(), 0, 0));
                // Left is popped first, so it lands right after its parent.
                stack.push(Pending { node: right, sub, link: Some((at, true)), depth: depth + 1 });
                stack.push(Pending { node: left, sub, link: Some((at, false)), depth: depth + 1 });
            }
        }
    }
    (out, out_indices, max_depth)
}
