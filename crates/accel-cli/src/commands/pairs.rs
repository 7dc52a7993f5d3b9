//! `accel query pairs`: the pairs of entities whose boxes overlap — a scene's instances,
//! an entity file's boxes, or instances across two scenes — and with `--exact` the
//! instance pairs whose triangles intersect.

use crate::budget::Budget;
use crate::cli::PairsArgs;
use crate::failure::Result;
use crate::output::{OutputFile, Report, emit, say};
use crate::{scene_input, text_files};
use accel_core::{EntityTlas, InstanceId, QueryStats, Scene};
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
            (
                path.display().to_string(),
                Entities::Boxes(EntityTlas::build(&boxes, &args.build.params().for_boxes())?),
            )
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
    // The pairs by bounds (the TLAS walk), counted first so that the answer is charged to
    // the budget before it is held.
    let walk = |f: &mut dyn FnMut(u32, u32), stats: &mut QueryStats| match (&first, &second) {
        (Entities::Boxes(tlas), _) => tlas.for_each_pair_with_stats(f, stats),
        (Entities::Scene(scene), None) => scene.for_each_instance_pair_with_stats(|a, b| f(a.0, b.0), stats),
        (Entities::Scene(scene), Some((_, other))) => {
            scene.for_each_instance_pair_between_with_stats(other, |a, b| f(a.0, b.0), stats)
        }
    };
    let mut tlas_stats = QueryStats::default();
    let mut found = 0usize;
    walk(&mut |_, _| found += 1, &mut tlas_stats);
    budget.spend("the pairs", found, BYTES_PER_PAIR)?;
    let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(found);
    walk(&mut |a, b| pairs.push((a, b)), &mut QueryStats::default());
    // With --exact, an instance pair stays when one pair of its triangles intersects: the
    // walk of its two meshes stops at the first.
    let mut blas_stats = QueryStats::default();
    if let (true, Entities::Scene(scene)) = (args.exact, &first) {
        let other = second.as_ref().map_or(&**scene, |(_, other)| other);
        pairs.retain(|&(a, b)| triangles_meet(scene, a, other, b, &mut blas_stats));
    }
    pairs.sort_unstable();
    let seconds = start.elapsed().as_secs_f64();
    let entities = match &first {
        Entities::Boxes(tlas) => tlas.len(),
        Entities::Scene(scene) => scene.instances().len(),
    };
    if let Some(output) = output {
        text_files::write_pairs(output, &pairs)?;
    }
    let nodes = tlas_stats.nodes_visited + blas_stats.nodes_visited;
    let tests = tlas_stats.primitive_tests + blas_stats.primitive_tests;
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
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// Whether a triangle of instance `a` of `first` and one of instance `b` of `second`
/// intersect (stopping at the first such pair).
fn triangles_meet(first: &Scene, a: u32, second: &Scene, b: u32, stats: &mut QueryStats) -> bool {
    let (Some(ia), Some(ib)) = (first.instance(InstanceId(a)), second.instance(InstanceId(b))) else {
        return false;
    };
    let (Some(ma), Some(mb)) = (first.mesh(ia.mesh), second.mesh(ib.mesh)) else { return false };
    let mut one = [(0, 0)];
    ma.intersecting_pairs_with_stats(mb, &ia.object_from_instance(ib), &mut one, stats).count > 0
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
