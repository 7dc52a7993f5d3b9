//! Reading input files: the one way the loaders (and the command line's text formats) read a
//! file. Only regular files are read — a FIFO would block forever, a device like
//! `/dev/zero` would never end — and a file's size is checked against the memory limit
//! before its bytes are read.

use crate::ImportError;
use crate::limits::{Budget, Limits};
use std::io::Read;
use std::path::Path;

/// Reads all of `path`, a regular file of at most `limits.max_bytes` bytes.
///
/// ```
/// use accel_import::{Limits, read_input};
/// let dir = std::env::temp_dir().join("accel-import-doc-read-input");
/// std::fs::create_dir_all(&dir)?;
/// let file = dir.join("rays.txt");
/// std::fs::write(&file, "0 0 0 1 0 0\n")?;
/// assert_eq!(read_input(&file, &Limits::default())?.len(), 12);
/// assert!(read_input(&file, &Limits::default().with_max_bytes(4)).is_err());
/// assert!(read_input(&dir, &Limits::default()).is_err(), "a folder is no input");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn read_input(path: &Path, limits: &Limits) -> Result<Vec<u8>, ImportError> {
    read_charged(path, path, usize::MAX as u64, &mut Budget::new(path, limits), "the file")
}

/// Reads at most `max_len` bytes of the regular file `file`, charging what it reads to
/// `budget` (whose errors name `named`, the scene being loaded).
pub(crate) fn read_charged(
    file: &Path,
    named: &Path,
    max_len: u64,
    budget: &mut Budget,
    what: &str,
) -> Result<Vec<u8>, ImportError> {
    let io = |source: std::io::Error| ImportError::Io { path: file.to_owned(), source };
    // Ask before opening: opening a FIFO for reading waits for a writer. And open without
    // waiting, in case a FIFO took the file's place in between.
    check_regular(file, named)?;
    let handle = open_without_waiting(file).map_err(io)?;
    // And again on what was opened, in case the path changed in between.
    let meta = handle.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(not_regular(file, named));
    }
    let len = meta.len().min(max_len);
    budget.charge(what, len, 1)?;
    let mut bytes = Vec::with_capacity(len as usize);
    // `take`: a file that grows while it is read is still read only to what was charged.
    handle.take(len).read_to_end(&mut bytes).map_err(io)?;
    Ok(bytes)
}

/// Opens `file` for reading; on unix with `O_NONBLOCK`, which makes opening a FIFO
/// return at once instead of waiting for a writer (for a regular file it changes nothing).
fn open_without_waiting(file: &Path) -> std::io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::custom_flags(&mut options, libc::O_NONBLOCK);
    options.open(file)
}

/// Fails unless `file` is a regular file (after following symbolic links).
pub(crate) fn check_regular(file: &Path, named: &Path) -> Result<(), ImportError> {
    let meta = std::fs::metadata(file).map_err(|source| ImportError::Io { path: file.to_owned(), source })?;
    if meta.is_file() { Ok(()) } else { Err(not_regular(file, named)) }
}

fn not_regular(file: &Path, named: &Path) -> ImportError {
    let message = format!("{} is not a regular file (a folder, device or pipe)", file.display());
    if file == named {
        ImportError::NotAFile { path: file.to_owned() }
    } else {
        ImportError::gltf(named, message)
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn devices_fifos_and_folders_are_refused_at_once() {
        let limits = Limits::default();
        for p in ["/dev/zero", "/dev/null", "/"] {
            let err = read_input(Path::new(p), &limits).unwrap_err();
            assert!(matches!(err, ImportError::NotAFile { .. }), "{p}: {err}");
            assert!(err.to_string().starts_with(p), "{err}");
        }
        let dir = std::env::temp_dir().join(format!("accel-import-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("pipe.obj");
        let _ = std::fs::remove_file(&fifo);
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            // Would block forever if it were opened: it is refused before that.
            assert!(matches!(read_input(&fifo, &limits), Err(ImportError::NotAFile { .. })));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
