//! An 8-wide view of a binary BVH for ray traversal: each node holds the boxes of up to
//! eight children in SIMD lanes (two groups of four), so one step tests eight boxes and a
//! ray descends a third as many levels as in a binary tree, each a few cache lines loaded
//! together instead of one dependent load per level. It is derived from the binary tree
//! after every build, and refitted on its own to the same boxes (without allocating).
//! Eight lanes walk faster than four on the same trees; twelve and sixteen no faster than
//! eight.
//!
//! Which binary nodes become wide nodes is the cut of least SAH cost ([`WideCut`]).
//!
//! Its leaves are packets of four primitive slots: a binary subtree of at most
//! [`RAY_LEAF_GATHER`] primitives becomes one leaf lane (its slots gathered into one or two
//! packets), because four primitives tested together in SIMD lanes cost about what one
//! costs alone; a bigger binary leaf takes as many packets as it needs. The owner stores its primitives
//! in that packet order: a TLAS through the view's table of each packet's slots, a BLAS,
//! whose tree is [aligned](Bvh::align_leaves) to packets, with slot `s` in lane `s % 4` of
//! packet `s / 4` and no table (see [`WideBvh::slot_at`]).

use super::gather::primitives_below;
use super::stack::FixedStack;
use super::wide_cut::WideCut;
use super::wide_mirror::Mirror;
use super::{Bvh, MAX_DEPTH, NodeKind, TraversalStats};
use crate::file::Slab;
use crate::ray::EXIT_SCALE;
use crate::{Aabb3, Ray};
use glam::Vec4;
use std::ops::Range;
use std::sync::OnceLock;

/// Children per wide node: `GROUPS` groups of four SIMD lanes.
pub(crate) const WIDTH: usize = 8;

/// Groups of four lanes per node.
pub(super) const GROUPS: usize = WIDTH / 4;

/// Stack entries a wide walk can need: every step pops one entry and pushes at most
/// `WIDTH - 1`.
const STACK_SIZE: usize = (WIDTH - 1) * MAX_DEPTH as usize + 8;

/// No binary node behind this lane; no primitive slot in this packet lane (the
/// [padding](Bvh::PADDING) of a tree aligned to packets).
pub(crate) const NO_SOURCE: u32 = Bvh::PADDING;

/// Primitives per leaf packet.
pub(crate) const PACKET_LANES: usize = 4;

/// BLAS ray walks test a binary subtree of at most this many triangles as one leaf, its
/// triangles four at a time in SIMD lanes (measured faster than four on random rays).
/// Node-recording walks enter all of such a subtree at once
/// (see [`TraversalStats::entered`]).
pub(crate) const RAY_LEAF_GATHER: usize = 8;

/// Subtrees of at least this many primitives have their large children (a quarter of
/// that or more) collapsed on rayon's threads (with the `parallel` feature); the result is
/// the same, bit for bit. Without threads there is nothing to gain from parts.
#[cfg(feature = "parallel")]
const PARALLEL_COLLAPSE: u32 = 4096;
#[cfg(not(feature = "parallel"))]
const PARALLEL_COLLAPSE: u32 = u32::MAX;

/// Up to `WIDTH` children, in lanes, aligned to cache lines. Empty lanes hold the empty
/// box, which every ray misses.
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
pub(crate) struct WideNode {
    /// Per axis, the lanes' `[min, max]` planes (four lanes per group), so that a ray picks
    /// its near and far plane of an axis by the sign of its direction (see
    /// [`WideRayTest`]).
    pub(super) planes: [[[Vec4; GROUPS]; 2]; 3],
    /// Per lane, the spec's encoding: `>= 0` a child `WideNode`, `< 0` a leaf whose packets
    /// start at `-child - 1`.
    pub(super) child: [i32; WIDTH],
    /// Per lane, a leaf's primitive count (its packets: the count over four, rounded up);
    /// leaves hold at most `BuildParams::MAX_LEAF_SIZE`.
    pub(super) count: [u16; WIDTH],
    /// Bit `k` set: lane `k` is a leaf (the sign bits of `child`, kept ready).
    pub(super) leaf_lanes: u32,
    /// Zeros to the cache line: padding spelt out, so that a node is plain bytes to
    /// save and map.
    pub(super) padding: [u32; 3],
}

impl WideNode {
    pub(super) const EMPTY: Self = Self {
        planes: [[[Vec4::INFINITY; GROUPS], [Vec4::NEG_INFINITY; GROUPS]]; 3],
        child: [-1; WIDTH],
        count: [0; WIDTH],
        leaf_lanes: 0,
        padding: [0; 3],
    };

