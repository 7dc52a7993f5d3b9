//! The help window (F1, '?' or the panel's '?' button): every mouse and key binding of
//! the view and the panel's buttons, and what the colours mean. The bindings are listed
//! here once; `app.rs` acts on the same keys ([`keys`]).

use crate::colour::{BLAS_RAMP, NEUTRAL, Ramp, TLAS_RAMP};
use crate::panel::colour_bar;
use crate::{picking, selection};
use egui::{Color32, Key, RichText, Ui};

/// What the keys of one frame ask of the help.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct HelpKeys {
    /// F1 or '?': open the help, or close it.
    pub toggle: bool,
    /// Escape: close it.
    pub close: bool,
}

/// Reads this frame's keys. '?' is a character of a file name while a text field has the
/// keys, so it counts only when none has; F1 and Escape type nothing and always count.
/// (Ctrl+Q, ⌘Q on a Mac, is egui's own: it closes the window.)
pub(crate) fn keys(ctx: &egui::Context) -> HelpKeys {
    let typing = ctx.egui_wants_keyboard_input();
    ctx.input(|i| HelpKeys {
        toggle: i.key_pressed(Key::F1) || (!typing && i.key_pressed(Key::Questionmark)),
        close: i.key_pressed(Key::Escape),
    })
}

/// The bindings of the view and the window: what to press, what it does.
const BINDINGS: [(&str, &str); 12] = [
    ("drag", "orbit the camera around the scene"),
    ("right drag", "pan: move the scene with the mouse (the middle button too)"),
    ("scroll", "zoom in and out"),
    ("click", "cast a ray through that point: its nodes light up, the panel's foot counts them"),
    ("click, outline open", "also select the node under the mouse in the BVH outline"),
    ("F", "fit the view to the node selected in the outline; with none, the default view"),
    ("double click a row", "in the BVH outline: fit the view to that node"),
    ("Home or R", "back to the scene's default view (the panel's Reset view too)"),
    ("drop a file", "open it (OBJ, .obj.gz, glTF, GLB)"),
    ("F1 or ?", "this help; Escape, F1 or ? closes it"),
    ("Ctrl+Q", "close the window"),
    ("Enter", "in the file field: open the file named"),
];

/// The panel's buttons whose names say little of what they do.
const BUTTONS: [(&str, &str); 5] = [
    ("«  »", "hide the panel, show it again (drag its edge to resize it)"),
    ("BVH outline", "the trees node by node, at the window's right: select a node to see it"),
    ("?", "this help"),
    ("Screenshot", "write the window as a PNG, accel-<scene>-<n>.png, to a new file; the panel says where"),
    ("Recent", "the last ten scene files opened; one that has gone is marked (missing)"),
];

/// Shows the help window while `open`; its close button clears `open`.
pub(crate) fn show(ctx: &egui::Context, open: &mut bool) {
    egui::Window::new("Help")
        .open(open)
        .collapsible(false)
        .resizable(false)
        .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
        .show(ctx, |ui| {
            // As tall as the help, or as the window allows: a small window scrolls it
            // rather than cut it off.
            let room = ctx.content_rect().height() - 80.0;
            let room = room.max(100.0);
            // At least `room` tall when it scrolls: else egui keeps a scrolled window short.
            egui::ScrollArea::vertical().max_height(room).min_scrolled_height(room).show(ui, contents);
        });
}

fn contents(ui: &mut Ui) {
    ui.label(RichText::new("Keys and mouse").strong());
    table(ui, "help keys", &BINDINGS);
    ui.add_space(4.0);
    ui.label(RichText::new("Panel buttons").strong());
    table(ui, "help buttons", &BUTTONS);
    ui.separator();
    ui.label(RichText::new("Colours").strong());
    ui.label("BLAS boxes (by depth, leaf size or SAH contribution, as the panel chooses):");
    bar(ui, BLAS_RAMP, "shallow, small, cheap", "deep, large, costly");
    ui.label("TLAS boxes, a ramp of their own:");
    bar(ui, TLAS_RAMP, "shallow, small, cheap", "deep, large, costly");
    swatch(ui, NEUTRAL, "inner nodes, when colouring by leaf size (only leaves have a size)");
    ui.label("A picked ray dims the tree's boxes to 30% and draws those it visited over them:");
    swatch(ui, picking::TLAS_VISITED, "TLAS nodes the ray entered");
    swatch(ui, picking::BLAS_VISITED, "BLAS inner nodes it entered");
    swatch(ui, picking::LEAF_TESTED, "BLAS leaves whose triangles it tested");
    swatch(ui, picking::HIT, "the leaf it hit, the triangle and the hit point");
    swatch(ui, picking::RAY, "the ray");
    ui.label("A node selected in the BVH outline, over the dimmed tree:");
    swatch(ui, selection::SELECTED, "its box");
    swatch(ui, selection::CHILDREN, "its children's boxes");
    swatch(ui, selection::PRIMITIVES, "its triangles (instance boxes, for a TLAS node)");
    ui.label("Heatmap: nodes each pixel's ray visited, from none to the scale's top:");
    bar(ui, Ramp::Heat, "0", "the top (the legend says which)");
    ui.horizontal_wrapped(|ui| {
        ui.colored_label(Color32::from_rgb(255, 110, 110), "red text");
        ui.label("an error (the scene shown stays open);");
        ui.colored_label(Color32::YELLOW, "yellow");
        ui.label("a warning.");
    });
}

/// The panel's colour bar of `ramp`, its end labels under its own ends (the panel's are
/// as wide as the panel, the help is wider).
fn bar(ui: &mut Ui, ramp: Ramp, low: &str, high: &str) {
    ui.vertical(|ui| {
        ui.set_max_width(260.0);
        colour_bar(ui, ramp, low, high);
    });
}

/// A two-column table of `rows`.
fn table(ui: &mut Ui, id: &str, rows: &[(&str, &str)]) {
    egui::Grid::new(id).num_columns(2).striped(true).show(ui, |ui| {
        for (what, does) in rows {
            ui.label(RichText::new(*what).monospace());
            ui.label(*does);
            ui.end_row();
        }
    });
}

/// A square of `rgb` before `text`.
fn swatch(ui: &mut Ui, rgb: [u8; 3], text: &str) {
    ui.horizontal(|ui| {
        let (rect, _) = ui.allocate_exact_size(egui::vec2(14.0, 14.0), egui::Sense::hover());
        ui.painter().rect_filled(rect, 2.0, Color32::from_rgb(rgb[0], rgb[1], rgb[2]));
        ui.label(text);
    });
}
