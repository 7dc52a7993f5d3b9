//! One node of the scene's trees, selected: how it is named (`tlas:0/1`, `blas:M:0/1/0`),
//! its figures, the node a click in the view lands on, and the boxes and triangles that
//! show it in the view.
//!
//! # Node paths
//!
//! A path names a tree and the child steps from its root, `0` for the left child and `1`
//! for the right one, separated by `/`:
//!
//! | path | node |
//! |---|---|
//! | `tlas` | the TLAS's root |
//! | `tlas:0/1` | the TLAS root's left child's right child |
//! | `blas:M` | the root of mesh `M`'s BLAS |
//! | `blas:M:0/1/0` | a node of mesh `M`'s BLAS |
//! | `blas` or `blas:0/1/0` | the same in mesh 0's BLAS (the mesh left out: 0) |
//!
//! `blas:1` is mesh 1's root; mesh 0's right child is `blas:0:1`. Paths are printed in the
//! full form (`blas:0:0/1/0`, `blas:2`).

use crate::boxes::BoxInstance;
use accel_core::{Aabb3, Affine3A, Bvh, InstanceId, NodeKind, Ray, Scene};
use std::fmt;
use std::str::FromStr;

/// The selected node's box.
pub const SELECTED: [u8; 3] = [40, 235, 255];
/// Its children's boxes.
pub const CHILDREN: [u8; 3] = [150, 255, 90];
/// The primitives under it: triangle edges (BLAS), instance boxes (TLAS).
pub const PRIMITIVES: [u8; 3] = [70, 130, 255];

/// Most primitives drawn for a selection, over every placement: the root of a million
/// triangles would otherwise be three million segments. The readout says when it cuts in.
pub const MAX_SELECTED_PRIMITIVES: usize = 20_000;

/// Most instances a BLAS node is shown in when no instance is chosen (a node chosen in
/// the outline stands for the same node in every instance of its mesh).
pub const MAX_SELECTED_PLACEMENTS: usize = 64;

/// One of the scene's trees.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Tree {
    /// The TLAS, over the instances.
    Tlas,
    /// The BLAS of the mesh with this index, over its triangles (object space).
    Blas(u32),
}

impl Tree {
    /// The tree in `scene` (`None`: no such mesh).
    pub fn bvh(self, scene: &Scene) -> Option<&Bvh> {
        match self {
            Tree::Tlas => Some(scene.tlas().bvh()),
            Tree::Blas(mesh) => scene.meshes().get(mesh as usize).map(|m| m.bvh()),
        }
    }

    /// What its primitives are, in the singular and the plural.
    pub fn primitive_nouns(self) -> (&'static str, &'static str) {
        match self {
            Tree::Tlas => ("instance", "instances"),
            Tree::Blas(_) => ("triangle", "triangles"),
        }
    }
}

/// A node of one of the scene's trees: its index in the tree's [`Bvh::nodes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NodeRef {
    /// The tree.
    pub tree: Tree,
    /// The node's index.
    pub node: u32,
}

impl NodeRef {
    /// The root of `tree`.
    pub fn root(tree: Tree) -> Self {
        Self { tree, node: 0 }
    }
}

/// A node named by its tree and the child steps from the root (see the module's table).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct NodePath {
    /// The tree.
    pub tree: Tree,
    /// Child steps from the root: 0 left, 1 right.
    pub steps: Vec<u8>,
}

/// Why a node path names no node.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PathError {
    /// The text is not a path.
    #[error(
        "{0:?} is not a node path: expected tlas, tlas:0/1, blas:M, blas:M:0/1/0 or blas:0/1/0 (0 = left child, 1 = right child)"
    )]
    Syntax(String),
    /// The mesh does not exist.
    #[error("{path}: the scene has no mesh {mesh} (it has {meshes})")]
    NoMesh {
        /// The path.
        path: String,
        /// The mesh asked for.
        mesh: u32,
        /// Meshes in the scene.
        meshes: usize,
    },
    /// No scene is open.
    #[error("no scene is open")]
    NoScene,
    /// A step goes below a leaf.
    #[error("{path}: {leaf} is a leaf, it has no children")]
    PastLeaf {
        /// The path.
        path: String,
        /// The leaf the path runs into.
        leaf: String,
    },
}

fn parse_steps(text: &str) -> Option<Vec<u8>> {
    text.split('/')
        .map(|s| match s {
            "0" => Some(0),
            "1" => Some(1),
            _ => None,
        })
        .collect()
}

