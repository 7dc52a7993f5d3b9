//! The side panel: the scene and its file field, the builder, the structure figures, the
//! box controls with their legend, the heatmap's scale; and, pinned below them, the picked
//! ray.
//!
//! The panel knows nothing of the app: it draws the state it is lent ([`Panel`]), edits
//! the view options, the builder choice and the file field in place, and hands back what
//! only the app can do ([`PanelAction`]), which `app.rs` applies after the panel.

use crate::boxes::{BoxSets, LegendRanges};
use crate::colour::{BLAS_RAMP, Ramp, TLAS_RAMP};
use crate::document::{Document, TreeFigures};
use crate::gpu::GpuView;
use crate::heatmap::Heatmap;
use crate::options::{
    BoxLayer, BuilderChoice, ColourBy, DepthRange, GpuLook, HeatScale, SplitChoice, ViewMode, ViewOptions,
};
use crate::picking::{self, Pick};
use crate::recent::{self, RecentFiles};
use accel_core::BuildParams;
use egui::{Color32, RichText, Ui};
use std::path::PathBuf;

/// What the panel shows, and the parts of the state it edits, for one frame.
pub(crate) struct Panel<'a> {
    /// The open scene.
    pub document: Option<&'a Document>,
    /// The last error.
    pub error: Option<&'a str>,
    /// The last warning.
    pub warning: Option<&'a str>,
    /// The last notice (where a screenshot went).
    pub notice: Option<&'a str>,
    /// The scene files opened last.
    pub recent: &'a RecentFiles,
    /// The open scene's boxes.
    pub boxes: Option<&'a BoxSets>,
    /// The heatmap on screen, with the node count its top colour stands for.
    pub heatmap: Option<(&'a Heatmap, u32)>,
    /// The GPU ray traced view.
    pub gpu: &'a GpuView,
    /// Boxes drawn in the last frame.
    pub drawn_boxes: u32,
    /// Smoothed seconds a frame takes to build and draw (0 before the first frame).
    pub frame_seconds: f64,
    /// Show build, trace and frame times.
    pub show_timings: bool,
    /// Whether the BVH outline is shown.
    pub outline_open: bool,
    /// The file field.
    pub path_field: &'a mut String,
    /// What the view shows.
    pub options: &'a mut ViewOptions,
    /// The builder choice (the app applies it when it differs from the document's).
    pub builder: &'a mut BuilderChoice,
}

/// What the panel asks the app to do.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum PanelAction {
    /// Open a scene file (`None`: the demo scene).
    Open(Option<PathBuf>),
    /// Forget the picked ray.
    ClearPick,
    /// Return the camera to the scene's default view.
    ResetView,
    /// Hide the side panel, or show it again.
    TogglePanel,
    /// Open the help window, or close it.
    ToggleHelp,
    /// Write the window as a PNG.
    Screenshot,
    /// Show the BVH outline, or hide it.
    ToggleOutline,
}

/// Shows the panel's sections; returns what was asked of the app, in the order asked.
pub(crate) fn show(mut panel: Panel<'_>, ui: &mut Ui) -> Vec<PanelAction> {
    let mut actions = Vec::new();
    ui.horizontal(|ui| {
        ui.heading("accel viewer");
        ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
            if ui.button("«").on_hover_text("hide the panel (drag its edge to resize it)").clicked() {
                actions.push(PanelAction::TogglePanel);
            }
            if ui.button("?").on_hover_text("help: the keys, the mouse and the colours (F1 or ?)").clicked() {
                actions.push(PanelAction::ToggleHelp);
            }
        });
    });
    // The tools, a row of their own under the title (never scrolled away: the outline is a
    // view to keep open).
    ui.horizontal(|ui| {
        if ui
            .selectable_label(panel.outline_open, "BVH outline")
            .on_hover_text(
                "show the trees node by node at the window's right: select a node to see its box, \
                 children and primitives; a click in the view selects the node under the mouse",
            )
            .clicked()
        {
            actions.push(PanelAction::ToggleOutline);
        }
        if ui
            .button("Screenshot")
            .on_hover_text("screenshot: write the window as a new PNG, accel-<scene>-<n>.png")
            .clicked()
        {
            actions.push(PanelAction::Screenshot);
        }
    });
    scene_section(&mut panel, ui, &mut actions);
    ui.separator();
    builder_section(&mut panel, ui);
    ui.separator();
    figures_section(&panel, ui);
    ui.separator();
    boxes_section(&mut panel, ui);
    ui.separator();
    mode_section(&mut panel, ui, &mut actions);
    ui.separator();
    ui.label(
        RichText::new(
            "drag: orbit · right drag: pan · scroll: zoom · Home or R: reset the view · F: frame the \
             selected node (none: reset) · click: cast a ray (outline open: and select its node)",
        )
        .weak()
        .small(),
    )
    .on_hover_text("what the mouse and the keys do in the view");
    actions
}

