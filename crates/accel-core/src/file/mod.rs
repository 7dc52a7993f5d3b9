//! Built structures saved to a file and loaded back without building: a versioned,
//! checksummed container whose sections hold the arrays in their in-memory layout, so
//! that loading is a memory map and a check of everything in it, and the loaded
//! structure reads its arrays where they lie in the mapped file.
//!
//! The layout is documented in the repository's `docs/FORMAT.md`. Nothing in a file is
//! trusted: [`FileError`] names what a damaged, truncated, hostile or foreign file gets
//! wrong, and no file makes a load panic, hang or read out of bounds.

mod format;
mod reader;
mod slab;
mod writer;

pub(crate) use format::Tag;
pub use format::{FORMAT_VERSION, FileKind};
pub(crate) use reader::{Reader, Sections};
pub(crate) use slab::{FileBytes, Slab};
pub(crate) use writer::Writer;

use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a file could not be saved or loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileError {
    /// Reading or writing the file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file does not start with the format's magic bytes.
    #[error("not an accel BVH file (it does not start with ACCELBVH)")]
    NotAccelFile,
    /// The file is shorter than its header says.
    #[error("truncated: {len} bytes where the file needs {needed}")]
    Truncated {
        /// Bytes there are.
        len: u64,
        /// Bytes the file needs.
        needed: u64,
    },
    /// The file was written on a machine of the other byte order.
    #[error("written on a machine of the other byte order")]
    ByteOrder,
    /// The file is of another format version.
    #[error("format version {found}, and this build of accel reads version {supported}")]
    Version {
        /// The file's version.
        found: u32,
        /// The version this build reads and writes ([`FORMAT_VERSION`]).
        supported: u32,
    },
    /// The file was written for another memory layout (another architecture, or a build
    /// of accel whose stored types differ).
    #[error("written for another memory layout (another architecture or build of accel)")]
    Layout,
    /// The file holds another kind of structure (or an unknown one: `found` is `None`).
    #[error("holds {}, not {expected}", found.map_or("an unknown structure".to_string(), |k| k.to_string()))]
    Kind {
        /// What the file holds.
        found: Option<FileKind>,
        /// What was asked for.
        expected: FileKind,
    },
    /// A part's checksum does not match its bytes: the file is damaged.
    #[error("the checksum of the {part} does not match: the file is damaged")]
    Checksum {
        /// The header, the section table, or a section by number and name.
        part: String,
    },
    /// The file's checksums hold but its contents break an invariant of the structure
    /// (an index out of range, a child outside its parent's box, a count that disagrees).
    #[error("malformed: {0}")]
    Malformed(String),
}

impl FileError {
    pub(crate) fn malformed(what: impl Into<String>) -> Self {
        Self::Malformed(what.into())
    }
}

/// Writes `writer`'s file to `path` atomically: into a temporary file beside it, flushed
/// to disk, then renamed over `path`, so that a crash or a full disk never leaves a part
/// of a file under the final name.
pub(crate) fn save(writer: Writer<'_>, path: &Path) -> Result<(), FileError> {
    let io = |source| FileError::Io { path: path.to_owned(), source };
    let name = path
        .file_name()
        .ok_or_else(|| io(std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path names no file")))?;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(name);
    temp_name.push(format!(".{}.tmp", std::process::id()));
    let temp = dir.join(temp_name);
    let written = (|| {
        let file = std::fs::OpenOptions::new().write(true).create_new(true).open(&temp)?;
        let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
        writer.write(&mut out)?;
        out.flush()?;
        out.get_ref().sync_all()?;
        drop(out);
        std::fs::rename(&temp, path)
    })();
    if written.is_err() {
        // Best effort: the error that matters is the write's.
        let _ = std::fs::remove_file(&temp);
    }
    written.map_err(io)
}

/// The bytes of the file at `path`, memory-mapped.
pub(crate) fn map(path: &Path) -> Result<FileBytes, FileError> {
    let io = |source| FileError::Io { path: path.to_owned(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    if len == 0 {
        return Ok(FileBytes::copied(&[]));
    }
    Ok(FileBytes::Mapped(map_file(&file).map_err(io)?))
}

/// Maps `file` read-only.
///
/// Mapping, not reading, is what makes a load cost a check of the bytes rather than a
/// copy of them (`docs/PERFORMANCE.md`, "Saved files").
#[allow(unsafe_code)]
fn map_file(file: &std::fs::File) -> std::io::Result<memmap2::Mmap> {
    // SAFETY: memmap2 requires that the mapped file not change while mapped (a write
    // would change bytes behind `&[u8]`s, a truncation would fault). The map is
    // read-only and private to this process; the loaders check every byte once, and
    // every structure then only reads. A file changed by another process while loaded is
    // outside what any memory map can guard against, and `from_bytes` is there for
    // callers who cannot rule it out.
    unsafe { memmap2::Mmap::map(file) }
}

/// A structure a file holds: written as sections in a fixed order, read back and checked.
pub(crate) trait Stored: Sized + Send {
    /// What the header says the file holds.
    const KIND: FileKind;
    /// Adds the structure's sections.
    fn write_into<'a>(&'a self, w: &mut Writer<'a>);
    /// Reads the sections [`Self::write_into`] wrote, checking everything in them.
    fn read_from(r: &mut Reader) -> Result<Self, FileError>;
}

/// The file of `value` with `user_data` after it (none when empty).
fn writer_of<'a, T: Stored>(value: &'a T, user_data: &'a [u8]) -> Writer<'a> {
    let mut w = Writer::new(T::KIND);
    value.write_into(&mut w);
    if !user_data.is_empty() {
        w.array(Tag::UserData, user_data);
    }
    w
}

/// Reads a `T` and the user data after it from `bytes`. The sections' hashes are checked
/// on one thread while the structure is read and checked on another (with the `parallel`
/// feature): the checks trust nothing, so they may look at bytes whose hash is not known
/// to be right yet, and a wrong hash wins over whatever they found.
fn read_all<T: Stored>(bytes: FileBytes) -> Result<(T, Vec<u8>), FileError> {
    let sections = Sections::new(bytes, T::KIND)?;
    let (hashes, read) = crate::parallel::join(
        || sections.check_hashes(),
        || {
            let mut r = sections.reader();
            let value = T::read_from(&mut r)?;
            let user_data = if r.at_end() { Vec::new() } else { r.vec::<u8>(Tag::UserData)? };
            r.finish()?;
            Ok((value, user_data))
        },
    );
    hashes?;
    read
}

/// Saves `value` (and `user_data`) to `path` atomically.
pub(crate) fn save_as<T: Stored>(value: &T, path: &Path, user_data: &[u8]) -> Result<(), FileError> {
    save(writer_of(value, user_data), path)
}

/// Writes the file of `value` (and `user_data`) to `out`.
pub(crate) fn write_as<T: Stored>(value: &T, out: &mut impl Write, user_data: &[u8]) -> std::io::Result<()> {
    writer_of(value, user_data).write(out)
}

/// The file's bytes for `value` (and `user_data`).
pub(crate) fn bytes_of<T: Stored>(value: &T, user_data: &[u8]) -> Vec<u8> {
    writer_of(value, user_data).finish()
}

/// Maps and reads the file at `path`.
pub(crate) fn load_as<T: Stored>(path: &Path) -> Result<(T, Vec<u8>), FileError> {
    read_all(map(path)?)
}

/// Reads a file's bytes (copied once into aligned memory).
pub(crate) fn from_bytes_as<T: Stored>(bytes: &[u8]) -> Result<(T, Vec<u8>), FileError> {
    read_all(FileBytes::copied(bytes))
}
