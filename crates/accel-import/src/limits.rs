//! The loader's memory limit, and the running total of one load that every size coming
//! from a file is checked against before anything is allocated for it.

use crate::ImportError;
use std::path::Path;

/// How much memory a load may use.
///
/// Every size a file declares or implies — the file itself, a gzip stream's expansion, a
/// glTF's buffers, the vertices and triangles decoded from them — is added up and checked
/// against [`max_bytes`](Self::max_bytes) *before* the memory is allocated, so a small
/// hostile file (a decompression bomb, a glTF accessor that declares 2^40 elements) is an
/// [`ImportError::OverLimit`] in milliseconds, never an aborted process.
///
/// ```
/// use accel_import::Limits;
/// let tight = Limits::default().with_max_bytes(64 << 20);
/// assert_eq!(tight.max_bytes, 64 << 20);
/// assert_eq!(Limits::default().max_bytes, Limits::DEFAULT_MAX_BYTES);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct Limits {
    /// Bytes one load may allocate for file contents and decoded geometry, in all.
    pub max_bytes: u64,
}

impl Limits {
    /// The default limit: 2 GiB, about ten million triangles of OBJ text or glTF buffers.
    pub const DEFAULT_MAX_BYTES: u64 = 2 << 30;

    /// These limits with another [`max_bytes`](Self::max_bytes).
    pub const fn with_max_bytes(mut self, max_bytes: u64) -> Self {
        self.max_bytes = max_bytes;
        self
    }
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_bytes: Self::DEFAULT_MAX_BYTES }
    }
}

/// What one load has spent of its [`Limits`].
pub(crate) struct Budget<'a> {
    path: &'a Path,
    limit: u64,
    used: u64,
}

impl<'a> Budget<'a> {
    /// A fresh budget for loading `path` (which names the file in errors).
    pub(crate) fn new(path: &'a Path, limits: &Limits) -> Self {
        Self { path, limit: limits.max_bytes, used: 0 }
    }

    /// Takes `count × each` bytes for `what` (e.g. "mesh 3 positions"), or fails with an
    /// error that names the file, what needed the memory and the limit.
    pub(crate) fn charge(&mut self, what: &str, count: u64, each: u64) -> Result<(), ImportError> {
        let bytes = count.saturating_mul(each);
        self.check(what, bytes)?;
        self.used += bytes;
        Ok(())
    }

    /// The file the budget is for, which errors name.
    pub(crate) fn path(&self) -> &Path {
        self.path
    }

    /// Fails as [`Self::charge`] would for `bytes` more, without taking them.
    pub(crate) fn check(&self, what: &str, bytes: u64) -> Result<(), ImportError> {
        match self.used.checked_add(bytes) {
            Some(total) if total <= self.limit => Ok(()),
            _ => Err(ImportError::OverLimit {
                path: self.path.to_owned(),
                what: what.to_owned(),
                needed: bytes,
                limit: self.limit,
            }),
        }
    }
}

/// `bytes` for people: "512 B", "3.0 MiB", "2.0 GiB".
pub fn format_bytes(bytes: u64) -> String {
    const UNITS: [&str; 6] = ["KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    if bytes < 1024 {
        return format!("{bytes} B");
    }
    let mut value = bytes as f64 / 1024.0;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    format!("{value:.1} {}", UNITS[unit])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charges_add_up_and_the_first_one_past_the_limit_fails() {
        let path = Path::new("x.obj");
        let mut budget = Budget::new(path, &Limits::default().with_max_bytes(100));
        assert!(budget.charge("a", 10, 6).is_ok());
        assert!(budget.check("b", 40).is_ok() && budget.check("b", 41).is_err());
        let err = budget.charge("mesh 0 positions", 5, 9).unwrap_err().to_string();
        assert_eq!(err, "x.obj: mesh 0 positions needs 45 B, over the memory limit of 100 B");
        // A failed charge takes nothing; products that overflow fail instead of wrapping.
        assert!(budget.charge("huge", u64::MAX, 3).is_err());
        assert!(budget.charge("rest", 40, 1).is_ok());
        assert!(budget.check("more", 1).is_err());
    }

    #[test]
    fn sizes_read_as_people_write_them() {
        assert_eq!(format_bytes(0), "0 B");
        assert_eq!(format_bytes(1023), "1023 B");
        assert_eq!(format_bytes(1536), "1.5 KiB");
        assert_eq!(format_bytes(2 << 30), "2.0 GiB");
        assert_eq!(format_bytes(u64::MAX), "16.0 EiB");
    }
}
