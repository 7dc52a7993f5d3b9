//! Loader errors; each names the file.

use crate::limits::format_bytes;
use std::path::PathBuf;

/// Why a file could not be loaded. The `Display` form is one line that starts with the
/// file name.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImportError {
    /// The file (or a file it references) could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The path is not a regular file: a folder, a device such as `/dev/zero`, or a pipe
    /// (which would block, or never end).
    #[error("{}: not a regular file (a folder, device or pipe)", path.display())]
    NotAFile {
        /// The path.
        path: PathBuf,
    },
    /// Loading needs more memory than [`Limits::max_bytes`](crate::Limits::max_bytes)
    /// allows; checked before the memory is allocated.
    #[error("{}: {what} needs {}, over the memory limit of {}", path.display(), format_bytes(*needed), format_bytes(*limit))]
    OverLimit {
        /// The file.
        path: PathBuf,
        /// What needed the memory ("the file", "mesh 2 primitive 0 positions", …).
        what: String,
        /// Bytes it needed.
        needed: u64,
        /// The limit in force.
        limit: u64,
    },
    /// A glTF URI points outside the scene's folder (an absolute path, `..` past the
    /// folder, a symbolic link out of it) or uses a scheme other than `data:`; a scene file
    /// reaches only files inside its own folder and its own `data:` URIs.
    #[error("{}: {what} URI '{uri}' refused: {reason}", path.display())]
    UriRefused {
        /// The glTF file.
        path: PathBuf,
        /// What the URI belongs to ("buffer 0").
        what: String,
        /// The URI as written in the file (shortened when long).
        uri: String,
        /// Why it was refused.
        reason: String,
    },
    /// The extension is none of `.obj`, `.obj.gz`, `.gltf`, `.glb`.
    #[error("{}: unknown scene format (expected .obj, .obj.gz, .gltf or .glb)", path.display())]
    UnknownExtension {
        /// The file.
        path: PathBuf,
    },
    /// The OBJ parser refused the file, or its content is inconsistent.
    #[error("{}: malformed OBJ: {message}", path.display())]
    Obj {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The glTF is malformed: bad container, bad JSON, failed validation, or data that
    /// contradicts itself (accessors past their buffers, indices past the vertices, …).
    #[error("{}: malformed glTF: {message}", path.display())]
    Gltf {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A third-party parser panicked on the file; the panic was contained.
    #[error("{}: malformed file (the parser failed: {message})", path.display())]
    Panicked {
        /// The file.
        path: PathBuf,
        /// The panic message.
        message: String,
    },
}

impl ImportError {
    pub(crate) fn gltf(path: &std::path::Path, message: impl Into<String>) -> Self {
        Self::Gltf { path: path.to_owned(), message: message.into() }
    }

    pub(crate) fn obj(path: &std::path::Path, message: impl Into<String>) -> Self {
        Self::Obj { path: path.to_owned(), message: message.into() }
    }
}