/// Shows `add` in a band `rows` text rows high whatever it holds, cut to the band: the
/// controls below stay put as a summary or a message comes, goes or changes length (the
/// tooltips hold the whole text).
fn fixed_rows(ui: &mut Ui, rows: usize, add: impl FnOnce(&mut Ui)) {
    let row = ui.text_style_height(&egui::TextStyle::Body);
    let height = rows as f32 * row + (rows.saturating_sub(1)) as f32 * ui.spacing().item_spacing.y;
    let (rect, _) = ui.allocate_exact_size(egui::vec2(ui.available_width(), height), egui::Sense::hover());
    let mut band =
        ui.new_child(egui::UiBuilder::new().max_rect(rect).layout(egui::Layout::top_down(egui::Align::Min)));
    band.set_clip_rect(rect.intersect(ui.clip_rect()));
    add(&mut band);
}

fn scene_section(p: &mut Panel<'_>, ui: &mut Ui, actions: &mut Vec<PanelAction>) {
    fixed_rows(ui, 2, |ui| summary(p, ui));
    open_row(p, ui, actions);
    fixed_rows(ui, 2, |ui| {
        // At most one at a time: an open that fails clears the warning, and one that warns
        // clears the error.
        if let Some(e) = p.error {
            ui.add(egui::Label::new(RichText::new(e).color(Color32::from_rgb(255, 110, 110))).wrap())
                .on_hover_text(format!("{e}\n\nThe scene shown stayed open."));
        } else if let Some(w) = p.warning {
            ui.add(egui::Label::new(RichText::new(w).color(Color32::YELLOW)).wrap())
                .on_hover_text(format!("{w}\n\nThe file had nothing to show; the scene shown stayed open."));
        } else if let Some(n) = p.notice {
            ui.add(egui::Label::new(RichText::new(n).color(Color32::from_rgb(140, 210, 140))).wrap())
                .on_hover_text(n);
        }
    });
}

/// The open scene's name and counts, one row each.
fn summary(p: &Panel<'_>, ui: &mut Ui) {
    if let Some(doc) = p.document {
        ui.add(egui::Label::new(RichText::new(doc.name()).strong()).truncate())
            .on_hover_text(doc.path.display().to_string());
        let counts = format!(
            "{} · {} · {} ({} instanced)",
            counted(doc.data.meshes.len(), "mesh", "meshes"),
            counted(doc.data.instances.len(), "instance", "instances"),
            counted(doc.data.mesh_triangle_count(), "triangle", "triangles"),
            doc.data.instanced_triangle_count()
        );
        ui.add(egui::Label::new(counts).truncate()).on_hover_text(
            "meshes in the file, instances of them in the scene, triangles over the meshes and over \
             every instance",
        );
    }
}

