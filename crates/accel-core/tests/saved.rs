//! Saved files: every structure comes back from its file answering as it did, and every
//! damaged, truncated, foreign or hostile file is refused with a typed error, never a
//! panic. A hostile file here is one whose checksums were made to match its changed
//! bytes (see [`reseal`]): only the loader's checks of the contents stand in its way.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::SplitMix64;
use accel_core::{
    Aabb3, Affine3A, BuildParams, EntityTlas, FileError, Intersector, Quat, Ray, Scene, SceneBuilder,
    Triangle, TriangleBlas, UpdatePolicy, Vec3,
};
use common::saved::{KIND_AT, LAYOUT_AT, VERSION_AT, reseal, sections};
use common::{all_params, boxes, cases, ray, triangles};
use proptest::prelude::*;

/// `file` with `changes` bytes inside its sections changed (a bit flipped, or set to all
/// ones or zeros), then resealed.
fn hostile(mut file: Vec<u8>, seed: u64, changes: usize) -> Vec<u8> {
    let parts: Vec<_> = sections(&file).into_iter().filter(|p| !p.is_empty()).collect();
    let mut rng = SplitMix64::new(seed);
    for _ in 0..changes {
        let part = &parts[(rng.next_u64() % parts.len() as u64) as usize];
        let at = part.start + (rng.next_u64() % part.len() as u64) as usize;
        match rng.next_u64() % 3 {
            0 => file[at] ^= 1 << (rng.next_u64() % 8),
            1 => file[at] = 0xff,
            _ => file[at] = 0,
        }
    }
    reseal(&mut file);
    file
}

/// A terrain of `cells` × `cells` quads.
fn terrain_blas(cells: u32, params: &BuildParams) -> (Vec<Triangle>, TriangleBlas) {
    let tris = accel_core::generate::terrain(cells, 10.0, 7).triangles();
    let blas = TriangleBlas::from_triangles(&tris, params).unwrap();
    (tris, blas)
}

/// A scene of shared and single-use meshes, turned and moved, with one update applied, so
/// that its file holds instanced meshes, a merged BLAS and moved instances.
fn mixed_scene(bake: bool) -> Scene {
    let mut builder = SceneBuilder::new(BuildParams::sah()).with_baking(bake);
    let mut ids = Vec::new();
    for k in 0..5 {
        let mesh = accel_core::generate::terrain(8 + 2 * k, 4.0, k as u64);
        ids.push(builder.add_mesh(&mesh.vertices, &mesh.indices).unwrap());
    }
    for (k, &mesh) in ids.iter().enumerate() {
        let turn = Affine3A::from_rotation_translation(
            Quat::from_rotation_y(0.3 * k as f32),
            Vec3::new(3.0 * k as f32, 0.0, 0.0),
        );
        builder.add_instance(mesh, if k == 0 { Affine3A::IDENTITY } else { turn }).unwrap();
    }
    // Mesh 0 twice more: instanced, never baked.
    builder.add_instance(ids[0], Affine3A::from_translation(Vec3::new(0.0, 5.0, 0.0))).unwrap();
    builder.add_instance(ids[0], Affine3A::from_scale(Vec3::splat(2.0))).unwrap();
    let mut scene = builder.build().unwrap();
    let mut moved: Vec<Affine3A> = scene.instances().iter().map(|i| i.world_from_object).collect();
    moved[3] = Affine3A::from_translation(Vec3::new(0.0, -4.0, 1.0)) * moved[3];
    scene.update_instances(&moved, UpdatePolicy::Refit).unwrap();
    scene
}

fn scene_rays(scene: &Scene, n: usize, seed: u64) -> Vec<Ray> {
    let b = scene.bounds();
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            let o = b.min + (b.max - b.min) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let d = Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, rng.next_f32() - 0.5);
            Ray::new(o, if d.length() > 1e-3 { d } else { Vec3::Y })
        })
        .collect()
}

