//! `accel build`: a scene's BVHs built once and saved, for every command to load without
//! building.

use crate::budget::Budget;
use crate::cli::BuildArgs;
use crate::failure::{Failure, Result};
use crate::output::{OutputFile, Report, emit};
use crate::scene_input;
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

pub fn run(args: &BuildArgs, budget: &mut Budget) -> Result<ExitCode> {
    // Opened first: an unwritable output (or the scene itself) fails before the build.
    let inputs: Vec<&std::path::Path> = args.scene.iter().map(|p| p.as_path()).collect();
    let mut output = OutputFile::create(&args.output, &inputs)?;
    let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
    output.check_not_among(&loaded.data.files_read)?;
    let start = Instant::now();
    let names = crate::saved::names_of(&loaded.data);
    loaded
        .scene
        .write_to(output.writer(), &names)
        .map_err(|e| Failure::in_file(output.path(), format!("cannot write: {e}")))?;
    let path = output.path().to_owned();
    output.commit()?;
    let save_seconds = start.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&path).map_err(|e| Failure::in_file(&path, e))?.len();
    let scene = &loaded.scene;
    let unique: usize = scene.meshes().iter().map(|m| m.triangle_count()).sum();
    let report = BuildReport {
        scene: loaded.path.display().to_string(),
        output: path.display().to_string(),
        meshes: scene.meshes().len(),
        instances: scene.instances().len(),
        triangles: scene.instanced_triangle_count(),
        unique_triangles: unique,
        baked_instances: scene.baked_instances(),
        file_bytes: bytes,
        bytes_per_triangle: bytes as f64 / unique.max(1) as f64,
        build_seconds: loaded.build_seconds(),
        save_seconds,
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

#[derive(Serialize)]
struct BuildReport {
    scene: String,
    output: String,
    meshes: usize,
    instances: usize,
    /// Triangles in the scene: each instance counts its mesh's.
    triangles: usize,
    /// Triangles over all meshes, each once.
    unique_triangles: usize,
    baked_instances: usize,
    file_bytes: u64,
    /// The file's bytes over the unique triangles.
    bytes_per_triangle: f64,
    build_seconds: f64,
    save_seconds: f64,
}

impl Report for BuildReport {
    fn text(&self) -> String {
        format!(
            "{}: {} meshes, {} instances ({} merged for rays), {} triangles\n\
             wrote {}: {:.2} MB, {:.1} bytes per triangle; built in {:.1} ms, saved in {:.1} ms\n",
            self.scene,
            self.meshes,
            self.instances,
            self.baked_instances,
            self.triangles,
            self.output,
            self.file_bytes as f64 / 1e6,
            self.bytes_per_triangle,
            self.build_seconds * 1e3,
            self.save_seconds * 1e3,
        )
    }
}
