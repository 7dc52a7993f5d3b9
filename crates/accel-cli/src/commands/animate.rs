//! `accel animate`: a moving workload under an update policy, frame by frame — update
//! time, SAH growth and query cost — so a user can choose a policy from figures.

use crate::budget::Budget;
use crate::cli::{AnimateArgs, Policy};
use crate::failure::{Failure, Result};
use crate::output::{Report, emit, say};
use crate::scene_input;
use accel_core::generate::{SplitMix64, random_boxes};
use accel_core::{Aabb3, Affine3A, EntityTlas, QueryStats, UpdateAction, UpdatePolicy, UpdateReport, Vec3};
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// What moves: free entity boxes, or a scene's instances.
enum Workload {
    Entities { tlas: EntityTlas, boxes: Vec<Aabb3>, velocity: Vec<Vec3>, world: Aabb3 },
    Scene { scene: Box<accel_core::Scene>, start: Vec<Affine3A>, velocity: Vec<Vec3> },
}

impl Workload {
    /// Advances one frame and updates the TLAS; returns the report and the update time.
    fn step(&mut self, frame: usize, policy: UpdatePolicy) -> Result<(UpdateReport, f64)> {
        match self {
            Workload::Entities { tlas, boxes, velocity, world } => {
                for (b, v) in boxes.iter_mut().zip(velocity.iter_mut()) {
                    // Drift, bouncing off the walls of the world box.
                    for k in 0..3 {
                        if (b.min[k] + v[k] < world.min[k]) || (b.max[k] + v[k] > world.max[k]) {
                            v[k] = -v[k];
                        }
                    }
                    *b = Aabb3::new(b.min + *v, b.max + *v);
                }
                let start = Instant::now();
                let report = tlas.update(boxes, policy).map_err(Failure::input)?;
                Ok((report, start.elapsed().as_secs_f64()))
            }
            Workload::Scene { scene, start, velocity } => {
                let moved: Vec<Affine3A> = start
                    .iter()
                    .zip(velocity.iter())
                    .map(|(m, v)| Affine3A::from_translation(*v * frame as f32) * *m)
                    .collect();
                let t0 = Instant::now();
                let report = scene.update_instances(&moved, policy).map_err(Failure::input)?;
                Ok((report, t0.elapsed().as_secs_f64()))
            }
        }
    }

    fn tlas(&self) -> &EntityTlas {
        match self {
            Workload::Entities { tlas, .. } => tlas,
            Workload::Scene { scene, .. } => scene.tlas(),
        }
    }

    /// The entity boxes as they are now.
    fn boxes(&self) -> Vec<Aabb3> {
        match self {
            Workload::Entities { boxes, .. } => boxes.clone(),
            Workload::Scene { scene, .. } => scene.instances().iter().map(|i| i.world_bounds).collect(),
        }
    }
}

/// Mean nodes visited per query box.
fn query_cost(tlas: &EntityTlas, queries: &[Aabb3], out: &mut [u32]) -> f64 {
    let mut stats = QueryStats::default();
    for q in queries {
        tlas.query_with_stats(*q, out, &mut stats);
    }
    stats.nodes_visited as f64 / queries.len().max(1) as f64
}

/// Bytes a moving entity takes: box, velocity, TLAS (twice: the yardstick's fresh build).
const BYTES_PER_ENTITY: u64 = 400;
/// Bytes a frame's report takes, and its row of JSON (a map of six values, then its text).
const BYTES_PER_FRAME: u64 = 64;
const BYTES_PER_JSON_FRAME: u64 = 1024;
/// Bytes a query box takes.
const BYTES_PER_QUERY: u64 = 24;

