//! `accel bench`: accel and obvhs side by side, in one process, on the same world-space
//! triangles and the same rays: build time, SAH cost (one formula for both), closest-hit
//! and any-hit throughput for primary and random rays, single- and multi-threaded, with
//! medians over repetitions and the ratios accel / obvhs. accel is timed three ways: the
//! world's triangles merged into one BLAS (what obvhs gets), the scene as loaded from its
//! file (`Scene::closest_hit`, one ray at a time), and the scene's batch query
//! (`Scene::closest_hit_batch`, coherent groups walked as packets). Primary rays are
//! handed over in 4 × 4 tiles, to every engine alike.
//!
//! obvhs runs in its documented configuration: `BvhBuildParams::medium_build()` for BVH2 and
//! CWBVH, its `Triangle::intersect`, triangles reordered by `primitive_indices` so the
//! callback indexes them directly (as its own benchmark does). Built with the `embree`
//! feature, Embree 3 joins them at medium and high build quality (one thread, its own
//! kernels for this CPU), and every row says how the scene compares with the best peer.

use super::{thread_count, thread_pool};
use crate::budget::Budget;
use crate::camera::random_rays;
use crate::cli::{BenchArgs, BuildOptions, Builder};
use crate::failure::{Failure, Result};
use crate::output::{Report, emit, say};
use crate::scene_input;
use accel_core::{Aabb3, BuildParams, Bvh, Ray, Scene, Triangle, TriangleBlas, Vec3};
use accel_picture::PinholeCamera;
use rayon::prelude::*;
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// The engines compared ray by ray (the scene's batch query is timed beside them).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Engine {
    Accel,
    Scene,
    ObvhsBvh2,
    ObvhsCwbvh,
    /// Embree at the quality of [`EMBREE_QUALITIES`]`[k]`.
    #[cfg(feature = "embree")]
    Embree(usize),
}

/// Embree's build qualities, in the order of its scenes and columns.
#[cfg(feature = "embree")]
const EMBREE_QUALITIES: [(accel_embree::Quality, &str); 2] =
    [(accel_embree::Quality::Medium, "Embree medium"), (accel_embree::Quality::High, "Embree high")];

impl Engine {
    /// Every engine of this build: accel's two, obvhs's two, and Embree's where linked.
    fn all() -> Vec<Engine> {
        #[allow(unused_mut)]
        let mut all = vec![Engine::Accel, Engine::Scene, Engine::ObvhsBvh2, Engine::ObvhsCwbvh];
        #[cfg(feature = "embree")]
        all.extend((0..EMBREE_QUALITIES.len()).map(Engine::Embree));
        all
    }

    fn name(self) -> &'static str {
        match self {
            Engine::Accel => "accel",
            Engine::Scene => "accel Scene",
            Engine::ObvhsBvh2 => "obvhs BVH2",
            Engine::ObvhsCwbvh => "obvhs CWBVH",
            #[cfg(feature = "embree")]
            Engine::Embree(k) => EMBREE_QUALITIES[k].1,
        }
    }

    /// Whether this is another library (what the scene is compared with).
    fn is_peer(self) -> bool {
        !matches!(self, Engine::Accel | Engine::Scene)
    }
}

/// The structures: three over one world triangle list, and the scene as loaded.
struct Structures {
    accel: TriangleBlas,
    scene: Scene,
    bvh2: obvhs::bvh2::Bvh2,
    cwbvh: obvhs::cwbvh::CwBvh,
    /// World triangles in BVH2 / CWBVH slot order, for direct indexing in callbacks.
    bvh2_tris: Vec<obvhs::triangle::Triangle>,
    cwbvh_tris: Vec<obvhs::triangle::Triangle>,
    /// Embree's scenes, one per [`EMBREE_QUALITIES`] entry.
    #[cfg(feature = "embree")]
    embree: Vec<accel_embree::EmbreeScene>,
}

/// How long [`timed`] runs its work before timing it.
const WARM_UP: std::time::Duration = std::time::Duration::from_millis(100);

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// Runs `f` untimed for at least [`WARM_UP`] (once at the least), then `repeats` times,
/// and returns the median seconds and the last result. The untimed runs take the
/// first-use costs: a fresh pool's threads starting and their first allocations (the
/// first threaded builds measured clearly slower than the next ones), and the scheduler
/// spreading newly woken threads over the cores (short threaded builds stayed slow for
/// several runs after a single untimed one).
fn timed<T>(repeats: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let warm_up = Instant::now();
    std::hint::black_box(f());
    while warm_up.elapsed() < WARM_UP {
        std::hint::black_box(f());
    }
    let mut times = Vec::with_capacity(repeats);
    let mut last = None;
    for _ in 0..repeats.max(1) {
        // The previous result goes first, so two are never held at once.
        drop(last.take());
        let start = Instant::now();
        last = Some(f());
        times.push(start.elapsed().as_secs_f64());
    }
    (median(times), last.unwrap_or_else(f))
}

/// [`timed`] for several builds at once: untimed runs of each in turn for at least
/// [`WARM_UP`] (each once at the least), then `repeats` rounds of each in turn. Each
/// build times itself (so that dropping its last result is not counted) and keeps its
/// result; returns each one's median seconds.
fn timed_in_turn(repeats: usize, builds: &mut [Box<dyn FnMut() -> f64 + '_>]) -> Vec<f64> {
    let warm_up = Instant::now();
    builds.iter_mut().for_each(|b| {
        b();
    });
    while warm_up.elapsed() < WARM_UP {
        builds.iter_mut().for_each(|b| {
            b();
        });
    }
    let mut times = vec![Vec::with_capacity(repeats); builds.len()];
    for _ in 0..repeats.max(1) {
        for (b, t) in builds.iter_mut().zip(&mut times) {
            t.push(b());
        }
    }
    times.into_iter().map(median).collect()
}

fn obvhs_ray(r: &Ray) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(r.origin.into(), r.direction().into(), r.t_min, r.t_max)
}

