//! Where the workspace's tests find real scenes by others (OBJ and glTF files, never copied
//! into the repository): the folder `ACCEL_SCENES` names, or else a `shared/scenes` folder
//! beside the workspace. The folder holds `scenes.tsv` (each file with its independently
//! counted triangles) and `malformed/`.
//!
//! Without the folder, tests that need it skip with a message — except under `CI=true`,
//! where a missing folder fails the test, so a green run cannot hide skipped tests.

use std::path::{Path, PathBuf};

/// The scenes folder, or `None` (after a message on stderr) when it is absent outside CI.
///
/// # Panics
///
/// When the folder is absent and `CI` is `true`, or when `ACCEL_SCENES` names a folder
/// without `scenes.tsv`.
pub fn scenes() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("ACCEL_SCENES").map(PathBuf::from) {
        assert!(dir.join("scenes.tsv").is_file(), "ACCEL_SCENES={} holds no scenes.tsv", dir.display());
        return Some(dir);
    }
    // Above the folder the test runs in (cargo runs tests in their package's folder), or
    // above this crate's folder as it was built.
    let here = std::env::current_dir().ok();
    let found = here
        .iter()
        .flat_map(|d| d.ancestors())
        .chain(Path::new(env!("CARGO_MANIFEST_DIR")).ancestors())
        .map(|a| a.join("shared/scenes"))
        .find(|d| d.join("scenes.tsv").is_file());
    if found.is_none() {
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true"),
            "CI=true but no scenes folder: set ACCEL_SCENES (tests would otherwise skip silently)"
        );
        // Best effort: a test's stderr is captured, and shown with --nocapture.
        let _ = std::io::Write::write_all(
            &mut std::io::stderr(),
            b"skipped: no scenes folder (set ACCEL_SCENES to a folder with scenes.tsv)\n",
        );
    }
    found
}