#[test]
fn a_loaded_scene_answers_as_the_saved_one_and_saves_the_same_bytes() {
    for bake in [true, false] {
        let scene = mixed_scene(bake);
        let bytes = scene.to_bytes();
        let loaded = Scene::from_bytes(&bytes).unwrap();
        assert_eq!(loaded.to_bytes(), bytes, "bake {bake}");
        assert_eq!(loaded.baked_instances(), scene.baked_instances());
        assert_eq!(loaded.blas_builds(), scene.blas_builds());
        for r in scene_rays(&scene, 2000, 3) {
            assert_eq!(loaded.closest_hit(&r), scene.closest_hit(&r));
            assert_eq!(loaded.any_hit(&r).is_some(), scene.any_hit(&r).is_some());
        }
        let probe = Aabb3::new(scene.bounds().min, scene.bounds().centroid());
        assert_eq!(loaded.iter(probe).collect::<Vec<_>>(), scene.iter(probe).collect::<Vec<_>>());
        let p = scene.bounds().centroid();
        assert_eq!(loaded.closest_point(p, f32::INFINITY), scene.closest_point(p, f32::INFINITY));
    }
}

#[test]
fn a_loaded_scene_updates_like_the_saved_one() {
    let scene = mixed_scene(true);
    let mut loaded = Scene::from_bytes(&scene.to_bytes()).unwrap();
    let mut built = scene.clone();
    let moved: Vec<Affine3A> =
        scene.instances().iter().map(|i| Affine3A::from_translation(Vec3::X) * i.world_from_object).collect();
    for s in [&mut loaded, &mut built] {
        s.update_instances(&moved, UpdatePolicy::Refit).unwrap();
    }
    assert_eq!(loaded.to_bytes(), built.to_bytes());
    let tris = loaded.mesh(accel_core::MeshId(2)).unwrap().triangle_count();
    let flat: Vec<Triangle> = (0..tris as u32)
        .map(|t| loaded.mesh(accel_core::MeshId(2)).unwrap().triangle(t).unwrap_or_default())
        .map(|t| Triangle::new(t.v0 + Vec3::Y, t.v1 + Vec3::Y, t.v2 + Vec3::Y))
        .collect();
    for s in [&mut loaded, &mut built] {
        s.refit_mesh(accel_core::MeshId(2), &flat, UpdatePolicy::Rebuild).unwrap();
    }
    assert_eq!(loaded.to_bytes(), built.to_bytes());
}

