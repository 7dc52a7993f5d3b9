//! A bounded, seeded mutation fuzzer for the saved-file loaders that runs in CI: files of
//! every kind (a BLAS of each triangle test, a TLAS, scenes merged and instanced) are
//! corrupted — bits flipped, bytes and whole fields set to hostile values (0, all ones,
//! huge, negative), spans deleted or duplicated, the file cut or padded — and, half of the
//! time, resealed (every checksum made to match the changed bytes) so that the mutation
//! reaches the checks of the contents. Every load must give a structure or a typed error;
//! a loaded BLAS must answer exactly as brute force over the triangles it holds, and a
//! loaded TLAS or scene must answer its queries. A panic fails the test with the seed that
//! made it.
//!
//! `ACCEL_FUZZ_SECONDS` (default 3 per kind) runs it longer.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::SplitMix64;
use accel_core::{
    Aabb3, Affine3A, BuildParams, EntityTlas, FileError, Intersector, Quat, Ray, Scene, SceneBuilder,
    Triangle, TriangleBlas, Vec3, reference,
};
use common::saved::{reseal, sections};
use std::time::Instant;

fn seconds() -> f64 {
    std::env::var("ACCEL_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(3.0)
}

/// Values a hostile writer puts in a field.
const HOSTILE_U32: [u32; 8] = [0, 1, 2, 0x7fff_ffff, 0x8000_0000, 0xffff_fffe, 0xffff_ffff, 65];

fn mutate(rng: &mut SplitMix64, file: &[u8]) -> Vec<u8> {
    let mut data = file.to_vec();
    // Mostly inside the sections, where the structure lies; sometimes anywhere.
    let parts: Vec<_> = sections(file).into_iter().filter(|p| !p.is_empty()).collect();
    for _ in 0..1 + rng.next_u64() % 4 {
        let len = data.len().max(1);
        let at = match parts.get((rng.next_u64() % (parts.len() as u64 + 1)) as usize) {
            Some(p) if p.end <= data.len() => p.start + (rng.next_u64() as usize) % p.len(),
            _ => (rng.next_u64() as usize) % len,
        };
        match rng.next_u64() % 8 {
            0 | 1 => {
                if let Some(b) = data.get_mut(at) {
                    *b ^= 1 << (rng.next_u64() % 8);
                }
            }
            2 | 3 => {
                let at = at & !3;
                let v = HOSTILE_U32[(rng.next_u64() % HOSTILE_U32.len() as u64) as usize];
                if let Some(field) = data.get_mut(at..at + 4) {
                    field.copy_from_slice(&v.to_le_bytes());
                }
            }
            4 => {
                if let Some(b) = data.get_mut(at) {
                    *b = rng.next_u64() as u8;
                }
            }
            5 => {
                let end = (at + 1 + (rng.next_u64() % 96) as usize).min(data.len());
                data.drain(at.min(data.len())..end);
            }
            6 => {
                let end = (at + 1 + (rng.next_u64() % 96) as usize).min(data.len());
                let span: Vec<u8> = data[at.min(data.len())..end].to_vec();
                let to = (rng.next_u64() as usize) % (data.len() + 1);
                data.splice(to..to, span);
            }
            _ => {
                if rng.next_u64().is_multiple_of(2) {
                    data.truncate(at);
                } else {
                    data.extend((0..1 + rng.next_u64() % 80).map(|_| rng.next_u64() as u8));
                }
            }
        }
    }
    if rng.next_u64().is_multiple_of(2) {
        reseal(&mut data);
    }
    data
}

#[derive(Default, Debug)]
struct Tally {
    runs: usize,
    loaded: usize,
    malformed: usize,
    other_errors: usize,
}

/// Fuzzes `load` on mutations of `seeds` for `seconds`; `check` gets every structure that
/// loads (and the mutation's rng, for its queries).
fn fuzz<T>(
    name: &str,
    seeds: &[Vec<u8>],
    seed: u64,
    load: impl Fn(&[u8]) -> Result<T, FileError>,
    check: impl Fn(&T, &mut SplitMix64),
) -> Tally {
    let mut rng = SplitMix64::new(seed);
    let mut tally = Tally::default();
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < seconds() || tally.runs < 50 {
        let case = rng.next_u64();
        let mut local = SplitMix64::new(case);
        let file = &seeds[(local.next_u64() % seeds.len() as u64) as usize];
        let bytes = mutate(&mut local, file);
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match load(&bytes) {
            Ok(value) => {
                check(&value, &mut local);
                Some(true)
            }
            Err(FileError::Malformed(_)) => Some(false),
            Err(_) => None,
        }));
        match outcome {
            Ok(Some(true)) => tally.loaded += 1,
            Ok(Some(false)) => tally.malformed += 1,
            Ok(None) => tally.other_errors += 1,
            Err(_) => panic!("{name}: case {case:#x} (seed {seed}) panicked"),
        }
        tally.runs += 1;
    }
    eprintln!("{name}: {tally:?} in {:.1} s", start.elapsed().as_secs_f64());
    assert!(tally.malformed > 0, "{name}: no mutation reached the content checks");
    tally
}

fn rays(rng: &mut SplitMix64, n: usize, extent: f32) -> Vec<Ray> {
    (0..n)
        .map(|_| {
            let o =
                Vec3::new(rng.range(-extent, extent), rng.range(-extent, extent), rng.range(-extent, extent));
            Ray::new(o, rng.unit_vector())
        })
        .collect()
}

