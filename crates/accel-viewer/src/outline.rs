//! The BVH outline: a tree view of the TLAS and of each mesh's BLAS, one row per node
//! shown, with the selected node's figures above it.
//!
//! It stays responsive on trees of millions of nodes because no frame walks a tree: the
//! rows are those of the expanded nodes only, listed again only when a node is expanded or
//! collapsed, and of those only the rows in sight are laid out (`ScrollArea::show_rows`).
//! A node's figures are read from its tree's [`TreeIndex`], made once, the first time a
//! row of that tree is shown.
//!
//! Like the side panel, the outline hands back what only the app can do
//! ([`OutlineAction`]): select a node, frame it.

use crate::document::Document;
use crate::selection::{NodeFigures, NodePath, NodeRef, Selection, SelectionHighlight, Tree, TreeIndex};
use accel_core::{NodeKind, Scene};
use egui::{Color32, RichText, Ui};
use std::collections::{HashMap, HashSet};

/// Points each level is indented by.
const INDENT: f32 = 10.0;

/// What the outline asks the app to do.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum OutlineAction {
    /// Select this node (a row was clicked).
    Select(NodeRef),
    /// Select the node a typed path names.
    SelectPath(String),
    /// Move the camera to fit the selected node.
    Frame,
    /// Select nothing.
    ClearSelection,
}

/// A row: a node and where it sits.
#[derive(Clone, Copy, Debug)]
struct Row {
    node: NodeRef,
    depth: u32,
    /// The child step that leads to it from its parent (`None` for a root).
    step: Option<u8>,
}

/// The outline's state: which nodes are expanded, the rows they make, the trees' indexes.
#[derive(Default)]
pub(crate) struct Outline {
    expanded: HashSet<NodeRef>,
    rows: Vec<Row>,
    /// The rows no longer match `expanded`.
    stale: bool,
    indexes: HashMap<Tree, TreeIndex>,
    /// A node to scroll to at the next frame.
    reveal: Option<NodeRef>,
    /// The path field.
    path_field: String,
}

/// `n` with its thousands separated, so that counts of millions read.
fn grouped(n: u32) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A figure to three significant digits, in scientific form when small.
fn figure(x: f64) -> String {
    if x == 0.0 {
        "0".to_owned()
    } else if x.abs() < 1e-3 {
        format!("{x:.2e}")
    } else {
        format!("{:.*}", (2 - x.abs().log10().floor() as i32).clamp(0, 4) as usize, x)
    }
}

/// A share as a percentage, to three significant digits: a leaf's tiny share reads as
/// more than "0.00%".
fn percent(share: f64) -> String {
    format!("{}%", figure(100.0 * share))
}

fn vec3(v: glam::Vec3) -> String {
    format!("({}, {}, {})", figure(v.x.into()), figure(v.y.into()), figure(v.z.into()))
}

fn counted(n: u32, (one, many): (&str, &str)) -> String {
    format!("{} {}", grouped(n), if n == 1 { one } else { many })
}

/// The name of a tree's root row.
fn tree_name(doc: &Document, tree: Tree) -> String {
    match tree {
        Tree::Tlas => "TLAS".to_owned(),
        Tree::Blas(m) => match doc.data.meshes.get(m as usize).map(|m| m.name.as_str()) {
            Some(name) if !name.is_empty() => format!("BLAS {m} ({name})"),
            _ => format!("BLAS {m}"),
        },
    }
}

/// One row's text: which child, depth, kind, primitives, SAH share and term, box size (the
/// figures a narrow outline cuts off last first).
fn row_text(name: &str, f: &NodeFigures) -> String {
    let kind = if f.is_leaf() { "leaf" } else { "inner" };
    let noun = match f.node.tree {
        Tree::Tlas => "inst",
        Tree::Blas(_) => "tri",
    };
    let e = f.bounds.extent();
    format!(
        "{name} · d{} {kind} · {} {noun} · SAH {} ({}) · box {}×{}×{}",
        f.depth,
        grouped(f.primitives),
        percent(f.share),
        figure(f.sah),
        figure(e.x.into()),
        figure(e.y.into()),
        figure(e.z.into())
    )
}

