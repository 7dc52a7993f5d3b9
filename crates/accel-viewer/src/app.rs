//! The viewer's state and its actions: open a scene, rebuild, pick, select a node, trace
//! the heatmap, and the frame that shows them (panel at the left, the BVH outline at the
//! right when open, the view in the central panel). The
//! same `ViewerApp` runs in the window (through eframe), in headless frames and in the UI
//! tests; only who owns the wgpu device differs.

use crate::boxes::BoxSets;
use crate::camera::OrbitCamera;
use crate::colour::{BLAS_RAMP, TLAS_RAMP};
use crate::document::{Document, OpenError};
use crate::geometry::MeshGeometry;
use crate::gpu::GpuView;
use crate::heatmap::Heatmap;
use crate::options::{BoxLayer, BuilderChoice, ColourBy, ViewMode, ViewOptions};
use crate::outline::{Outline, OutlineAction};
use crate::panel::{self, Panel, PanelAction};
use crate::picking::{Pick, pick};
use crate::recent::RecentFiles;
use crate::render::{
    BoxDraw, BoxStyle, FrameRequest, FrameUniforms, HighlightUpload, OverlayUpload, RenderStats,
    SceneRenderer, SceneUpload, ViewCallback,
};
use crate::screenshot::Screenshots;
use crate::selection::{self, NodePath, NodeRef, PathError, Selection, SelectionHighlight, Tree};
use egui::{PointerButton, Rect, Sense};
use std::collections::VecDeque;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Most boxes drawn while the camera moves (see [`ViewerApp::box_ranges`]): about ten
/// frames a second on a software renderer.
pub const MOVING_BOX_BUDGET: u32 = 40_000;

/// Seconds the camera must stay still after the last drag, pan or wheel step before the
/// view counts as stopped: every box is drawn again and the heatmap traced. Long enough
/// that the frames of one drag or one wheel turn (a few tens of milliseconds apart) are
/// not each drawn in full, short enough to feel immediate.
pub const SETTLE_SECONDS: f64 = 0.15;

/// What the tree's boxes are multiplied by while a ray is picked: dark enough that the
/// boxes the ray entered (drawn in full over them) stand out, light enough that the tree
/// around them still reads.
pub const PICK_DIM: f32 = 0.3;

/// The side panel's width (points) when the window has room for it: its rows fit unwrapped.
pub const PANEL_WIDTH: f32 = 330.0;

/// The BVH outline's width (points) when the window has room for it: a row's figures fit.
pub const OUTLINE_WIDTH: f32 = 420.0;

/// The narrowest the side panel can be dragged: its rows wrap down to it.
pub const PANEL_MIN_WIDTH: f32 = 140.0;

/// Frames whose median is the panel's frame time ([`ViewerApp::frame_seconds`]).
pub const FRAMES_TIMED: usize = 15;

/// How the viewer starts: the scene (`None`: the demo), the view and the builder.
#[derive(Clone, Debug, Default)]
pub struct Startup {
    /// The scene file; `None` opens the bundled demo scene.
    pub scene: Option<PathBuf>,
    /// What the view shows.
    pub options: ViewOptions,
    /// How the structures are built.
    pub builder: BuilderChoice,
    /// The folder where the viewer keeps what it remembers between runs (the recent
    /// files); `None` keeps nothing on disk.
    pub state_dir: Option<PathBuf>,
    /// The folder the screenshot button writes to; `None`: the current directory.
    pub screenshot_dir: Option<PathBuf>,
    /// A node to select, with the BVH outline open (see [`crate::selection`] for the
    /// syntax). A path that names no node leaves nothing selected and the error in the
    /// outline ([`ViewerApp::select_error`]).
    pub select: Option<NodePath>,
}

/// The heatmap on screen and what it was traced for.
struct ShownHeatmap {
    map: Heatmap,
    upload: Arc<OverlayUpload>,
    key: HeatKey,
    /// The node count `upload`'s top colour stands for.
    top: u32,
}

/// What a heatmap depends on: when it changes, the heatmap is traced again.
#[derive(Clone, Copy, Debug, PartialEq)]
struct HeatKey {
    camera: OrbitCamera,
    size: [u32; 2],
    scene: u64,
}

