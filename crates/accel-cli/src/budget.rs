//! The command's memory limit (`--max-memory`, `ACCEL_MAX_MEMORY`) and thread limit: every
//! size that comes from a file or a flag — rays, pixels, entities, frames, the scene
//! itself — is charged here before it is allocated, so that an absurd request is one
//! error line in milliseconds, never an aborted process.

use crate::failure::{Failure, Result};
use accel_import::format_bytes;

/// Most worker threads a command starts: beyond any machine's cores, and few enough that
/// starting them takes well under a second.
pub const MAX_THREADS: usize = 1024;

/// How a user raises the memory limit, for error lines.
pub const RAISE_HINT: &str = "raise it with --max-memory SIZE or ACCEL_MAX_MEMORY=SIZE";

/// What a command has spent of its memory limit.
#[derive(Debug)]
pub struct Budget {
    limit: u64,
    used: u64,
}

impl Budget {
    /// A budget of `limit` bytes.
    pub fn new(limit: u64) -> Self {
        Self { limit, used: 0 }
    }

    /// Takes `count × each` bytes for `what` ("--random rays", "the scene's geometry"), or
    /// fails with a line naming what, how much, the limit and how to raise it.
    pub fn spend(&mut self, what: &str, count: usize, each: u64) -> Result<()> {
        let needed = (count as u64).saturating_mul(each);
        match self.used.checked_add(needed).filter(|&total| total <= self.limit) {
            Some(total) => {
                self.used = total;
                Ok(())
            }
            None => Err(Failure::input(format!(
                "{what} need {}, over the memory limit of {} ({} already in use); {RAISE_HINT}",
                format_bytes(needed),
                format_bytes(self.limit),
                format_bytes(self.used)
            ))),
        }
    }

    /// What the importer may still use, as its limits.
    pub fn import_limits(&self) -> accel_import::Limits {
        accel_import::Limits::default().with_max_bytes(self.limit.saturating_sub(self.used))
    }
}

/// Parses a size: bytes, or a number with a binary unit `K`, `M`, `G`, `T` (optionally
/// followed by `iB` or `B`): `4G`, `512MiB`, `1.5g`, `2000000000`.
pub fn parse_size(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let split = t.find(|c: char| c.is_ascii_alphabetic()).unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let shift = match unit.to_ascii_lowercase().as_str() {
        "" | "b" => 0,
        "k" | "kb" | "kib" => 10,
        "m" | "mb" | "mib" => 20,
        "g" | "gb" | "gib" => 30,
        "t" | "tb" | "tib" => 40,
        _ => return Err(format!("'{text}': unknown unit (use K, M, G or T)")),
    };
    let value: f64 = number.trim().parse().map_err(|_| format!("'{text}' is not a size (e.g. 4G, 512M)"))?;
    let bytes = value * (1u64 << shift) as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("'{text}' is not a size between 1 byte and 16 EiB"));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_units() {
        assert_eq!(parse_size("4G"), Ok(4 << 30));
        assert_eq!(parse_size("512MiB"), Ok(512 << 20));
        assert_eq!(parse_size("1.5g"), Ok(3 << 29));
        assert_eq!(parse_size("2000"), Ok(2000));
        assert_eq!(parse_size("64 KB"), Ok(64 << 10));
        for bad in ["", "G", "-1G", "nan", "1e30T", "4X", "0"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn spending_past_the_limit_names_what_and_how_to_raise_it() {
        let mut b = Budget::new(1000);
        b.spend("the scene's geometry", 10, 60).unwrap();
        let e = b.spend("--random rays", 100, 8).unwrap_err();
        assert_eq!(e.code, 2);
        assert_eq!(
            e.message,
            "--random rays need 800 B, over the memory limit of 1000 B (600 B already in use); raise it with --max-memory SIZE or ACCEL_MAX_MEMORY=SIZE"
        );
        assert!(b.spend("overflow", usize::MAX, u64::MAX).is_err());
        assert_eq!(b.import_limits().max_bytes, 400);
    }
}
