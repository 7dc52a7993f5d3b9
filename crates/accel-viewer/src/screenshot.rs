//! The panel's screenshot button: the window's next frame, as the integration rendered it
//! (eframe in the window, egui_kittest in the tests), written as a PNG by the same code as
//! `--screenshot` ([`crate::headless::write_new_png`]) to a new numbered file.
//!
//! The integration hands the picture over through a callback, a frame or more after it
//! was asked for (once the GPU has drawn it); the app collects it in a later frame, so the
//! file is written, and the panel says where, without the app waiting on the GPU.

use crate::headless;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};

/// Screenshots asked for and not yet written, and where they go.
#[derive(Debug)]
pub(crate) struct Screenshots {
    /// The folder written to; `None`: the current directory.
    dir: Option<PathBuf>,
    /// Screenshots the panel asked for since the last frame.
    asked: usize,
    sender: Sender<Arc<egui::ColorImage>>,
    receiver: Receiver<Arc<egui::ColorImage>>,
}

impl Screenshots {
    /// Screenshots into `dir` (`None`: the current directory).
    pub(crate) fn new(dir: Option<PathBuf>) -> Self {
        let (sender, receiver) = channel();
        Self { dir, asked: 0, sender, receiver }
    }

    /// Notes a press of the button; the picture is asked for at the start of the next
    /// frame ([`Self::pump`]), the one that shows the press's outcome.
    pub(crate) fn ask(&mut self) {
        self.asked += 1;
    }

    /// Asks for the pictures the button asked for, then writes those that have arrived
    /// ([`Self::write_arrived`]) under the name of `scene`.
    pub(crate) fn pump(
        &mut self,
        ctx: &egui::Context,
        scene: Option<&str>,
    ) -> Option<Result<PathBuf, String>> {
        for _ in 0..std::mem::take(&mut self.asked) {
            self.request(ctx);
        }
        self.write_arrived(scene)
    }

    /// Asks the integration for a picture of the window as it draws this frame; it
    /// arrives in a later frame.
    fn request(&self, ctx: &egui::Context) {
        let sender = self.sender.clone();
        let wake = ctx.clone();
        ctx.request_screenshot(move |image| {
            // The app may have gone meanwhile: then there is nobody to write it.
            if sender.send(image).is_ok() {
                wake.request_repaint();
            }
        });
    }

    /// Writes the pictures that have arrived, each to a new `accel-<scene>-<n>.png`;
    /// returns where the last one went or why it could not be written, `None` if none
    /// arrived.
    fn write_arrived(&self, scene: Option<&str>) -> Option<Result<PathBuf, String>> {
        let mut outcome = None;
        while let Ok(image) = self.receiver.try_recv() {
            outcome = Some(self.write(&image, scene));
        }
        outcome
    }

    fn write(&self, image: &egui::ColorImage, scene: Option<&str>) -> Result<PathBuf, String> {
        let dir = match &self.dir {
            Some(dir) => dir.clone(),
            None => std::env::current_dir()
                .map_err(|e| format!("screenshot not written: no current directory: {e}"))?,
        };
        let [w, h] = image.size;
        let size = [u32::try_from(w).unwrap_or(u32::MAX), u32::try_from(h).unwrap_or(u32::MAX)];
        // Opaque, as `--screenshot`'s are: the window has no transparent parts to keep.
        let rgba: Vec<u8> = image.pixels.iter().flat_map(|c| [c.r(), c.g(), c.b(), 255]).collect();
        let stem = format!("accel-{}", file_stem(scene.unwrap_or("viewer")));
        headless::write_new_png(&dir, &stem, &rgba, size).map_err(|e| format!("screenshot not written: {e}"))
    }
}

/// A scene's file name as part of a file name: without its extension (both of `.obj.gz`),
/// anything but letters, digits, '-', '_' and '.' made '_' (a name from a file may hold a
/// character the folder written to does not allow), at most 64 characters.
fn file_stem(name: &str) -> String {
    let mut stem = Path::new(name).file_stem().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    if name.to_ascii_lowercase().ends_with(".gz")
        && let Some(inner) = Path::new(&stem).file_stem()
    {
        stem = inner.to_string_lossy().into_owned();
    }
    let stem: String = stem
        .chars()
        .map(|c| if c.is_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .take(64)
        .collect();
    if stem.is_empty() || stem.starts_with('.') { format!("scene{stem}") } else { stem }
}

#[cfg(test)]
mod tests {
    use super::file_stem;

    #[test]
    fn scene_names_make_tame_file_names() {
        assert_eq!(file_stem("demo.glb"), "demo");
        assert_eq!(file_stem("kitchen.obj.gz"), "kitchen");
        assert_eq!(file_stem("my scene: v2.gltf"), "my_scene__v2");
        assert_eq!(file_stem(".obj"), "scene.obj");
        assert_eq!(file_stem(""), "scene");
        assert_eq!(file_stem(&"x".repeat(300)).len(), 64);
    }
}
