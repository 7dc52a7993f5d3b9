//! The GPU traversal (`gpu/trace.wgsl` over accel-core's `GpuScene`) against the CPU's
//! scene queries, run on whatever adapter wgpu finds (Mesa's lavapipe on machines without
//! a GPU): on primary and random rays of scenes with shared meshes, merged meshes and
//! turned instances, at least 99.9% of the rays get the CPU's hit (same instance and
//! triangle, `t` within float tolerance, or both miss), and every other ray grazes an edge
//! or ties (two triangles at the same distance), where rounding decides. The CPU scenes
//! are built with Möller–Trumbore, the test the shader runs. On wgpu's GL fallback (no
//! Vulkan driver), which runs no compute shaders, the tracer must refuse with
//! `GpuError::NoStorageBuffers`, and the comparisons are skipped.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_core::generate::SplitMix64;
use accel_core::{
    Affine3A, BuildParams, GpuScene, Intersector, Quat, Ray, Scene, SceneBuilder, SceneHit, Vec3,
};
use accel_picture::PinholeCamera;
use accel_viewer::gpu::{GpuError, GpuHit, GpuPicture, GpuTracer};

/// Barycentric distance from an edge within which the two tests may decide apart.
const GRAZING: f32 = 1e-4;

fn rays_for(scene: &Scene, n: usize, seed: u64) -> Vec<Ray> {
    let camera = PinholeCamera::framing(&scene.bounds());
    let (w, h) = (160u32, 90u32);
    let mut rays: Vec<Ray> =
        (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| camera.ray(x, y, w, h)).collect();
    let b = scene.bounds();
    let grown = (b.max - b.min) * 0.05;
    let mut rng = SplitMix64::new(seed);
    rays.extend((0..n).map(|_| {
        let o = b.min - grown
            + (b.max - b.min + grown * 2.0) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        Ray::new(o, rng.unit_vector())
    }));
    rays
}

/// How a GPU hit compares with the CPU's.
#[derive(Debug, PartialEq)]
enum Outcome {
    Same,
    /// Different, where rounding decides: an edge grazed, or a tie in distance.
    Excused,
    Different,
}

fn compare(ray: &Ray, cpu: Option<SceneHit>, gpu: &GpuHit, extent: f32) -> Outcome {
    let tol =
        |t: f32| (t.abs() + (ray.origin.abs().max_element() + extent) / ray.direction().length()) * 1e-5;
    let grazes = |u: f32, v: f32| u.min(v).min(1.0 - u - v) <= GRAZING;
    match (cpu, gpu.is_hit()) {
        (None, false) => Outcome::Same,
        (Some(c), true) if (c.instance.0, c.hit.triangle) == (gpu.instance, gpu.triangle) => {
            if (c.hit.t - gpu.t).abs() <= tol(c.hit.t) { Outcome::Same } else { Outcome::Different }
        }
        (Some(c), true) => {
            if (c.hit.t - gpu.t).abs() <= tol(c.hit.t) || grazes(c.hit.u, c.hit.v) || grazes(gpu.u, gpu.v) {
                Outcome::Excused
            } else {
                Outcome::Different
            }
        }
        (Some(c), false) if grazes(c.hit.u, c.hit.v) || ray.t_max - c.hit.t <= tol(c.hit.t) => {
            Outcome::Excused
        }
        (None, true) if grazes(gpu.u, gpu.v) => Outcome::Excused,
        _ => Outcome::Different,
    }
}

fn check(name: &str, scene: &Scene, tracer: &GpuTracer, rays: &[Ray]) {
    let hits = tracer.trace(rays).unwrap();
    assert_eq!(hits.len(), rays.len());
    let extent = scene.bounds().min.abs().max(scene.bounds().max.abs()).max_element();
    let (mut same, mut excused, mut hit) = (0usize, 0usize, 0usize);
    for (ray, gpu) in rays.iter().zip(&hits) {
        let cpu = scene.closest_hit(ray);
        hit += usize::from(cpu.is_some());
        match compare(ray, cpu, gpu, extent) {
            Outcome::Same => same += 1,
            Outcome::Excused => excused += 1,
            Outcome::Different => panic!("{name}: {ray:?}: CPU {cpu:?}, GPU {gpu:?}"),
        }
    }
    let agreement = same as f64 / rays.len() as f64;
    eprintln!(
        "{name}: {same} of {} rays the same ({:.4}%), {excused} excused, {hit} hit",
        rays.len(),
        agreement * 100.0
    );
    assert!(agreement >= 0.999, "{name}: {same} of {} the same", rays.len());
    assert!(hit > rays.len() / 10, "{name}: too few rays hit ({hit}) to test anything");
}

/// The device to trace on, or `None` (said on stderr) where wgpu found only its GL
/// fallback, which runs no compute shaders: there the tracer must refuse, not fail later.
fn device() -> Option<(wgpu::Device, wgpu::Queue)> {
    let state = accel_viewer::headless::render_state().expect("a wgpu adapter (lavapipe without a GPU)");
    let (device, queue) = (state.device.clone(), state.queue.clone());
    if device.limits().max_storage_buffers_per_shader_stage == 0 {
        let refused = GpuTracer::new(&device, &queue, &GpuScene::new(&mixed_scene()));
        assert!(matches!(refused, Err(GpuError::NoStorageBuffers)), "a GL adapter refuses to trace");
        eprintln!("gpu_trace: skipped, the adapter has no compute storage buffers (install Mesa's lavapipe)");
        return None;
    }
    Some((device, queue))
}

