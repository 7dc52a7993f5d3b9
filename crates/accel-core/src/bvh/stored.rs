//! The binary tree and its wide view in a saved file: written as their arrays, read back
//! in place and checked in one pass each, so that no file can make a walk index out of
//! bounds, loop, overflow its stack or skip a primitive its boxes should lead to.

use super::wide::{GROUPS, PACKET_LANES, WIDTH, WideBvh, WideNode};
use super::{BuildParams, BuildStrategy, Bvh, MAX_DEPTH, NO_SOURCE};
use crate::Aabb3;
use crate::file::{FileError, Reader, Tag, Writer};
use bytemuck::{Pod, Zeroable};
use glam::{BVec4A, Vec3A, Vec4};
use std::ops::Range;

/// A tree's numbers, as stored.
#[derive(Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct BvhRecord {
    input_count: u32,
    excluded: u32,
    max_depth: u32,
    params: [u32; 5],
    build_sah_cost: f64,
}

/// Build parameters as stored: the strategy (0: median, 1: binned SAH, 2: spatial splits), its bins, the
/// largest leaf, the reinsertion passes and the probe flag.
pub(crate) fn params_words(params: &BuildParams) -> [u32; 5] {
    let (strategy, bins) = match params.strategy {
        BuildStrategy::Median => (0, 0),
        BuildStrategy::BinnedSah { bins } => (1, bins),
        BuildStrategy::Spatial { bins } => (2, bins),
    };
    [strategy, bins, params.max_leaf_size, params.reinsertion_passes, u32::from(params.reinsertion_probe)]
}

/// The parameters [`params_words`] stored, if a build accepts them.
pub(crate) fn params_from_words(words: [u32; 5]) -> Result<BuildParams, String> {
    let [strategy, bins, max_leaf_size, reinsertion_passes, probe] = words;
    let strategy = match strategy {
        0 => BuildStrategy::Median,
        1 => BuildStrategy::BinnedSah { bins },
        2 => BuildStrategy::Spatial { bins },
        s => return Err(format!("unknown build strategy {s}")),
    };
    let reinsertion_probe = match probe {
        0 => false,
        1 => true,
        p => return Err(format!("reinsertion probe flag {p}")),
    };
    let params = BuildParams { strategy, max_leaf_size, reinsertion_passes, reinsertion_probe };
    params.check().map_err(|e| e.to_string())?;
    Ok(params)
}

/// Marks seen items, each at most once.
pub(crate) struct SeenOnce(Vec<u64>);

impl SeenOnce {
    pub(crate) fn new(n: usize) -> Self {
        Self(vec![0; n.div_ceil(64)])
    }

    /// Marks `i` (below the `n` it was made for); false when it was marked already.
    #[inline]
    pub(crate) fn mark(&mut self, i: usize) -> bool {
        let (word, bit) = (i / 64, 1u64 << (i % 64));
        let fresh = self.0[word] & bit == 0;
        self.0[word] |= bit;
        fresh
    }
}

/// `outer` contains `inner`, or `inner` is a box no test passes (empty or NaN): what
/// every parent must be to its children for the walks to find what lies below.
#[inline]
pub(crate) fn holds(outer: &Aabb3, inner: &Aabb3) -> bool {
    // `!inner.is_valid() || outer.contains_aabb(inner)`, on all three axes at once: the
    // loaders ask it of every node and every primitive.
    let (omin, omax) = (Vec3A::from(outer.min), Vec3A::from(outer.max));
    let (imin, imax) = (Vec3A::from(inner.min), Vec3A::from(inner.max));
    let valid = imin.cmple(imax) & imin.is_finite_mask() & imax.is_finite_mask();
    !valid.all() || (imin.cmpge(omin) & imax.cmple(omax)).all()
}

/// The boxes are the same, bit for bit.
#[inline]
fn same_bits(a: &Aabb3, b: &Aabb3) -> bool {
    let bits = |b: &Aabb3| [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z].map(f32::to_bits);
    bits(a) == bits(b)
}