impl FromStr for NodePath {
    type Err = PathError;

    fn from_str(text: &str) -> Result<Self, PathError> {
        let bad = || PathError::Syntax(text.to_owned());
        let (head, rest) = match text.split_once(':') {
            Some((h, r)) => (h, Some(r)),
            None => (text, None),
        };
        let mesh = |m: &str| m.parse::<u32>().ok().filter(|_| m.bytes().all(|b| b.is_ascii_digit()));
        let (tree, steps) = match (head, rest) {
            ("tlas", None) => (Tree::Tlas, Vec::new()),
            ("tlas", Some(r)) => (Tree::Tlas, parse_steps(r).ok_or_else(bad)?),
            ("blas", None) => (Tree::Blas(0), Vec::new()),
            ("blas", Some(r)) => match r.split_once(':') {
                Some((m, p)) => (Tree::Blas(mesh(m).ok_or_else(bad)?), parse_steps(p).ok_or_else(bad)?),
                // One field: a mesh's root, or with a slash a path in mesh 0.
                None if r.contains('/') => (Tree::Blas(0), parse_steps(r).ok_or_else(bad)?),
                None => (Tree::Blas(mesh(r).ok_or_else(bad)?), Vec::new()),
            },
            _ => return Err(bad()),
        };
        Ok(Self { tree, steps })
    }
}

impl fmt::Display for NodePath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.tree {
            Tree::Tlas => f.write_str("tlas")?,
            Tree::Blas(m) => write!(f, "blas:{m}")?,
        }
        for (k, step) in self.steps.iter().enumerate() {
            f.write_str(if k == 0 { ":" } else { "/" })?;
            write!(f, "{step}")?;
        }
        Ok(())
    }
}

impl NodePath {
    /// The node the path names in `scene`.
    pub fn resolve(&self, scene: &Scene) -> Result<NodeRef, PathError> {
        let bvh = self.tree.bvh(scene).ok_or_else(|| PathError::NoMesh {
            path: self.to_string(),
            mesh: match self.tree {
                Tree::Blas(m) => m,
                Tree::Tlas => 0,
            },
            meshes: scene.meshes().len(),
        })?;
        let mut node = 0u32;
        for (k, &step) in self.steps.iter().enumerate() {
            match bvh.nodes().get(node as usize).map(|n| n.kind()) {
                Some(NodeKind::Inner { left, right }) => node = if step == 0 { left } else { right },
                _ => {
                    let leaf = NodePath { tree: self.tree, steps: self.steps[..k].to_vec() };
                    return Err(PathError::PastLeaf { path: self.to_string(), leaf: leaf.to_string() });
                }
            }
        }
        Ok(NodeRef { tree: self.tree, node })
    }
}

/// What the outline shows of one tree's nodes, computed once per tree in one pass (children
/// follow their parents): each node's parent, depth and primitives below it, and the
/// tree's SAH sum, so that any node's figures cost nothing to read.
#[derive(Clone, Debug)]
pub struct TreeIndex {
    parent: Vec<u32>,
    depth: Vec<u8>,
    primitives: Vec<u32>,
    root_area: f64,
    /// `Σ A(n)·cost(n)` over the nodes (cost 1 inner, count leaf): the SAH cost times the
    /// root's area.
    sah_sum: f64,
}

/// One node's figures.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeFigures {
    /// The node.
    pub node: NodeRef,
    /// Depth (root 0).
    pub depth: u32,
    /// Its box in its tree's space (object space for a BLAS).
    pub bounds: Aabb3,
    /// Its children (left, right), `None` for a leaf.
    pub children: Option<[u32; 2]>,
    /// Primitives under it (its own for a leaf).
    pub primitives: u32,
    /// Its SAH term: its surface area relative to the root's, times 1 for an inner node
    /// and its primitive count for a leaf (both cost constants 1, as `BvhStats::sah_cost`).
    pub sah: f64,
    /// Its share of the tree's SAH cost (the terms of every node sum to 1).
    pub share: f64,
}

impl NodeFigures {
    /// True for a leaf.
    pub fn is_leaf(&self) -> bool {
        self.children.is_none()
    }
}

fn area(b: &Aabb3) -> f64 {
    if b.is_empty() { 0.0 } else { f64::from(b.surface_area()) }
}