#[test]
fn save_writes_atomically_and_load_maps_the_file() {
    let dir = std::env::temp_dir().join(format!("accel-saved-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.accel");
    std::fs::write(&path, b"an older file").unwrap();
    let scene = mixed_scene(true);
    scene.save_with(&path, b"names").unwrap();
    let (loaded, user) = Scene::load_with(&path).unwrap();
    assert_eq!((loaded.to_bytes(), user.as_slice()), (scene.to_bytes(), &b"names"[..]));
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, [std::ffi::OsString::from("scene.accel")], "no temporary file stays behind");
    // A path that cannot be written: an I/O error naming it, and no file left behind.
    let blocked = dir.join("scene.accel").join("inside");
    match scene.save(&blocked) {
        Err(FileError::Io { path, .. }) => assert_eq!(path, blocked),
        other => panic!("{other:?}"),
    }
    match Scene::load(dir.join("missing.accel")) {
        Err(FileError::Io { .. }) => {}
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn each_kind_of_foreign_or_damaged_file_is_refused_as_such() {
    let (_, blas) = terrain_blas(12, &BuildParams::sah());
    let good = blas.to_bytes();
    let refuse = |bytes: &[u8]| TriangleBlas::from_bytes(bytes).map(|_| ()).unwrap_err();
    assert!(matches!(refuse(b""), FileError::NotAccelFile));
    assert!(matches!(refuse(b"PK\x03\x04 a zip file"), FileError::NotAccelFile));
    assert!(matches!(refuse(&good[..40]), FileError::Truncated { .. }));
    assert!(matches!(refuse(&good[..good.len() - 1]), FileError::Truncated { .. }));
    let mut other_order = good.clone();
    other_order[8..12].reverse();
    assert!(matches!(refuse(&other_order), FileError::ByteOrder));
    let mut newer = good.clone();
    newer[VERSION_AT..VERSION_AT + 4].copy_from_slice(&(accel_core::FORMAT_VERSION + 1).to_le_bytes());
    reseal(&mut newer);
    assert!(
        matches!(refuse(&newer), FileError::Version { found, .. } if found == accel_core::FORMAT_VERSION + 1)
    );
    let mut foreign = good.clone();
    foreign[LAYOUT_AT] ^= 1;
    reseal(&mut foreign);
    assert!(matches!(refuse(&foreign), FileError::Layout));
    assert!(matches!(
        Scene::from_bytes(&good),
        Err(FileError::Kind {
            found: Some(accel_core::FileKind::TriangleBlas),
            expected: accel_core::FileKind::Scene
        })
    ));
    let mut unknown = good.clone();
    unknown[KIND_AT] = 77;
    reseal(&mut unknown);
    assert!(matches!(refuse(&unknown), FileError::Kind { found: None, .. }));
    let mut flipped = good.clone();
    // The last section with bytes (a BLAS with no excluded triangle lists none).
    let last = sections(&good).into_iter().rev().find(|s| !s.is_empty()).unwrap();
    flipped[last.start] ^= 0x10;
    assert!(matches!(refuse(&flipped), FileError::Checksum { .. }));
    // Every message names what is wrong in words.
    assert!(refuse(&flipped).to_string().contains("blas packets"), "{}", refuse(&flipped));
}

#[test]
fn every_truncation_and_every_flipped_bit_is_refused() {
    let (_, blas) = terrain_blas(4, &BuildParams::sah());
    let good = blas.to_bytes();
    for len in 0..good.len() {
        assert!(TriangleBlas::from_bytes(&good[..len]).is_err(), "truncated to {len}");
    }
    for at in 0..good.len() {
        for bit in [0, 3, 7] {
            let mut bad = good.clone();
            bad[at] ^= 1 << bit;
            // A flipped bit in padding between sections is outside every checksum and
            // changes nothing read: the file may load, and then answers as before.
            if let Ok(loaded) = TriangleBlas::from_bytes(&bad) {
                assert_eq!(loaded, blas, "byte {at} bit {bit}");
            }
        }
    }
}

/// What a hostile file may do to a BLAS: load (then answer exactly as brute force over
/// the triangles it holds) or be refused with a typed error.
fn hostile_blas_is_exact_or_refused(bytes: &[u8], rays: &[Ray]) -> Result<(), TestCaseError> {
    let Ok(blas) = TriangleBlas::from_bytes(bytes) else { return Ok(()) };
    let tris: Vec<Triangle> = (0..blas.bvh().input_count() as u32)
        .map(|t| blas.triangle(t).unwrap_or(Triangle::new(Vec3::NAN, Vec3::NAN, Vec3::NAN)))
        .collect();
    for r in rays {
        common::assert_same_closest(&tris, &blas, r)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(48)))]

    #[test]
    fn a_loaded_blas_is_the_saved_one(
        tris in triangles(),
        p in 0usize..8,
        watertight in any::<bool>(),
        rays in proptest::collection::vec(ray(50.0), 1..20),
    ) {
        let intersector = if watertight { Intersector::Watertight } else { Intersector::MollerTrumbore };
        let blas = TriangleBlas::from_triangles(&tris, &all_params()[p]).unwrap().with_intersector(intersector);
        let loaded = TriangleBlas::from_bytes(&blas.to_bytes()).unwrap();
        prop_assert_eq!(&loaded, &blas);
        for r in &rays {
            prop_assert_eq!(loaded.closest_hit(r), blas.closest_hit(r));
            prop_assert_eq!(loaded.any_hit(r).is_some(), blas.any_hit(r).is_some());
        }
    }

    #[test]
    fn a_loaded_tlas_is_the_saved_one(b in boxes(), p in 0usize..8, probe in boxes()) {
        let tlas = EntityTlas::build(&b, &all_params()[p].for_boxes()).unwrap();
        let loaded = EntityTlas::from_bytes(&tlas.to_bytes()).unwrap();
        prop_assert_eq!(&loaded, &tlas);
        for q in &probe {
            prop_assert_eq!(loaded.iter(*q).collect::<Vec<_>>(), tlas.iter(*q).collect::<Vec<_>>());
        }
    }

    /// Changed bytes inside the sections, checksums made to match: refused, or loaded and
    /// exact.
    #[test]
    fn a_hostile_blas_file_is_refused_or_exact(
        seed in any::<u64>(),
        changes in 1usize..6,
        rays in proptest::collection::vec(ray(20.0), 8),
    ) {
        let (_, blas) = terrain_blas(6, &BuildParams::sah());
        let bytes = hostile(blas.to_bytes(), seed, changes);
        hostile_blas_is_exact_or_refused(&bytes, &rays)?;
    }

    #[test]
    fn a_hostile_scene_file_is_refused_or_answers(seed in any::<u64>(), changes in 1usize..4) {
        let scene = mixed_scene(true);
        let bytes = hostile(scene.to_bytes(), seed, changes);
        if let Ok(loaded) = Scene::from_bytes(&bytes) {
            for r in scene_rays(&scene, 64, seed) {
                let _ = loaded.closest_hit(&r);
                let _ = loaded.any_hit(&r);
            }
            let _ = loaded.iter(scene.bounds()).count();
        }
    }
}