    /// Lanes in use (those with a non-empty box), for statistics only.
    #[inline(always)]
    fn lanes(&self) -> u32 {
        (0..GROUPS).map(|g| self.planes[0][0][g].cmple(self.planes[0][1][g]).bitmask().count_ones()).sum()
    }

    fn set_bounds(&mut self, lane: usize, bvh: &Bvh, node: u32) {
        self.set_box(lane, &bvh.nodes[node as usize].bounds());
    }

    pub(super) fn set_box(&mut self, lane: usize, b: &Aabb3) {
        for axis in 0..3 {
            self.planes[axis][0][lane / 4][lane % 4] = b.min[axis];
            self.planes[axis][1][lane / 4][lane % 4] = b.max[axis];
        }
    }

    /// The union of the lanes' boxes (empty lanes add nothing).
    fn bounds(&self) -> Aabb3 {
        let low = |axis: usize| self.planes[axis][0][0].min(self.planes[axis][0][1]).min_element();
        let high = |axis: usize| self.planes[axis][1][0].max(self.planes[axis][1][1]).max_element();
        Aabb3::new(glam::Vec3::new(low(0), low(1), low(2)), glam::Vec3::new(high(0), high(1), high(2)))
    }

    /// Makes `lane` a leaf of `count` primitives whose packets start at `first`.
    fn set_leaf(&mut self, lane: usize, (first, count): (usize, u32)) {
        self.child[lane] = -(first as i32) - 1;
        self.count[lane] = count as u16;
        self.leaf_lanes |= 1 << lane;
    }
}

/// The wide nodes; node 0 is the root.
#[derive(Clone, Debug)]
pub(crate) struct WideBvh {
    pub(super) nodes: Slab<WideNode>,
    /// Per leaf packet, the binary slots in its lanes (`NO_SOURCE` pads a leaf's last
    /// one); empty for a view of a tree aligned to packets, whose slots are the lanes.
    pub(super) packet_slots: Slab<[u32; PACKET_LANES]>,
    /// Made from a tree [aligned](Bvh::align_leaves) to packets: a leaf lane's packets are
    /// its binary leaf's slots over four.
    pub(super) aligned: bool,
    /// Which binary node each node and lane stands for: made by the first walk that
    /// records the nodes it enters (see [`Mirror`]), never by a build or a load.
    mirror: OnceLock<Mirror>,
}

/// Two views are equal when their lanes and packets are; whether either has made its
/// mirror yet does not count (it follows from the two trees).
impl PartialEq for WideBvh {
    fn eq(&self, other: &Self) -> bool {
        self.nodes == other.nodes && self.packet_slots == other.packet_slots && self.aligned == other.aligned
    }
}

/// What a collapse reads of the binary tree besides its nodes: the primitives below each
/// node, the cut into wide nodes, and which nodes are lanes only.
struct Shape<'a> {
    below: &'a [u32],
    cut: &'a WideCut,
    lane_only: &'a (dyn Fn(u32) -> bool + Sync),
}

/// A wide tree being collapsed from a binary one, in arrays that grow.
struct Collapse {
    nodes: Vec<WideNode>,
    packet_slots: Vec<[u32; PACKET_LANES]>,
    aligned: bool,
}

impl Collapse {
    /// [`WideBvh::from_bvh`], collapsing the large children of subtrees of at least
    /// `parts_from` primitives as parts on rayon's threads (with the `parallel` feature);
    /// with `gather`, the subtrees of at most [`RAY_LEAF_GATHER`] primitives of a view that
    /// is not `aligned` are single leaf lanes.
    fn of(bvh: &Bvh, parts_from: u32, aligned: bool, gather: bool) -> Self {
        let packets = if aligned { 0 } else { bvh.indices.len() / 2 + 1 };
        let mut wide = Self::empty(bvh.nodes.len() / 2 + 1, packets, aligned);
        let below = primitives_below(bvh);
        // A leaf lane of an aligned view is one binary leaf: its inner nodes all open (a
        // gathered tree has none of `RAY_LEAF_GATHER` primitives or fewer).
        let gather = gather && !aligned;
        let lane_only = |node: u32| {
            bvh.nodes[node as usize].is_leaf() || (gather && below[node as usize] as usize <= RAY_LEAF_GATHER)
        };
        if lane_only(0) {
            let mut n = WideNode::EMPTY;
            if below[0] > 0 {
                n.set_bounds(0, bvh, 0);
                n.set_leaf(0, wide.packet_leaf(bvh, 0));
            }
            wide.nodes.push(n);
        } else {
            let cut = WideCut::of(bvh, lane_only);
            wide.collapse(bvh, &Shape { below: &below, cut: &cut, lane_only: &lane_only }, 0, parts_from);
        }
        wide.nodes.shrink_to_fit();
        wide.packet_slots.shrink_to_fit();
        wide
    }

