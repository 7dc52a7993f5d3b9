//! Batches of rays: many rays answered in one call, on all cores with the `parallel`
//! feature, each ray's answer its single query's (so the same at any thread count).
//!
//! A batch is taken [`PACKET_RAYS`] rays at a time, in order. A group that is
//! [`coherent`] — the rays leave from about one place in about one direction, as a
//! camera's tile of pixels does — is walked as one packet: the inner nodes are tested once
//! for the group, each leaf lane ray by ray (all the rays in SIMD lanes against its box),
//! and a leaf that many of the rays reach with the rays in lanes against each triangle
//! (see the wide tree's packet walk and `LeafTest::leaf_of_rays`).
//! Other groups are walked ray by ray. Callers that want the packet speed pass camera rays
//! tile by tile (4 × 4 pixels), not row by row.

use crate::bvh::PacketRays;
use crate::{Aabb3, Hit, Ray, Scene, SceneHit, TriangleBlas, parallel};

/// Rays walked together as one packet: a 4 × 4 tile of camera rays, as many as the packet
/// walk holds. Measured against 8, 32 (8 × 4) and 64 (8 × 8) on primary rays of four real
/// scenes: 16 is fastest on each (see docs/PERFORMANCE.md).
pub(crate) const PACKET_RAYS: usize = crate::bvh::MAX_PACKET;

/// Fewer rays than this (of a packet carried into an instance) are walked one by one: the
/// packet's set-up costs more than it saves.
pub(crate) const MIN_PACKET_RAYS: usize = 4;

/// How far apart (the sine of the angle) the directions of a coherent packet may be from
/// its first ray's: 1/48, about 1.2°. Walked as packets, camera tiles whose rays spread
/// about that far measured faster than ray by ray, and tiles spread much wider slower
/// (docs/PERFORMANCE.md, "Coherent rays: packets").
const MAX_SPREAD_SINE: f32 = 1.0 / 48.0;

/// How far apart the origins of a coherent packet may be, as a fraction of the diagonal of
/// the tree's bounds.
const MAX_ORIGIN_SPREAD: f32 = 1.0 / 64.0;

/// Whether a packet's rays are worth walking together: all valid, their directions
/// within [`MAX_SPREAD_SINE`] of the first ray's (and on its side), their origins within
/// [`MAX_ORIGIN_SPREAD`] of the diagonal of `bounds`. The packet walk also needs the
/// directions' signs to agree on each axis, which its [`Frustum`](crate::bvh::Frustum)
/// checks.
#[inline(always)]
pub(crate) fn coherent<const G: usize>(rays: &PacketRays<G>, bounds: &Aabb3) -> bool {
    let diagonal = if bounds.is_valid() { bounds.extent().length() } else { 0.0 };
    rays.coherent(MAX_SPREAD_SINE, MAX_ORIGIN_SPREAD * diagonal)
}

/// A necessary condition of [`coherent`], on a group's first and last rays only: their
/// directions within [`MAX_SPREAD_SINE`] of each other and on one side. Checked before a
/// packet's lanes are filled, so that a group of random rays goes ray by ray for a few
/// instructions, where filling the lanes and testing every ray costs a sizeable part of
/// a short random walk (docs/PERFORMANCE.md, "Batches of random rays"). The answers are
/// the same whichever way a group goes.
#[inline(always)]
pub(crate) fn may_be_coherent(rays: &[Ray]) -> bool {
    let (Some(first), Some(last)) = (rays.first(), rays.last()) else { return false };
    let (d0, d) = (first.direction(), last.direction());
    let spread = MAX_SPREAD_SINE * MAX_SPREAD_SINE * d.length_squared() * d0.length_squared();
    d.dot(d0) > 0.0 && d.cross(d0).length_squared() <= spread
}

impl TriangleBlas {
    /// `hits[i] = self.closest_hit(&rays[i])` for every ray, in parallel with the
    /// `parallel` feature; returns how many rays were answered: `min(rays.len(),
    /// hits.len())` (give equal lengths). Groups of 16 coherent rays — a camera's 4 × 4
    /// tile of pixels, so hand camera rays over tile by tile — are walked as one packet:
    /// the tree's inner nodes are tested once for the group, its leaves with the rays in
    /// SIMD lanes. Every answer is its single query's hit, bit for bit
    /// (where two triangles are hit at exactly the same `t`, either may be the one, as
    /// for the single query), and the same at any thread count. Allocates nothing
    /// (rayon's pool aside).
    ///
    /// ```
    /// use accel_core::{BuildParams, Ray, Triangle, TriangleBlas, Vec3};
    /// let blas = TriangleBlas::from_triangles(&[Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y)], &BuildParams::sah())?;
    /// let rays: Vec<Ray> = (0..1000).map(|i| Ray::new(Vec3::new(i as f32 / 2000.0, 0.1, 1.0), -Vec3::Z)).collect();
    /// let mut hits = vec![None; rays.len()];
    /// assert_eq!(blas.closest_hit_batch(&rays, &mut hits), 1000);
    /// assert!(hits.iter().zip(&rays).all(|(h, r)| *h == blas.closest_hit(r)));
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn closest_hit_batch(&self, rays: &[Ray], hits: &mut [Option<Hit>]) -> usize {
        parallel::fill_chunks(rays, hits, PACKET_RAYS, |rays, hits| self.packet::<false>(rays, hits))
    }

