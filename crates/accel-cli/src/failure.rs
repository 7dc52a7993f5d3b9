//! The one error type of the command line: a message and an exit code.

use std::fmt::Display;
use std::path::Path;

/// A failed command: printed as `accel: <message>` (nothing when the message is empty),
/// exits with `code`.
#[derive(Debug)]
pub struct Failure {
    pub code: u8,
    pub message: String,
}

impl Failure {
    /// Ends the command with `code` and no message (stdout closed by its reader).
    pub fn quiet(code: u8) -> Self {
        Self { code, message: String::new() }
    }

    /// Bad usage or bad input: exit code 2.
    pub fn input(message: impl Display) -> Self {
        Self { code: 2, message: message.to_string() }
    }

    /// Bad input in a named file: exit code 2, the message starts with the file name.
    pub fn in_file(path: &Path, message: impl Display) -> Self {
        Self::input(format!("{}: {message}", path.display()))
    }
}

impl From<accel_import::ImportError> for Failure {
    fn from(e: accel_import::ImportError) -> Self {
        match e {
            accel_import::ImportError::OverLimit { .. } => {
                Self::input(format!("{e}; {}", crate::budget::RAISE_HINT))
            }
            e => Self::input(e),
        }
    }
}

impl From<accel_core::BuildError> for Failure {
    fn from(e: accel_core::BuildError) -> Self {
        Self::input(e)
    }
}

pub type Result<T> = std::result::Result<T, Failure>;