/// The file field with its Open and Demo buttons.
fn open_row(p: &mut Panel<'_>, ui: &mut Ui, actions: &mut Vec<PanelAction>) {
    let mut open = None;
    ui.horizontal_wrapped(|ui| {
        let field = egui::TextEdit::singleline(&mut *p.path_field)
            .hint_text("scene file (.obj, .gltf, .glb)")
            // Room left on its row for Open, Demo and Recent at the panel's usual width.
            .desired_width((ui.available_width() - 205.0).clamp(100.0, 180.0));
        let response = ui
            .add(field)
            .on_hover_text("a scene file to open: Enter or Open opens it (or drop a file on the window)");
        let entered = response.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if ui.button("Open").on_hover_text("open the file named in the field").clicked() || entered {
            open = Some(Some(PathBuf::from(p.path_field.trim())));
        }
        if ui.button("Demo").on_hover_text("open the bundled demo scene").clicked() {
            open = Some(None);
        }
        if let Some(path) = recent::menu(p.recent, ui) {
            open = Some(Some(path));
        }
    });
    if let Some(path) = open {
        actions.push(PanelAction::Open(path));
    }
}

/// `n` and the noun in its number: "1 mesh", "2 meshes".
fn counted(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

fn builder_section(p: &mut Panel<'_>, ui: &mut Ui) {
    let builder = &mut *p.builder;
    ui.label(RichText::new("Builder (TLAS and BLAS)").strong())
        .on_hover_text("how the trees are built; a change rebuilds the scene");
    ui.horizontal_wrapped(|ui| {
        ui.radio_value(&mut builder.split, SplitChoice::Median, "median").on_hover_text(
            "split each node at the median of its primitives along its longest axis: a fast build",
        );
        ui.radio_value(&mut builder.split, SplitChoice::Sah, "binned SAH").on_hover_text(
            "split each node where the surface area heuristic, over binned centres, is lowest: cheaper trees",
        );
        ui.radio_value(&mut builder.split, SplitChoice::Spatial, "spatial").on_hover_text(
            "binned SAH that may also cut space, putting a triangle that straddles the cut in both halves: \
             cheaper trees where large and small triangles overlap, for a slower build",
        );
    });
    ui.add_enabled(
        builder.split != SplitChoice::Median,
        egui::Slider::new(&mut builder.bins, BuildParams::MIN_BINS..=BuildParams::MAX_BINS).text("bins"),
    )
    .on_hover_text("SAH candidate splits per axis: more bins, better splits, a slower build");
    ui.add(
        egui::Slider::new(&mut builder.max_leaf_size, 1..=BuildParams::MAX_LEAF_SIZE).text("max leaf size"),
    )
    .on_hover_text(
        "the most triangles a BLAS leaf holds; a BLAS makes every subtree of up to 8 triangles one \
         leaf (the leaves its rays test together), so only a larger value changes it. The TLAS's \
         leaves hold one instance each",
    );
    ui.checkbox(&mut builder.reinsertion, "reinsertion (cheaper tree, slower build)")
        .on_hover_text("after the build, move subtrees to where they lower the SAH cost");
}

fn figures_section(p: &Panel<'_>, ui: &mut Ui) {
    let Some(doc) = p.document else { return };
    ui.label(RichText::new("Structure").strong()).on_hover_text("the figures of the trees shown");
    let built = if p.show_timings {
        format!(
            "{} · built in {:.1} ms (loaded in {:.1} ms)",
            doc.builder.describe(),
            doc.build_seconds * 1e3,
            doc.load_seconds * 1e3
        )
    } else {
        doc.builder.describe()
    };
    ui.label(built).on_hover_text("the builder that built the trees shown");
    excluded_note(doc, ui);
    egui::Grid::new("figures").striped(true).show(ui, |ui| {
        ui.label("");
        ui.label("TLAS").on_hover_text("the top-level tree, over the instances");
        ui.label("BLAS (all meshes)").on_hover_text("the bottom-level trees, one per mesh, summed");
        ui.end_row();
        // The row's tooltip goes on its name and on both figures: whichever is hovered.
        let row = |ui: &mut Ui, name: &str, hint: &str, f: &dyn Fn(&TreeFigures) -> String| {
            ui.label(name).on_hover_text(hint);
            ui.label(f(&doc.tlas)).on_hover_text(hint);
            ui.label(f(&doc.blas)).on_hover_text(hint);
            ui.end_row();
        };
        row(ui, "trees", "TLAS: the one tree over the instances; BLAS: one tree per mesh", &|t| {
            t.trees.to_string()
        });
        row(ui, "nodes", "nodes in the trees, inner nodes and leaves", &|t| t.nodes.to_string());
        row(ui, "leaves", "leaf nodes, which hold the primitives", &|t| t.leaves.to_string());
        row(
            ui,
            "primitives",
            "TLAS: instances in the tree; BLAS: triangles in the trees (unusable ones are left out)",
            &|t| t.primitives.to_string(),
        );
        row(ui, "depth", "the deepest leaf, the root being depth 0", &|t| t.max_depth.to_string());
        row(
            ui,
            "SAH cost",
            "the surface area heuristic's cost of a ray through the tree (lower is cheaper); BLAS: \
             weighted by triangles",
            &|t| format!("{:.2}", t.sah_cost),
        );
        row(
            ui,
            "bytes",
            "memory the structures take (BLAS: the tree, its wide view and the triangles its walks read)",
            &|t| format!("{:.1} KiB", t.bytes as f64 / 1024.0),
        );
    });
}

/// Says why the trees hold fewer primitives than the scene has triangles (or instances),
/// where they do: without it the figures look like a miscount.
fn excluded_note(doc: &Document, ui: &mut Ui) {
    let notes = [
        (
            doc.blas.excluded,
            "triangle",
            "triangles",
            "of the BLASes: degenerate (no area), NaN or out of range",
        ),
        (doc.tlas.excluded, "instance", "instances", "of the TLAS: their boxes are not valid"),
    ];
    for (n, one, many, why) in notes {
        if n > 0 {
            ui.colored_label(Color32::YELLOW, format!("{} left out {why}", counted(n, one, many)))
                .on_hover_text(
                    "primitives a tree cannot use are left out of its build and never hit; the \
                     primitives row counts the rest",
                );
        }
    }
}

fn boxes_section(p: &mut Panel<'_>, ui: &mut Ui) {
    let options = &mut *p.options;
    ui.label(RichText::new("Boxes").strong()).on_hover_text("the tree's bounding boxes drawn over the scene");
    ui.horizontal_wrapped(|ui| {
        for layer in BoxLayer::ALL {
            ui.radio_value(&mut options.layer, layer, layer.label()).on_hover_text(layer.hint());
        }
    });
    ui.horizontal_wrapped(|ui| {
        ui.label("colour by").on_hover_text("what the boxes' colours say");
        for by in ColourBy::ALL {
            ui.radio_value(&mut options.colour_by, by, by.label()).on_hover_text(by.hint());
        }
    });
    let deepest = p.boxes.map_or(0, |boxes| boxes.max_depth(options.layer));
    let DepthRange { mut first, mut last } = options.depth;
    first = first.min(deepest);
    last = last.min(deepest);
    let from = ui
        .add(egui::Slider::new(&mut first, 0..=deepest).text("depth from"))
        .on_hover_text("the shallowest depth drawn (0: the root)");
    let to = ui
        .add(egui::Slider::new(&mut last, 0..=deepest).text("depth to"))
        .on_hover_text("the deepest depth drawn (the right end: every depth, whatever the tree)");
    if from.changed() || to.changed() {
        // Moving one end past the other drags the other along.
        if from.changed() && first > last {
            last = first;
        }
        if to.changed() && last < first {
            first = last;
        }
        options.depth = DepthRange { first, last: if last == deepest { u32::MAX } else { last } };
    }
    ui.horizontal_wrapped(|ui| {
        ui.checkbox(&mut options.leaves_only, "leaves only")
            .on_hover_text("draw only the leaves' boxes, not the inner nodes'");
        ui.checkbox(&mut options.xray, "through geometry").on_hover_text(
            "draw the boxes over the triangles (off: the triangles hide the boxes behind them)",
        );
    });
    ui.label(format!("boxes drawn: {}", p.drawn_boxes))
        .on_hover_text("boxes the last frame drew (fewer, the shallow ones, while the camera moves)");
    if let Some(boxes) = p.boxes {
        if let Some(doc) = p.document
            && boxes.blas_instances_shown < doc.data.instances.len()
        {
            ui.colored_label(
                Color32::YELLOW,
                format!(
                    "BLAS boxes of {} of {} instances (box budget)",
                    boxes.blas_instances_shown,
                    doc.data.instances.len()
                ),
            )
            .on_hover_text(
                "so many boxes would stall the view: the other instances' BLAS boxes are left out",
            );
        }
        let layers = [
            (
                options.layer.shows_tlas(),
                "TLAS",
                TLAS_RAMP,
                boxes.tlas_legend,
                [&boxes.tlas, &boxes.tlas_leaves],
            ),
            (
                options.layer.shows_blas(),
                "BLAS",
                BLAS_RAMP,
                boxes.blas_legend,
                [&boxes.blas, &boxes.blas_leaves],
            ),
        ];
        for (shown, name, ramp, legend, [all, leaves]) in layers {
            if shown {
                // The depths the ramp spans, as the view stretches it (app.rs, `box_draws`).
                let segment = if options.leaves_only { leaves } else { all };
                let depths = options.depth.clamped(segment.max_depth());
                box_legend(ui, name, ramp, options.colour_by, &legend, depths);
            }
        }
    }
}

/// The colour bar of `ramp` with its two ends.
pub(crate) fn colour_bar(ui: &mut Ui, ramp: Ramp, low: &str, high: &str) {
    let (rect, response) =
        ui.allocate_exact_size(egui::vec2(ui.available_width().min(260.0), 12.0), egui::Sense::hover());
    response.on_hover_text(format!("the colour ramp, from {low} at the left to {high} at the right"));
    let steps = 48;
    for k in 0..steps {
        let [r, g, b] = ramp.at(k as f32 / (steps - 1) as f32);
        let x0 = rect.left() + rect.width() * k as f32 / steps as f32;
        let x1 = rect.left() + rect.width() * (k + 1) as f32 / steps as f32;
        let cell = egui::Rect::from_min_max(egui::pos2(x0, rect.top()), egui::pos2(x1 + 0.5, rect.bottom()));
        ui.painter().rect_filled(cell, 0.0, Color32::from_rgb(r, g, b));
    }
    ui.horizontal(|ui| {
        ui.label(RichText::new(low).small());
        ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
            ui.label(RichText::new(high).small())
        });
    });
}

