//! A triangle BLAS in a saved file, and the public save and load.

use super::{TriangleBlas, packet_of};
use crate::bvh::{Bvh, NO_SOURCE, WideBvh, holds};
use crate::file::{self, FileError, FileKind, Reader, Slab, Stored, Tag, Writer};
use crate::packet::TrianglePacket;
use crate::parallel;
use crate::triangle::{Intersector, Triangle};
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
        w.array(Tag::BlasTriangles, &self.triangles);
        w.array(Tag::BlasSlotOf, &self.slot_of);
        self.wide.write(w);
        w.array(Tag::BlasPackets, &self.packets);
        w.array(Tag::BlasPacketIds, &self.packet_ids);
    }

    fn read_from(r: &mut Reader) -> Result<Self, FileError> {
        Self::read_named(r, "blas")
    }
}

impl TriangleBlas {
    /// Reads a BLAS, naming it `what` in errors: the tree, then the triangles (one per
    /// slot, each inside its leaf), the id map (the exact inverse of the tree's indices),
    /// the wide view, and the packets and their ids, which must be the ones the triangles
    /// and the wide view make, bit for bit.
    pub(crate) fn read_named(r: &mut Reader, what: &str) -> Result<Self, FileError> {
        let bad = |m: String| FileError::malformed(format!("{what}: {m}"));
        let [code, ..] = r.record::<[u32; 4]>(Tag::BlasHeader)?;
        let intersector = match code {
            0 => Intersector::MollerTrumbore,
            1 => Intersector::Watertight,
            c => return Err(bad(format!("unknown triangle test {c}"))),
        };
        let bvh = Bvh::take(r, what)?;
        let triangles: Slab<Triangle> = r.array(Tag::BlasTriangles)?;
        let slot_of: Slab<u32> = r.array(Tag::BlasSlotOf)?;
        let wide = WideBvh::take(r)?;
        let packets: Slab<TrianglePacket> = r.array(Tag::BlasPackets)?;
        let packet_ids: Slab<[u32; 4]> = r.array(Tag::BlasPacketIds)?;
        let (indices, tris, ids) = (bvh.indices(), &triangles[..], &slot_of[..]);
        let packet_count = wide.packet_slots().len();
        if tris.len() != indices.len()
            || ids.len() != bvh.input_count()
            || packets.len() != packet_count
            || packet_ids.len() != packet_count
        {
            return Err(bad(format!(
                "{} triangles, {} ids, {} packets and {} packet id rows for {} slots of {} inputs and {} packets",
                tris.len(),
                ids.len(),
                packets.len(),
                packet_ids.len(),
                indices.len(),
                bvh.input_count(),
                packet_count
            )));
        }
        let (packs, pack_ids) = (&packets[..], &packet_ids[..]);
        // The binary tree and the id map on one thread, the wide view and its packets on
        // another (with the `parallel` feature): two passes over different arrays.
        let (binary, rays) = parallel::join(
            || {
                bvh.check_stored(what, |s| tris[s].bounds())?;
                // Every slot's id maps back to it, and no other id maps anywhere: the
                // exact inverse of the indices (which the check above made distinct).
                if let Some(slot) = (0..indices.len()).find(|&s| ids[indices[s] as usize] != s as u32) {
                    return Err(bad(format!("the id map does not name slot {slot}")));
                }
                if ids.iter().filter(|&&s| s != NO_SOURCE).count() != indices.len() {
                    return Err(bad("the id map names slots no id has".into()));
                }
                Ok(())
            },
            || {
                wide.check_stored(&bvh, what, |p, lanes, lane_box| {
                    // The packet must be its slots' triangles and ids, bit for bit, and each
                    // triangle must lie in its leaf lane.
                    let made = packet_of(lanes, tris);
                    let want_ids =
                        lanes.map(|s| if s == NO_SOURCE { NO_SOURCE } else { indices[s as usize] });
                    if bytemuck::bytes_of(&made) != bytemuck::bytes_of(&packs[p]) || pack_ids[p] != want_ids {
                        return Err("not its slots' triangles".into());
                    }
                    match lanes
                        .iter()
                        .find(|&&s| s != NO_SOURCE && !holds(lane_box, &tris[s as usize].bounds()))
                    {
                        Some(s) => Err(format!("slot {s} lies outside its leaf")),
                        None => Ok(()),
                    }
                })
            },
        );
        binary?;
        rays?;
        Ok(Self { bvh, wide, packets, packet_ids, triangles, slot_of, intersector })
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
