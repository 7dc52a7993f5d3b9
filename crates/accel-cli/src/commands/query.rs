//! `accel query`: point and box queries on a TLAS over entity boxes.

use super::print_json;
use crate::cli::QueryArgs;
use crate::failure::{Failure, Result};
use crate::{scene_input, text_files};
use accel_core::{Aabb3, EntityTlas, QueryStats};
use serde_json::json;
use std::process::ExitCode;
use std::time::Instant;

pub fn run(args: &QueryArgs) -> Result<ExitCode> {
    let queries: Vec<Aabb3> = match (&args.aabbs, &args.points) {
        (Some(path), _) => text_files::read_boxes(path)?,
        (None, Some(path)) => text_files::read_points(path)?.into_iter().map(|p| Aabb3::new(p, p)).collect(),
        (None, None) => return Err(Failure::input("give --aabbs FILE or --points FILE")),
    };
    let (source, entities) = match &args.entities {
        Some(path) => (path.display().to_string(), text_files::read_boxes(path)?),
        None => {
            let loaded = scene_input::load(args.scene.as_deref(), &args.build)?;
            let boxes = loaded.scene.instances().iter().map(|i| i.world_bounds).collect();
            (loaded.path.display().to_string(), boxes)
        }
    };
    let params = args.build.params();
    let start = Instant::now();
    let tlas = EntityTlas::build(&entities, &params)?;
    let build_seconds = start.elapsed().as_secs_f64();
    // Room for every entity: no query can be truncated.
    let mut buffer = vec![0u32; entities.len()];
    let mut stats = QueryStats::default();
    let mut results: Vec<Vec<u32>> = Vec::with_capacity(queries.len());
    let mut query_seconds = 0.0;
    for q in &queries {
        let start = Instant::now();
        let r = tlas.query_aabb_with_stats(*q, &mut buffer, &mut stats);
        query_seconds += start.elapsed().as_secs_f64();
        debug_assert!(!r.truncated);
        let mut ids = buffer[..r.count].to_vec();
        ids.sort_unstable();
        results.push(ids);
    }
    if let Some(out) = &args.out {
        text_files::write_results(out, &results)?;
    }
    let candidates: usize = results.iter().map(Vec::len).sum();
    let kind = if args.aabbs.is_some() { "aabb" } else { "point" };
    let n = queries.len().max(1) as f64;
    if args.common.json {
        print_json(&json!({
            "entities_source": source,
            "entities": entities.len(),
            "kind": kind,
            "queries": queries.len(),
            "candidates": candidates,
            "build_seconds": build_seconds,
            "seconds": query_seconds,
            "nodes_visited": stats.nodes_visited,
            "leaves_visited": stats.leaves_visited,
            "box_tests": stats.primitive_tests,
            "candidates_per_query": candidates as f64 / n,
            "nodes_per_query": stats.nodes_visited as f64 / n,
        }));
        return Ok(ExitCode::SUCCESS);
    }
    println!("entities     {} from {source}", entities.len());
    println!(
        "queries      {} {kind} queries, {candidates} candidates ({:.2} per query)",
        queries.len(),
        candidates as f64 / n
    );
    println!("build        {:.3} ms", build_seconds * 1e3);
    println!(
        "queries      {:.3} ms, {:.1} nodes and {:.1} box tests per query",
        query_seconds * 1e3,
        stats.nodes_visited as f64 / n,
        stats.primitive_tests as f64 / n
    );
    Ok(ExitCode::SUCCESS)
}
