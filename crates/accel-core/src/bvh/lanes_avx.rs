//! The wide node's box test on all eight lanes at once with AVX (x86-64 only, chosen at
//! run time): one 256-bit operation per plane where the portable test
//! ([`super::wide::WideRayTest`]) needs one per group of four lanes. The arithmetic is
//! the same, operation for operation (subtract, multiply, then max / min with the same
//! operand order, so NaN lanes resolve the same way), so the entry distances and hit
//! masks are bit for bit those of the portable test (tested below).
//!
//! The ray walk that uses it is compiled with AVX enabled (see
//! [`crate::TriangleBlas`]'s ray queries), which needs an [`Avx`] proof that the CPU has
//! it.

#![allow(unsafe_code)]

use super::wide::{LaneTest, WIDTH, WideNode};
use crate::Ray;
use crate::ray::EXIT_SCALE;
use std::arch::x86_64::{
    __m256, _CMP_LE_OQ, _mm256_cmp_ps, _mm256_max_ps, _mm256_min_ps, _mm256_movemask_ps, _mm256_mul_ps,
    _mm256_set1_ps, _mm256_sub_ps,
};

/// Proof that this CPU runs AVX instructions: made only by [`Avx::detect`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx(());

impl Avx {
    /// `Some` when the CPU has AVX (a cached check: std keeps the answer).
    #[inline(always)]
    pub(crate) fn detect() -> Option<Self> {
        std::arch::is_x86_feature_detected!("avx").then_some(Avx(()))
    }
}

/// A ray splatted across all eight lanes, with the side (0: min, 1: max) of its near
/// plane on each axis.
pub(crate) struct AvxRayTest {
    origin: [__m256; 3],
    inv: [__m256; 3],
    inv_far: [__m256; 3],
    near_side: [usize; 3],
    t_min: __m256,
}

impl LaneTest for AvxRayTest {
    type Proof = Avx;

    #[inline(always)]
    fn new(ray: &Ray, _avx: Avx) -> Self {
        // SAFETY: an `Avx` exists only where `is_x86_feature_detected!("avx")` said yes.
        unsafe { prepare(ray) }
    }

    #[inline(always)]
    fn entries(&self, n: &WideNode, t_max: f32) -> ([f32; WIDTH], u32) {
        // SAFETY: an `AvxRayTest` is made only by `new`, from an `Avx` proof.
        unsafe { entries(self, n, t_max) }
    }
}

#[target_feature(enable = "avx")]
#[inline]
fn prepare(ray: &Ray) -> AvxRayTest {
    let o = ray.origin;
    let i = ray.inv_direction;
    // A negative direction meets the max plane first; `-0.0` counts as negative, as its
    // infinite inverse does.
    let side = |axis: usize| i[axis].is_sign_negative() as usize;
    AvxRayTest {
        origin: [o.x, o.y, o.z].map(|v| _mm256_set1_ps(v)),
        inv: [i.x, i.y, i.z].map(|v| _mm256_set1_ps(v)),
        inv_far: [i.x, i.y, i.z].map(|v| _mm256_set1_ps(v * EXIT_SCALE)),
        near_side: [side(0), side(1), side(2)],
        t_min: _mm256_set1_ps(ray.t_min),
    }
}

#[target_feature(enable = "avx")]
#[inline]
fn entries(test: &AvxRayTest, n: &WideNode, t_max: f32) -> ([f32; WIDTH], u32) {
    let mut near = test.t_min;
    let mut far = _mm256_set1_ps(f32::INFINITY);
    for k in 0..3 {
        let side = test.near_side[k] & 1;
        let near_plane: __m256 = bytemuck::cast(n.planes[k][side]);
        let far_plane: __m256 = bytemuck::cast(n.planes[k][side ^ 1]);
        // As in the portable test: the plane's distance first, so that a NaN one (0 · ∞)
        // yields the running bound.
        near = _mm256_max_ps(_mm256_mul_ps(_mm256_sub_ps(near_plane, test.origin[k]), test.inv[k]), near);
        far = _mm256_min_ps(_mm256_mul_ps(_mm256_sub_ps(far_plane, test.origin[k]), test.inv_far[k]), far);
    }
    let far = _mm256_min_ps(far, _mm256_set1_ps(t_max));
    let hits = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32;
    (bytemuck::cast(near), hits)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::wide::WideRayTest;

    /// On random nodes and rays (grid values, signed zeros, rays along planes), every
    /// lane's entry distance and the hit mask are the portable test's, bit for bit.
    #[test]
    fn lanes_test_like_the_portable_test() {
        let Some(avx) = Avx::detect() else {
            eprintln!("skipped: this CPU has no AVX");
            return;
        };
        let mut rng = crate::generate::SplitMix64::new(11);
        let mut hits = 0;
        for _ in 0..25_000 {
            let (ray, node, t_max) = super::super::wide::tests::random_case(&mut rng);
            let (want_t, want_mask) = WideRayTest::new(&ray, ()).entries(&node, t_max);
            let (t, mask) = AvxRayTest::new(&ray, avx).entries(&node, t_max);
            assert_eq!(mask, want_mask, "{ray:?}");
            for lane in 0..WIDTH {
                if want_mask >> lane & 1 == 1 {
                    assert_eq!(t[lane].to_bits(), want_t[lane].to_bits(), "{ray:?} lane {lane}");
                }
            }
            hits += mask.count_ones();
        }
        assert!(hits > 10_000, "{hits} hits: too few to mean anything");
    }
}