/// Closest-hit distance of one ray (infinity for a miss).
fn closest(s: &Structures, engine: Engine, r: &Ray) -> f32 {
    match engine {
        Engine::Accel => s.accel.closest_hit(r).map_or(f32::INFINITY, |h| h.t),
        Engine::Scene => s.scene.closest_hit(r).map_or(f32::INFINITY, |h| h.hit.t),
        Engine::ObvhsBvh2 => {
            let mut hit = obvhs::ray::RayHit::none();
            s.bvh2.ray_traverse(obvhs_ray(r), &mut hit, |ray, id| s.bvh2_tris[id].intersect(ray));
            hit.t
        }
        Engine::ObvhsCwbvh => {
            let mut hit = obvhs::ray::RayHit::none();
            s.cwbvh.ray_traverse(obvhs_ray(r), &mut hit, |ray, id| s.cwbvh_tris[id].intersect(ray));
            hit.t
        }
        #[cfg(feature = "embree")]
        Engine::Embree(k) => s.embree[k].closest_hit(r).map_or(f32::INFINITY, |(t, _)| t),
    }
}

/// Any-hit (shadow) test of one ray.
fn occluded(s: &Structures, engine: Engine, r: &Ray) -> bool {
    match engine {
        Engine::Accel => s.accel.any_hit(r).is_some(),
        Engine::Scene => s.scene.any_hit(r).is_some(),
        Engine::ObvhsBvh2 => {
            !s.bvh2.ray_traverse_miss(obvhs_ray(r), |ray, id| s.bvh2_tris[id].intersect(ray))
        }
        Engine::ObvhsCwbvh => {
            !s.cwbvh.ray_traverse_miss(obvhs_ray(r), |ray, id| s.cwbvh_tris[id].intersect(ray))
        }
        #[cfg(feature = "embree")]
        Engine::Embree(k) => s.embree[k].occluded(r),
    }
}

