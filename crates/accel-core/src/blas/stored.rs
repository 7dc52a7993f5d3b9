//! A triangle BLAS in a saved file, and the public save and load.

use super::TriangleBlas;
use crate::bvh::{Bvh, NO_SOURCE, PACKET_LANES, WideBvh, gathered_leaf_size, holds};
use crate::file::{self, FileError, FileKind, Reader, Slab, Stored, Tag, Writer};
use crate::packet::TrianglePacket;
use crate::parallel;
use crate::triangle::Intersector;
use std::path::Path;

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
        w.array(Tag::BlasPacketIds, &self.packet_ids);
        w.array(Tag::BlasSlotLanes, &self.slot_lanes);
        w.array(Tag::BlasSlotOf, &self.slot_of);
    }

    fn read_from(r: &mut Reader) -> Result<Self, FileError> {
        Self::read_named(r, "blas")
    }
}

impl TriangleBlas {
    /// Reads a BLAS, naming it `what` in errors: the tree, the wide view, the packets
    /// (the one copy of the triangles) and their ids, the slot-to-lane map and the id map.
    /// Every packet lane in use must hold its slot's id and a usable triangle (or the empty
    /// lane a refit leaves) inside its leaf lane, and the lane map must lead each slot back
    /// to it; every padding lane must be the empty lane no ray hits; every binary leaf must
    /// hold its slots' triangles; the id map must be the exact inverse of the tree's
    /// indices.
    pub(crate) fn read_named(r: &mut Reader, what: &str) -> Result<Self, FileError> {
        let bad = |m: String| FileError::malformed(format!("{what}: {m}"));
        let [code, ..] = r.record::<[u32; 4]>(Tag::BlasHeader)?;
        let intersector = match code {
            0 => Intersector::MollerTrumbore,
            1 => Intersector::Watertight,
            c => return Err(bad(format!("unknown triangle test {c}"))),
        };
        let bvh = Bvh::take(r, what)?;
        let wide = WideBvh::take(r)?;
        let packets: Slab<TrianglePacket> = r.array(Tag::BlasPackets)?;
        let packet_ids: Slab<[u32; 4]> = r.array(Tag::BlasPacketIds)?;
        let slot_lanes: Slab<u32> = r.array(Tag::BlasSlotLanes)?;
        let slot_of: Slab<u32> = r.array(Tag::BlasSlotOf)?;
        let (indices, lanes, ids) = (bvh.indices(), &slot_lanes[..], &slot_of[..]);
        let packet_count = wide.packet_slots().len();
        if lanes.len() != indices.len()
            || ids.len() != bvh.input_count()
            || packets.len() != packet_count
            || packet_ids.len() != packet_count
        {
            return Err(bad(format!(
                "{} lane places, {} ids, {} packets and {} packet id rows for {} slots of {} inputs and {} packets",
                lanes.len(),
                ids.len(),
                packets.len(),
                packet_ids.len(),
                indices.len(),
                bvh.input_count(),
                packet_count
            )));
        }
        let (packs, pack_ids, binary) = (&packets[..], &packet_ids[..], bvh.nodes());
        // The binary tree and the id map on one thread, the wide view and its packets on
        // another (with the `parallel` feature): two passes over different arrays.
        let (tree, rays) = parallel::join(
            || {
                // A BLAS's binary leaves are its wide view's leaf lanes (see
                // `Bvh::gather_leaves`): the wide pass shows that each holds its triangles.
                bvh.check_stored(what, gathered_leaf_size(bvh.params().max_leaf_size), |_, _| None)?;
                // Every slot's id maps back to it, and no other id maps anywhere: the
                // exact inverse of the indices, which makes them distinct and in range.
                if let Some(slot) =
                    (0..indices.len()).find(|&s| ids.get(indices[s] as usize) != Some(&(s as u32)))
                {
                    return Err(bad(format!("the id map does not name slot {slot}")));
                }
                if ids.iter().filter(|&&s| s != NO_SOURCE).count() != indices.len() {
                    return Err(bad("the id map names slots no id has".into()));
                }
                Ok(())
            },
            || {
                wide.check_stored(&bvh, what, |leaf| {
                    // The lane mirrors the binary leaf of its slots, whose box holds the
                    // lane's: every triangle the lane's box holds, that leaf's does too.
                    // Read as stored: the binary pass may not have checked the node yet.
                    let mirrored = binary[leaf.source as usize];
                    let (start, count) = (-i64::from(mirrored.left) - 1, i64::from(mirrored.right));
                    if !mirrored.is_leaf()
                        || (start, count) != (leaf.slots.start as i64, leaf.slots.len() as i64)
                        || !holds(&mirrored.bounds(), &leaf.bounds)
                    {
                        return Err(format!("binary node {} is not the leaf of its slots", leaf.source));
                    }
                    for p in leaf.packets.clone() {
                        let first = leaf.slots.start + (p - leaf.packets.start) * PACKET_LANES;
                        let slots = first..leaf.slots.end.min(first + PACKET_LANES);
                        check_packet(&packs[p], p, slots, &leaf.bounds, (lanes, indices, pack_ids))
                            .map_err(|m| format!("packet {p}: {m}"))?;
                    }
                    Ok(())
                })
            },
        );
        tree?;
        rays?;
        Ok(Self { bvh, wide, packets, packet_ids, slot_lanes, slot_of, intersector })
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

/// Checks packet `p` of a leaf lane: its first lanes hold `slots` (padding after them),
/// each a triangle a build keeps, inside the leaf's box, where `lanes` places the slot,
/// with the id `slot_ids` gives it.
fn check_packet(
    packet: &TrianglePacket,
    p: usize,
    slots: std::ops::Range<usize>,
    bounds: &crate::Aabb3,
    (lanes, slot_ids, pack_ids): (&[u32], &[u32], &[[u32; 4]]),
) -> Result<(), String> {
    let (usable, inside) = (packet.usable_lanes(), packet.lanes_held_by(bounds));
    for lane in 0..PACKET_LANES {
        let slot = slots.start + lane;
        if slot >= slots.end {
            if pack_ids[p][lane] != NO_SOURCE || !packet.is_empty_lane(lane) {
                return Err(format!("padding lane {lane} is not empty"));
            }
            continue;
        }
        // The wide check has put `slot` in range.
        if lanes[slot] as usize != p * PACKET_LANES + lane {
            return Err(format!("slot {slot} is placed in another lane"));
        }
        if pack_ids[p][lane] != slot_ids[slot] {
            return Err(format!("lane {lane} does not hold the id of slot {slot}"));
        }
        // A build keeps only usable triangles, and a refit turns one that became
        // unusable into the empty lane: nothing else may sit there, or the walks
        // would answer for a triangle the mesh leaves out.
        if !usable[lane] && !packet.is_empty_lane(lane) {
            return Err(format!("slot {slot} holds a triangle no build keeps"));
        }
        if inside & (1 << lane) == 0 {
            return Err(format!("slot {slot} lies outside its leaf"));
        }
    }
    Ok(())
}
