//! Which binary node each wide node and lane stands for: what the walks that record the
//! nodes they enter report (binary node ids), and nothing else reads.
//!
//! The view does not keep it: its rays, refits and loads need only the lanes. It is
//! derived from the two trees' shapes when a recording walk first asks. Both trees lay
//! their leaves out in the same depth-first order over the slots, so every node covers a
//! contiguous run of slots, its span, and a binary node's children cover strictly smaller
//! runs. A wide lane stands for the binary node below its wide node's own that covers
//! exactly the lane's span: one walk down from that node finds it. The shapes do not
//! change with refits, so neither does the mirror.

use super::wide::{PACKET_LANES, WIDTH, WideBvh};
use super::{Bvh, MAX_DEPTH, NO_SOURCE, NodeKind};

/// Per wide node, the binary node it was collapsed from, and per lane the binary node the
/// lane stands for (`NO_SOURCE` for a lane out of use, a root that is a leaf, or anything
/// a hostile file leaves unmatched).
#[derive(Clone, Debug)]
pub(super) struct Mirror {
    origins: Box<[u32]>,
    sources: Box<[[u32; WIDTH]]>,
}

/// A run of slots `[start, end)`.
type Span = (u32, u32);

/// The span of nothing: it matches no node.
const NO_SPAN: Span = (u32::MAX, 0);

impl Mirror {
    /// The mirror of `wide`, a view collapsed from `bvh` (or loaded beside it).
    pub(super) fn of(wide: &WideBvh, bvh: &Bvh) -> Self {
        let binary = binary_spans(bvh);
        let lanes = lane_spans(wide);
        let nodes = &wide.nodes[..];
        let mut origins = vec![NO_SOURCE; nodes.len()].into_boxed_slice();
        let mut sources = vec![[NO_SOURCE; WIDTH]; nodes.len()].into_boxed_slice();
        let in_use = |i: usize, lane: usize| {
            let n = &nodes[i];
            n.leaf_lanes & (1 << lane) != 0 || n.child[lane] > 0
        };
        if let Some(root) = nodes.first() {
            let used = (0..WIDTH).filter(|&l| in_use(0, l)).count();
            match used {
                // An empty tree: nothing to enter.
                0 => {}
                // A tree small enough to be one leaf lane: no wide node stands for a
                // binary inner node.
                1 if root.leaf_lanes & 1 != 0 => sources[0][0] = 0,
                _ => origins[0] = 0,
            }
        }
        // Parents before children (the collapse's preorder, which a load checks): each
        // node's origin is set by the lane above it before the node is read.
        for i in 0..nodes.len() {
            let origin = origins[i];
            if origin == NO_SOURCE {
                continue;
            }
            for lane in (0..WIDTH).filter(|&l| in_use(i, l)) {
                let source = descend(bvh, &binary, origin, lanes[i][lane]);
                sources[i][lane] = source;
                let child = nodes[i].child[lane];
                if nodes[i].leaf_lanes & (1 << lane) == 0
                    && let Some(o) =
                        usize::try_from(child).ok().filter(|&c| c > i).and_then(|c| origins.get_mut(c))
                {
                    *o = source;
                }
            }
        }
        Self { origins, sources }
    }

    /// The binary node wide node `node` was collapsed from (`NO_SOURCE`: none).
    #[inline]
    pub(super) fn origin(&self, node: usize) -> u32 {
        self.origins.get(node).copied().unwrap_or(NO_SOURCE)
    }

    /// The binary node lane `lane` of wide node `node` stands for (`NO_SOURCE`: none).
    #[inline]
    pub(super) fn source(&self, node: usize, lane: usize) -> u32 {
        self.sources.get(node).map_or(NO_SOURCE, |s| s[lane])
    }

    /// Bytes held.
    pub(super) fn bytes(&self) -> usize {
        std::mem::size_of_val(&*self.origins) + std::mem::size_of_val(&*self.sources)
    }
}

/// The binary node below `from` (not `from` itself) whose span is `span`, or `NO_SOURCE`.
fn descend(bvh: &Bvh, spans: &[Span], from: u32, span: Span) -> u32 {
    let mut at = from;
    // Each step goes one level down, and no honest tree is deeper than `MAX_DEPTH`.
    for _ in 0..=MAX_DEPTH {
        let Some(NodeKind::Inner { left, right }) = bvh.nodes.get(at as usize).map(|n| n.kind()) else {
            return NO_SOURCE;
        };
        let left_span = spans.get(left as usize).copied().unwrap_or(NO_SPAN);
        at = if span.1 <= left_span.1 { left } else { right };
        if spans.get(at as usize) == Some(&span) {
            return at;
        }
    }
    NO_SOURCE
}

