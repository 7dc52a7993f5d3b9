//! What scene queries return: hits of rays and paths, and triangles found by shapes.

use super::{InstanceId, MeshId};
use crate::Hit;

/// A world ray's hit in a scene: the instance, its mesh, and the [`Hit`] on that mesh
/// (whose `t` is the world ray's parameter too, see
/// [`Instance::object_ray`](crate::Instance::object_ray); whose triangle is the mesh's
/// input-order id).
///
/// The world triangle hit, and so its geometric normal, is one call away:
/// [`Scene::triangle`](crate::Scene::triangle)`(hit.scene_triangle())`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneHit {
    /// The instance hit.
    pub instance: InstanceId,
    /// The mesh that instance places.
    pub mesh: MeshId,
    /// The hit on the instance's mesh: triangle id, `t`, barycentrics.
    pub hit: Hit,
}

impl SceneHit {
    /// The triangle hit, as shape queries name it: instance and input-order triangle id.
    #[inline]
    pub fn scene_triangle(&self) -> SceneTriangle {
        SceneTriangle { instance: self.instance, triangle: self.hit.triangle }
    }
}

/// The first hit along a polyline path: which segment, how far along the path, and the
/// [`SceneHit`] of that segment's ray (`hit.hit.t` is the distance from the segment's
/// start).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathHit {
    /// Index of the segment hit (segment `i` runs from point `i` to point `i + 1`).
    pub segment: u32,
    /// Distance along the whole path: the earlier segments' lengths plus the hit's `t`.
    pub distance: f32,
    /// The hit of the segment.
    pub hit: SceneHit,
}

/// A triangle of the world: triangle `triangle` of the mesh that instance `instance`
/// places. What shape queries on a [`Scene`](crate::Scene) return.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SceneTriangle {
    /// The instance.
    pub instance: InstanceId,
    /// The triangle, by its index in the instance's mesh.
    pub triangle: u32,
}
