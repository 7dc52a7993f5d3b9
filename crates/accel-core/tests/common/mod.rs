//! The agreement rule shared by the property tests (and mirrored by `accel validate`).

#![allow(dead_code)]

pub mod saved;

use accel_core::{Aabb3, BuildParams, Ray, Triangle, TriangleBlas, Vec3, reference};
use proptest::prelude::*;

/// Barycentric distance from an edge below which a hit is "grazing": f32 rounding of
/// `u`, `v` and `u + v` can accept a point just outside the triangle that the (exact) box
/// test then rightly prunes.
pub const GRAZING: f32 = 1.0 / 65_536.0;

/// True for a hit within [`GRAZING`] of an edge.
pub fn grazing(u: f32, v: f32) -> bool {
    u.min(v).min(1.0 - u - v) <= GRAZING
}

/// Absolute tolerance on `t` for comparing two triangles' hits: the rounding error of a
/// ray–triangle `t` grows with the magnitude of the coordinates involved (origin and
/// corners, in units of the direction's length), not with `t` alone. `2^-17` of that
/// magnitude is a few dozen ulps.
pub fn t_tolerance(tris: &[Triangle], ray: &Ray, t: f32) -> f32 {
    let extent = tris.iter().fold(0.0f32, |m, tri| {
        m.max(tri.bounds().min.abs().max_element()).max(tri.bounds().max.abs().max_element())
    });
    let magnitude = t.abs() + (ray.origin.abs().max_element() + extent) / ray.direction().length();
    magnitude * (1.0 / 131_072.0)
}

/// Each triangle's bounds, or the empty box for one that is not usable: the boxes a BLAS
/// is built over.
pub fn usable_bounds(triangles: &[Triangle]) -> Vec<Aabb3> {
    triangles.iter().map(|t| if t.is_usable() { t.bounds() } else { Aabb3::EMPTY }).collect()
}

/// Proptest cases: `PROPTEST_CASES` from the environment when set (for long local runs),
/// else `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Checks a BVH closest hit against the brute-force one. The rule (also `accel validate`'s):
///
/// - the same triangle gives the same `t`, `u`, `v`, bit for bit;
/// - a different triangle is a tie: its own test gives the BVH's `t`, and that `t` is
///   within [`t_tolerance`] of the brute-force minimum (coplanar triangles round the same
///   point to `t`s a few ulps apart, and the box test may prune the one whose rounded `t`
///   fell below the box's exact entry);
/// - the BVH may miss (or hit farther) only when the brute-force hit is grazing — within
///   [`GRAZING`] of an edge in barycentric terms — or within the tolerance of either
///   end of the ray's range (`t_min` or `t_max`), where rounding decides either way.
pub fn assert_same_closest(tris: &[Triangle], blas: &TriangleBlas, ray: &Ray) -> Result<(), TestCaseError> {
    let got = blas.closest_hit(ray);
    let twin = reference::TriangleBlas::new(tris, blas.intersector());
    let want = twin.closest_hit(ray);
    let excusable = |w: &accel_core::Hit| {
        let tol = t_tolerance(tris, ray, w.t);
        grazing(w.u, w.v) || ray.t_max - w.t <= tol || w.t - ray.t_min <= tol
    };
    if let Some(g) = got {
        let own = tris[g.triangle as usize].intersect_with(blas.intersector(), ray, ray.t_max);
        prop_assert_eq!(
            own.map(|h| (h.t, h.u, h.v)),
            Some((g.t, g.u, g.v)),
            "bvh hit is not its triangle's own"
        );
    }
    match (got, want) {
        (None, None) => {}
        (Some(g), Some(w)) if g.triangle == w.triangle => {
            prop_assert_eq!((g.t, g.u, g.v), (w.t, w.u, w.v));
        }
        (Some(g), Some(w)) => {
            prop_assert!(g.t >= w.t, "bvh {:?} nearer than brute {:?}", g, w);
            prop_assert!(
                g.t - w.t <= t_tolerance(tris, ray, w.t) || excusable(&w),
                "bvh {:?} vs brute {:?}",
                g,
                w
            );
        }
        (None, Some(w)) => prop_assert!(excusable(&w), "bvh missed brute {:?} for {:?}", w, ray),
        (Some(g), None) => prop_assert!(false, "bvh hit {:?} that brute force misses for {:?}", g, ray),
    }
    let any = blas.any_hit(ray).is_some();
    if any != twin.any_hit(ray).is_some() {
        prop_assert!(!any, "any-hit found what brute force does not for {:?}", ray);
        // Every brute-force hit must then be excusable.
        for tri in tris.iter().filter(|t| t.is_usable()) {
            if let Some(h) = tri.intersect_with(blas.intersector(), ray, ray.t_max) {
                let w = accel_core::Hit { t: h.t, u: h.u, v: h.v, triangle: 0 };
                prop_assert!(excusable(&w), "any-hit missed {:?} for {:?}", h, ray);
            }
        }
    }
    Ok(())
}