fn box_legend(
    ui: &mut Ui,
    name: &str,
    ramp: Ramp,
    by: ColourBy,
    legend: &LegendRanges,
    depths: std::ops::RangeInclusive<u32>,
) {
    match by {
        ColourBy::Depth => {
            ui.label(format!("{name} depth")).on_hover_text("the colours of the depths drawn");
            let (first, last) = depths.into_inner();
            let low = if first == 0 { "0 (root)".to_owned() } else { first.to_string() };
            colour_bar(ui, ramp, &low, &last.to_string());
        }
        ColourBy::LeafSize => {
            ui.label(format!("{name} leaf size (inner nodes grey)"))
                .on_hover_text("the colours of the leaves' primitive counts, up to the largest leaf");
            colour_bar(ui, ramp, "1", &legend.max_leaf_size.max(1).to_string());
        }
        ColourBy::Sah => {
            ui.label(format!("{name} SAH contribution (log)")).on_hover_text(
                "the colours of the boxes' shares of the tree's SAH cost, smallest to largest",
            );
            colour_bar(ui, ramp, &format!("{:.1e}", legend.sah.0), &format!("{:.2}", legend.sah.1));
        }
    }
}

fn mode_section(p: &mut Panel<'_>, ui: &mut Ui, actions: &mut Vec<PanelAction>) {
    ui.horizontal_wrapped(|ui| {
        ui.label(RichText::new("View").strong()).on_hover_text("how the scene itself is drawn");
        ui.radio_value(&mut p.options.mode, ViewMode::Shaded, "shaded")
            .on_hover_text("the shaded triangles, with the boxes chosen over them");
        ui.radio_value(&mut p.options.mode, ViewMode::Heatmap, "heatmap")
            .on_hover_text("each pixel coloured by the nodes its primary ray visited (TLAS and BLAS)");
        let gpu_on = matches!(p.options.mode, ViewMode::Gpu(_));
        if ui
            .radio(gpu_on, "GPU ray traced")
            .on_hover_text(
                "the view ray traced on the GPU: accel-core's GPU layout walked by a WGSL compute shader",
            )
            .clicked()
            && !gpu_on
        {
            p.options.mode = ViewMode::Gpu(GpuLook::default());
        }
        // Here, not with the key help at the panel's foot, which a tall panel scrolls away.
        if ui
            .button("Reset view")
            .on_hover_text("the scene's default view (Home or R; F with no node selected)")
            .clicked()
        {
            actions.push(PanelAction::ResetView);
        }
    });
    if let ViewMode::Gpu(look) = &mut p.options.mode {
        ui.horizontal_wrapped(|ui| {
            ui.label("GPU picture");
            for l in GpuLook::ALL {
                ui.radio_value(look, l, l.name());
            }
        });
        let gpu = p.gpu;
        if let Some(e) = &gpu.error {
            ui.colored_label(Color32::from_rgb(220, 80, 60), format!("GPU trace failed: {e}"));
        } else if let Some(shot) = gpu.shot() {
            let [w, h] = shot.size;
            let rays = f64::from(w) * f64::from(h);
            let took = if p.show_timings {
                format!(
                    " in {:.1} ms ({:.1} Mrays/s with the read-back)",
                    shot.seconds * 1e3,
                    rays / shot.seconds.max(1e-9) / 1e6
                )
            } else {
                String::new()
            };
            ui.label(format!("{w}×{h} rays on {}{took}; {:.1} nodes per ray", gpu.adapter, shot.mean_nodes))
                .on_hover_text(
                    "one ray per pixel, traced again when the camera stops or the scene is rebuilt",
                );
            if let Some(bytes) = gpu.scene_bytes() {
                ui.label(format!("scene on the GPU: {:.2} MB", bytes as f64 / 1e6));
            }
            if *look == GpuLook::Heatmap {
                colour_bar(ui, Ramp::Heat, "0", &format!("{}+ (99.5% of this view)", shot.heat_top));
            }
        }
    }
    if let Some((map, top)) = p.heatmap {
        let took = if p.show_timings { format!(" in {:.0} ms", map.seconds * 1e3) } else { String::new() };
        ui.label(format!(
            "nodes visited per pixel (mean {:.1}); {}×{} rays{took}",
            map.mean_nodes, map.width, map.height
        ))
        .on_hover_text("one ray per pixel, traced again when the camera stops or the scene is rebuilt");
        // The legend says which scale it is: a fixed one compares builds, the view's own
        // does not.
        let which = if p.options.heat_scale.fixed { "fixed scale" } else { "99.5% of this view" };
        colour_bar(ui, Ramp::Heat, "0", &format!("{top}+ ({which}; max {})", map.max_nodes));
        let scale = &mut p.options.heat_scale;
        ui.horizontal(|ui| {
            let ticked = ui.checkbox(&mut scale.fixed, "fixed scale").on_hover_text(
                "keep one scale across views and rebuilds, so that builders can be compared (off: each \
                 trace's own 99.5th percentile)",
            );
            if ticked.changed() && scale.fixed {
                // Fixing the scale keeps the colours on screen; the slider then moves it.
                scale.max_nodes = top;
            }
            ui.add_enabled(
                scale.fixed,
                egui::Slider::new(&mut scale.max_nodes, 1..=HeatScale::MAX_NODES)
                    .logarithmic(true)
                    .text("max nodes"),
            )
            .on_hover_text("the node count of the top colour while the scale is fixed");
        });
    }
    if p.show_timings && p.frame_seconds > 0.0 {
        ui.label(RichText::new(format!("frame: {:.1} ms to build and draw", p.frame_seconds * 1e3)).weak())
            .on_hover_text("the median work of the last frames, not the idle time between them");
    }
}