/// The viewer application.
pub struct ViewerApp {
    doc: Option<Document>,
    upload: Option<Arc<SceneUpload>>,
    /// Counts builds, so a heatmap knows which one it shows.
    scene_serial: u64,
    error: Option<String>,
    /// The last warning (a file with nothing to show).
    warning: Option<String>,
    /// The panel's file field.
    path_field: String,
    /// What the view shows (the panel edits it).
    pub options: ViewOptions,
    /// The builder the panel shows; applied when it differs from the document's.
    pub builder: BuilderChoice,
    /// The camera.
    pub camera: OrbitCamera,
    /// Show build, trace and frame times in the panel (off for pixel-exact snapshots).
    pub show_timings: bool,
    pick: Option<Pick>,
    highlight: Option<Arc<HighlightUpload>>,
    heatmap: Option<ShownHeatmap>,
    /// The GPU ray traced view: the device, the scene uploaded, the last picture.
    gpu: GpuView,
    /// The view's size in pixels at the last frame.
    view_size: [u32; 2],
    /// The view's rectangle in points at the last frame.
    view_rect: Rect,
    drawn_boxes: u32,
    /// Whether the last frame laid the heatmap over the view.
    heatmap_drawn: bool,
    /// egui's clock (seconds) when the user last moved the camera, until it settles.
    moved_at: Option<f64>,
    /// Seconds the last frames took to build and draw, oldest first.
    frame_work: VecDeque<f64>,
    /// The integration's measure of the previous frame's work, to be counted next.
    reported_frame: Option<f64>,
    /// Whether the side panel is shown (false: hidden to a strip with a button).
    panel_open: bool,
    /// The window title last asked of the integration.
    title: Option<String>,
    /// The renderer's counters (it lives in egui-wgpu's callback resources).
    render_stats: Arc<RenderStats>,
    /// Whether the help window is shown.
    help_open: bool,
    /// The scene files opened last.
    recent: RecentFiles,
    /// Screenshots asked for and not yet written.
    screenshots: Screenshots,
    /// The last screenshot written.
    screenshot: Option<PathBuf>,
    /// The last notice (where a screenshot went): shown where errors are, until the next.
    notice: Option<String>,
    /// The BVH outline's rows and the trees' indexes.
    outline: Outline,
    /// Whether the BVH outline is shown; while it is, a click in the view selects a node.
    outline_open: bool,
    /// The selected node.
    selection: Option<Selection>,
    /// What the view draws for it.
    selection_shown: Option<SelectionHighlight>,
    /// Why the last path asked for selected nothing.
    select_error: Option<String>,
}

impl ViewerApp {
    /// Creates the app and opens the start-up scene, putting the renderer into
    /// `render_state`'s callback resources. A scene that fails to open leaves the viewer
    /// empty with the error shown in the panel.
    pub fn new(render_state: &egui_wgpu::RenderState, startup: Startup) -> Self {
        let renderer = SceneRenderer::new(&render_state.device, render_state.target_format);
        let render_stats = renderer.stats();
        render_state.renderer.write().callback_resources.insert(renderer);
        let mut app = Self {
            doc: None,
            upload: None,
            scene_serial: 0,
            error: None,
            warning: None,
            path_field: startup.scene.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
            options: startup.options,
            builder: startup.builder,
            camera: OrbitCamera::default(),
            show_timings: true,
            pick: None,
            highlight: None,
            heatmap: None,
            gpu: GpuView::new(render_state),
            view_size: [1, 1],
            view_rect: Rect::NOTHING,
            drawn_boxes: 0,
            heatmap_drawn: false,
            moved_at: None,
            frame_work: VecDeque::with_capacity(FRAMES_TIMED),
            reported_frame: None,
            panel_open: true,
            title: None,
            render_stats,
            help_open: false,
            recent: RecentFiles::load(startup.state_dir.as_deref()),
            screenshots: Screenshots::new(startup.screenshot_dir),
            screenshot: None,
            notice: None,
            outline: Outline::default(),
            outline_open: false,
            selection: None,
            selection_shown: None,
            select_error: None,
        };
        app.open(startup.scene.as_deref());
        if let Some(path) = &startup.select {
            app.outline_open = true;
            if let Err(e) = app.select(path) {
                app.select_error = Some(e.to_string());
            }
        }
        app
    }

