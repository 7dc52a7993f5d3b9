//! The binary on real scenes from the scenes folder (`accel_testdata::scenes`, read in place): hit files agree with
//! obvhs, `validate` passes, every malformed file gives a load or a one-line exit 2.
//! Skips with a message when the folder is absent.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::Triangle;
use accel_testdata::scenes;
use common::{accel, assert_one_line_error, scratch};
use std::path::Path;

/// Scenes for the ray checks: scans, an architectural interior (gzipped OBJ), instanced
/// and hierarchical glTFs.
const RAY_SCENES: &[&str] = &[
    "obj/stanford-bunny.obj",
    "obj/kitchen/kitchen.obj.gz",
    "obj/CornellBox-Sphere.obj",
    "gltf/CesiumMilkTruck/CesiumMilkTruck.gltf",
    "gltf/BrainStem/BrainStem.gltf",
    "gltf/SciFiHelmet/SciFiHelmet.gltf",
    "gltf/Fox/Fox.glb",
    // Three meshes each placed once under node transforms: merged into one BLAS in world
    // space, which validate's twin tests there too.
    "gltf/Lantern/Lantern.gltf",
];

/// Closest hits of `rays` by obvhs's BVH2 over the scene's world-space triangles:
/// `(instance, triangle, t)` or `None`.
fn obvhs_hits(scene: &Path, rays: &[accel_core::Ray]) -> Vec<Option<(u32, u32, f32)>> {
    let data = accel_import::load(scene).unwrap();
    let mut world = Vec::new();
    let mut owner = Vec::new();
    for (id, inst) in data.instances.iter().enumerate() {
        let m = inst.world_from_object;
        let mesh = &data.meshes[inst.mesh.index()];
        for (t, tri) in Triangle::from_indexed(&mesh.vertices, &mesh.indices).unwrap().iter().enumerate() {
            world.push(obvhs::triangle::Triangle {
                v0: m.transform_point3(tri.v0).into(),
                v1: m.transform_point3(tri.v1).into(),
                v2: m.transform_point3(tri.v2).into(),
            });
            owner.push((id as u32, t as u32));
        }
    }
    let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(
        &world,
        obvhs::BvhBuildParams::medium_build(),
        &mut Default::default(),
    );
    rays.iter()
        .map(|r| {
            let mut hit = obvhs::ray::RayHit::none();
            let ray = obvhs::ray::Ray::new(r.origin.into(), r.direction().into(), r.t_min, r.t_max);
            bvh.ray_traverse(ray, &mut hit, |ray, id| {
                world[bvh.primitive_indices[id] as usize].intersect(ray)
            })
            .then(|| {
                let (i, t) = owner[bvh.primitive_indices[hit.primitive_id as usize] as usize];
                (i, t, hit.t)
            })
        })
        .collect()
}

