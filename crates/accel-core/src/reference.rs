//! Brute-force twins of every query: the oracles that tests and `accel validate` compare
//! the BVH answers with. They share the primitive tests with the BVH queries and apply the
//! same rules (invalid boxes and triangles are never returned), but test every primitive.

use crate::blas::Hit;
use crate::triangle::{Intersector, Triangle};
use crate::{Aabb3, Ray};
use glam::Vec3;

/// Ids of valid boxes that contain `p`, ascending.
pub fn point_query(bounds: &[Aabb3], p: Vec3) -> Vec<u32> {
    ids_where(bounds, |b| b.contains_point(p))
}

/// Ids of valid boxes that overlap `query`, ascending.
pub fn aabb_query(bounds: &[Aabb3], query: &Aabb3) -> Vec<u32> {
    ids_where(bounds, |b| b.overlaps(query))
}

/// Ids of [usable](Triangle::is_usable) triangles whose bounds overlap `query`, ascending.
pub fn triangles_overlapping(triangles: &[Triangle], query: &Aabb3) -> Vec<u32> {
    aabb_query(&crate::blas::usable_bounds(triangles), query)
}

/// The closest hit over all [usable](Triangle::is_usable) triangles, the lowest id winning exact
/// ties of `t`.
pub fn closest_hit(triangles: &[Triangle], ray: &Ray, intersector: Intersector) -> Option<Hit> {
    if !ray.is_valid() {
        return None;
    }
    let mut best: Option<Hit> = None;
    for (id, tri) in triangles.iter().enumerate() {
        let t_max = best.map_or(ray.t_max, |b| b.t);
        // Usability is checked only on a hit: the same answer, at a fraction of the cost.
        if let Some(h) = tri.intersect_with(intersector, ray, t_max)
            && tri.is_usable()
        {
            best = Some(Hit { t: h.t, u: h.u, v: h.v, triangle: id as u32 });
        }
    }
    best
}

/// True when any [usable](Triangle::is_usable) triangle is hit in the ray's range.
pub fn any_hit(triangles: &[Triangle], ray: &Ray, intersector: Intersector) -> bool {
    ray.is_valid()
        && triangles
            .iter()
            .any(|tri| tri.intersect_with(intersector, ray, ray.t_max).is_some() && tri.is_usable())
}

fn ids_where(bounds: &[Aabb3], keep: impl Fn(&Aabb3) -> bool) -> Vec<u32> {
    bounds.iter().enumerate().filter(|(_, b)| b.is_valid() && keep(b)).map(|(i, _)| i as u32).collect()
}

/// The closest hit of a world ray over every instance and every usable triangle of its
/// mesh (`meshes[instance.mesh]`), in instance then triangle order, the ray carried into
/// object space exactly as [`Scene`](crate::Scene) does. Instances with empty world
/// bounds (singular transforms) are never hit.
pub fn scene_closest_hit(
    meshes: &[Vec<Triangle>],
    instances: &[crate::Instance],
    ray: &Ray,
    intersector: Intersector,
) -> Option<crate::SceneHit> {
    if !ray.is_valid() {
        return None;
    }
    let mut best: Option<crate::SceneHit> = None;
    for (id, instance) in instances.iter().enumerate() {
        if instance.world_bounds.is_empty() {
            continue;
        }
        let mut local = instance.object_ray(ray);
        local.t_max = best.map_or(ray.t_max, |b| b.t);
        if let Some(h) = meshes.get(instance.mesh as usize).and_then(|m| closest_hit(m, &local, intersector))
        {
            best =
                Some(crate::SceneHit { t: h.t, u: h.u, v: h.v, instance: id as u32, triangle: h.triangle });
        }
    }
    best
}

/// True when a world ray hits any usable triangle of any instance in its range.
pub fn scene_any_hit(
    meshes: &[Vec<Triangle>],
    instances: &[crate::Instance],
    ray: &Ray,
    intersector: Intersector,
) -> bool {
    ray.is_valid()
        && instances.iter().any(|instance| {
            !instance.world_bounds.is_empty()
                && meshes
                    .get(instance.mesh as usize)
                    .is_some_and(|m| any_hit(m, &instance.object_ray(ray), intersector))
        })
}

/// Ids of valid boxes within the capsule's radius of its segment, ascending.
pub fn capsule_query(bounds: &[Aabb3], capsule: &crate::Capsule) -> Vec<u32> {
    ids_where(bounds, |b| capsule.overlaps_aabb(b))
}

/// Ids of usable triangles within the capsule's radius of its segment, ascending.
pub fn capsule_triangles(triangles: &[Triangle], capsule: &crate::Capsule) -> Vec<u32> {
    triangles
        .iter()
        .enumerate()
        .filter(|(_, t)| capsule.touches_triangle(t) && t.is_usable())
        .map(|(i, _)| i as u32)
        .collect()
}

/// The closest hit along the segment `a → b` (`t` = distance from `a`, both ends
/// included), as [`TriangleBlas::intersect_segment`](crate::TriangleBlas::intersect_segment).
pub fn segment_closest_hit(
    triangles: &[Triangle],
    a: Vec3,
    b: Vec3,
    intersector: Intersector,
) -> Option<Hit> {
    crate::segment_ray(a, b).and_then(|r| closest_hit(triangles, &r, intersector))
}

/// The first hit along a polyline path, as [`Scene::trace_path`](crate::Scene::trace_path)
/// computes it, with every instance and triangle tested on every segment.
pub fn path_first_hit(
    meshes: &[Vec<Triangle>],
    instances: &[crate::Instance],
    points: &[Vec3],
    radius: f32,
    intersector: Intersector,
) -> Option<crate::PathHit> {
    let mut travelled = 0.0f32;
    for (i, pair) in points.windows(2).enumerate() {
        if !crate::Capsule::new(pair[0], pair[1], radius).is_valid() {
            return None;
        }
        if let Some(ray) = crate::segment_ray(pair[0], pair[1]) {
            if let Some(h) = scene_closest_hit(meshes, instances, &ray, intersector) {
                return Some(crate::PathHit {
                    segment: i as u32,
                    t: h.t,
                    distance: travelled + h.t,
                    instance: h.instance,
                    triangle: h.triangle,
                    u: h.u,
                    v: h.v,
                });
            }
            travelled += (pair[1] - pair[0]).length();
        }
    }
    None
}
