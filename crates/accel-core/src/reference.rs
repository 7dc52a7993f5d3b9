//! Brute-force twins of every structure: the oracles that tests and `accel validate`
//! compare the BVH answers with.
//!
//! Each twin has the name of the structure it checks and the same query methods, so a
//! test reads `assert_eq!(sorted(blas.iter(shape)), reference::TriangleBlas::new(&t,
//! i).query(shape))`. They share the primitive tests with the BVH queries and apply the
//! same rules (invalid boxes and unusable triangles are never returned), but test every
//! primitive; shape queries return ids ascending.
//!
//! ```
//! use accel_core::{reference, Aabb3, BuildParams, EntityTlas, Vec3};
//! let boxes: Vec<Aabb3> =
//!     (0..50).map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 2.0))).collect();
//! let tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
//! let mut ids: Vec<u32> = tlas.iter(Vec3::splat(10.5)).collect();
//! ids.sort();
//! assert_eq!(ids, reference::EntityTlas::new(&boxes).query(Vec3::splat(10.5)));
//! # Ok::<(), accel_core::BuildError>(())
//! ```

use crate::query::{box_distance_squared, search_radius_squared};
use crate::scene::{Instance, InstanceId, PathHit, SceneClosestPoint, SceneHit, SceneTriangle};
use crate::triangle::{Intersector, Triangle};
use crate::{Aabb3, Capsule, ClosestPoint, Hit, Nearest, PrimitiveHit, Ray, Shape, TrianglePoint};
use glam::{Affine3A, Vec3};

/// The twin of [`crate::EntityTlas`]: every box tested.
#[derive(Clone, Copy, Debug)]
pub struct EntityTlas<'a> {
    bounds: &'a [Aabb3],
}

impl<'a> EntityTlas<'a> {
    /// The twin of a TLAS built over `bounds`.
    pub fn new(bounds: &'a [Aabb3]) -> Self {
        Self { bounds }
    }

    /// Ids of the valid boxes that touch `shape`, ascending.
    pub fn query<Q: Shape>(&self, shape: Q) -> Vec<u32> {
        if !shape.is_valid() {
            return Vec::new();
        }
        ids_where(self.bounds, |b| b.is_valid() && shape.touches_box(b))
    }

    /// Every pair `(a, b)`, `a < b`, of valid boxes that overlap, ascending: what
    /// [`crate::EntityTlas::for_each_pair`] finds.
    pub fn pairs(&self) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for (a, ba) in self.bounds.iter().enumerate().filter(|(_, b)| b.is_valid()) {
            for (b, bb) in self.bounds.iter().enumerate().skip(a + 1).filter(|(_, b)| b.is_valid()) {
                if ba.overlaps(bb) {
                    out.push((a as u32, b as u32));
                }
            }
        }
        out
    }

    /// Every pair `(a, b)` of a valid box `a` of this twin and `b` of `other` placed by
    /// `self_from_other` that overlap, ascending: what
    /// [`crate::EntityTlas::for_each_pair_between`] finds.
    pub fn pairs_between(&self, other: &EntityTlas<'_>, self_from_other: &Affine3A) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for (a, ba) in self.bounds.iter().enumerate().filter(|(_, b)| b.is_valid()) {
            for (b, bb) in other.bounds.iter().enumerate().filter(|(_, b)| b.is_valid()) {
                let overlap = if *self_from_other == Affine3A::IDENTITY {
                    ba.overlaps(bb)
                } else {
                    ba.overlaps_placed(bb, self_from_other)
                };
                if overlap {
                    out.push((a as u32, b as u32));
                }
            }
        }
        out
    }

    /// The `k` valid boxes nearest to `p` within `max_distance`, nearest first, equal
    /// distances in id order: what [`crate::EntityTlas::nearest`] writes into a slice of
    /// `k`.
    pub fn nearest(&self, p: Vec3, max_distance: f32, k: usize) -> Vec<Nearest> {
        let Some(limit) = search_radius_squared(p, max_distance) else { return Vec::new() };
        let mut all: Vec<Nearest> = self
            .bounds
            .iter()
            .enumerate()
            .filter(|(_, b)| b.is_valid())
            .map(|(id, b)| (id, box_distance_squared(b, p)))
            .filter(|&(_, d2)| d2 <= limit)
            .map(|(id, d2)| Nearest { id: id as u32, distance: d2.sqrt() as f32 })
            .collect();
        all.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.id.cmp(&b.id)));
        all.truncate(k);
        all
    }
}

