//! `accel query nearest`: the nearest point of a scene's surface, in world space, to each
//! point of a file.

use crate::budget::Budget;
use crate::cli::NearestArgs;
use crate::failure::Result;
use crate::output::{OutputFile, Report, emit, say};
use crate::{scene_input, text_files};
use accel_core::{SceneClosestPoint, SceneStats};
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// Bytes an answer takes until it is written.
const BYTES_PER_ANSWER: u64 = 32;

pub fn run(args: &NearestArgs, budget: &mut Budget) -> Result<ExitCode> {
    let inputs: Vec<&std::path::Path> =
        [args.scene.as_deref(), Some(args.points.as_path())].into_iter().flatten().collect();
    // Opened first, so an unwritable output fails before any work.
    let output = args.out.as_deref().map(|p| OutputFile::create(p, &inputs)).transpose()?;
    let points = text_files::read_points(&args.points, budget)?;
    let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
    if let Some(output) = &output {
        output.check_not_among(&loaded.data.files_read)?;
    }
    budget.spend("the answers", points.len(), BYTES_PER_ANSWER)?;
    let mut stats: SceneStats = SceneStats::default();
    let start = Instant::now();
    let answers: Vec<Option<SceneClosestPoint>> = points
        .iter()
        .map(|&p| loaded.scene.closest_point_with_stats(p, args.max_distance, &mut stats))
        .collect();
    let seconds = start.elapsed().as_secs_f64();
    if let Some(output) = output {
        text_files::write_nearest(output, &answers)?;
    }
    let found: Vec<f64> = answers.iter().flatten().map(|a| a.closest.distance as f64).collect();
    let n = points.len().max(1) as f64;
    let report = NearestReport {
        scene: loaded.path.display().to_string(),
        points: points.len(),
        found: found.len(),
        max_distance: args.max_distance.is_finite().then_some(args.max_distance),
        mean_distance: if found.is_empty() { 0.0 } else { found.iter().sum::<f64>() / found.len() as f64 },
        build_seconds: loaded.blas_seconds.iter().sum::<f64>() + loaded.tlas_seconds,
        seconds,
        nodes_per_query: stats.nodes_visited() as f64 / n,
        instances_per_query: stats.tlas.candidates as f64 / n,
        triangle_tests_per_query: stats.blas.primitive_tests as f64 / n,
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// What the nearest-point queries found and cost.
#[derive(Serialize)]
struct NearestReport {
    scene: String,
    points: usize,
    /// Points with a surface point within the limit.
    found: usize,
    /// The limit, when one was given.
    max_distance: Option<f32>,
    mean_distance: f64,
    build_seconds: f64,
    /// Time in the queries alone.
    seconds: f64,
    nodes_per_query: f64,
    /// Instances whose BLAS was walked.
    instances_per_query: f64,
    triangle_tests_per_query: f64,
}

impl Report for NearestReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(out, "scene        {}", self.scene);
        let limit = self.max_distance.map_or(String::new(), |d| format!(" within {d}"));
        say!(out, "points       {}, {} with a surface point{limit}", self.points, self.found);
        say!(out, "distance     {:.6} mean", self.mean_distance);
        say!(out, "build        {:.3} ms", self.build_seconds * 1e3);
        say!(
            out,
            "queries      {:.3} ms, {:.1} nodes, {:.1} instances and {:.1} triangle tests per point",
            self.seconds * 1e3,
            self.nodes_per_query,
            self.instances_per_query,
            self.triangle_tests_per_query
        );
        out
    }
}
