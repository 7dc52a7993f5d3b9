//! BVH bounds as line boxes: every node of the TLAS and of every instance's BLAS (carried
//! into world space, so a rotated instance shows its real, rotated box), sorted by depth
//! into four segments — TLAS, TLAS leaves, BLAS, BLAS leaves — so that any depth range of
//! any segment is one contiguous instanced draw. Built once per build, uploaded once.

use crate::colour::{self, BLAS_RAMP, NEUTRAL, Ramp, TLAS_RAMP};
use crate::options::BoxLayer;
use accel_core::{Aabb3, Affine3A, Bvh, NodeKind, Scene};
use bytemuck::{Pod, Zeroable};
use glam::Vec3;
use std::ops::Range;

/// Most BLAS boxes laid out (64 bytes each): beyond this, later instances go without
/// boxes and the panel says how many were shown.
pub const MAX_BLAS_BOXES: usize = 4_000_000;

/// One box as the line shader draws it: a centre and three half-axis vectors (an oriented
/// box; a flat or degenerate one draws as a rectangle, a segment or a point), with its
/// colour under each colouring.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BoxInstance {
    /// Centre, world space.
    pub center: [f32; 3],
    /// Colour by depth over the tree's every depth (packed, see [`colour::pack`]); the
    /// shader colours by depth itself, stretching the ramp to the depths shown.
    pub colour_depth: u32,
    /// Half axis X.
    pub axis_x: [f32; 3],
    /// Colour by leaf size.
    pub colour_leaf: u32,
    /// Half axis Y.
    pub axis_y: [f32; 3],
    /// Colour by SAH contribution.
    pub colour_sah: u32,
    /// Half axis Z.
    pub axis_z: [f32; 3],
    /// The node's depth (the shader colours by it).
    pub depth: u32,
}

impl BoxInstance {
    /// The box `b` placed by `m`, in one colour under every colouring.
    pub fn oriented(m: &Affine3A, b: &Aabb3, rgb: [u8; 3]) -> Self {
        let c = colour::pack(rgb);
        let half = 0.5 * (b.max - b.min);
        Self {
            center: m.transform_point3(0.5 * (b.min + b.max)).to_array(),
            colour_depth: c,
            axis_x: (Vec3::from(m.matrix3.x_axis) * half.x).to_array(),
            colour_leaf: c,
            axis_y: (Vec3::from(m.matrix3.y_axis) * half.y).to_array(),
            colour_sah: c,
            axis_z: (Vec3::from(m.matrix3.z_axis) * half.z).to_array(),
            depth: 0,
        }
    }

    /// A segment `a → b` drawn with the box shader (a box with one non-zero axis).
    pub fn segment(a: Vec3, b: Vec3, rgb: [u8; 3]) -> Self {
        let c = colour::pack(rgb);
        Self {
            center: (0.5 * (a + b)).to_array(),
            colour_depth: c,
            axis_x: (0.5 * (b - a)).to_array(),
            colour_leaf: c,
            axis_y: [0.0; 3],
            colour_sah: c,
            axis_z: [0.0; 3],
            depth: 0,
        }
    }
}

/// A run of boxes sorted by depth: depth `d` is `start + offsets[d] .. start + offsets[d + 1]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Segment {
    /// First box of the segment in [`BoxSets::boxes`].
    pub start: u32,
    /// `max_depth + 2` offsets (empty for an empty segment).
    pub offsets: Vec<u32>,
}

impl Segment {
    /// The boxes of depths `first..=last` as one range of [`BoxSets::boxes`].
    pub fn range(&self, first: u32, last: u32) -> Range<u32> {
        let Some(&end) = self.offsets.last() else { return self.start..self.start };
        let deepest = self.offsets.len() as u32 - 2;
        let a = first.min(deepest + 1) as usize;
        let b = (last.min(deepest) as usize + 1).max(a);
        let offset = |i: usize| self.start + self.offsets.get(i).copied().unwrap_or(end);
        offset(a)..offset(b)
    }