/// Meshes placed once under turns and moves (merged for rays), the largest placed three
/// times more (instanced: its copies would add more triangles than the meshes hold), and
/// a lone triangle.
fn mixed_scene() -> Scene {
    let mut builder = SceneBuilder::new(BuildParams::sah()).with_intersector(Intersector::MollerTrumbore);
    let mut ids = Vec::new();
    for k in 0..4u32 {
        let m = accel_core::generate::terrain(10 + 3 * k, 6.0, u64::from(k));
        ids.push(builder.add_mesh(&m.vertices, &m.indices).unwrap());
    }
    for (k, &id) in ids.iter().enumerate() {
        let turn = Quat::from_rotation_y(0.4 * k as f32) * Quat::from_rotation_x(0.1 * k as f32);
        builder
            .add_instance(id, Affine3A::from_rotation_translation(turn, Vec3::new(7.0 * k as f32, 0.0, 0.0)))
            .unwrap();
    }
    for k in 0..3 {
        let m = Affine3A::from_scale_rotation_translation(
            Vec3::splat(0.5 + 0.25 * k as f32),
            Quat::from_rotation_z(0.3 * k as f32),
            Vec3::new(3.0 * k as f32, 6.0, 2.0),
        );
        builder.add_instance(ids[3], m).unwrap();
    }
    let tri = builder
        .add_mesh(
            &[Vec3::new(0.0, -3.0, 0.0), Vec3::new(4.0, -3.0, 0.0), Vec3::new(0.0, -3.0, 4.0)],
            &[[0, 1, 2]],
        )
        .unwrap();
    builder.add_instance(tri, Affine3A::IDENTITY).unwrap();
    builder.build().unwrap()
}

#[test]
fn gpu_hits_are_the_cpus_on_every_kind_of_scene() {
    let Some((device, queue)) = device() else { return };
    let built = |data: &accel_import::SceneData| {
        let p = BuildParams::sah();
        data.build_scene_with(&p, &p.for_boxes(), Intersector::MollerTrumbore).unwrap()
    };
    let demo = built(&accel_import::load_demo().unwrap());
    let mixed = mixed_scene();
    let instanced = {
        let data = accel_import::load_demo().unwrap();
        let mut b = SceneBuilder::new(BuildParams::sah())
            .with_baking(false)
            .with_intersector(Intersector::MollerTrumbore);
        for m in &data.meshes {
            b.add_mesh(&m.vertices, &m.indices).unwrap();
        }
        for i in &data.instances {
            b.add_instance(i.mesh, i.world_from_object).unwrap();
        }
        b.build().unwrap()
    };
    assert_eq!(
        mixed.baked_instances(),
        4,
        "the mixed scene merges the meshes placed once, the lone triangle's among them"
    );
    for (name, scene) in [("demo", &demo), ("demo instanced", &instanced), ("mixed", &mixed)] {
        let tracer = GpuTracer::new(&device, &queue, &GpuScene::new(scene)).unwrap();
        check(name, scene, &tracer, &rays_for(scene, 20_000, 3));
    }
    if let Some(dir) = accel_testdata::scenes() {
        for file in ["obj/kitchen/kitchen.obj.gz", "gltf/BrainStem/BrainStem.gltf"] {
            let path = dir.join(file);
            let Ok(data) = accel_import::load(&path) else { continue };
            let scene = built(&data);
            let tracer = GpuTracer::new(&device, &queue, &GpuScene::new(&scene)).unwrap();
            check(file, &scene, &tracer, &rays_for(&scene, 10_000, 5));
        }
    }
}

#[test]
fn the_pictures_colour_what_the_rays_hit() {
    let Some((device, queue)) = device() else { return };
    let scene = mixed_scene();
    let tracer = GpuTracer::new(&device, &queue, &GpuScene::new(&scene)).unwrap();
    let camera = PinholeCamera::framing(&scene.bounds());
    let rays: Vec<Ray> = (0..48u32)
        .flat_map(|y| (0..64u32).map(move |x| (x, y)))
        .map(|(x, y)| camera.ray(x, y, 64, 48))
        .collect();
    let background = [26u8, 26, 31, 255];
    for picture in
        [GpuPicture::Depth { near: 0.0, far: 100.0 }, GpuPicture::Normals, GpuPicture::Heatmap { top: 60 }]
    {
        let (hits, rgba) = tracer.picture(&rays, picture).unwrap();
        assert_eq!(rgba.len(), 4 * rays.len());
        for (hit, px) in hits.iter().zip(rgba.chunks_exact(4)) {
            if matches!(picture, GpuPicture::Heatmap { .. }) {
                assert_eq!(px[3], 255);
            } else {
                assert_eq!(
                    px == background,
                    !hit.is_hit(),
                    "{picture:?}: a hit pixel is background or a miss is not"
                );
            }
        }
    }
    // An empty scene: every ray misses.
    let empty = SceneBuilder::new(BuildParams::sah()).build().unwrap();
    let tracer = GpuTracer::new(&device, &queue, &GpuScene::new(&empty)).unwrap();
    assert!(tracer.trace(&rays).unwrap().iter().all(|h| !h.is_hit()));
}
