//! Running the real `accel` binary.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::process::Command;

/// What a run of `accel` printed and returned.
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    /// stdout parsed as the one JSON object `--json` promises.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.stdout)
            .unwrap_or_else(|e| panic!("stdout is not one JSON object ({e}):\n{}", self.stdout))
    }
}

/// Runs `accel` with `args`.
pub fn accel(args: &[&str]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_accel")).args(args).output().expect("the accel binary runs");
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("accel-cli-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Asserts the run failed as bad input: exit 2, one line on stderr naming `file`.
pub fn assert_one_line_error(run: &Run, file: &str) {
    assert_eq!(run.code, 2, "expected exit 2, stderr: {}", run.stderr);
    let lines: Vec<&str> = run.stderr.lines().filter(|l| !l.contains(": warning: ")).collect();
    assert_eq!(lines.len(), 1, "expected one error line, got:\n{}", run.stderr);
    assert!(lines[0].starts_with("accel: "), "{}", lines[0]);
    assert!(lines[0].contains(file), "error does not name {file}: {}", lines[0]);
    assert!(!run.stderr.contains("panicked") && !run.stderr.contains("internal error"), "{}", run.stderr);
}
