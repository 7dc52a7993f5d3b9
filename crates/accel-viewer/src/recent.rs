//! The scene files opened last, newest first, kept in a small text file so that the next
//! viewer offers them again (the panel's Recent menu).
//!
//! The file lives in the folder the start-up names ([`crate::Startup::state_dir`]); without
//! one the list is kept in memory only, which is what the tests and headless frames get, so
//! that they never write into the user's own settings. The file is one absolute path a
//! line under a header line; it is rewritten whole (a temporary file renamed over it), so a
//! crash never leaves half a list, and a damaged or foreign file is read as far as it
//! makes sense and never fails the start.

use std::path::{Path, PathBuf};

/// Scene files remembered at most.
pub const MAX_RECENT: usize = 10;

/// The list file's name inside the state folder.
pub const RECENT_FILE: &str = "recent-files.txt";

/// The first line of the list file: what it is, so a person who finds it knows.
const HEADER: &str = "# accel-viewer: recently opened scene files, newest first";

/// The longest list file read: ten paths are far below it, and a huge file there is not one
/// of ours.
const MAX_FILE_BYTES: u64 = 1 << 20;

/// The recently opened scene files, and where they are kept.
#[derive(Debug, Default)]
pub struct RecentFiles {
    paths: Vec<PathBuf>,
    /// The list file; `None`: memory only.
    store: Option<PathBuf>,
    /// Why the list could not be written last time it changed, if it could not.
    save_error: Option<String>,
}

impl RecentFiles {
    /// The list kept in `state_dir` (read from its file when there is one), or a list in
    /// memory only. A missing, unreadable or damaged file is an empty list, or what of it
    /// reads as paths: the viewer starts whatever the file holds.
    pub fn load(state_dir: Option<&Path>) -> Self {
        let store = state_dir.map(|dir| dir.join(RECENT_FILE));
        let mut paths = Vec::new();
        if let Some(text) = store.as_deref().and_then(read_small) {
            for line in text.lines() {
                let line = line.trim_end_matches('\r');
                if line.is_empty() || line.starts_with('#') {
                    continue;
                }
                let path = PathBuf::from(line);
                // Only absolute paths mean the same file from wherever the next viewer runs.
                if path.is_absolute() && !paths.contains(&path) && paths.len() < MAX_RECENT {
                    paths.push(path);
                }
            }
        }
        Self { paths, store, save_error: None }
    }

    /// The files, newest first.
    pub fn paths(&self) -> &[PathBuf] {
        &self.paths
    }

    /// Why the list could not be saved when it last changed (it is still kept in memory).
    pub fn save_error(&self) -> Option<&str> {
        self.save_error.as_deref()
    }

    /// Puts `path` first (made absolute, so that it still names the file after the current
    /// directory changes), drops its older entry and the oldest beyond [`MAX_RECENT`], and
    /// saves the list.
    pub fn record(&mut self, path: &Path) {
        let path = absolute(path);
        self.paths.retain(|p| *p != path);
        self.paths.insert(0, path);
        self.paths.truncate(MAX_RECENT);
        self.save();
    }

    /// Forgets `path` (a file that failed to open), saving the list if it changed.
    pub fn remove(&mut self, path: &Path) {
        let path = absolute(path);
        let before = self.paths.len();
        self.paths.retain(|p| *p != path);
        if self.paths.len() != before {
            self.save();
        }
    }

    /// Writes the list whole: a temporary file beside it, renamed over it.
    fn save(&mut self) {
        let Some(store) = &self.store else { return };
        let mut text = format!("{HEADER}\n");
        // A path that is not UTF-8, or holds a line break, cannot be one line of the file:
        // it stays in this viewer's menu and is not handed on.
        for path in &self.paths {
            if let Some(s) = path.to_str().filter(|s| !s.contains(['\n', '\r'])) {
                text.push_str(s);
                text.push('\n');
            }
        }
        self.save_error = write_whole(store, text.as_bytes()).err();
    }
}