impl TreeIndex {
    /// Indexes `bvh`.
    pub fn new(bvh: &Bvh) -> Self {
        let nodes = bvh.nodes();
        let mut parent = vec![u32::MAX; nodes.len()];
        let mut depth = vec![0u8; nodes.len()];
        let mut primitives = vec![0u32; nodes.len()];
        let mut sah_sum = 0.0;
        for (i, n) in nodes.iter().enumerate() {
            match n.kind() {
                NodeKind::Inner { left, right } => {
                    for child in [left, right] {
                        if let Some(p) = parent.get_mut(child as usize) {
                            *p = i as u32;
                            depth[child as usize] = depth[i].saturating_add(1);
                        }
                    }
                    sah_sum += area(&n.bounds());
                }
                NodeKind::Leaf(range) => {
                    primitives[i] = range.len() as u32;
                    sah_sum += area(&n.bounds()) * range.len() as f64;
                }
            }
        }
        // Children after parents: backwards, every child is summed before its parent.
        for i in (0..nodes.len()).rev() {
            if let NodeKind::Inner { left, right } = nodes[i].kind() {
                let below = |c: u32| primitives.get(c as usize).copied().unwrap_or(0);
                primitives[i] = below(left) + below(right);
            }
        }
        let root_area = nodes.first().map_or(0.0, |n| area(&n.bounds()));
        Self { parent, depth, primitives, root_area, sah_sum }
    }

    /// The figures of node `node` of `bvh` (the tree this index was made of).
    pub fn figures(&self, bvh: &Bvh, node: NodeRef) -> Option<NodeFigures> {
        let i = node.node as usize;
        let n = bvh.nodes().get(i)?;
        let bounds = n.bounds();
        let (children, cost) = match n.kind() {
            NodeKind::Inner { left, right } => (Some([left, right]), 1.0),
            NodeKind::Leaf(range) => (None, range.len() as f64),
        };
        let term = area(&bounds) * cost;
        let ratio = |x: f64, of: f64| if of > 0.0 { x / of } else { 0.0 };
        Some(NodeFigures {
            node,
            depth: u32::from(*self.depth.get(i)?),
            bounds,
            children,
            primitives: *self.primitives.get(i)?,
            sah: ratio(term, self.root_area),
            share: ratio(term, self.sah_sum),
        })
    }

    /// The node's parent (`None` for the root).
    pub fn parent(&self, node: u32) -> Option<u32> {
        self.parent.get(node as usize).copied().filter(|&p| p != u32::MAX)
    }

    /// The path from the root to `node`.
    pub fn path(&self, bvh: &Bvh, node: NodeRef) -> NodePath {
        let mut steps = Vec::new();
        let mut at = node.node;
        while let Some(p) = self.parent(at) {
            let left = matches!(bvh.nodes()[p as usize].kind(), NodeKind::Inner { left, .. } if left == at);
            steps.push(if left { 0 } else { 1 });
            at = p;
        }
        steps.reverse();
        NodePath { tree: node.tree, steps }
    }

    /// `node` and its ancestors up to the root.
    pub fn ancestors(&self, node: u32) -> impl Iterator<Item = u32> + '_ {
        std::iter::successors(Some(node), |&n| self.parent(n))
    }
}

/// The selected node, and the instance it is shown in for a BLAS node (`None`: every
/// instance of its mesh, up to [`MAX_SELECTED_PLACEMENTS`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Selection {
    /// The node.
    pub node: NodeRef,
    /// The instance a click chose it in (BLAS nodes only).
    pub instance: Option<InstanceId>,
}

/// What the view draws for a selection, with what it left out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SelectionHighlight {
    /// The boxes and segments, primitives first, the node's own box last (on top).
    pub boxes: Vec<BoxInstance>,
    /// The node's box carried into world space, over every placement drawn.
    pub world_bounds: Aabb3,
    /// Placements the node is drawn at (1 for the TLAS or a chosen instance).
    pub placements: usize,
    /// Placements it has (the instances of its mesh).
    pub placements_total: usize,
    /// Primitives drawn (per placement they are drawn at, summed).
    pub primitives_drawn: usize,
    /// Primitives under the node, over the placements drawn.
    pub primitives_total: usize,
}

/// The world transforms a selection's node is drawn at, and how many it has.
fn placements(scene: &Scene, sel: &Selection) -> (Vec<Affine3A>, usize) {
    match sel.node.tree {
        Tree::Tlas => (vec![Affine3A::IDENTITY], 1),
        Tree::Blas(mesh) => {
            if let Some(i) = sel.instance.and_then(|id| scene.instance(id)).filter(|i| i.mesh.0 == mesh) {
                return (vec![i.world_from_object], 1);
            }
            let all: Vec<Affine3A> = scene
                .instances()
                .iter()
                .filter(|i| i.mesh.0 == mesh && !i.world_bounds.is_empty())
                .map(|i| i.world_from_object)
                .collect();
            let total = all.len();
            (all.into_iter().take(MAX_SELECTED_PLACEMENTS).collect(), total)
        }
    }
}

