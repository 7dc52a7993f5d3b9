//! `accel animate`: a moving workload under an update policy, frame by frame — update
//! time, SAH growth and query cost — so a user can choose a policy from figures.

use crate::budget::Budget;
use crate::cli::{AnimateArgs, Policy};
use crate::failure::{Failure, Result};
use crate::output::{Report, emit, say};
use crate::scene_input;
use accel_core::generate::{SplitMix64, random_boxes};
use accel_core::{
    Aabb3, Affine3A, BuildParams, DynamicTlas, EntityHandle, EntityTlas, QueryStats, UpdateAction,
    UpdatePolicy, UpdateReport, Vec3,
};
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// Free entity boxes drifting in a world box, some of them churned each frame.
struct Entities {
    boxes: Vec<Aabb3>,
    velocity: Vec<Vec3>,
    world: Aabb3,
    /// Entities that disappear and reappear each frame.
    churn: usize,
    rng: SplitMix64,
}

impl Entities {
    /// Advances one frame; returns the indices of the entities churned this frame (they
    /// have new boxes and velocities: removed and inserted anew).
    fn advance(&mut self) -> Vec<usize> {
        for (b, v) in self.boxes.iter_mut().zip(self.velocity.iter_mut()) {
            // Drift, bouncing off the walls of the world box.
            for k in 0..3 {
                if (b.min[k] + v[k] < self.world.min[k]) || (b.max[k] + v[k] > self.world.max[k]) {
                    v[k] = -v[k];
                }
            }
            *b = Aabb3::new(b.min + *v, b.max + *v);
        }
        let n = self.boxes.len();
        let mut churned: Vec<usize> =
            (0..self.churn).map(|_| (self.rng.next_u64() % n.max(1) as u64) as usize).collect();
        churned.sort_unstable();
        churned.dedup();
        for &i in &churned {
            let size =
                Vec3::new(self.rng.range(0.0, 2.0), self.rng.range(0.0, 2.0), self.rng.range(0.0, 2.0));
            let p = self.rng.point_in(&Aabb3::new(self.world.min, self.world.max - size));
            self.boxes[i] = Aabb3::new(p, p + size);
            self.velocity[i] = self.rng.unit_vector() * self.rng.range(0.0, 0.5);
        }
        churned
    }
}

/// What moves: free entity boxes (under an entity TLAS or an incremental tree), or a
/// scene's instances.
enum Workload {
    Entities { tlas: EntityTlas, entities: Entities },
    Dynamic { tlas: DynamicTlas, handles: Vec<EntityHandle>, entities: Entities, fresh_sah: f64 },
    Scene { scene: Box<accel_core::Scene>, start: Vec<Affine3A>, velocity: Vec<Vec3> },
}

