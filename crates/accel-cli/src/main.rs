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
mod scene_input;
mod text_files;

use clap::Parser;
use failure::Failure;
use std::process::ExitCode;

fn main() -> ExitCode {
    // One line, never a backtrace, even for a bug; written so that a failing stderr
    // cannot make the hook panic again (which aborts).
    std::panic::set_hook(Box::new(|info| {
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned());
        output::note(&format!("accel: internal error: {}", message.unwrap_or_else(|| "panic".into())));
    }));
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