/// An obvhs preset: its name and its constructor.
type ObvhsPreset = (&'static str, fn() -> obvhs::BvhBuildParams);

/// obvhs 0.4's build presets, fastest first.
const OBVHS_PRESETS: [ObvhsPreset; 6] = [
    ("fastest_build", obvhs::BvhBuildParams::fastest_build),
    ("very_fast_build", obvhs::BvhBuildParams::very_fast_build),
    ("fast_build", obvhs::BvhBuildParams::fast_build),
    ("medium_build", obvhs::BvhBuildParams::medium_build),
    ("slow_build", obvhs::BvhBuildParams::slow_build),
    ("very_slow_build", obvhs::BvhBuildParams::very_slow_build),
];

/// One build in the preset sweep.
struct SweepBuild {
    name: &'static str,
    seconds: f64,
    sah_cost: f64,
}

/// The preset sweep: every obvhs preset and accel's SAH, quality and spatial builders.
struct Sweep {
    obvhs: Vec<SweepBuild>,
    accel: Vec<SweepBuild>,
}

impl Sweep {
    /// The fastest obvhs preset whose tree costs no more than `build`'s (the build-time
    /// target's yardstick), if any.
    fn fastest_reaching(&self, build: &SweepBuild) -> Option<&SweepBuild> {
        self.obvhs
            .iter()
            .filter(|o| o.sah_cost <= build.sah_cost)
            .min_by(|a, b| a.seconds.total_cmp(&b.seconds))
    }

    /// The obvhs preset of lowest cost.
    fn lowest_cost(&self) -> Option<&SweepBuild> {
        self.obvhs.iter().min_by(|a, b| a.sah_cost.total_cmp(&b.sah_cost))
    }

    /// The sweep as reported: every preset, and each accel build against them.
    fn report(&self) -> SweepReport {
        let lowest = self.lowest_cost();
        SweepReport {
            obvhs_bvh2: self
                .obvhs
                .iter()
                .map(|o| PresetRow { preset: o.name, seconds: o.seconds, sah_cost: o.sah_cost })
                .collect(),
            accel: self
                .accel
                .iter()
                .map(|a| {
                    let reaching = self.fastest_reaching(a);
                    AccelBuildRow {
                        builder: a.name,
                        seconds: a.seconds,
                        sah_cost: a.sah_cost,
                        fastest_obvhs_reaching_cost: reaching.map(|o| o.name),
                        ratio_vs_fastest_reaching: reaching.map(|o| a.seconds / o.seconds),
                        lowest_cost_obvhs: lowest.map(|o| o.name),
                        ratio_vs_lowest_cost_obvhs: lowest.map(|o| a.seconds / o.seconds),
                    }
                })
                .collect(),
        }
    }
}

/// The preset sweep's report (`build_presets`).
#[derive(Serialize)]
struct SweepReport {
    obvhs_bvh2: Vec<PresetRow>,
    accel: Vec<AccelBuildRow>,
}

#[derive(Serialize)]
struct PresetRow {
    preset: &'static str,
    seconds: f64,
    sah_cost: f64,
}

/// An accel build against the sweep: the fastest obvhs preset at or below its SAH cost
/// (none when no preset reaches it) and the lowest-cost preset, with time ratios.
#[derive(Serialize)]
struct AccelBuildRow {
    builder: &'static str,
    seconds: f64,
    sah_cost: f64,
    fastest_obvhs_reaching_cost: Option<&'static str>,
    ratio_vs_fastest_reaching: Option<f64>,
    lowest_cost_obvhs: Option<&'static str>,
    ratio_vs_lowest_cost_obvhs: Option<f64>,
}

impl SweepReport {
    fn text(&self, out: &mut String) {
        say!(out, "\nbuild presets, 1 thread: ms / SAH cost");
        for o in &self.obvhs_bvh2 {
            say!(out, "  obvhs {:<18} {:>10.2} ms {:>10.2}", o.preset, o.seconds * 1e3, o.sah_cost);
        }
        for a in &self.accel {
            let against = match (a.fastest_obvhs_reaching_cost, a.ratio_vs_fastest_reaching) {
                (Some(p), Some(ratio)) => {
                    format!("{ratio:.2}× the time of {p}, the fastest preset at or below its cost")
                }
                _ => match (a.lowest_cost_obvhs, a.ratio_vs_lowest_cost_obvhs) {
                    (Some(l), Some(ratio)) => {
                        format!(
                            "no preset reaches its cost; {ratio:.2}× the time of {l}, the lowest-cost preset"
                        )
                    }
                    _ => String::new(),
                },
            };
            say!(
                out,
                "  accel {:<18} {:>10.2} ms {:>10.2}   {against}",
                a.builder,
                a.seconds * 1e3,
                a.sah_cost
            );
        }
    }
}

/// Builds the sweep over the same triangles, one thread, medians of `repeats`.
fn preset_sweep(
    world: &[Triangle],
    o_tris: &[obvhs::triangle::Triangle],
    options: &BuildOptions,
    repeats: usize,
) -> Result<Sweep> {
    let single = thread_pool(1)?;
    let obvhs = OBVHS_PRESETS
        .iter()
        .map(|&(name, params)| {
            let (seconds, bvh) = single.install(|| {
                timed(repeats, || {
                    obvhs::bvh2::builder::build_bvh2_from_tris(o_tris, params(), &mut Default::default())
                })
            });
            SweepBuild { name, seconds, sah_cost: bvh2_sah(&bvh) }
        })
        .collect();
    let mut accel = Vec::new();
    for (name, builder) in
        [("sah", Builder::Sah), ("quality", Builder::Quality), ("spatial", Builder::Spatial)]
    {
        // The command's --bins and --leaf-size apply to each.
        let params = BuildOptions { builder, ..options.clone() }.params();
        let (seconds, blas) =
            single.install(|| timed(repeats, || TriangleBlas::from_triangles(world, &params)));
        blas.map_err(Failure::input)?;
        accel.push(SweepBuild { name, seconds, sah_cost: builder_sah(world, &params)? });
    }
    Ok(Sweep { obvhs, accel })
}

/// The SAH cost of the tree accel's builder makes over `world`'s usable triangles: the
/// binary tree as built (in packet-sized blocks), before a BLAS makes its subtrees of up to 8 triangles single
/// leaves (which raises the cost by the formula, not the work of a ray: the wide view
/// tests those triangles together either way). That tree is what compares with obvhs's
/// BVH2, whose leaves its builder chooses too.
fn builder_sah(world: &[Triangle], params: &BuildParams) -> Result<f64> {
    Ok(builder_tree(world, params)?.stats().sah_cost)
}

/// The tree whose cost [`builder_sah`] reports.
fn builder_tree(world: &[Triangle], params: &BuildParams) -> Result<Bvh> {
    Bvh::build_triangles(world, params, TriangleBlas::PACKET_TRIANGLES).map_err(Failure::input)
}

/// Each engine's bytes per triangle over `triangles` world triangles.
fn memory_of(s: &Structures, triangles: usize) -> MemoryPerTriangle {
    use std::mem::size_of;
    let per = |bytes: usize| bytes as f64 / triangles.max(1) as f64;
    let tri = size_of::<obvhs::triangle::Triangle>();
    MemoryPerTriangle {
        accel: per(s.accel.bytes()),
        accel_scene: per(s.scene.tlas().bvh().stats().bytes
            + s.scene.meshes().iter().map(|m| m.bytes()).sum::<usize>()
            + s.scene.merged_bytes()),
        obvhs_bvh2: per(s.bvh2.nodes.len() * size_of::<obvhs::bvh2::node::Bvh2Node>()
            + s.bvh2.primitive_indices.len() * size_of::<u32>()
            + s.bvh2_tris.len() * tri),
        obvhs_cwbvh: per(s.cwbvh.nodes.len() * size_of::<obvhs::cwbvh::node::CwBvhNode>()
            + s.cwbvh.primitive_indices.len() * size_of::<u32>()
            + s.cwbvh_tris.len() * tri),
        #[cfg(feature = "embree")]
        embree: EmbreeFigures::of(s.embree.iter().map(|e| per(e.bvh_bytes()))),
        #[cfg(not(feature = "embree"))]
        embree: EmbreeFigures::default(),
    }
}

/// `(Σ_inner A + Σ_leaf A·count) / A_root` over obvhs's BVH2 nodes, A = surface area.
fn bvh2_sah(bvh: &obvhs::bvh2::Bvh2) -> f64 {
    bvh2_sah_with(bvh, |count| count)
}

/// [`bvh2_sah`] with each leaf of `count` primitives costing `leaf_cost(count)`.
fn bvh2_sah_with(bvh: &obvhs::bvh2::Bvh2, leaf_cost: impl Fn(u32) -> u32) -> f64 {
    sah_of(bvh.nodes.iter().map(|n| {
        let corner = |v: glam::Vec3A| Vec3::new(v.x, v.y, v.z);
        let b = Aabb3::new(corner(n.aabb.min), corner(n.aabb.max));
        (b, (n.prim_count > 0).then(|| leaf_cost(n.prim_count)))
    }))
}

/// Bytes a ray of the benchmark takes: a primary and a random one (each up to twice while
/// collected), with both engines' closest hits for the agreement check.
const BYTES_PER_RAY: u64 = 4 * 44 + 16;
/// Bytes a world triangle takes: accel's BLAS over it (and the builder's tree, for its SAH
/// cost) and obvhs's two trees and copies.
const BYTES_PER_TRIANGLE: u64 = 1000;

pub fn run(args: &BenchArgs, budget: &mut Budget) -> Result<ExitCode> {
    let threads = thread_count(args.threads);
    if args.rays == 0 {
        return Err(Failure::input("--rays must be at least 1"));
    }
    budget.spend("--rays rays", args.rays, BYTES_PER_RAY)?;
    // The scene as `trace` loads it (its build timed once, as the user's run does), and
    // its data for the merged triangles.
    let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
    let scene_build = loaded.build_seconds();
    let scene_input::LoadedScene {
        path,
        data,
        scene,
        params: loaded_params,
        intersector: loaded_intersector,
        saved: loaded_saved,
        ..
    } = loaded;
    budget.spend("the world triangles' BVHs", data.instanced_triangle_count(), BYTES_PER_TRIANGLE)?;
    // The same world-space triangles for every engine: instances flattened, and only the
    // triangles accel can trace (obvhs would be handed NaN corners, or ones accel leaves
    // out, and the comparison would not be of the same work).
    let mut world: Vec<Triangle> = Vec::new();
    for inst in &data.instances {
        let Some(mesh) = data.meshes.get(inst.mesh.index()) else { continue };
        let m = inst.world_from_object;
        let tris =
            Triangle::from_indexed(&mesh.vertices, &mesh.indices).map_err(|e| Failure::in_file(&path, e))?;
        world.extend(
            tris.iter()
                .map(|t| {
                    Triangle::new(
                        m.transform_point3(t.v0),
                        m.transform_point3(t.v1),
                        m.transform_point3(t.v2),
                    )
                })
                .filter(Triangle::is_usable),
        );
    }
    if world.is_empty() {
        return Err(Failure::in_file(&path, "the scene has no traceable triangles to benchmark"));
    }
    let o_tris: Vec<obvhs::triangle::Triangle> = world
        .iter()
        .map(|t| obvhs::triangle::Triangle { v0: t.v0.into(), v1: t.v1.into(), v2: t.v2.into() })
        .collect();
    let params = loaded_params;
    let r = args.repeats;
    let bar = crate::progress::spinner("building");
    let pool = thread_pool(threads)?;
    let single = thread_pool(1)?;
    // The one-thread builds run in turn, each repetition every engine once, so that the
    // machine's drift in speed falls on all of them alike (their ratios are what the table
    // compares). The threaded build is a series of its own: a pool whose threads have just
    // slept through another pool's build starts them on one core (short 2-thread builds
    // measured slower alternating with the others than in a series of their own).
    let (mut accel, mut bvh2, mut cwbvh) = (None, None, None);
    #[cfg(feature = "embree")]
    let mut embree: Vec<Option<Option<accel_embree::EmbreeScene>>> =
        EMBREE_QUALITIES.iter().map(|_| None).collect();
    let one_thread = {
        let mut builds: Vec<Box<dyn FnMut() -> f64 + '_>> = vec![
            Box::new(|| {
                accel = None;
                let start = Instant::now();
                accel = Some(single.install(|| TriangleBlas::from_triangles(&world, &params)));
                start.elapsed().as_secs_f64()
            }),
            Box::new(|| {
                bvh2 = None;
                let start = Instant::now();
                bvh2 = Some(obvhs::bvh2::builder::build_bvh2_from_tris(
                    &o_tris,
                    obvhs::BvhBuildParams::medium_build(),
                    &mut Default::default(),
                ));
                start.elapsed().as_secs_f64()
            }),
            Box::new(|| {
                cwbvh = None;
                let start = Instant::now();
                cwbvh = Some(obvhs::cwbvh::builder::build_cwbvh_from_tris(
                    &o_tris,
                    obvhs::BvhBuildParams::medium_build(),
                    &mut Default::default(),
                ));
                start.elapsed().as_secs_f64()
            }),
        ];
        // Embree's device runs one thread (see accel-embree), so its builds are one thread's.
        // Its high-quality build, five times the others' time and not the one the default
        // build is held against, runs in a series after them, so that it does not stand
        // between every two rounds of theirs.
        #[cfg(feature = "embree")]
        for (slot, (quality, _)) in embree.iter_mut().zip(EMBREE_QUALITIES).take(1) {
            let world = &world;
            builds.push(Box::new(move || {
                *slot = None;
                let start = Instant::now();
                *slot = Some(accel_embree::EmbreeScene::new(world, quality));
                start.elapsed().as_secs_f64()
            }));
        }
        timed_in_turn(r, &mut builds)
    };
    let (accel_build, bvh2_build, cwbvh_build) = (one_thread[0], one_thread[1], one_thread[2]);
    let (accel_build_threaded, _) =
        pool.install(|| timed(r, || TriangleBlas::from_triangles(&world, &params)));
    // The scene built again from the file's data on the same pool, timed as the threaded
    // build is (a median after a warm-up), beside its first build as `trace` times it.
    let scene_build_threaded = if loaded_saved {
        None
    } else {
        budget.spend(
            "the scene built again for timing",
            data.mesh_triangle_count(),
            scene_input::BLAS_BYTES_PER_TRIANGLE,
        )?;
        let (seconds, built) =
            pool.install(|| timed(r, || scene_input::build_scene(&path, &data, &args.build, |_| {})));
        drop(built?);
        Some(seconds)
    };
    let missing = || Failure::input("a build did not run");
    let accel = accel.ok_or_else(missing)?.map_err(Failure::input)?.with_intersector(loaded_intersector);
    let (bvh2, cwbvh) = (bvh2.ok_or_else(missing)?, cwbvh.ok_or_else(missing)?);
    #[cfg(feature = "embree")]
    let (embree_builds, embree) = {
        let mut builds = one_thread[3..].to_vec();
        for (slot, (quality, _)) in embree.iter_mut().zip(EMBREE_QUALITIES).skip(builds.len()) {
            let (seconds, scene) = timed(r, || accel_embree::EmbreeScene::new(&world, quality));
            builds.push(seconds);
            *slot = Some(scene);
        }
        let mut scenes = Vec::new();
        for (scene, (_, name)) in embree.into_iter().zip(EMBREE_QUALITIES) {
            scenes.push(scene.flatten().ok_or_else(|| Failure::input(format!("{name} refused the scene")))?);
        }
        (builds, scenes)
    };
    bar.finish_and_clear();
    let s = Structures {
        #[cfg(feature = "embree")]
        embree,
        scene,
        bvh2_tris: bvh2.primitive_indices.iter().map(|&i| o_tris[i as usize]).collect(),
        cwbvh_tris: cwbvh.primitive_indices.iter().map(|&i| o_tris[i as usize]).collect(),
        accel,
        bvh2,
        cwbvh,
    };
    let bounds = s.accel.bounds();
    let rays = u32::try_from(args.rays).map_err(|_| Failure::input("--rays must be below 2^32"))?;
    let w = ((rays as f64 * 16.0 / 9.0).sqrt().round() as u32).max(1);
    let h = (rays / w).max(1);
    let ray_sets = [
        // In 4 × 4 tiles, the order in which the batch query walks them as packets.
        ("primary", PinholeCamera::framing(&bounds).rays_in_tiles(w, h)),
        ("random", random_rays(&bounds, args.rays, args.seed)),
    ];

    let mut trace: Vec<TraceRow> = Vec::new();
    let mut agreement = Vec::new();
    for (kind, rays) in &ray_sets {
        // Agreement first (not timed): accel's closest hits against obvhs BVH2's.
        let ours: Vec<f32> = rays.iter().map(|r| closest(&s, Engine::Accel, r)).collect();
        let theirs: Vec<f32> = rays.iter().map(|r| closest(&s, Engine::ObvhsBvh2, r)).collect();
        let agree = ours
            .iter()
            .zip(&theirs)
            .filter(|(a, b)| a == b || (*a - *b).abs() <= 1e-4 * (1.0 + b.abs()))
            .count();
        agreement.push(Agreement { rays: kind, agree, of: rays.len() });
        let mut stats = accel_core::QueryStats::default();
        for r in rays.iter() {
            s.accel.closest_hit_with_stats(r, &mut stats);
        }
        let per_ray = stats.nodes_visited as f64 / rays.len() as f64;
        let mut batch_hits = vec![None; rays.len()];
        for (query, threaded) in [("closest", false), ("any", false), ("closest", true)] {
            // Interleaved: each repetition runs every engine once, so drift hits all alike.
            // The last series is the scene's batch query.
            let engines = Engine::all();
            let mut times: Vec<Vec<f64>> = vec![Vec::new(); engines.len() + 1];
            for _ in 0..r.max(1) {
                for (k, &engine) in engines.iter().enumerate() {
                    let run_one = || -> usize {
                        if query == "closest" {
                            rays.iter().filter(|ray| closest(&s, engine, ray).is_finite()).count()
                        } else {
                            rays.iter().filter(|ray| occluded(&s, engine, ray)).count()
                        }
                    };
                    let start = Instant::now();
                    let hits = if threaded {
                        pool.install(|| {
                            // One task per chunk: rayon's adaptive splitting stops dividing
                            // a range nobody steals, so one thread can be left with the
                            // expensive part of an image (primary rays on 2 threads
                            // measured scaling far better as chunks than as ranges).
                            rays.par_chunks(1024)
                                .with_max_len(1)
                                .map(|c| c.iter().filter(|ray| closest(&s, engine, ray).is_finite()).count())
                                .sum::<usize>()
                        })
                    } else {
                        run_one()
                    };
                    times[k].push(start.elapsed().as_secs_f64());
                    std::hint::black_box(hits);
                }
                // The batch spreads over the pool it runs in: one thread, or `threads`.
                let mut batch = || {
                    if query == "closest" {
                        s.scene.closest_hit_batch(rays, &mut batch_hits)
                    } else {
                        s.scene.any_hit_batch(rays, &mut batch_hits)
                    }
                };
                let seconds = if threaded {
                    let start = Instant::now();
                    std::hint::black_box(pool.install(batch));
                    start.elapsed()
                } else {
                    // Timed on the one-thread pool's own thread, as the ray-by-ray runs
                    // beside it are timed on this one: waking the sleeping pool is no part
                    // of the query, and a loaded machine stretched it to milliseconds
                    // (2,000 primary rays of the teapot read 0.69 Mrays/s, 9.9 ray by ray).
                    single.install(|| {
                        let start = Instant::now();
                        std::hint::black_box(batch());
                        start.elapsed()
                    })
                };
                times[engines.len()].push(seconds.as_secs_f64());
            }
            let rates: Vec<f64> = times.into_iter().map(|t| rays.len() as f64 / median(t) / 1e6).collect();
            let rate = |e: Engine| engines.iter().position(|&x| x == e).map_or(0.0, |k| rates[k]);
            let batch = rates[engines.len()];
            let best_obvhs = rate(Engine::ObvhsBvh2).max(rate(Engine::ObvhsCwbvh));
            let (best_peer, best_peer_rate) = engines
                .iter()
                .filter(|e| e.is_peer())
                .map(|&e| (e.name(), rate(e)))
                .fold(("", 0.0), |best, p| if p.1 > best.1 { p } else { best });
            // The scene's faster form: ray by ray, or the batch query.
            let scene_best = rate(Engine::Scene).max(batch);
            trace.push(TraceRow {
                rays: kind,
                query,
                threads: if threaded { threads } else { 1 },
                threaded,
                mrays_per_s: Rates {
                    accel: rate(Engine::Accel),
                    accel_scene: rate(Engine::Scene),
                    accel_scene_batch: batch,
                    obvhs_bvh2: rate(Engine::ObvhsBvh2),
                    obvhs_cwbvh: rate(Engine::ObvhsCwbvh),
                    #[cfg(feature = "embree")]
                    embree: EmbreeFigures::of((0..EMBREE_QUALITIES.len()).map(|k| rate(Engine::Embree(k)))),
                    #[cfg(not(feature = "embree"))]
                    embree: EmbreeFigures::default(),
                },
                ratio_vs_best_obvhs: rate(Engine::Accel) / best_obvhs,
                scene_batch_ratio_vs_best_obvhs: batch / best_obvhs,
                best_peer,
                scene_ratio_vs_best_peer: scene_best / best_peer_rate,
                accel_nodes_per_ray: per_ray,
            });
        }
    }
    let saved = saved_round_trip(&s.scene, scene_build, r, budget)?;
    let report = BenchReport {
        scene: path.display().to_string(),
        triangles: world.len(),
        rays: args.rays,
        threads,
        repeats: r,
        obvhs_config: "medium_build, Triangle::intersect, primitives reordered",
        build_seconds: Builds {
            accel: accel_build,
            accel_threaded: accel_build_threaded,
            accel_scene: scene_build,
            accel_scene_threaded: scene_build_threaded,
            obvhs_bvh2: bvh2_build,
            obvhs_cwbvh: cwbvh_build,
            #[cfg(feature = "embree")]
            embree: EmbreeFigures::of(embree_builds.iter().copied()),
            #[cfg(not(feature = "embree"))]
            embree: EmbreeFigures::default(),
        },
        build_ratio_vs_bvh2: accel_build / bvh2_build,
        sah_cost: SahCosts::of(&world, &params, &s.bvh2)?,
        memory_bytes_per_triangle: memory_of(&s, world.len()),
        saved,
        trace,
        agreement_with_obvhs_bvh2: agreement,
        build_presets: if args.presets {
            Some(preset_sweep(&world, &o_tris, &args.build, r)?.report())
        } else {
            None
        },
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// The label of a run on the `--threads` pool: "N threads", or where the pool has one
/// thread, words that tell it from the one-thread runs beside it.
fn pool_words(threads: usize) -> String {
    if threads == 1 { "threaded run on 1 thread".to_owned() } else { format!("{threads} threads") }
}

/// accel and obvhs side by side: builds, SAH costs, throughput, agreement.
#[derive(Serialize)]
struct BenchReport {
    scene: String,
    /// World-space triangles every engine gets (the usable ones, instances flattened).
    triangles: usize,
    /// Rays per kind asked for (the primary set is the nearest W × H image).
    rays: usize,
    threads: usize,
    repeats: usize,
    obvhs_config: &'static str,
    build_seconds: Builds,
    build_ratio_vs_bvh2: f64,
    sah_cost: SahCosts,
    memory_bytes_per_triangle: MemoryPerTriangle,
    saved: SavedReport,
    trace: Vec<TraceRow>,
    agreement_with_obvhs_bvh2: Vec<Agreement>,
    /// With `--presets` only.
    #[serde(skip_serializing_if = "Option::is_none")]
    build_presets: Option<SweepReport>,
}

/// A figure of Embree at medium and high quality, as the keys `embree_medium` and
/// `embree_high` of the row it is flattened into; both `None` (and left out) without the
/// `embree` feature.
#[derive(Clone, Copy, Default, Serialize)]
struct EmbreeFigures {
    #[serde(skip_serializing_if = "Option::is_none")]
    embree_medium: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    embree_high: Option<f64>,
}

impl EmbreeFigures {
    /// The figures of the qualities in `EMBREE_QUALITIES` order.
    #[cfg(feature = "embree")]
    fn of(mut figures: impl Iterator<Item = f64>) -> Self {
        Self { embree_medium: figures.next(), embree_high: figures.next() }
    }
}

/// Median build seconds: accel on one thread and on the pool, obvhs's two engines.
#[derive(Serialize)]
struct Builds {
    accel: f64,
    accel_threaded: f64,
    /// The scene as `trace` builds it from the file (one run, on every core).
    accel_scene: f64,
    /// The scene built from the file's data on `threads` threads, the median of the
    /// repeats after a warm-up (as `accel_threaded`); `None` for a saved file.
    accel_scene_threaded: Option<f64>,
    obvhs_bvh2: f64,
    obvhs_cwbvh: f64,
    #[serde(flatten)]
    embree: EmbreeFigures,
}

/// The scene saved to a file (`Scene::save`) and loaded back (`Scene::load`: mapped and
/// checked), against building it.
#[derive(Serialize)]
struct SavedReport {
    bytes: u64,
    /// The file's bytes over the scene's triangles (each mesh's once).
    bytes_per_triangle: f64,
    save_seconds: f64,
    /// Median load, on every core.
    load_seconds: f64,
    /// The scene's build (`build_seconds.accel_scene`) over the load; null when SCENE is a
    /// saved file (nothing was built).
    load_speedup: Option<f64>,
}

/// Saves `scene` to a temporary file, times `repeats` loads of it, and removes it.
fn saved_round_trip(
    scene: &Scene,
    build_seconds: f64,
    repeats: usize,
    budget: &mut Budget,
) -> Result<SavedReport> {
    let path = std::env::temp_dir().join(format!(".accel-bench-{}.accel", std::process::id()));
    let fail = |e: accel_core::FileError| Failure::in_file(&path, e);
    let start = Instant::now();
    scene.save(&path).map_err(fail)?;
    let save_seconds = start.elapsed().as_secs_f64();
    let measured = (|| {
        let bytes = std::fs::metadata(&path).map_err(|e| Failure::in_file(&path, e))?.len();
        // The loaded copy is mapped beside the scene in memory.
        budget.spend("the saved scene, loaded back", 1, bytes)?;
        let (load_seconds, loaded) = timed(repeats, || Scene::load(&path));
        loaded.map_err(fail)?;
        let triangles: usize = scene.meshes().iter().map(|m| m.triangle_count()).sum();
        Ok(SavedReport {
            bytes,
            bytes_per_triangle: bytes as f64 / triangles.max(1) as f64,
            save_seconds,
            load_seconds,
            load_speedup: (build_seconds > 0.0).then(|| build_seconds / load_seconds),
        })
    })();
    let _ = std::fs::remove_file(&path);
    measured
}

/// Bytes per world triangle of each engine's structure for rays, as its traversal reads it
/// (the triangles or their blocks included, the caller's input left out): accel's merged
/// BLAS (`TriangleBlas::bytes`: binary and wide nodes, packets, id maps), obvhs's nodes,
/// primitive ids and reordered triangles, and what Embree's build kept (its memory
/// monitor; with the `embree` feature only).
#[derive(Serialize)]
struct MemoryPerTriangle {
    accel: f64,
    /// The scene as loaded, over the same triangles: its TLAS, each mesh's BLAS and the
    /// merged BLAS, as `accel stats` totals them.
    accel_scene: f64,
    obvhs_bvh2: f64,
    obvhs_cwbvh: f64,
    #[serde(flatten)]
    embree: EmbreeFigures,
}

/// SAH costs of accel's tree and obvhs BVH2's over the same triangles: each leaf
/// counted by its triangles (`accel`, `obvhs_bvh2`: the common formula), and by its
/// triangles rounded up to whole packets of four (`*_in_packets`: what accel's leaf test,
/// four triangles at a time, pays, and what its builder minimises).
#[derive(Serialize)]
struct SahCosts {
    accel: f64,
    obvhs_bvh2: f64,
    accel_in_packets: f64,
    obvhs_bvh2_in_packets: f64,
}

impl SahCosts {
    /// Both formulas over accel's builder tree for `world` and obvhs's `bvh2`.
    fn of(world: &[Triangle], params: &BuildParams, bvh2: &obvhs::bvh2::Bvh2) -> Result<Self> {
        let tree = builder_tree(world, params)?;
        let packets = TriangleBlas::PACKET_TRIANGLES;
        let accel_in_packets = sah_of(tree.nodes().iter().map(|n| {
            let count = if n.is_leaf() { n.leaf_range().len() as u32 } else { 0 };
            (n.bounds(), n.is_leaf().then(|| count.div_ceil(packets) * packets))
        }));
        let obvhs_bvh2_in_packets = bvh2_sah_with(bvh2, |count| count.div_ceil(packets) * packets);
        Ok(Self {
            accel: tree.stats().sah_cost,
            obvhs_bvh2: bvh2_sah(bvh2),
            accel_in_packets,
            obvhs_bvh2_in_packets,
        })
    }
}

/// `(Σ_inner A + Σ_leaf A·cost) / A_root` over `(box, leaf cost or None for an inner
/// node)`, the root first; A = surface area, in `f64`.
fn sah_of(nodes: impl Iterator<Item = (Aabb3, Option<u32>)>) -> f64 {
    let area = |b: &Aabb3| {
        let e = b.extent().as_dvec3();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    };
    let mut nodes = nodes.peekable();
    let Some(root) = nodes.peek().map(|(b, _)| area(b)) else { return 0.0 };
    let sum: f64 = nodes.map(|(b, leaf)| area(&b) * leaf.map_or(1.0, f64::from)).sum();
    if root > 0.0 { sum / root } else { 0.0 }
}

/// One ray kind × query × thread count: every engine's Mrays/s.
#[derive(Serialize)]
struct TraceRow {
    /// `primary` or `random`.
    rays: &'static str,
    /// `closest` or `any`.
    query: &'static str,
    threads: usize,
    /// Run on the `--threads` pool (the table's label says so when that pool has one
    /// thread, as the one-thread rows have).
    threaded: bool,
    mrays_per_s: Rates,
    /// accel (merged BLAS) over the faster obvhs engine.
    ratio_vs_best_obvhs: f64,
    /// The scene's batch query over the faster obvhs engine.
    scene_batch_ratio_vs_best_obvhs: f64,
    /// The fastest other library on this row (obvhs's two engines, Embree's two with the
    /// `embree` feature).
    best_peer: &'static str,
    /// The scene as loaded (the faster of ray by ray and the batch query) over the best
    /// peer.
    scene_ratio_vs_best_peer: f64,
    accel_nodes_per_ray: f64,
}

/// Mrays/s: accel's merged BLAS, its scene ray by ray and by the batch query, obvhs's two
/// engines.
#[derive(Serialize)]
struct Rates {
    accel: f64,
    accel_scene: f64,
    accel_scene_batch: f64,
    obvhs_bvh2: f64,
    obvhs_cwbvh: f64,
    #[serde(flatten)]
    embree: EmbreeFigures,
}

/// How many of accel's closest hits match obvhs BVH2's.
#[derive(Serialize)]
struct Agreement {
    rays: &'static str,
    agree: usize,
    of: usize,
}

impl Report for BenchReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(
            out,
            "scene {} — {} world triangles, {} rays per kind, medians of {}, {} threads for the threaded rows\n",
            self.scene,
            self.triangles,
            self.rays,
            self.repeats,
            self.threads
        );
        let embree = self.build_seconds.embree.embree_medium.is_some();
        // One row: a label, the engines' figures (`None` prints "-"), then the ratios.
        let row = |out: &mut String, label: &str, figures: &[Option<f64>], ratios: &[Option<f64>]| {
            let mut line = format!("{label:<40}");
            let shown = if embree { figures.len() } else { figures.len().min(5) };
            for f in figures[..shown].iter().chain(ratios) {
                line += &match f {
                    Some(v) => format!(" {v:>13.2}"),
                    None => format!(" {:>13}", "-"),
                };
            }
            say!(out, "{line}");
        };
        let mut header = format!("{:<40}", "");
        let mut names = vec![
            Engine::Accel.name(),
            Engine::Scene.name(),
            "Scene batch",
            Engine::ObvhsBvh2.name(),
            Engine::ObvhsCwbvh.name(),
        ];
        if embree {
            names.extend(["Embree medium", "Embree high"]);
        }
        names.extend(["ratio", "Scene/best"]);
        for n in names {
            header += &format!(" {n:>13}");
        }
        say!(out, "{header}");
        let b = &self.build_seconds;
        let ms = |s: f64| Some(s * 1e3);
        row(
            &mut out,
            "build ms (1 thread)",
            &[
                ms(b.accel),
                None,
                None,
                ms(b.obvhs_bvh2),
                ms(b.obvhs_cwbvh),
                b.embree.embree_medium.map(|s| s * 1e3),
                b.embree.embree_high.map(|s| s * 1e3),
            ],
            &[Some(self.build_ratio_vs_bvh2), None],
        );
        row(
            &mut out,
            &format!("build ms ({})", pool_words(self.threads)),
            &[ms(b.accel_threaded), b.accel_scene_threaded.and_then(ms), None, None, None, None, None],
            &[Some(b.accel / b.accel_threaded), None],
        );
        row(
            &mut out,
            "build ms (Scene's first build, every core)",
            &[None, ms(b.accel_scene), None, None, None, None, None],
            &[None, None],
        );
        let sv = &self.saved;
        say!(
            out,
            "saved file: {:.2} MB ({:.1} bytes per triangle), saved in {:.1} ms, loaded in {:.2} ms{}",
            sv.bytes as f64 / 1e6,
            sv.bytes_per_triangle,
            sv.save_seconds * 1e3,
            sv.load_seconds * 1e3,
            sv.load_speedup.map_or(String::new(), |x| format!(" ({x:.1}x faster than building the scene)"))
        );
        let m = &self.memory_bytes_per_triangle;
        row(
            &mut out,
            "bytes per triangle (ray structures)",
            &[
                Some(m.accel),
                Some(m.accel_scene),
                None,
                Some(m.obvhs_bvh2),
                Some(m.obvhs_cwbvh),
                m.embree.embree_medium,
                m.embree.embree_high,
            ],
            &[Some(m.accel / m.obvhs_bvh2.min(m.obvhs_cwbvh)), None],
        );
        let sah = &self.sah_cost;
        row(
            &mut out,
            "SAH cost",
            &[Some(sah.accel), None, None, Some(sah.obvhs_bvh2), None, None, None],
            &[Some(sah.accel / sah.obvhs_bvh2), None],
        );
        row(
            &mut out,
            "SAH cost, leaves in packets of 4",
            &[Some(sah.accel_in_packets), None, None, Some(sah.obvhs_bvh2_in_packets), None, None, None],
            &[Some(sah.accel_in_packets / sah.obvhs_bvh2_in_packets), None],
        );
        for t in &self.trace {
            let threads = if t.threaded { pool_words(t.threads) } else { "1 thread".to_owned() };
            let m = &t.mrays_per_s;
            row(
                &mut out,
                &format!("{} {}-hit, {threads} Mrays/s", t.rays, t.query),
                &[
                    Some(m.accel),
                    Some(m.accel_scene),
                    Some(m.accel_scene_batch),
                    Some(m.obvhs_bvh2),
                    Some(m.obvhs_cwbvh),
                    m.embree.embree_medium,
                    m.embree.embree_high,
                ],
                &[Some(t.ratio_vs_best_obvhs), Some(t.scene_ratio_vs_best_peer)],
            );
        }
        for a in &self.agreement_with_obvhs_bvh2 {
            say!(out, "agreement with obvhs BVH2, {} rays: {}/{}", a.rays, a.agree, a.of);
        }
        if let Some(sweep) = &self.build_presets {
            sweep.text(&mut out);
        }
        say!(
            out,
            "\nratio: accel (merged BLAS) / obvhs (build: over BVH2; trace: over the faster obvhs engine). Scene/best: the scene as loaded (the faster of ray by ray and its batch query) over the fastest other library on the row. accel Scene: the file as loaded, ray by ray; Scene batch: its batch query (primary rays in 4x4 tiles walk as packets). obvhs: medium_build.{}",
            if embree {
                " Embree 3: one thread, medium and high build quality."
            } else {
                " Embree: build with --features embree."
            }
        );
        out
    }
}
