//! Rays against primitives of the caller's own through `Bvh::closest_hit` / `any_hit`:
//! the same answers as testing every primitive, and the pruning of a front-to-back walk.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::SplitMix64;
use accel_core::{Aabb3, BuildParams, Bvh, QueryStats, Ray, Triangle, TriangleBlas, Vec3, reference};
use common::{all_params, point, ray};
use proptest::prelude::*;

#[derive(Clone, Copy, Debug)]
struct Sphere {
    centre: Vec3,
    radius: f32,
}

impl Sphere {
    fn bounds(&self) -> Aabb3 {
        Aabb3::new(self.centre - self.radius, self.centre + self.radius)
    }

    /// The first crossing of the surface within the ray's range, and the outward normal
    /// there (the data handed back with the hit).
    fn intersect(&self, ray: &Ray) -> Option<(f32, Vec3)> {
        let d = ray.direction();
        let oc = ray.origin - self.centre;
        let a = d.dot(d);
        let b = oc.dot(d);
        // `b² - a (|oc|² - r²)`, as `a (r² - |l|²)` with `l` the centre's offset from the
        // ray's line: the textbook form cancels catastrophically for a small sphere seen
        // from afar and reports hits off the sphere (and its box), which no walk finds.
        let l = oc - d * (b / a);
        let disc = a * (self.radius * self.radius - l.dot(l));
        if disc.is_nan() || disc < 0.0 {
            return None;
        }
        let root = disc.sqrt();
        [(-b - root) / a, (-b + root) / a]
            .into_iter()
            .find(|&t| t >= ray.t_min && t < ray.t_max)
            .map(|t| (t, (ray.at(t) - self.centre).normalize_or_zero()))
    }
}

fn spheres() -> impl Strategy<Value = Vec<Sphere>> {
    let one = prop_oneof![
        6 => (point(), 0.0f32..1.0).prop_map(|(centre, radius)| Sphere { centre, radius }),
        // A point sphere, and spheres sharing a centre.
        1 => point().prop_map(|centre| Sphere { centre, radius: 0.0 }),
        1 => (0.0f32..1.0).prop_map(|radius| Sphere { centre: Vec3::ZERO, radius }),
        // Poisoned: NaN centre, infinite radius (their boxes are invalid: never tested).
        1 => Just(Sphere { centre: Vec3::NAN, radius: 1.0 }),
        1 => point().prop_map(|centre| Sphere { centre, radius: f32::INFINITY }),
    ];
    (proptest::collection::vec(one, 0..120), sphere_scale()).prop_map(|(v, s)| {
        v.into_iter().map(|sp| Sphere { centre: sp.centre * s, radius: sp.radius * s }).collect()
    })
}

/// Scales at which an f32 sphere test holds: at the crate's extreme test scales (1e-30,
/// 1e30) a squared radius under- or overflows, and the test reports hits off its own
/// sphere, which no walk can be asked to find.
fn sphere_scale() -> impl Strategy<Value = f32> {
    prop_oneof![Just(1e-3f32), Just(1.0), Just(1e3), Just(1e6)]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(128), ..ProptestConfig::default() })]

    /// Closest hits equal the twin's (the same `t`, a hit on the primitive named, the
    /// data of that primitive), and any-hit finds a hit exactly when there is one.
    #[test]
    fn custom_primitive_hits_match_the_brute_force_twin(
        spheres in spheres(),
        rays in proptest::collection::vec(ray(1.0), 1..24),
        s in sphere_scale(),
    ) {
        let bounds: Vec<Aabb3> = spheres.iter().map(Sphere::bounds).collect();
        let twin = reference::Bvh::new(&bounds);
        for params in all_params() {
            let bvh = Bvh::build(&bounds, &params.for_boxes()).unwrap();
            for r in &rays {
                let r = Ray::with_range(r.origin * s, r.direction(), r.t_min * s, r.t_max * s);
                let test = |id: u32, ray: &Ray| spheres[id as usize].intersect(ray);
                let got = bvh.closest_hit(&r, test);
                let want = twin.closest_hit(&r, test);
                prop_assert_eq!(got.map(|h| h.t), want.map(|h| h.t), "{:?} {:?}", r, params);
                if let Some(h) = got {
                    prop_assert!(bounds[h.id as usize].is_valid());
                    let own = spheres[h.id as usize].intersect(&r).unwrap();
                    prop_assert_eq!((h.t, h.data), own);
                }
                let any = bvh.any_hit(&r, test);
                prop_assert_eq!(any.is_some(), want.is_some());
                if let Some(h) = any {
                    prop_assert!(h.t >= r.t_min && h.t < r.t_max);
                }
            }
        }
    }

    /// A test that ignores the ray's range cannot break the answer: hits outside it are
    /// dropped by the walk, so the closest in range is still found.
    #[test]
    fn hits_outside_the_range_are_ignored(spheres in spheres(), r in ray(1.0)) {
        let bounds: Vec<Aabb3> = spheres.iter().map(Sphere::bounds).collect();
        let bvh = Bvh::build(&bounds, &BuildParams::sah()).unwrap();
        // The entry distance of the box over all t, whatever the ray's range.
        let careless = |id: u32, ray: &Ray| {
            let whole = Ray::new(ray.origin, ray.direction());
            whole.intersect_aabb(&bounds[id as usize], f32::INFINITY).map(|t| (t, ()))
        };
        let got = bvh.closest_hit(&r, careless).map(|h| h.t);
        let want = reference::Bvh::new(&bounds).closest_hit(&r, careless).map(|h| h.t);
        prop_assert_eq!(got, want);
        if let Some(t) = got {
            prop_assert!(t >= r.t_min && t < r.t_max);
        }
    }
}