impl Bvh {
    /// Writes the tree: its numbers, nodes and indices.
    pub(crate) fn write<'a>(&'a self, w: &mut Writer<'a>) {
        w.record(
            Tag::BvhHeader,
            BvhRecord {
                input_count: self.input_count,
                excluded: self.excluded,
                max_depth: self.max_depth,
                params: params_words(&self.params),
                build_sah_cost: self.build_sah_cost,
            },
        );
        w.array(Tag::BvhNodes, &self.nodes);
        w.array(Tag::BvhIndices, &self.indices);
    }

    /// Takes a tree written by [`Self::write`] from the file, checking its parameters;
    /// [`Self::check_stored`] checks the rest.
    pub(crate) fn take(r: &mut Reader, what: &str) -> Result<Self, FileError> {
        let rec: BvhRecord = r.record(Tag::BvhHeader)?;
        let params =
            params_from_words(rec.params).map_err(|m| FileError::malformed(format!("{what}: {m}")))?;
        Ok(Self {
            nodes: r.array(Tag::BvhNodes)?,
            indices: r.array(Tag::BvhIndices)?,
            input_count: rec.input_count,
            excluded: rec.excluded,
            max_depth: rec.max_depth,
            params,
            build_sah_cost: rec.build_sah_cost,
        })
    }

    /// Checks a tree taken from a file: laid out depth first as every build lays it out
    /// (see [`Self::check_structure`]); every child inside its parent's box; leaves of at
    /// most `largest_leaf` slots (what its owner's build makes), no deeper than
    /// [`MAX_DEPTH`] or the recorded depth, taking the slots in order, each starting at
    /// the next multiple of `align` (1: right after the one before; a BLAS's tree is
    /// [aligned](Self::align_leaves) to its packets) with [`NO_SOURCE`] in the slots
    /// between, each holding its primitives: `outside(leaf box, slots)` names a slot of
    /// the range whose primitive the box does not [hold](holds), if any. Whether the
    /// slots' ids are in range and distinct is [`Self::check_indices`]'s.
    pub(crate) fn check_stored(
        &self,
        what: &str,
        largest_leaf: u32,
        align: usize,
        outside: impl FnMut(&Aabb3, Range<usize>) -> Option<usize>,
    ) -> Result<(), FileError> {
        self.check_structure(largest_leaf, align, outside)
            .map_err(|m| FileError::malformed(format!("{what}: {m}")))
    }

    /// Every build writes the tree in depth-first preorder: the root first, an inner
    /// node's left child right after it and its right child after the whole left subtree,
    /// the leaves taking the slots in that order. A file must hold that layout, and one
    /// pass reading the nodes front to back checks it, each node against a parent whose
    /// box it still holds: a stack of the right children to come, each with its parent's
    /// box and its depth. No node is read out of order, so the check streams through
    /// memory; a link that leads anywhere else breaks the order and is refused.
    fn check_structure(
        &self,
        largest_leaf: u32,
        align: usize,
        mut outside: impl FnMut(&Aabb3, Range<usize>) -> Option<usize>,
    ) -> Result<(), String> {
        let (nodes, indices) = (&self.nodes[..], &self.indices[..]);
        if nodes.is_empty() {
            return Err("no root node".into());
        }
        if self.max_depth > MAX_DEPTH {
            return Err(format!("depth {} above {MAX_DEPTH}", self.max_depth));
        }
        // The slots from `from` up to the next multiple of `align` are padding.
        let padding = |from: usize| {
            let to = from.next_multiple_of(align);
            match indices.get(from..to) {
                Some(gap) if gap.iter().all(|&id| id == NO_SOURCE) => Ok(to),
                _ => Err(format!("slots {from}..{to} are not padding of {} slots", indices.len())),
            }
        };
        // Right children to come: (index, parent's box, depth). Depths on it rise from
        // bottom to top and stay within `MAX_DEPTH`, so it holds at most `MAX_DEPTH + 1`.
        let mut pending: Vec<(usize, Aabb3, u32)> = Vec::with_capacity(MAX_DEPTH as usize + 1);
        // The parent's box and the depth of the next node when it is a left child.
        let mut left_of: Option<(Aabb3, u32)> = None;
        // Slots up to the end of the last leaf seen, and of them those that leaves hold.
        let (mut covered, mut held) = (0usize, 0usize);
        let mut deepest = 0u32;
        for (i, node) in nodes.iter().enumerate() {
            let bounds = node.bounds();
            let depth = if i == 0 {
                0
            } else {
                let (parent, depth) = match left_of.take() {
                    Some(parent) => parent,
                    None => match pending.pop() {
                        Some((at, parent, depth)) if at == i => (parent, depth),
                        _ => return Err(format!("node {i} is not where a link leads in depth-first order")),
                    },
                };
                if !holds(&parent, &bounds) {
                    return Err(format!("node {i} lies outside its parent"));
                }
                depth
            };
            if node.is_leaf() {
                deepest = deepest.max(depth);
                let start = -(i64::from(node.left)) - 1;
                let count = i64::from(node.right);
                let from = padding(covered)?;
                if start != from as i64
                    || count < 0
                    || count > i64::from(largest_leaf)
                    || from + count as usize > indices.len()
                {
                    return Err(format!(
                        "leaf {i} names {count} slots from {start}, not from {from} of {}",
                        indices.len()
                    ));
                }
                let slots = from..from + count as usize;
                (covered, held) = (slots.end, held + slots.len());
                if let Some(slot) = outside(&bounds, slots) {
                    return Err(format!("slot {slot} lies outside its leaf {i}"));
                }
                continue;
            }
            if depth >= MAX_DEPTH {
                return Err(format!("node {i} has children deeper than {MAX_DEPTH}"));
            }
            let (left, right) = (node.left as i64, node.right as i64);
            if left != i as i64 + 1 || right <= left || right >= nodes.len() as i64 {
                return Err(format!("node {i} has children {left} and {right}, of {} nodes", nodes.len()));
            }
            pending.push((right as usize, bounds, depth + 1));
            left_of = Some((bounds, depth + 1));
        }
        if left_of.is_some() || !pending.is_empty() {
            return Err(format!("the nodes end before node {} their links lead to", nodes.len()));
        }
        if padding(covered)? != indices.len() {
            return Err(format!("leaves cover {covered} of {} slots", indices.len()));
        }
        // Spatial splits may name a primitive in several slots: then at least as many.
        let named = held as u64 + u64::from(self.excluded);
        let input = u64::from(self.input_count);
        if if self.has_spatial_splits() { named < input } else { named != input } {
            return Err(format!(
                "{held} primitives in leaves and {} excluded, of {}",
                self.excluded, self.input_count
            ));
        }
        if deepest > self.max_depth {
            return Err(format!("a leaf at depth {deepest}, past the recorded {}", self.max_depth));
        }
        Ok(())
    }

    /// Checks that the slots name primitives in range, none twice (a tree with
    /// [spatial splits](Self::has_spatial_splits) may name one in several slots), and
    /// that the leaves' slots name as many distinct primitives as the tree holds: padding
    /// slots hold [`NO_SOURCE`] (where padding may stand is [`Self::check_stored`]'s).
    /// Where the owner keeps the ids its build left out (`excluded`), they must be as
    /// many as the tree says, in order, and none of them in a slot: then every input id is
    /// named, and the input count is bounded by what the file holds. Marks ids in a
    /// bitset when that is no larger than the ids named, else sorts a copy of them:
    /// either way the memory is bounded by the file's own arrays.
    pub(crate) fn check_indices(&self, what: &str, excluded: Option<&[u32]>) -> Result<(), FileError> {
        let bad = |m: String| Err(FileError::malformed(format!("{what}: {m}")));
        let listed = excluded.unwrap_or_default();
        if excluded.is_some() && (listed.len() != self.excluded as usize || !listed.is_sorted()) {
            return bad(format!(
                "{} excluded ids listed, or out of order, for {} excluded",
                listed.len(),
                self.excluded
            ));
        }
        let repeats = self.has_spatial_splits();
        let slots = self.indices.iter().copied().filter(|&id| id != NO_SOURCE);
        let (input, count) = (self.input_count, self.input_count as usize);
        // The distinct ids in slots, or the first id out of range or named once too often.
        let found: Result<usize, u32> = if count.div_ceil(64) <= self.indices.len() + listed.len() {
            let mut ids = SeenOnce::new(count);
            let mut distinct = 0;
            let mut first_bad = None;
            for id in slots {
                match id < input && ids.mark(id as usize) {
                    true => distinct += 1,
                    false if id < input && repeats => {}
                    false => {
                        first_bad = Some(id);
                        break;
                    }
                }
            }
            let first_bad = first_bad
                .or_else(|| listed.iter().copied().find(|&id| id >= input || !ids.mark(id as usize)));
            first_bad.map_or(Ok(distinct), Err)
        } else {
            let mut ids: Vec<u32> = slots.collect();
            ids.sort_unstable();
            let repeated = ids.windows(2).find(|pair| pair[0] == pair[1]).map(|pair| pair[0]);
            ids.dedup();
            let out_of_range = ids.last().copied().filter(|&id| id >= input);
            let listed_bad = listed.iter().enumerate().find(|&(i, &id)| {
                id >= input || ids.binary_search(&id).is_ok() || (i > 0 && listed[i - 1] == id)
            });
            match (out_of_range, listed_bad.map(|(_, &id)| id), repeated.filter(|_| !repeats)) {
                (Some(id), _, _) | (None, Some(id), _) | (None, None, Some(id)) => Err(id),
                (None, None, None) => Ok(ids.len()),
            }
        };
        match found {
            Err(id) => bad(format!("primitive {id} is out of range or named twice")),
            Ok(distinct) if distinct != self.primitive_count() => bad(format!(
                "{distinct} primitives named in slots of the {} the leaves hold",
                self.primitive_count()
            )),
            Ok(_) => Ok(()),
        }
    }
}

