//! Contains panics of third-party parsers where they are called: the loader promises never
//! to panic. It changes no global state (no panic hook): the host's own hook still sees
//! the panic (and prints it, if the host prints panics), and the load returns
//! [`ImportError::Panicked`](crate::ImportError::Panicked) with the panic's message.

use std::panic::{AssertUnwindSafe, catch_unwind};

/// Runs `f`, turning a panic into `Err(message)` (one line).
pub(crate) fn catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        message.split_whitespace().collect::<Vec<_>>().join(" ")
    })
}
