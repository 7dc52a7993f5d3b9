//! Files written whole or not at all: the bytes go into a temporary file in the target's
//! folder, which takes the target's name only once complete and flushed to disk. A
//! failure (a full disk, a crash, a folder that is not there) never leaves a truncated
//! file under the name asked for, and leaves no temporary file behind when it is seen.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The most numbered names [`create_numbered`] tries before it gives up.
const MAX_NUMBERED: u32 = 100_000;

/// Writes `bytes` to `path`, replacing the file there if any. The error names the file
/// and why.
pub(crate) fn replace(path: &Path, bytes: &[u8]) -> Result<(), (PathBuf, String)> {
    let temp = temporary(folder_of(path), bytes)?;
    std::fs::rename(&temp, path).map_err(|e| {
        let _ = std::fs::remove_file(&temp);
        (path.to_owned(), e.to_string())
    })
}

/// Writes `bytes` to a new file in `dir`, `{stem}-{n}.{extension}` with the first `n` from
/// 1 whose name is free, and returns its path. It never replaces a file, not even one made
/// meanwhile by another program: the complete file is hard-linked to its name, which fails
/// if the name is taken (on a file system without hard links, it is renamed to a name
/// that was free just before).
pub(crate) fn create_numbered(
    dir: &Path,
    stem: &str,
    extension: &str,
    bytes: &[u8],
) -> Result<PathBuf, (PathBuf, String)> {
    let temp = temporary(dir, bytes)?;
    let fail = |path: PathBuf, why: String| {
        let _ = std::fs::remove_file(&temp);
        (path, why)
    };
    for n in 1..=MAX_NUMBERED {
        let path = dir.join(format!("{stem}-{n}.{extension}"));
        match std::fs::hard_link(&temp, &path) {
            Ok(()) => {
                let _ = std::fs::remove_file(&temp);
                return Ok(path);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(_) if std::fs::symlink_metadata(&path).is_err() => {
                return match std::fs::rename(&temp, &path) {
                    Ok(()) => Ok(path),
                    Err(e) => Err(fail(path, e.to_string())),
                };
            }
            Err(_) => {}
        }
    }
    Err(fail(dir.to_owned(), format!("{stem}-1 to {stem}-{MAX_NUMBERED} are all taken")))
}

/// The folder a file named `path` goes into.
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    }
}

/// Writes `bytes` into a new hidden file in `dir` (named after this process and a
/// counter, and created only if no file has that name), flushed to disk, and returns its
/// path; on failure nothing is left behind.
fn temporary(dir: &Path, bytes: &[u8]) -> Result<PathBuf, (PathBuf, String)> {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let temp = dir.join(format!(".accel-viewer-{}-{n}.tmp", std::process::id()));
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&temp)
        .map_err(|e| (temp.clone(), e.to_string()))?;
    // Flushed before the rename: else a crash soon after can leave the new name empty.
    if let Err(e) = file.write_all(bytes).and_then(|()| file.sync_all()) {
        drop(file);
        let _ = std::fs::remove_file(&temp);
        return Err((temp, e.to_string()));
    }
    Ok(temp)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn numbered_files_never_replace_one_and_leave_no_temporary_file() {
        let dir = std::env::temp_dir().join(format!("accel-viewer-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("shot-2.png"), "theirs").unwrap();
        assert_eq!(create_numbered(&dir, "shot", "png", b"one").unwrap(), dir.join("shot-1.png"));
        assert_eq!(create_numbered(&dir, "shot", "png", b"three").unwrap(), dir.join("shot-3.png"));
        assert_eq!(std::fs::read(dir.join("shot-2.png")).unwrap(), b"theirs");
        replace(&dir.join("shot-2.png"), b"ours").unwrap();
        assert_eq!(std::fs::read(dir.join("shot-2.png")).unwrap(), b"ours");
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into())
            .collect();
        names.sort();
        assert_eq!(names, ["shot-1.png", "shot-2.png", "shot-3.png"]);
        // A folder that is not there: an error naming it, no panic.
        let (path, _why) = create_numbered(&dir.join("gone"), "shot", "png", b"x").unwrap_err();
        assert!(path.starts_with(dir.join("gone")));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
