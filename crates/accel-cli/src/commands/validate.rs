//! `accel validate`: every query kind against brute force, and ray closest hits against
//! obvhs's BVH2 on the same world-space triangles.
//!
//! The agreement rule (the property tests use the same one):
//! - **agree**: the same triangle with the same `t`, `u`, `v` (brute force: bit for bit;
//!   obvhs, whose triangle test differs: `t` within the tolerance), or both miss;
//! - **tie**: a different triangle at a `t` within the tolerance `2^-15 · (|t| + (|o| +
//!   scene extent) / |d|)` — coplanar or touching triangles round the same point apart;
//! - **grazing**: the reference's hit lies within `2^-12` (barycentric) of an edge of its
//!   triangle, where f32 rounding decides either way; expected in a tiny fraction;
//! - **degenerate** (obvhs only): obvhs hit a sliver triangle that accel excludes;
//! - **disagree**: anything else.
//!
//! Exit 1 when anything disagrees, when a structure fails `validate()`, or when grazing
//! differences exceed 0.1% of the rays compared.

use super::{BYTES_PER_RAY, thread_count, trace_rays};
use crate::budget::Budget;
use crate::camera::random_rays;
use crate::cli::ValidateArgs;
use crate::failure::Result;
use crate::output::{Report, emit, say};
use crate::scene_input::{self, LoadedScene};
use accel_core::generate::SplitMix64;
use accel_core::{
    Aabb3, Affine3A, BuildParams, Bvh, Capsule, DynamicTlas, EntityHandle, EntityTlas, Intersector, Nearest,
    PathHit, Ray, SceneHit, Triangle, TriangleBlas, Vec3, reference,
};
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// Bytes a world triangle takes in the obvhs check: the copy, its owner, obvhs's BVH.
const BYTES_PER_WORLD_TRIANGLE: u64 = 200;
/// Brute-force triangle tests the ray sample may cost.
const BRUTE_FORCE_BUDGET: f64 = 1.5e8;
/// Barycentric distance from an edge that makes a hit "grazing".
const GRAZING: f32 = 1.0 / 4096.0;
/// Largest share of grazing differences that still passes.
const GRAZING_ALLOWED: f64 = 0.001;

/// One line of the table.
#[derive(Default)]
struct Check {
    name: String,
    checked: usize,
    agree: usize,
    tie: usize,
    grazing: usize,
    degenerate: usize,
    disagree: usize,
    note: String,
}

impl Check {
    fn new(name: &str) -> Self {
        Self { name: name.into(), ..Default::default() }
    }

    fn count(&mut self, outcome: Outcome) {
        self.checked += 1;
        match outcome {
            Outcome::Agree => self.agree += 1,
            Outcome::Tie => self.tie += 1,
            Outcome::Grazing => self.grazing += 1,
            Outcome::Degenerate => self.degenerate += 1,
            Outcome::Disagree => self.disagree += 1,
        }
    }

    fn passes(&self) -> bool {
        self.disagree == 0 && (self.grazing as f64) <= GRAZING_ALLOWED * self.checked as f64
    }
}

/// A check's JSON row: its counts, whether it passes, its note.
impl Serialize for Check {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut row = s.serialize_struct("Check", 9)?;
        row.serialize_field("check", &self.name)?;
        row.serialize_field("checked", &self.checked)?;
        row.serialize_field("agree", &self.agree)?;
        row.serialize_field("tie", &self.tie)?;
        row.serialize_field("grazing", &self.grazing)?;
        row.serialize_field("degenerate", &self.degenerate)?;
        row.serialize_field("disagree", &self.disagree)?;
        row.serialize_field("pass", &self.passes())?;
        row.serialize_field("note", &self.note)?;
        row.end()
    }
}

/// Every check's table row and the verdict.
#[derive(Serialize)]
struct ValidateReport {
    scene: String,
    rays: usize,
    /// Rays also traced by brute force (a sample, on large scenes).
    brute_force_rays: usize,
    pass: bool,
    seconds: f64,
    checks: Vec<Check>,
}

impl Report for ValidateReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(
            out,
            "scene {} — {} rays ({} also brute force), {:.2} s\n",
            self.scene,
            self.rays,
            self.brute_force_rays,
            self.seconds
        );
        say!(
            out,
            "{:<34} {:>8} {:>8} {:>6} {:>8} {:>10} {:>9}  {:<6} note",
            "check",
            "checked",
            "agree",
            "tie",
            "grazing",
            "degenerate",
            "disagree",
            "result"
        );
        for c in &self.checks {
            say!(
                out,
                "{:<34} {:>8} {:>8} {:>6} {:>8} {:>10} {:>9}  {:<6} {}",
                c.name,
                c.checked,
                c.agree,
                c.tie,
                c.grazing,
                c.degenerate,
                c.disagree,
                if c.passes() { "ok" } else { "FAIL" },
                c.note
            );
        }
        say!(out, "\n{}", if self.pass { "all checks agree" } else { "DIFFERENCES FOUND" });
        out
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Outcome {
    Agree,
    Tie,
    Grazing,
    Degenerate,
    Disagree,
}