/// The hostile files above are what they claim: resealed, an unchanged file loads, and
/// changed ones get past every checksum to the checks of the contents.
#[test]
fn resealed_files_reach_the_content_checks() {
    let (_, blas) = terrain_blas(6, &BuildParams::sah());
    let mut same = blas.to_bytes();
    reseal(&mut same);
    assert_eq!(TriangleBlas::from_bytes(&same).unwrap(), blas);
    let (mut loaded, mut malformed) = (0, 0);
    for seed in 0..400 {
        let bytes = hostile(same.clone(), seed, 1);
        match TriangleBlas::from_bytes(&bytes) {
            Ok(_) => loaded += 1,
            Err(FileError::Malformed(_)) => malformed += 1,
            Err(e) => panic!("a resealed file failed a check before the contents: {e}"),
        }
    }
    assert!(malformed > 200 && loaded > 0, "{malformed} refused, {loaded} loaded");
}

/// A packet lane whose triangle a build would have left out (here a repeated corner,
/// inside its boxes and with every checksum right) is refused: the walks would answer
/// for a triangle the mesh does not have.
#[test]
fn a_triangle_no_build_keeps_is_refused() {
    let (_, blas) = terrain_blas(6, &BuildParams::sah());
    let mut bytes = blas.to_bytes();
    let packets = sections(&bytes)[6].clone();
    // Packet 0, lane 0: corner v2 (bytes 96.. of the packet) made equal to v0, per axis.
    for axis in 0..3 {
        let (v0, v2) = (packets.start + axis * 16, packets.start + 96 + axis * 16);
        let corner: [u8; 4] = bytes[v0..v0 + 4].try_into().unwrap();
        bytes[v2..v2 + 4].copy_from_slice(&corner);
    }
    reseal(&mut bytes);
    let err = TriangleBlas::from_bytes(&bytes).unwrap_err();
    assert!(matches!(err, FileError::Malformed(_)), "{err}");
    assert!(err.to_string().contains("no build keeps"), "{err}");
}