    /// No nodes yet, room for `nodes` and `packets`.
    fn empty(nodes: usize, packets: usize, aligned: bool) -> Self {
        Self { nodes: Vec::with_capacity(nodes), packet_slots: Vec::with_capacity(packets), aligned }
    }

    /// Appends the wide node of binary node `binary` (an inner node the cut keeps) and
    /// those below it; returns its index.
    fn collapse(&mut self, bvh: &Bvh, shape: &Shape<'_>, binary: u32, parts_from: u32) -> i32 {
        let index = self.nodes.len();
        self.nodes.push(WideNode::EMPTY);
        let (below, aligned) = (shape.below, self.aligned);
        let opens = |node: u32| !(shape.lane_only)(node);
        let mut kids = [0u32; WIDTH];
        let n = shape.cut.lanes(bvh, binary, &mut kids);
        // Lanes left to right, as the binary tree orders them (its depth-first node order):
        // the walks sort lanes by distance anyway, and in this order the packets, taken
        // leaf by leaf, hold the slots in their own order, so that walking slot by slot
        // reads the packets front to back. The cut hands them out in that order.
        debug_assert!(kids[..n].windows(2).all(|p| p[0] < p[1]), "lanes out of the tree's order");
        // Large subtrees are collapsed on other threads into parts of their own, appended
        // below in lane order: the nodes and packets the sequential walk makes, in its order.
        let mut parts: Vec<Option<Collapse>> = if below[binary as usize] >= parts_from {
            crate::parallel::map_tasks(&kids[..n], |&kid| {
                (opens(kid) && below[kid as usize] >= parts_from / 4).then(|| {
                    let mut part = Collapse::empty(0, 0, aligned);
                    part.collapse(bvh, shape, kid, parts_from);
                    part
                })
            })
        } else {
            Vec::new()
        };
        let mut node = WideNode::EMPTY;
        for (lane, &kid) in kids[..n].iter().enumerate() {
            node.set_bounds(lane, bvh, kid);
            if let Some(part) = parts.get_mut(lane).and_then(Option::take) {
                node.child[lane] = self.append(part);
                continue;
            }
            if opens(kid) {
                node.child[lane] = self.collapse(bvh, shape, kid, parts_from);
            } else {
                node.set_leaf(lane, self.packet_leaf(bvh, kid));
            }
        }
        self.nodes[index] = node;
        index as i32
    }

    /// Appends a part collapsed on its own (its root is its node 0), shifting its child
    /// and packet indices past what this one holds; returns the index of its root.
    fn append(&mut self, part: Collapse) -> i32 {
        let node_base = self.nodes.len() as i32;
        let packet_base = self.packet_slots.len() as i32;
        self.nodes.extend(part.nodes.into_iter().map(|mut node| {
            for (lane, child) in node.child.iter_mut().enumerate() {
                if node.leaf_lanes & (1 << lane) != 0 {
                    // `-first - 1` for packets from `first`: shifting `first` lowers it.
                    *child -= packet_base;
                } else if *child >= 0 {
                    *child += node_base;
                }
            }
            node
        }));
        self.packet_slots.extend(part.packet_slots);
        node_base
    }

    /// Gathers the slots below binary node `binary` (left to right) into new packets: the
    /// first packet and the primitive count. In an aligned view `binary` is a leaf, whose
    /// slots are its packets' lanes already.
    fn packet_leaf(&mut self, bvh: &Bvh, binary: u32) -> (usize, u32) {
        if self.aligned {
            let slots = bvh.nodes[binary as usize].leaf_range();
            debug_assert!(slots.start.is_multiple_of(PACKET_LANES), "leaf {binary} does not start a packet");
            return (slots.start / PACKET_LANES, slots.len() as u32);
        }
        let first = self.packet_slots.len();
        let mut lane = PACKET_LANES;
        let mut count = 0u32;
        // Depth-first, left first: one pending right child per level at most.
        let mut pending: FixedStack<u32, { MAX_DEPTH as usize + 2 }> = FixedStack::new();
        pending.push(binary);
        while let Some(node) = pending.pop() {
            match bvh.nodes[node as usize].kind() {
                NodeKind::Inner { left, right } => {
                    pending.push(right);
                    pending.push(left);
                }
                NodeKind::Leaf(slots) => {
                    for slot in slots {
                        if lane == PACKET_LANES {
                            self.packet_slots.push([NO_SOURCE; PACKET_LANES]);
                            lane = 0;
                        }
                        if let Some(packet) = self.packet_slots.last_mut() {
                            packet[lane] = slot as u32;
                        }
                        lane += 1;
                        count += 1;
                    }
                }
            }
        }
        (first, count)
    }
}

