//! Writing a file: sections gathered from a structure's arrays, then one pass that lays
//! out the header, the table and the sections, each at an aligned offset.

use super::format::{
    ENDIAN_MARK, FORMAT_VERSION, FileKind, HASHED_HEADER, Header, MAGIC, SECTION_ALIGN, SectionEntry, Tag,
    hash, layout_fingerprint,
};
use bytemuck::Pod;
use std::borrow::Cow;

/// The sections of one file, in the order the reader takes them back.
pub(crate) struct Writer<'a> {
    kind: FileKind,
    sections: Vec<(Tag, u32, Cow<'a, [u8]>)>,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(kind: FileKind) -> Self {
        Self { kind, sections: Vec::new() }
    }

    /// An array, borrowed until the file is written.
    pub(crate) fn array<T: Pod>(&mut self, tag: Tag, items: &'a [T]) {
        self.sections.push((
            tag,
            std::mem::size_of::<T>() as u32,
            Cow::Borrowed(bytemuck::cast_slice(items)),
        ));
    }

    /// An array made for the file.
    pub(crate) fn owned_array<T: Pod>(&mut self, tag: Tag, items: Vec<T>) {
        let bytes = bytemuck::cast_slice::<T, u8>(&items).to_vec();
        self.sections.push((tag, std::mem::size_of::<T>() as u32, Cow::Owned(bytes)));
    }

    /// One record.
    pub(crate) fn record<T: Pod>(&mut self, tag: Tag, record: T) {
        self.owned_array(tag, vec![record]);
    }

    /// The file's bytes.
    pub(crate) fn finish(self) -> Vec<u8> {
        let mut out = Vec::new();
        // Writing into a `Vec` cannot fail.
        let _ = self.write(&mut out);
        out
    }

    /// Writes the file to `out`: header, table, then each section at its offset.
    pub(crate) fn write(self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        let table_len = self.sections.len() * std::mem::size_of::<SectionEntry>();
        let mut offset = aligned(std::mem::size_of::<Header>() + table_len);
        let mut table = Vec::with_capacity(self.sections.len());
        for (tag, element_size, bytes) in &self.sections {
            table.push(SectionEntry {
                tag: *tag as u32,
                element_size: *element_size,
                offset: offset as u64,
                len: bytes.len() as u64,
                hash: hash(bytes),
            });
            offset = aligned(offset + bytes.len());
        }
        let file_len = table.last().map_or(offset, |e| (e.offset + e.len) as usize);
        let mut header = Header {
            magic: MAGIC,
            endian: ENDIAN_MARK,
            version: FORMAT_VERSION,
            layout: layout_fingerprint(),
            kind: self.kind.code(),
            sections: self.sections.len() as u32,
            file_len: file_len as u64,
            table_hash: hash(bytemuck::cast_slice(&table)),
            header_hash: 0,
            reserved: 0,
        };
        header.header_hash = hash(&bytemuck::bytes_of(&header)[..HASHED_HEADER]);
        out.write_all(bytemuck::bytes_of(&header))?;
        out.write_all(bytemuck::cast_slice(&table))?;
        let mut at = std::mem::size_of::<Header>() + table_len;
        for ((_, _, bytes), entry) in self.sections.iter().zip(&table) {
            out.write_all(&[0; SECTION_ALIGN][..entry.offset as usize - at])?;
            out.write_all(bytes)?;
            at = (entry.offset + entry.len) as usize;
        }
        Ok(())
    }
}

/// `n` rounded up to a multiple of [`SECTION_ALIGN`].
pub(crate) fn aligned(n: usize) -> usize {
    n.div_ceil(SECTION_ALIGN) * SECTION_ALIGN
}
