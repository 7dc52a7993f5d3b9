//! Traversal counters (opt-in, free when off) and structure statistics.

use super::{Bvh, NodeKind};

/// Receives traversal events. Every method defaults to nothing, so [`NoStats`] compiles
/// away entirely: the plain query functions pass it, the `_with_stats` forms take yours.
pub trait TraversalStats {
    /// True for sinks that want node identities ([`Self::entered`]). The walks look them
    /// up only then, so counters and [`NoStats`] pay nothing for the feature.
    const RECORDS_NODES: bool = false;
    /// False for sinks that keep nothing ([`NoStats`]): a walk may then take a shortcut
    /// that leaves its counts aside (a scene of one BLAS skips its one-entry TLAS), while
    /// every walk that counts or records walks the whole structure it describes.
    const COUNTS: bool = true;
    /// A node's bounds were tested against the query.
    #[inline(always)]
    fn node(&mut self) {}
    /// A leaf was reached; its primitives are about to be tested.
    #[inline(always)]
    fn leaf(&mut self) {}
    /// One primitive was tested exactly.
    #[inline(always)]
    fn primitive_test(&mut self) {}
    /// One primitive passed its exact test and was reported (or became the closest hit).
    #[inline(always)]
    fn candidate(&mut self) {}
    /// The walk entered binary node `node` (an index into [`Bvh::nodes`]): the root when a
    /// ray walk begins, any other node when its box passed the query's test and the walk
    /// went into it (an inner node) or on to its primitives (a leaf). Called only when
    /// [`Self::RECORDS_NODES`] is true. The wide ray walk tests the boxes of the nodes it
    /// keeps in lanes, so binary nodes it collapsed away are never entered; a lane that
    /// holds a whole subtree of at most eight triangles is one leaf of the walk, and entering it enters every node below it
    /// (all their triangles are tested together), whatever their boxes.
    #[inline(always)]
    fn entered(&mut self, node: u32) {
        let _ = node;
    }
    /// A scene walk is about to walk instance `instance`'s BLAS: the events that follow, up
    /// to the next call, belong to that instance.
    #[inline(always)]
    fn instance(&mut self, instance: crate::InstanceId) {
        let _ = instance;
    }
}

/// A borrowed sink counts into the sink it borrows: how a caller keeps the counts of an
/// iterator it hands its stats to (`tlas.iter_with_stats(shape, &mut stats)`).
impl<T: TraversalStats + ?Sized> TraversalStats for &mut T {
    const RECORDS_NODES: bool = T::RECORDS_NODES;
    const COUNTS: bool = T::COUNTS;
    #[inline(always)]
    fn node(&mut self) {
        (**self).node();
    }
    #[inline(always)]
    fn leaf(&mut self) {
        (**self).leaf();
    }
    #[inline(always)]
    fn primitive_test(&mut self) {
        (**self).primitive_test();
    }
    #[inline(always)]
    fn candidate(&mut self) {
        (**self).candidate();
    }
    #[inline(always)]
    fn entered(&mut self, node: u32) {
        (**self).entered(node);
    }
    #[inline(always)]
    fn instance(&mut self, instance: crate::InstanceId) {
        (**self).instance(instance);
    }
}

/// Counters plus the nodes a walk entered, in order, for tools that show a query's path
/// (the viewer highlights them). It allocates as it records: keep it out of hot paths.
///
/// ```
/// use accel_core::{BuildParams, NodeRecorder, Ray, TriangleBlas, Triangle, Vec3};
/// let tris: Vec<Triangle> = (0..64)
///     .map(|i| {
///         let x = i as f32;
///         Triangle::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 0.0, 0.0), Vec3::new(x, 1.0, 0.0))
///     })
///     .collect();
/// let blas = TriangleBlas::from_triangles(&tris, &BuildParams::sah())?;
/// let mut recorder = NodeRecorder::default();
/// let hit = blas.closest_hit_with_stats(&Ray::new(Vec3::new(10.2, 0.2, 1.0), -Vec3::Z), &mut recorder);
/// assert_eq!(hit.map(|h| h.triangle), Some(10));
/// assert_eq!(recorder.visits.first().map(|v| v.node), Some(0)); // the walk starts at the root
/// assert!(recorder.stats.primitive_tests >= 1);
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NodeRecorder {
    /// The counters, as [`QueryStats`] would count them.
    pub stats: QueryStats,
    /// Every node entered, in the order the walk entered it.
    pub visits: Vec<NodeVisit>,
    current_instance: Option<crate::InstanceId>,
}

/// One node entered by a recorded walk.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NodeVisit {
    /// The instance whose BLAS was being walked (`None` outside a scene's BLAS walk: a
    /// TLAS or a lone BVH).
    pub instance: Option<crate::InstanceId>,
    /// The binary node's index.
    pub node: u32,
}

impl NodeRecorder {
    /// Forgets what was recorded, keeping the capacity.
    pub fn clear(&mut self) {
        self.stats = QueryStats::default();
        self.visits.clear();
        self.current_instance = None;
    }
}