impl WideBvh {
    /// Writes the wide view: nodes and packet slots (none for a view of an aligned tree).
    pub(crate) fn write<'a>(&'a self, w: &mut Writer<'a>) {
        w.array(Tag::WideNodes, &self.nodes);
        w.array(Tag::WidePacketSlots, &self.packet_slots);
    }

    /// Takes a wide view written by [`Self::write`] from the file, of a tree
    /// [aligned](Bvh::align_leaves) to packets or not (as its owner makes it);
    /// [`Self::check_stored`] checks it.
    pub(crate) fn take(r: &mut Reader, aligned: bool) -> Result<Self, FileError> {
        Ok(Self::from_parts(r.array(Tag::WideNodes)?, r.array(Tag::WidePacketSlots)?, aligned))
    }

    /// Checks a wide view of `bvh` taken from a file: every lane out of use is empty; the
    /// nodes in depth-first preorder with the lanes' children in lane order, as the
    /// collapse writes them, none deeper than [`MAX_DEPTH`], every child's lanes inside
    /// its parent lane's box; the leaf lanes' packets in the same order, one after
    /// another, holding the lane's count of slots
    /// and padding after them, the slots in their own order (every slot in one packet
    /// lane): listed in the packet table, or, for a view of an aligned tree (no table),
    /// the packets' own lanes, every packet of the tree's slots in one leaf lane. Each
    /// leaf lane is then handed to `leaf`, in that order, for the owner to check what it
    /// holds there (its primitives inside the box, its own per-packet arrays; for an
    /// aligned tree, that the binary leaf of the same rank holds those slots).
    pub(crate) fn check_stored(
        &self,
        bvh: &Bvh,
        what: &str,
        leaf: impl FnMut(&WideLeaf) -> Result<(), String>,
    ) -> Result<(), FileError> {
        self.check(bvh, leaf).map_err(|m| FileError::malformed(format!("{what}: wide view: {m}")))
    }

    /// One pass front to back, as [`Bvh::check_structure`] does it: a stack of what comes
    /// next in depth-first order — a child node, with its parent lane's box and its depth,
    /// or a leaf lane, whose packets come after those of the lanes before it — pushed in
    /// reverse lane order, so that the first lane's comes next.
    fn check(&self, bvh: &Bvh, mut leaf: impl FnMut(&WideLeaf) -> Result<(), String>) -> Result<(), String> {
        enum Next {
            Node { at: usize, parent: Aabb3, depth: u32 },
            Leaf { node: usize, lane: usize },
        }
        let (nodes, slots) = (&self.nodes[..], &self.packet_slots[..]);
        let indices = &bvh.indices[..];
        // The packets the leaves share out: the table's, or the aligned tree's slots.
        let packet_count = if self.aligned { indices.len() / PACKET_LANES } else { slots.len() };
        if self.aligned && !slots.is_empty() {
            return Err(format!("{} packet slot rows for a tree aligned to packets", slots.len()));
        }
        if nodes.is_empty() {
            return Err("no nodes".to_owned());
        }
        // Each node pushes at most `WIDTH` entries and depths stay within `MAX_DEPTH`,
        // which bounds the stack.
        let mut pending: Vec<Next> = Vec::with_capacity(WIDTH * (MAX_DEPTH as usize + 1));
        pending.push(Next::Node { at: 0, parent: Aabb3::EMPTY, depth: 0 });
        let (mut next_node, mut packets_used, mut covered) = (0usize, 0usize, 0usize);
        let empty = WideNode::EMPTY;
        while let Some(next) = pending.pop() {
            let (i, parent, depth) = match next {
                Next::Node { at, parent, depth } => (at, parent, depth),
                Next::Leaf { node: i, lane } => {
                    let node = &nodes[i];
                    let (count, lane_box) = (usize::from(node.count[lane]), node.lane_box(lane));
                    let first = -(i64::from(node.child[lane])) - 1;
                    let packets = count.div_ceil(PACKET_LANES);
                    if first != packets_used as i64
                        || count == 0
                        || count > BuildParams::MAX_LEAF_SIZE as usize
                        || packets_used + packets > packet_count
                    {
                        return Err(format!(
                            "node {i} lane {lane}: leaf of {count} from packet {first}, not from {packets_used}"
                        ));
                    }
                    // An aligned tree's slots are the lanes; a table's come one after another.
                    let start = if self.aligned { packets_used * PACKET_LANES } else { covered };
                    let here = WideLeaf {
                        packets: packets_used..packets_used + packets,
                        slots: start..start + count,
                        bounds: lane_box,
                    };
                    if here.slots.end > indices.len() {
                        return Err(format!("leaves hold more than the {} slots", indices.len()));
                    }
                    // Slots in order: the lane's `count` come next, then padding.
                    let listed = if self.aligned { &[][..] } else { &slots[here.packets.clone()] };
                    for (k, &slot) in listed.iter().flatten().enumerate() {
                        let want = if k < count { (covered + k) as u32 } else { NO_SOURCE };
                        if slot != want {
                            return Err(format!(
                                "node {i} lane {lane}: slot {slot} where slot {want} comes next"
                            ));
                        }
                    }
                    leaf(&here).map_err(|m| format!("node {i} lane {lane}: {m}"))?;
                    (packets_used, covered) = (here.packets.end, here.slots.end);
                    continue;
                }
            };
            if i != next_node {
                return Err(format!("node {i} comes where node {next_node} should in depth-first order"));
            }
            next_node += 1;
            let node = &nodes[i];
            let outside = !node.lanes_held_by(&parent) & ((1 << WIDTH) - 1);
            if i > 0 && outside != 0 {
                return Err(format!(
                    "node {i} lane {} lies outside its parent lane",
                    outside.trailing_zeros()
                ));
            }
            if node.padding != [0; 3] || node.leaf_lanes >> WIDTH != 0 {
                return Err(format!("node {i} has stray bits"));
            }
            for lane in (0..WIDTH).rev() {
                let lane_box = node.lane_box(lane);
                let is_leaf = node.leaf_lanes & (1 << lane) != 0;
                let child = node.child[lane];
                if !is_leaf && child < 0 {
                    let unused = child == empty.child[lane]
                        && node.count[lane] == 0
                        && same_bits(&lane_box, &Aabb3::EMPTY);
                    if !unused {
                        return Err(format!("node {i} lane {lane} is out of use but not empty"));
                    }
                    continue;
                }
                if is_leaf {
                    pending.push(Next::Leaf { node: i, lane });
                    continue;
                }
                if depth >= MAX_DEPTH
                    || child <= i as i32
                    || child as usize >= nodes.len()
                    || node.count[lane] != 0
                {
                    return Err(format!("node {i} lane {lane} has child {child} at depth {}", depth + 1));
                }
                pending.push(Next::Node { at: child as usize, parent: lane_box, depth: depth + 1 });
            }
        }
        if next_node != nodes.len() {
            return Err(format!("node {next_node} is not reached from the root"));
        }
        let all_slots = if self.aligned { packets_used * PACKET_LANES } else { covered };
        if packets_used != packet_count || all_slots != indices.len() {
            return Err(format!(
                "leaves use {packets_used} of {packet_count} packets and {all_slots} of {} slots",
                indices.len()
            ));
        }
        Ok(())
    }
}