    /// Deepest depth present (0 for an empty segment).
    pub fn max_depth(&self) -> u32 {
        (self.offsets.len() as u32).saturating_sub(2)
    }
}

/// The ranges a legend shows for one hierarchy.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegendRanges {
    /// Deepest node.
    pub max_depth: u32,
    /// Largest leaf.
    pub max_leaf_size: u32,
    /// Smallest and largest SAH contribution (`A(n)/A(root)` × (1 inner, count leaf)).
    pub sah: (f64, f64),
}

/// All boxes of a built scene, laid out for drawing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoxSets {
    /// The boxes, segment after segment.
    pub boxes: Vec<BoxInstance>,
    /// Every TLAS node.
    pub tlas: Segment,
    /// TLAS leaves.
    pub tlas_leaves: Segment,
    /// Every BLAS node of every instance shown.
    pub blas: Segment,
    /// BLAS leaves.
    pub blas_leaves: Segment,
    /// TLAS legend ranges.
    pub tlas_legend: LegendRanges,
    /// BLAS legend ranges, over every mesh.
    pub blas_legend: LegendRanges,
    /// Instances whose BLAS boxes are laid out (all of them unless [`MAX_BLAS_BOXES`] cut in).
    pub blas_instances_shown: usize,
}

/// A node with what colouring needs.
struct NodeInfo {
    bounds: Aabb3,
    depth: u32,
    leaf_size: Option<u32>,
    sah: f64,
}

fn node_infos(bvh: &Bvh) -> Vec<NodeInfo> {
    let nodes = bvh.nodes();
    let root_area = nodes.first().map_or(0.0, |n| n.bounds().surface_area() as f64);
    let mut depth = vec![0u32; nodes.len()];
    let mut out = Vec::with_capacity(nodes.len());
    for (i, n) in nodes.iter().enumerate() {
        let share = if root_area > 0.0 { n.bounds().surface_area() as f64 / root_area } else { 0.0 };
        let leaf_size = match n.kind() {
            NodeKind::Inner { left, right } => {
                // Children follow their parent, so their depth is set before they are read.
                let below = depth[i] + 1;
                for child in [left, right] {
                    if let Some(d) = depth.get_mut(child as usize) {
                        *d = below;
                    }
                }
                None
            }
            NodeKind::Leaf(range) => Some(range.len() as u32),
        };
        let sah = share * leaf_size.map_or(1.0, f64::from);
        out.push(NodeInfo { bounds: n.bounds(), depth: depth[i], leaf_size, sah });
    }
    out
}

fn legend_of<'a>(infos: impl Iterator<Item = &'a NodeInfo>) -> LegendRanges {
    let mut legend = LegendRanges { sah: (f64::INFINITY, 0.0), ..LegendRanges::default() };
    for n in infos {
        legend.max_depth = legend.max_depth.max(n.depth);
        legend.max_leaf_size = legend.max_leaf_size.max(n.leaf_size.unwrap_or(0));
        if n.sah > 0.0 {
            legend.sah = (legend.sah.0.min(n.sah), legend.sah.1.max(n.sah));
        }
    }
    if legend.sah.0 > legend.sah.1 {
        legend.sah = (1.0, 1.0);
    }
    legend
}

/// Where `value` sits between the legend's ends on a log scale.
pub fn sah_fraction(value: f64, (low, high): (f64, f64)) -> f32 {
    if value <= 0.0 || high <= low {
        return 0.0;
    }
    ((value.ln() - low.ln()) / (high.ln() - low.ln())) as f32
}

fn coloured(m: &Affine3A, n: &NodeInfo, legend: &LegendRanges, ramp: Ramp) -> BoxInstance {
    let mut b = BoxInstance::oriented(m, &n.bounds, NEUTRAL);
    b.colour_depth = colour::pack(ramp.at(n.depth as f32 / legend.max_depth.max(1) as f32));
    b.colour_leaf = match n.leaf_size {
        Some(size) if legend.max_leaf_size > 1 => {
            colour::pack(ramp.at((size as f32 - 1.0) / (legend.max_leaf_size - 1) as f32))
        }
        Some(_) => colour::pack(ramp.at(0.0)),
        None => colour::pack(NEUTRAL),
    };
    b.colour_sah = colour::pack(ramp.at(sah_fraction(n.sah, legend.sah)));
    b.depth = n.depth;
    b
}