/// A node's figures in full, for its tooltip and the selection's readout.
fn figures_text(path: &NodePath, f: &NodeFigures) -> String {
    let tree = match f.node.tree {
        Tree::Tlas => "the TLAS".to_owned(),
        Tree::Blas(m) => format!("mesh {m}'s BLAS (object space)"),
    };
    let kind = match f.children {
        Some([l, r]) => format!("inner node, children {l} and {r}"),
        None => "leaf".to_owned(),
    };
    format!(
        "{path}: node {} of {tree}\n{kind}, depth {}\n{} below it\nbox {} to {}, extent {}\nSAH term {}: its \
         area over the root's × {}\n{} of the tree's SAH cost",
        f.node.node,
        f.depth,
        counted(f.primitives, f.node.tree.primitive_nouns()),
        vec3(f.bounds.min),
        vec3(f.bounds.max),
        vec3(f.bounds.extent()),
        figure(f.sah),
        if f.is_leaf() { "its primitives (leaf cost)" } else { "1 (inner cost)" },
        percent(f.share)
    )
}

impl Outline {
    /// Forgets everything of the last scene's trees.
    pub(crate) fn reset(&mut self) {
        self.expanded.clear();
        self.rows.clear();
        self.indexes.clear();
        self.reveal = None;
        self.stale = true;
    }

    /// The index of `tree` of `scene`, made the first time it is asked for.
    pub(crate) fn index(&mut self, scene: &Scene, tree: Tree) -> Option<&TreeIndex> {
        if let std::collections::hash_map::Entry::Vacant(slot) = self.indexes.entry(tree) {
            slot.insert(TreeIndex::new(tree.bvh(scene)?));
        }
        self.indexes.get(&tree)
    }

    /// Whether `node`'s children are listed.
    pub(crate) fn is_expanded(&self, node: NodeRef) -> bool {
        self.expanded.contains(&node)
    }

    /// Lists `node`'s children, or stops listing them.
    pub(crate) fn set_expanded(&mut self, node: NodeRef, open: bool) {
        let changed = if open { self.expanded.insert(node) } else { self.expanded.remove(&node) };
        self.stale |= changed;
    }

    /// Expands `node`'s ancestors so that its row is listed, and scrolls to it at the next
    /// frame.
    pub(crate) fn reveal(&mut self, scene: &Scene, node: NodeRef) {
        let Some(index) = self.index(scene, node.tree) else { return };
        let ancestors: Vec<u32> = index.ancestors(node.node).skip(1).collect();
        for a in ancestors {
            self.set_expanded(NodeRef { tree: node.tree, node: a }, true);
        }
        self.reveal = Some(node);
    }

    /// Rows listed (the roots and the children of every expanded node).
    pub(crate) fn row_count(&mut self, scene: &Scene) -> usize {
        self.refresh_rows(scene);
        self.rows.len()
    }

    /// Lists the rows again if a node was expanded or collapsed: a walk of the expanded
    /// nodes only, never of a whole tree.
    fn refresh_rows(&mut self, scene: &Scene) {
        if !self.stale {
            return;
        }
        self.stale = false;
        self.rows.clear();
        let trees = std::iter::once(Tree::Tlas).chain((0..scene.meshes().len() as u32).map(Tree::Blas));
        for tree in trees {
            let Some(bvh) = tree.bvh(scene) else { continue };
            let mut stack = vec![Row { node: NodeRef::root(tree), depth: 0, step: None }];
            while let Some(row) = stack.pop() {
                self.rows.push(row);
                if !self.expanded.contains(&row.node) {
                    continue;
                }
                if let Some(NodeKind::Inner { left, right }) =
                    bvh.nodes().get(row.node.node as usize).map(|n| n.kind())
                {
                    let child = |node: u32, step| Row {
                        node: NodeRef { tree, node },
                        depth: row.depth + 1,
                        step: Some(step),
                    };
                    stack.push(child(right, 1));
                    stack.push(child(left, 0));
                }
            }
        }
    }

