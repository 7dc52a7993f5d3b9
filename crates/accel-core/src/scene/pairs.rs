//! Pairs in a scene: instances whose world bounds overlap (the broadphase), and the world
//! triangles of different instances that intersect (the narrow phase), within one scene
//! or between two.

use super::{InstanceId, Scene, SceneTraversalStats, SceneTriangle};
use crate::bvh::NoStats;
use crate::{Affine3A, TraversalStats};

impl Scene {
    /// Calls `f(a, b)` for every pair of instances whose world bounds overlap, `a < b`,
    /// each pair once: the TLAS walked against itself
    /// ([`EntityTlas::for_each_pair`](crate::EntityTlas::for_each_pair)). Allocates nothing.
    #[inline]
    pub fn for_each_instance_pair(&self, f: impl FnMut(InstanceId, InstanceId)) {
        self.for_each_instance_pair_with_stats(f, &mut NoStats);
    }

    /// [`Self::for_each_instance_pair`], counting the TLAS walk into `stats`.
    #[inline]
    pub fn for_each_instance_pair_with_stats<S: TraversalStats>(
        &self,
        mut f: impl FnMut(InstanceId, InstanceId),
        stats: &mut S,
    ) {
        self.tlas.for_each_pair_with_stats(|a, b| f(InstanceId(a), InstanceId(b)), stats);
    }

    /// Calls `f(a, b)` for every instance `a` of this scene and `b` of `other` whose world
    /// bounds overlap (both scenes in one world). Allocates nothing.
    #[inline]
    pub fn for_each_instance_pair_between(&self, other: &Scene, f: impl FnMut(InstanceId, InstanceId)) {
        self.for_each_instance_pair_between_with_stats(other, f, &mut NoStats);
    }

    /// [`Self::for_each_instance_pair_between`], counting the TLAS walk into `stats`.
    #[inline]
    pub fn for_each_instance_pair_between_with_stats<S: TraversalStats>(
        &self,
        other: &Scene,
        mut f: impl FnMut(InstanceId, InstanceId),
        stats: &mut S,
    ) {
        self.tlas.for_each_pair_between_with_stats(
            &other.tlas,
            &Affine3A::IDENTITY,
            |a, b| f(InstanceId(a), InstanceId(b)),
            stats,
        );
    }

    /// Calls `f(a, b)` for every pair of world triangles of different instances that
    /// intersect (exactly, touching included:
    /// [`Triangle::intersects_triangle`](crate::Triangle::intersects_triangle)),
    /// `a.instance < b.instance`: where the
    /// objects of a world collide or interpenetrate. The instance pairs come from the TLAS
    /// walked against itself; each pair's meshes are then walked together, the second
    /// carried into the first's object space (intersection does not depend on the space,
    /// so the answer is the world's). Triangles of one instance are never paired (a mesh
    /// touches itself along every shared edge). Allocates nothing.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, SceneBuilder, Vec3};
    /// use accel_core::generate::icosphere;
    /// let ball = icosphere(2);
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// let mesh = builder.add_mesh(&ball.vertices, &ball.indices)?;
    /// for x in [0.0, 1.5, 5.0] {
    ///     builder.add_instance(mesh, Affine3A::from_translation(Vec3::new(x, 0.0, 0.0)))?;
    /// }
    /// let scene = builder.build()?;
    /// let mut instances = std::collections::BTreeSet::new();
    /// scene.for_each_intersecting_pair(|a, b| { instances.insert((a.instance.0, b.instance.0)); });
    /// // The first two balls cut each other; the third is alone.
    /// assert_eq!(instances.into_iter().collect::<Vec<_>>(), [(0, 1)]);
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    #[inline]
    pub fn for_each_intersecting_pair(&self, f: impl FnMut(SceneTriangle, SceneTriangle)) {
        self.for_each_intersecting_pair_with_stats(f, &mut super::NoSceneStats::default());
    }

    /// [`Self::for_each_intersecting_pair`], counting both levels' walks into `stats`.
    pub fn for_each_intersecting_pair_with_stats<S: SceneTraversalStats>(
        &self,
        mut f: impl FnMut(SceneTriangle, SceneTriangle),
        stats: &mut S,
    ) {
        let (tlas_stats, blas_stats) = stats.levels();
        self.tlas.for_each_pair_with_stats(
            |a, b| {
                let (a, b) = (InstanceId(a), InstanceId(b));
                intersecting_triangles(self, a, self, b, blas_stats, &mut f);
            },
            tlas_stats,
        );
    }

    /// Calls `f(a, b)` for every world triangle `a` of this scene and `b` of `other` that
    /// intersect (both scenes in one world), as [`Self::for_each_intersecting_pair`] finds
    /// them. Allocates nothing.
    #[inline]
    pub fn for_each_intersecting_pair_between(
        &self,
        other: &Scene,
        f: impl FnMut(SceneTriangle, SceneTriangle),
    ) {
        self.for_each_intersecting_pair_between_with_stats(other, f, &mut super::NoSceneStats::default());
    }

    /// [`Self::for_each_intersecting_pair_between`], counting both levels' walks into
    /// `stats`.
    pub fn for_each_intersecting_pair_between_with_stats<S: SceneTraversalStats>(
        &self,
        other: &Scene,
        mut f: impl FnMut(SceneTriangle, SceneTriangle),
        stats: &mut S,
    ) {
        let (tlas_stats, blas_stats) = stats.levels();
        self.tlas.for_each_pair_between_with_stats(
            &other.tlas,
            &Affine3A::IDENTITY,
            |a, b| intersecting_triangles(self, InstanceId(a), other, InstanceId(b), blas_stats, &mut f),
            tlas_stats,
        );
    }
}

/// The intersecting triangles of instance `a` of `first` and instance `b` of `second`.
fn intersecting_triangles<S: TraversalStats>(
    first: &Scene,
    a: InstanceId,
    second: &Scene,
    b: InstanceId,
    stats: &mut S,
    f: &mut impl FnMut(SceneTriangle, SceneTriangle),
) {
    let (Some(ia), Some(ib)) = (first.instance(a), second.instance(b)) else { return };
    let (Some(ma), Some(mb)) = (first.mesh(ia.mesh), second.mesh(ib.mesh)) else { return };
    ma.for_each_intersecting_pair_with_stats(
        mb,
        &ia.object_from_instance(ib),
        |ta, tb| f(SceneTriangle { instance: a, triangle: ta }, SceneTriangle { instance: b, triangle: tb }),
        stats,
    );
}