/// A leaf lane of a wide view being checked, as [`WideBvh::check_stored`] hands it to
/// the owner: its slots in order, in its packets (the last padded).
pub(crate) struct WideLeaf {
    /// Its packets (in range).
    pub(crate) packets: Range<usize>,
    /// Its slots (in range), the packets' lanes in order.
    pub(crate) slots: Range<usize>,
    /// The lane's box.
    pub(crate) bounds: Aabb3,
}

impl WideNode {
    /// Bit `k` set: [`holds`]`(outer, lane k's box)`, for the eight lanes at once (the
    /// loader asks it of every node).
    #[inline]
    pub(super) fn lanes_held_by(&self, outer: &Aabb3) -> u32 {
        let limit = Vec4::splat(f32::MAX);
        let mut mask = 0;
        for g in 0..GROUPS {
            let mut valid = BVec4A::splat(true);
            let mut inside = BVec4A::splat(true);
            for axis in 0..3 {
                let (lo, hi) = (self.planes[axis][0][g], self.planes[axis][1][g]);
                valid &= lo.cmple(hi) & lo.abs().cmple(limit) & hi.abs().cmple(limit);
                inside &= lo.cmpge(Vec4::splat(outer.min[axis])) & hi.cmple(Vec4::splat(outer.max[axis]));
            }
            mask |= (!valid | inside).bitmask() << (4 * g);
        }
        mask
    }

