//! `accel`: structure statistics, ray tracing, TLAS queries, validation against brute force
//! and obvhs, and pictures, for OBJ and glTF scenes.
//!
//! Exit codes: 0 success, 1 a validation found a difference, 2 bad usage or bad input.

mod budget;
mod camera;
mod cli;
mod commands;
mod failure;
mod output;
mod picture;
mod progress;
mod saved;
mod scene_input;
mod text_files;

use clap::Parser;
use failure::Failure;
use std::process::ExitCode;

/// The last panic's message and place, kept by the panic hook for `main` to report.
static LAST_PANIC: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

fn main() -> ExitCode {
    // A panic is one line, never a backtrace, even for a bug. The hook only records it:
    // a panic contained inside a parser (accel-import returns it as an error) prints
    // nothing, and one that reaches `main` is written once, below, by code that cannot
    // make the hook panic again (which aborts).
    std::panic::set_hook(Box::new(|info| {
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "panic".into());
        let at = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        if let Ok(mut last) = LAST_PANIC.lock() {
            *last = Some(format!("{message}{at}"));
        }
    }));
    match std::panic::catch_unwind(run) {
        Ok(code) => code,
        Err(_) => {
            let message = LAST_PANIC.lock().ok().and_then(|mut m| m.take()).unwrap_or_else(|| "panic".into());
            output::note(&format!("accel: internal error: {message}"));
            ExitCode::from(101)
        }
    }
}

fn run() -> ExitCode {
    let args = match cli::Cli::try_parse() {
        Ok(args) => args,
        Err(e) => {
            // clap prints help and version to stdout with success, usage errors with code 2;
            // `print` reports a closed or full stdout instead of panicking.
            let code = if e.use_stderr() { 2 } else { 0 };
            return match e.print() {
                Ok(()) => ExitCode::from(code),
                Err(io) if io.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::from(output::CLOSED_PIPE),
                Err(_) => ExitCode::from(2),
            };
        }
    };
    match commands::run(args) {
        Ok(code) => code,
        Err(Failure { code, message }) => {
            if !message.is_empty() {
                output::note(&format!("accel: {message}"));
            }
            ExitCode::from(code)
        }
    }
}
