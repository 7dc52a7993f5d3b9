//! Everything the command line writes: reports on stdout, notes on stderr, and output
//! files. Nothing here panics on a failed write:
//! - stdout closed early (`accel stats | head -1`) ends the command quietly with exit 141,
//!   as a program stopped by SIGPIPE; any other stdout error is exit 2;
//! - stderr is best effort (if it cannot be written, there is nowhere to say so);
//! - an output file is written to a temporary file beside it and renamed over the final
//!   name only once complete, so a failure or an interruption never leaves a partial file
//!   under that name; it is never one of the command's inputs, and its folder is checked
//!   before the work starts.

use crate::failure::{Failure, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

/// Appends one line to a report (a `String`) that [`print()`] writes at the end:
/// `say!(out, "rays {}", n)`.
macro_rules! say {
    ($out:expr) => {
        $out.push('\n')
    };
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        // Writing to a String cannot fail.
        let _ = writeln!($out, $($arg)*);
    }};
}
pub(crate) use say;

/// Exit code of a command whose stdout was closed by its reader (128 + SIGPIPE).
pub const CLOSED_PIPE: u8 = 141;

/// Writes `text` to stdout and flushes it.
pub fn print(text: &str) -> Result<()> {
    let mut stdout = std::io::stdout().lock();
    stdout.write_all(text.as_bytes()).and_then(|()| stdout.flush()).map_err(|e| match e.kind() {
        std::io::ErrorKind::BrokenPipe => Failure::quiet(CLOSED_PIPE),
        _ => Failure::input(format!("cannot write to stdout: {e}")),
    })
}

/// Writes `value` as the one JSON object `--json` promises.
pub fn print_json(value: &impl serde::Serialize) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| Failure::input(format!("JSON: {e}")))?;
    text.push('\n');
    print(&text)
}

/// A command's report: one value that is both the `--json` object (its serde form) and the
/// text a person reads.
pub trait Report: serde::Serialize {
    /// The report as text.
    fn text(&self) -> String;
}

/// Prints `report` as JSON (`json`) or as text.
pub fn emit(report: &impl Report, json: bool) -> Result<()> {
    if json { print_json(report) } else { print(&report.text()) }
}

/// Writes one line to stderr, ignoring failure.
pub fn note(line: &str) {
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}

/// An output file being written: a temporary file beside `path`, renamed to `path` by
/// [`OutputFile::commit`]; dropped uncommitted, it is removed.
#[derive(Debug)]
pub struct OutputFile {
    path: PathBuf,
    temp: PathBuf,
    file: BufWriter<File>,
    committed: bool,
}

/// Distinguishes the temporary files of one process.
static NEXT_TEMP: AtomicU32 = AtomicU32::new(0);

impl OutputFile {
    /// Starts writing `path`, refusing it when it is one of `inputs` (the same file by any
    /// name) or exists as something other than a regular file (a device, a folder).
    pub fn create(path: &Path, inputs: &[&Path]) -> Result<Self> {
        if let Ok(meta) = std::fs::metadata(path) {
            if !meta.is_file() {
                return Err(Failure::in_file(path, "exists and is not a regular file; outputs are files"));
            }
            if let Some(input) = inputs.iter().find(|i| same_file(path, i)) {
                return Err(Failure::in_file(
                    path,
                    format!("is also an input ({}); write the output elsewhere", input.display()),
                ));
            }
        }
        let name = path.file_name().ok_or_else(|| Failure::in_file(path, "names no file"))?;
        let folder = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let temp = folder.join(format!(
            ".{}.{}-{}.accel-tmp",
            name.to_string_lossy(),
            std::process::id(),
            NEXT_TEMP.fetch_add(1, Ordering::Relaxed)
        ));
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(&temp)
            .map_err(|e| Failure::in_file(path, format!("cannot create the file: {e}")))?;
        Ok(Self { path: path.to_owned(), temp, file: BufWriter::new(file), committed: false })
    }

    /// The final name.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Fails when the final name is one of `files` (by any name): files a command read
    /// after the output was opened, such as a scene's buffer files.
    pub fn check_not_among(&self, files: &[PathBuf]) -> Result<()> {
        match files.iter().find(|f| same_file(&self.path, f)) {
            Some(f) => Err(Failure::in_file(
                &self.path,
                format!("is also an input ({}); write the output elsewhere", f.display()),
            )),
            None => Ok(()),
        }
    }

    /// Where the bytes go until [`Self::commit`].
    pub fn writer(&mut self) -> &mut impl Write {
        &mut self.file
    }

    /// Flushes and syncs the temporary file (so that a full disk shows here, not later),
    /// then renames it to the final name.
    pub fn commit(mut self) -> Result<()> {
        let path = self.path.clone();
        let fail = |e: std::io::Error| Failure::in_file(&path, format!("cannot write: {e}"));
        self.file.flush().map_err(fail)?;
        self.file.get_ref().sync_all().map_err(fail)?;
        std::fs::rename(&self.temp, &self.path).map_err(fail)?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for OutputFile {
    fn drop(&mut self) {
        // Not committed: remove the partial file (the final name was never touched).
        if !self.committed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// True when `a` and `b` name the same existing file (hard links and symbolic links
/// included).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("accel-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_committed_file_appears_whole_and_nothing_else_is_left() {
        let dir = scratch("commit");
        let path = dir.join("out.txt");
        std::fs::write(&path, "old").unwrap();
        let mut out = OutputFile::create(&path, &[]).unwrap();
        out.writer().write_all(b"new contents").unwrap();
        // Until the rename, the old file is untouched.
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        out.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new contents");
        assert_eq!(entries(&dir), ["out.txt"]);
    }

    #[test]
    fn a_failed_or_abandoned_write_leaves_the_final_name_as_it_was() {
        let dir = scratch("abandon");
        let path = dir.join("out.png");
        let mut out = OutputFile::create(&path, &[]).unwrap();
        out.writer().write_all(b"half").unwrap();
        drop(out);
        assert_eq!(entries(&dir), Vec::<String>::new());
        std::fs::write(&path, "kept").unwrap();
        drop(OutputFile::create(&path, &[]).unwrap());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "kept");
        assert_eq!(entries(&dir), ["out.png"]);
    }

    #[test]
    fn inputs_devices_and_missing_folders_are_refused_before_any_work() {
        let dir = scratch("refuse");
        let input = dir.join("scene.obj");
        std::fs::write(&input, "v 0 0 0\n").unwrap();
        let e = OutputFile::create(&input, &[&input]).unwrap_err();
        assert!(e.message.contains("is also an input"), "{}", e.message);
        #[cfg(unix)]
        {
            let link = dir.join("link.obj");
            std::os::unix::fs::symlink(&input, &link).unwrap();
            assert!(OutputFile::create(&link, &[&input]).is_err(), "the same file by another name");
            assert!(
                OutputFile::create(Path::new("/dev/full"), &[])
                    .unwrap_err()
                    .message
                    .contains("not a regular file")
            );
        }
        assert!(OutputFile::create(&dir.join("no/such/folder/x.png"), &[]).is_err());
        assert!(OutputFile::create(&dir, &[]).is_err(), "a folder");
        assert_eq!(std::fs::read_to_string(&input).unwrap(), "v 0 0 0\n");
    }
}
