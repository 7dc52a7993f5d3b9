//! A triangle BLAS in a saved file, and the public save and load.

use super::TriangleBlas;
use crate::bvh::{Bvh, PACKET_LANES, WideBvh, gathered_leaf_size, holds};
use crate::file::{self, FileError, FileKind, Reader, Slab, Stored, Tag, Writer};
use crate::packet::TrianglePacket;
use crate::parallel;
use crate::triangle::{Intersector, Triangle};
use std::path::Path;
use std::sync::OnceLock;

impl Stored for TriangleBlas {
    const KIND: FileKind = FileKind::TriangleBlas;

    fn write_into<'a>(&'a self, w: &mut Writer<'a>) {
        let intersector: u32 = match self.intersector {
            Intersector::MollerTrumbore => 0,
            Intersector::Watertight => 1,
        };
        w.record(Tag::BlasHeader, [intersector, 0, 0, 0]);
        self.bvh.write(w);
        self.wide.write(w);
        w.array(Tag::BlasPackets, &self.packets);
        w.array(Tag::BlasExcluded, &self.excluded);
    }

    fn read_from(r: &mut Reader) -> Result<Self, FileError> {
        Self::read_named(r, "blas")
    }
}

impl TriangleBlas {
    /// Reads a BLAS, naming it `what` in errors: the tree (aligned to packets, see
    /// [`Bvh::align_leaves`]), the wide view and the packets (the one copy of the
    /// triangles, slot `s` in lane `s % 4` of packet `s / 4`). Every packet lane of a leaf
    /// must hold a usable triangle (or the empty lane a refit leaves) inside its leaf lane
    /// (with spatial splits, meeting it, its copies covering it: [`check_copies`]), whose
    /// binary leaf must be the leaf of those slots; every padding lane must be the empty
    /// lane no ray hits; every leaf slot must name an input id in range, and the slots' ids
    /// and the excluded ids together every input id once (a slot each, or with spatial
    /// splits one or more).
    pub(crate) fn read_named(r: &mut Reader, what: &str) -> Result<Self, FileError> {
        let bad = |m: String| FileError::malformed(format!("{what}: {m}"));
        let [code, ..] = r.record::<[u32; 4]>(Tag::BlasHeader)?;
        let intersector = match code {
            0 => Intersector::MollerTrumbore,
            1 => Intersector::Watertight,
            c => return Err(bad(format!("unknown triangle test {c}"))),
        };
        let bvh = Bvh::take(r, what)?;
        let wide = WideBvh::take(r, true)?;
        let packets: Slab<TrianglePacket> = r.array(Tag::BlasPackets)?;
        let excluded: Slab<u32> = r.array(Tag::BlasExcluded)?;
        let indices = bvh.indices();
        if packets.len() * PACKET_LANES != indices.len() {
            return Err(bad(format!("{} packets for {} slots", packets.len(), indices.len())));
        }
        let (packs, binary) = (&packets[..], bvh.nodes());
        let spatial = bvh.has_spatial_splits();
        // With spatial splits: the slots whose leaf lane meets its triangle without holding
        // it, with that lane's box (what the rays test), for the coverage check below.
        let mut parts: Vec<(u32, crate::Aabb3)> = Vec::new();
        // The binary tree and its ids on one thread, the wide view and its packets on
        // another (with the `parallel` feature): two passes over different arrays.
        let (tree, rays) = parallel::join(
            || {
                // A BLAS's binary leaves are its wide view's leaf lanes (see
                // `Bvh::gather_leaves`): the wide pass shows that each holds its triangles.
                bvh.check_stored(
                    what,
                    gathered_leaf_size(bvh.params().max_leaf_size),
                    PACKET_LANES,
                    |_, _| None,
                )?;
                bvh.check_indices(what, Some(&excluded))
            },
            || {
                // Both trees list their leaves in depth-first order, so the k-th leaf lane
                // mirrors the k-th binary leaf: it must hold the same slots, in a box that
                // holds the lane's (every triangle the lane's box holds, that leaf's does
                // too). Read as stored: the binary pass may not have checked the node yet.
                let mut binary_leaves = binary.iter().enumerate().filter(|(_, n)| n.is_leaf());
                wide.check_stored(&bvh, what, |leaf| {
                    let Some((at, mirrored)) = binary_leaves.next() else {
                        return Err("more leaf lanes than binary leaves".to_owned());
                    };
                    let (start, count) = (-i64::from(mirrored.left) - 1, i64::from(mirrored.right));
                    if (start, count) != (leaf.slots.start as i64, leaf.slots.len() as i64)
                        || !holds(&mirrored.bounds(), &leaf.bounds)
                    {
                        return Err(format!("binary node {at} is not the leaf of its slots"));
                    }
                    for p in leaf.packets.clone() {
                        let first = p * PACKET_LANES;
                        let slots = first..leaf.slots.end.min(first + PACKET_LANES);
                        let first_slot = slots.start;
                        let meeting = check_packet(&packs[p], slots, &leaf.bounds, spatial)
                            .map_err(|m| format!("packet {p}: {m}"))?;
                        for lane in (0..PACKET_LANES).filter(|&l| meeting & (1 << l) != 0) {
                            parts.push(((first_slot + lane) as u32, leaf.bounds));
                        }
                    }
                    Ok(())
                })?;
                // An empty tree's root is a leaf of no slots, which no lane stands for.
                match binary_leaves.find(|(_, n)| n.right != 0) {
                    Some((at, _)) => Err(bad(format!("wide view: binary leaf {at} is in no leaf lane"))),
                    None => Ok(()),
                }
            },
        );
        tree?;
        rays?;
        let copies = super::Copies::of(&bvh);
        check_copies(&bvh, &packets, &copies, parts).map_err(bad)?;
        Ok(Self { bvh, wide, packets, slot_of: OnceLock::new(), excluded, copies, intersector })
    }

