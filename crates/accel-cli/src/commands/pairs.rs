//! `accel query pairs`: the pairs of entities whose boxes overlap — a scene's instances,
//! an entity file's boxes, or instances across two scenes — and with `--exact` the
//! instance pairs whose triangles intersect.

use crate::budget::Budget;
use crate::cli::PairsArgs;
use crate::failure::Result;
use crate::output::{OutputFile, Report, emit, say};
use crate::{scene_input, text_files};
use accel_core::{EntityTlas, QueryStats, Scene, SceneStats};
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// Bytes an entity takes: its box, its TLAS nodes and slot.
const BYTES_PER_ENTITY: u64 = 160;

/// Bytes a pair takes until it is written.
const BYTES_PER_PAIR: u64 = 8;

pub fn run(args: &PairsArgs, budget: &mut Budget) -> Result<ExitCode> {
    let inputs: Vec<&std::path::Path> =
        [&args.scene, &args.entities, &args.between].into_iter().flatten().map(|p| p.as_path()).collect();
    // Opened first, so an unwritable output fails before any work.
    let output = args.out.as_deref().map(|p| OutputFile::create(p, &inputs)).transpose()?;
    let mut files_read = Vec::new();
    let (source, first) = match &args.entities {
        Some(path) => {
            let boxes = text_files::read_boxes(path, budget)?;
            budget.spend("the entities", boxes.len(), BYTES_PER_ENTITY)?;
            (path.display().to_string(), Entities::Boxes(EntityTlas::build(&boxes, &args.build.params())?))
        }
        None => {
            let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
            files_read.extend(loaded.data.files_read.iter().cloned());
            (loaded.path.display().to_string(), Entities::Scene(Box::new(loaded.scene)))
        }
    };
    let second = match &args.between {
        Some(path) => {
            let loaded = scene_input::load(Some(path), &args.build, budget)?;
            files_read.extend(loaded.data.files_read.iter().cloned());
            Some((loaded.path.display().to_string(), loaded.scene))
        }
        None => None,
    };
    if let Some(output) = &output {
        output.check_not_among(&files_read)?;
    }
    let start = Instant::now();
    let mut tlas_stats = QueryStats::default();
    let mut scene_stats: SceneStats = SceneStats::default();
    // Counted first, so that the answer is charged to the budget before it is held.
    let walk = |f: &mut dyn FnMut(u32, u32), tlas_stats: &mut QueryStats, scene_stats: &mut SceneStats| match (
        &first, &second, args.exact,
    ) {
        (Entities::Boxes(tlas), _, _) => tlas.for_each_pair_with_stats(f, tlas_stats),
        (Entities::Scene(scene), None, false) => {
            scene.for_each_instance_pair_with_stats(|a, b| f(a.0, b.0), tlas_stats)
        }
        (Entities::Scene(scene), Some((_, other)), false) => {
            scene.for_each_instance_pair_between_with_stats(other, |a, b| f(a.0, b.0), tlas_stats)
        }
        (Entities::Scene(scene), None, true) => {
            scene.for_each_intersecting_pair_with_stats(|a, b| f(a.instance.0, b.instance.0), scene_stats)
        }
        (Entities::Scene(scene), Some((_, other)), true) => scene
            .for_each_intersecting_pair_between_with_stats(
                other,
                |a, b| f(a.instance.0, b.instance.0),
                scene_stats,
            ),
    };
    let mut found = 0usize;
    walk(&mut |_, _| found += 1, &mut tlas_stats, &mut scene_stats);
    budget.spend("the pairs", found, BYTES_PER_PAIR)?;
    let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(found);
    let (mut tlas_again, mut scene_again) = (QueryStats::default(), SceneStats::default());
    walk(&mut |a, b| pairs.push((a, b)), &mut tlas_again, &mut scene_again);
    pairs.sort_unstable();
    // With --exact every intersecting triangle pair names its instances: one line each.
    pairs.dedup();
    let seconds = start.elapsed().as_secs_f64();
    let entities = match &first {
        Entities::Boxes(tlas) => tlas.len(),
        Entities::Scene(scene) => scene.instances().len(),
    };
    if let Some(output) = output {
        text_files::write_pairs(output, &pairs)?;
    }
    let (nodes, tests) = if args.exact {
        (scene_stats.nodes_visited(), scene_stats.tlas.primitive_tests + scene_stats.blas.primitive_tests)
    } else {
        (tlas_stats.nodes_visited, tlas_stats.primitive_tests)
    };
    let report = PairsReport {
        entities_source: source,
        entities,
        between: second.as_ref().map(|(path, _)| path.clone()),
        between_entities: second.as_ref().map(|(_, scene)| scene.instances().len()),
        exact: args.exact,
        pairs: pairs.len(),
        seconds,
        node_pairs_visited: nodes,
        pair_tests: tests,
        triangle_pairs: args.exact.then_some(found),
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// What the pairs are found among.
enum Entities {
    Boxes(EntityTlas),
    Scene(Box<Scene>),
}

/// What the pair walk found and cost.
#[derive(Serialize)]
struct PairsReport {
    entities_source: String,
    entities: usize,
    /// The `--between` scene and its instances.
    between: Option<String>,
    between_entities: Option<usize>,
    exact: bool,
    /// Lines of the pair file.
    pairs: usize,
    /// Both walks (counting, then collecting) and the sort.
    seconds: f64,
    node_pairs_visited: u64,
    /// Box pairs (and with --exact, triangle pairs) tested exactly.
    pair_tests: u64,
    /// With --exact: intersecting triangle pairs behind the instance pairs.
    triangle_pairs: Option<usize>,
}

impl Report for PairsReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(out, "entities     {} from {}", self.entities, self.entities_source);
        if let (Some(path), Some(n)) = (&self.between, self.between_entities) {
            say!(out, "between      {n} from {path}");
        }
        let what = if self.exact { "instance pairs whose triangles intersect" } else { "overlapping pairs" };
        say!(out, "pairs        {} {what}", self.pairs);
        if let Some(t) = self.triangle_pairs {
            say!(out, "triangles    {t} intersecting triangle pairs");
        }
        say!(
            out,
            "walk         {:.3} ms, {} node pairs, {} pair tests",
            self.seconds * 1e3,
            self.node_pairs_visited,
            self.pair_tests
        );
        out
    }
}