/// The panel's Recent menu: one entry per file, newest first, named by the file (and its
/// folder where two share a name), marked "(missing)" once the file has gone; returns the
/// file chosen. Opening a missing one fails with the usual error line and drops it.
pub(crate) fn menu(recent: &RecentFiles, ui: &mut egui::Ui) -> Option<PathBuf> {
    let mut chosen = None;
    let menu = ui.menu_button("Recent", |ui| {
        if recent.paths.is_empty() {
            ui.label(egui::RichText::new("no scene file opened yet").weak())
                .on_hover_text("files opened from the field, a drop or the command line are listed here");
        }
        for path in &recent.paths {
            let name = entry_name(path, &recent.paths);
            // Looked at only while the menu is open: ten file checks, not one a frame.
            let text = if path.is_file() {
                egui::RichText::new(name)
            } else {
                egui::RichText::new(format!("{name} (missing)")).weak().strikethrough()
            };
            if ui.button(text).on_hover_text(path.display().to_string()).clicked() {
                chosen = Some(path.clone());
            }
        }
        if let Some(e) = recent.save_error() {
            ui.colored_label(egui::Color32::YELLOW, "not kept for the next run")
                .on_hover_text(format!("the list could not be saved: {e}"));
        }
    });
    menu.response.on_hover_text("the scene files opened last, newest first: choose one to open it");
    chosen
}

/// The menu's name of `path`: its file name, with its folder's name after it when another
/// of `all` has the same file name.
fn entry_name(path: &Path, all: &[PathBuf]) -> String {
    let name = |p: &Path| {
        p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned())
    };
    let own = name(path);
    let shared = all.iter().filter(|p| name(p) == own).count() > 1;
    match path.parent().and_then(|d| d.file_name()) {
        Some(folder) if shared => format!("{own} ({})", folder.to_string_lossy()),
        _ => own,
    }
}

/// `path` made absolute against the current directory (without resolving links: the name
/// the user gave stays the one shown); unchanged if there is no current directory.
fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_owned())
}

/// The file's text, if it is there, small and UTF-8.
fn read_small(path: &Path) -> Option<String> {
    let meta = std::fs::metadata(path).ok()?;
    if !meta.is_file() || meta.len() > MAX_FILE_BYTES {
        return None;
    }
    std::fs::read_to_string(path).ok()
}

/// Writes `bytes` to `path` whole or not at all, creating its folder.
fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), String> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    crate::files::replace(path, bytes).map_err(|(path, why)| format!("{}: {why}", path.display()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("accel-viewer-recent-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn without_a_folder_nothing_is_written() {
        let mut recent = RecentFiles::load(None);
        recent.record(Path::new("/a.obj"));
        assert_eq!(recent.paths(), [PathBuf::from("/a.obj")]);
        assert!(recent.save_error().is_none());
    }

    #[test]
    fn a_damaged_file_reads_as_what_makes_sense() {
        let dir = temp("damaged");
        std::fs::create_dir_all(&dir).unwrap();
        let lines: Vec<String> = (0..15).map(|k| format!("/s{k}.obj")).collect();
        let text = format!("garbage\n\n# note\nrelative.obj\n/s1.obj\n{}\n", lines.join("\r\n"));
        std::fs::write(dir.join(RECENT_FILE), text).unwrap();
        let recent = RecentFiles::load(Some(&dir));
        // Relative paths and comments skipped, the repeated /s1.obj once, ten at most.
        let expected: Vec<PathBuf> =
            [1, 0, 2, 3, 4, 5, 6, 7, 8, 9].iter().map(|k| PathBuf::from(format!("/s{k}.obj"))).collect();
        assert_eq!(recent.paths(), expected);
        // Not UTF-8: an empty list, not a failed start.
        std::fs::write(dir.join(RECENT_FILE), [0xff, 0xfe, b'\n']).unwrap();
        assert!(RecentFiles::load(Some(&dir)).paths().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_folder_that_cannot_be_made_is_an_error_kept_not_a_failure() {
        let dir = temp("blocked");
        std::fs::create_dir_all(&dir).unwrap();
        // A file where the folder would go.
        std::fs::write(dir.join("state"), "").unwrap();
        let mut recent = RecentFiles::load(Some(&dir.join("state")));
        recent.record(Path::new("/a.obj"));
        assert_eq!(recent.paths(), [PathBuf::from("/a.obj")]);
        assert!(recent.save_error().is_some());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
