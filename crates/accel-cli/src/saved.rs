//! Scenes saved by `accel build`: told apart from scene files by their first bytes,
//! loaded without building, with the names of their meshes and instances kept beside
//! the BVHs (as the file's user data).

use crate::budget::Budget;
use crate::cli::BuildOptions;
use crate::failure::{Failure, Result};
use crate::scene_input::LoadedScene;
use accel_core::{Scene, Triangle, Vec3};
use accel_import::{InstanceData, MeshData, SceneData};
use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What every saved BVH file starts with.
const MAGIC: &[u8; 8] = b"ACCELBVH";

/// Bytes a triangle of a loaded scene takes in the mesh data made back from its BLASes
/// (three corners and an index triple).
const DATA_BYTES_PER_TRIANGLE: u64 = 48;

/// The names the file's user data holds, by mesh and instance id.
#[derive(Serialize, Deserialize, Default)]
struct Names {
    meshes: Vec<String>,
    instances: Vec<String>,
}

/// Whether `path` is a saved BVH file (a regular file that starts with the format's
/// magic bytes). Anything else is left to the scene loader, which refuses folders and
/// devices without opening them.
pub fn is_saved(path: &Path) -> Result<bool> {
    match std::fs::metadata(path) {
        Ok(meta) if meta.is_file() => {}
        _ => return Ok(false),
    }
    let mut first = [0u8; 8];
    let mut file = std::fs::File::open(path).map_err(|e| Failure::in_file(path, e))?;
    let mut got = 0;
    while got < first.len() {
        match file.read(&mut first[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(Failure::in_file(path, e)),
        }
    }
    Ok(got == first.len() && &first == MAGIC)
}

/// The user data `accel build` saves beside a scene: the names in `data`.
pub fn names_of(data: &SceneData) -> Vec<u8> {
    let names = Names {
        meshes: data.meshes.iter().map(|m| m.name.clone()).collect(),
        instances: data.instances.iter().map(|i| i.name.clone()).collect(),
    };
    serde_json::to_vec(&names).unwrap_or_default()
}

/// Loads a saved scene: mapped and checked by accel-core, its mesh data made back from
/// the BLASes' triangles (in input order, one corner triple each; a triangle the build
/// left out, whose corners the BLAS does not keep, comes back as three corners at the
/// origin: no area, so it is left out again wherever it goes).
pub fn load(path: &Path, options: &BuildOptions, budget: &mut Budget) -> Result<LoadedScene> {
    if !options.is_default() {
        return Err(Failure::in_file(
            path,
            "is a saved BVH file, loaded as it was built: build flags (--builder, --leaf-size, --bins, \
             --watertight, --moller-trumbore, --instanced) do not apply to it",
        ));
    }
    let meta = std::fs::metadata(path).map_err(|e| Failure::in_file(path, e))?;
    budget.spend("the saved scene file", 1, meta.len())?;
    let start = Instant::now();
    let (scene, user_data) = Scene::load_with(path).map_err(|e| Failure::in_file(path, e))?;
    let load_seconds = start.elapsed().as_secs_f64();
    let names: Names = if user_data.is_empty() {
        Names::default()
    } else {
        serde_json::from_slice(&user_data).unwrap_or_else(|e| {
            crate::output::note(&format!(
                "accel: {}: warning: names unreadable ({e}); ids stand in",
                path.display()
            ));
            Names::default()
        })
    };
    let triangles: usize = scene.meshes().iter().map(|m| m.triangle_count()).sum();
    budget.spend("the saved scene's triangles", triangles, DATA_BYTES_PER_TRIANGLE)?;
    let data = scene_data(&scene, &names, path);
    let params = *scene.tlas().bvh().params();
    let intersector = scene.meshes().first().map_or_else(Default::default, |m| m.intersector());
    Ok(LoadedScene {
        path: path.to_owned(),
        data,
        blas_seconds: vec![0.0; scene.meshes().len()],
        tlas_seconds: 0.0,
        scene,
        load_seconds,
        params,
        intersector,
        saved: true,
    })
}

/// The mesh data of a loaded scene, as a scene file would give it.
fn scene_data(scene: &Scene, names: &Names, path: &Path) -> SceneData {
    let left_out = Triangle::new(Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
    let meshes = scene
        .meshes()
        .iter()
        .enumerate()
        .map(|(k, blas)| {
            let n = blas.triangle_count() as u32;
            let vertices = (0..n)
                .flat_map(|t| {
                    let tri = blas.triangle(t).unwrap_or(left_out);
                    [tri.v0, tri.v1, tri.v2]
                })
                .collect();
            MeshData {
                name: names.meshes.get(k).cloned().unwrap_or_default(),
                vertices,
                indices: (0..n).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect(),
            }
        })
        .collect();
    let instances = scene
        .instances()
        .iter()
        .enumerate()
        .map(|(k, i)| InstanceData {
            mesh: i.mesh,
            world_from_object: i.world_from_object,
            name: names.instances.get(k).cloned().unwrap_or_default(),
        })
        .collect();
    let files_read: Vec<PathBuf> = std::fs::canonicalize(path).into_iter().collect();
    SceneData { meshes, instances, warnings: Vec::new(), files_read }
}