impl WideBvh {
    /// Collapses `bvh`, a tree over entities whose tests cost far more than a box test (a
    /// scene's instances, each a BLAS walk): the binary inner nodes kept as wide nodes
    /// are the cut whose surface areas sum least ([`WideCut`]), each holding up to
    /// `WIDTH` lanes, and every leaf lane is one binary leaf, so that the eight-lane node
    /// test is the box test of each leaf, and of its entity where it holds one (every leaf
    /// of a scene's TLAS, see [`BuildParams::for_instances`](crate::BuildParams::for_instances)).
    /// Gathered into one lane as a BLAS gathers triangles (subtrees of up to
    /// [`RAY_LEAF_GATHER`]), instances would have a ray test their boxes one after the
    /// other, where the lane test does eight at once.
    pub(crate) fn from_bvh(bvh: &Bvh) -> Self {
        Self::from_bvh_in_parts(bvh, PARALLEL_COLLAPSE, false, false)
    }

    /// [`Self::from_bvh`] with every subtree of at most [`RAY_LEAF_GATHER`] primitives one
    /// packet leaf, not opened: the lanes that [`Self::from_aligned_bvh`] makes of the
    /// same tree gathered and aligned, which the tests check it against.
    #[cfg(test)]
    pub(crate) fn gathered(bvh: &Bvh) -> Self {
        Self::from_bvh_in_parts(bvh, PARALLEL_COLLAPSE, false, true)
    }

    /// [`Self::from_bvh`] for a tree [aligned](Bvh::align_leaves) to packets: every leaf
    /// lane is one binary leaf, whose slots are its packets' lanes, so the view keeps no
    /// table of them.
    pub(crate) fn from_aligned_bvh(bvh: &Bvh) -> Self {
        Self::from_bvh_in_parts(bvh, PARALLEL_COLLAPSE, true, false)
    }

    /// [`Self::from_bvh`] or [`Self::from_aligned_bvh`] (or with `gather`,
    /// [`Self::gathered`]), collapsing the large children of subtrees of at least
    /// `parts_from` primitives as parts on rayon's threads (with the `parallel` feature).
    fn from_bvh_in_parts(bvh: &Bvh, parts_from: u32, aligned: bool, gather: bool) -> Self {
        let c = Collapse::of(bvh, parts_from, aligned, gather);
        Self { nodes: c.nodes.into(), packet_slots: c.packet_slots.into(), aligned, mirror: OnceLock::new() }
    }

    /// The same lanes, boxes, children and packets, bit for bit (`==` compares the boxes
    /// as floats).
    #[cfg(test)]
    pub(crate) fn same_lanes(&self, other: &Self) -> bool {
        let nodes = |w: &Self| bytemuck::cast_slice::<WideNode, u8>(&w.nodes).to_vec();
        nodes(self) == nodes(other)
            && self.packet_slots[..] == other.packet_slots[..]
            && self.aligned == other.aligned
    }

    /// The binary slot in lane `lane` of leaf packet `packet` (`NO_SOURCE` for padding):
    /// the order in which the owner lays out its primitives for the leaf test.
    #[inline(always)]
    pub(crate) fn slot_at(&self, packet: usize, lane: usize) -> u32 {
        if self.aligned { (packet * PACKET_LANES + lane) as u32 } else { self.packet_slots[packet][lane] }
    }

    /// A view of these nodes and packet table (a loaded one; [`Self::check_stored`]
    /// checks it).
    pub(super) fn from_parts(
        nodes: Slab<WideNode>,
        packet_slots: Slab<[u32; PACKET_LANES]>,
        aligned: bool,
    ) -> Self {
        Self { nodes, packet_slots, aligned, mirror: OnceLock::new() }
    }

    /// [`Self::slot_at`] for an index that may lie past the table (read off a hostile
    /// file): `None` there.
    #[inline]
    pub(super) fn checked_slot_at(&self, packet: usize, lane: usize) -> Option<u32> {
        if self.aligned {
            u32::try_from(packet * PACKET_LANES + lane).ok()
        } else {
            self.packet_slots.get(packet).map(|p| p[lane])
        }
    }

    /// Which binary node each node and lane stands for, made on first use (one pass over
    /// both trees, an allocation of 36 bytes a node): only the walks that record the
    /// nodes they enter ask.
    pub(super) fn mirror(&self, bvh: &Bvh) -> &Mirror {
        self.mirror.get_or_init(|| Mirror::of(self, bvh))
    }

