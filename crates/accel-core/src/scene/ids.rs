//! The ids a scene hands out, and what one instance is.

use crate::{Aabb3, Ray};
use glam::Affine3A;
use std::fmt;

/// A mesh of a [`Scene`](crate::Scene): its index in the order meshes were added.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[repr(transparent)]
pub struct MeshId(pub u32);

/// An instance of a [`Scene`](crate::Scene): its index in the order instances were added
/// (also its entity id in the scene's TLAS).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[repr(transparent)]
pub struct InstanceId(pub u32);

impl MeshId {
    /// The id as an index into [`Scene::meshes`](crate::Scene::meshes).
    #[inline]
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

impl InstanceId {
    /// The id as an index into [`Scene::instances`](crate::Scene::instances).
    #[inline]
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

impl fmt::Display for MeshId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

impl fmt::Display for InstanceId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// One placement of a mesh in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// The mesh it places.
    pub mesh: MeshId,
    /// Object space to world space.
    pub world_from_object: Affine3A,
    /// World space to object space: the cached inverse of `world_from_object`.
    pub object_from_world: Affine3A,
    /// The mesh's bounds carried into world space ([`Aabb3::transformed`]); empty when
    /// the transform is not finite or not invertible, so that such an instance is left out
    /// of the TLAS and never hit.
    pub world_bounds: Aabb3,
}

impl Instance {
    /// Places `mesh`, whose object-space bounds are `object_bounds`, with
    /// `world_from_object`.
    pub(crate) fn new(mesh: MeshId, world_from_object: Affine3A, object_bounds: Aabb3) -> Self {
        let invertible = world_from_object.is_finite() && world_from_object.matrix3.determinant() != 0.0;
        let object_from_world = if invertible { world_from_object.inverse() } else { Affine3A::ZERO };
        let world_bounds = if invertible && object_from_world.is_finite() {
            object_bounds.transformed(&world_from_object)
        } else {
            Aabb3::EMPTY
        };
        Self { mesh, world_from_object, object_from_world, world_bounds }
    }

    /// The transform from `other`'s object space to this instance's: how `other`'s mesh
    /// lies against this one's (what the scene's triangle pairs test in).
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, SceneBuilder, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// let tri = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::Y], &[[0, 1, 2]])?;
    /// builder.add_instance(tri, Affine3A::from_translation(Vec3::X))?;
    /// builder.add_instance(tri, Affine3A::from_translation(Vec3::new(3.0, 0.0, 0.0)))?;
    /// let scene = builder.build()?;
    /// let [a, b] = scene.instances() else { unreachable!() };
    /// assert_eq!(a.object_from_instance(b).transform_point3(Vec3::ZERO), Vec3::new(2.0, 0.0, 0.0));
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    #[inline]
    pub fn object_from_instance(&self, other: &Instance) -> Affine3A {
        self.object_from_world * other.world_from_object
    }

    /// The world ray `ray` in this instance's object space. The direction is transformed
    /// but not renormalised, so `t` means the same point in both spaces and hits of
    /// different instances compare directly.
    /// An instance placed with the identity transform gets `ray` itself: no matrix
    /// multiply, and signed zeros of the direction kept as they are.
    #[inline]
    pub fn object_ray(&self, ray: &Ray) -> Ray {
        if self.object_from_world == Affine3A::IDENTITY {
            return *ray;
        }
        Ray::with_range(
            self.object_from_world.transform_point3(ray.origin),
            self.object_from_world.transform_vector3(ray.direction()),
            ray.t_min,
            ray.t_max,
        )
    }
}
