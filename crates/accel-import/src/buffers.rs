//! Resolving a glTF's buffers ourselves (the `gltf` crate's importer would also decode
//! images, and fails when a texture file is absent): the GLB blob, base64 data URIs and
//! files inside the scene's folder (see [`crate::uri`]). Each buffer holds at least its
//! declared length; a file named by several buffers is read once, and only as far as the
//! longest of them needs; every byte read or decoded is charged to the load's budget first.

use crate::ImportError;
use crate::input;
use crate::limits::Budget;
use crate::uri::{self, UriError, UriTarget};
use base64::Engine;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The bytes of every buffer of a document.
pub(crate) struct Buffers {
    /// Distinct byte arrays: the GLB blob, each data URI, each file.
    data: Vec<Vec<u8>>,
    /// For each buffer index, its place in `data`.
    of_buffer: Vec<usize>,
    /// The files read, canonical.
    pub(crate) files: Vec<PathBuf>,
}

impl Buffers {
    /// The bytes of buffer `index` (at least its declared length), if it exists.
    pub(crate) fn get(&self, index: usize) -> Option<&[u8]> {
        self.of_buffer.get(index).and_then(|&i| self.data.get(i)).map(Vec::as_slice)
    }

    /// The length of buffer `index`'s bytes (0 for a buffer that does not exist).
    pub(crate) fn len_of(&self, index: usize) -> usize {
        self.get(index).map_or(0, <[u8]>::len)
    }
}

/// Resolves every buffer of `document`; `blob` is a GLB's binary chunk.
pub(crate) fn resolve(
    path: &Path,
    document: &gltf::Document,
    blob: Option<Vec<u8>>,
    budget: &mut Budget,
) -> Result<Buffers, ImportError> {
    let mut out = Buffers { data: Vec::new(), of_buffer: Vec::new(), files: Vec::new() };
    let mut blob = blob.map(|b| (b, None::<usize>));
    // What each distinct file must hold: the longest declared length of its buffers.
    let mut files: Vec<(PathBuf, u64, Vec<usize>)> = Vec::new();
    let mut file_index: HashMap<PathBuf, usize> = HashMap::new();
    for buffer in document.buffers() {
        let what = format!("buffer {}", buffer.index());
        let declared = buffer.length();
        let slot = match buffer.source() {
            gltf::buffer::Source::Bin => {
                let Some((bytes, slot)) = blob.as_mut() else {
                    return Err(ImportError::gltf(
                        path,
                        format!("{what} has no URI and there is no GLB binary chunk"),
                    ));
                };
                *slot.get_or_insert_with(|| {
                    out.data.push(std::mem::take(bytes));
                    out.data.len() - 1
                })
            }
            gltf::buffer::Source::Uri(text) => match uri::resolve(path, text) {
                Err(UriError::Unreadable(file, source)) => {
                    return Err(ImportError::gltf(path, format!("{what}: {}: {source}", file.display())));
                }
                Err(UriError::Refused(reason)) => {
                    return Err(ImportError::UriRefused {
                        path: path.to_owned(),
                        what,
                        uri: shorten(text),
                        reason,
                    });
                }
                Ok(UriTarget::Base64(payload)) => {
                    budget.charge(&format!("{what} (a data URI)"), payload.len() as u64 / 4 * 3 + 3, 1)?;
                    let bytes = base64::engine::general_purpose::STANDARD
                        .decode(payload)
                        .map_err(|e| ImportError::gltf(path, format!("{what}: bad base64: {e}")))?;
                    out.data.push(bytes);
                    out.data.len() - 1
                }
                Ok(UriTarget::File(file)) => {
                    let at = *file_index.entry(file.clone()).or_insert_with(|| {
                        files.push((file, 0, Vec::new()));
                        files.len() - 1
                    });
                    files[at].1 = files[at].1.max(declared as u64);
                    files[at].2.push(buffer.index());
                    // Filled in below, once every buffer's need is known.
                    usize::MAX
                }
            },
        };
        out.of_buffer.push(slot);
    }
    for (file, need, users) in files {
        let what = format!("buffer {} ({})", users[0], file.display());
        let bytes = input::read_charged(&file, path, need, budget, &what)?;
        out.data.push(bytes);
        for b in users {
            out.of_buffer[b] = out.data.len() - 1;
        }
        out.files.push(file);
    }
    for buffer in document.buffers() {
        let held = out.len_of(buffer.index());
        if held < buffer.length() {
            return Err(ImportError::gltf(
                path,
                format!("buffer {} declares {} bytes but holds {held}", buffer.index(), buffer.length()),
            ));
        }
    }
    Ok(out)
}

/// A URI for an error line: at most 80 characters.
fn shorten(uri: &str) -> String {
    if uri.chars().count() <= 80 {
        uri.to_owned()
    } else {
        uri.chars().take(77).chain("...".chars()).collect()
    }
}