pub fn run(args: &AnimateArgs, budget: &mut Budget) -> Result<ExitCode> {
    if args.frames == 0 {
        return Err(Failure::input("--frames must be at least 1"));
    }
    let per_frame = if args.common.json { BYTES_PER_FRAME + BYTES_PER_JSON_FRAME } else { BYTES_PER_FRAME };
    budget.spend("--frames reports", args.frames, per_frame)?;
    budget.spend("--queries boxes", args.queries, BYTES_PER_QUERY)?;
    if let Some(n) = args.entities {
        budget.spend("--entities boxes", n, BYTES_PER_ENTITY)?;
    }
    let policy = match args.policy {
        Policy::Rebuild => UpdatePolicy::Rebuild,
        Policy::Refit => UpdatePolicy::Refit,
        Policy::Auto => UpdatePolicy::Auto { max_sah_growth: args.max_sah_growth },
    };
    let params = args.build.params();
    params.check().map_err(Failure::input)?;
    let mut rng = SplitMix64::new(args.seed);
    let (mut workload, source) = match args.entities {
        Some(n) => {
            let world = Aabb3::new(Vec3::ZERO, Vec3::splat(100.0));
            let boxes = random_boxes(n, 98.0, 2.0, args.seed);
            let velocity = (0..n).map(|_| rng.unit_vector() * rng.range(0.0, 0.5)).collect();
            let tlas = EntityTlas::build(&boxes, &params).map_err(Failure::input)?;
            (
                Workload::Entities { tlas, boxes, velocity, world },
                format!("{n} random entities drifting up to 0.5 per frame in a 100³ box"),
            )
        }
        None => {
            let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
            let extent = loaded.scene.bounds().extent().max_element();
            let start: Vec<Affine3A> = loaded.scene.instances().iter().map(|i| i.world_from_object).collect();
            let velocity = start.iter().map(|_| rng.unit_vector() * rng.range(0.0, 0.002 * extent)).collect();
            let name = format!(
                "{}: {} instances drifting up to 0.2% of the scene per frame",
                loaded.path.display(),
                start.len()
            );
            (Workload::Scene { scene: Box::new(loaded.scene), start, velocity }, name)
        }
    };
    let world = workload.tlas().bvh().bounds();
    let queries: Vec<Aabb3> = (0..args.queries)
        .map(|_| {
            let p = rng.point_in(&world);
            Aabb3::new(p, p).expand(world.extent().max_element() * 0.025)
        })
        .collect();
    let mut out = vec![0u32; workload.tlas().len()];
    let mut frames = Vec::with_capacity(args.frames);
    for frame in 1..=args.frames {
        let (report, seconds) = workload.step(frame, policy)?;
        let cost = query_cost(workload.tlas(), &queries, &mut out);
        frames.push((frame, report, seconds, cost));
    }
    // The yardstick: a fresh build over the final positions.
    let fresh = EntityTlas::build(&workload.boxes(), &params).map_err(Failure::input)?;
    let fresh_cost = query_cost(&fresh, &queries, &mut out);
    let rows: Vec<FrameRow> = frames
        .iter()
        .map(|(frame, r, seconds, cost)| FrameRow {
            frame: *frame,
            action: if r.action == UpdateAction::Rebuilt { "rebuild" } else { "refit" },
            update_seconds: *seconds,
            sah_cost: r.sah_cost,
            sah_growth: r.sah_growth,
            nodes_per_query: *cost,
        })
        .collect();
    let summary = Summary {
        rebuilds: rows.iter().filter(|f| f.action == "rebuild").count(),
        mean_update_us: rows.iter().map(|f| f.update_seconds).sum::<f64>() / rows.len() as f64 * 1e6,
        max_update_us: rows.iter().map(|f| f.update_seconds).fold(0.0, f64::max) * 1e6,
        final_nodes_per_query: rows.last().map_or(0.0, |f| f.nodes_per_query),
        fresh_build_nodes_per_query: fresh_cost,
    };
    let report = AnimateReport {
        workload: source,
        entities: workload.tlas().len(),
        policy: format!("{:?}", args.policy).to_lowercase(),
        max_sah_growth: args.max_sah_growth,
        queries: queries.len(),
        frames: rows,
        summary,
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// Frame by frame, what the policy did and what it cost.
#[derive(Serialize)]
struct AnimateReport {
    workload: String,
    entities: usize,
    policy: String,
    max_sah_growth: f64,
    queries: usize,
    frames: Vec<FrameRow>,
    summary: Summary,
}

#[derive(Serialize)]
struct FrameRow {
    frame: usize,
    /// `rebuild` or `refit`.
    action: &'static str,
    update_seconds: f64,
    sah_cost: f64,
    sah_growth: f64,
    nodes_per_query: f64,
}

#[derive(Serialize)]
struct Summary {
    rebuilds: usize,
    mean_update_us: f64,
    max_update_us: f64,
    final_nodes_per_query: f64,
    fresh_build_nodes_per_query: f64,
}

impl Report for AnimateReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(out, "workload   {}", self.workload);
        let threshold = if self.policy == "auto" {
            format!(" (rebuild past SAH growth {})", self.max_sah_growth)
        } else {
            String::new()
        };
        say!(out, "policy     {}{threshold}\n", self.policy);
        say!(
            out,
            "{:>6} {:<8} {:>11} {:>9} {:>8} {:>12}",
            "frame",
            "action",
            "update µs",
            "SAH cost",
            "growth",
            "nodes/query"
        );
        let stride = (self.frames.len() / 20).max(1);
        for (i, f) in self.frames.iter().enumerate() {
            // Up to ~20 rows, always every rebuild and the last frame.
            if i % stride == 0 || f.action == "rebuild" || i + 1 == self.frames.len() {
                say!(
                    out,
                    "{:>6} {:<8} {:>11.1} {:>9.2} {:>8.3} {:>12.1}",
                    f.frame,
                    f.action,
                    f.update_seconds * 1e6,
                    f.sah_cost,
                    f.sah_growth,
                    f.nodes_per_query
                );
            }
        }
        let s = &self.summary;
        say!(
            out,
            "\n{} frames: {} rebuilds, update mean {:.1} µs, max {:.1} µs; query cost now {:.1} nodes/query, a fresh build {:.1}",
            self.frames.len(),
            s.rebuilds,
            s.mean_update_us,
            s.max_update_us,
            s.final_nodes_per_query,
            s.fresh_build_nodes_per_query
        );
        out
    }
}