impl TraversalStats for NodeRecorder {
    const RECORDS_NODES: bool = true;
    #[inline]
    fn node(&mut self) {
        self.stats.node();
    }
    #[inline]
    fn leaf(&mut self) {
        self.stats.leaf();
    }
    #[inline]
    fn primitive_test(&mut self) {
        self.stats.primitive_test();
    }
    #[inline]
    fn candidate(&mut self) {
        self.stats.candidate();
    }
    #[inline]
    fn entered(&mut self, node: u32) {
        self.visits.push(NodeVisit { instance: self.current_instance, node });
    }
    #[inline]
    fn instance(&mut self, instance: crate::InstanceId) {
        self.current_instance = Some(instance);
    }
}

/// The zero-sized "no statistics" sink.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoStats;

impl TraversalStats for NoStats {
    const COUNTS: bool = false;
}

/// Counts of one or more queries' traversal work.
///
/// ```
/// use accel_core::{Aabb3, EntityTlas, BuildParams, QueryStats, Vec3};
/// let tlas = EntityTlas::build(&[Aabb3::new(Vec3::ZERO, Vec3::ONE)], &BuildParams::median())?;
/// let mut stats = QueryStats::default();
/// let mut out = [0u32; 4];
/// tlas.query_with_stats(Vec3::splat(0.5), &mut out, &mut stats);
/// assert_eq!((stats.nodes_visited, stats.leaves_visited, stats.candidates), (1, 1, 1));
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryStats {
    /// Nodes whose bounds were tested.
    pub nodes_visited: u64,
    /// Leaves whose primitives were tested.
    pub leaves_visited: u64,
    /// Exact primitive tests (ray–triangle, box–box, …).
    pub primitive_tests: u64,
    /// Primitives reported (for ray queries: hits that became the closest so far).
    pub candidates: u64,
}

impl QueryStats {
    /// Adds another query's counts to these.
    #[inline]
    pub fn accumulate(&mut self, other: &QueryStats) {
        self.nodes_visited += other.nodes_visited;
        self.leaves_visited += other.leaves_visited;
        self.primitive_tests += other.primitive_tests;
        self.candidates += other.candidates;
    }
}

impl TraversalStats for QueryStats {
    #[inline(always)]
    fn node(&mut self) {
        self.nodes_visited += 1;
    }
    #[inline(always)]
    fn leaf(&mut self) {
        self.leaves_visited += 1;
    }
    #[inline(always)]
    fn primitive_test(&mut self) {
        self.primitive_tests += 1;
    }
    #[inline(always)]
    fn candidate(&mut self) {
        self.candidates += 1;
    }
}

/// Figures that describe a built tree.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhStats {
    /// All nodes, inner and leaf.
    pub nodes: usize,
    /// Leaf nodes.
    pub leaves: usize,
    /// Primitives in the tree.
    pub primitives: usize,
    /// Primitives left out of the build (invalid bounds).
    pub excluded: usize,
    /// Depth of the deepest leaf (root = 0).
    pub max_depth: u32,
    /// Mean depth over leaves.
    pub mean_leaf_depth: f64,
    /// `leaf_size_histogram[k]` = number of leaves holding `k` primitives.
    pub leaf_size_histogram: Vec<usize>,
    /// `(Σ_inner A(n) + Σ_leaf A(n)·count(n)) / A(root)`, A = surface area, both cost
    /// constants 1 (tinybvh's convention); 0 for an empty tree or a root of zero area.
    pub sah_cost: f64,
    /// Bytes of nodes and primitive indices.
    pub bytes: usize,
}

impl Bvh {
    /// Computes the structure statistics (one pass over the nodes).
    pub fn stats(&self) -> BvhStats {
        let mut leaves = 0usize;
        let mut depth_sum = 0u64;
        let mut histogram = vec![0usize; 1];
        // Depth of each node, filled top-down (children follow parents).
        let mut depth = vec![0u32; self.nodes.len()];
        for (i, node) in self.nodes.iter().enumerate() {
            match node.kind() {
                NodeKind::Inner { left, right } => {
                    depth[left as usize] = depth[i] + 1;
                    depth[right as usize] = depth[i] + 1;
                }
                NodeKind::Leaf(range) => {
                    let count = range.len();
                    leaves += 1;
                    depth_sum += depth[i] as u64;
                    if histogram.len() <= count {
                        histogram.resize(count + 1, 0);
                    }
                    histogram[count] += 1;
                }
            }
        }
        BvhStats {
            nodes: self.nodes.len(),
            leaves,
            primitives: self.primitive_count(),
            excluded: self.excluded(),
            max_depth: self.max_depth,
            mean_leaf_depth: if leaves == 0 { 0.0 } else { depth_sum as f64 / leaves as f64 },
            leaf_size_histogram: histogram,
            sah_cost: self.sah_cost(),
            bytes: self.bytes(),
        }
    }
}
