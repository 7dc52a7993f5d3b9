//! The agreement rule shared by the property tests (and mirrored by `accel validate`).

#![allow(dead_code)]

use accel_core::{Ray, Triangle};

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
    let magnitude = t.abs() + (ray.origin.abs().max_element() + extent) / ray.direction.length();
    magnitude * (1.0 / 131_072.0)
}

/// Proptest cases: `PROPTEST_CASES` from the environment when set (for long local runs),
/// else `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}
