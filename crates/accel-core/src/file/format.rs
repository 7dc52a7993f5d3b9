//! The file's fixed parts: the header, the section table and the tags that name what each
//! section holds (documented in the repository's `docs/FORMAT.md`).

use bytemuck::{Pod, Zeroable};

/// The first eight bytes of every file.
pub(crate) const MAGIC: [u8; 8] = *b"ACCELBVH";

/// The version this build writes and reads. Any change to a section's contents or to a
/// stored type's layout raises it; a file of another version is refused, not misread.
pub const FORMAT_VERSION: u32 = 7;

/// Written in the writer's byte order, like every number in the file: it reads as
/// itself only on a machine of the same order, and as `0x0403_0201` on the other, which
/// refuses the file.
pub(crate) const ENDIAN_MARK: u32 = 0x0102_0304;

/// Every section starts at a multiple of this: the strictest alignment of a stored type
/// (a wide node's, a cache line), so each reads in place from a mapped file.
pub(crate) const SECTION_ALIGN: usize = 64;

/// What a file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FileKind {
    /// A [`TriangleBlas`](crate::TriangleBlas).
    TriangleBlas,
    /// An [`EntityTlas`](crate::EntityTlas).
    EntityTlas,
    /// A [`Scene`](crate::Scene).
    Scene,
}

impl FileKind {
    pub(crate) const fn code(self) -> u32 {
        match self {
            Self::TriangleBlas => 1,
            Self::EntityTlas => 2,
            Self::Scene => 3,
        }
    }

    pub(crate) const fn from_code(code: u32) -> Option<Self> {
        match code {
            1 => Some(Self::TriangleBlas),
            2 => Some(Self::EntityTlas),
            3 => Some(Self::Scene),
            _ => None,
        }
    }
}

impl std::fmt::Display for FileKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::TriangleBlas => "a triangle BLAS",
            Self::EntityTlas => "an entity TLAS",
            Self::Scene => "a scene",
        })
    }
}

/// The file's first 64 bytes.
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
#[repr(C)]
pub(crate) struct Header {
    pub(crate) magic: [u8; 8],
    pub(crate) endian: u32,
    pub(crate) version: u32,
    /// [`layout_fingerprint`] of the writer.
    pub(crate) layout: u64,
    pub(crate) kind: u32,
    pub(crate) sections: u32,
    /// The whole file's length in bytes.
    pub(crate) file_len: u64,
    /// Hash of the section table's bytes.
    pub(crate) table_hash: u64,
    /// Hash of the header's bytes before this field.
    pub(crate) header_hash: u64,
    pub(crate) reserved: u64,
}

/// Bytes of the header hashed into [`Header::header_hash`].
pub(crate) const HASHED_HEADER: usize = 48;

/// One entry of the section table, which follows the header.
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
#[repr(C)]
pub(crate) struct SectionEntry {
    /// What the section holds (a [`Tag`]).
    pub(crate) tag: u32,
    /// Bytes per element: the stored type's size, checked against this build's.
    pub(crate) element_size: u32,
    /// Where the section starts (a multiple of [`SECTION_ALIGN`]).
    pub(crate) offset: u64,
    /// Its length in bytes.
    pub(crate) len: u64,
    /// Hash of its bytes.
    pub(crate) hash: u64,
}

/// What a section holds. A structure's sections come in a fixed order (its `write`), so
/// the tags check that the reader and the file agree at every step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub(crate) enum Tag {
    BvhHeader = 1,
    BvhNodes = 2,
    BvhIndices = 3,
    WideNodes = 4,
    WidePacketSlots = 7,
    BlasHeader = 8,
    BlasPackets = 9,
    TlasSlotBounds = 13,
    SceneHeader = 14,
    SceneInstances = 15,
    MergedInstances = 16,
    UserData = 17,
    BlasExcluded = 18,
    TlasExcluded = 19,
}

impl Tag {
    const ALL: [Self; 14] = [
        Self::BvhHeader,
        Self::BvhNodes,
        Self::BvhIndices,
        Self::WideNodes,
        Self::WidePacketSlots,
        Self::BlasHeader,
        Self::BlasPackets,
        Self::TlasSlotBounds,
        Self::SceneHeader,
        Self::SceneInstances,
        Self::MergedInstances,
        Self::UserData,
        Self::BlasExcluded,
        Self::TlasExcluded,
    ];

    /// The tag a table entry names, if it is one.
    pub(crate) fn from_code(code: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|t| *t as u32 == code)
    }

    /// The tag's name, as `docs/FORMAT.md` lists it and errors name it.
    pub(crate) const fn name(self) -> &'static str {
        match self {
            Self::BvhHeader => "bvh header",
            Self::BvhNodes => "bvh nodes",
            Self::BvhIndices => "bvh indices",
            Self::WideNodes => "wide nodes",
            Self::WidePacketSlots => "wide packet slots",
            Self::BlasHeader => "blas header",
            Self::BlasPackets => "blas packets",
            Self::TlasSlotBounds => "tlas slot bounds",
            Self::SceneHeader => "scene header",
            Self::SceneInstances => "scene instances",
            Self::MergedInstances => "merged instances",
            Self::UserData => "user data",
            Self::BlasExcluded => "blas excluded",
            Self::TlasExcluded => "tlas excluded",
        }
    }
}

/// The hash of every checked part: XXH3, 64 bits (tens of GB/s, so that checking a file
/// costs a fraction of mapping it).
#[inline]
pub(crate) fn hash(bytes: &[u8]) -> u64 {
    xxhash_rust::xxh3::xxh3_64(bytes)
}

/// A fingerprint of the memory layout of everything stored in place: each stored type's
/// size and alignment, the wide node's width and the packet's lanes. Two builds that lay
/// out any of them differently (another architecture, another version of a type) give
/// different fingerprints, and refuse each other's files.
pub(crate) fn layout_fingerprint() -> u64 {
    use crate::bvh::{BvhNode, stored_layout};
    use crate::packet::TrianglePacket;
    use std::mem::{align_of, size_of};
    let mut parts: Vec<u64> = vec![
        size_of::<BvhNode>() as u64,
        align_of::<BvhNode>() as u64,
        size_of::<TrianglePacket>() as u64,
        align_of::<TrianglePacket>() as u64,
        size_of::<crate::Aabb3>() as u64,
        align_of::<crate::Aabb3>() as u64,
        u64::from(cfg!(target_endian = "little")),
    ];
    parts.extend(stored_layout());
    let bytes: Vec<u8> = parts.iter().flat_map(|p| p.to_le_bytes()).collect();
    hash(&bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_entries_have_their_documented_sizes() {
        assert_eq!(std::mem::size_of::<Header>(), 64);
        assert_eq!(std::mem::size_of::<SectionEntry>(), 32);
        assert_eq!(std::mem::offset_of!(Header, header_hash), HASHED_HEADER);
    }
}
