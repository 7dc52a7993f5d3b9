//! Seeded random rays. The default camera that `trace --camera`, `bench` and `render`
//! share with the viewer is `accel_picture::PinholeCamera::framing`.

use accel_core::generate::SplitMix64;
use accel_core::{Aabb3, Ray, Vec3};

/// `count` rays with origins uniform in `bounds` (grown by 1% so flat scenes work too)
/// and directions uniform on the sphere; the same `seed` gives the same rays.
pub fn random_rays(bounds: &Aabb3, count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    let b = if bounds.is_valid() {
        bounds.expand(bounds.extent().max_element() * 0.01 + 1e-6)
    } else {
        Aabb3::new(Vec3::splat(-1.0), Vec3::ONE)
    };
    (0..count).map(|_| Ray::new(rng.point_in(&b), rng.unit_vector())).collect()
}
