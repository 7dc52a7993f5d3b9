//! The one error type of the command line: a message and an exit code.

use std::fmt::Display;
use std::path::Path;

/// A failed command: printed as `accel: <message>`, exits with `code`.
#[derive(Debug)]
pub struct Failure {
    pub code: u8,
    pub message: String,
}

impl Failure {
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
        Self::input(e)
    }
}

impl From<accel_core::BuildError> for Failure {
    fn from(e: accel_core::BuildError) -> Self {
        Self::input(e)
    }
}

pub type Result<T> = std::result::Result<T, Failure>;
