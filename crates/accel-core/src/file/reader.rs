//! Reading a file: the header and the table checked, then the sections handed out in
//! order, each read in place, while every section's hash is checked beside them.

use super::FileError;
use super::format::{
    ENDIAN_MARK, FORMAT_VERSION, FileKind, HASHED_HEADER, Header, MAGIC, SECTION_ALIGN, SectionEntry, Tag,
    hash, layout_fingerprint,
};
use super::slab::{FileBytes, Slab};
use bytemuck::Pod;
use std::sync::Arc;

/// A file whose header and table are checked: its sections lie in it, aligned, in order
/// and apart. Their hashes are [`Self::check_hashes`]'s to check.
pub(crate) struct Sections {
    bytes: Arc<FileBytes>,
    table: Vec<SectionEntry>,
}

/// The sections of a file taken one by one, by the structure that wrote them.
pub(crate) struct Reader<'a> {
    sections: &'a Sections,
    next: usize,
}

impl Sections {
    /// Checks `bytes` as a file of `kind`: magic, byte order, version, layout, kind,
    /// lengths, the table's hash and every section's place; no trust in any count.
    pub(crate) fn new(bytes: FileBytes, kind: FileKind) -> Result<Self, FileError> {
        let all = bytes.as_slice();
        let header_len = std::mem::size_of::<Header>();
        let Some(head) = all.get(..header_len) else {
            return Err(if all.get(..MAGIC.len()).is_some_and(|m| m != MAGIC) || all.is_empty() {
                FileError::NotAccelFile
            } else {
                FileError::Truncated { len: all.len() as u64, needed: header_len as u64 }
            });
        };
        let header: Header = bytemuck::pod_read_unaligned(head);
        if header.magic != MAGIC {
            return Err(FileError::NotAccelFile);
        }
        if header.endian != ENDIAN_MARK {
            return Err(FileError::ByteOrder);
        }
        if header.version != FORMAT_VERSION {
            return Err(FileError::Version { found: header.version, supported: FORMAT_VERSION });
        }
        if header.header_hash != hash(&head[..HASHED_HEADER]) {
            return Err(FileError::Checksum { part: "header".into() });
        }
        if header.layout != layout_fingerprint() {
            return Err(FileError::Layout);
        }
        match FileKind::from_code(header.kind) {
            Some(found) if found == kind => {}
            found => return Err(FileError::Kind { found, expected: kind }),
        }
        if header.file_len != all.len() as u64 {
            return Err(if header.file_len > all.len() as u64 {
                FileError::Truncated { len: all.len() as u64, needed: header.file_len }
            } else {
                FileError::malformed(format!(
                    "{} bytes past the file's recorded end",
                    all.len() as u64 - header.file_len
                ))
            });
        }
        let table_len = header.sections as usize * std::mem::size_of::<SectionEntry>();
        let Some(table_bytes) = all.get(header_len..header_len + table_len) else {
            return Err(FileError::malformed("the section table runs past the end"));
        };
        if hash(table_bytes) != header.table_hash {
            return Err(FileError::Checksum { part: "section table".into() });
        }
        let table: Vec<SectionEntry> = bytemuck::pod_collect_to_vec(table_bytes);
        let mut end = (header_len + table_len) as u64;
        for (k, e) in table.iter().enumerate() {
            let name = Tag::from_code(e.tag).map_or("unknown", Tag::name);
            let fits = e.offset >= end
                && e.offset % SECTION_ALIGN as u64 == 0
                && e.offset.checked_add(e.len).is_some_and(|stop| stop <= all.len() as u64);
            if !fits {
                return Err(FileError::malformed(format!(
                    "section {k} ({name}) lies outside the file or overlaps another"
                )));
            }
            end = e.offset + e.len;
        }
        Ok(Self { bytes: Arc::new(bytes), table })
    }