    /// `hits[i] = self.any_hit(&rays[i])` for every ray (the occlusion query in bulk), as
    /// [`Self::closest_hit_batch`] does: a ray has a hit exactly when its single query
    /// has one, but a packet may meet another of its occluders first.
    pub fn any_hit_batch(&self, rays: &[Ray], hits: &mut [Option<Hit>]) -> usize {
        parallel::fill_chunks(rays, hits, PACKET_RAYS, |rays, hits| self.packet::<true>(rays, hits))
    }
}

impl Scene {
    /// `hits[i] = self.closest_hit(&rays[i])` for every world ray, in parallel with the
    /// `parallel` feature; returns how many rays were answered: `min(rays.len(),
    /// hits.len())`. Coherent groups of 16 (a camera's 4 × 4 tiles) walk the TLAS and each
    /// instance's BLAS as packets, as [`TriangleBlas::closest_hit_batch`] says; every
    /// answer is its single query's, whatever the thread count.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, Ray, SceneBuilder, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// let quad = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y], &[[0, 1, 2], [0, 2, 3]])?;
    /// builder.add_instance(quad, Affine3A::IDENTITY)?;
    /// let scene = builder.build()?;
    /// let shadow_rays: Vec<Ray> = (0..8).map(|i| Ray::new(Vec3::new(0.1 + 0.25 * i as f32, 0.5, -1.0), Vec3::Z)).collect();
    /// let mut blocked = vec![None; shadow_rays.len()];
    /// scene.any_hit_batch(&shadow_rays, &mut blocked);
    /// // x = 0.1, 0.35, 0.6 and 0.85 cross the unit quad; 1.1 and beyond miss it.
    /// assert_eq!(blocked.iter().filter(|h| h.is_some()).count(), 4);
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn closest_hit_batch(&self, rays: &[Ray], hits: &mut [Option<SceneHit>]) -> usize {
        parallel::fill_chunks(rays, hits, PACKET_RAYS, |rays, hits| self.packet::<false>(rays, hits))
    }

    /// `hits[i] = self.any_hit(&rays[i])` for every world ray, as
    /// [`Self::closest_hit_batch`] does: a ray has a hit exactly when its single query has
    /// one, but a packet may meet another of its occluders first.
    pub fn any_hit_batch(&self, rays: &[Ray], hits: &mut [Option<SceneHit>]) -> usize {
        parallel::fill_chunks(rays, hits, PACKET_RAYS, |rays, hits| self.packet::<true>(rays, hits))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec3;

    fn tile(eye: Vec3, forward: Vec3, pixel: f32) -> Vec<Ray> {
        let right = forward.cross(Vec3::Y).normalize();
        let up = right.cross(forward);
        (0..16)
            .map(|i| {
                Ray::new(eye, forward + right * (pixel * (i % 4) as f32) + up * (pixel * (i / 4) as f32))
            })
            .collect()
    }

    /// A camera's 4 × 4 tile is coherent while its pixels are small; rays spread wide, from
    /// scattered origins, or invalid are not.
    #[test]
    fn camera_tiles_are_coherent_and_scattered_rays_are_not() {
        // Each verdict, with the first-and-last check that must pass wherever it holds.
        let coherent = |rays: &[Ray], bounds: &Aabb3| {
            let whole = super::coherent(&PacketRays::<4>::new(rays), bounds);
            assert!(!whole || may_be_coherent(rays), "{rays:?}");
            whole
        };
        let bounds = Aabb3::new(Vec3::splat(-10.0), Vec3::splat(10.0));
        let forward = Vec3::new(0.3, -0.2, -1.0).normalize();
        assert!(coherent(&tile(Vec3::new(0.0, 5.0, 30.0), forward, 0.001), &bounds));
        assert!(coherent(&tile(Vec3::new(0.0, 5.0, 30.0), forward, 0.004), &bounds));
        assert!(!coherent(&tile(Vec3::new(0.0, 5.0, 30.0), forward, 0.006), &bounds));
        assert!(!coherent(&tile(Vec3::new(0.0, 5.0, 30.0), forward, 0.02), &bounds));
        let mut scattered = tile(Vec3::new(0.0, 5.0, 30.0), forward, 0.001);
        scattered[7].origin += Vec3::new(0.0, 1.0, 0.0);
        assert!(!coherent(&scattered, &bounds));
        let mut backwards = tile(Vec3::ZERO, forward, 0.001);
        backwards[3] = Ray::new(Vec3::ZERO, -forward);
        assert!(!coherent(&backwards, &bounds));
        let mut invalid = tile(Vec3::ZERO, forward, 0.001);
        invalid[0].t_max = -1.0;
        assert!(!coherent(&invalid, &bounds));
        assert!(!coherent(&[], &bounds));
        // A part tile: the lanes past its rays repeat the last, and change nothing.
        let part = tile(Vec3::new(0.0, 5.0, 30.0), forward, 0.004);
        assert!(coherent(&part[..5], &bounds));
        let mut wide_part = part[..5].to_vec();
        wide_part[4] = Ray::new(Vec3::new(0.0, 5.0, 30.0), forward + Vec3::new(0.05, 0.0, 0.0));
        assert!(!coherent(&wide_part, &bounds));
        let mut nan = part.clone();
        nan[9] = Ray::new(Vec3::new(0.0, 5.0, 30.0), Vec3::new(f32::NAN, 0.0, -1.0));
        assert!(!coherent(&nan, &bounds));
        // Random directions: the first and last rays already differ.
        let mut rng = crate::generate::SplitMix64::new(7);
        let random: Vec<Ray> = (0..16).map(|_| Ray::new(Vec3::ZERO, rng.unit_vector())).collect();
        assert!(!may_be_coherent(&random));
        assert!(!coherent(&random, &bounds));
        assert!(!may_be_coherent(&[]));
    }
}