    /// Shows the outline: the selection's readout and buttons, the path field, and the
    /// rows in sight. Returns what was asked of the app.
    pub(crate) fn show(
        &mut self,
        ui: &mut Ui,
        doc: &Document,
        selection: Option<&Selection>,
        shown: Option<&SelectionHighlight>,
        error: Option<&str>,
    ) -> Vec<OutlineAction> {
        let mut actions = Vec::new();
        let scene = &doc.scene;
        self.refresh_rows(scene);
        ui.label(RichText::new("BVH outline").strong()).on_hover_text(
            "the TLAS and every mesh's BLAS, node by node: expand a node (its triangle) to list its children, \
             click a row to select its node, double-click to frame it; a click in the view selects \
             the node under the mouse",
        );
        ui.horizontal_wrapped(|ui| {
            let any = selection.is_some();
            if ui
                .add_enabled(any, egui::Button::new("Frame selection"))
                .on_hover_text("move the camera to fit the selected node's box (F)")
                .on_disabled_hover_text("select a node first: click a row or the view")
                .clicked()
            {
                actions.push(OutlineAction::Frame);
            }
            if ui
                .add_enabled(any, egui::Button::new("Clear selection"))
                .on_hover_text("select no node: the tree's boxes light up again")
                .on_disabled_hover_text("no node is selected")
                .clicked()
            {
                actions.push(OutlineAction::ClearSelection);
            }
        });
        // Right to left: the button first, then the field takes what is left. (A field as
        // wide as the row less a guess at the button's width made the panel a little wider
        // each frame, and the view with it.)
        ui.horizontal(|ui| {
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                let go = ui.button("Go").on_hover_text("select the node the path names").clicked();
                let field = egui::TextEdit::singleline(&mut self.path_field)
                    .hint_text("tlas:0/1, blas:M:0/1/0")
                    .desired_width(f32::INFINITY);
                let response = ui.add(field).on_hover_text(
                    "a node path to select: tlas, tlas:0/1 (0 = left child, 1 = right child), blas:M (mesh M's \
                     root), blas:M:0/1/0, or blas:0/1/0 for mesh 0; Enter or Go selects it",
                );
                let entered = response.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                if go || entered {
                    actions.push(OutlineAction::SelectPath(self.path_field.trim().to_owned()));
                }
            });
        });
        // A band of fixed height: the rows below stay put as the selection changes.
        let line = ui.text_style_height(&egui::TextStyle::Body);
        let band = 8.0 * line + 7.0 * ui.spacing().item_spacing.y;
        let (rect, _) = ui.allocate_exact_size(egui::vec2(ui.available_width(), band), egui::Sense::hover());
        let mut readout = ui.new_child(
            egui::UiBuilder::new().max_rect(rect).layout(egui::Layout::top_down(egui::Align::Min)),
        );
        readout.set_clip_rect(rect.intersect(ui.clip_rect()));
        self.selection_readout(&mut readout, doc, selection, shown, error);
        ui.separator();

        let row_height = ui.spacing().interact_size.y;
        let gap = ui.spacing().item_spacing.y;
        let mut area = egui::ScrollArea::vertical().id_salt("outline rows").auto_shrink([false, false]);
        if let Some(target) = self.reveal.take()
            && let Some(at) = self.rows.iter().position(|r| r.node == target)
        {
            // Its row in the middle of the area.
            let offset = at as f32 * (row_height + gap) - 0.5 * ui.available_height();
            area = area.vertical_scroll_offset(offset.max(0.0));
        }
        let selected = selection.map(|s| s.node);
        let rows = std::mem::take(&mut self.rows);
        area.show_rows(ui, row_height, rows.len(), |ui, range| {
            for row in &rows[range] {
                self.row(ui, doc, row, row_height, selected == Some(row.node), &mut actions);
            }
        });
        self.rows = rows;
        if self.stale {
            // A toggle among the rows: they are listed again, and shown, at the next frame.
            ui.ctx().request_repaint();
        }
        actions
    }

    fn selection_readout(
        &mut self,
        ui: &mut Ui,
        doc: &Document,
        selection: Option<&Selection>,
        shown: Option<&SelectionHighlight>,
        error: Option<&str>,
    ) {
        if let Some(e) = error {
            ui.add(egui::Label::new(RichText::new(e).color(Color32::from_rgb(255, 110, 110))).wrap())
                .on_hover_text(format!("{e}\n\nThe selection stayed as it was."));
        }
        let scene = &doc.scene;
        let Some(sel) = selection else {
            ui.label(RichText::new("no node selected: click a row or the view").weak())
                .on_hover_text("the selected node's figures show here");
            return;
        };
        let Some(bvh) = sel.node.tree.bvh(scene) else { return };
        let Some(index) = self.index(scene, sel.node.tree) else { return };
        let Some(f) = index.figures(bvh, sel.node) else { return };
        let path = index.path(bvh, sel.node);
        let place = match (sel.node.tree, sel.instance) {
            (Tree::Blas(_), Some(i)) => format!(" in instance {i}"),
            _ => String::new(),
        };
        let hint = figures_text(&path, &f);
        let line = |ui: &mut Ui, text: String| {
            ui.add(egui::Label::new(text).truncate()).on_hover_text(&hint);
        };
        ui.add(egui::Label::new(RichText::new(format!("selected: {path}{place}")).strong()).truncate())
            .on_hover_text(&hint);
        let kind = match f.children {
            Some([l, r]) => format!("inner, children {l} and {r}"),
            None => "leaf".to_owned(),
        };
        line(ui, format!("node {}, depth {}, {kind}", f.node.node, f.depth));
        line(ui, format!("{} below it", counted(f.primitives, f.node.tree.primitive_nouns())));
        line(ui, format!("SAH term {} · {} of the tree's cost", figure(f.sah), percent(f.share)));
        line(ui, format!("box min {}", vec3(f.bounds.min)));
        line(ui, format!("box max {}", vec3(f.bounds.max)));
        if let Some(h) = shown {
            let cut = if h.primitives_drawn < h.primitives_total {
                format!(
                    " (first {} of {})",
                    grouped(h.primitives_drawn as u32),
                    grouped(h.primitives_total as u32)
                )
            } else {
                String::new()
            };
            let at = if h.placements < h.placements_total {
                format!(" in {} of {} instances", h.placements, h.placements_total)
            } else if h.placements > 1 {
                format!(" in all {} instances", h.placements)
            } else {
                String::new()
            };
            let key = |rgb: [u8; 3]| Color32::from_rgb(rgb[0], rgb[1], rgb[2]);
            ui.horizontal_wrapped(|ui| {
                ui.colored_label(key(crate::selection::SELECTED), "box")
                    .on_hover_text("the selected node's box in the view");
                ui.colored_label(key(crate::selection::CHILDREN), "children")
                    .on_hover_text("its children's boxes in the view");
                ui.colored_label(key(crate::selection::PRIMITIVES), format!("primitives{cut}{at}"))
                    .on_hover_text("the primitives under it: triangle edges, or the TLAS's instance boxes");
            });
        }
    }

    fn row(
        &mut self,
        ui: &mut Ui,
        doc: &Document,
        row: &Row,
        height: f32,
        selected: bool,
        actions: &mut Vec<OutlineAction>,
    ) {
        let scene = &doc.scene;
        let (rect, _) =
            ui.allocate_exact_size(egui::vec2(ui.available_width(), height), egui::Sense::hover());
        let mut ui = ui.new_child(
            egui::UiBuilder::new()
                .max_rect(rect)
                .id_salt(row.node)
                .layout(egui::Layout::left_to_right(egui::Align::Center)),
        );
        let Some(bvh) = row.node.tree.bvh(scene) else { return };
        let Some(index) = self.index(scene, row.node.tree) else { return };
        let Some(f) = index.figures(bvh, row.node) else { return };
        let path = index.path(bvh, row.node);
        ui.add_space((row.depth as f32 * INDENT).min(0.4 * rect.width()));
        let toggle_width = ui.spacing().icon_width;
        if f.is_leaf() {
            ui.add_space(toggle_width + ui.spacing().item_spacing.x);
        } else {
            let open = self.is_expanded(row.node);
            let (word, hint) = if open {
                ("collapse", "collapse: hide its children")
            } else {
                ("expand", "expand: list its two children")
            };
            let (_, rect) = ui.allocate_space(egui::vec2(toggle_width, height));
            let response = ui.interact(rect, ui.scope_id().with("toggle"), egui::Sense::click());
            response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Button, true, word));
            // The collapsing header's triangle, drawn (the fonts have no arrow glyphs).
            egui::collapsing_header::paint_default_icon(&mut ui, if open { 1.0 } else { 0.0 }, &response);
            if response.on_hover_text(hint).clicked() {
                self.set_expanded(row.node, !open);
            }
        }
        let name = match row.step {
            None => tree_name(doc, row.node.tree),
            Some(0) => "left".to_owned(),
            Some(_) => "right".to_owned(),
        };
        let tip = format!("{}\n\nclick: select it · double-click: frame it", figures_text(&path, &f));
        let response =
            ui.add(egui::Button::selectable(selected, row_text(&name, &f)).truncate()).on_hover_text(tip);
        if response.clicked() {
            actions.push(OutlineAction::Select(row.node));
        }
        if response.double_clicked() {
            actions.push(OutlineAction::Frame);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_read_at_a_glance() {
        assert_eq!(grouped(7), "7");
        assert_eq!(grouped(1234), "1,234");
        assert_eq!(grouped(1_000_000), "1,000,000");
        assert_eq!(figure(0.0), "0");
        assert_eq!(figure(1.0), "1.00");
        assert_eq!(figure(0.02134), "0.0213");
        assert_eq!(figure(123.456), "123");
        assert_eq!(figure(0.00012), "1.20e-4");
        assert_eq!(percent(0.5), "50.0%");
        assert_eq!(percent(7.34e-5), "0.0073%");
    }

    #[test]
    fn rows_list_only_expanded_nodes() {
        let doc = Document::open(None, crate::options::BuilderChoice::default()).unwrap();
        let scene = &doc.scene;
        let mut outline = Outline::default();
        outline.reset();
        let roots = 1 + scene.meshes().len();
        assert_eq!(outline.row_count(scene), roots);
        let root = NodeRef::root(Tree::Blas(0));
        outline.set_expanded(root, true);
        assert_eq!(outline.row_count(scene), roots + 2);
        // A deep leaf: every ancestor expanded, two rows each.
        let bvh = scene.meshes()[0].bvh();
        let leaf = bvh.nodes().iter().rposition(|n| n.is_leaf()).unwrap() as u32;
        let node = NodeRef { tree: Tree::Blas(0), node: leaf };
        outline.reveal(scene, node);
        let depth = outline.index(scene, Tree::Blas(0)).unwrap().ancestors(leaf).count() - 1;
        assert_eq!(outline.row_count(scene), roots + 2 * depth);
        assert!(outline.rows.iter().any(|r| r.node == node && r.depth as usize == depth));
        outline.set_expanded(root, false);
        assert_eq!(outline.row_count(scene), roots);
    }
}