/// A refit that makes a triangle unusable leaves the empty lane in its place, and such a
/// BLAS saves and loads as it is, answering as before.
#[test]
fn a_blas_refitted_past_an_unusable_triangle_loads_as_saved() {
    let (mut tris, mut blas) = terrain_blas(6, &BuildParams::sah());
    tris[3] = Triangle::new(Vec3::NAN, Vec3::ZERO, Vec3::ONE);
    tris[7] = Triangle::new(Vec3::ONE, Vec3::ONE, Vec3::ONE);
    blas.refit(&tris).unwrap();
    assert!(blas.triangle(3).is_some_and(|t| t.v0.is_nan() && t.v1.is_nan() && t.v2.is_nan()));
    let loaded = TriangleBlas::from_bytes(&blas.to_bytes()).unwrap();
    assert_eq!(loaded.to_bytes(), blas.to_bytes());
    let ray = Ray::new(Vec3::new(1.0, 5.0, 1.0), -Vec3::Y);
    assert_eq!(loaded.closest_hit(&ray), blas.closest_hit(&ray));
}

/// A binary leaf whose box no longer holds its triangles (its box shrunk to a sliver, still
/// inside its parent, every checksum right) is refused: the box, pair and nearest-point
/// queries walk the binary tree and would miss them. So is a wide leaf lane that names
/// another binary leaf than the one of its slots.
#[test]
fn a_binary_leaf_that_misses_its_triangles_is_refused() {
    let (_, blas) = terrain_blas(6, &BuildParams::sah());
    let bytes = blas.to_bytes();
    let nodes = sections(&bytes)[2].clone();
    let word = |b: &[u8], at: usize| i32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    let leaves: Vec<usize> =
        (nodes.start..nodes.end).step_by(32).filter(|&n| word(&bytes, n + 12) < 0).collect();
    assert!(leaves.len() > 2, "a tree of several leaves");

    let mut shrunk = bytes.clone();
    // max.x := min.x: the leaf's triangles reach past it.
    let min_x: [u8; 4] = shrunk[leaves[1]..leaves[1] + 4].try_into().unwrap();
    shrunk[leaves[1] + 16..leaves[1] + 20].copy_from_slice(&min_x);
    reseal(&mut shrunk);
    let err = TriangleBlas::from_bytes(&shrunk).unwrap_err();
    assert!(matches!(err, FileError::Malformed(_)), "{err}");
    assert!(err.to_string().contains("is not the leaf of its slots"), "{err}");

    // A binary leaf holding one slot fewer than the leaf lane of the same rank: the two
    // trees no longer describe the same leaves.
    let mut fewer = bytes.clone();
    let leaf = leaves.iter().copied().find(|&n| word(&bytes, n + 28) > 1).expect("a leaf of two or more");
    let count = word(&bytes, leaf + 28);
    fewer[leaf + 28..leaf + 32].copy_from_slice(&(count - 1).to_le_bytes());
    reseal(&mut fewer);
    let err = TriangleBlas::from_bytes(&fewer).unwrap_err();
    assert!(matches!(err, FileError::Malformed(_)), "{err}");
}

/// A BLAS refitted to moved triangles (some of them collapsed to a point, some pushed far
/// out) saves and loads as it is: its binary leaves and its wide leaf lanes, refitted each
/// on their own, still nest as a load requires.
#[test]
fn a_refitted_blas_loads_as_saved() {
    let (tris, mut blas) = terrain_blas(12, &BuildParams::sah());
    let mut rng = accel_core::generate::SplitMix64::new(5);
    for round in 0..4 {
        let moved: Vec<Triangle> = tris
            .iter()
            .map(|t| {
                let shift = Vec3::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(-0.5, 0.5))
                    * round as f32;
                match rng.next_u64() % 16 {
                    0 => Triangle::new(t.v0, t.v0, t.v0),
                    1 => Triangle::new(t.v0 * 1e3, t.v1 * 1e3, t.v2 * 1e3),
                    _ => Triangle::new(t.v0 + shift, t.v1 + shift, t.v2),
                }
            })
            .collect();
        blas.refit(&moved).unwrap();
        let loaded =
            TriangleBlas::from_bytes(&blas.to_bytes()).unwrap_or_else(|e| panic!("round {round}: {e}"));
        assert_eq!(loaded.to_bytes(), blas.to_bytes());
    }
}

