//! Loader errors; each names the file.

use std::path::PathBuf;

/// Why a file could not be loaded. The `Display` form is one line that starts with the
/// file name.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file (or a file it references) could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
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
