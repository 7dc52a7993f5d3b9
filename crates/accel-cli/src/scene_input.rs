//! Loading the scene a command works on (a file, or the bundled demo scene) and building
//! its acceleration structures, timing each part.

use crate::budget::Budget;
use crate::cli::BuildOptions;
use crate::failure::{Failure, Result};
use accel_core::{BuildParams, Intersector, Scene, SceneBuilder};
use accel_import::SceneData;
use std::path::{Path, PathBuf};
use std::time::Instant;

use accel_import::DEMO_NAME;

/// A loaded and built scene with its timings.
pub struct LoadedScene {
    /// The file it came from (or [`DEMO_NAME`]).
    pub path: PathBuf,
    pub data: SceneData,
    pub scene: Scene,
    pub load_seconds: f64,
    /// Build time of each mesh's BLAS, by mesh id (zeros for a saved scene).
    pub blas_seconds: Vec<f64>,
    pub tlas_seconds: f64,
    /// What the BVHs were built with: the flags', or a saved scene's own.
    pub params: BuildParams,
    pub intersector: Intersector,
    /// Loaded from a file saved by `accel build` (then `load_seconds` is its map and
    /// check, and nothing was built).
    pub saved: bool,
}

impl LoadedScene {
    /// Seconds spent building all BLASes and the TLAS.
    pub fn build_seconds(&self) -> f64 {
        self.blas_seconds.iter().sum::<f64>() + self.tlas_seconds
    }
}

/// Bytes a triangle of a built scene takes beyond its mesh data: its BLAS (nodes, wide
/// nodes, packets, a copy of the triangle) with room for the build's scratch arrays.
pub const BLAS_BYTES_PER_TRIANGLE: u64 = 400;

/// Bytes an instance of a built scene takes: its placement (two transforms, bounds), its
/// TLAS share, and the per-instance lists commands make (boxes, motions, JSON rows).
const BYTES_PER_INSTANCE: u64 = 600;

/// Loads `path` (or the demo scene) without building anything, within the budget, and
/// charges the geometry kept.
pub fn load_data(path: Option<&Path>, budget: &mut Budget) -> Result<(PathBuf, SceneData, f64)> {
    let spinner = crate::progress::spinner("loading");
    let start = Instant::now();
    let (path, data) = match path {
        Some(p) => (p.to_owned(), accel_import::load_with(p, &budget.import_limits())?),
        None => (PathBuf::from(DEMO_NAME), accel_import::load_demo()?),
    };
    spinner.finish_and_clear();
    for w in &data.warnings {
        crate::output::note(&format!("accel: {}: warning: {w}", path.display()));
    }
    budget.spend("the scene's meshes", 1, data.geometry_bytes())?;
    budget.spend("the scene's instances", data.instances.len(), BYTES_PER_INSTANCE)?;
    Ok((path, data, start.elapsed().as_secs_f64()))
}

/// The scene builder the build flags ask for.
fn scene_builder(options: &BuildOptions) -> Result<SceneBuilder> {
    let params = options.params();
    params.check().map_err(Failure::input)?;
    Ok(SceneBuilder::new(params).with_intersector(options.intersector()).with_baking(!options.instanced))
}

/// Builds the scene of `data` (loaded from `path`) as the flags ask: one BLAS per mesh,
/// each one's seconds handed to `mesh_built`, then the TLAS, whose seconds are returned
/// with the scene.
pub fn build_scene(
    path: &Path,
    data: &SceneData,
    options: &BuildOptions,
    mut mesh_built: impl FnMut(f64),
) -> Result<(Scene, f64)> {
    let mut builder = scene_builder(options)?;
    for mesh in &data.meshes {
        let start = Instant::now();
        builder.add_mesh(&mesh.vertices, &mesh.indices).map_err(|e| Failure::in_file(path, e))?;
        mesh_built(start.elapsed().as_secs_f64());
    }
    for instance in &data.instances {
        builder
            .add_instance(instance.mesh, instance.world_from_object)
            .map_err(|e| Failure::in_file(path, e))?;
    }
    let start = Instant::now();
    let scene = builder.build().map_err(|e| Failure::in_file(path, e))?;
    Ok((scene, start.elapsed().as_secs_f64()))
}

/// Loads and builds: one BLAS per mesh (timed one by one), then the TLAS; or loads a
/// scene saved by `accel build`, built already.
pub fn load(path: Option<&Path>, options: &BuildOptions, budget: &mut Budget) -> Result<LoadedScene> {
    if let Some(p) = path
        && crate::saved::is_saved(p)?
    {
        return crate::saved::load(p, options, budget);
    }
    let (path, data, load_seconds) = load_data(path, budget)?;
    budget.spend("the scene's BVHs", data.mesh_triangle_count(), BLAS_BYTES_PER_TRIANGLE)?;
    let bar = crate::progress::bar(data.meshes.len() as u64, "building");
    let mut blas_seconds = Vec::with_capacity(data.meshes.len());
    let (scene, tlas_seconds) = build_scene(&path, &data, options, |seconds| {
        blas_seconds.push(seconds);
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    Ok(LoadedScene {
        path,
        data,
        scene,
        load_seconds,
        blas_seconds,
        tlas_seconds,
        params: options.params(),
        intersector: options.intersector(),
        saved: false,
    })
}
