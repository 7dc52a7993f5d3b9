//! The arrays a structure reads: built in memory, or read in place from a loaded file.

use bytemuck::{Pod, Zeroable};
use std::fmt;
use std::ops::{Deref, DerefMut, Range};
use std::sync::Arc;

/// The bytes of a loaded file, kept alive by every array read from them.
pub(crate) enum FileBytes {
    /// A memory-mapped file (page-aligned).
    Mapped(memmap2::Mmap),
    /// Bytes copied into memory aligned for every stored type (see [`Block`]), with the
    /// file's length: what [`from_bytes`](crate::Scene::from_bytes) reads.
    Heap(Vec<Block>, usize),
}

/// A 64-byte aligned unit of [`FileBytes::Heap`]: the strictest alignment of a stored
/// type (the wide nodes').
#[derive(Clone, Copy, Pod, Zeroable)]
#[repr(C, align(64))]
pub(crate) struct Block([u8; 64]);

impl FileBytes {
    /// Copies `bytes` into aligned memory.
    pub(crate) fn copied(bytes: &[u8]) -> Self {
        let mut blocks = vec![Block([0; 64]); bytes.len().div_ceil(64)];
        bytemuck::cast_slice_mut::<Block, u8>(&mut blocks)[..bytes.len()].copy_from_slice(bytes);
        Self::Heap(blocks, bytes.len())
    }

    /// The file's bytes.
    #[inline]
    pub(crate) fn as_slice(&self) -> &[u8] {
        match self {
            Self::Mapped(map) => map,
            Self::Heap(blocks, len) => &bytemuck::cast_slice::<Block, u8>(blocks)[..*len],
        }
    }
}

/// An array of `T`: a `Vec` for a structure built or changed in this process, or a range
/// of a loaded file's bytes, read where they lie (no copy). Reads through `Deref`; the
/// first write to a file's array copies it into a `Vec` (a refit of a loaded tree).
pub(crate) struct Slab<T: Pod>(Repr<T>);

enum Repr<T> {
    Owned(Vec<T>),
    /// `range` of `bytes`: in bounds, aligned for `T` and a whole number of `T`s (the
    /// reader checks all three before making one).
    InFile {
        bytes: Arc<FileBytes>,
        range: Range<usize>,
    },
}

impl<T: Pod> Slab<T> {
    /// The array in `bytes[range]`, or `None` when the range is out of bounds, misaligned
    /// for `T` or not a whole number of `T`s.
    pub(crate) fn in_file(bytes: &Arc<FileBytes>, range: Range<usize>) -> Option<Self> {
        let part = bytes.as_slice().get(range.clone())?;
        bytemuck::try_cast_slice::<u8, T>(part).ok()?;
        Some(Self(Repr::InFile { bytes: Arc::clone(bytes), range }))
    }

    /// The array as a `Vec` to grow or shrink, copied out of the file first if it lies
    /// there.
    pub(crate) fn vec_mut(&mut self) -> &mut Vec<T> {
        if let Repr::InFile { .. } = self.0 {
            self.0 = Repr::Owned(self.deref().to_vec());
        }
        match &mut self.0 {
            Repr::Owned(v) => v,
            Repr::InFile { .. } => unreachable!("made owned above"),
        }
    }

    /// Whether the array is read in place from a loaded file.
    #[cfg(test)]
    pub(crate) fn is_in_file(&self) -> bool {
        matches!(self.0, Repr::InFile { .. })
    }
}

impl<T: Pod> Deref for Slab<T> {
    type Target = [T];
    #[inline(always)]
    fn deref(&self) -> &[T] {
        match &self.0 {
            Repr::Owned(v) => v,
            // Checked when made (see `Repr::InFile`), so the empty fallback is never taken.
            Repr::InFile { bytes, range } => bytes
                .as_slice()
                .get(range.clone())
                .and_then(|b| bytemuck::try_cast_slice(b).ok())
                .unwrap_or_default(),
        }
    }
}

impl<T: Pod> DerefMut for Slab<T> {
    #[inline]
    fn deref_mut(&mut self) -> &mut [T] {
        self.vec_mut()
    }
}

impl<T: Pod> From<Vec<T>> for Slab<T> {
    #[inline]
    fn from(v: Vec<T>) -> Self {
        Self(Repr::Owned(v))
    }
}

impl<T: Pod> FromIterator<T> for Slab<T> {
    fn from_iter<I: IntoIterator<Item = T>>(items: I) -> Self {
        Self(Repr::Owned(items.into_iter().collect()))
    }
}

impl<T: Pod> Default for Slab<T> {
    fn default() -> Self {
        Self(Repr::Owned(Vec::new()))
    }
}

impl<T: Pod> Clone for Slab<T> {
    fn clone(&self) -> Self {
        match &self.0 {
            Repr::Owned(v) => Self(Repr::Owned(v.clone())),
            // The file's bytes are never written: sharing them is a copy.
            Repr::InFile { bytes, range } => {
                Self(Repr::InFile { bytes: Arc::clone(bytes), range: range.clone() })
            }
        }
    }
}

impl<T: Pod + PartialEq> PartialEq for Slab<T> {
    fn eq(&self, other: &Self) -> bool {
        self.deref() == other.deref()
    }
}

impl<T: Pod + fmt::Debug> fmt::Debug for Slab<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.deref().fmt(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_array_in_a_file_reads_in_place_and_copies_on_first_write() {
        let words: Vec<u32> = (0..40).collect();
        let bytes = Arc::new(FileBytes::copied(bytemuck::cast_slice(&words)));
        let mut slab: Slab<u32> = Slab::in_file(&bytes, 16..64).expect("aligned and in bounds");
        assert!(slab.is_in_file());
        assert_eq!(&slab[..], &words[4..16]);
        let shared = slab.clone();
        slab[0] = 99;
        assert!(!slab.is_in_file());
        assert_eq!((slab[0], shared[0]), (99, 4));
        assert!(Slab::<u32>::in_file(&bytes, 2..10).is_none(), "misaligned");
        assert!(Slab::<u32>::in_file(&bytes, 0..6).is_none(), "not whole words");
        assert!(Slab::<u32>::in_file(&bytes, 0..400).is_none(), "past the end");
    }
}
