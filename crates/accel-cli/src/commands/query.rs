//! `accel query`: point and box queries on a TLAS over entity boxes.

use crate::budget::Budget;
use crate::cli::QueryArgs;
use crate::failure::{Failure, Result};
use crate::output::{OutputFile, print, print_json, say};
use crate::{scene_input, text_files};
use accel_core::{Aabb3, EntityTlas, QueryStats};
use serde_json::json;
use std::process::ExitCode;
use std::time::Instant;

/// Bytes an entity takes: its box, its TLAS nodes and slot, its place in the answer buffer.
const BYTES_PER_ENTITY: u64 = 200;

pub fn run(args: &QueryArgs, budget: &mut Budget) -> Result<ExitCode> {
    let inputs: Vec<&std::path::Path> = [&args.scene, &args.entities, &args.aabbs, &args.points]
        .into_iter()
        .flatten()
        .map(|p| p.as_path())
        .collect();
    // Opened first, so an unwritable output fails before any work.
    let output = args.out.as_deref().map(|p| OutputFile::create(p, &inputs)).transpose()?;
    let queries: Vec<Aabb3> = match (&args.aabbs, &args.points) {
        (Some(path), _) => text_files::read_boxes(path, budget)?,
        (None, Some(path)) => {
            text_files::read_points(path, budget)?.into_iter().map(|p| Aabb3::new(p, p)).collect()
        }
        (None, None) => return Err(Failure::input("give --aabbs FILE or --points FILE")),
    };
    let (source, entities) = match &args.entities {
        Some(path) => (path.display().to_string(), text_files::read_boxes(path, budget)?),
        None => {
            let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
            if let Some(output) = &output {
                output.check_not_among(&loaded.data.files_read)?;
            }
            let boxes = loaded.scene.instances().iter().map(|i| i.world_bounds).collect();
            (loaded.path.display().to_string(), boxes)
        }
    };
    let params = args.build.params();
    budget.spend("the entities", entities.len(), BYTES_PER_ENTITY)?;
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
        // Every query may find every entity: the answers are charged as they come.
        budget.spend("the query results", r.count + 6, 4)?;
        let mut ids = buffer[..r.count].to_vec();
        ids.sort_unstable();
        results.push(ids);
    }
    if let Some(output) = output {
        text_files::write_results(output, &results)?;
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
        }))?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = String::new();
    say!(out, "entities     {} from {source}", entities.len());
    say!(
        out,
        "queries      {} {kind} queries, {candidates} candidates ({:.2} per query)",
        queries.len(),
        candidates as f64 / n
    );
    say!(out, "build        {:.3} ms", build_seconds * 1e3);
    say!(
        out,
        "queries      {:.3} ms, {:.1} nodes and {:.1} box tests per query",
        query_seconds * 1e3,
        stats.nodes_visited as f64 / n,
        stats.primitive_tests as f64 / n
    );
    print(&out)?;
    Ok(ExitCode::SUCCESS)
}