    /// The binary slots of the leaf of `count` primitives whose packets start at `first`
    /// (they fill its lanes in order, padding after them): what a leaf callback of
    /// [`Self::traverse_ray`] tests when it does not use packets.
    #[inline(always)]
    pub(crate) fn leaf_slots(&self, first: usize, count: usize) -> impl Iterator<Item = usize> + '_ {
        (0..count).map(move |k| self.slot_at(first + k / PACKET_LANES, k % PACKET_LANES) as usize)
    }

    /// Refits every lane to its primitives' new boxes (`slot_box(slot)` for the primitive
    /// in a binary slot; an invalid box adds nothing), children before parents: a leaf
    /// lane takes the union of its slots' boxes, an inner lane the union of its child's
    /// lanes. Min and max are exact whatever the order of the unions, so each lane gets,
    /// bit for bit, the box its binary node gets from the same refit, without reading the
    /// binary tree. No allocation.
    pub(crate) fn refit(&mut self, slot_box: impl Fn(usize) -> Aabb3) {
        let (slots, aligned) = (&self.packet_slots[..], self.aligned);
        let slot_at = |packet: usize, lane: usize| {
            if aligned { packet * PACKET_LANES + lane } else { slots[packet][lane] as usize }
        };
        let nodes = &mut self.nodes[..];
        for i in (0..nodes.len()).rev() {
            let mut node = nodes[i];
            for lane in 0..WIDTH {
                let child = node.child[lane];
                let b = if node.leaf_lanes & (1 << lane) != 0 {
                    let first = (-(i64::from(child)) - 1) as usize;
                    (0..usize::from(node.count[lane])).fold(Aabb3::EMPTY, |acc, k| {
                        let b = slot_box(slot_at(first + k / PACKET_LANES, k % PACKET_LANES));
                        if b.is_valid() { acc.union(b) } else { acc }
                    })
                } else if child > 0 {
                    nodes[child as usize].bounds()
                } else {
                    continue;
                };
                node.set_box(lane, &b);
            }
            nodes[i] = node;
        }
    }

    /// Bytes held: the wide nodes, the packet table, and the mirror once a recording walk
    /// has made it.
    pub(crate) fn bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<WideNode>()
            + self.packet_slots.len() * std::mem::size_of::<[u32; PACKET_LANES]>()
            + self.mirror.get().map_or(0, Mirror::bytes)
    }

    /// The front-to-back ray walk over the wide nodes: each lane's box is tested with the
    /// slab test of [`Ray::intersect_aabb`] (bit for bit); the hits of a node are
    /// visited nearest first. `leaf` gets a leaf's packets and primitive count, may lower
    /// `t_max` (closest hit) and returns `true` to stop (any hit). `bvh` is the tree this
    /// view was collapsed from, read only by walks that record the nodes they enter.
    /// `FIRST_HIT`: `leaf` never lowers `t_max` (it stops at its first hit instead), so
    /// no box or stack entry needs checking against it again. The lanes are tested by `L`
    /// (made from `proof`): [`WideRayTest`] anywhere, or an AVX test where the CPU has it.
    #[inline(always)]
    pub(crate) fn traverse_ray<const FIRST_HIT: bool, S: TraversalStats, L: LaneTest>(
        &self,
        bvh: &Bvh,
        ray: &Ray,
        proof: L::Proof,
        mut leaf: impl FnMut(Range<usize>, u32, &mut f32, &mut S) -> bool,
        stats: &mut S,
    ) {
        let test = L::new(ray, proof);
        let mut t_max = ray.t_max;
        // Whether entry distance `t` is still within reach (always, when `t_max` stays).
        let within = |t: f32, t_max: f32| FIRST_HIT || t <= t_max;
        // (inner child, entry distance): leaves never wait on the stack.
        let mut stack: WalkStack = FixedStack::new();
        // The node array once: each `Slab` deref is a match (and for a mapped file a range
        // check) that the compiler does not hoist out of the loop.
        let nodes: &[WideNode] = &self.nodes;
        let mut current = 0usize;
        loop {
            if S::RECORDS_NODES {
                let origin = self.mirror(bvh).origin(current);
                if origin != NO_SOURCE {
                    stats.entered(origin);
                }
            }
            let node = &nodes[current];
            for _ in 0..node.lanes() {
                stats.node();
            }
            let (t_near, hits) = test.entries(node, t_max);
            // Leaves first, nearest first, so that a hit shrinks `t_max` before any inner
            // child is entered or pushed (and an any-hit walk meets near occluders first,
            // which measured faster than lane order on primary rays).
            let leaves = hits & node.leaf_lanes;
            if leaves != 0 {
                let mut order = [0usize; WIDTH];
                let k = lanes_in_order(leaves, &t_near, &mut order);
                for &lane in &order[..k] {
                    if !within(t_near[lane], t_max) {
                        break;
                    }
                    if S::RECORDS_NODES {
                        record_packet_leaf(bvh, self.mirror(bvh).source(current, lane), stats);
                    }
                    stats.leaf();
                    let first = (-(node.child[lane] as i64) - 1) as usize;
                    let count = node.count[lane] as u32;
                    let packets = first..first + (count as usize).div_ceil(PACKET_LANES);
                    if leaf(packets, count, &mut t_max, stats) {
                        return;
                    }
                }
            }
            // Inner children: the nearest is entered next, the others wait on the stack,
            // farthest first.
            let inner = hits & !node.leaf_lanes;
            if inner != 0 {
                let mut order = [0usize; WIDTH];
                let k = lanes_in_order(inner, &t_near, &mut order);
                // Most nodes have one or two inner hits: the nearest is entered at once,
                // the other (if any) pushed, without the general loop.
                let (near, far) = (order[0], order[1]);
                if k <= 2 {
                    if within(t_near[near], t_max) {
                        if k == 2 && within(t_near[far], t_max) {
                            stack.push((node.child[far], t_near[far]));
                        }
                        current = node.child[near] as usize;
                        continue;
                    }
                } else if let Some(child) =
                    enter_nearest(node, &order[..k], &t_near, |t| within(t, t_max), &mut stack)
                {
                    current = child;
                    continue;
                }
            }
            let Some(child) = pop_within(&mut stack, |t| within(t, t_max)) else { return };
            current = child;
        }
    }
}