/// Every builder and the high-quality mode (SAH + reinsertion), with small leaves and
/// bins too so that deep trees appear in small inputs. The spatial-split builds need
/// triangles: a test over boxes takes [`BuildParams::for_boxes`] of each.
pub fn all_params() -> [BuildParams; 8] {
    [
        BuildParams::median(),
        BuildParams::sah(),
        BuildParams::sah().with_bins(8).with_max_leaf_size(1),
        BuildParams::median().with_max_leaf_size(2),
        BuildParams::high_quality(),
        BuildParams::high_quality().with_max_leaf_size(1),
        BuildParams::spatial(),
        BuildParams::spatial().with_bins(8).with_max_leaf_size(1).with_reinsertion(2),
    ]
}

/// A coordinate scale from 1e-6 to 1e6, so every test runs at many magnitudes.
pub fn scale() -> impl Strategy<Value = f32> {
    prop_oneof![Just(1e-30f32), Just(1e-6), Just(1e-3), Just(1.0), Just(1e3), Just(1e6), Just(1e30)]
}

/// Coordinates on a coarse grid half the time, so that shared planes, touching boxes and
/// axis-aligned edges are common instead of measure-zero.
pub fn coord() -> impl Strategy<Value = f32> {
    prop_oneof![(-8i32..=8).prop_map(|i| i as f32 * 0.25), -2.0f32..2.0]
}

pub fn point() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

pub fn boxes() -> impl Strategy<Value = Vec<Aabb3>> {
    let one = prop_oneof![
        // Ordinary boxes, possibly flat or a single point.
        (point(), point()).prop_map(|(a, b)| Aabb3::from_segment(a, b)),
        // All equal boxes (and so coincident centroids).
        Just(Aabb3::new(Vec3::splat(-0.5), Vec3::splat(0.5))),
        // Nested boxes sharing a centroid.
        (0.0f32..1.0).prop_map(|r| Aabb3::new(Vec3::splat(-r), Vec3::splat(r))),
    ];
    (proptest::collection::vec(one, 0..120), scale())
        .prop_map(|(v, s)| v.into_iter().map(|b| Aabb3::new(b.min * s, b.max * s)).collect())
}

pub fn triangles() -> impl Strategy<Value = Vec<Triangle>> {
    let one = prop_oneof![
        4 => (point(), point(), point()).prop_map(|(a, b, c)| Triangle::new(a, b, c)),
        // Zero area: a repeated corner.
        1 => (point(), point()).prop_map(|(a, b)| Triangle::new(a, b, a)),
        // Needle: collinear corners.
        1 => (point(), point(), 0.0f32..1.0).prop_map(|(a, b, f)| Triangle::new(a, a.lerp(b, f), b)),
        // Small triangles around a shared centroid.
        1 => (0.01f32..0.5).prop_map(|r| Triangle::new(Vec3::new(-r, -r, 0.0), Vec3::new(r, -r, 0.0), Vec3::new(0.0, 2.0 * r, 0.0))),
    ];
    (proptest::collection::vec(one, 0..120), scale())
        .prop_map(|(v, s)| v.into_iter().map(|t| Triangle::new(t.v0 * s, t.v1 * s, t.v2 * s)).collect())
}

/// Directions with zero components of either sign in a good share of cases.
pub fn direction() -> impl Strategy<Value = Vec3> {
    let component = prop_oneof![3 => -1.0f32..1.0, 1 => Just(0.0f32), 1 => Just(-0.0f32), 1 => Just(1.0f32)];
    (component.clone(), component.clone(), component)
        .prop_map(|(x, y, z)| Vec3::new(x, y, z))
        .prop_map(|d| if d == Vec3::ZERO { Vec3::X } else { d })
}

pub fn ray(s: f32) -> impl Strategy<Value = Ray> {
    (
        point(),
        direction(),
        prop_oneof![Just(f32::INFINITY), 0.0f32..4.0],
        prop_oneof![3 => Just(0.0f32), 1 => 0.0f32..1.0],
    )
        .prop_map(move |(o, d, t_max, t_min)| Ray::with_range(o * s, d, t_min * s, t_max * s))
}

pub fn sorted(mut v: Vec<u32>) -> Vec<u32> {
    v.sort_unstable();
    v
}