/// Shows the picked ray's readout (the app pins it to the panel's foot, where it is never
/// scrolled away); returns what was asked of the app.
pub(crate) fn show_pick(pick: Option<&Pick>, ui: &mut Ui) -> Vec<PanelAction> {
    let mut actions = Vec::new();
    pick_section(pick, ui, &mut actions);
    actions
}

fn pick_section(pick: Option<&Pick>, ui: &mut Ui, actions: &mut Vec<PanelAction>) {
    ui.label(RichText::new("Picked ray").strong())
        .on_hover_text("the ray cast by the last click in the view, and what it visited");
    let Some(p) = pick else {
        ui.label(RichText::new("click the scene to cast a ray").weak())
            .on_hover_text("a click in the view casts a ray through that point");
        return;
    };
    match &p.hit {
        Some(h) => {
            let mesh = if h.mesh_name.is_empty() {
                format!("mesh {}", h.mesh)
            } else {
                format!("mesh {} ({})", h.mesh, h.mesh_name)
            };
            ui.label(format!("hit: instance {}, {mesh}, triangle {}", h.hit.instance, h.hit.hit.triangle))
                .on_hover_text("the closest triangle the ray hit");
            ui.label(format!(
                "t = {:.4}, point ({:.3}, {:.3}, {:.3})",
                h.hit.hit.t, h.point.x, h.point.y, h.point.z
            ))
            .on_hover_text("the distance along the ray, and the hit point in world space");
        }
        None => {
            ui.label("no hit").on_hover_text("the ray left the scene without hitting a triangle");
        }
    }
    // Counts of one are common here (a scene of one instance): "1 leaf", not "1 leaves".
    let n = |x: u64| x as usize;
    ui.label(format!(
        "TLAS: {} tested, {} entered, {}, {}",
        counted(n(p.tlas.nodes_visited), "node", "nodes"),
        p.tlas_nodes,
        counted(n(p.tlas.leaves_visited), "leaf", "leaves"),
        counted(n(p.tlas.primitive_tests), "instance test", "instance tests")
    ))
    .on_hover_text(
        "TLAS nodes whose box the ray was tested against, those it entered, and its instance tests",
    );
    ui.label(format!(
        "BLAS ({}): {} tested, {} entered, {}, {}",
        counted(p.instances_entered, "instance", "instances"),
        counted(n(p.blas.nodes_visited), "node", "nodes"),
        p.blas_nodes,
        counted(n(p.blas.leaves_visited), "leaf", "leaves"),
        counted(n(p.blas.primitive_tests), "triangle test", "triangle tests")
    ))
    .on_hover_text("the same over every BLAS the ray entered, with its triangle tests");
    ui.horizontal_wrapped(|ui| {
        let key = |ui: &mut Ui, rgb: [u8; 3], text: &str| {
            ui.colored_label(Color32::from_rgb(rgb[0], rgb[1], rgb[2]), RichText::new(text).small())
                .on_hover_text("the colour of the ray's boxes in the view");
        };
        key(ui, picking::TLAS_VISITED, "TLAS entered");
        key(ui, picking::BLAS_VISITED, "BLAS entered");
        key(ui, picking::LEAF_TESTED, "leaf tested");
        key(ui, picking::HIT, "hit leaf, triangle");
    });
    if ui
        .button("Clear ray")
        .on_hover_text("forget the picked ray: the tree's boxes light up again")
        .clicked()
    {
        actions.push(PanelAction::ClearPick);
    }
}