#[test]
fn hit_files_agree_with_obvhs_on_real_scenes() {
    let Some(dir) = scenes() else { return };
    let tmp = scratch("real-hits");
    for name in RAY_SCENES {
        let scene = dir.join(name);
        // Rays from around the scene towards it: random origins and directions in its bounds.
        let stats = accel(&["stats", scene.to_str().unwrap(), "--json"]).json();
        let b: Vec<f32> =
            stats["bounds"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect();
        let mut rng = accel_core::generate::SplitMix64::new(17);
        let lo = accel_core::Vec3::new(b[0], b[1], b[2]);
        let hi = accel_core::Vec3::new(b[3], b[4], b[5]);
        let bounds = accel_core::Aabb3::new(lo, hi);
        let mut text = String::new();
        let mut rays = Vec::new();
        for _ in 0..4000 {
            let o = rng.point_in(&bounds.expand(bounds.extent().max_element() * 0.5));
            let target = rng.point_in(&bounds);
            let d = (target - o).normalize();
            text.push_str(&format!("{:?} {:?} {:?} {:?} {:?} {:?}\n", o.x, o.y, o.z, d.x, d.y, d.z));
            rays.push(accel_core::Ray::new(o, d));
        }
        let (ray_file, hit_file) = (tmp.join("rays.txt"), tmp.join("hits.txt"));
        std::fs::write(&ray_file, text).unwrap();
        let run = accel(&[
            "trace",
            scene.to_str().unwrap(),
            "--rays",
            ray_file.to_str().unwrap(),
            "--hits",
            hit_file.to_str().unwrap(),
        ]);
        assert_eq!(run.code, 0, "{name}: {}", run.stderr);
        // The file's rays, read back by accel, are renormalised: recompute them the same way.
        let theirs = obvhs_hits(&scene, &rays);
        let hits = std::fs::read_to_string(&hit_file).unwrap();
        let mut agree = 0;
        let mut hit_count = 0;
        for (line, want) in hits.lines().zip(&theirs) {
            let f: Vec<&str> = line.split(' ').collect();
            let ours = (f.len() == 6).then(|| {
                (f[2].parse::<u32>().unwrap(), f[3].parse::<u32>().unwrap(), f[1].parse::<f32>().unwrap())
            });
            hit_count += usize::from(ours.is_some());
            let same = match (ours, want) {
                (None, None) => true,
                (Some((i, t, d)), Some((wi, wt, wd))) => {
                    (i, t) == (*wi, *wt) || (d - wd).abs() <= 1e-4 * (1.0 + wd.abs())
                }
                _ => false,
            };
            agree += usize::from(same);
        }
        let share = agree as f64 / rays.len() as f64;
        eprintln!("{name}: {agree}/{} rays agree with obvhs ({hit_count} hits)", rays.len());
        assert!(share >= 0.999, "{name}: only {:.4}% agree", share * 100.0);
        assert!(hit_count > rays.len() / 4, "{name}: too few hits ({hit_count}) to mean anything");
    }
}

#[test]
fn validate_passes_on_real_scenes() {
    let Some(dir) = scenes() else { return };
    for name in RAY_SCENES {
        let run = accel(&["validate", dir.join(name).to_str().unwrap(), "--rays", "3000", "--json"]);
        assert_eq!(run.code, 0, "{name}: {}\n{}", run.stdout, run.stderr);
        assert_eq!(run.json()["pass"], true, "{name}");
    }
}

/// The world-space triangles of a scene, every instance flattened.
fn world_triangles(scene: &Path) -> Vec<accel_core::Triangle> {
    let data = accel_import::load(scene).unwrap();
    let mut world = Vec::new();
    for inst in &data.instances {
        let m = inst.world_from_object;
        let mesh = &data.meshes[inst.mesh.index()];
        for t in Triangle::from_indexed(&mesh.vertices, &mesh.indices).unwrap() {
            world.push(accel_core::Triangle::new(
                m.transform_point3(t.v0),
                m.transform_point3(t.v1),
                m.transform_point3(t.v2),
            ));
        }
    }
    world
}

/// The default build's reinsertion probe mends the kitchen (SAH 54.4 → 44.9 when written)
/// and leaves the bunny, which top-down SAH splits well, exactly as the plain build.
#[test]
fn the_reinsertion_probe_mends_the_kitchen_and_leaves_the_bunny() {
    let Some(dir) = scenes() else { return };
    use accel_core::{BuildParams, TriangleBlas};
    for (name, most) in [("obj/kitchen/kitchen.obj.gz", 0.9), ("obj/stanford-bunny.obj", 1.0)] {
        let tris = world_triangles(&dir.join(name));
        let cost = |p: &BuildParams| TriangleBlas::from_triangles(&tris, p).unwrap().bvh().sah_cost();
        let (plain, probed) =
            (cost(&BuildParams::sah().with_reinsertion_probe(false)), cost(&BuildParams::sah()));
        eprintln!("{name}: SAH {plain:.2} -> {probed:.2} with the probe");
        if most < 1.0 {
            assert!(probed <= plain * most, "{name}: {plain} -> {probed}");
        } else {
            assert_eq!(probed, plain, "{name}: the tree changed");
        }
    }
}

#[test]
fn stats_on_every_listed_scene_matches_the_independent_count() {
    let Some(dir) = scenes() else { return };
    let table = std::fs::read_to_string(dir.join("scenes.tsv")).unwrap();
    for line in table.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let cols: Vec<&str> = line.split('\t').collect();
        let run = accel(&["stats", dir.join(cols[0]).to_str().unwrap(), "--json"]);
        assert_eq!(run.code, 0, "{}: {}", cols[0], run.stderr);
        let j = run.json();
        assert_eq!(j["triangles"].as_u64().unwrap().to_string(), cols[2], "{}", cols[0]);
        assert_eq!(j["unique_triangles"].as_u64().unwrap().to_string(), cols[1], "{}", cols[0]);
    }
}

#[test]
fn malformed_files_load_or_fail_with_one_line() {
    let Some(dir) = scenes() else { return };
    let mut stack = vec![dir.join("malformed")];
    let mut files = Vec::new();
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if accel_import::Format::of(&p).is_some() {
                files.push(p);
            }
        }
    }
    files.sort();
    let (mut loaded, mut refused) = (0, 0);
    for f in &files {
        let run = accel(&["stats", f.to_str().unwrap(), "--json"]);
        if run.code == 0 {
            loaded += 1;
            run.json();
        } else {
            refused += 1;
            assert_one_line_error(&run, &f.file_name().unwrap().to_string_lossy());
        }
    }
    eprintln!("{} malformed files: {loaded} load, {refused} refused with exit 2", files.len());
    assert!(loaded > 0 && refused > 0);
}
