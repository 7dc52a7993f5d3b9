//! Batches of rays: many rays answered in one call, on all cores with the `parallel`
//! feature, each ray's answer exactly its single query's (so the same at any thread count).

use crate::{Hit, Ray, Scene, SceneHit, TriangleBlas, parallel};

impl TriangleBlas {
    /// `hits[i] = self.closest_hit(&rays[i])` for every ray, in parallel with the
    /// `parallel` feature; returns how many rays were answered: `min(rays.len(),
    /// hits.len())` (give equal lengths). Every answer is its single query's, bit for bit,
    /// whatever the thread count. Allocates nothing (rayon's pool aside).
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
        parallel::fill(rays, hits, |r| self.closest_hit(r))
    }

    /// `hits[i] = self.any_hit(&rays[i])` for every ray (the occlusion query in bulk), as
    /// [`Self::closest_hit_batch`] does.
    pub fn any_hit_batch(&self, rays: &[Ray], hits: &mut [Option<Hit>]) -> usize {
        parallel::fill(rays, hits, |r| self.any_hit(r))
    }
}

impl Scene {
    /// `hits[i] = self.closest_hit(&rays[i])` for every world ray, in parallel with the
    /// `parallel` feature; returns how many rays were answered: `min(rays.len(),
    /// hits.len())`. Every answer is its single query's, whatever the thread count.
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
        parallel::fill(rays, hits, |r| self.closest_hit(r))
    }

    /// `hits[i] = self.any_hit(&rays[i])` for every world ray, as
    /// [`Self::closest_hit_batch`] does.
    pub fn any_hit_batch(&self, rays: &[Ray], hits: &mut [Option<SceneHit>]) -> usize {
        parallel::fill(rays, hits, |r| self.any_hit(r))
    }
}