/// A BLAS's slots are its packet lanes, each leaf starting a packet with padding between
/// (every checksum right in each case): an id in a padding slot, a leaf slot holding the
/// padding mark, and one id in two leaf slots are each refused.
#[test]
fn padding_slots_hold_no_triangle_and_leaf_slots_hold_one() {
    let (tris, blas) = terrain_blas(9, &BuildParams::sah());
    let indices = blas.bvh().indices();
    let pad =
        indices.iter().position(|&id| id == accel_core::Bvh::PADDING).expect("a leaf leaves lanes empty");
    let held = indices.iter().position(|&id| id != accel_core::Bvh::PADDING).unwrap();
    assert_eq!(indices.len() % 4, 0);
    assert_eq!(indices.iter().filter(|&&id| id != accel_core::Bvh::PADDING).count(), tris.len());
    let bytes = blas.to_bytes();
    let ids_at = sections(&bytes)[3].start;
    let put = |b: &mut Vec<u8>, at: usize, word: u32| {
        b[at..at + 4].copy_from_slice(&word.to_le_bytes());
        reseal(b);
    };

    let mut filled = bytes.clone();
    put(&mut filled, ids_at + 4 * pad, indices[held]);
    let err = TriangleBlas::from_bytes(&filled).unwrap_err();
    assert!(matches!(err, FileError::Malformed(_)), "{err}");
    assert!(err.to_string().contains("are not padding"), "{err}");

    let mut emptied = bytes.clone();
    put(&mut emptied, ids_at + 4 * held, accel_core::Bvh::PADDING);
    let err = TriangleBlas::from_bytes(&emptied).unwrap_err();
    assert!(matches!(err, FileError::Malformed(_)), "{err}");
    assert!(err.to_string().contains("primitives named in slots"), "{err}");

    let other = indices.iter().rposition(|&id| id != accel_core::Bvh::PADDING).unwrap();
    assert_ne!(other, held);
    let mut twice = bytes.clone();
    put(&mut twice, ids_at + 4 * other, indices[held]);
    let err = TriangleBlas::from_bytes(&twice).unwrap_err();
    assert!(matches!(err, FileError::Malformed(_)), "{err}");
    assert!(err.to_string().contains("named twice"), "{err}");
}

/// A BLAS lists the ids its build left out, so that with its slots' ids they name every
/// input id once (and its input count is bounded by its file): it round-trips, and a
/// list that names a held id, or that is shorter than the tree's count (a file claiming
/// far more inputs than it holds), is refused (every checksum right in each case).
#[test]
fn excluded_ids_and_slots_name_every_input_once() {
    let (mut tris, _) = terrain_blas(5, &BuildParams::sah());
    for i in [3, 17, 40] {
        tris[i] = Triangle::new(tris[i].v0, tris[i].v0, tris[i].v1);
    }
    let blas = TriangleBlas::from_triangles(&tris, &BuildParams::sah()).unwrap();
    assert_eq!(blas.bvh().primitive_count() + 3, tris.len());
    let bytes = blas.to_bytes();
    let loaded = TriangleBlas::from_bytes(&bytes).unwrap();
    assert_eq!(loaded, blas);
    assert_eq!(loaded.triangle(17), None);
    assert_eq!(loaded.triangle(18), blas.triangle(18));
    refuses_bad_excluded_lists(&bytes, [3, 17, 40], 18, |b| TriangleBlas::from_bytes(b).map(|_| ()));
}

