//! Counters of scene queries: the TLAS and BLAS levels apart.

use crate::bvh::{NoStats, QueryStats, TraversalStats};

/// Receives a scene walk's events, level by level: what every `Scene::*_with_stats`
/// method takes, as [`TraversalStats`] is for one-level structures. A [`SceneStats`] of any
/// two sinks is one; so is a `&mut` of one (to keep the counts of an iterator).
pub trait SceneTraversalStats {
    /// The sink of the TLAS walk (over instances).
    type Tlas: TraversalStats;
    /// The sink of the BLAS walks (over each reached instance's triangles), which hears
    /// [`TraversalStats::instance`] before each.
    type Blas: TraversalStats;
    /// Both sinks, to be filled side by side.
    fn levels(&mut self) -> (&mut Self::Tlas, &mut Self::Blas);
}

/// Counts of a scene query, the two levels apart: `SceneStats` (of [`QueryStats`]) for
/// figures, `SceneStats<NodeRecorder, NodeRecorder>` to record which nodes of which
/// instance a walk entered, `SceneStats<NoStats, NoStats>` for nothing.
///
/// A walk that counts walks the structure the plain query reads: in a scene with
/// [baked](crate::Scene::baked_instances) instances, the TLAS over the merged BLAS and the
/// kept instances (the plain query skips that TLAS when it holds the merged BLAS alone,
/// as it skips a one-instance scene's). A walk that records its nodes walks the instances,
/// never the merged BLAS (the nodes it names are those of the user's BVHs), so in a baked
/// scene its counts are those of the instance walk.
///
/// ```
/// use accel_core::{Affine3A, BuildParams, NodeRecorder, Ray, SceneBuilder, SceneStats, Vec3};
/// let mut builder = SceneBuilder::new(BuildParams::sah());
/// let quad = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)], &[[0, 1, 2]])?;
/// builder.add_instance(quad, Affine3A::from_translation(Vec3::new(5.0, 0.0, 0.0)))?;
/// let scene = builder.build()?;
/// let ray = Ray::new(Vec3::new(5.6, 0.2, 1.0), -Vec3::Z);
///
/// let mut counts: SceneStats = SceneStats::default();
/// assert!(scene.closest_hit_with_stats(&ray, &mut counts).is_some());
/// assert_eq!(counts.tlas.candidates, 1); // one instance's BLAS was walked
///
/// let mut recorded = SceneStats::<NodeRecorder, NodeRecorder>::default();
/// scene.closest_hit_with_stats(&ray, &mut recorded);
/// assert_eq!(recorded.blas.visits.first().and_then(|v| v.instance).map(|i| i.0), Some(0));
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneStats<T = QueryStats, B = QueryStats> {
    /// TLAS walk: nodes visited, leaves, instance tests (`primitive_tests`) and instances
    /// whose BLAS was entered (`candidates`).
    pub tlas: T,
    /// BLAS walks summed over the instances entered; `primitive_tests` are triangle tests.
    pub blas: B,
}

impl<T: TraversalStats, B: TraversalStats> SceneTraversalStats for SceneStats<T, B> {
    type Tlas = T;
    type Blas = B;
    #[inline(always)]
    fn levels(&mut self) -> (&mut T, &mut B) {
        (&mut self.tlas, &mut self.blas)
    }
}

impl<S: SceneTraversalStats + ?Sized> SceneTraversalStats for &mut S {
    type Tlas = S::Tlas;
    type Blas = S::Blas;
    #[inline(always)]
    fn levels(&mut self) -> (&mut S::Tlas, &mut S::Blas) {
        (**self).levels()
    }
}

/// The "no statistics" scene sink (zero-sized), what the plain scene queries pass.
pub(crate) type NoSceneStats = SceneStats<NoStats, NoStats>;

impl SceneStats {
    /// Adds another query's counts to these.
    pub fn accumulate(&mut self, other: &SceneStats) {
        self.tlas.accumulate(&other.tlas);
        self.blas.accumulate(&other.blas);
    }

    /// Nodes visited at both levels.
    pub fn nodes_visited(&self) -> u64 {
        self.tlas.nodes_visited + self.blas.nodes_visited
    }

    /// Leaves visited at both levels.
    pub fn leaves_visited(&self) -> u64 {
        self.tlas.leaves_visited + self.blas.leaves_visited
    }
}

/// Counters of path queries, with the prune audit: how many instances each stage kept.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PathStats {
    /// Segments examined (up to and including the one hit).
    pub segments: u64,
    /// Instances whose world box overlapped a segment's envelope.
    pub envelope_candidates: u64,
    /// Of those, instances whose box lies within the radius of the segment (capsule).
    pub capsule_candidates: u64,
    /// Of those, instances whose triangles the segment really hit.
    pub exact_hits: u64,
    /// TLAS traversal work.
    pub tlas: QueryStats,
    /// BLAS traversal work (`primitive_tests` are triangle tests).
    pub blas: QueryStats,
}

impl PathStats {
    /// Adds another query's counts to these.
    pub fn accumulate(&mut self, o: &PathStats) {
        self.segments += o.segments;
        self.envelope_candidates += o.envelope_candidates;
        self.capsule_candidates += o.capsule_candidates;
        self.exact_hits += o.exact_hits;
        self.tlas.accumulate(&o.tlas);
        self.blas.accumulate(&o.blas);
    }
}