    /// Saves the BLAS to `path` in accel's BVH file format (the repository's
    /// `docs/FORMAT.md`), atomically: a crash or a full disk leaves the old file or none,
    /// never a part of one.
    ///
    /// ```
    /// use accel_core::{BuildParams, Ray, TriangleBlas, Vec3};
    /// let quad = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
    /// let blas = TriangleBlas::from_indexed(&quad, &[[0, 1, 2], [0, 2, 3]], &BuildParams::sah())?;
    /// let path = std::env::temp_dir().join(format!("quad-{}.accel", std::process::id()));
    /// blas.save(&path)?;
    /// let loaded = TriangleBlas::load(&path)?;
    /// let ray = Ray::new(Vec3::new(0.25, 0.75, 1.0), -Vec3::Z);
    /// assert_eq!(loaded.closest_hit(&ray), blas.closest_hit(&ray));
    /// # std::fs::remove_file(&path)?;
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), FileError> {
        file::save_as(self, path.as_ref(), &[])
    }

    /// Loads a BLAS saved by [`Self::save`]: the file is memory-mapped, checked in one
    /// pass over its bytes, and read in place (no copy, no build). A file that is
    /// truncated, damaged, of another format version or layout, or hostile is refused
    /// with a [`FileError`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, FileError> {
        file::load_as(path.as_ref()).map(|(blas, _)| blas)
    }

    /// The bytes [`Self::save`] writes, for embedding in a file of your own.
    pub fn to_bytes(&self) -> Vec<u8> {
        file::bytes_of(self, &[])
    }

    /// Reads bytes made by [`Self::to_bytes`] (copied once into aligned memory), checked
    /// as [`Self::load`] checks a file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, FileError> {
        file::from_bytes_as(bytes).map(|(blas, _)| blas)
    }
}