fn grazing(u: f32, v: f32) -> bool {
    u.min(v).min(1.0 - u - v) <= GRAZING
}

pub fn run(args: &ValidateArgs, budget: &mut Budget) -> Result<ExitCode> {
    let threads = thread_count(None);
    // The rays, their hits, and obvhs's copy of the world triangles beside them.
    budget.spend("--rays rays", args.rays, BYTES_PER_RAY)?;
    let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
    // The obvhs check flattens every instance's triangles into world space and builds over
    // them.
    budget.spend(
        "the world triangles for obvhs",
        loaded.scene.instanced_triangle_count(),
        BYTES_PER_WORLD_TRIANGLE,
    )?;
    let scene = &loaded.scene;
    let intersector = loaded.intersector;
    let meshes: Vec<Vec<Triangle>> = loaded
        .data
        .meshes
        .iter()
        .map(|m| Triangle::from_indexed(&m.vertices, &m.indices))
        .collect::<std::result::Result<_, _>>()?;
    let extent = scene.bounds().min.abs().max(scene.bounds().max.abs()).max_element();
    let tolerance = |ray: &Ray, t: f32| {
        (t.abs() + (ray.origin.abs().max_element() + extent) / ray.direction().length()) / 32_768.0
    };
    let start = Instant::now();
    let mut checks = vec![geometry_check(&meshes), structure_check(&loaded, &meshes)];

    let rays = random_rays(&scene.bounds(), args.rays, args.seed);
    let traced = trace_rays(scene, &rays, false, threads)?;
    let tris = scene.instanced_triangle_count().max(1) as f64;
    // At least one ray, so every check runs; a scene too large for the budget gets a
    // sample smaller than 50 rather than a brute-force pass of hours.
    let sample = ((BRUTE_FORCE_BUDGET / tris) as usize).clamp(1, rays.len().max(1)).min(rays.len());
    let sample_rays = &rays[..sample];
    let sampled = |name: &str| {
        let mut c = Check::new(name);
        if sample < rays.len() {
            c.note = format!("sample of {sample} of {} rays", rays.len());
        }
        c
    };

    let mut closest = sampled("closest hit vs brute force");
    for (ray, got) in sample_rays.iter().zip(&traced.hits) {
        // The twin tests the instances the scene bakes where its rays meet them: in world space.
        let want =
            reference::Scene::new(&meshes, scene.instances(), intersector).with_baked(scene).closest_hit(ray);
        closest.count(compare_hits(*got, want, tolerance(ray, want.map_or(0.0, |w| w.hit.t)), ray));
    }
    checks.push(closest);

    let mut any = sampled("any hit vs brute force");
    for ray in sample_rays {
        let got = scene.any_hit(ray).is_some();
        let want = reference::Scene::new(&meshes, scene.instances(), intersector)
            .with_baked(scene)
            .any_hit(ray)
            .is_some();
        let outcome = if got == want {
            Outcome::Agree
        } else {
            // A miss is excusable only when every brute-force hit is grazing.
            let all_grazing = scene.instances().iter().all(|inst| {
                let local = inst.object_ray(ray);
                inst.world_bounds.is_empty()
                    || meshes[inst.mesh.index()].iter().filter(|t| t.is_usable()).all(|t| {
                        t.intersect_with(intersector, &local, local.t_max).is_none_or(|h| grazing(h.u, h.v))
                    })
            });
            if !got && all_grazing { Outcome::Grazing } else { Outcome::Disagree }
        };
        any.count(outcome);
    }
    checks.push(any);

    checks.push(tlas_checks(&loaded, args.seed, 4000));
    checks.push(tlas_capsule_checks(&loaded, args.seed, 2000));
    checks.push(blas_box_checks(&loaded, &meshes, args.seed, 2000));
    checks.push(blas_capsule_checks(&loaded, &meshes, args.seed, 500));
    checks.push(path_checks(&loaded, &meshes, args.seed, (sample / 8).max(20), intersector, &tolerance));
    checks.push(obvhs_check(&loaded, &meshes, &rays, &traced.hits, &tolerance));
    // Last, so that the earlier checks keep their places in the report.
    checks.push(scene_shape_checks(&loaded, &meshes, args.seed, 200));
    checks.push(nearest_checks(&loaded, &meshes, args.seed, 200));
    checks.push(dynamic_checks(&loaded, args.seed, 2000));
    checks.push(pair_checks(&loaded, &meshes));
    checks.push(custom_primitive_checks(&loaded, &meshes, args.seed, 2000));
    checks.push(packet_checks(&loaded, &meshes, intersector, &tolerance));
    let seconds = start.elapsed().as_secs_f64();

    let pass = checks.iter().all(Check::passes);
    let report = ValidateReport {
        scene: loaded.path.display().to_string(),
        rays: rays.len(),
        brute_force_rays: sample,
        pass,
        seconds,
        checks,
    };
    emit(&report, args.common.json)?;
    Ok(if pass { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// The rule for two scene hits, `want` being the reference.
fn compare_hits(got: Option<SceneHit>, want: Option<SceneHit>, tol: f32, ray: &Ray) -> Outcome {
    match (got.map(|g| (g.instance, g.hit)), want.map(|w| (w.instance, w.hit))) {
        (None, None) => Outcome::Agree,
        (Some((gi, g)), Some((wi, w))) if (gi, g.triangle) == (wi, w.triangle) => {
            if (g.t, g.u, g.v) == (w.t, w.u, w.v) { Outcome::Agree } else { Outcome::Disagree }
        }
        (Some((_, g)), Some((_, w))) if g.t >= w.t && g.t - w.t <= tol => Outcome::Tie,
        (_, Some((_, w))) if grazing(w.u, w.v) || ray.t_max - w.t <= tol || w.t - ray.t_min <= tol => {
            Outcome::Grazing
        }
        (Some((_, g)), _) if grazing(g.u, g.v) => Outcome::Grazing,
        _ => Outcome::Disagree,
    }
}

/// Whether every triangle can be traced: the checks below compare accel with brute force
/// on the triangles both can trace, so geometry neither can (non-finite corners, or
/// corners beyond ±[`Triangle::MAX_COORDINATE`]) is a failure here, not a silent
/// agreement. Degenerate triangles (no area) have nothing to hit and pass.
fn geometry_check(meshes: &[Vec<Triangle>]) -> Check {
    let mut c = Check::new("geometry traceable");
    let (mut untraceable, mut degenerate) = (0usize, 0usize);
    for t in meshes.iter().flatten() {
        let outcome = if !t.is_in_range() {
            untraceable += 1;
            Outcome::Disagree
        } else if t.is_degenerate() {
            degenerate += 1;
            Outcome::Degenerate
        } else {
            Outcome::Agree
        };
        c.count(outcome);
    }
    c.note = if untraceable > 0 {
        format!(
            "{untraceable} triangle(s) non-finite or beyond ±{:e}: excluded, never hit",
            Triangle::MAX_COORDINATE
        )
    } else if degenerate > 0 {
        format!("{degenerate} degenerate (no area) triangle(s) excluded")
    } else {
        "every triangle".into()
    };
    c
}

/// `validate()` on the TLAS and every BLAS.
fn structure_check(loaded: &LoadedScene, meshes: &[Vec<Triangle>]) -> Check {
    let mut c = Check::new("structure (validate)");
    let scene = &loaded.scene;
    let boxes: Vec<Aabb3> = scene.instances().iter().map(|i| i.world_bounds).collect();
    let mut failures = Vec::new();
    let mut record = |ok: std::result::Result<(), accel_core::ValidationError>, what: String| match ok {
        Ok(()) => Outcome::Agree,
        Err(e) => {
            failures.push(format!("{what}: {e}"));
            Outcome::Disagree
        }
    };
    let outcome = record(scene.tlas().bvh().validate(&boxes), "TLAS".into());
    c.count(outcome);
    for (id, (blas, tris)) in scene.meshes().iter().zip(meshes).enumerate() {
        let outcome = record(blas.validate(tris), format!("BLAS {id}"));
        c.count(outcome);
    }
    c.note = if failures.is_empty() { "TLAS and every BLAS".into() } else { failures.join("; ") };
    c
}

/// TLAS point and box queries over the instances' world bounds against brute force.
fn tlas_checks(loaded: &LoadedScene, seed: u64, count: usize) -> Check {
    let scene = &loaded.scene;
    let boxes: Vec<Aabb3> = scene.instances().iter().map(|i| i.world_bounds).collect();
    let mut c = Check::new("TLAS point + box queries");
    let mut rng = SplitMix64::new(seed ^ 0x7115);
    let b = if scene.bounds().is_valid() { scene.bounds() } else { Aabb3::new(Vec3::ZERO, Vec3::ONE) };
    let mut out = vec![0u32; boxes.len()];
    for k in 0..count {
        let p = rng.point_in(&b);
        let q = if k % 2 == 0 {
            Aabb3::new(p, p)
        } else {
            Aabb3::new(p, p).expand(rng.range(0.0, 0.1) * b.extent().max_element())
        };
        let r = scene.tlas().query(q, &mut out);
        let mut got = out[..r.count].to_vec();
        got.sort_unstable();
        let want = if k % 2 == 0 {
            reference::EntityTlas::new(&boxes).query(p)
        } else {
            reference::EntityTlas::new(&boxes).query(q)
        };
        c.count(if got == want && !r.truncated { Outcome::Agree } else { Outcome::Disagree });
    }
    c
}

/// TLAS capsule queries (segment + radius) over the instances' world bounds against brute
/// force, each also checked to lie inside its envelope's answer.
fn tlas_capsule_checks(loaded: &LoadedScene, seed: u64, count: usize) -> Check {
    let scene = &loaded.scene;
    let boxes: Vec<Aabb3> = scene.instances().iter().map(|i| i.world_bounds).collect();
    let mut c = Check::new("TLAS capsule queries");
    let mut rng = SplitMix64::new(seed ^ 0xCA95);
    let b = if scene.bounds().is_valid() { scene.bounds() } else { Aabb3::new(Vec3::ZERO, Vec3::ONE) };
    let size = b.extent().max_element();
    let mut out = vec![0u32; boxes.len()];
    for _ in 0..count {
        let a = rng.point_in(&b);
        let capsule =
            Capsule::new(a, a + rng.unit_vector() * rng.range(0.0, 0.2 * size), rng.range(0.0, 0.02 * size));
        let r = scene.tlas().query(capsule, &mut out);
        let mut got = out[..r.count].to_vec();
        got.sort_unstable();
        let envelope = reference::EntityTlas::new(&boxes).query(capsule.envelope());
        let ok = got == reference::EntityTlas::new(&boxes).query(capsule)
            && got.iter().all(|id| envelope.contains(id));
        c.count(if ok { Outcome::Agree } else { Outcome::Disagree });
    }
    c
}

/// BLAS capsule queries of every mesh against brute force.
fn blas_capsule_checks(loaded: &LoadedScene, meshes: &[Vec<Triangle>], seed: u64, count: usize) -> Check {
    let mut c = Check::new("BLAS capsule queries");
    let mut rng = SplitMix64::new(seed ^ 0xCA96);
    let blases = loaded.scene.meshes();
    let mut out = Vec::new();
    for k in 0..count {
        let Some(id) = (!blases.is_empty()).then_some(k % blases.len().max(1)) else { break };
        let (blas, tris) = (&blases[id], &meshes[id]);
        if !blas.bounds().is_valid() {
            continue;
        }
        let size = blas.bounds().extent().max_element();
        let a = rng.point_in(&blas.bounds());
        let capsule =
            Capsule::new(a, a + rng.unit_vector() * rng.range(0.0, 0.3 * size), rng.range(0.0, 0.03 * size));
        out.resize(tris.len(), 0);
        let r = blas.query(capsule, &mut out);
        let mut got = out[..r.count].to_vec();
        got.sort_unstable();
        c.count(if got == reference::TriangleBlas::new(tris, Intersector::default()).query(capsule) {
            Outcome::Agree
        } else {
            Outcome::Disagree
        });
    }
    c
}

/// Curved paths (8-segment arcs) through the scene against the brute-force path tracer.
fn path_checks(
    loaded: &LoadedScene,
    meshes: &[Vec<Triangle>],
    seed: u64,
    count: usize,
    intersector: Intersector,
    tolerance: &dyn Fn(&Ray, f32) -> f32,
) -> Check {
    let scene = &loaded.scene;
    let mut c = Check::new("curved paths vs brute force");
    let mut rng = SplitMix64::new(seed ^ 0x9A75);
    let b = if scene.bounds().is_valid() { scene.bounds() } else { Aabb3::new(Vec3::ZERO, Vec3::ONE) };
    let size = b.extent().max_element();
    for _ in 0..count {
        let (o, d) = (rng.point_in(&b), rng.unit_vector() * 0.1 * size);
        let bend = rng.unit_vector() * 0.02 * size;
        let points: Vec<Vec3> = (0..9)
            .map(|k| {
                let t = k as f32 / 4.0;
                o + d * t + bend * t * t
            })
            .collect();
        let radius = 0.02 * size / 16.0;
        let got = scene.trace_path(&points, radius);
        let want = reference::Scene::new(meshes, scene.instances(), intersector).trace_path(&points, radius);
        let outcome = match (got, want) {
            (None, None) => Outcome::Agree,
            (
                Some(PathHit { segment: gs, hit: SceneHit { instance: gi, hit: g, .. }, .. }),
                Some(PathHit { segment: ws, hit: SceneHit { instance: wi, hit: w, .. }, .. }),
            ) if gs == ws => {
                let ray = Ray::from_segment(points[ws as usize], points[ws as usize + 1]);
                let tol = ray.map_or(0.0, |r| tolerance(&r, w.t));
                if (gi, g.triangle) == (wi, w.triangle) && g.t == w.t {
                    Outcome::Agree
                } else if (g.t - w.t).abs() <= tol {
                    Outcome::Tie
                } else if grazing(w.u, w.v) || grazing(g.u, g.v) {
                    Outcome::Grazing
                } else {
                    Outcome::Disagree
                }
            }
            (_, Some(w)) if grazing(w.hit.hit.u, w.hit.hit.v) => Outcome::Grazing,
            (Some(g), _) if grazing(g.hit.hit.u, g.hit.hit.v) => Outcome::Grazing,
            _ => Outcome::Disagree,
        };
        c.count(outcome);
    }
    c.note = "8-segment arcs".into();
    c
}

/// BLAS box queries of every mesh against brute force.
fn blas_box_checks(loaded: &LoadedScene, meshes: &[Vec<Triangle>], seed: u64, count: usize) -> Check {
    let mut c = Check::new("BLAS box queries");
    let mut rng = SplitMix64::new(seed ^ 0xB1A5);
    let blases = loaded.scene.meshes();
    if blases.is_empty() {
        return c;
    }
    let mut out = Vec::new();
    for k in 0..count {
        let id = k % blases.len();
        let (blas, tris) = (&blases[id], &meshes[id]);
        if !blas.bounds().is_valid() {
            continue;
        }
        let p = rng.point_in(&blas.bounds());
        let q = Aabb3::new(p, p).expand(rng.range(0.0, 0.05) * blas.bounds().extent().max_element());
        out.resize(tris.len(), 0);
        let r = blas.query(q, &mut out);
        let mut got = out[..r.count].to_vec();
        got.sort_unstable();
        c.count(if got == reference::TriangleBlas::new(tris, Intersector::default()).query(q) {
            Outcome::Agree
        } else {
            Outcome::Disagree
        });
    }
    c
}

/// Scene box and capsule queries (the world's triangles, in world space) against brute
/// force over every instance's triangles.
fn scene_shape_checks(loaded: &LoadedScene, meshes: &[Vec<Triangle>], seed: u64, count: usize) -> Check {
    let scene = &loaded.scene;
    let mut c = Check::new("scene box + capsule queries");
    let mut rng = SplitMix64::new(seed ^ 0x5CE7);
    let b = if scene.bounds().is_valid() { scene.bounds() } else { Aabb3::new(Vec3::ZERO, Vec3::ONE) };
    let size = b.extent().max_element();
    let twin = reference::Scene::new(meshes, scene.instances(), Intersector::default());
    for k in 0..count {
        let p = rng.point_in(&b);
        let q = Aabb3::new(p, p).expand(rng.range(0.0, 0.03) * size);
        let capsule = Capsule::new(p, rng.point_in(&b), rng.range(0.0, 0.01) * size);
        let (mut got, want) = if k % 2 == 0 {
            (scene.iter(q).collect::<Vec<_>>(), twin.query(q))
        } else {
            (scene.iter(&capsule).collect::<Vec<_>>(), twin.query(capsule))
        };
        got.sort_unstable();
        c.count(if got == want { Outcome::Agree } else { Outcome::Disagree });
    }
    c.note = "boxes up to 3% and capsules up to 1% of the scene's size".into();
    c
}

/// The scene's nearest surface points (world space) and the TLAS's 8 nearest instances
/// against brute force.
fn nearest_checks(loaded: &LoadedScene, meshes: &[Vec<Triangle>], seed: u64, count: usize) -> Check {
    let scene = &loaded.scene;
    let mut c = Check::new("nearest points + entities");
    let mut rng = SplitMix64::new(seed ^ 0x4EA2);
    let b = if scene.bounds().is_valid() { scene.bounds() } else { Aabb3::new(Vec3::ZERO, Vec3::ONE) };
    let around = b.expand(0.2 * b.extent().max_element());
    let twin = reference::Scene::new(meshes, scene.instances(), Intersector::default());
    let boxes: Vec<Aabb3> = scene.instances().iter().map(|i| i.world_bounds).collect();
    let mut nearest = [Nearest::default(); 8];
    for k in 0..count {
        let p = rng.point_in(&around);
        let outcome = if k % 2 == 0 {
            match (scene.closest_point(p, f32::INFINITY), twin.closest_point(p, f32::INFINITY)) {
                (None, None) => Outcome::Agree,
                (Some(g), Some(w)) if g.closest.distance == w.closest.distance => Outcome::Agree,
                // Two walks may round a box distance either side of an exact tie.
                (Some(g), Some(w))
                    if (g.closest.distance - w.closest.distance).abs()
                        <= 4.0 * f32::EPSILON * w.closest.distance =>
                {
                    Outcome::Tie
                }
                _ => Outcome::Disagree,
            }
        } else {
            let n = scene.tlas().nearest(p, f32::INFINITY, &mut nearest);
            let want = reference::EntityTlas::new(&boxes).nearest(p, f32::INFINITY, nearest.len());
            if nearest[..n] == want[..] { Outcome::Agree } else { Outcome::Disagree }
        };
        c.count(outcome);
    }
    c.note = "points in the scene's bounds grown by 20%; 8 nearest instance boxes".into();
    c
}

/// obvhs BVH2 (medium build) closest hits on the same world-space triangles and rays.
fn obvhs_check(
    loaded: &LoadedScene,
    meshes: &[Vec<Triangle>],
    rays: &[Ray],
    hits: &[Option<SceneHit>],
    tolerance: &dyn Fn(&Ray, f32) -> f32,
) -> Check {
    let scene = &loaded.scene;
    let mut world: Vec<obvhs::triangle::Triangle> = Vec::new();
    let mut owner: Vec<(u32, u32)> = Vec::new();
    for (id, inst) in scene.instances().iter().enumerate() {
        if inst.world_bounds.is_empty() {
            continue;
        }
        for (t, tri) in meshes[inst.mesh.index()].iter().enumerate() {
            let placed = tri.transformed(&inst.world_from_object);
            // Corners accel cannot trace (NaN, infinite, past ±2^36) are left out of both:
            // obvhs's builder indexes out of bounds on a NaN corner.
            if !placed.is_in_range() {
                continue;
            }
            world.push(obvhs::triangle::Triangle {
                v0: placed.v0.into(),
                v1: placed.v1.into(),
                v2: placed.v2.into(),
            });
            owner.push((id as u32, t as u32));
        }
    }
    let mut c = Check::new("closest hit vs obvhs BVH2");
    c.note = "obvhs 0.4 medium build".into();
    if world.is_empty() {
        return c;
    }
    let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(
        &world,
        obvhs::BvhBuildParams::medium_build(),
        &mut Default::default(),
    );
    for (ray, got) in rays.iter().zip(hits) {
        let mut hit = obvhs::ray::RayHit::none();
        let o_ray = obvhs::ray::Ray::new(ray.origin.into(), ray.direction().into(), ray.t_min, ray.t_max);
        let found =
            bvh.ray_traverse(o_ray, &mut hit, |r, id| world[bvh.primitive_indices[id] as usize].intersect(r));
        let theirs = found.then(|| {
            let flat = bvh.primitive_indices[hit.primitive_id as usize] as usize;
            (owner[flat], hit.t, flat)
        });
        let outcome = match (got, theirs) {
            (None, None) => Outcome::Agree,
            (Some(g), Some(((inst, tri), t, flat))) => {
                let tol = tolerance(ray, t);
                if (g.hit.t - t).abs() <= tol {
                    if (g.instance.0, g.hit.triangle) == (inst, tri) { Outcome::Agree } else { Outcome::Tie }
                } else {
                    classify_other(
                        ray,
                        &world[flat],
                        &meshes[scene.instances()[inst as usize].mesh.index()][tri as usize],
                        Some(*g),
                    )
                }
            }
            (Some(g), None) => {
                if grazing(g.hit.u, g.hit.v) {
                    Outcome::Grazing
                } else {
                    Outcome::Disagree
                }
            }
            (None, Some(((inst, tri), _, flat))) => classify_other(
                ray,
                &world[flat],
                &meshes[scene.instances()[inst as usize].mesh.index()][tri as usize],
                None,
            ),
        };
        c.count(outcome);
    }
    c.note = format!("obvhs 0.4 medium build, {} world triangles", world.len());
    c
}

/// Why obvhs's hit (on `theirs`, world space) differs from accel's `ours`: a sliver accel
/// excludes, a grazing hit on either side, or a real disagreement.
fn classify_other(
    ray: &Ray,
    theirs: &obvhs::triangle::Triangle,
    object_tri: &Triangle,
    ours: Option<SceneHit>,
) -> Outcome {
    if object_tri.is_degenerate() {
        return Outcome::Degenerate;
    }
    let world = Triangle::new(theirs.v0.into(), theirs.v1.into(), theirs.v2.into());
    let their_grazing = world
        .intersect_with(Intersector::MollerTrumbore, ray, f32::INFINITY)
        .is_none_or(|h| grazing(h.u, h.v));
    if their_grazing || ours.is_some_and(|g| grazing(g.hit.u, g.hit.v)) {
        Outcome::Grazing
    } else {
        Outcome::Disagree
    }
}

/// The incremental tree against its twin: starting from the instances' world boxes,
/// `count` random inserts, removes and moves (some to invalid boxes, some of dead
/// handles), each followed by a box or capsule query compared with brute force; the
/// tree's invariants are checked every 64 operations and at the end.
fn dynamic_checks(loaded: &LoadedScene, seed: u64, count: usize) -> Check {
    let scene = &loaded.scene;
    let mut c = Check::new("dynamic TLAS vs brute force");
    let b = if scene.bounds().is_valid() { scene.bounds() } else { Aabb3::new(Vec3::ZERO, Vec3::ONE) };
    let size = b.extent().max_element();
    // A scene of infinite size gets no margin rather than an invalid one.
    let mut tlas = DynamicTlas::with_margin(0.01 * size).unwrap_or_default();
    let mut twin = reference::DynamicTlas::new();
    let mut live: Vec<EntityHandle> = Vec::new();
    let mut dead: Vec<EntityHandle> = Vec::new();
    let mut broken = None;
    let mut failed = |c: &mut Check, why: String| {
        c.count(Outcome::Disagree);
        broken.get_or_insert(why);
    };
    let random_box = |rng: &mut SplitMix64| {
        let p = rng.point_in(&b);
        match rng.next_u64() % 16 {
            0 => Aabb3::new(Vec3::splat(f32::NAN), p),
            1 => Aabb3::new(p, p),
            _ => Aabb3::new(p, p).expand(rng.range(0.0, 0.03) * size),
        }
    };
    for w in scene.instances().iter().map(|i| i.world_bounds) {
        match tlas.insert(w) {
            Ok(h) if h == twin.insert(w) => live.push(h),
            _ => failed(&mut c, "an insert gave another handle than the twin".into()),
        }
    }
    let mut rng = SplitMix64::new(seed ^ 0xD1_7A);
    for k in 0..count {
        let pick = (rng.next_u64() % live.len().max(1) as u64) as usize;
        let agreed = match rng.next_u64() % 8 {
            0..=2 => {
                let nb = random_box(&mut rng);
                let h = tlas.insert(nb).ok();
                let same = h == Some(twin.insert(nb));
                live.extend(h);
                same
            }
            3 | 4 if !live.is_empty() => {
                let h = live.swap_remove(pick);
                dead.push(h);
                let bits = |b: Option<Aabb3>| {
                    b.map(|b| (b.min.to_array().map(f32::to_bits), b.max.to_array().map(f32::to_bits)))
                };
                bits(tlas.remove(h).ok()) == bits(twin.remove(h))
            }
            5 if !dead.is_empty() => {
                let h = dead[pick % dead.len()];
                tlas.remove(h).is_err() && twin.remove(h).is_none()
            }
            _ if !live.is_empty() => {
                let h = live[pick];
                let nb = if rng.next_u64().is_multiple_of(2) {
                    random_box(&mut rng)
                } else {
                    let old = tlas.bounds(h).unwrap_or(Aabb3::EMPTY);
                    let d = rng.unit_vector() * rng.range(0.0, 0.02 * size);
                    Aabb3::new(old.min + d, old.max + d)
                };
                tlas.set_bounds(h, nb).is_ok() && twin.set_bounds(h, nb)
            }
            _ => true,
        };
        if !agreed {
            failed(&mut c, format!("operation {k} answered unlike the twin"));
            continue;
        }
        let a = rng.point_in(&b);
        let want = if k % 2 == 0 {
            let q = Aabb3::new(a, a).expand(rng.range(0.0, 0.1) * size);
            let mut got: Vec<EntityHandle> = tlas.iter(q).collect();
            got.sort_unstable();
            got == twin.query(q)
        } else {
            let capsule = Capsule::new(a, a + rng.unit_vector() * 0.1 * size, rng.range(0.0, 0.02) * size);
            let mut got = Vec::new();
            tlas.for_each(capsule, |h| got.push(h));
            got.sort_unstable();
            got == twin.query(capsule)
        };
        if !want {
            failed(&mut c, format!("query after operation {k} differs from brute force"));
        } else {
            c.count(Outcome::Agree);
        }
        if (k % 64 == 63 || k + 1 == count)
            && let Err(e) = tlas.validate()
        {
            failed(&mut c, format!("after operation {k}: {e}"));
        }
    }
    c.note = broken.unwrap_or_else(|| format!("{} live, depth {}", tlas.len(), tlas.depth()));
    c
}

/// Instances the pair check compares with brute force, whose cost grows with their square.
const MAX_PAIR_INSTANCES: usize = 2000;

/// Where a pair walk reports its pairs.
type PairSink<'a> = &'a mut dyn FnMut(u32, u32);

/// Overlapping pairs against brute force: the instances' world boxes against themselves
/// and against a turned, moved copy of themselves (exact box against turned box), and the
/// intersecting triangles of a mesh (up to 3000 of its triangles) with a turned, moved
/// copy of itself. Each comparison is one count.
fn pair_checks(loaded: &LoadedScene, meshes: &[Vec<Triangle>]) -> Check {
    let scene = &loaded.scene;
    let mut c = Check::new("pairs vs brute force");
    // Brute force tests every pair: at most the first 2000 instances, in a TLAS of their own.
    let boxes: Vec<Aabb3> =
        scene.instances().iter().take(MAX_PAIR_INSTANCES).map(|i| i.world_bounds).collect();
    let Ok(tlas) = EntityTlas::build(&boxes, scene.tlas().bvh().params()) else { return c };
    let twin = reference::EntityTlas::new(&boxes);
    let sorted_pairs = |f: &dyn Fn(PairSink<'_>)| {
        let mut v = Vec::new();
        f(&mut |a, b| v.push((a, b)));
        v.sort_unstable();
        v
    };
    let own = sorted_pairs(&|f| tlas.for_each_pair(f));
    c.count(if own == twin.pairs() { Outcome::Agree } else { Outcome::Disagree });
    let b = if scene.bounds().is_valid() { scene.bounds() } else { Aabb3::new(Vec3::ZERO, Vec3::ONE) };
    let turned = Affine3A::from_translation(b.extent() * 0.1) * Affine3A::from_rotation_y(0.3);
    let across = sorted_pairs(&|f| tlas.for_each_pair_between(&tlas, &turned, f));
    c.count(if across == twin.pairs_between(&twin, &turned) { Outcome::Agree } else { Outcome::Disagree });
    let mut triangle_pairs = 0;
    if let Some(mesh) = meshes.iter().max_by_key(|m| m.len()) {
        let part = &mesh[..mesh.len().min(3000)];
        let extent = Aabb3::from_points(&part.iter().flat_map(|t| [t.v0, t.v1, t.v2]).collect::<Vec<_>>());
        let (size, centre) =
            if extent.is_valid() { (extent.extent(), extent.centroid()) } else { (Vec3::ONE, Vec3::ZERO) };
        // Turned about its own centre and moved a little, so the copy cuts the original.
        let placed = Affine3A::from_translation(centre + size * 0.05)
            * Affine3A::from_rotation_x(0.2)
            * Affine3A::from_translation(-centre);
        if let Ok(blas) = TriangleBlas::from_triangles(part, &BuildParams::sah()) {
            let got = sorted_pairs(&|f| blas.for_each_intersecting_pair(&blas, &placed, f));
            let part_twin = reference::TriangleBlas::new(part, blas.intersector());
            let want = part_twin.intersecting_pairs(&part_twin, &placed);
            triangle_pairs = want.len();
            c.count(if got == want { Outcome::Agree } else { Outcome::Disagree });
        }
    }
    c.note = format!(
        "{} instance pairs, {} across a turned copy ({} instances), {triangle_pairs} triangle pairs of a mesh and its turned copy",
        own.len(),
        across.len(),
        boxes.len()
    );
    c
}

/// The ray walk over primitives of the caller's own, fed the largest mesh's triangles as
/// custom primitives (their boxes, the triangle test in the callback): closest and any
/// hits against brute force over the same triangles.
fn custom_primitive_checks(loaded: &LoadedScene, meshes: &[Vec<Triangle>], seed: u64, count: usize) -> Check {
    let mut c = Check::new("custom primitive rays vs brute force");
    let Some(mesh) = meshes.iter().max_by_key(|m| m.len()) else { return c };
    let part = &mesh[..mesh.len().min(20_000)];
    let bounds: Vec<Aabb3> =
        part.iter().map(|t| if t.is_usable() { t.bounds() } else { Aabb3::EMPTY }).collect();
    let Ok(bvh) = Bvh::build(&bounds, loaded.scene.tlas().bvh().params()) else { return c };
    // The callback runs the test the scene was built with, as its twin does.
    let intersector = loaded.scene.meshes().first().map_or(Intersector::default(), |m| m.intersector());
    let twin = reference::TriangleBlas::new(part, intersector);
    let test = |id: u32, ray: &Ray| {
        let t = &part[id as usize];
        t.intersect_with(intersector, ray, ray.t_max).filter(|_| t.is_usable()).map(|h| (h.t, (h.u, h.v)))
    };
    let b = Aabb3::from_points(&part.iter().flat_map(|t| [t.v0, t.v1, t.v2]).collect::<Vec<_>>());
    let b = if b.is_valid() { b } else { Aabb3::new(Vec3::ZERO, Vec3::ONE) };
    let rays = random_rays(&b, count, seed ^ 0xC057);
    for ray in &rays {
        let (got, want) = (bvh.closest_hit(ray, test), twin.closest_hit(ray));
        let closest = match (got, want) {
            (None, None) => Outcome::Agree,
            (Some(g), Some(w)) if g.t == w.t => Outcome::Agree,
            (Some(g), Some(w)) if grazing(w.u, w.v) || grazing(g.data.0, g.data.1) => Outcome::Grazing,
            (None, Some(w)) if grazing(w.u, w.v) => Outcome::Grazing,
            _ => Outcome::Disagree,
        };
        c.count(closest);
        let any = bvh.any_hit(ray, test).is_some() == want.is_some();
        c.count(if any { Outcome::Agree } else { Outcome::Disagree });
    }
    c.note = format!("{} triangles as custom primitives; closest and any hit per ray", part.len());
    c
}

/// The default camera's primary rays of a 128 × 72 picture in tiles, through the scene's
/// batch queries (coherent tiles walked as packets): each closest hit against brute force
/// and each answer against the single query's, which it must equal exactly.
fn packet_checks(
    loaded: &LoadedScene,
    meshes: &[Vec<Triangle>],
    intersector: Intersector,
    tolerance: &dyn Fn(&Ray, f32) -> f32,
) -> Check {
    let mut c = Check::new("camera packets vs brute force");
    let scene = &loaded.scene;
    let rays = accel_picture::PinholeCamera::framing(&scene.bounds()).rays_in_tiles(128, 72);
    // Whole tiles of 16 rays, as many as the brute-force budget allows.
    let tris = scene.instanced_triangle_count().max(1) as f64;
    let sample = (((BRUTE_FORCE_BUDGET / tris) as usize / 16).max(1) * 16).min(rays.len());
    let rays = &rays[..sample];
    let (mut closest, mut any) = (vec![None; rays.len()], vec![None; rays.len()]);
    scene.closest_hit_batch(rays, &mut closest);
    scene.any_hit_batch(rays, &mut any);
    let twin = reference::Scene::new(meshes, scene.instances(), intersector).with_baked(scene);
    for ((ray, got), got_any) in rays.iter().zip(&closest).zip(&any) {
        let want = twin.closest_hit(ray);
        let same_as_single =
            *got == scene.closest_hit(ray) && got_any.is_some() == scene.any_hit(ray).is_some();
        c.count(if same_as_single {
            compare_hits(*got, want, tolerance(ray, want.map_or(0.0, |w| w.hit.t)), ray)
        } else {
            Outcome::Disagree
        });
    }
    c.note = format!("{sample} primary rays of a 128x72 picture in 4x4 tiles; closest and any hit");
    c
}