    /// Opens `path` (`None`: the demo scene) with the current builder. On failure the
    /// scene shown stays and the error is kept for the panel; a file without triangles
    /// is a warning, and the scene shown stays too. A file that opens goes first in the
    /// recent files; one that does not is dropped from them.
    pub fn open(&mut self, path: Option<&Path>) {
        let opened = Document::open(path, self.builder);
        self.warning = None;
        self.notice = None;
        if let Some(path) = path {
            match &opened {
                Ok(_) => self.recent.record(path),
                Err(_) => self.recent.remove(path),
            }
        }
        match opened {
            Err(e @ OpenError::NoTriangles { .. }) => {
                self.warning = Some(e.to_string());
                self.error = None;
            }
            Ok(doc) => {
                // Each scene opens at its own default view, never the last scene's angles.
                self.set_document(doc);
                self.reset_view();
                self.error = None;
            }
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// Shows `doc` in place of the open scene, with no picked ray and no heatmap: both were
    /// of the old trees.
    fn set_document(&mut self, doc: Document) {
        let geometry = MeshGeometry::from_scene(&doc.data);
        let boxes = BoxSets::from_scene(&doc.scene);
        self.upload = Some(SceneUpload::new(geometry, boxes));
        self.scene_serial += 1;
        self.builder = doc.builder;
        self.doc = Some(doc);
        // The nodes of the old trees name nothing in the new ones.
        self.outline.reset();
        self.selection = None;
        self.selection_shown = None;
        self.select_error = None;
        self.clear_pick();
        self.heatmap = None;
        self.gpu.clear();
    }

    /// Rebuilds the open scene with `self.builder` if it differs from the one used. The
    /// picked ray stays and is traced through the new trees, so that two builders can be
    /// compared on the same ray.
    pub fn apply_builder(&mut self) {
        let Some(doc) = &self.doc else { return };
        if doc.builder == self.builder {
            return;
        }
        match doc.rebuild(self.builder) {
            Ok(doc) => {
                let ray = self.pick.as_ref().map(|p| p.ray);
                self.set_document(doc);
                if let Some(ray) = ray {
                    self.cast(ray);
                }
                self.error = None;
            }
            Err(e) => {
                self.error = Some(e.to_string());
                self.builder = doc.builder;
            }
        }
    }

    /// The open scene.
    pub fn document(&self) -> Option<&Document> {
        self.doc.as_ref()
    }

    /// The window title the app last asked for (`ViewportCommand::Title`): the open
    /// scene's name, `None` before the first frame.
    pub fn title(&self) -> Option<&str> {
        self.title.as_deref()
    }

    /// The last error (a scene that failed to open or build).
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// The last warning (a file without triangles, which left the open scene open).
    pub fn warning(&self) -> Option<&str> {
        self.warning.as_deref()
    }

    /// Whether the help window is shown (F1, '?' or the panel's button open it).
    pub fn help_open(&self) -> bool {
        self.help_open
    }

    /// Where the last screenshot was written; `None` before the first, or after one that
    /// failed (its error is [`Self::error`]).
    pub fn screenshot(&self) -> Option<&Path> {
        self.screenshot.as_deref()
    }

    /// The scene files opened last, newest first (at most [`crate::recent::MAX_RECENT`]).
    pub fn recent(&self) -> &[PathBuf] {
        self.recent.paths()
    }

    /// The last picked ray.
    pub fn pick(&self) -> Option<&Pick> {
        self.pick.as_ref()
    }

    /// The heatmap on screen: nodes per pixel and its scale.
    pub fn heatmap(&self) -> Option<&Heatmap> {
        self.heatmap.as_ref().map(|h| &h.map)
    }

    /// The node count the heatmap's top colour stands for, as last drawn: its own scale,
    /// or the fixed one ([`crate::HeatScale`]).
    pub fn heatmap_scale(&self) -> Option<u32> {
        self.heatmap.as_ref().map(|h| h.top)
    }

    /// The GPU ray traced view's state: its adapter, its last picture and error.
    pub fn gpu_view(&self) -> &GpuView {
        &self.gpu
    }

    /// Whether the last frame laid the heatmap over the view (the heatmap mode is on and
    /// the heatmap is the current view's).
    pub fn heatmap_drawn(&self) -> bool {
        self.heatmap_drawn
    }

    /// Boxes drawn in the last frame (one instanced draw per range).
    pub fn drawn_boxes(&self) -> u32 {
        self.drawn_boxes
    }

    /// Triangles the view draws per frame.
    pub fn drawn_triangles(&self) -> u64 {
        self.upload.as_ref().map_or(0, |u| u.geometry.drawn_triangles())
    }

    /// What the renderer has done: how often it drew the view and uploaded the boxes.
    pub fn render_stats(&self) -> &RenderStats {
        &self.render_stats
    }

    /// The box sets of the open scene.
    pub fn boxes(&self) -> Option<&BoxSets> {
        self.upload.as_ref().map(|u| &u.boxes)
    }

    /// The view's rectangle (points) at the last frame.
    pub fn view_rect(&self) -> Rect {
        self.view_rect
    }

    /// Casts the primary ray through the view point at `fraction` (of width and height,
    /// from the top left) and highlights what it visited.
    pub fn pick_at(&mut self, fraction: [f32; 2]) {
        let aspect = self.view_size[0] as f32 / self.view_size[1].max(1) as f32;
        let ray = self.camera.ray_through(fraction, aspect);
        self.cast(ray);
    }

    /// Casts `ray` through the open scene and highlights what it visited. While the
    /// outline is open it also selects the node the ray lands on ([`selection::node_at`]:
    /// the hit leaf, or the deepest box it enters first; a TLAS node when the view shows
    /// only TLAS boxes) and reveals it in the outline; a ray that enters no box selects
    /// nothing.
    fn cast(&mut self, ray: accel_core::Ray) {
        let Some(doc) = &self.doc else { return };
        let p = pick(doc, ray);
        if self.outline_open {
            let hit_leaf = p.hit.as_ref().and_then(|h| Some((h.hit.instance, h.leaf?)));
            let tlas_only = self.options.layer == BoxLayer::Tlas;
            let landed = selection::node_at(&doc.scene, &p.ray, hit_leaf, tlas_only);
            self.pick = Some(p);
            self.set_selection(landed, true);
        } else {
            self.pick = Some(p);
            self.refresh_highlight();
        }
    }

    /// Lays out the highlight again: the picked ray's boxes, then the selection's over them.
    fn refresh_highlight(&mut self) {
        let ray = self.pick.as_ref().map_or(&[][..], |p| p.highlight.as_slice());
        let selected = self.selection_shown.as_ref().map_or(&[][..], |h| h.boxes.as_slice());
        self.highlight = if ray.is_empty() && selected.is_empty() {
            None
        } else {
            Some(HighlightUpload::new([ray, selected].concat()))
        };
    }

    /// Selects `selection` (`None`: nothing) and draws it; with `reveal`, expands the
    /// outline down to its row and scrolls to it.
    fn set_selection(&mut self, selection: Option<Selection>, reveal: bool) {
        self.selection = None;
        self.selection_shown = None;
        if let (Some(doc), Some(sel)) = (&self.doc, selection)
            && let Some(index) = self.outline.index(&doc.scene, sel.node.tree)
        {
            self.selection_shown = Some(selection::highlight(&doc.scene, &sel, index));
            self.selection = Some(sel);
            if reveal {
                self.outline.reveal(&doc.scene, sel.node);
            }
        }
        self.refresh_highlight();
    }

    /// Selects the node `path` names and reveals it in the outline (which it opens). A
    /// BLAS node is shown in every instance of its mesh (up to
    /// [`selection::MAX_SELECTED_PLACEMENTS`]). A path that names no node changes nothing.
    pub fn select(&mut self, path: &NodePath) -> Result<(), PathError> {
        let Some(doc) = &self.doc else { return Err(PathError::NoScene) };
        let node = path.resolve(&doc.scene)?;
        self.outline_open = true;
        self.select_error = None;
        self.set_selection(Some(Selection { node, instance: None }), true);
        Ok(())
    }

    /// Selects nothing.
    pub fn clear_selection(&mut self) {
        self.set_selection(None, false);
    }

    /// The selected node.
    pub fn selection(&self) -> Option<&Selection> {
        self.selection.as_ref()
    }

    /// The selected node's path from its tree's root.
    pub fn selection_path(&mut self) -> Option<NodePath> {
        let (doc, sel) = (self.doc.as_ref()?, self.selection?);
        let bvh = sel.node.tree.bvh(&doc.scene)?;
        Some(self.outline.index(&doc.scene, sel.node.tree)?.path(bvh, sel.node))
    }

    /// What the view draws for the selected node: its box, its children's, its primitives.
    pub fn selection_highlight(&self) -> Option<&SelectionHighlight> {
        self.selection_shown.as_ref()
    }

    /// Why the last path given to the outline (or at start-up) selected nothing.
    pub fn select_error(&self) -> Option<&str> {
        self.select_error.as_deref()
    }

    /// Moves the camera to fit the selected node's box (over the instances it is shown
    /// in), keeping the camera's angles. Nothing selected: nothing moves.
    pub fn frame_selection(&mut self) {
        if let Some(h) = &self.selection_shown {
            let aspect = self.view_size[0] as f32 / self.view_size[1].max(1) as f32;
            self.camera.fit(&h.world_bounds, aspect);
            // A jump, not a movement: drawn in full at once.
            self.moved_at = None;
        }
    }

    /// Whether the BVH outline is shown.
    pub fn outline_open(&self) -> bool {
        self.outline_open
    }

    /// Shows or hides the BVH outline. Hiding it keeps the selection.
    pub fn set_outline_open(&mut self, open: bool) {
        self.outline_open = open;
    }

    /// Whether the outline lists `node`'s children.
    pub fn outline_expanded(&self, node: NodeRef) -> bool {
        self.outline.is_expanded(node)
    }

    /// Expands the first `count` nodes of `tree`, breadth first: the top of the tree at a
    /// glance (and thousands of rows, to measure the outline with).
    pub fn expand_outline_breadth_first(&mut self, tree: Tree, count: usize) {
        let Some(bvh) = self.doc.as_ref().and_then(|d| tree.bvh(&d.scene)) else { return };
        let mut queue = std::collections::VecDeque::from([0u32]);
        let mut expanded = 0;
        while let Some(node) = queue.pop_front() {
            if expanded == count {
                break;
            }
            if let Some(accel_core::NodeKind::Inner { left, right }) =
                bvh.nodes().get(node as usize).map(|n| n.kind())
            {
                self.outline.set_expanded(NodeRef { tree, node }, true);
                expanded += 1;
                queue.extend([left, right]);
            }
        }
    }

    /// Rows the outline lists: a root per tree and the children of every expanded node.
    pub fn outline_rows(&mut self) -> usize {
        match &self.doc {
            Some(doc) => self.outline.row_count(&doc.scene),
            None => 0,
        }
    }

    /// Returns the camera to the open scene's default view (the one it opened with, and
    /// `accel render`'s).
    pub fn reset_view(&mut self) {
        if let Some(doc) = &self.doc {
            self.camera.frame(&doc.scene.bounds());
            // A jump, not a movement: drawn in full at once.
            self.moved_at = None;
        }
    }

    /// Forgets the picked ray (the selection stays).
    pub fn clear_pick(&mut self) {
        self.pick = None;
        self.refresh_highlight();
    }

    /// The deepest depth of the boxes the layer shows.
    pub fn max_depth(&self) -> u32 {
        self.boxes().map_or(0, |boxes| boxes.max_depth(self.options.layer))
    }

    /// The ranges of the box buffer the current options draw. With a `budget`, each
    /// layer's depth range is cut short at the deepest depth that keeps its boxes within
    /// it (always keeping the first depth): the view stays fluid while the camera moves,
    /// and the cut is a shorter contiguous range, not per-frame work.
    pub fn box_ranges(&self, budget: Option<u32>) -> Vec<Range<u32>> {
        self.box_draws(budget, 1.0).into_iter().map(|d| d.range).collect()
    }

    /// [`Self::box_ranges`] with each layer's style: its ramp over the depths chosen (cut to
    /// the layer's deepest box, never to the moving budget, so that colours stay put while
    /// the camera moves), times `dim`.
    fn box_draws(&self, budget: Option<u32>, dim: f32) -> Vec<BoxDraw> {
        let Some(boxes) = self.boxes() else { return Vec::new() };
        let o = &self.options;
        let mut draws = Vec::with_capacity(2);
        let layers = [
            (o.layer.shows_tlas(), TLAS_RAMP, &boxes.tlas, &boxes.tlas_leaves),
            (o.layer.shows_blas(), BLAS_RAMP, &boxes.blas, &boxes.blas_leaves),
        ];
        for (shown, ramp, all, leaves) in layers {
            if shown {
                let segment = if o.leaves_only { leaves } else { all };
                let mut last = o.depth.last.min(segment.max_depth());
                if let Some(budget) = budget {
                    while last > o.depth.first && segment.range(o.depth.first, last).len() > budget as usize {
                        last -= 1;
                    }
                }
                let r = segment.range(o.depth.first, last);
                if !r.is_empty() {
                    let style = BoxStyle::depth_ramp(ramp, o.depth.clamped(segment.max_depth()), dim);
                    draws.push(BoxDraw { range: r, style });
                }
            }
        }
        draws
    }

    /// Traces the heatmap again if the heatmap mode is on and the view changed since,
    /// unless the camera is `moving`: a trace per frame of a drag would stall it, so the
    /// trace waits until the camera stops. Returns the overlay to draw: only a heatmap
    /// traced for this very view, since one of another view is a ghost over the geometry.
    fn refresh_heatmap(&mut self, moving: bool) -> Option<Arc<OverlayUpload>> {
        if self.options.mode != ViewMode::Heatmap {
            self.heatmap = None;
            return None;
        }
        let doc = self.doc.as_ref()?;
        let key = HeatKey { camera: self.camera, size: self.view_size, scene: self.scene_serial };
        let stale = self.heatmap.as_ref().is_none_or(|h| h.key != key);
        let scale = self.options.heat_scale;
        if stale && !moving {
            let map = Heatmap::trace(&doc.scene, &self.camera, key.size[0], key.size[1]);
            let top = scale.top(map.scale_top);
            let upload = OverlayUpload::new(map.width, map.height, map.rgba(top));
            self.heatmap = Some(ShownHeatmap { map, upload, key, top });
        } else if let Some(shown) = &mut self.heatmap {
            // Another scale only colours the same counts again: no trace.
            let top = scale.top(shown.map.scale_top);
            if top != shown.top {
                shown.upload = OverlayUpload::new(shown.map.width, shown.map.height, shown.map.rgba(top));
                shown.top = top;
            }
        }
        // The panel keeps showing the last heatmap's figures while the camera moves (its
        // layout does not jump); the view shows it only while it is the view's.
        self.heatmap.as_ref().filter(|h| h.key == key).map(|h| h.upload.clone())
    }

    /// Traces the GPU view's picture again if its mode is on and the view changed (as the
    /// heatmap, not while the camera moves); returns the overlay to draw.
    fn refresh_gpu(&mut self, moving: bool) -> Option<Arc<OverlayUpload>> {
        let ViewMode::Gpu(look) = self.options.mode else {
            self.gpu.clear();
            return None;
        };
        let doc = self.doc.as_ref()?;
        self.gpu.refresh(&doc.scene, self.scene_serial, &self.camera, self.view_size, look, moving)
    }

    /// Whether the camera is moving: it was dragged, panned or zoomed less than
    /// [`SETTLE_SECONDS`] ago (egui's clock `now`). While it is, a repaint is asked for
    /// when it will have settled, so the frame after the last movement is drawn in full
    /// even if no input follows (a wheel turn ends with no event after it).
    fn camera_moving(&mut self, ctx: &egui::Context, now: f64) -> bool {
        let Some(moved_at) = self.moved_at else { return false };
        let still_for = now - moved_at;
        if still_for >= SETTLE_SECONDS {
            self.moved_at = None;
            return false;
        }
        ctx.request_repaint_after(Duration::from_secs_f64(SETTLE_SECONDS - still_for));
        true
    }

    /// Opens files dropped on the window (the first one).
    fn take_dropped_files(&mut self, ctx: &egui::Context) {
        let dropped = ctx.input(|i| i.raw.dropped_files.first().map(|f| f.path().to_path_buf()));
        if let Some(path) = dropped {
            self.path_field = path.display().to_string();
            self.open(Some(&path));
        }
    }

    /// Shows one frame: the panel, then the view.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        // The work of a frame, not the time between frames: a repaint after the user has
        // read the panel for two seconds took no longer to draw than one in a drag.
        let start = Instant::now();
        self.frame(ui);
        let seconds = self.reported_frame.take().unwrap_or_else(|| start.elapsed().as_secs_f64());
        if self.frame_work.len() == FRAMES_TIMED {
            self.frame_work.pop_front();
        }
        self.frame_work.push_back(seconds);
    }

    /// Takes the integration's measure of the previous frame's work in seconds, counted in
    /// place of the time spent in [`Self::ui`]: eframe's includes drawing and presenting
    /// the frame (all but the wait for vsync), which happen after `ui` returns.
    pub fn report_frame_work(&mut self, seconds: f64) {
        self.reported_frame = Some(seconds);
    }

    /// The panel, then the view.
    fn frame(&mut self, ui: &mut egui::Ui) {
        self.take_dropped_files(ui.ctx());
        self.window_keys(ui.ctx());
        self.write_screenshots(ui.ctx());
        // At most half the window at first (a 420-point window is not four fifths panel); the
        // user drags its edge to resize it, or hides it.
        let window = ui.available_width();
        let expanded = egui::Panel::left("controls")
            .resizable(true)
            .default_size(PANEL_WIDTH.min(0.5 * window))
            .min_size(PANEL_MIN_WIDTH);
        let collapsed = egui::Panel::left("controls hidden").resizable(false).exact_size(28.0);
        let mut open = self.panel_open;
        let actions = egui::Panel::show_switched(ui, &mut open, collapsed, expanded, |ui, expanded| {
            if !expanded {
                let show = ui.button("»").on_hover_text("show the panel").clicked();
                return if show { vec![PanelAction::TogglePanel] } else { Vec::new() };
            }
            // The picked ray's readout is pinned to the panel's foot, outside the scroll
            // area: the sections above it are taller than a 1280×800 window, and a readout
            // scrolled out of sight is one the user never sees change.
            let mut actions = egui::Panel::bottom("picked ray")
                .show(ui, |ui| panel::show_pick(self.pick.as_ref(), ui))
                .inner;
            // Both ways: rows that cannot wrap (a slider with its text, the figures' table)
            // scroll sideways in a narrow panel rather than hold it wide.
            actions.extend(egui::ScrollArea::both().show(ui, |ui| panel::show(self.panel(), ui)).inner);
            actions
        })
        .inner;
        // A double click on the edge flips it too.
        self.panel_open = open;
        if !actions.is_empty() {
            for action in actions {
                self.apply(action);
            }
            // The panel drew this frame's state before the action: show the outcome at once.
            ui.ctx().request_repaint();
        }
        self.outline_panel(ui);
        let any_down = ui.input(|i| i.pointer.any_down());
        if !any_down {
            self.apply_builder();
        }
        egui::CentralPanel::no_frame().show(ui, |ui| self.view(ui));
        // Over the view and the panel.
        crate::help::show(ui.ctx(), &mut self.help_open);
        self.update_title(ui.ctx());
    }

    /// The help's keys, which act wherever the pointer is.
    fn window_keys(&mut self, ctx: &egui::Context) {
        let keys = crate::help::keys(ctx);
        if keys.toggle {
            self.help_open = !self.help_open;
        } else if keys.close {
            self.help_open = false;
        }
    }

    /// Asks for the screenshots the panel asked for, writes those the integration has
    /// handed over, and says where they went (or why not) where the panel shows errors.
    fn write_screenshots(&mut self, ctx: &egui::Context) {
        let scene = self.doc.as_ref().map(|d| d.name());
        let Some(written) = self.screenshots.pump(ctx, scene.as_deref()) else {
            return;
        };
        self.warning = None;
        match written {
            Ok(path) => {
                self.notice = Some(format!("screenshot: {}", path.display()));
                self.screenshot = Some(path);
                self.error = None;
            }
            Err(e) => {
                self.notice = None;
                self.screenshot = None;
                self.error = Some(e);
            }
        }
    }

    /// The window's title: the open scene's name, so that two viewers side by side (two
    /// builders, two scenes) can be told apart. Asked only when it changes: the
    /// integration sets the title on every command it gets.
    fn update_title(&mut self, ctx: &egui::Context) {
        let title = match &self.doc {
            Some(doc) => format!("{} — accel viewer", doc.name()),
            None => "accel viewer".to_owned(),
        };
        if self.title.as_deref() != Some(title.as_str()) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.title = Some(title);
        }
    }