/// The walk's stack: inner children waiting with their entry distances.
pub(super) type WalkStack = FixedStack<(i32, f32), STACK_SIZE>;

/// Of a node's inner lanes in `order` (nearest first), those whose entry `within`
/// accepts: the nearest is returned to be entered next, the others wait on `stack`,
/// farthest first (so the nearer ones come off it first).
#[inline(always)]
pub(super) fn enter_nearest(
    node: &WideNode,
    order: &[usize],
    t_near: &[f32; WIDTH],
    within: impl Fn(f32) -> bool,
    stack: &mut WalkStack,
) -> Option<usize> {
    let mut next: Option<(i32, f32)> = None;
    for &lane in order.iter().rev() {
        let t = t_near[lane % WIDTH];
        if within(t)
            && let Some(later) = next.replace((node.child[lane % WIDTH], t))
        {
            stack.push(later);
        }
    }
    next.map(|(child, _)| child as usize)
}

/// The next waiting child whose entry `within` still accepts (the others are dropped),
/// or `None` when the stack runs out.
#[inline(always)]
pub(super) fn pop_within(stack: &mut WalkStack, within: impl Fn(f32) -> bool) -> Option<usize> {
    loop {
        let (child, t_entry) = stack.pop()?;
        if within(t_entry) {
            return Some(child as usize);
        }
    }
}

/// Writes the lanes set in `mask` into `order` by entry distance, nearest first, and
/// returns how many there are.
#[inline(always)]
pub(super) fn lanes_in_order(mask: u32, t_near: &[f32; WIDTH], order: &mut [usize; WIDTH]) -> usize {
    let mask = mask & ((1 << WIDTH) - 1);
    if mask == 0 {
        return 0;
    }
    // One or two lanes, most calls: no loop.
    let first = mask.trailing_zeros() as usize % WIDTH;
    let rest = mask & (mask - 1);
    if rest == 0 {
        order[0] = first;
        return 1;
    }
    if rest & (rest - 1) == 0 {
        let second = rest.trailing_zeros() as usize % WIDTH;
        let swap = t_near[second] < t_near[first];
        order[0] = if swap { second } else { first };
        order[1] = if swap { first } else { second };
        return 2;
    }
    let mut k = 0;
    let mut bits = mask;
    while bits != 0 {
        let lane = bits.trailing_zeros() as usize % WIDTH;
        bits &= bits - 1;
        let mut at = k % WIDTH;
        // Insertion sort: at most `WIDTH` lanes, mostly one to three.
        while at > 0 && t_near[order[at - 1] % WIDTH] > t_near[lane] {
            order[at] = order[at - 1];
            at -= 1;
        }
        order[at] = lane;
        k += 1;
    }
    k
}

/// Records a leaf lane's binary node and, when it stands for a subtree gathered into
/// packets, every node of that subtree (parents before children): all of their triangles
/// are tested together, none of their boxes.
pub(super) fn record_packet_leaf<S: TraversalStats>(bvh: &Bvh, source: u32, stats: &mut S) {
    let mut pending: FixedStack<u32, { MAX_DEPTH as usize + 2 }> = FixedStack::new();
    pending.push(source);
    while let Some(node) = pending.pop() {
        // A mirror read off a hostile file may name no node: nothing is recorded then.
        let Some(n) = bvh.nodes.get(node as usize) else { continue };
        stats.entered(node);
        if let NodeKind::Inner { left, right } = n.kind() {
            pending.push(right);
            pending.push(left);
        }
    }
}

