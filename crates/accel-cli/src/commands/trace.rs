//! `accel trace`: rays from a file, the camera, or random; hits and traversal work.

use super::{print_json, thread_count, trace_rays};
use crate::camera::{Camera, random_rays};
use crate::cli::TraceArgs;
use crate::failure::{Failure, Result};
use crate::scene_input;
use crate::text_files::{self, HitLine};
use serde_json::json;
use std::process::ExitCode;

pub fn run(args: &TraceArgs) -> Result<ExitCode> {
    let threads = thread_count(args.threads)?;
    // Read the ray file before the (slower) scene, so a bad line fails fast.
    let file_rays = args.rays.as_deref().map(text_files::read_rays).transpose()?;
    if let Some(paths) = &args.paths {
        let lines = text_files::read_paths(paths)?;
        let loaded = scene_input::load(args.scene.as_deref(), &args.build)?;
        return trace_paths(args, &loaded, &lines, threads);
    }
    let loaded = scene_input::load(args.scene.as_deref(), &args.build)?;
    let scene = &loaded.scene;
    let (rays, source) = match (file_rays, &args.camera, args.random) {
        (Some(rays), _, _) => (rays, args.rays.as_ref().map(|p| p.display().to_string()).unwrap_or_default()),
        (None, Some(wh), _) => {
            let (w, h) = (wh[0], wh[1]);
            if w == 0 || h == 0 {
                return Err(Failure::input("--camera needs a width and height of at least 1"));
            }
            (Camera::framing(&scene.bounds()).rays(w, h), format!("camera {w}x{h}"))
        }
        (None, None, Some(n)) => {
            (random_rays(&scene.bounds(), n, args.seed), format!("random {n} seed {}", args.seed))
        }
        (None, None, None) => {
            return Err(Failure::input("give --rays FILE, --camera W H, --random N or --paths FILE"));
        }
    };
    let traced = trace_rays(scene, &rays, args.any_hit, threads)?;
    if let Some(out) = &args.hits {
        let lines: Vec<HitLine> = traced
            .hits
            .iter()
            .map(|h| match h {
                Some(h) => {
                    HitLine::Hit { t: h.t, instance: h.instance, triangle: h.triangle, u: h.u, v: h.v }
                }
                None => HitLine::Miss,
            })
            .collect();
        text_files::write_hits(out, &lines)?;
    }
    let n = rays.len().max(1) as f64;
    let hits = traced.hits.iter().filter(|h| h.is_some()).count();
    let s = &traced.stats;
    let triangle_tests = s.blas.primitive_tests;
    let mrays = if traced.seconds > 0.0 { rays.len() as f64 / traced.seconds / 1e6 } else { 0.0 };
    if args.common.json {
        print_json(&json!({
            "scene": loaded.path.display().to_string(),
            "source": source,
            "query": if args.any_hit { "any_hit" } else { "closest_hit" },
            "rays": rays.len(),
            "hits": hits,
            "load_seconds": loaded.load_seconds,
            "build_seconds": loaded.build_seconds(),
            "trace_seconds": traced.seconds,
            "mrays_per_s": mrays,
            "threads": threads,
            "nodes_visited": s.nodes_visited(),
            "leaves_visited": s.leaves_visited(),
            "triangle_tests": triangle_tests,
            "instance_tests": s.tlas.primitive_tests,
            "tlas_nodes_visited": s.tlas.nodes_visited,
            "blas_nodes_visited": s.blas.nodes_visited,
            "nodes_per_ray": s.nodes_visited() as f64 / n,
            "leaves_per_ray": s.leaves_visited() as f64 / n,
            "triangle_tests_per_ray": triangle_tests as f64 / n,
            "instance_tests_per_ray": s.tlas.primitive_tests as f64 / n,
        }));
        return Ok(ExitCode::SUCCESS);
    }
    println!("scene          {}", loaded.path.display());
    println!(
        "rays           {} ({source}), {}",
        rays.len(),
        if args.any_hit { "any hit" } else { "closest hit" }
    );
    println!("hits           {hits} ({:.1}%)", hits as f64 / n * 100.0);
    println!("threads        {threads}");
    println!(
        "build          {:.2} ms (load {:.2} ms)",
        loaded.build_seconds() * 1e3,
        loaded.load_seconds * 1e3
    );
    println!("trace          {:.2} ms, {mrays:.2} Mrays/s", traced.seconds * 1e3);
    println!(
        "per ray        {:.1} nodes ({:.1} TLAS + {:.1} BLAS), {:.1} leaves, {:.1} triangle tests, {:.2} instance tests",
        s.nodes_visited() as f64 / n,
        s.tlas.nodes_visited as f64 / n,
        s.blas.nodes_visited as f64 / n,
        s.leaves_visited() as f64 / n,
        triangle_tests as f64 / n,
        s.tlas.primitive_tests as f64 / n
    );
    Ok(ExitCode::SUCCESS)
}

/// `trace --paths`: curved rays, each pruned segment by segment, with the prune audit.
fn trace_paths(
    args: &TraceArgs,
    loaded: &scene_input::LoadedScene,
    paths: &[text_files::PathLine],
    threads: usize,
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
    if let Some(out) = &args.hits {
        text_files::write_path_hits(out, &hits)?;
    }
    let n = paths.len().max(1) as f64;
    let hit_count = hits.iter().filter(|h| h.is_some()).count();
    let nodes = stats.tlas.nodes_visited + stats.blas.nodes_visited;
    if args.common.json {
        print_json(&json!({
            "scene": loaded.path.display().to_string(),
            "source": args.paths.as_ref().map(|p| p.display().to_string()),
            "query": "path",
            "paths": paths.len(),
            "hits": hit_count,
            "segments_tested": stats.segments,
            "envelope_candidates": stats.envelope_candidates,
            "capsule_candidates": stats.capsule_candidates,
            "exact_hits": stats.exact_hits,
            "load_seconds": loaded.load_seconds,
            "build_seconds": loaded.build_seconds(),
            "trace_seconds": seconds,
            "threads": threads,
            "nodes_visited": nodes,
            "leaves_visited": stats.tlas.leaves_visited + stats.blas.leaves_visited,
            "triangle_tests": stats.blas.primitive_tests,
            "nodes_per_path": nodes as f64 / n,
            "triangle_tests_per_path": stats.blas.primitive_tests as f64 / n,
        }));
        return Ok(ExitCode::SUCCESS);
    }
    println!("scene          {}", loaded.path.display());
    println!(
        "paths          {} ({} segments tested), {hit_count} hit ({:.1}%)",
        paths.len(),
        stats.segments,
        hit_count as f64 / n * 100.0
    );
    println!("threads        {threads}");
    println!("trace          {:.2} ms", seconds * 1e3);
    println!(
        "prune audit    envelope kept {} instances, capsule {}, exact hits {}",
        stats.envelope_candidates, stats.capsule_candidates, stats.exact_hits
    );
    println!(
        "per path       {:.1} nodes, {:.1} triangle tests",
        nodes as f64 / n,
        stats.blas.primitive_tests as f64 / n
    );
    Ok(ExitCode::SUCCESS)
}
