//! The binary tree and its wide view in a saved file: written as their arrays, read back
//! in place and checked in one pass each, so that no file can make a walk index out of
//! bounds, loop, overflow its stack or skip a primitive its boxes should lead to.

use super::wide::{PACKET_LANES, WIDTH, WideBvh, WideNode};
use super::{BuildParams, BuildStrategy, Bvh, MAX_DEPTH, NO_SOURCE, NodeKind};
use crate::Aabb3;
use crate::file::{FileError, Reader, Tag, Writer};
use bytemuck::{Pod, Zeroable};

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

/// Build parameters as stored: the strategy (0: median, 1: binned SAH), its bins, the
/// largest leaf, the reinsertion passes and the probe flag.
pub(crate) fn params_words(params: &BuildParams) -> [u32; 5] {
    let (strategy, bins) = match params.strategy {
        BuildStrategy::Median => (0, 0),
        BuildStrategy::BinnedSah { bins } => (1, bins),
    };
    [strategy, bins, params.max_leaf_size, params.reinsertion_passes, u32::from(params.reinsertion_probe)]
}

/// The parameters [`params_words`] stored, if a build accepts them.
pub(crate) fn params_from_words(words: [u32; 5]) -> Result<BuildParams, String> {
    let [strategy, bins, max_leaf_size, reinsertion_passes, probe] = words;
    let strategy = match strategy {
        0 => BuildStrategy::Median,
        1 => BuildStrategy::BinnedSah { bins },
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
    !inner.is_valid() || outer.contains_aabb(inner)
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

    /// Checks a tree taken from a file: children after their parents, each node reached
    /// once; every child inside its parent's box; leaves no larger than the build allows,
    /// no deeper than [`MAX_DEPTH`] or the recorded depth, together covering every slot
    /// once, each holding its primitives (their boxes by `slot_box`); every index in range
    /// and none twice.
    pub(crate) fn check_stored(
        &self,
        what: &str,
        slot_box: impl Fn(usize) -> Aabb3,
    ) -> Result<(), FileError> {
        self.check_structure().map_err(|m| FileError::malformed(format!("{what}: {m}")))?;
        self.check_leaves(what, slot_box)
    }

    fn check_structure(&self) -> Result<(), String> {
        let (nodes, indices) = (&self.nodes[..], &self.indices[..]);
        if nodes.is_empty() {
            return Err("no root node".into());
        }
        if self.max_depth > MAX_DEPTH {
            return Err(format!("depth {} above {MAX_DEPTH}", self.max_depth));
        }
        if indices.len() as u64 + u64::from(self.excluded) != u64::from(self.input_count) {
            return Err(format!(
                "{} primitives in leaves and {} excluded, of {}",
                indices.len(),
                self.excluded,
                self.input_count
            ));
        }
        // Depth + 1 of each node reached so far (0: not yet): children come after their
        // parents, so one pass in order sees every parent before its children.
        let mut depth = vec![0u8; nodes.len()];
        depth[0] = 1;
        let mut slots = SeenOnce::new(indices.len());
        let mut covered = 0usize;
        let mut deepest = 0u32;
        for (i, node) in nodes.iter().enumerate() {
            let d = u32::from(depth[i]);
            if d == 0 {
                return Err(format!("node {i} is not reached from the root"));
            }
            if node.is_leaf() {
                deepest = deepest.max(d - 1);
                let start = -(i64::from(node.left)) - 1;
                let count = i64::from(node.right);
                if count < 0
                    || count > i64::from(self.params.max_leaf_size)
                    || start + count > indices.len() as i64
                {
                    return Err(format!("leaf {i} names {count} slots from {start}, of {}", indices.len()));
                }
                for slot in start as usize..(start + count) as usize {
                    if !slots.mark(slot) {
                        return Err(format!("slot {slot} lies in two leaves"));
                    }
                }
                covered += count as usize;
                continue;
            }
            if d > MAX_DEPTH {
                return Err(format!("node {i} has children deeper than {MAX_DEPTH}"));
            }
            for child in [node.left, node.right] {
                let c = child as usize;
                if child <= i as i32 || c >= nodes.len() {
                    return Err(format!("node {i} has child {child}, of {} nodes", nodes.len()));
                }
                if depth[c] != 0 {
                    return Err(format!("node {c} has two parents"));
                }
                depth[c] = (d + 1) as u8;
                if !holds(&node.bounds(), &nodes[c].bounds()) {
                    return Err(format!("node {c} lies outside its parent {i}"));
                }
            }
        }
        if covered != indices.len() {
            return Err(format!("leaves cover {covered} of {} slots", indices.len()));
        }
        if deepest > self.max_depth {
            return Err(format!("a leaf at depth {deepest}, past the recorded {}", self.max_depth));
        }
        let mut ids = SeenOnce::new(self.input_count as usize);
        for &id in indices {
            if id >= self.input_count || !ids.mark(id as usize) {
                return Err(format!("primitive {id} is out of range or in two slots"));
            }
        }
        Ok(())
    }

    /// Checks that every leaf's box holds the primitive in each of its slots, whose box
    /// `slot_box` gives.
    fn check_leaves(&self, what: &str, slot_box: impl Fn(usize) -> Aabb3) -> Result<(), FileError> {
        for (i, node) in self.nodes.iter().enumerate() {
            if let NodeKind::Leaf(range) = node.kind() {
                let outer = node.bounds();
                if let Some(slot) = range.into_iter().find(|&s| !holds(&outer, &slot_box(s))) {
                    return Err(FileError::malformed(format!(
                        "{what}: slot {slot} lies outside its leaf {i}"
                    )));
                }
            }
        }
        Ok(())
    }
}

impl WideBvh {
    /// Writes the wide view: nodes, sources, origins and packet slots.
    pub(crate) fn write<'a>(&'a self, w: &mut Writer<'a>) {
        w.array(Tag::WideNodes, &self.nodes);
        w.array(Tag::WideSources, &self.sources);
        w.array(Tag::WideOrigins, &self.origins);
        w.array(Tag::WidePacketSlots, &self.packet_slots);
    }

    /// Takes a wide view written by [`Self::write`] from the file; [`Self::check_stored`]
    /// checks it.
    pub(crate) fn take(r: &mut Reader) -> Result<Self, FileError> {
        Ok(Self {
            nodes: r.array(Tag::WideNodes)?,
            sources: r.array(Tag::WideSources)?,
            origins: r.array(Tag::WideOrigins)?,
            packet_slots: r.array(Tag::WidePacketSlots)?,
        })
    }

    /// Checks a wide view of `bvh` taken from a file: every lane in use names a node of
    /// `bvh`, every lane out of use is empty; children after parents, each reached once,
    /// no deeper than [`MAX_DEPTH`], every child's lanes inside its parent lane's box;
    /// each leaf's packets in range, holding its count of slots and padding after them,
    /// every slot in one packet lane. Each leaf packet is then handed to `packet` with its
    /// index, its slots and its lane's box, for the owner to check what it holds there (its
    /// primitives inside the box, its own per-packet arrays).
    pub(crate) fn check_stored(
        &self,
        bvh: &Bvh,
        what: &str,
        packet: impl FnMut(usize, &[u32; PACKET_LANES], &Aabb3) -> Result<(), String>,
    ) -> Result<(), FileError> {
        self.check(bvh, packet).map_err(|m| FileError::malformed(format!("{what}: wide view: {m}")))
    }

    fn check(
        &self,
        bvh: &Bvh,
        mut packet: impl FnMut(usize, &[u32; PACKET_LANES], &Aabb3) -> Result<(), String>,
    ) -> Result<(), String> {
        let (nodes, slots, sources, origins) =
            (&self.nodes[..], &self.packet_slots[..], &self.sources[..], &self.origins[..]);
        let (binary, indices) = (&bvh.nodes[..], &bvh.indices[..]);
        if nodes.is_empty() || sources.len() != nodes.len() || origins.len() != nodes.len() {
            return Err(format!(
                "{} nodes, {} source rows, {} origins",
                nodes.len(),
                sources.len(),
                origins.len()
            ));
        }
        let mut depth = vec![0u8; nodes.len()];
        depth[0] = 1;
        let mut seen = SeenOnce::new(indices.len());
        let mut packets_used = 0usize;
        let mut covered = 0usize;
        let empty = WideNode::EMPTY;
        for (i, node) in nodes.iter().enumerate() {
            let d = u32::from(depth[i]);
            if d == 0 {
                return Err(format!("node {i} is not reached from the root"));
            }
            if d > MAX_DEPTH + 1 {
                return Err(format!("node {i} sits deeper than {MAX_DEPTH}"));
            }
            let origin = origins[i];
            if origin != NO_SOURCE && origin as usize >= binary.len() {
                return Err(format!("node {i} has origin {origin}, of {} binary nodes", binary.len()));
            }
            if node.padding != [0; 3] || node.leaf_lanes >> WIDTH != 0 {
                return Err(format!("node {i} has stray bits"));
            }
            for (lane, &source) in sources[i].iter().enumerate() {
                let lane_box = node.lane_box(lane);
                let is_leaf = node.leaf_lanes & (1 << lane) != 0;
                let child = node.child[lane];
                if source == NO_SOURCE {
                    let unused = !is_leaf
                        && child == empty.child[lane]
                        && node.count[lane] == 0
                        && bytemuck::bytes_of(&lane_box) == bytemuck::bytes_of(&Aabb3::EMPTY);
                    if !unused {
                        return Err(format!("node {i} lane {lane} is out of use but not empty"));
                    }
                    continue;
                }
                // Only the walks that record the nodes they enter read `source` (the wide
                // view refits without it): in range is all they need.
                if source as usize >= binary.len() {
                    return Err(format!(
                        "node {i} lane {lane} mirrors binary node {source}, of {}",
                        binary.len()
                    ));
                }
                if is_leaf {
                    let count = usize::from(node.count[lane]);
                    let first = -(i64::from(child)) - 1;
                    let packets = count.div_ceil(PACKET_LANES);
                    if child >= 0
                        || count == 0
                        || count > BuildParams::MAX_LEAF_SIZE as usize
                        || first as usize + packets > slots.len()
                    {
                        return Err(format!("node {i} lane {lane}: leaf of {count} from packet {first}"));
                    }
                    packets_used += packets;
                    covered += count;
                    let lanes = slots[first as usize..first as usize + packets].iter().flatten();
                    for (k, &slot) in lanes.enumerate() {
                        if (k < count) != (slot != NO_SOURCE) {
                            return Err(format!(
                                "node {i} lane {lane}: its packets' slots do not match its count"
                            ));
                        }
                        if slot == NO_SOURCE {
                            continue;
                        }
                        if slot as usize >= indices.len() || !seen.mark(slot as usize) {
                            return Err(format!("slot {slot} is out of range or in two leaves"));
                        }
                    }
                    for (p, lanes) in slots.iter().enumerate().skip(first as usize).take(packets) {
                        packet(p, lanes, &lane_box)
                            .map_err(|m| format!("packet {p} (node {i} lane {lane}): {m}"))?;
                    }
                } else {
                    let c = child as usize;
                    if child <= i as i32 || c >= nodes.len() || node.count[lane] != 0 {
                        return Err(format!(
                            "node {i} lane {lane} has child {child}, of {} nodes",
                            nodes.len()
                        ));
                    }
                    if depth[c] != 0 {
                        return Err(format!("node {c} has two parents"));
                    }
                    depth[c] = (d + 1) as u8;
                    if let Some(k) = (0..WIDTH).find(|&k| !holds(&lane_box, &nodes[c].lane_box(k))) {
                        return Err(format!(
                            "node {c} lane {k} lies outside its parent (node {i} lane {lane})"
                        ));
                    }
                }
            }
        }
        if packets_used != slots.len() || covered != indices.len() {
            return Err(format!(
                "leaves use {packets_used} of {} packets and {covered} of {} slots",
                slots.len(),
                indices.len()
            ));
        }
        Ok(())
    }
}

impl WideNode {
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