/// The primitive slots under `node`, at most `limit` of them, in leaf order.
fn slots_under(bvh: &Bvh, node: u32, limit: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut stack = vec![node];
    while let Some(n) = stack.pop() {
        match bvh.nodes().get(n as usize).map(|n| n.kind()) {
            Some(NodeKind::Inner { left, right }) => stack.extend([right, left]),
            Some(NodeKind::Leaf(range)) => {
                for slot in range {
                    if out.len() == limit {
                        return out;
                    }
                    out.push(slot);
                }
            }
            None => {}
        }
    }
    out
}

/// The boxes that show `sel` in `scene`'s view: its box, its children's boxes, and the
/// primitives under it (each triangle's edges; for a TLAS node the instances' boxes).
pub fn highlight(scene: &Scene, sel: &Selection, index: &TreeIndex) -> SelectionHighlight {
    let Some(bvh) = sel.node.tree.bvh(scene) else { return SelectionHighlight::default() };
    let Some(figures) = index.figures(bvh, sel.node) else { return SelectionHighlight::default() };
    let (placed, placements_total) = placements(scene, sel);
    let per_placement = (MAX_SELECTED_PRIMITIVES / placed.len().max(1)).max(1);
    let slots = slots_under(bvh, sel.node.node, per_placement);
    let mut out = SelectionHighlight {
        placements: placed.len(),
        placements_total,
        world_bounds: Aabb3::EMPTY,
        primitives_total: figures.primitives as usize * placed.len(),
        ..SelectionHighlight::default()
    };
    for m in &placed {
        match sel.node.tree {
            Tree::Tlas => {
                for &slot in &slots {
                    let id = bvh.indices().get(slot).copied().unwrap_or(u32::MAX);
                    if let Some(instance) = scene.instance(InstanceId(id)) {
                        let b = BoxInstance::oriented(m, &instance.world_bounds, PRIMITIVES);
                        out.boxes.push(b);
                        out.primitives_drawn += 1;
                    }
                }
            }
            Tree::Blas(mesh) => {
                let Some(blas) = scene.meshes().get(mesh as usize) else { continue };
                for &slot in &slots {
                    let Some(tri) = bvh.indices().get(slot).and_then(|&id| blas.triangle(id)) else {
                        continue;
                    };
                    let [a, b, c] = [tri.v0, tri.v1, tri.v2].map(|v| m.transform_point3(v));
                    for (p, q) in [(a, b), (b, c), (c, a)] {
                        out.boxes.push(BoxInstance::segment(p, q, PRIMITIVES));
                    }
                    out.primitives_drawn += 1;
                }
            }
        }
        for child in figures.children.into_iter().flatten() {
            if let Some(n) = bvh.nodes().get(child as usize) {
                out.boxes.push(BoxInstance::oriented(m, &n.bounds(), CHILDREN));
            }
        }
    }
    for m in &placed {
        out.boxes.push(BoxInstance::oriented(m, &figures.bounds, SELECTED));
        out.world_bounds = out.world_bounds.union(figures.bounds.transformed(m));
    }
    out
}

/// Follows `ray` down `bvh` from its root: at each inner node into the child whose box it
/// enters first. Returns the deepest node reached and where the ray entered it (`None`:
/// it misses the root).
fn descend(bvh: &Bvh, ray: &Ray) -> Option<(u32, f32)> {
    let nodes = bvh.nodes();
    let mut at = (0u32, ray.intersect_aabb(&nodes.first()?.bounds(), ray.t_max)?);
    while let Some(NodeKind::Inner { left, right }) = nodes.get(at.0 as usize).map(|n| n.kind()) {
        let enter = |c: u32| {
            let t = nodes.get(c as usize).and_then(|n| ray.intersect_aabb(&n.bounds(), ray.t_max))?;
            Some((c, t))
        };
        let next = match (enter(left), enter(right)) {
            (Some(a), Some(b)) => Some(if b.1 < a.1 { b } else { a }),
            (a, b) => a.or(b),
        };
        match next {
            Some(n) => at = n,
            None => break,
        }
    }
    Some(at)
}

