//! An entity TLAS in a saved file, and the public save and load.

use super::EntityTlas;
use crate::Aabb3;
use crate::bvh::{Bvh, WideBvh, holds};
use crate::file::{self, FileError, FileKind, Reader, Slab, Stored, Tag, Writer};
use std::path::Path;

impl Stored for EntityTlas {
    const KIND: FileKind = FileKind::EntityTlas;

    fn write_into<'a>(&'a self, w: &mut Writer<'a>) {
        self.bvh.write(w);
        w.array(Tag::TlasSlotBounds, &self.slot_bounds);
        w.array(Tag::TlasExcluded, &self.excluded);
    }

    fn read_from(r: &mut Reader) -> Result<Self, FileError> {
        Self::read_checked(r, "tlas")
    }
}

impl EntityTlas {
    /// Reads a TLAS, naming it `what` in errors: the tree, then one box per slot, each
    /// inside its leaf, then the ids the build left out, which with the slots' ids name
    /// every entity once.
    fn read_checked(r: &mut Reader, what: &str) -> Result<Self, FileError> {
        let bvh = Bvh::take(r, what)?;
        // Spatial splits cut triangles; no build makes them over boxes, and an entity in
        // two slots would be reported twice.
        if bvh.has_spatial_splits() {
            return Err(FileError::malformed(format!("{what}: spatial splits in a tree over boxes")));
        }
        let slot_bounds: Slab<Aabb3> = r.array(Tag::TlasSlotBounds)?;
        let excluded: Slab<u32> = r.array(Tag::TlasExcluded)?;
        if slot_bounds.len() != bvh.indices().len() {
            return Err(FileError::malformed(format!(
                "{what}: {} boxes for {} slots",
                slot_bounds.len(),
                bvh.indices().len()
            )));
        }
        let boxes = &slot_bounds[..];
        let largest_leaf = bvh.params().max_leaf_size;
        bvh.check_stored(what, largest_leaf, 1, |leaf, mut slots| slots.find(|&s| !holds(leaf, &boxes[s])))?;
        bvh.check_indices(what, Some(&excluded))?;
        Ok(Self { bvh, slot_bounds, excluded })
    }

    /// Reads a TLAS that must be the one over `bounds` (entity `i` has box `bounds[i]`,
    /// bit for bit): a scene's, over its instances.
    pub(crate) fn read_named(r: &mut Reader, what: &str, bounds: &[Aabb3]) -> Result<Self, FileError> {
        let tlas = Self::read_checked(r, what)?;
        let same = tlas.bvh.input_count() == bounds.len()
            && tlas
                .bvh
                .indices()
                .iter()
                .zip(tlas.slot_bounds.iter())
                .all(|(&id, b)| bytemuck::bytes_of(b) == bytemuck::bytes_of(&bounds[id as usize]));
        if !same {
            return Err(FileError::malformed(format!("{what}: its boxes are not its entities'")));
        }
        Ok(tlas)
    }

    /// Reads the wide view of this TLAS (a scene's, for its rays), checked against it:
    /// each leaf's entities inside their lane's box.
    pub(crate) fn read_wide(&self, r: &mut Reader, what: &str) -> Result<WideBvh, FileError> {
        let wide = WideBvh::take(r, false)?;
        let boxes = &self.slot_bounds[..];
        wide.check_stored(&self.bvh, what, |leaf| {
            match leaf.slots.clone().find(|&s| !holds(&leaf.bounds, &boxes[s])) {
                Some(s) => Err(format!("slot {s} lies outside its leaf")),
                None => Ok(()),
            }
        })?;
        Ok(wide)
    }

    /// Saves the TLAS to `path` in accel's BVH file format (the repository's
    /// `docs/FORMAT.md`), atomically: a crash or a full disk leaves the old file or none,
    /// never a part of one.
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildParams, EntityTlas, Vec3};
    /// let boxes: Vec<Aabb3> = (0..50).map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5))).collect();
    /// let tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
    /// let loaded = EntityTlas::from_bytes(&tlas.to_bytes())?;
    /// assert_eq!(loaded.iter(Vec3::splat(7.25)).collect::<Vec<u32>>(), [7]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), FileError> {
        file::save_as(self, path.as_ref(), &[])
    }

    /// Loads a TLAS saved by [`Self::save`]: memory-mapped, checked in one pass over its
    /// bytes, read in place. A truncated, damaged, foreign or hostile file is refused with
    /// a [`FileError`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, FileError> {
        file::load_as(path.as_ref()).map(|(tlas, _)| tlas)
    }

    /// The bytes [`Self::save`] writes, for embedding in a file of your own.
    pub fn to_bytes(&self) -> Vec<u8> {
        file::bytes_of(self, &[])
    }

    /// Reads bytes made by [`Self::to_bytes`] (copied once into aligned memory), checked
    /// as [`Self::load`] checks a file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, FileError> {
        file::from_bytes_as(bytes).map(|(tlas, _)| tlas)
    }
}