#[test]
fn fuzzed_blas_files_load_exactly_or_are_refused() {
    // A terrain under two long slanted planks, which spatial splits cut into copies.
    let mut tris = accel_core::generate::terrain(5, 4.0, 2).triangles();
    let b = tris.iter().fold(accel_core::Aabb3::EMPTY, |b, t| b.union(t.bounds()));
    for k in 0..6 {
        let z = b.min.z + (b.max.z - b.min.z) * k as f32 / 6.0;
        let (from, to) = if k % 2 == 0 {
            (b.min, b.max)
        } else {
            (Vec3::new(b.max.x, b.min.y, 0.0), Vec3::new(b.min.x, b.max.y, 0.0))
        };
        let (a, c) = (Vec3::new(from.x, from.y, z), Vec3::new(to.x, to.y, z + 0.2));
        tris.push(Triangle::new(a, c, c + Vec3::new(0.0, 0.05, 0.0)));
    }
    let mut seeds = Vec::new();
    for (params, intersector) in [
        (BuildParams::sah(), Intersector::MollerTrumbore),
        (BuildParams::median().with_max_leaf_size(3), Intersector::Watertight),
        // Spatial splits: copies of triangles, leaves that hold parts of them.
        (BuildParams::spatial().with_bins(8), Intersector::MollerTrumbore),
    ] {
        let blas = TriangleBlas::from_triangles(&tris, &params).unwrap().with_intersector(intersector);
        assert!(
            !blas.bvh().has_spatial_splits() || blas.bvh().references() > tris.len(),
            "no copies to fuzz"
        );
        seeds.push(blas.to_bytes());
    }
    fuzz("blas", &seeds, 1, TriangleBlas::from_bytes, |blas, rng| {
        let held: Vec<Triangle> = (0..blas.bvh().input_count() as u32)
            .map(|t| blas.triangle(t).unwrap_or(Triangle::new(Vec3::NAN, Vec3::NAN, Vec3::NAN)))
            .collect();
        let twin = reference::TriangleBlas::new(&held, blas.intersector());
        for r in rays(rng, 8, 3.0) {
            // The property tests' rule: the same hit, or a tie, or a graze.
            if let Err(e) = common::assert_same_closest(&held, blas, &r) {
                panic!("{r:?}: {e}");
            }
        }
        let probe = Aabb3::new(Vec3::splat(-1.0), Vec3::splat(1.5));
        let mut ids: Vec<u32> = blas.iter(probe).collect();
        ids.sort_unstable();
        let mut brute: Vec<u32> = twin.query(probe);
        brute.sort_unstable();
        assert_eq!(ids, brute);
    });
}

#[test]
fn fuzzed_tlas_files_load_or_are_refused() {
    let boxes = accel_core::generate::random_boxes(60, 10.0, 1.0, 4);
    let seeds = vec![
        EntityTlas::build(&boxes, &BuildParams::sah()).unwrap().to_bytes(),
        EntityTlas::build(&boxes, &BuildParams::median()).unwrap().to_bytes(),
    ];
    fuzz("tlas", &seeds, 2, EntityTlas::from_bytes, |tlas, rng| {
        let p = Vec3::new(rng.range(0.0, 10.0), rng.range(0.0, 10.0), rng.range(0.0, 10.0));
        let _ = tlas.iter(p).count();
        let mut out = [accel_core::Nearest { id: 0, distance: 0.0 }; 4];
        let _ = tlas.nearest(p, f32::INFINITY, &mut out);
        tlas.for_each_pair(|_, _| {});
    });
}

#[test]
fn fuzzed_scene_files_load_or_are_refused() {
    let mut seeds = Vec::new();
    for bake in [true, false] {
        let params = if bake { BuildParams::spatial() } else { BuildParams::sah() };
        let mut builder = SceneBuilder::new(params).with_baking(bake);
        let mut ids = Vec::new();
        for k in 0..3 {
            let m = accel_core::generate::terrain(3 + k, 3.0, u64::from(k));
            ids.push(builder.add_mesh(&m.vertices, &m.indices).unwrap());
        }
        for (k, &id) in ids.iter().enumerate() {
            let m = Affine3A::from_rotation_translation(
                Quat::from_rotation_y(k as f32),
                Vec3::X * 4.0 * k as f32,
            );
            builder.add_instance(id, m).unwrap();
        }
        builder.add_instance(ids[0], Affine3A::from_translation(Vec3::Y * 3.0)).unwrap();
        seeds.push(builder.build().unwrap().to_bytes());
    }
    fuzz("scene", &seeds, 3, Scene::from_bytes, |scene, rng| {
        for r in rays(rng, 6, 8.0) {
            let _ = scene.closest_hit(&r);
            let _ = scene.any_hit(&r);
        }
        let _ = scene.iter(Aabb3::new(Vec3::splat(-2.0), Vec3::splat(2.0))).count();
        let _ = scene.closest_point(Vec3::ONE, f32::INFINITY);
        let mut hits = vec![None; 20];
        scene.closest_hit_batch(&rays(rng, 20, 8.0), &mut hits);
        let _ = accel_core::GpuScene::new(scene);
    });
}