/// A ray prepared for the box test of a wide node's lanes.
pub(crate) trait LaneTest {
    /// What making one needs: `()`, or a proof that the CPU has the instructions it uses.
    type Proof: Copy;
    /// Prepares `ray`.
    fn new(ray: &Ray, proof: Self::Proof) -> Self;
    /// Entry distances of the lanes and the bitmask of the lanes hit within `t_max`.
    fn entries(&self, n: &WideNode, t_max: f32) -> ([f32; WIDTH], u32);
}

/// A ray splatted across lanes, with the side (0: min, 1: max) of its near plane on each
/// axis: picking planes by the direction's sign once per ray saves the node test a select
/// per plane. Portable: glam's four-lane vectors (SSE2 on x86-64), a group at a time.
pub(crate) struct WideRayTest {
    origin: [Vec4; 3],
    inv: [Vec4; 3],
    /// The inverse for exit planes, widened as [`Ray::intersect_aabb`] widens it.
    inv_far: [Vec4; 3],
    near_side: [usize; 3],
    t_min: Vec4,
}

impl LaneTest for WideRayTest {
    type Proof = ();

    #[inline(always)]
    fn new(ray: &Ray, _: ()) -> Self {
        let o = ray.origin;
        let i = ray.inv_direction;
        // A negative direction meets the max plane first; `-0.0` counts as negative, as
        // its infinite inverse does.
        let side = |axis: usize| i[axis].is_sign_negative() as usize;
        Self {
            origin: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            inv: [Vec4::splat(i.x), Vec4::splat(i.y), Vec4::splat(i.z)],
            inv_far: [i.x, i.y, i.z].map(|i| Vec4::splat(i * EXIT_SCALE)),
            near_side: [side(0), side(1), side(2)],
            t_min: Vec4::splat(ray.t_min),
        }
    }