/// Writes `word` at byte `at` of a file and makes its checksums right again.
fn put_word(file: &mut [u8], at: usize, word: u32) {
    file[at..at + 4].copy_from_slice(&word.to_le_bytes());
    reseal(file);
}

/// A file whose last section lists the excluded ids `listed` (three, in order) is
/// refused, checksums right, when the list names `held` (an id in a slot) or comes out of
/// order.
fn refuses_bad_excluded_lists(
    bytes: &[u8],
    listed: [u32; 3],
    held: u32,
    load: impl Fn(&[u8]) -> Result<(), FileError>,
) {
    let excluded = sections(bytes).last().unwrap().clone();
    assert_eq!(excluded.len(), 12, "three excluded ids");
    let mut named_twice = bytes.to_vec();
    put_word(&mut named_twice, excluded.start + 4, held);
    let err = load(&named_twice).unwrap_err();
    assert!(matches!(err, FileError::Malformed(_)), "{err}");
    assert!(err.to_string().contains("named twice"), "{err}");
    let mut reordered = bytes.to_vec();
    put_word(&mut reordered, excluded.start, listed[2]);
    put_word(&mut reordered, excluded.start + 8, listed[0]);
    let err = load(&reordered).unwrap_err();
    assert!(err.to_string().contains("out of order"), "{err}");
}

/// A TLAS lists the entities its build left out, as a BLAS does, so that a file cannot
/// claim more entities than it holds: it round-trips, and a list that names a held
/// entity, or that is out of order, or a header claiming more entities than the list and
/// the slots name, is refused (every checksum right in each case).
#[test]
fn a_tlas_names_every_entity_once() {
    let mut boxes = accel_core::generate::random_boxes(40, 10.0, 1.0, 9);
    for i in [5, 11, 30] {
        boxes[i] = Aabb3::new(Vec3::ONE, Vec3::ZERO);
    }
    let tlas = EntityTlas::build(&boxes, &BuildParams::sah()).unwrap();
    assert_eq!((tlas.len(), tlas.bvh().primitive_count()), (40, 37));
    let bytes = tlas.to_bytes();
    let loaded = EntityTlas::from_bytes(&bytes).unwrap();
    assert_eq!(loaded, tlas);
    refuses_bad_excluded_lists(&bytes, [5, 11, 30], 12, |b| EntityTlas::from_bytes(b).map(|_| ()));
    // The header's entity and excluded counts raised together by a billion: the file
    // would claim entities it holds nothing for.
    let header = sections(&bytes)[0].clone();
    let mut claims = bytes.clone();
    put_word(&mut claims, header.start, 40 + 1_000_000_000);
    put_word(&mut claims, header.start + 4, 3 + 1_000_000_000);
    let err = EntityTlas::from_bytes(&claims).unwrap_err();
    assert!(matches!(err, FileError::Malformed(_)), "{err}");
}

/// Spatial splits cut triangles: a TLAS file that claims them (its entities could then sit
/// in several slots) is refused, checksums right.
#[test]
fn a_tlas_with_spatial_splits_is_refused() {
    let boxes = accel_core::generate::random_boxes(40, 10.0, 1.0, 9);
    let bytes = EntityTlas::build(&boxes, &BuildParams::sah()).unwrap().to_bytes();
    let header = sections(&bytes)[0].clone();
    let mut spatial = bytes.clone();
    // The strategy word follows the entity count, the excluded count and the depth.
    assert_eq!(u32::from_le_bytes(spatial[header.start + 12..header.start + 16].try_into().unwrap()), 1);
    spatial[header.start + 12..header.start + 16].copy_from_slice(&2u32.to_le_bytes());
    reseal(&mut spatial);
    let err = EntityTlas::from_bytes(&spatial).unwrap_err();
    assert!(err.to_string().contains("spatial splits in a tree over boxes"), "{err}");
}