/// The twin of [`crate::Bvh`]'s ray walk over primitives of your own: every primitive
/// with a valid box tested, in id order.
#[derive(Clone, Copy, Debug)]
pub struct Bvh<'a> {
    bounds: &'a [Aabb3],
}

impl<'a> Bvh<'a> {
    /// The twin of a tree built over `bounds`.
    pub fn new(bounds: &'a [Aabb3]) -> Self {
        Self { bounds }
    }

    /// The closest hit, `test` called on every primitive with a valid box with the ray's
    /// `t_max` lowered to the closest hit so far (as [`crate::Bvh::closest_hit`] calls it);
    /// the lowest id wins exact ties of `t`.
    pub fn closest_hit<H>(
        &self,
        ray: &Ray,
        mut test: impl FnMut(u32, &Ray) -> Option<(f32, H)>,
    ) -> Option<PrimitiveHit<H>> {
        if !ray.is_valid() {
            return None;
        }
        let mut reach = *ray;
        let mut best = None;
        for id in self.valid_ids() {
            if let Some((t, data)) = test(id, &reach)
                && t >= reach.t_min
                && t < reach.t_max
            {
                reach.t_max = t;
                best = Some(PrimitiveHit { id, t, data });
            }
        }
        best
    }

    /// The lowest-id hit in the ray's range: whether there is any hit is what compares
    /// with [`crate::Bvh::any_hit`] (which hit, not).
    pub fn any_hit<H>(
        &self,
        ray: &Ray,
        mut test: impl FnMut(u32, &Ray) -> Option<(f32, H)>,
    ) -> Option<PrimitiveHit<H>> {
        if !ray.is_valid() {
            return None;
        }
        self.valid_ids().find_map(|id| {
            let (t, data) = test(id, ray)?;
            (t >= ray.t_min && t < ray.t_max).then_some(PrimitiveHit { id, t, data })
        })
    }

    fn valid_ids(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.bounds.len()).filter(|&i| self.bounds[i].is_valid()).map(|i| i as u32)
    }
}

/// The twin of [`crate::TriangleBlas`]: every triangle tested.
#[derive(Clone, Copy, Debug)]
pub struct TriangleBlas<'a> {
    triangles: &'a [Triangle],
    intersector: Intersector,
}

impl<'a> TriangleBlas<'a> {
    /// The twin of a BLAS built over `triangles` with `intersector`.
    pub fn new(triangles: &'a [Triangle], intersector: Intersector) -> Self {
        Self { triangles, intersector }
    }

    /// The closest hit over all [usable](Triangle::is_usable) triangles, the lowest id
    /// winning exact ties of `t`.
    pub fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        if !ray.is_valid() {
            return None;
        }
        let mut best: Option<Hit> = None;
        for (id, tri) in self.triangles.iter().enumerate() {
            let t_max = best.map_or(ray.t_max, |b| b.t);
            // Usability is checked only on a hit: the same answer, at a fraction of the cost.
            if let Some(h) = tri.intersect_with(self.intersector, ray, t_max)
                && tri.is_usable()
            {
                best = Some(Hit { t: h.t, u: h.u, v: h.v, triangle: id as u32 });
            }
        }
        best
    }

    /// The lowest-id usable triangle hit in the ray's range: whether there is any hit is
    /// what compares with [`crate::TriangleBlas::any_hit`] (which hit, not).
    pub fn any_hit(&self, ray: &Ray) -> Option<Hit> {
        if !ray.is_valid() {
            return None;
        }
        self.triangles.iter().enumerate().find_map(|(id, tri)| {
            let h = tri.intersect_with(self.intersector, ray, ray.t_max)?;
            tri.is_usable().then_some(Hit { t: h.t, u: h.u, v: h.v, triangle: id as u32 })
        })
    }

    /// Ids of the usable triangles that touch `shape`, ascending.
    pub fn query<Q: Shape>(&self, shape: Q) -> Vec<u32> {
        if !shape.is_valid() {
            return Vec::new();
        }
        ids_where(self.triangles, |t| t.is_usable() && shape.touches_triangle(t))
    }

    /// Every pair `(a, b)` of a triangle of this twin and one of `other` placed by
    /// `self_from_other` that intersect, ascending: what
    /// [`crate::TriangleBlas::for_each_intersecting_pair`] finds.
    pub fn intersecting_pairs(
        &self,
        other: &TriangleBlas<'_>,
        self_from_other: &Affine3A,
    ) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for (a, ta) in self.triangles.iter().enumerate() {
            for (b, tb) in other.triangles.iter().enumerate() {
                if ta.intersects_placed(tb, self_from_other) {
                    out.push((a as u32, b as u32));
                }
            }
        }
        out
    }

    /// The nearest point of any usable triangle to `p` within `max_distance`, the lowest
    /// id winning exact ties.
    pub fn closest_point(&self, p: Vec3, max_distance: f32) -> Option<ClosestPoint> {
        let limit = search_radius_squared(p, max_distance)?;
        let usable = self.triangles.iter().copied().enumerate().filter(|(_, t)| t.is_usable());
        let (id, near) = nearest_of(usable, p, limit)?;
        Some(closest(id, near))
    }
}

