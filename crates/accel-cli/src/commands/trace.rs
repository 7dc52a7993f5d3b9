//! `accel trace`: rays from a file, the camera, or random; hits and traversal work.

use super::{BYTES_PER_RAY, thread_count, trace_rays};
use crate::budget::Budget;
use crate::camera::random_rays;
use crate::cli::TraceArgs;
use crate::failure::{Failure, Result};
use crate::output::{OutputFile, Report, emit, say};
use crate::scene_input;
use crate::text_files::{self, HitLine};
use accel_picture::{PinholeCamera, tile_order};
use serde::Serialize;
use std::process::ExitCode;

pub fn run(args: &TraceArgs, budget: &mut Budget) -> Result<ExitCode> {
    let threads = thread_count(args.threads);
    let inputs: Vec<&std::path::Path> =
        [&args.scene, &args.rays, &args.paths].into_iter().flatten().map(|p| p.as_path()).collect();
    // Opened first, so an unwritable output fails before any work.
    let output = args.hits.as_deref().map(|p| OutputFile::create(p, &inputs)).transpose()?;
    // The rays asked for are charged, and the ray file read, before the (slower) scene,
    // so a bad request fails fast.
    match (&args.camera, args.random) {
        (Some(wh), _) => {
            if wh[0] == 0 || wh[1] == 0 {
                return Err(Failure::input("--camera needs a width and height of at least 1"));
            }
            budget.spend("--camera rays", wh[0] as usize * wh[1] as usize, BYTES_PER_RAY)?;
        }
        (None, Some(n)) => budget.spend("--random rays", n, BYTES_PER_RAY)?,
        (None, None) => {}
    }
    let file_rays = args.rays.as_deref().map(|p| text_files::read_rays(p, budget)).transpose()?;
    if let Some(rays) = &file_rays {
        budget.spend("the ray file's hits", rays.len(), BYTES_PER_RAY)?;
    }
    if let Some(paths) = &args.paths {
        let lines = text_files::read_paths(paths, budget)?;
        let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
        if let Some(output) = &output {
            output.check_not_among(&loaded.data.files_read)?;
        }
        return trace_paths(args, &loaded, &lines, threads, output);
    }
    let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
    if let Some(output) = &output {
        output.check_not_among(&loaded.data.files_read)?;
    }
    let scene = &loaded.scene;
    let (rays, source) = match (file_rays, &args.camera, args.random) {
        (Some(rays), _, _) => (rays, args.rays.as_ref().map(|p| p.display().to_string()).unwrap_or_default()),
        (None, Some(wh), _) => {
            let (w, h) = (wh[0], wh[1]);
            // Traced tile by tile (the order the batch walks as packets), reported pixel by
            // pixel, row by row.
            (PinholeCamera::framing(&scene.bounds()).rays_in_tiles(w, h), format!("camera {w}x{h}"))
        }
        (None, None, Some(n)) => {
            (random_rays(&scene.bounds(), n, args.seed), format!("random {n} seed {}", args.seed))
        }
        (None, None, None) => {
            return Err(Failure::input("give --rays FILE, --camera W H, --random N or --paths FILE"));
        }
    };
    let mut traced = trace_rays(scene, &rays, args.any_hit, threads)?;
    if let Some(wh) = args.camera.as_ref().filter(|_| args.rays.is_none()) {
        let mut by_pixel = vec![None; traced.hits.len()];
        for (hit, (x, y)) in traced.hits.iter().zip(tile_order(wh[0], wh[1])) {
            by_pixel[(y as usize) * wh[0] as usize + x as usize] = *hit;
        }
        traced.hits = by_pixel;
    }
    if let Some(output) = output {
        let lines: Vec<HitLine> = traced
            .hits
            .iter()
            .map(|h| match h {
                Some(h) => HitLine::Hit {
                    t: h.hit.t,
                    instance: h.instance.0,
                    triangle: h.hit.triangle,
                    u: h.hit.u,
                    v: h.hit.v,
                },
                None => HitLine::Miss,
            })
            .collect();
        text_files::write_hits(output, &lines)?;
    }
    let n = rays.len().max(1) as f64;
    let st = &traced.stats;
    let report = TraceReport {
        scene: loaded.path.display().to_string(),
        source,
        query: if args.any_hit { "any_hit" } else { "closest_hit" },
        rays: rays.len(),
        hits: traced.hits.iter().filter(|h| h.is_some()).count(),
        load_seconds: loaded.load_seconds,
        build_seconds: loaded.build_seconds(),
        trace_seconds: traced.seconds,
        mrays_per_s: if traced.seconds > 0.0 { rays.len() as f64 / traced.seconds / 1e6 } else { 0.0 },
        threads,
        nodes_visited: st.nodes_visited(),
        leaves_visited: st.leaves_visited(),
        triangle_tests: st.blas.primitive_tests,
        instance_tests: st.tlas.primitive_tests,
        tlas_nodes_visited: st.tlas.nodes_visited,
        blas_nodes_visited: st.blas.nodes_visited,
        nodes_per_ray: st.nodes_visited() as f64 / n,
        leaves_per_ray: st.leaves_visited() as f64 / n,
        triangle_tests_per_ray: st.blas.primitive_tests as f64 / n,
        instance_tests_per_ray: st.tlas.primitive_tests as f64 / n,
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// What tracing a batch of rays found and cost.
#[derive(Serialize)]
struct TraceReport {
    scene: String,
    /// The ray file, or `camera WxH`, or `random N seed S`.
    source: String,
    /// `closest_hit` or `any_hit`.
    query: &'static str,
    rays: usize,
    hits: usize,
    load_seconds: f64,
    build_seconds: f64,
    trace_seconds: f64,
    mrays_per_s: f64,
    threads: usize,
    nodes_visited: u64,
    leaves_visited: u64,
    triangle_tests: u64,
    instance_tests: u64,
    tlas_nodes_visited: u64,
    blas_nodes_visited: u64,
    nodes_per_ray: f64,
    leaves_per_ray: f64,
    triangle_tests_per_ray: f64,
    instance_tests_per_ray: f64,
}

impl Report for TraceReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(out, "scene          {}", self.scene);
        let kind = if self.query == "any_hit" { "any hit" } else { "closest hit" };
        say!(out, "rays           {} ({}), {kind}", self.rays, self.source);
        say!(
            out,
            "hits           {} ({:.1}%)",
            self.hits,
            self.hits as f64 / self.rays.max(1) as f64 * 100.0
        );
        say!(out, "threads        {}", self.threads);
        say!(
            out,
            "build          {:.2} ms (load {:.2} ms)",
            self.build_seconds * 1e3,
            self.load_seconds * 1e3
        );
        say!(out, "trace          {:.2} ms, {:.2} Mrays/s", self.trace_seconds * 1e3, self.mrays_per_s);
        let n = self.rays.max(1) as f64;
        say!(
            out,
            "per ray        {:.1} nodes ({:.1} TLAS + {:.1} BLAS), {:.1} leaves, {:.1} triangle tests, {:.2} instance tests",
            self.nodes_per_ray,
            self.tlas_nodes_visited as f64 / n,
            self.blas_nodes_visited as f64 / n,
            self.leaves_per_ray,
            self.triangle_tests_per_ray,
            self.instance_tests_per_ray
        );
        out
    }
}

