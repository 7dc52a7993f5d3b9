//! Shape queries on a scene: the world's triangles (each instance's, carried into world
//! space) that touch a point, a box, a capsule or any [`Shape`].

use super::{InstanceId, Scene, SceneStats, SceneTraversalStats, SceneTriangle};
use crate::Shape;
use crate::bvh::{NoStats, OverlapWalker, TraversalStats};

/// Iterator over the [`SceneTriangle`]s a shape query on a [`Scene`] finds, in traversal
/// order: from [`Scene::iter`]. Both walks (the TLAS over instances, then each reached
/// instance's BLAS) live inside it on fixed stacks and advance as it is advanced.
pub struct SceneQueryIter<'a, Q: Shape, S: SceneTraversalStats = SceneStats<NoStats, NoStats>> {
    scene: &'a Scene,
    shape: Q,
    tlas_walker: OverlapWalker,
    /// The instance whose BLAS is being walked, and that walk.
    current: Option<(InstanceId, OverlapWalker)>,
    stats: S,
}

impl<'a, Q: Shape, S: SceneTraversalStats> SceneQueryIter<'a, Q, S> {
    #[inline]
    pub(crate) fn new(scene: &'a Scene, shape: Q, stats: S) -> Self {
        let tlas_walker = if shape.is_valid() { OverlapWalker::new() } else { OverlapWalker::finished() };
        Self { scene, shape, tlas_walker, current: None, stats }
    }

    /// The walks' counts so far.
    #[inline]
    pub fn stats(&self) -> &S {
        &self.stats
    }
}

impl<Q: Shape, S: SceneTraversalStats> Iterator for SceneQueryIter<'_, Q, S> {
    type Item = SceneTriangle;

    fn next(&mut self) -> Option<SceneTriangle> {
        let Self { scene, shape, tlas_walker, current, stats } = self;
        let (tlas_stats, blas_stats) = stats.levels();
        loop {
            if let Some((id, walker)) = current {
                let instance = &scene.instances[id.index()];
                let m = &instance.world_from_object;
                let mesh = &scene.meshes[instance.mesh.index()];
                // The BLAS is walked in object space; a node's box carried into the world
                // holds its triangles' world images, so testing the shape against it prunes
                // soundly, and each triangle is tested where it really is.
                if let Some(slot) = walker.next_slot(
                    mesh.bvh(),
                    &mut |b| shape.may_touch(&b.transformed(m)),
                    &mut |slot| {
                        shape.touches_triangle(&mesh.slot_triangle(slot).transformed(m))
                            && mesh.reports_copy(slot, |b| shape.may_touch(&b.transformed(m)))
                    },
                    blas_stats,
                ) {
                    return Some(SceneTriangle { instance: *id, triangle: mesh.bvh().indices()[slot] });
                }
                *current = None;
            }
            let ids = scene.tlas.bvh().indices();
            let slot = tlas_walker.next_slot(
                scene.tlas.bvh(),
                &mut |b| shape.may_touch(b),
                &mut |slot| shape.touches_box(&scene.instances[ids[slot] as usize].world_bounds),
                tlas_stats,
            )?;
            let id = InstanceId(ids[slot]);
            blas_stats.instance(id);
            *current = Some((id, OverlapWalker::new()));
        }
    }
}

impl Scene {
    /// The one walk behind every form: `f` gets each triangle and returns whether to go on.
    #[inline]
    pub(super) fn visit<Q: Shape, S: SceneTraversalStats>(
        &self,
        shape: &Q,
        stats: &mut S,
        mut f: impl FnMut(SceneTriangle) -> bool,
    ) {
        for found in SceneQueryIter::new(self, shape, stats) {
            if !f(found) {
                return;
            }
        }
    }

    #[inline]
    pub(super) fn walk<Q: Shape, S: SceneTraversalStats>(
        &self,
        shape: Q,
        stats: S,
    ) -> SceneQueryIter<'_, Q, S> {
        SceneQueryIter::new(self, shape, stats)
    }
}
