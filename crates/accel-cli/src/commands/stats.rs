//! `accel stats`: the structure report.

use super::{TreeReport, bounds_array};
use crate::budget::Budget;
use crate::cli::StatsArgs;
use crate::failure::Result;
use crate::output::{Report, emit, say};
use crate::scene_input::{self, LoadedScene};
use serde::Serialize;
use std::process::ExitCode;

pub fn run(args: &StatsArgs, budget: &mut Budget) -> Result<ExitCode> {
    let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
    emit(&StatsReport::new(&loaded), args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// The scene, the TLAS, every BLAS and the totals.
#[derive(Serialize)]
struct StatsReport {
    scene: String,
    /// The build strategy, as `BuildStrategy`'s debug form.
    builder: String,
    max_leaf_size: u32,
    intersector: String,
    /// Triangles in the scene: each instance counts its mesh's.
    triangles: usize,
    /// Triangles over all meshes, each once (excluded ones included).
    unique_triangles: usize,
    /// Triangles left out of the BLASes (non-finite, out of range, degenerate).
    excluded_triangles: usize,
    meshes: usize,
    instances: usize,
    bounds: Option<[f32; 6]>,
    load_seconds: f64,
    /// SCENE is a file saved by `accel build`: loaded (`load_seconds`), not built.
    saved_file: bool,
    tlas: TreeReport,
    blas: Vec<BlasReport>,
    baked: BakedReport,
    totals: Totals,
    instances_list: Vec<InstanceRow>,
    /// For the text form: what refines the tree after the top-down build.
    #[serde(skip)]
    refinement: String,
}

/// One BLAS: its tree's figures and the mesh it is built over.
#[derive(Serialize)]
struct BlasReport {
    #[serde(flatten)]
    tree: TreeReport,
    mesh: usize,
    name: String,
    triangles: usize,
    /// Instances that place this mesh.
    instances: usize,
    /// `bytes` over the triangles the BLAS holds (its primitives: excluded ones left out).
    bytes_per_triangle: f64,
}

#[derive(Serialize)]
struct Totals {
    nodes: usize,
    bytes: usize,
    build_seconds: f64,
    blas_builds: usize,
}

/// The instances merged into one BLAS for the ray queries.
#[derive(Serialize)]
struct BakedReport {
    instances: usize,
    /// The merged BLAS's bytes (on top of the meshes' BLASes).
    bytes: usize,
    /// The triangles it holds (`Scene::merged_triangles`).
    triangles: usize,
    /// `bytes` over `triangles` (0 without a merged BLAS).
    bytes_per_triangle: f64,
}

#[derive(Serialize)]
struct InstanceRow {
    id: usize,
    mesh: u32,
    world_bounds: Option<[f32; 6]>,
}

impl StatsReport {
    fn new(loaded: &LoadedScene) -> Self {
        let scene = &loaded.scene;
        let params = loaded.params;
        let mut users = vec![0usize; scene.meshes().len()];
        for i in scene.instances() {
            users[i.mesh.index()] += 1;
        }
        let tlas_stats = scene.tlas().bvh().stats();
        let tlas = TreeReport::new(&tlas_stats, tlas_stats.bytes, loaded.tlas_seconds);
        let blas: Vec<BlasReport> = scene
            .meshes()
            .iter()
            .enumerate()
            .map(|(id, b)| {
                let tree = TreeReport::new(
                    &b.bvh().stats(),
                    b.bytes(),
                    loaded.blas_seconds.get(id).copied().unwrap_or(0.0),
                );
                BlasReport {
                    bytes_per_triangle: per_triangle(tree.bytes, tree.primitives),
                    tree,
                    mesh: id,
                    name: loaded.data.meshes.get(id).map_or("", |m| m.name.as_str()).to_owned(),
                    triangles: b.triangle_count(),
                    instances: users[id],
                }
            })
            .collect();
        let refinement = match (params.reinsertion_passes, params.reinsertion_probe) {
            (0, false) => String::new(),
            (0, true) => ", reinsertion probe".to_owned(),
            (passes, _) => format!(", up to {passes} reinsertion rounds"),
        };
        Self {
            scene: loaded.path.display().to_string(),
            builder: format!("{:?}", params.strategy),
            max_leaf_size: params.max_leaf_size,
            intersector: format!("{:?}", loaded.intersector),
            saved_file: loaded.saved,
            triangles: scene.instanced_triangle_count(),
            unique_triangles: blas.iter().map(|b| b.triangles).sum(),
            excluded_triangles: blas.iter().map(|b| b.tree.excluded).sum(),
            meshes: scene.meshes().len(),
            instances: scene.instances().len(),
            bounds: bounds_array(&scene.bounds()),
            load_seconds: loaded.load_seconds,
            baked: BakedReport {
                instances: scene.baked_instances(),
                bytes: scene.merged_bytes(),
                triangles: scene.merged_triangles(),
                bytes_per_triangle: per_triangle(scene.merged_bytes(), scene.merged_triangles()),
            },
            totals: Totals {
                nodes: tlas.nodes + blas.iter().map(|b| b.tree.nodes).sum::<usize>(),
                bytes: tlas.bytes + blas.iter().map(|b| b.tree.bytes).sum::<usize>() + scene.merged_bytes(),
                build_seconds: loaded.build_seconds(),
                blas_builds: scene.blas_builds(),
            },
            instances_list: scene
                .instances()
                .iter()
                .enumerate()
                .map(|(id, i)| InstanceRow {
                    id,
                    mesh: i.mesh.0,
                    world_bounds: bounds_array(&i.world_bounds),
                })
                .collect(),
            tlas,
            blas,
            refinement,
        }
    }
}

impl Report for StatsReport {
    fn text(&self) -> String {
        let mut out = String::new();
        say!(out, "scene      {}", self.scene);
        say!(
            out,
            "           {} meshes, {} instances, {} triangles ({} unique, {} excluded)",
            self.meshes,
            self.instances,
            self.triangles,
            self.unique_triangles,
            self.excluded_triangles
        );
        if let Some(b) = self.bounds {
            say!(
                out,
                "bounds     ({:.3}, {:.3}, {:.3}) .. ({:.3}, {:.3}, {:.3})",
                b[0],
                b[1],
                b[2],
                b[3],
                b[4],
                b[5]
            );
        }
        say!(
            out,
            "builder    {}, leaves ≤ {}{}, {}\n",
            self.builder,
            self.max_leaf_size,
            self.refinement,
            self.intersector
        );
        say!(
            out,
            "{:<6} {:<14} {:>9} {:>7} {:>8} {:>8} {:>6} {:>6} {:>9} {:>11} {:>6} {:>9}  leaf sizes",
            "level",
            "name",
            "triangles",
            "users",
            "nodes",
            "leaves",
            "depth",
            "mean",
            "SAH cost",
            "bytes",
            "B/tri",
            "build ms"
        );
        let mut row = |level: &str, name: &str, tris: usize, users: &str, t: &TreeReport, per: &str| {
            let hist: Vec<String> = t
                .leaf_size_histogram
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(k, c)| format!("{k}:{c}"))
                .collect();
            say!(
                out,
                "{level:<6} {:<14} {tris:>9} {users:>7} {:>8} {:>8} {:>6} {:>6.1} {:>9.2} {:>11} {per:>6} {:>9.2}  {}",
                truncate(name, 14),
                t.nodes,
                t.leaves,
                t.depth,
                t.mean_leaf_depth,
                t.sah_cost,
                t.bytes,
                t.build_seconds * 1e3,
                hist.join(" ")
            );
        };
        row("TLAS", "instances", self.instances, "-", &self.tlas, "-");
        for b in &self.blas {
            let (name, users, per) = (
                format!("{} {}", b.mesh, b.name),
                b.instances.to_string(),
                format!("{:.1}", b.bytes_per_triangle),
            );
            row("BLAS", &name, b.triangles, &users, &b.tree, &per);
        }
        if self.baked.instances > 0 {
            say!(
                out,
                "\nrays       walk one BLAS merged from {} instances ({} bytes, {:.1} a triangle)",
                self.baked.instances,
                self.baked.bytes,
                self.baked.bytes_per_triangle
            );
        }
        say!(
            out,
            "\ntotal      {} nodes, {} bytes, built in {:.2} ms ({} BLAS builds for {} instances)",
            self.totals.nodes,
            self.totals.bytes,
            self.totals.build_seconds * 1e3,
            self.totals.blas_builds,
            self.instances
        );
        out
    }
}

/// `bytes` over `triangles`; 0 for none.
fn per_triangle(bytes: usize, triangles: usize) -> f64 {
    if triangles == 0 { 0.0 } else { bytes as f64 / triangles as f64 }
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        s.chars().take(n - 1).chain(std::iter::once('…')).collect()
    }
}
