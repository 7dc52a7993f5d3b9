//! Saved files as a hostile writer sees them: the header's fields, the sections' places,
//! and checksums made to match changed bytes (the layout of the repository's
//! docs/FORMAT.md, read here independently of the loader).

#![allow(dead_code)]

/// Header fields at their offsets (the layout of the repository's docs/FORMAT.md).
pub const VERSION_AT: usize = 12;
pub const LAYOUT_AT: usize = 16;
pub const KIND_AT: usize = 24;
const SECTIONS_AT: usize = 28;
const TABLE_HASH_AT: usize = 40;
const HEADER_HASH_AT: usize = 48;
const HEADER_LEN: usize = 64;
const ENTRY_LEN: usize = 32;

/// The field at `at`, or 0 past the end (a fuzzed file may be cut anywhere).
fn read_u32(b: &[u8], at: usize) -> u32 {
    b.get(at..at + 4).map_or(0, |f| u32::from_le_bytes(f.try_into().unwrap_or_default()))
}
fn read_u64(b: &[u8], at: usize) -> u64 {
    b.get(at..at + 8).map_or(0, |f| u64::from_le_bytes(f.try_into().unwrap_or_default()))
}

/// Makes every checksum of `file` match its bytes again, as a hostile writer would: each
/// section's hash, the table's, the header's.
pub fn reseal(file: &mut [u8]) {
    let hash = xxhash_rust::xxh3::xxh3_64;
    if file.len() < HEADER_LEN {
        return;
    }
    let sections = (read_u32(file, SECTIONS_AT) as usize).min((file.len() - HEADER_LEN) / ENTRY_LEN);
    for k in 0..sections {
        let e = HEADER_LEN + k * ENTRY_LEN;
        let (offset, len) = (read_u64(file, e + 8) as usize, read_u64(file, e + 16) as usize);
        if let Some(bytes) = file.get(offset..offset.saturating_add(len)) {
            let h = hash(bytes);
            file[e + 24..e + 32].copy_from_slice(&h.to_le_bytes());
        }
    }
    let table_end = (HEADER_LEN + sections * ENTRY_LEN).min(file.len());
    let h = hash(&file[HEADER_LEN..table_end]);
    file[TABLE_HASH_AT..TABLE_HASH_AT + 8].copy_from_slice(&h.to_le_bytes());
    let h = hash(&file[..HEADER_HASH_AT]);
    file[HEADER_HASH_AT..HEADER_HASH_AT + 8].copy_from_slice(&h.to_le_bytes());
}

/// The byte range of each section of `file`.
pub fn sections(file: &[u8]) -> Vec<std::ops::Range<usize>> {
    (0..(read_u32(file, SECTIONS_AT) as usize).min(file.len().saturating_sub(HEADER_LEN) / ENTRY_LEN))
        .map(|k| {
            let e = HEADER_LEN + k * ENTRY_LEN;
            let offset = read_u64(file, e + 8) as usize;
            offset..offset + read_u64(file, e + 16) as usize
        })
        .collect()
}