    /// Checks every section's hash: O(file size). Consecutive sections are hashed in
    /// tasks of at least [`HASH_TASK_BYTES`] (on rayon's threads with the `parallel`
    /// feature), so that a large file's hashing spreads over the threads beside the
    /// structure's checks while a file of many small meshes does not pay a task for each.
    pub(crate) fn check_hashes(&self) -> Result<(), FileError> {
        let all = self.bytes.as_slice();
        let mut tasks = Vec::new();
        let (mut start, mut bytes) = (0, 0u64);
        for (k, e) in self.table.iter().enumerate() {
            bytes += e.len;
            if bytes >= HASH_TASK_BYTES || k + 1 == self.table.len() {
                tasks.push(start..k + 1);
                (start, bytes) = (k + 1, 0);
            }
        }
        // `new` checked that every section lies in the file.
        let wrong = crate::parallel::map_tasks(&tasks, |task| {
            task.clone().find(|&k| {
                let e = &self.table[k];
                hash(&all[e.offset as usize..(e.offset + e.len) as usize]) != e.hash
            })
        });
        match wrong.into_iter().flatten().next() {
            Some(k) => {
                let name = Tag::from_code(self.table[k].tag).map_or("unknown", Tag::name);
                Err(FileError::Checksum { part: format!("section {k} ({name})") })
            }
            None => Ok(()),
        }
    }

    /// The sections from the first.
    pub(crate) fn reader(&self) -> Reader<'_> {
        Reader { sections: self, next: 0 }
    }
}

/// Fewest bytes one hashing task takes: hashing runs at several gigabytes a second, so a
/// task of this size outweighs handing it to another thread many times over.
const HASH_TASK_BYTES: u64 = 1 << 20;

impl Reader<'_> {
    /// The next section, which must be `tag` holding `T`s.
    fn take<T: Pod>(&mut self, tag: Tag) -> Result<std::ops::Range<usize>, FileError> {
        let k = self.next;
        let Some(e) = self.sections.table.get(k) else {
            return Err(FileError::malformed(format!("the file ends before its {}", tag.name())));
        };
        if e.tag != tag as u32 {
            let found = Tag::from_code(e.tag).map_or("an unknown section", Tag::name);
            return Err(FileError::malformed(format!("section {k} is {found} where {} belongs", tag.name())));
        }
        if e.element_size as usize != std::mem::size_of::<T>() || e.len % std::mem::size_of::<T>() as u64 != 0
        {
            return Err(FileError::malformed(format!(
                "section {k} ({}) has elements of the wrong size",
                tag.name()
            )));
        }
        self.next += 1;
        Ok(e.offset as usize..(e.offset + e.len) as usize)
    }

    /// The next section as an array read in place.
    pub(crate) fn array<T: Pod>(&mut self, tag: Tag) -> Result<Slab<T>, FileError> {
        let range = self.take::<T>(tag)?;
        // `new` checked the bounds and the alignment of every section; `take` the size.
        Slab::in_file(&self.sections.bytes, range)
            .ok_or_else(|| FileError::malformed(format!("section {} cannot be read in place", tag.name())))
    }

    /// The next section as an array copied out (for small arrays the structures keep as
    /// `Vec`s).
    pub(crate) fn vec<T: Pod>(&mut self, tag: Tag) -> Result<Vec<T>, FileError> {
        let range = self.take::<T>(tag)?;
        Ok(bytemuck::pod_collect_to_vec(&self.sections.bytes.as_slice()[range]))
    }

    /// The next section as exactly one record.
    pub(crate) fn record<T: Pod>(&mut self, tag: Tag) -> Result<T, FileError> {
        let range = self.take::<T>(tag)?;
        if range.len() != std::mem::size_of::<T>() {
            return Err(FileError::malformed(format!("the {} is not one record", tag.name())));
        }
        Ok(bytemuck::pod_read_unaligned(&self.sections.bytes.as_slice()[range]))
    }

    /// Whether every section has been taken.
    pub(crate) fn at_end(&self) -> bool {
        self.next == self.sections.table.len()
    }

    /// Ends the reading: every section must have been taken.
    pub(crate) fn finish(self) -> Result<(), FileError> {
        if self.next == self.sections.table.len() {
            Ok(())
        } else {
            Err(FileError::malformed(format!(
                "{} sections past the structure's end",
                self.sections.table.len() - self.next
            )))
        }
    }
}