/// Appends the boxes of `trees` (each a node list and the transforms placing it) as a
/// segment sorted by depth, coloured on `ramp`, keeping only nodes that pass `keep`.
fn push_segment(
    out: &mut Vec<BoxInstance>,
    trees: &[(&[NodeInfo], &[Affine3A])],
    legend: &LegendRanges,
    ramp: Ramp,
    keep: impl Fn(&NodeInfo) -> bool,
) -> Segment {
    let start = out.len() as u32;
    let levels = legend.max_depth as usize + 1;
    let mut counts = vec![0u32; levels + 1];
    for (infos, placements) in trees {
        for n in infos.iter().filter(|n| keep(n)) {
            counts[n.depth as usize + 1] += placements.len() as u32;
        }
    }
    if counts.iter().all(|&c| c == 0) {
        return Segment { start, offsets: Vec::new() };
    }
    for d in 1..counts.len() {
        counts[d] += counts[d - 1];
    }
    let offsets = counts.clone();
    let mut cursor = counts;
    out.resize(start as usize + offsets[levels] as usize, BoxInstance::default());
    for (infos, placements) in trees {
        for m in placements.iter() {
            for n in infos.iter().filter(|n| keep(n)) {
                let at = start as usize + cursor[n.depth as usize] as usize;
                out[at] = coloured(m, n, legend, ramp);
                cursor[n.depth as usize] += 1;
            }
        }
    }
    Segment { start, offsets }
}

impl BoxSets {
    /// The deepest depth of the boxes `layer` shows (0 when it shows none).
    pub fn max_depth(&self, layer: BoxLayer) -> u32 {
        let tlas = if layer.shows_tlas() { self.tlas.max_depth() } else { 0 };
        let blas = if layer.shows_blas() { self.blas.max_depth() } else { 0 };
        tlas.max(blas)
    }

