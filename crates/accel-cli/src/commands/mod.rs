//! One module per command, and what they share: parallel tracing and JSON forms.

mod animate;
mod bench;
mod build;
mod nearest;
mod pairs;
mod query;
mod render;
mod stats;
mod trace;
mod validate;

use crate::budget::Budget;
use crate::cli::{Cli, Command};
use crate::failure::{Failure, Result};
use accel_core::{BvhStats, Ray, Scene, SceneHit, SceneStats};
use rayon::prelude::*;
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// Runs the parsed command line within its memory limit.
pub fn run(cli: Cli) -> Result<ExitCode> {
    let budget = &mut Budget::new(cli.max_memory);
    match cli.command {
        Command::Stats(args) => stats::run(&args, budget),
        Command::Build(args) => build::run(&args, budget),
        Command::Trace(args) => trace::run(&args, budget),
        Command::Query(args) => query::run(&args, budget),
        Command::Validate(args) => validate::run(&args, budget),
        Command::Render(args) => render::run(&args, budget),
        Command::Animate(args) => animate::run(&args, budget),
        Command::Bench(args) => bench::run(&args, budget),
    }
}

/// A BVH's structure figures, as `stats` reports them for the TLAS and each BLAS.
#[derive(Serialize)]
pub struct TreeReport {
    pub nodes: usize,
    pub leaves: usize,
    pub primitives: usize,
    pub excluded: usize,
    pub depth: u32,
    pub mean_leaf_depth: f64,
    pub sah_cost: f64,
    pub leaf_size_histogram: Vec<usize>,
    /// What the structure takes in memory (see `TriangleBlas::bytes` for a BLAS).
    pub bytes: usize,
    pub build_seconds: f64,
}

impl TreeReport {
    /// The figures of `s`, with `bytes` for the whole structure and its build time.
    pub fn new(s: &BvhStats, bytes: usize, build_seconds: f64) -> Self {
        Self {
            nodes: s.nodes,
            leaves: s.leaves,
            primitives: s.primitives,
            excluded: s.excluded,
            depth: s.max_depth,
            mean_leaf_depth: s.mean_leaf_depth,
            sah_cost: s.sah_cost,
            leaf_size_histogram: s.leaf_size_histogram.to_vec(),
            bytes,
            build_seconds,
        }
    }
}

/// `[minx, miny, minz, maxx, maxy, maxz]`, or `None` (null) for an empty box.
pub fn bounds_array(b: &accel_core::Aabb3) -> Option<[f32; 6]> {
    (!b.is_empty()).then_some([b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z])
}

/// Threads to use: `requested` (checked by the flag's parser), or all cores.
pub fn thread_count(requested: Option<usize>) -> usize {
    requested.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, |n| n.get()).min(crate::budget::MAX_THREADS)
    })
}

/// Bytes a traced ray takes: the ray, its hit, and its line in a hit file.
pub const BYTES_PER_RAY: u64 = 160;

/// A rayon pool of `threads` workers (the commands' `--threads`).
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Failure::input(format!("cannot start {threads} threads: {e}")))
}

/// What tracing a batch of rays produced.
pub struct Traced {
    /// Per ray, in input order: the closest hit (or, for any-hit, the first hit found).
    pub hits: Vec<Option<SceneHit>>,
    /// The traversal work, counted by a second, untimed walk of every ray.
    pub stats: SceneStats,
    /// Wall time of the tracing alone (no thread-pool start-up, no loading or building,
    /// no counting).
    pub seconds: f64,
}

/// Rays per parallel task of the counting walk: large enough to amortise scheduling,
/// small enough to balance.
const CHUNK: usize = 1024;

/// Traces `rays` on `threads` threads: timed
/// through the scene's batch queries, as a user's program calls them (coherent groups of
/// rays walked as packets, see `Scene::closest_hit_batch`), then walked again one by one
/// to count the traversal work.
pub fn trace_rays(scene: &Scene, rays: &[Ray], any_hit: bool, threads: usize) -> Result<Traced> {
    let bar = crate::progress::bar(rays.len() as u64, "tracing");
    let mut hits = vec![None; rays.len()];
    let pool = thread_pool(threads)?;
    let batch = |hits: &mut [Option<SceneHit>]| {
        if any_hit { scene.any_hit_batch(rays, hits) } else { scene.closest_hit_batch(rays, hits) }
    };
    // On the pool even for one thread: the batch queries spread over the pool they run in.
    let seconds = pool.install(|| {
        let start = Instant::now();
        batch(&mut hits);
        start.elapsed().as_secs_f64()
    });
    let count_chunk = |chunk: &[Ray]| {
        let mut stats = SceneStats::default();
        for r in chunk {
            if any_hit {
                scene.any_hit_with_stats(r, &mut stats);
            } else {
                scene.closest_hit_with_stats(r, &mut stats);
            }
        }
        bar.inc(chunk.len() as u64);
        stats
    };
    // One task per chunk, so that cheap and expensive parts of a ray file balance (see
    // `bench`).
    let parts: Vec<SceneStats> =
        pool.install(|| rays.par_chunks(CHUNK).with_max_len(1).map(count_chunk).collect());
    bar.finish_and_clear();
    let mut stats = SceneStats::default();
    for s in &parts {
        stats.accumulate(s);
    }
    Ok(Traced { hits, stats, seconds })
}
