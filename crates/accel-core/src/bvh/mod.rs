//! The one BVH used by every level: a flat node array plus a flat primitive index array.
//!
//! [`Bvh`] knows only boxes; the entity TLAS, the triangle BLAS and the scene TLAS wrap it
//! and add their primitives' exact tests.

mod build;
mod coherent;
mod gather;
pub(crate) use gather::gathered_leaf_size;
#[cfg(target_arch = "x86_64")]
mod lanes_avx;
mod node;
mod ray_walk;
mod refit;
mod reinsert;
mod spatial;
mod stack;
mod stored;
pub(crate) use stored::{holds, params_from_words, params_words};
mod stats;
mod traverse;
mod validate;
mod whole_leaves;
mod wide;
mod wide_cut;
mod wide_mirror;
mod wide_nearest;

pub use build::{BuildError, BuildParams, BuildStrategy, MAX_PRIMITIVES};
pub use node::{BvhNode, NodeKind};
pub use ray_walk::PrimitiveHit;
pub use spatial::{SPATIAL_EXTRA_REFERENCES, SPATIAL_MAX_COPIES, SPATIAL_MIN_OVERLAP};
pub use stats::{BvhStats, NoStats, NodeRecorder, NodeVisit, QueryStats, TraversalStats};

pub use validate::ValidationError;

pub(crate) use coherent::{Frustum, MAX_PACKET, PacketRays, leaf_packets};
#[cfg(target_arch = "x86_64")]
pub(crate) use lanes_avx::{Avx, AvxRayTest};
pub(crate) use traverse::OverlapWalker;
pub(crate) use wide::{LaneTest, NO_SOURCE, PACKET_LANES, RAY_LEAF_GATHER, WideBvh, WideRayTest};

use crate::Aabb3;
use crate::file::Slab;

/// Half the surface area in f64, for SAH sums and reinsertion costs: f32 products
/// overflow for coordinates past 1e19.
fn half_area_f64(b: &Aabb3) -> f64 {
    let e = b.extent().as_dvec3();
    e.x * e.y + e.y * e.z + e.z * e.x
}

/// The deepest a leaf can sit (the root is at depth 0): the builders never exceed it on
/// any input, and traversal stacks are sized from it, so they cannot overflow.
pub const MAX_DEPTH: u32 = 64;

/// A bounding volume hierarchy over primitives known by their boxes.
///
/// Node 0 is the root. A tree over no (valid) primitives is a single empty leaf, which
/// every query misses.
///
/// ```
/// use accel_core::{Aabb3, Bvh, BuildParams, Vec3};
/// let boxes: Vec<Aabb3> = (0..100)
///     .map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5)))
///     .collect();
/// let bvh = Bvh::build(&boxes, &BuildParams::sah())?;
/// bvh.validate(&boxes)?;
/// assert_eq!(bvh.primitive_count(), 100);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    nodes: Slab<BvhNode>,
    indices: Slab<u32>,
    input_count: u32,
    excluded: u32,
    max_depth: u32,
    params: BuildParams,
    /// SAH cost right after the build, the reference for [`Bvh::sah_growth`].
    build_sah_cost: f64,
}

impl Bvh {
    /// Builds a BVH over `bounds` (primitive `i` has box `bounds[i]`).
    ///
    /// Boxes that are not [valid](Aabb3::is_valid) (NaN, infinite, empty) are left out and
    /// counted by [`Bvh::excluded`]; queries never return them.
    pub fn build(bounds: &[Aabb3], params: &BuildParams) -> Result<Self, BuildError> {
        build::build(bounds, params, 1, 1)
    }