    /// Lays out the boxes of `scene`.
    pub fn from_scene(scene: &Scene) -> Self {
        let mut sets = BoxSets::default();
        let tlas_infos = node_infos(scene.tlas().bvh());
        sets.tlas_legend = legend_of(tlas_infos.iter());
        let identity = [Affine3A::IDENTITY];
        let tlas_tree = [(tlas_infos.as_slice(), identity.as_slice())];
        sets.tlas = push_segment(&mut sets.boxes, &tlas_tree, &sets.tlas_legend, TLAS_RAMP, |_| true);
        sets.tlas_leaves = push_segment(&mut sets.boxes, &tlas_tree, &sets.tlas_legend, TLAS_RAMP, |n| {
            n.leaf_size.is_some()
        });

        let mesh_infos: Vec<Vec<NodeInfo>> = scene.meshes().iter().map(|m| node_infos(m.bvh())).collect();
        sets.blas_legend = legend_of(mesh_infos.iter().flatten());
        let mut placements: Vec<Vec<Affine3A>> = vec![Vec::new(); mesh_infos.len()];
        let mut budget = MAX_BLAS_BOXES;
        for instance in scene.instances() {
            let Some(infos) = mesh_infos.get(instance.mesh.index()) else { continue };
            // Twice: every node, and the leaves again.
            let cost = 2 * infos.len();
            if cost > budget || instance.world_bounds.is_empty() {
                continue;
            }
            budget -= cost;
            placements[instance.mesh.index()].push(instance.world_from_object);
            sets.blas_instances_shown += 1;
        }
        let trees: Vec<(&[NodeInfo], &[Affine3A])> =
            mesh_infos.iter().zip(&placements).map(|(i, p)| (i.as_slice(), p.as_slice())).collect();
        sets.blas = push_segment(&mut sets.boxes, &trees, &sets.blas_legend, BLAS_RAMP, |_| true);
        sets.blas_leaves =
            push_segment(&mut sets.boxes, &trees, &sets.blas_legend, BLAS_RAMP, |n| n.leaf_size.is_some());
        sets
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use accel_core::{BuildParams, SceneBuilder, generate};

    fn scene() -> Scene {
        let sphere = generate::icosphere(2);
        let mut builder = SceneBuilder::new(BuildParams::sah().with_max_leaf_size(2));
        let mesh = builder.add_mesh(&sphere.vertices, &sphere.indices).unwrap();
        for i in 0..5 {
            let m = Affine3A::from_rotation_translation(
                glam::Quat::from_rotation_y(0.3 * i as f32),
                Vec3::new(3.0 * i as f32, 0.0, 0.0),
            );
            builder.add_instance(mesh, m).unwrap();
        }
        builder.build().unwrap()
    }

    #[test]
    fn segments_hold_every_node_sorted_by_depth() {
        let scene = scene();
        let sets = BoxSets::from_scene(&scene);
        let blas_nodes = scene.meshes()[0].bvh().nodes().len();
        let blas_leaves = scene.meshes()[0].bvh().stats().leaves;
        let all = sets.blas.range(0, u32::MAX);
        assert_eq!(all.len(), 5 * blas_nodes);
        assert_eq!(sets.blas_leaves.range(0, u32::MAX).len(), 5 * blas_leaves);
        assert_eq!(sets.tlas.range(0, u32::MAX).len(), scene.tlas().bvh().nodes().len());
        assert_eq!(sets.blas_instances_shown, 5);
        for segment in [&sets.tlas, &sets.tlas_leaves, &sets.blas, &sets.blas_leaves] {
            let range = segment.range(0, u32::MAX);
            let depths: Vec<u32> =
                sets.boxes[range.start as usize..range.end as usize].iter().map(|b| b.depth).collect();
            assert!(depths.windows(2).all(|w| w[0] <= w[1]), "not sorted by depth");
            for d in 0..=segment.max_depth() {
                let r = segment.range(d, d);
                assert!(sets.boxes[r.start as usize..r.end as usize].iter().all(|b| b.depth == d));
            }
        }
        // Ranges clamp: past the deepest is empty, a reversed range is empty.
        let deepest = sets.blas.max_depth();
        assert!(sets.blas.range(deepest + 1, u32::MAX).is_empty());
        assert!(sets.blas.range(3, 1).is_empty());
        assert_eq!(sets.blas.range(0, 0).len(), 5, "one root per instance");
    }

    #[test]
    fn blas_boxes_are_the_nodes_carried_into_world_space() {
        let scene = scene();
        let sets = BoxSets::from_scene(&scene);
        let root = scene.meshes()[0].bvh().bounds();
        let roots = sets.blas.range(0, 0);
        for (k, b) in sets.boxes[roots.start as usize..roots.end as usize].iter().enumerate() {
            let m = scene.instances()[k].world_from_object;
            let corner =
                Vec3::from(b.center) + Vec3::from(b.axis_x) + Vec3::from(b.axis_y) + Vec3::from(b.axis_z);
            let want = m.transform_point3(root.max);
            assert!((corner - want).length() < 1e-4, "{corner} vs {want}");
        }
        assert!(sets.blas_legend.sah.0 > 0.0 && sets.blas_legend.sah.1 >= 1.0);
    }

    #[test]
    fn sah_fraction_is_a_clamped_log_scale() {
        assert_eq!(sah_fraction(0.01, (0.01, 1.0)), 0.0);
        assert_eq!(sah_fraction(1.0, (0.01, 1.0)), 1.0);
        assert!((sah_fraction(0.1, (0.01, 1.0)) - 0.5).abs() < 1e-6);
        assert_eq!(sah_fraction(0.0, (0.01, 1.0)), 0.0);
        assert_eq!(sah_fraction(5.0, (1.0, 1.0)), 0.0);
    }
}