/// `trace --paths`: curved rays, each pruned segment by segment, with the prune audit.
fn trace_paths(
    args: &TraceArgs,
    loaded: &scene_input::LoadedScene,
    paths: &[text_files::PathLine],
    threads: usize,
    output: Option<OutputFile>,
) -> Result<ExitCode> {
    use accel_core::{PathHit, PathStats};
    use rayon::prelude::*;
    let scene = &loaded.scene;
    let trace = |p: &text_files::PathLine| {
        let mut stats = PathStats::default();
        let hit = scene.trace_path_with_stats(&p.points, p.radius, &mut stats);
        (hit, stats)
    };
    let bar = crate::progress::bar(paths.len() as u64, "tracing");
    let start = std::time::Instant::now();
    let results: Vec<(Option<PathHit>, PathStats)> = if threads == 1 {
        paths
            .iter()
            .map(|p| {
                bar.inc(1);
                trace(p)
            })
            .collect()
    } else {
        let pool = super::thread_pool(threads)?;
        pool.install(|| {
            paths
                .par_iter()
                .map(|p| {
                    bar.inc(1);
                    trace(p)
                })
                .collect()
        })
    };
    let seconds = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let mut stats = PathStats::default();
    for (_, s) in &results {
        stats.accumulate(s);
    }
    let hits: Vec<Option<PathHit>> = results.iter().map(|r| r.0).collect();
    if let Some(output) = output {
        text_files::write_path_hits(output, &hits)?;
    }
    let n = paths.len().max(1) as f64;
    let nodes = stats.tlas.nodes_visited + stats.blas.nodes_visited;
    let report = PathsReport {
        scene: loaded.path.display().to_string(),
        source: args.paths.as_ref().map(|p| p.display().to_string()),
        query: "path",
        paths: paths.len(),
        hits: hits.iter().filter(|h| h.is_some()).count(),
        segments_tested: stats.segments,
        envelope_candidates: stats.envelope_candidates,
        capsule_candidates: stats.capsule_candidates,
        exact_hits: stats.exact_hits,
        load_seconds: loaded.load_seconds,
        build_seconds: loaded.build_seconds(),
        trace_seconds: seconds,
        threads,
        nodes_visited: nodes,
        leaves_visited: stats.tlas.leaves_visited + stats.blas.leaves_visited,
        triangle_tests: stats.blas.primitive_tests,
        nodes_per_path: nodes as f64 / n,
        triangle_tests_per_path: stats.blas.primitive_tests as f64 / n,
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// What tracing curved paths found, and what each pruning stage kept.
#[derive(Serialize)]
struct PathsReport {
    scene: String,
    source: Option<String>,
    query: &'static str,
    paths: usize,
    hits: usize,
    segments_tested: u64,
    envelope_candidates: u64,
    capsule_candidates: u64,
    exact_hits: u64,
    load_seconds: f64,
    build_seconds: f64,
    trace_seconds: f64,
    threads: usize,
    nodes_visited: u64,
    leaves_visited: u64,
    triangle_tests: u64,
    nodes_per_path: f64,
    triangle_tests_per_path: f64,
}

impl Report for PathsReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(out, "scene          {}", self.scene);
        say!(
            out,
            "paths          {} ({} segments tested), {} hit ({:.1}%)",
            self.paths,
            self.segments_tested,
            self.hits,
            self.hits as f64 / self.paths.max(1) as f64 * 100.0
        );
        say!(out, "threads        {}", self.threads);
        say!(out, "trace          {:.2} ms", self.trace_seconds * 1e3);
        say!(
            out,
            "prune audit    envelope kept {} instances, capsule {}, exact hits {}",
            self.envelope_candidates,
            self.capsule_candidates,
            self.exact_hits
        );
        say!(
            out,
            "per path       {:.1} nodes, {:.1} triangle tests",
            self.nodes_per_path,
            self.triangle_tests_per_path
        );
        out
    }
}
