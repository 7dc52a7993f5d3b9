//! `accel query`: point and box queries on a TLAS over entity boxes.

use crate::budget::Budget;
use crate::cli::{QueryArgs, QueryKind};
use crate::failure::{Failure, Result};
use crate::output::{OutputFile, Report, emit, say};
use crate::{scene_input, text_files};
use accel_core::{Aabb3, EntityTlas, QueryStats};
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// Bytes an entity takes: its box, its TLAS nodes and slot, its place in the answer buffer.
const BYTES_PER_ENTITY: u64 = 200;

pub fn run(args: &QueryArgs, budget: &mut Budget) -> Result<ExitCode> {
    match &args.kind {
        Some(QueryKind::Nearest(nearest)) => return super::nearest::run(nearest, budget),
        Some(QueryKind::Pairs(pairs)) => return super::pairs::run(pairs, budget),
        None => {}
    }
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
    let params = args.build.params().for_boxes();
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
        let r = tlas.query_with_stats(*q, &mut buffer, &mut stats);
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
    let n = queries.len().max(1) as f64;
    let report = QueryReport {
        entities_source: source,
        entities: entities.len(),
        kind: if args.aabbs.is_some() { "aabb" } else { "point" },
        queries: queries.len(),
        candidates,
        build_seconds,
        seconds: query_seconds,
        nodes_visited: stats.nodes_visited,
        leaves_visited: stats.leaves_visited,
        box_tests: stats.primitive_tests,
        candidates_per_query: candidates as f64 / n,
        nodes_per_query: stats.nodes_visited as f64 / n,
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// What the queries found and cost.
#[derive(Serialize)]
struct QueryReport {
    /// The entity file, or the scene whose instances are the entities.
    entities_source: String,
    entities: usize,
    /// `aabb` or `point`.
    kind: &'static str,
    queries: usize,
    candidates: usize,
    build_seconds: f64,
    /// Time in the queries alone.
    seconds: f64,
    nodes_visited: u64,
    leaves_visited: u64,
    box_tests: u64,
    candidates_per_query: f64,
    nodes_per_query: f64,
}

impl Report for QueryReport {
    fn text(&self) -> String {
        let mut out = String::new();
        let n = self.queries.max(1) as f64;
        say!(out, "entities     {} from {}", self.entities, self.entities_source);
        say!(
            out,
            "queries      {} {} queries, {} candidates ({:.2} per query)",
            self.queries,
            self.kind,
            self.candidates,
            self.candidates_per_query
        );
        say!(out, "build        {:.3} ms", self.build_seconds * 1e3);
        say!(
            out,
            "queries      {:.3} ms, {:.1} nodes and {:.1} box tests per query",
            self.seconds * 1e3,
            self.nodes_per_query,
            self.box_tests as f64 / n
        );
        out
    }
}
