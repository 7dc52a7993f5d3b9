//! The nearest-first walk of a wide view, for point queries: each step takes the eight
//! lanes' box distances of one node, and the leaves it reaches are packets of four
//! triangles read front to back, where the binary tree's walk takes one box per step and
//! reads each triangle from its slot's packet lane.

use super::stack::FixedStack;
use super::wide::{PACKET_LANES, WIDTH, WideBvh, record_packet_leaf};
use super::{Bvh, MAX_DEPTH, NO_SOURCE, TraversalStats};
use crate::Aabb3;

/// Marks a stack entry as a node to enter (otherwise it is the lane of a leaf).
const NODE: u8 = u8::MAX;

/// Entries the walk's stack can need: each node entered replaces its entry with at most
/// `WIDTH`, and a view is at most [`MAX_DEPTH`] nodes deep.
const STACK_SIZE: usize = (WIDTH - 1) * MAX_DEPTH as usize + WIDTH + 1;

impl WideBvh {
    /// The walk behind a BLAS's nearest-point query: lanes in order of `lane_distance`
    /// (squared), nearer first, skipping every lane whose distance exceeds `*best` (a
    /// squared distance the primitives lower as nearer ones are found). `primitive` gets
    /// each packet lane of each reached leaf lane — its packet, its lane and its slot —
    /// with `best` (its test is counted here). Allocates nothing. `bvh` is the tree the
    /// view was collapsed from, read only by walks that record the nodes they enter.
    pub(crate) fn nearest_walk<S: TraversalStats>(
        &self,
        bvh: &Bvh,
        lane_distance: impl Fn(&Aabb3) -> f64,
        best: &mut f64,
        stats: &mut S,
        mut primitive: impl FnMut(usize, usize, u32, &mut f64, &mut S),
    ) {
        if self.nodes.is_empty() {
            return;
        }
        // (node, lane or `NODE`, distance): a node to enter, or a leaf lane of a node.
        let mut stack: FixedStack<(u32, u8, f64), STACK_SIZE> = FixedStack::new();
        stack.push((0, NODE, 0.0));
        while let Some((index, lane, d)) = stack.pop() {
            if d > *best {
                continue;
            }
            let node = &self.nodes[index as usize];
            if lane != NODE {
                let lane = usize::from(lane);
                if S::RECORDS_NODES {
                    record_packet_leaf(bvh, self.mirror(bvh).source(index as usize, lane), stats);
                }
                stats.leaf();
                let first = (-(i64::from(node.child[lane])) - 1) as usize;
                let count = usize::from(node.count[lane]);
                for k in 0..count {
                    let (packet, in_packet) = (first + k / PACKET_LANES, k % PACKET_LANES);
                    stats.primitive_test();
                    primitive(packet, in_packet, self.slot_at(packet, in_packet), best, stats);
                }
                continue;
            }
            if S::RECORDS_NODES {
                let origin = self.mirror(bvh).origin(index as usize);
                if origin != NO_SOURCE {
                    stats.entered(origin);
                }
            }
            // The lanes in use within reach, sorted farthest first onto the stack so that
            // the nearest comes off it next (ties: the lower lane first).
            let mut order = [(0.0f64, 0usize); WIDTH];
            let mut k = 0;
            for l in 0..WIDTH {
                let is_leaf = node.leaf_lanes & (1 << l) != 0;
                if !is_leaf && node.child[l] < 0 {
                    continue;
                }
                stats.node();
                let dl = lane_distance(&node.lane_box(l));
                if dl <= *best {
                    let mut at = k;
                    while at > 0 && order[at - 1].0 < dl {
                        order[at] = order[at - 1];
                        at -= 1;
                    }
                    order[at] = (dl, l);
                    k += 1;
                }
            }
            // `order` runs farthest first; pushing it in that order leaves the nearest on
            // top. Equal distances keep lane order, so the higher lane is pushed first.
            for &(dl, l) in &order[..k] {
                if node.leaf_lanes & (1 << l) != 0 {
                    stack.push((index, l as u8, dl));
                } else {
                    stack.push((node.child[l] as u32, NODE, dl));
                }
            }
        }
    }
}