    /// Builds as [`Bvh::build`] does, for leaves tested `block` primitives at a time: the
    /// SAH counts each side's primitives rounded up to a multiple of `block`, so splits
    /// favour leaves that fill their blocks. [`TriangleBlas`](crate::TriangleBlas) builds in
    /// blocks of [`TriangleBlas::PACKET_TRIANGLES`](crate::TriangleBlas::PACKET_TRIANGLES),
    /// its leaf test's width. Only the binned SAH builder reads `block`; `1` is
    /// [`Bvh::build`].
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildError, BuildParams, Bvh, Vec3};
    /// let boxes: Vec<Aabb3> =
    ///     (0..100).map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5))).collect();
    /// let bvh = Bvh::build_in_blocks(&boxes, &BuildParams::sah(), 4)?;
    /// assert_eq!(bvh.indices().len(), 100);
    /// assert_eq!(Bvh::build_in_blocks(&boxes, &BuildParams::sah(), 0), Err(BuildError::InvalidLeafBlock(0)));
    /// # Ok::<(), BuildError>(())
    /// ```
    pub fn build_in_blocks(bounds: &[Aabb3], params: &BuildParams, block: u32) -> Result<Self, BuildError> {
        build::build(bounds, params, block, 1)
    }

    /// Builds over triangles for leaves tested `block` at a time: the tree whose small
    /// subtrees a [`TriangleBlas`](crate::TriangleBlas) gathers into its leaves (a BLAS
    /// keeps larger nodes whole while it builds, and splits them as this build does where
    /// its reinsertion rounds run). A node of at most `block` triangles (and at most the
    /// leaf size) is a leaf, unsplit: one leaf test takes them all. Every [strategy](BuildStrategy) works, the
    /// [spatial-split](BuildStrategy::Spatial) one included, which cuts the triangles. Slot
    /// ids are the triangles' indices; unusable triangles (not
    /// [usable](crate::Triangle::is_usable): NaN, infinite or past
    /// [`MAX_COORDINATE`](crate::Triangle::MAX_COORDINATE) corners, degenerate) are left out
    /// and counted by [`Bvh::excluded`].
    ///
    /// ```
    /// use accel_core::{BuildParams, Bvh, Triangle, Vec3};
    /// // A floor and a post standing on it.
    /// let floor = Triangle::new(Vec3::new(-9.0, 0.0, -9.0), Vec3::new(9.0, 0.0, -9.0), Vec3::new(0.0, 0.0, 9.0));
    /// let post = Triangle::new(Vec3::ZERO, Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, 3.0, 0.0));
    /// let bvh = Bvh::build_triangles(&[floor, post], &BuildParams::spatial(), 4)?;
    /// assert_eq!(bvh.primitive_count(), 2);
    /// assert!(bvh.has_spatial_splits() && bvh.references() >= 2);
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn build_triangles(
        triangles: &[crate::Triangle],
        params: &BuildParams,
        block: u32,
    ) -> Result<Self, BuildError> {
        Self::build_triangles_over(triangles, &crate::blas::usable_bounds(triangles), params, block, block)
    }

    /// [`Self::build_triangles`] over the triangles' usable bounds, made by the caller
    /// (which reads them again).
    pub(crate) fn build_triangles_over(
        triangles: &[crate::Triangle],
        bounds: &[Aabb3],
        params: &BuildParams,
        block: u32,
        whole: u32,
    ) -> Result<Self, BuildError> {
        let clip = |id: u32, within: &Aabb3, axis: usize, at: f32| {
            triangles[id as usize].split_bounds(within, axis, at)
        };
        spatial::build(bounds, &clip, params, block, whole)
    }

    /// Whether the tree was built with [spatial splits](BuildStrategy::Spatial): then a
    /// primitive may sit in more than one leaf, and a leaf's box holds the part of each
    /// primitive it stands for rather than the primitive's whole box.
    #[inline]
    pub fn has_spatial_splits(&self) -> bool {
        matches!(self.params.strategy, BuildStrategy::Spatial { .. })
    }

    /// Slots that name a primitive ([`Bvh::PADDING`] not counted): the primitive count,
    /// plus the copies a [spatial-split](BuildStrategy::Spatial) build made. Counts them.
    pub fn references(&self) -> usize {
        self.indices.iter().filter(|&&id| id != Self::PADDING).count()
    }

    /// The nodes; index 0 is the root, children follow their parents.
    #[inline]
    pub fn nodes(&self) -> &[BvhNode] {
        &self.nodes
    }

    /// What a slot that no leaf holds contains: a [`TriangleBlas`](crate::TriangleBlas)'s
    /// tree starts each leaf at a packet of four slots, and the slots between its leaves
    /// hold this.
    pub const PADDING: u32 = u32::MAX;

    /// The primitive indices that leaves refer to by slot (the leaves' ranges, in order).
    /// A tree [`Bvh::build`] returns holds no other slots; a
    /// [`TriangleBlas`](crate::TriangleBlas)'s has [`Bvh::PADDING`] between its leaves, so
    /// that each leaf starts a packet.
    #[inline]
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// The root node.
    #[inline]
    pub fn root(&self) -> &BvhNode {
        // The builder always pushes the root.
        &self.nodes[0]
    }

    /// Bounds of everything in the tree (empty for an empty tree).
    #[inline]
    pub fn bounds(&self) -> Aabb3 {
        self.root().bounds()
    }

    /// Primitives in the tree (excluded ones not counted).
    #[inline]
    pub fn primitive_count(&self) -> usize {
        self.input_count.saturating_sub(self.excluded) as usize
    }

    /// Primitives the build was given, excluded ones included.
    #[inline]
    pub fn input_count(&self) -> usize {
        self.input_count as usize
    }

    /// Primitives left out because their box was NaN, infinite or empty.
    #[inline]
    pub fn excluded(&self) -> usize {
        self.excluded as usize
    }

    /// Depth of the deepest leaf (root = 0); never above [`MAX_DEPTH`].
    #[inline]
    pub fn depth(&self) -> u32 {
        self.max_depth
    }

    /// The parameters it was built with.
    #[inline]
    pub fn params(&self) -> &BuildParams {
        &self.params
    }

    /// Memory held by nodes and indices, in bytes.
    #[inline]
    pub fn bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<BvhNode>() + self.indices.len() * 4
    }

    /// Visits, in depth-first order, every leaf whose bounds pass `node_test` (inner nodes
    /// are descended when their bounds pass), calling `leaf` with its slot range. Stops
    /// early when `leaf` returns `true`. Allocates nothing.
    #[inline]
    pub fn for_each_leaf<S: TraversalStats>(
        &self,
        mut node_test: impl FnMut(&Aabb3) -> bool,
        mut leaf: impl FnMut(std::ops::Range<usize>, &mut S) -> bool,
        stats: &mut S,
    ) {
        let mut walker = OverlapWalker::new();
        while let Some(range) = walker.next_leaf(self, &mut node_test, stats) {
            if leaf(range, stats) {
                return;
            }
        }
    }
}

/// The sizes and alignments of the BVH types a file stores in place, and the wide
/// node's shape: part of a file's layout fingerprint.
pub(crate) fn stored_layout() -> [u64; 4] {
    [
        std::mem::size_of::<wide::WideNode>() as u64,
        std::mem::align_of::<wide::WideNode>() as u64,
        wide::WIDTH as u64,
        wide::PACKET_LANES as u64,
    ]
}