/// `count` spheres of radius 0.2–0.6 in a 100³ cube, and per sphere a triangle through
/// its centre spanning its diameter: geometry comparable in size and spread.
fn spheres_and_triangles(count: usize) -> (Vec<Sphere>, Vec<Triangle>) {
    let mut rng = SplitMix64::new(3);
    let mut spheres = Vec::with_capacity(count);
    let mut triangles = Vec::with_capacity(count);
    for _ in 0..count {
        let centre = Vec3::new(rng.range(0.0, 100.0), rng.range(0.0, 100.0), rng.range(0.0, 100.0));
        let radius = rng.range(0.2, 0.6);
        spheres.push(Sphere { centre, radius });
        let (a, b) = (rng.unit_vector(), rng.unit_vector());
        let n = a.cross(b).normalize_or(Vec3::Z);
        let u = n.any_orthonormal_vector();
        let v = n.cross(u);
        let corner = |angle: f32| centre + radius * (u * angle.cos() + v * angle.sin());
        triangles.push(Triangle::new(corner(0.0), corner(2.094_395), corner(4.188_79)));
    }
    (spheres, triangles)
}

/// The walk prunes as the triangle BLAS does: on 100k spheres, random rays through the
/// cube visit at most 1.5× the nodes the BLAS visits over comparable triangles, and test
/// over 100× fewer primitives than testing them all.
#[test]
fn a_custom_primitive_walk_prunes_like_the_triangle_blas() {
    let n = 100_000;
    let (spheres, triangles) = spheres_and_triangles(n);
    let bounds: Vec<Aabb3> = spheres.iter().map(Sphere::bounds).collect();
    let bvh = Bvh::build(&bounds, &BuildParams::sah()).unwrap();
    let blas = TriangleBlas::from_triangles(&triangles, &BuildParams::sah()).unwrap();
    let mut rng = SplitMix64::new(11);
    let (mut spheres_walk, mut blas_walk) = (QueryStats::default(), QueryStats::default());
    let (mut sphere_hits, mut triangle_hits) = (0, 0);
    let rays = 4000;
    for _ in 0..rays {
        let inside = Aabb3::new(Vec3::ZERO, Vec3::splat(100.0));
        let ray = Ray::new(rng.point_in(&inside), rng.unit_vector());
        let hit =
            bvh.closest_hit_with_stats(&ray, |id, r| spheres[id as usize].intersect(r), &mut spheres_walk);
        sphere_hits += hit.is_some() as usize;
        triangle_hits += blas.closest_hit_with_stats(&ray, &mut blas_walk).is_some() as usize;
    }
    let per_ray = |x: u64| x as f64 / rays as f64;
    let (sphere_nodes, blas_nodes) = (per_ray(spheres_walk.nodes_visited), per_ray(blas_walk.nodes_visited));
    let tests = per_ray(spheres_walk.primitive_tests);
    eprintln!(
        "per ray: spheres {sphere_nodes:.1} nodes, {tests:.1} tests ({sphere_hits} hits); \
         triangles {blas_nodes:.1} nodes, {:.1} tests ({triangle_hits} hits)",
        per_ray(blas_walk.primitive_tests)
    );
    assert!(sphere_hits > rays / 2, "{sphere_hits} of {rays} rays hit a sphere: too few to mean anything");
    assert!(
        sphere_nodes <= 1.5 * blas_nodes,
        "{sphere_nodes:.1} nodes per ray against the BLAS's {blas_nodes:.1}"
    );
    assert!(tests * 100.0 <= n as f64, "{tests:.1} sphere tests per ray of {n}");
}