impl Workload {
    /// Advances one frame and updates the tree; returns the report and the update time.
    fn step(&mut self, frame: usize, policy: UpdatePolicy) -> Result<(UpdateReport, f64)> {
        match self {
            Workload::Entities { tlas, entities } => {
                // An entity TLAS names entities by index: a churned entity's index is
                // taken by the one that appears, and the update sees a big move.
                entities.advance();
                let start = Instant::now();
                let report = tlas.update(&entities.boxes, policy).map_err(Failure::input)?;
                Ok((report, start.elapsed().as_secs_f64()))
            }
            Workload::Dynamic { tlas, handles, entities, fresh_sah } => {
                let churned = entities.advance();
                let start = Instant::now();
                let mut next = churned.iter().peekable();
                for (i, (h, b)) in handles.iter_mut().zip(&entities.boxes).enumerate() {
                    if next.peek() == Some(&&i) {
                        next.next();
                        tlas.remove(*h).map_err(Failure::input)?;
                        *h = tlas.insert(*b).map_err(Failure::input)?;
                    } else {
                        tlas.set_bounds(*h, *b).map_err(Failure::input)?;
                    }
                }
                let seconds = start.elapsed().as_secs_f64();
                let sah_cost = tlas.sah_cost();
                let sah_growth = if *fresh_sah > 0.0 { sah_cost / *fresh_sah } else { 1.0 };
                Ok((UpdateReport { action: UpdateAction::Refitted, sah_cost, sah_growth }, seconds))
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

    /// Mean nodes visited per query box, on the tree as it is now.
    fn query_cost(&self, queries: &[Aabb3], out: &mut [u32], handles: &mut [EntityHandle]) -> f64 {
        match self {
            Workload::Entities { tlas, .. } => query_cost(tlas, queries, out),
            Workload::Scene { scene, .. } => query_cost(scene.tlas(), queries, out),
            Workload::Dynamic { tlas, .. } => {
                let mut stats = QueryStats::default();
                for q in queries {
                    tlas.query_with_stats(*q, handles, &mut stats);
                }
                stats.nodes_visited as f64 / queries.len().max(1) as f64
            }
        }
    }

    /// Entities moving.
    fn len(&self) -> usize {
        match self {
            Workload::Entities { tlas, .. } => tlas.len(),
            Workload::Scene { scene, .. } => scene.tlas().len(),
            Workload::Dynamic { tlas, .. } => tlas.len(),
        }
    }

    /// Bounds of all the boxes now.
    fn bounds(&self) -> Aabb3 {
        match self {
            Workload::Entities { tlas, .. } => tlas.bvh().bounds(),
            Workload::Scene { scene, .. } => scene.tlas().bvh().bounds(),
            Workload::Dynamic { tlas, .. } => tlas.tree_bounds(),
        }
    }

    /// The entity boxes as they are now.
    fn boxes(&self) -> Vec<Aabb3> {
        match self {
            Workload::Entities { entities, .. } | Workload::Dynamic { entities, .. } => {
                entities.boxes.clone()
            }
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
    if args.entities.is_none() && (args.policy == Policy::Dynamic || args.churn > 0.0) {
        return Err(Failure::input("--policy dynamic and --churn need --entities"));
    }
    let per_frame = if args.common.json { BYTES_PER_FRAME + BYTES_PER_JSON_FRAME } else { BYTES_PER_FRAME };
    budget.spend("--frames reports", args.frames, per_frame)?;
    budget.spend("--queries boxes", args.queries, BYTES_PER_QUERY)?;
    if let Some(n) = args.entities {
        budget.spend("--entities boxes", n, BYTES_PER_ENTITY)?;
    }
    let policy = match args.policy {
        Policy::Rebuild => UpdatePolicy::Rebuild,
        // The dynamic workload makes no policy update; the value is not used.
        Policy::Refit | Policy::Dynamic => UpdatePolicy::Refit,
        Policy::Auto => UpdatePolicy::Auto { max_sah_growth: args.max_sah_growth },
    };
    let params = args.build.params();
    params.check().map_err(Failure::input)?;
    // The entity TLAS: spatial splits, which need triangles, become binned SAH.
    let box_params = params.for_boxes();
    let mut rng = SplitMix64::new(args.seed);
    let (mut workload, source) = match args.entities {
        Some(n) => {
            let world = Aabb3::new(Vec3::ZERO, Vec3::splat(100.0));
            let boxes = random_boxes(n, 98.0, 2.0, args.seed);
            let velocity = (0..n).map(|_| rng.unit_vector() * rng.range(0.0, 0.5)).collect();
            let churn = (args.churn * n as f64).round() as usize;
            let churn_rng = SplitMix64::new(args.seed ^ 0x9e37_79b9_7f4a_7c15);
            let entities = Entities { boxes, velocity, world, churn, rng: churn_rng };
            let churning = if churn > 0 {
                format!(", {churn} a frame removed and added elsewhere")
            } else {
                String::new()
            };
            let name = format!("{n} random entities drifting up to 0.5 per frame in a 100³ box{churning}");
            let workload = if args.policy == Policy::Dynamic {
                let mut tlas = DynamicTlas::with_margin(args.margin).map_err(Failure::input)?;
                let handles = entities
                    .boxes
                    .iter()
                    .map(|b| tlas.insert(*b))
                    .collect::<std::result::Result<Vec<_>, _>>()
                    .map_err(Failure::input)?;
                // Growth is measured against what a fresh SAH build of the start costs.
                let fresh_sah = EntityTlas::build(&entities.boxes, &BuildParams::sah())
                    .map_err(Failure::input)?
                    .bvh()
                    .sah_cost();
                Workload::Dynamic { tlas, handles, entities, fresh_sah }
            } else {
                let tlas = EntityTlas::build(&entities.boxes, &box_params).map_err(Failure::input)?;
                Workload::Entities { tlas, entities }
            };
            (workload, name)
        }
        None => {
            // Every instance moves every frame: merging the meshes placed once would only be
            // undone by the first frame's update.
            // A saved scene comes as it was built, and the first update takes the moved
            // instances out of its merged BLAS.
            let saved = match args.scene.as_deref() {
                Some(p) => crate::saved::is_saved(p)?,
                None => false,
            };
            let build = crate::cli::BuildOptions { instanced: !saved, ..args.build.clone() };
            let loaded = scene_input::load(args.scene.as_deref(), &build, budget)?;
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
    let world = workload.bounds();
    let queries: Vec<Aabb3> = (0..args.queries)
        .map(|_| {
            let p = rng.point_in(&world);
            Aabb3::new(p, p).expand(world.extent().max_element() * 0.025)
        })
        .collect();
    let mut out = vec![0u32; workload.len()];
    let mut handle_out = match &workload {
        Workload::Dynamic { handles, .. } => handles.clone(),
        _ => Vec::new(),
    };
    let mut frames = Vec::with_capacity(args.frames);
    for frame in 1..=args.frames {
        let (report, seconds) = workload.step(frame, policy)?;
        let cost = workload.query_cost(&queries, &mut out, &mut handle_out);
        frames.push((frame, report, seconds, cost));
    }
    // The yardstick: a fresh build over the final positions.
    let fresh = EntityTlas::build(&workload.boxes(), &box_params).map_err(Failure::input)?;
    let fresh_cost = query_cost(&fresh, &queries, &mut out);
    let dynamic = args.policy == Policy::Dynamic;
    let rows: Vec<FrameRow> = frames
        .iter()
        .map(|(frame, r, seconds, cost)| FrameRow {
            frame: *frame,
            action: match r.action {
                _ if dynamic => "dynamic",
                UpdateAction::Refitted => "refit",
                // Rebuilt, Resized: a fresh tree either way.
                _ => "rebuild",
            },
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
        final_sah_cost: rows.last().map_or(0.0, |f| f.sah_cost),
        fresh_build_sah_cost: fresh.bvh().sah_cost(),
    };
    let report = AnimateReport {
        workload: source,
        entities: workload.len(),
        policy: format!("{:?}", args.policy).to_lowercase(),
        max_sah_growth: args.max_sah_growth,
        margin: args.margin,
        churn: args.churn,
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
    /// `--margin` (used by `dynamic` only).
    margin: f32,
    /// `--churn`.
    churn: f64,
    queries: usize,
    frames: Vec<FrameRow>,
    summary: Summary,
}

#[derive(Serialize)]
struct FrameRow {
    frame: usize,
    /// `rebuild` or `refit`; `dynamic` for every frame of `--policy dynamic`.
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
    final_sah_cost: f64,
    fresh_build_sah_cost: f64,
}

impl Report for AnimateReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(out, "workload   {}", self.workload);
        let threshold = match self.policy.as_str() {
            "auto" => format!(" (rebuild past SAH growth {})", self.max_sah_growth),
            "dynamic" => format!(" (fat margin {}; growth over a fresh SAH build of the start)", self.margin),
            _ => String::new(),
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
        say!(out, "SAH cost now {:.2}, a fresh build {:.2}", s.final_sah_cost, s.fresh_build_sah_cost);
        out
    }
}