/// The leaf of the TLAS holding `instance`.
fn tlas_leaf_of(scene: &Scene, instance: InstanceId) -> Option<u32> {
    let bvh = scene.tlas().bvh();
    let slot = bvh.indices().iter().position(|&id| id == instance.0)?;
    bvh.nodes().iter().position(|n| n.is_leaf() && n.leaf_range().contains(&slot)).map(|i| i as u32)
}

/// The node a click's `ray` lands on: with a hit, the leaf holding the hit triangle
/// (`hit_leaf`: instance and BLAS leaf); without one, the deepest node whose box the ray
/// enters first, from the TLAS down into the instance it enters first. With `tlas_only`
/// (the view shows only TLAS boxes) the TLAS node: the leaf holding the hit instance, or
/// the deepest TLAS node the ray enters first. `None` when the ray enters no box.
pub fn node_at(
    scene: &Scene,
    ray: &Ray,
    hit_leaf: Option<(InstanceId, u32)>,
    tlas_only: bool,
) -> Option<Selection> {
    let tlas = |node| Selection { node: NodeRef { tree: Tree::Tlas, node }, instance: None };
    if let Some((instance, leaf)) = hit_leaf {
        if tlas_only {
            return tlas_leaf_of(scene, instance).map(tlas);
        }
        let mesh = scene.instance(instance)?.mesh.0;
        return Some(Selection {
            node: NodeRef { tree: Tree::Blas(mesh), node: leaf },
            instance: Some(instance),
        });
    }
    let tlas_bvh = scene.tlas().bvh();
    let (tlas_node, _) = descend(tlas_bvh, ray)?;
    if tlas_only {
        return Some(tlas(tlas_node));
    }
    let leaf = tlas_bvh.nodes().get(tlas_node as usize)?;
    let mut first: Option<(f32, InstanceId, u32)> = None;
    for slot in leaf.leaf_range() {
        let Some(&id) = tlas_bvh.indices().get(slot) else { continue };
        let Some(instance) = scene.instance(InstanceId(id)) else { continue };
        let Some(mesh) = scene.meshes().get(instance.mesh.index()) else { continue };
        // The ray in object space, its direction unnormalised: `t` stays the world's.
        let m = instance.object_from_world;
        let local = Ray::with_range(
            m.transform_point3(ray.origin),
            m.transform_vector3(ray.direction()),
            ray.t_min,
            ray.t_max,
        );
        if let Some((node, t)) = descend(mesh.bvh(), &local)
            && first.is_none_or(|f| t < f.0)
        {
            first = Some((t, InstanceId(id), node));
        }
    }
    Some(match first {
        Some((_, instance, node)) => {
            let mesh = scene.instance(instance)?.mesh.0;
            Selection { node: NodeRef { tree: Tree::Blas(mesh), node }, instance: Some(instance) }
        }
        None => tlas(tlas_node),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use accel_core::{BuildParams, SceneBuilder, generate};
    use glam::Vec3;

    fn scene() -> Scene {
        let sphere = generate::icosphere(2);
        let mut builder = SceneBuilder::new(BuildParams::sah().with_max_leaf_size(2));
        let mesh = builder.add_mesh(&sphere.vertices, &sphere.indices).unwrap();
        for i in 0..3 {
            builder
                .add_instance(mesh, Affine3A::from_translation(Vec3::new(3.0 * i as f32, 0.0, 0.0)))
                .unwrap();
        }
        builder.build().unwrap()
    }

    #[test]
    fn paths_parse_print_and_resolve() {
        let p = |s: &str| s.parse::<NodePath>();
        assert_eq!(p("tlas"), Ok(NodePath { tree: Tree::Tlas, steps: vec![] }));
        assert_eq!(p("tlas:0/1"), Ok(NodePath { tree: Tree::Tlas, steps: vec![0, 1] }));
        assert_eq!(p("blas"), Ok(NodePath { tree: Tree::Blas(0), steps: vec![] }));
        assert_eq!(p("blas:3"), Ok(NodePath { tree: Tree::Blas(3), steps: vec![] }));
        assert_eq!(p("blas:0/1/0"), Ok(NodePath { tree: Tree::Blas(0), steps: vec![0, 1, 0] }));
        assert_eq!(p("blas:2:1"), Ok(NodePath { tree: Tree::Blas(2), steps: vec![1] }));
        for bad in [
            "",
            "tlas:",
            "tlas:2",
            "tlas:0//1",
            "blas:x",
            "blas:-1",
            "blas:+1",
            "blas:0:",
            "node",
            "blas:0:1:0",
        ] {
            assert!(matches!(p(bad), Err(PathError::Syntax(_))), "{bad:?}: {:?}", p(bad));
        }
        for text in ["tlas", "tlas:0/1", "blas:0", "blas:2:1/0"] {
            assert_eq!(p(text).unwrap().to_string(), text);
        }
        assert_eq!(p("blas:0/1").unwrap().to_string(), "blas:0:0/1");

        let scene = scene();
        let bvh = scene.meshes()[0].bvh();
        let index = TreeIndex::new(bvh);
        let node = p("blas:0/1/0").unwrap().resolve(&scene).unwrap();
        assert_eq!(index.path(bvh, node).to_string(), "blas:0:0/1/0");
        assert_eq!(index.figures(bvh, node).unwrap().depth, 3);
        assert!(matches!(p("blas:1").unwrap().resolve(&scene), Err(PathError::NoMesh { meshes: 1, .. })));
        let deep = NodePath { tree: Tree::Blas(0), steps: vec![0; 40] };
        let e = deep.resolve(&scene).unwrap_err();
        assert!(matches!(&e, PathError::PastLeaf { leaf, .. } if leaf.starts_with("blas:0:0/0")), "{e}");
    }

    #[test]
    fn figures_add_up_over_the_tree() {
        let scene = scene();
        let bvh = scene.meshes()[0].bvh();
        let index = TreeIndex::new(bvh);
        let all: Vec<NodeFigures> = (0..bvh.nodes().len() as u32)
            .map(|i| index.figures(bvh, NodeRef { tree: Tree::Blas(0), node: i }).unwrap())
            .collect();
        let share: f64 = all.iter().map(|f| f.share).sum();
        assert!((share - 1.0).abs() < 1e-9, "shares sum to {share}");
        let sah: f64 = all.iter().map(|f| f.sah).sum();
        assert!((sah - bvh.sah_cost()).abs() < 1e-6 * sah, "{sah} vs {}", bvh.sah_cost());
        assert_eq!(all[0].primitives as usize, bvh.primitive_count());
        assert_eq!(all[0].sah, 1.0);
        for f in &all {
            if let Some([l, r]) = f.children {
                assert_eq!(f.primitives, all[l as usize].primitives + all[r as usize].primitives);
                assert_eq!(all[l as usize].depth, f.depth + 1);
                assert_eq!(index.parent(l), Some(f.node.node));
            }
        }
    }

    #[test]
    fn a_selection_draws_its_box_children_and_triangles() {
        let scene = scene();
        let bvh = scene.meshes()[0].bvh();
        let index = TreeIndex::new(bvh);
        let root = Selection { node: NodeRef::root(Tree::Blas(0)), instance: None };
        let h = highlight(&scene, &root, &index);
        let triangles = bvh.primitive_count();
        assert_eq!((h.placements, h.placements_total), (3, 3));
        assert_eq!(h.primitives_drawn, 3 * triangles);
        assert_eq!(h.boxes.len(), 3 * (3 * triangles + 2 + 1));
        let one = Selection { instance: Some(InstanceId(1)), ..root };
        let h = highlight(&scene, &one, &index);
        assert_eq!(h.placements, 1);
        assert!(h.world_bounds.contains_aabb(&scene.instances()[1].world_bounds));
        let tlas = Selection { node: NodeRef::root(Tree::Tlas), instance: None };
        let h = highlight(&scene, &tlas, &TreeIndex::new(scene.tlas().bvh()));
        assert_eq!(h.primitives_drawn, 3);
    }

    #[test]
    fn a_ray_lands_on_the_first_box_it_enters() {
        let scene = scene();
        // Down the X axis from the left: the first instance first.
        let ray = Ray::new(Vec3::new(-10.0, 0.0, 0.0), Vec3::X);
        let sel = node_at(&scene, &ray, None, false).unwrap();
        assert_eq!(sel.instance, Some(InstanceId(0)));
        let bvh = scene.meshes()[0].bvh();
        assert!(bvh.nodes()[sel.node.node as usize].is_leaf() || sel.node.node > 0);
        let tlas = node_at(&scene, &ray, None, true).unwrap();
        assert_eq!(tlas.node.tree, Tree::Tlas);
        assert!(node_at(&scene, &Ray::new(Vec3::new(0.0, 10.0, 0.0), Vec3::Y), None, false).is_none());
    }
}
