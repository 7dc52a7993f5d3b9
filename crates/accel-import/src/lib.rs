//! # accel-import
//!
//! Loads OBJ and glTF files into [`SceneData`] — meshes as indexed triangles and instances
//! as mesh + transform — ready to become an [`accel_core::Scene`].
//!
//! - **OBJ** (`.obj`, or gzipped `.obj.gz`) through `tobj`: polygons fan-triangulated, each
//!   object/group one mesh with one instance at the identity, materials ignored (a
//!   missing `.mtl` is no error), points and lines skipped.
//! - **glTF** (`.gltf` with external or base64-embedded buffers, `.glb`) through `gltf`:
//!   the default scene (else the first), the node hierarchy walked depth-first with matrix
//!   and TRS transforms accumulated, one mesh per glTF mesh (all its triangle primitives:
//!   lists, strips and fans, indexed or not), one instance per node with a mesh. Points and
//!   lines are skipped with a warning that says how many. Images are never read.
//!
//! Loading never panics: malformed files give an [`ImportError`] naming the file, and any
//! panic inside the third-party parsers is caught and reported as one.
//!
//! ```no_run
//! let data = accel_import::load("scene.glb".as_ref())?;
//! let scene = data.build_scene(&accel_core::BuildParams::sah())?;
//! println!("{} instances, {} triangles", scene.instances().len(), scene.instanced_triangle_count());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod buffers;
mod error;
mod gltf_scene;
mod guard;
mod obj;

pub use error::ImportError;

use accel_core::{Affine3A, BuildError, BuildParams, Intersector, Mat4, Scene, SceneBuilder, Vec3};
use std::path::Path;

/// One mesh: indexed triangles in object space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshData {
    /// The mesh's name in the file (may be empty).
    pub name: String,
    /// Vertex positions.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex index triples, every index checked against `vertices`.
    pub indices: Vec<[u32; 3]>,
}

/// One placement of a mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceData {
    /// Index into [`SceneData::meshes`].
    pub mesh: u32,
    /// Object to world transform (the product of the node's ancestors' transforms).
    pub world_from_object: Mat4,
    /// The node's (or OBJ object's) name.
    pub name: String,
}

/// What a file holds: meshes in file order, instances in walk order, and warnings about
/// what was skipped.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneData {
    /// Meshes; mesh ids are indices here, in file order.
    pub meshes: Vec<MeshData>,
    /// Instances; instance ids are indices here.
    pub instances: Vec<InstanceData>,
    /// Human-readable notes on skipped content (points, lines, unsupported primitives).
    pub warnings: Vec<String>,
}

impl SceneData {
    /// Triangles over all meshes, each mesh counted once.
    pub fn mesh_triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len()).sum()
    }

    /// Triangles in the scene: each instance counts its mesh's triangles.
    pub fn instanced_triangle_count(&self) -> usize {
        self.instances.iter().filter_map(|i| self.meshes.get(i.mesh as usize)).map(|m| m.indices.len()).sum()
    }

    /// Builds the scene: one BLAS per mesh (built once), the TLAS over the instances.
    pub fn build_scene(&self, params: &BuildParams) -> Result<Scene, BuildError> {
        self.build_scene_with(params, params, Intersector::default())
    }

    /// [`Self::build_scene`] with separate TLAS parameters and a chosen triangle test.
    pub fn build_scene_with(
        &self,
        blas_params: &BuildParams,
        tlas_params: &BuildParams,
        intersector: Intersector,
    ) -> Result<Scene, BuildError> {
        let mut builder =
            SceneBuilder::new(*blas_params).with_tlas_params(*tlas_params).with_intersector(intersector);
        for mesh in &self.meshes {
            builder.add_mesh(&mesh.vertices, &mesh.indices)?;
        }
        for instance in &self.instances {
            builder.add_instance(instance.mesh, Affine3A::from_mat4(instance.world_from_object))?;
        }
        builder.build()
    }
}

/// The file kinds [`load`] understands, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Wavefront OBJ.
    Obj,
    /// Gzipped Wavefront OBJ (`.obj.gz`).
    ObjGz,
    /// glTF 2.0, JSON (`.gltf`) or binary (`.glb`).
    Gltf,
}

impl Format {
    /// The format of `path`, from its extension (case-insensitive).
    pub fn of(path: &Path) -> Option<Format> {
        let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
        if name.ends_with(".obj.gz") {
            Some(Format::ObjGz)
        } else if name.ends_with(".obj") {
            Some(Format::Obj)
        } else if name.ends_with(".gltf") || name.ends_with(".glb") {
            Some(Format::Gltf)
        } else {
            None
        }
    }
}

/// Loads an OBJ, `.obj.gz`, glTF or GLB file.
pub fn load(path: &Path) -> Result<SceneData, ImportError> {
    let format = Format::of(path).ok_or_else(|| ImportError::UnknownExtension { path: path.to_owned() })?;
    let bytes = std::fs::read(path).map_err(|source| ImportError::Io { path: path.to_owned(), source })?;
    load_bytes(path, &bytes, format)
}

/// Loads from bytes already in memory; `path` names the file in errors and anchors
/// relative references (a glTF's external buffers).
pub fn load_bytes(path: &Path, bytes: &[u8], format: Format) -> Result<SceneData, ImportError> {
    let result = guard::catch(|| match format {
        Format::Obj => obj::load(path, bytes),
        Format::ObjGz => obj::load_gz(path, bytes),
        Format::Gltf => gltf_scene::load(path, bytes),
    });
    match result {
        Ok(loaded) => loaded,
        Err(message) => Err(ImportError::Panicked { path: path.to_owned(), message }),
    }
}