    #[inline(always)]
    fn entries(&self, n: &WideNode, t_max: f32) -> ([f32; WIDTH], u32) {
        let mut t_near = [0.0f32; WIDTH];
        let mut hits = 0u32;
        for g in 0..GROUPS {
            let mut near = self.t_min;
            let mut far = Vec4::INFINITY;
            for k in 0..3 {
                let side = self.near_side[k] & 1;
                let near_plane = n.planes[k][side][g];
                let far_plane = n.planes[k][side ^ 1][g];
                // NaN (0 · ∞: the origin on a plane it runs along) must not constrain: as
                // the first operand of SSE max/min it yields the second; f32::max/min
                // ignore it.
                near = ((near_plane - self.origin[k]) * self.inv[k]).max(near);
                far = ((far_plane - self.origin[k]) * self.inv_far[k]).min(far);
            }
            let far = far.min(Vec4::splat(t_max));
            t_near[4 * g..4 * g + 4].copy_from_slice(&near.to_array());
            hits |= near.cmple(far).bitmask() << (4 * g);
        }
        (t_near, hits)
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// A ray, a node of eight random boxes and a `t_max`, on grid values and signed zeros
    /// (boundary cases); the ray is valid.
    pub(in crate::bvh) fn random_case(rng: &mut crate::generate::SplitMix64) -> (Ray, WideNode, f32) {
        random_case_with_boxes(rng).0
    }

    pub(in crate::bvh) fn random_case_with_boxes(
        rng: &mut crate::generate::SplitMix64,
    ) -> ((Ray, WideNode, f32), [crate::Aabb3; WIDTH]) {
        use crate::Aabb3;
        use glam::Vec3;
        let pick = |rng: &mut crate::generate::SplitMix64| {
            let v = rng.range(-2.0, 2.0);
            match rng.next_u64() % 4 {
                0 => v.round() * 0.5,
                1 => 0.0,
                2 => -0.0,
                _ => v,
            }
        };
        let ray = loop {
            let o = Vec3::new(pick(rng), pick(rng), pick(rng));
            let d = Vec3::new(pick(rng), pick(rng), pick(rng));
            let t_min = rng.range(0.0, 0.5);
            let far = if rng.next_u64().is_multiple_of(2) { f32::INFINITY } else { 3.0 };
            let ray = Ray::with_range(o, d, t_min, far);
            if ray.is_valid() {
                break ray;
            }
        };
        let mut node = WideNode::EMPTY;
        let mut boxes = [Aabb3::EMPTY; WIDTH];
        for (lane, b) in boxes.iter_mut().enumerate() {
            *b = Aabb3::from_segment(
                Vec3::new(pick(rng), pick(rng), pick(rng)),
                Vec3::new(pick(rng), pick(rng), pick(rng)),
            );
            for axis in 0..3 {
                node.planes[axis][0][lane / 4][lane % 4] = b.min[axis];
                node.planes[axis][1][lane / 4][lane % 4] = b.max[axis];
            }
        }
        let t_max = rng.range(0.0, 4.0);
        ((ray, node, t_max), boxes)
    }

    /// A refit of the wide view on its own gives every lane the box of the binary node it
    /// mirrors after the binary tree's refit, bit for bit: moved boxes, boxes that became
    /// invalid (NaN, empty) and a median tree with gathered leaves.
    #[test]
    fn a_wide_refit_gives_each_lane_its_binary_nodes_box() {
        use crate::Aabb3;
        let boxes = crate::generate::random_boxes(5_000, 100.0, 1.5, 3);
        for params in [crate::BuildParams::sah(), crate::BuildParams::median().with_max_leaf_size(3)] {
            let mut bvh = Bvh::build(&boxes, &params).unwrap_or_else(|e| panic!("{e}"));
            let mut wide = WideBvh::from_bvh(&bvh);
            let mut rng = crate::generate::SplitMix64::new(9);
            let moved: Vec<Aabb3> = boxes
                .iter()
                .map(|b| match rng.next_u64() % 50 {
                    0 => Aabb3::new(glam::Vec3::NAN, glam::Vec3::NAN),
                    1 => Aabb3::EMPTY,
                    _ => {
                        let d = glam::Vec3::new(rng.range(-9.0, 9.0), rng.range(-9.0, 9.0), -0.0);
                        Aabb3::new(b.min + d, b.max + d * 2.0)
                    }
                })
                .collect();
            let slot_box = |slot: usize| moved[bvh.indices()[slot] as usize];
            let by_slot: Vec<Aabb3> = (0..bvh.indices().len()).map(slot_box).collect();
            bvh.refit_slots(|slot| by_slot[slot]);
            wide.refit(|slot| by_slot[slot]);
            let mirror = wide.mirror(&bvh);
            for (i, node) in wide.nodes.iter().enumerate() {
                for lane in 0..WIDTH {
                    let source = mirror.source(i, lane);
                    if source != NO_SOURCE {
                        let want = bvh.nodes[source as usize].bounds();
                        let got = node.lane_box(lane);
                        assert_eq!(
                            bytemuck::bytes_of(&got),
                            bytemuck::bytes_of(&want),
                            "{params:?} lane {lane}"
                        );
                    }
                }
            }
        }
    }

    /// Collapsing in parts (on rayon's threads) gives the sequential collapse's nodes and
    /// packets, bit for bit, whatever the size from which parts are made.
    #[test]
    fn collapsing_in_parts_equals_the_sequential_collapse() {
        let boxes = crate::generate::random_boxes(30_000, 100.0, 1.5, 7);
        for params in [crate::BuildParams::sah(), crate::BuildParams::median().with_max_leaf_size(3)] {
            let bvh = Bvh::build(&boxes, &params).unwrap_or_else(|e| panic!("{e}"));
            let mut aligned = bvh.clone();
            aligned.gather_leaves(RAY_LEAF_GATHER);
            aligned.align_leaves(PACKET_LANES);
            for (bvh, is_aligned, gather) in
                [(&bvh, false, false), (&bvh, false, true), (&aligned, true, false)]
            {
                let sequential = WideBvh::from_bvh_in_parts(bvh, u32::MAX, is_aligned, gather);
                for parts_from in [PARALLEL_COLLAPSE, 64, 8] {
                    assert!(
                        WideBvh::from_bvh_in_parts(bvh, parts_from, is_aligned, gather) == sequential,
                        "{params:?}: parts from {parts_from} primitives differ (aligned: {is_aligned}, gathered: {gather})"
                    );
                }
            }
        }
    }

    /// Every lane's entry distance and hit are bit for bit those of `Ray::intersect_aabb`,
    /// over rays and boxes on grid values and signed zeros (boundary cases).
    #[test]
    fn lanes_test_like_the_plain_slab_test() {
        let mut rng = crate::generate::SplitMix64::new(3);
        let mut hits = 0;
        for _ in 0..25_000 {
            let ((ray, node, t_max), boxes) = random_case_with_boxes(&mut rng);
            let (t_near, mask) = WideRayTest::new(&ray, ()).entries(&node, t_max);
            for (lane, b) in boxes.iter().enumerate() {
                let want = ray.intersect_aabb(b, t_max);
                let got = (mask >> lane & 1 == 1).then_some(t_near[lane]);
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{ray:?} {b:?}");
                hits += want.is_some() as usize;
            }
        }
        assert!(hits > 10_000, "{hits} hits: too few to mean anything");
    }

    #[test]
    fn a_wide_node_is_whole_cache_lines() {
        assert_eq!(std::mem::size_of::<WideNode>(), 32 * WIDTH);
        assert_eq!(std::mem::align_of::<WideNode>(), 64);
    }
}
