//! Where rays come from: the default camera (shared by `trace --camera` and `render`) and
//! seeded random rays.

use accel_core::generate::SplitMix64;
use accel_core::{Aabb3, Ray, Vec3};

/// A pinhole camera.
pub struct Camera {
    eye: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    tan_half_fov: f32,
}

impl Camera {
    /// Looks at the middle of `bounds` from above and to the side, far enough back that
    /// the bounding sphere fills the view; 50° vertical field of view, +y up.
    pub fn framing(bounds: &Aabb3) -> Self {
        let (centre, radius) = if bounds.is_valid() {
            (bounds.centroid(), (bounds.extent().length() * 0.5).max(1e-6))
        } else {
            (Vec3::ZERO, 1.0)
        };
        let tan_half_fov = 25f32.to_radians().tan();
        let back = Vec3::new(0.5, 0.7, 0.8).normalize();
        let eye = centre + back * (radius / tan_half_fov.atan().sin()) * 0.62;
        let forward = (centre - eye).normalize();
        let right = forward.cross(Vec3::Y).normalize();
        let up = right.cross(forward);
        Self { eye, forward, right, up, tan_half_fov }
    }

    /// The unit-direction ray through the centre of pixel (`x`, `y`) of a `w` × `h` image
    /// (row 0 at the top).
    pub fn ray(&self, x: u32, y: u32, w: u32, h: u32) -> Ray {
        let aspect = w as f32 / h.max(1) as f32;
        let sx = ((x as f32 + 0.5) / w as f32 * 2.0 - 1.0) * self.tan_half_fov * aspect;
        let sy = (1.0 - (y as f32 + 0.5) / h as f32 * 2.0) * self.tan_half_fov;
        Ray::new(self.eye, (self.forward + self.right * sx + self.up * sy).normalize())
    }

    /// All primary rays of a `w` × `h` image, row by row.
    pub fn rays(&self, w: u32, h: u32) -> Vec<Ray> {
        (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| self.ray(x, y, w, h)).collect()
    }
}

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