/// The nearest of `triangles` (with their ids) to `p` within `limit` (squared), the first
/// winning exact ties.
fn nearest_of(
    triangles: impl Iterator<Item = (usize, Triangle)>,
    p: Vec3,
    limit: f64,
) -> Option<(u32, TrianglePoint)> {
    let mut best: Option<(u32, TrianglePoint)> = None;
    for (id, t) in triangles {
        let near = t.closest_point(p);
        if near.distance_squared <= limit
            && best.is_none_or(|(_, b)| near.distance_squared < b.distance_squared)
        {
            best = Some((id as u32, near));
        }
    }
    best
}

fn closest(triangle: u32, near: TrianglePoint) -> ClosestPoint {
    ClosestPoint {
        point: near.point,
        distance: near.distance_squared.sqrt() as f32,
        triangle,
        u: near.u,
        v: near.v,
    }
}

/// The twin of [`crate::Scene`]: every instance and every usable triangle of its mesh
/// (`meshes[instance.mesh]`) tested, in instance then triangle order, rays carried into
/// object space exactly as the scene does. Instances without valid world bounds (singular
/// transforms) are never hit or returned.
#[derive(Clone, Copy, Debug)]
pub struct Scene<'a> {
    meshes: &'a [Vec<Triangle>],
    instances: &'a [Instance],
    intersector: Intersector,
    /// The scene whose baked instances the ray twins test in world space.
    baked_by: Option<&'a crate::Scene>,
}

impl<'a> Scene<'a> {
    /// The twin of a scene of `meshes` placed by `instances`, every mesh with `intersector`.
    pub fn new(meshes: &'a [Vec<Triangle>], instances: &'a [Instance], intersector: Intersector) -> Self {
        Self { meshes, instances, intersector, baked_by: None }
    }

    /// The same twin, whose ray queries test the instances `scene` bakes
    /// ([`crate::Scene::is_baked`]) as its ray queries do: each triangle carried into the
    /// world (an identity placement keeps its bits), the world ray as it is. Without it,
    /// every instance is tested in object space, which answers a baked instance within
    /// rounding, not bit for bit.
    pub fn with_baked(self, scene: &'a crate::Scene) -> Self {
        Self { baked_by: Some(scene), ..self }
    }

    /// Instance `id`'s hit of world ray `ray` (closest, or with `ANY` the first in
    /// triangle order), tested where the scene tests it.
    fn instance_hit<const ANY: bool>(
        &self,
        id: InstanceId,
        instance: &Instance,
        mesh: &TriangleBlas<'_>,
        ray: &Ray,
    ) -> Option<Hit> {
        let baked = self.baked_by.is_some_and(|s| s.is_baked(id));
        let m = instance.world_from_object;
        if baked && m != Affine3A::IDENTITY {
            let world: Vec<Triangle> = mesh.triangles.iter().map(|t| t.transformed(&m)).collect();
            let twin = TriangleBlas::new(&world, self.intersector);
            return if ANY { twin.any_hit(ray) } else { twin.closest_hit(ray) };
        }
        let local = instance.object_ray(ray);
        if ANY { mesh.any_hit(&local) } else { mesh.closest_hit(&local) }
    }

