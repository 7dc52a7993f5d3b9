//! Traversal counters (opt-in, free when off) and structure statistics.

use super::{Bvh, NodeKind};

/// Receives traversal events. Every method defaults to nothing, so [`NoStats`] compiles
/// away entirely: the plain query functions pass it, the `_with_stats` forms take yours.
pub trait TraversalStats {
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
}

/// The zero-sized "no statistics" sink.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoStats;

impl TraversalStats for NoStats {}

/// Counts of one or more queries' traversal work.
///
/// ```
/// use accel_core::{Aabb3, EntityTlas, BuildParams, QueryStats, Vec3};
/// let tlas = EntityTlas::build(&[Aabb3::new(Vec3::ZERO, Vec3::ONE)], &BuildParams::median())?;
/// let mut stats = QueryStats::default();
/// let mut out = [0u32; 4];
/// tlas.query_point_with_stats(Vec3::splat(0.5), &mut out, &mut stats);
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