    /// Lane `lane`'s box.
    pub(super) fn lane_box(&self, lane: usize) -> Aabb3 {
        let (g, l) = (lane / 4, lane % 4);
        let p = |side: usize| {
            glam::Vec3::new(
                self.planes[0][side][g][l],
                self.planes[1][side][g][l],
                self.planes[2][side][g][l],
            )
        };
        Aabb3::new(p(0), p(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A lane's corner: ordinary values, the empty box's infinities, and NaN.
    fn coordinate() -> impl Strategy<Value = f32> {
        prop_oneof![
            6 => -4.0f32..4.0,
            1 => Just(f32::INFINITY),
            1 => Just(f32::NEG_INFINITY),
            1 => Just(f32::NAN),
        ]
    }

    fn a_box() -> impl Strategy<Value = Aabb3> {
        (proptest::array::uniform3(coordinate()), proptest::array::uniform3(coordinate()))
            .prop_map(|(a, b)| Aabb3::new(glam::Vec3::from(a), glam::Vec3::from(b)))
    }

    proptest! {
        /// The eight-lane containment test the loader runs on every wide node answers as
        /// `holds` does lane by lane, empty, NaN and infinite lanes included.
        #[test]
        fn wide_lanes_held_by_agrees_with_holds(
            lanes in proptest::array::uniform8(a_box()),
            parent in (proptest::array::uniform3(-4.0f32..4.0), proptest::array::uniform3(0.0f32..4.0)),
        ) {
            let min = glam::Vec3::from(parent.0);
            let outer = Aabb3::new(min, min + glam::Vec3::from(parent.1));
            let mut node = WideNode::EMPTY;
            for (lane, b) in lanes.iter().enumerate() {
                node.set_box(lane, b);
            }
            let held = node.lanes_held_by(&outer);
            for (lane, b) in lanes.iter().enumerate() {
                prop_assert_eq!(held & (1 << lane) != 0, holds(&outer, b), "lane {}: {:?}", lane, b);
            }
        }
    }
}
