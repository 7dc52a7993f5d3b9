//! A triangle BLAS in a saved file, and the public save and load.

use super::TriangleBlas;
use crate::bvh::{Bvh, PACKET_LANES, WideBvh, gathered_leaf_size, holds};
use crate::file::{self, FileError, FileKind, Reader, Slab, Stored, Tag, Writer};
use crate::packet::TrianglePacket;
use crate::parallel;
use crate::triangle::Intersector;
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
    /// must hold a usable triangle (or the empty lane a refit leaves) inside its leaf lane,
    /// whose binary leaf must be the leaf of those slots; every padding lane must be the
    /// empty lane no ray hits; every leaf slot must name its own input id, and the slots'
    /// ids and the excluded ids together every input id once.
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
                        let first = p * PACKET_LANES;
                        let slots = first..leaf.slots.end.min(first + PACKET_LANES);
                        check_packet(&packs[p], slots, &leaf.bounds, spatial)
                            .map_err(|m| format!("packet {p}: {m}"))?;
                    }
                    Ok(())
                })
            },
        );
        tree?;
        rays?;
        let copies = super::Copies::of(&bvh);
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
/// each a triangle a build keeps, inside the leaf's box (with `spatial` splits, meeting
/// it: the leaf holds a part of the triangle).
fn check_packet(
    packet: &TrianglePacket,
    slots: std::ops::Range<usize>,
    bounds: &crate::Aabb3,
    spatial: bool,
) -> Result<(), String> {
    let usable = packet.usable_lanes();
    let inside = if spatial {
        (0..PACKET_LANES)
            .fold(0u32, |m, lane| m | (u32::from(packet.get(lane).bounds().overlaps(bounds)) << lane))
    } else {
        packet.lanes_held_by(bounds)
    };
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
    Ok(())
}