/// Per binary node, the slots its leaves cover: one backward sweep (children come after
/// their parents).
fn binary_spans(bvh: &Bvh) -> Vec<Span> {
    let mut spans = vec![NO_SPAN; bvh.nodes.len()];
    for i in (0..bvh.nodes.len()).rev() {
        spans[i] = match bvh.nodes[i].kind() {
            NodeKind::Leaf(slots) => (slots.start as u32, slots.end as u32),
            NodeKind::Inner { left, right } => {
                let at = |k: u32| if k as usize > i { spans.get(k as usize).copied() } else { None };
                at(left).zip(at(right)).map_or(NO_SPAN, |(l, r)| (l.0.min(r.0), l.1.max(r.1)))
            }
        };
    }
    spans
}

/// Per wide node and lane, the slots the lane covers: a leaf lane its packets' slots, an
/// inner lane its child's lanes' (children come after their parents).
fn lane_spans(wide: &WideBvh) -> Vec<[Span; WIDTH]> {
    let nodes = &wide.nodes[..];
    let mut spans = vec![[NO_SPAN; WIDTH]; nodes.len()];
    for i in (0..nodes.len()).rev() {
        let node = &nodes[i];
        for lane in 0..WIDTH {
            let child = node.child[lane];
            spans[i][lane] = if node.leaf_lanes & (1 << lane) != 0 {
                let first = (-(i64::from(child)) - 1) as usize;
                let count = usize::from(node.count[lane]);
                if count == 0 {
                    NO_SPAN
                } else {
                    let last =
                        wide.checked_slot_at(first + (count - 1) / PACKET_LANES, (count - 1) % PACKET_LANES);
                    match (wide.checked_slot_at(first, 0), last) {
                        (Some(a), Some(b)) if a <= b && b != NO_SOURCE => (a, b + 1),
                        _ => NO_SPAN,
                    }
                }
            } else if child as usize > i && (child as usize) < nodes.len() {
                spans[child as usize].iter().fold(NO_SPAN, |acc, s| {
                    if *s == NO_SPAN { acc } else { (acc.0.min(s.0), acc.1.max(s.1)) }
                })
            } else {
                NO_SPAN
            };
        }
    }
    spans
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::wide::RAY_LEAF_GATHER;
    use crate::{BuildParams, generate};

    /// What the collapse makes each lane of: its lane box is that binary node's box, bit
    /// for bit; a leaf lane's node holds the lane's count of primitives, an inner lane's is
    /// the origin of the child node; every wide node but a leaf root has an origin.
    fn assert_mirrors(bvh: &Bvh, wide: &WideBvh, what: &str) {
        let mirror = Mirror::of(wide, bvh);
        let below = crate::bvh::gather::primitives_below(bvh);
        for (i, node) in wide.nodes.iter().enumerate() {
            let root_leaf = i == 0 && mirror.origin(0) == NO_SOURCE;
            assert!(root_leaf || mirror.origin(i) != NO_SOURCE, "{what}: node {i} has no origin");
            for lane in 0..WIDTH {
                let source = mirror.source(i, lane);
                let is_leaf = node.leaf_lanes & (1 << lane) != 0;
                if !is_leaf && node.child[lane] < 0 {
                    assert_eq!(source, NO_SOURCE, "{what}: node {i} lane {lane} is out of use");
                    continue;
                }
                assert_ne!(source, NO_SOURCE, "{what}: node {i} lane {lane}");
                let b = bvh.nodes[source as usize].bounds();
                assert_eq!(bytemuck::bytes_of(&node.lane_box(lane)), bytemuck::bytes_of(&b), "{what}");
                if is_leaf {
                    assert_eq!(below[source as usize], u32::from(node.count[lane]), "{what}");
                } else {
                    assert_eq!(mirror.origin(node.child[lane] as usize), source, "{what}");
                }
            }
        }
    }

    #[test]
    fn the_mirror_names_the_nodes_each_lane_was_made_of() {
        for count in [0, 1, 5, 9, 40, 3000] {
            let boxes = generate::random_boxes(count, 50.0, 2.0, count as u64 + 3);
            for params in [BuildParams::sah(), BuildParams::median().with_max_leaf_size(3)] {
                let bvh = Bvh::build(&boxes, &params).unwrap_or_else(|e| panic!("{e}"));
                assert_mirrors(&bvh, &WideBvh::from_bvh(&bvh), &format!("{count} boxes {params:?}"));
                let mut aligned = bvh.clone();
                aligned.gather_leaves(RAY_LEAF_GATHER);
                aligned.align_leaves(PACKET_LANES);
                let what = format!("{count} boxes aligned {params:?}");
                assert_mirrors(&aligned, &WideBvh::from_aligned_bvh(&aligned), &what);
            }
        }
    }
}