    /// What the panel shows and edits this frame.
    fn panel(&mut self) -> Panel<'_> {
        Panel {
            document: self.doc.as_ref(),
            error: self.error.as_deref(),
            warning: self.warning.as_deref(),
            notice: self.notice.as_deref(),
            recent: &self.recent,
            boxes: self.upload.as_ref().map(|u| &u.boxes),
            heatmap: self.heatmap.as_ref().map(|h| (&h.map, h.top)),
            gpu: &self.gpu,
            drawn_boxes: self.drawn_boxes,
            frame_seconds: self.frame_seconds(),
            show_timings: self.show_timings,
            outline_open: self.outline_open,
            path_field: &mut self.path_field,
            options: &mut self.options,
            builder: &mut self.builder,
        }
    }

    /// Does what the panel asked.
    fn apply(&mut self, action: PanelAction) {
        match action {
            PanelAction::Open(path) => {
                if let Some(path) = &path {
                    // A file from the Recent menu: the field names what is open.
                    self.path_field = path.display().to_string();
                }
                self.open(path.as_deref());
            }
            PanelAction::ToggleHelp => self.help_open = !self.help_open,
            PanelAction::Screenshot => self.screenshots.ask(),
            PanelAction::ClearPick => self.clear_pick(),
            PanelAction::ResetView => self.reset_view(),
            PanelAction::TogglePanel => self.panel_open = !self.panel_open,
            PanelAction::ToggleOutline => self.outline_open = !self.outline_open,
        }
    }

    /// The BVH outline at the window's right, when open, and what it asked for.
    fn outline_panel(&mut self, ui: &mut egui::Ui) {
        let Some(doc) = &self.doc else { return };
        if !self.outline_open {
            return;
        }
        let window = ui.available_width();
        let actions = egui::Panel::right("outline")
            .resizable(true)
            .default_size(OUTLINE_WIDTH.min(0.35 * window))
            .min_size(PANEL_MIN_WIDTH)
            .show(ui, |ui| {
                self.outline.show(
                    ui,
                    doc,
                    self.selection.as_ref(),
                    self.selection_shown.as_ref(),
                    self.select_error.as_deref(),
                )
            })
            .inner;
        if actions.is_empty() {
            return;
        }
        for action in actions {
            match action {
                OutlineAction::Select(node) => {
                    // The instance a click chose stays while the node is of its mesh.
                    let instance = self
                        .selection
                        .filter(|s| s.node.tree == node.tree && node.tree != Tree::Tlas)
                        .and_then(|s| s.instance);
                    self.select_error = None;
                    self.set_selection(Some(Selection { node, instance }), false);
                }
                OutlineAction::SelectPath(text) => {
                    let chosen = text.parse::<NodePath>().and_then(|p| self.select(&p));
                    if let Err(e) = chosen {
                        self.select_error = Some(e.to_string());
                    }
                }
                OutlineAction::Frame => self.frame_selection(),
                OutlineAction::ClearSelection => self.clear_selection(),
            }
        }
        ui.ctx().request_repaint();
    }

    /// The central view: camera input, picking, and the paint callback.
    fn view(&mut self, ui: &mut egui::Ui) {
        let rect = ui.max_rect();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let ppp = ui.ctx().pixels_per_point();
        self.view_rect = rect;
        self.view_size =
            [(rect.width() * ppp).round().max(1.0) as u32, (rect.height() * ppp).round().max(1.0) as u32];

        // F frames the selected node, or with none the scene; Home and R return to the
        // default view. Not while a text field takes the keys.
        if !ui.ctx().egui_wants_keyboard_input() {
            let (frame, reset) = ui.input(|i| {
                (i.key_pressed(egui::Key::F), i.key_pressed(egui::Key::Home) || i.key_pressed(egui::Key::R))
            });
            if frame && self.selection.is_some() {
                self.frame_selection();
            } else if frame || reset {
                self.reset_view();
            }
        }
        // Moving is what the user does to the camera (drag, pan, wheel), and only while it
        // changes it: a button held still is not moving. A jump (F, a reset, a new scene)
        // is not moving either: it is drawn in full at once.
        let before = self.camera;
        if response.dragged_by(PointerButton::Primary) {
            let d = response.drag_delta();
            self.camera.orbit(glam::Vec2::new(d.x, d.y));
        }
        if response.dragged_by(PointerButton::Secondary) || response.dragged_by(PointerButton::Middle) {
            let d = response.drag_delta();
            self.camera.pan(glam::Vec2::new(d.x, d.y), rect.height());
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom(scroll);
            }
        }
        let now = ui.input(|i| i.time);
        if self.camera != before {
            self.moved_at = Some(now);
        }
        let moving = self.camera_moving(ui.ctx(), now);
        if response.clicked()
            && let Some(pos) = response.interact_pointer_pos()
        {
            let f =
                [(pos.x - rect.min.x) / rect.width().max(1.0), (pos.y - rect.min.y) / rect.height().max(1.0)];
            self.pick_at(f);
            // This frame's view shows the pick; the panel, drawn before it, shows the last
            // one. One more frame for the readout: it draws no boxes, the view unchanged.
            ui.ctx().request_repaint();
        }
        let heatmap = self.refresh_heatmap(moving);
        self.heatmap_drawn = heatmap.is_some();
        let overlay = heatmap.or_else(|| self.refresh_gpu(moving));

        let dim = if self.pick.is_some() || self.selection.is_some() { PICK_DIM } else { 1.0 };
        let box_draws = self.box_draws(moving.then_some(MOVING_BOX_BUDGET), dim);
        let drawn_boxes = box_draws.iter().map(|d| d.range.len() as u32).sum();
        if drawn_boxes != self.drawn_boxes {
            // The panel, drawn before the view, showed the last frame's count: one more
            // frame, or it would stay wrong until the next input (as after a zoom stops).
            ui.ctx().request_repaint();
        }
        self.drawn_boxes = drawn_boxes;
        let aspect = self.view_size[0] as f32 / self.view_size[1] as f32;
        let colouring = match self.options.colour_by {
            ColourBy::Depth => 0,
            ColourBy::LeafSize => 1,
            ColourBy::Sah => 2,
        };
        let frame = FrameRequest {
            size: self.view_size,
            uniforms: FrameUniforms::new(
                self.camera.view_projection(aspect),
                self.camera.eye(),
                colouring,
                0.85,
            ),
            scene: self.upload.clone(),
            box_draws,
            xray: self.options.xray,
            highlight: self.highlight.clone(),
            overlay,
        };
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(rect, ViewCallback { frame }));
        if self.doc.is_none() {
            let text = self
                .error
                .as_deref()
                .or(self.warning.as_deref())
                .unwrap_or("no scene: drop a file here or open one in the panel");
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                text,
                egui::FontId::proportional(16.0),
                egui::Color32::LIGHT_RED,
            );
        }
    }

    /// Seconds a frame takes to build and draw: the median of the last [`FRAMES_TIMED`]
    /// frames (0 before the first), so that it reads steadily while the view moves and a
    /// one-off slow frame (a rebuild, a heatmap trace) does not stand for the rest. Each
    /// frame's figure is the integration's when it reports one
    /// ([`Self::report_frame_work`]), else the time spent in [`Self::ui`]; the idle time
    /// between frames is not counted.
    pub fn frame_seconds(&self) -> f64 {
        let mut sorted: Vec<f64> = self.frame_work.iter().copied().collect();
        sorted.sort_by(f64::total_cmp);
        sorted.get(sorted.len() / 2).copied().unwrap_or(0.0)
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        if let Some(seconds) = frame.info().cpu_usage {
            self.report_frame_work(f64::from(seconds));
        }
        ViewerApp::ui(self, ui);
    }
}