/// Checks a packet of a leaf lane: its first lanes hold `slots` (padding after them),
/// each a triangle a build keeps, inside the leaf's box. With `spatial` splits a lane's
/// triangle may only meet the box (the leaf holds a part of it): the lanes where it does
/// come back as a mask, for [`check_copies`].
fn check_packet(
    packet: &TrianglePacket,
    slots: std::ops::Range<usize>,
    bounds: &crate::Aabb3,
    spatial: bool,
) -> Result<u32, String> {
    let usable = packet.usable_lanes();
    let held = packet.lanes_held_by(bounds);
    let meeting = if spatial {
        let meets = |lane: usize| packet.get(lane).bounds().overlaps(bounds) && held & (1 << lane) == 0;
        (0..PACKET_LANES)
            .filter(|&lane| slots.start + lane < slots.end && meets(lane))
            .fold(0, |m, l| m | 1 << l)
    } else {
        0
    };
    let inside = held | meeting;
    for (lane, &usable) in usable.iter().enumerate() {
        let slot = slots.start + lane;
        if slot >= slots.end {
            // The binary pass checks that the tree's padding slots hold no id.
            if !packet.is_empty_lane(lane) {
                return Err(format!("padding lane {lane} is not empty"));
            }
            continue;
        }
        // A build keeps only usable triangles, and a refit turns one that became
        // unusable into the empty lane: nothing else may sit there, or the walks
        // would answer for a triangle the mesh leaves out.
        if !usable && !packet.is_empty_lane(lane) {
            return Err(format!("slot {slot} holds a triangle no build keeps"));
        }
        if inside & (1 << lane) == 0 {
            return Err(format!("slot {slot} lies outside its leaf"));
        }
    }
    Ok(meeting)
}

/// Most uncovered parts the coverage check keeps at once: a build's copies leave a few;
/// a file that needs more is refused rather than checked at length.
const MAX_UNCOVERED_PARTS: usize = 1024;

/// Polygon clips the coverage check may spend per slot it checks: a build's copies need
/// a few dozen, so a file's check costs time in proportion to its size.
const CLIPS_PER_SLOT: usize = 256;

/// The copies of a triangle that spatial splits made are at most
/// [`SPATIAL_MAX_COPIES`](crate::SPATIAL_MAX_COPIES), hold the same triangle, bit for
/// bit, and together cover it: where no copy's leaf lane holds it whole (the `parts`,
/// slots whose lane box only meets their triangle), the lane boxes of all its copies
/// must cover every point of it ([`Triangle::is_covered_by`]), or a ray could pass
/// through a part of it that no leaf holds.
fn check_copies(
    bvh: &Bvh,
    packets: &[TrianglePacket],
    copies: &super::Copies,
    mut parts: Vec<(u32, crate::Aabb3)>,
) -> Result<(), String> {
    let ids = bvh.indices();
    let triangle = |slot: usize| packets[slot / PACKET_LANES].get(slot % PACKET_LANES);
    let same = |a: &Triangle, b: &Triangle| {
        let bits = |t: &Triangle| [t.v0, t.v1, t.v2].map(|v| v.to_array().map(f32::to_bits));
        bits(a) == bits(b)
    };
    for group in copies.groups() {
        if group.len() > crate::SPATIAL_MAX_COPIES as usize {
            return Err(format!(
                "triangle {} has {} copies, more than a build makes",
                ids[group[0] as usize],
                group.len()
            ));
        }
        let first = triangle(group[0] as usize);
        if let Some(&slot) = group.iter().find(|&&s| !same(&triangle(s as usize), &first)) {
            return Err(format!(
                "slot {slot} holds another triangle than the other copies of {}",
                ids[slot as usize]
            ));
        }
    }
    parts.sort_unstable_by_key(|&(slot, _)| (ids[slot as usize], slot));
    let mut clips_left = parts.len().saturating_mul(CLIPS_PER_SLOT);
    for group in parts.chunk_by(|a, b| ids[a.0 as usize] == ids[b.0 as usize]) {
        let id = ids[group[0].0 as usize];
        // A copy that some lane holds whole covers the triangle by itself.
        if group.len() < copies.count_of(id) {
            continue;
        }
        // Copies in one leaf lane bring its box once.
        let mut boxes: Vec<crate::Aabb3> = group.iter().map(|&(_, b)| b).collect();
        boxes.dedup_by(|a, b| bytemuck::bytes_of(a) == bytemuck::bytes_of(b));
        match triangle(group[0].0 as usize).is_covered_by(&boxes, MAX_UNCOVERED_PARTS, &mut clips_left) {
            Some(true) => {}
            Some(false) => return Err(format!("the leaves of triangle {id}'s copies leave part of it out")),
            None => return Err(format!("triangle {id}'s copies are cut too finely to check")),
        }
    }
    Ok(())
}