    /// The placed instances with their ids and mesh twins.
    fn placed(&self) -> impl Iterator<Item = (InstanceId, &'a Instance, TriangleBlas<'a>)> + '_ {
        self.instances.iter().enumerate().filter(|(_, i)| i.world_bounds.is_valid()).filter_map(|(id, i)| {
            let mesh = self.meshes.get(i.mesh.index())?;
            Some((InstanceId(id as u32), i, TriangleBlas::new(mesh, self.intersector)))
        })
    }

    /// Every pair `(a, b)`, `a < b`, of placed instances whose world bounds overlap,
    /// ascending: what [`crate::Scene::for_each_instance_pair`] finds.
    pub fn instance_pairs(&self) -> Vec<(InstanceId, InstanceId)> {
        let bounds: Vec<Aabb3> = self.instances.iter().map(|i| i.world_bounds).collect();
        EntityTlas::new(&bounds).pairs().into_iter().map(|(a, b)| (InstanceId(a), InstanceId(b))).collect()
    }

    /// Every pair of world triangles of different instances that intersect, the lower
    /// instance first, ascending: what [`crate::Scene::for_each_intersecting_pair`] finds
    /// (every pair of triangles of two instances whose world bounds overlap tested).
    pub fn intersecting_pairs(&self) -> Vec<(SceneTriangle, SceneTriangle)> {
        self.intersecting_pairs_between(self, true)
    }

    /// Every pair of world triangles, `a` of this twin's scene and `b` of `other`'s, that
    /// intersect, ascending: what [`crate::Scene::for_each_intersecting_pair_between`]
    /// finds.
    pub fn intersecting_pairs_between_scenes(
        &self,
        other: &Scene<'_>,
    ) -> Vec<(SceneTriangle, SceneTriangle)> {
        self.intersecting_pairs_between(other, false)
    }

    fn intersecting_pairs_between(
        &self,
        other: &Scene<'_>,
        same: bool,
    ) -> Vec<(SceneTriangle, SceneTriangle)> {
        let mut out = Vec::new();
        for (a, ia, ma) in self.placed() {
            for (b, ib, mb) in other.placed() {
                // The scene pairs the meshes of instances whose world bounds overlap.
                if (same && b <= a) || !ia.world_bounds.overlaps(&ib.world_bounds) {
                    continue;
                }
                for (ta, tb) in ma.intersecting_pairs(&mb, &ia.object_from_instance(ib)) {
                    let first = SceneTriangle { instance: a, triangle: ta };
                    out.push((first, SceneTriangle { instance: b, triangle: tb }));
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// The closest hit of a world ray, the lowest instance winning exact ties of `t`.
    pub fn closest_hit(&self, ray: &Ray) -> Option<SceneHit> {
        if !ray.is_valid() {
            return None;
        }
        let mut best: Option<SceneHit> = None;
        for (id, instance, mesh) in self.placed() {
            let mut within = *ray;
            within.t_max = best.map_or(ray.t_max, |b| b.hit.t);
            if let Some(hit) = self.instance_hit::<false>(id, instance, &mesh, &within) {
                best = Some(SceneHit { instance: id, mesh: instance.mesh, hit });
            }
        }
        best
    }

    /// The first hit in instance then triangle order: whether there is any hit is what
    /// compares with [`crate::Scene::any_hit`].
    pub fn any_hit(&self, ray: &Ray) -> Option<SceneHit> {
        if !ray.is_valid() {
            return None;
        }
        self.placed().find_map(|(id, instance, mesh)| {
            self.instance_hit::<true>(id, instance, &mesh, ray).map(|hit| SceneHit {
                instance: id,
                mesh: instance.mesh,
                hit,
            })
        })
    }

    /// The world's usable triangles that touch `shape` (each carried into world space as
    /// the scene does), ascending by instance then triangle.
    pub fn query<Q: Shape>(&self, shape: Q) -> Vec<SceneTriangle> {
        if !shape.is_valid() {
            return Vec::new();
        }
        let mut found = Vec::new();
        for (id, instance, mesh) in self.placed() {
            for (t, tri) in mesh.triangles.iter().enumerate() {
                if tri.is_usable() && shape.touches_triangle(&tri.transformed(&instance.world_from_object)) {
                    found.push(SceneTriangle { instance: id, triangle: t as u32 });
                }
            }
        }
        found
    }

    /// The nearest point of the world to `p` within `max_distance`, every instance's usable
    /// triangles carried into world space, the first (instance, then triangle) winning
    /// exact ties.
    pub fn closest_point(&self, p: Vec3, max_distance: f32) -> Option<SceneClosestPoint> {
        let limit = search_radius_squared(p, max_distance)?;
        let mut best: Option<(InstanceId, u32, TrianglePoint)> = None;
        for (id, instance, mesh) in self.placed() {
            // Usability is the object-space triangle's, as the BLAS decided it.
            let world = mesh
                .triangles
                .iter()
                .enumerate()
                .filter(|(_, t)| t.is_usable())
                .map(|(i, t)| (i, t.transformed(&instance.world_from_object)));
            let bound = best.map_or(limit, |(_, _, b)| b.distance_squared);
            if let Some((t, near)) = nearest_of(world, p, bound)
                && best.is_none_or(|(_, _, b)| near.distance_squared < b.distance_squared)
            {
                best = Some((id, t, near));
            }
        }
        best.map(|(instance, t, near)| SceneClosestPoint { instance, closest: closest(t, near) })
    }

    /// The first hit along a polyline path, as [`crate::Scene::trace_path`] finds it, with
    /// every instance and triangle tested on every segment.
    pub fn trace_path(&self, points: &[Vec3], radius: f32) -> Option<PathHit> {
        let mut travelled = 0.0f32;
        for (i, pair) in points.windows(2).enumerate() {
            if !Capsule::new(pair[0], pair[1], radius).is_valid() {
                return None;
            }
            if let Some(ray) = Ray::from_segment(pair[0], pair[1]) {
                if let Some(hit) = self.closest_hit(&ray) {
                    return Some(PathHit { segment: i as u32, distance: travelled + hit.hit.t, hit });
                }
                travelled += (pair[1] - pair[0]).length();
            }
        }
        None
    }
}

fn ids_where<T>(items: &[T], keep: impl Fn(&T) -> bool) -> Vec<u32> {
    items.iter().enumerate().filter(|(_, x)| keep(x)).map(|(i, _)| i as u32).collect()
}

/// The twin of [`crate::DynamicTlas`]: a handle table, every live valid box tested.
///
/// Handles follow the same documented rule as the tree's — a new slot at the end, or the
/// most recently freed slot with its generation raised (a slot whose generation would
/// wrap is retired) — so after the same operations both give out the same handles, and a
/// test compares answers directly.
#[derive(Clone, Debug, Default)]
pub struct DynamicTlas {
    /// Per slot: generation, and the box while the entity is alive.
    slots: Vec<(u32, Option<Aabb3>)>,
    free: Vec<u32>,
}

impl DynamicTlas {
    /// An empty twin.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds an entity; its handle.
    pub fn insert(&mut self, bounds: Aabb3) -> crate::EntityHandle {
        if let Some(slot) = self.free.pop() {
            let entry = &mut self.slots[slot as usize];
            entry.1 = Some(bounds);
            return crate::EntityHandle::from_parts(slot, entry.0);
        }
        self.slots.push((0, Some(bounds)));
        crate::EntityHandle::from_parts(self.slots.len() as u32 - 1, 0)
    }

    /// The live entry `handle` names.
    fn entry(&mut self, handle: crate::EntityHandle) -> Option<&mut (u32, Option<Aabb3>)> {
        self.slots
            .get_mut(handle.slot() as usize)
            .filter(|(generation, b)| *generation == handle.generation() && b.is_some())
    }

    /// Takes the entity out; its box, or `None` for a dead handle.
    pub fn remove(&mut self, handle: crate::EntityHandle) -> Option<Aabb3> {
        let entry = self.entry(handle)?;
        let bounds = entry.1.take();
        if let Some(next) = entry.0.checked_add(1) {
            entry.0 = next;
            self.free.push(handle.slot());
        }
        bounds
    }

    /// Moves the entity; false for a dead handle.
    pub fn set_bounds(&mut self, handle: crate::EntityHandle, bounds: Aabb3) -> bool {
        self.entry(handle).map(|e| e.1 = Some(bounds)).is_some()
    }

    /// The entity's box, or `None` for a dead handle.
    pub fn bounds(&self, handle: crate::EntityHandle) -> Option<Aabb3> {
        self.slots.get(handle.slot() as usize).filter(|(g, _)| *g == handle.generation()).and_then(|e| e.1)
    }

    /// Live entities.
    pub fn len(&self) -> usize {
        self.slots.iter().filter(|e| e.1.is_some()).count()
    }

    /// True when no entity is alive.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Handles of the live entities whose valid boxes touch `shape`, ascending.
    pub fn query<Q: Shape>(&self, shape: Q) -> Vec<crate::EntityHandle> {
        if !shape.is_valid() {
            return Vec::new();
        }
        self.slots
            .iter()
            .enumerate()
            .filter_map(|(slot, &(g, b))| b.map(|b| (crate::EntityHandle::from_parts(slot as u32, g), b)))
            .filter(|(_, b)| b.is_valid() && shape.touches_box(b))
            .map(|(h, _)| h)
            .collect()
    }
}
