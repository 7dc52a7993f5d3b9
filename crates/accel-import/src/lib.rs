//! # accel-import
//!
//! Loads OBJ and glTF files into [`SceneData`] — meshes as indexed triangles and instances
//! as mesh + transform — ready to become an [`accel_core::Scene`].
//!
//! - **OBJ** (`.obj`, or gzipped `.obj.gz`) read in one pass of its own: polygons
//!   fan-triangulated, each object/group one mesh with one instance at the identity,
//!   materials ignored (a `.mtl` is never opened), points and lines skipped.
//! - **glTF** (`.gltf` with external or base64-embedded buffers, `.glb`) through `gltf`:
//!   the default scene (else the first), the node hierarchy walked depth-first with matrix
//!   and TRS transforms accumulated, one mesh per glTF mesh (all its triangle primitives:
//!   lists, strips and fans, indexed or not), one instance per node with a mesh. Points and
//!   lines are skipped with a warning that says how many. Images are never read.
//!
//! Loading never panics: malformed files give an [`ImportError`] naming the file, and any
//! panic inside the third-party parsers is caught and reported as one.
//!
//! Loading trusts no file:
//! - **A scene reaches only its own folder.** A glTF's buffers come from the GLB chunk,
//!   `data:` URIs, or files inside the glTF's folder (subfolders included); absolute paths,
//!   other schemes, `..` out of the folder (plain or percent-encoded) and symbolic links
//!   out of it are refused ([`ImportError::UriRefused`]). Only regular files are read, so a
//!   FIFO or a device such as `/dev/zero` is an error, not a hang.
//! - **Memory is bounded.** Every size a file declares or implies is checked against
//!   [`Limits::max_bytes`] (default 2 GiB) before it is allocated ([`ImportError::OverLimit`]);
//!   a file named by several buffers is read once.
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
mod input;
mod limits;
mod obj;
mod uri;

pub use error::ImportError;
pub use input::read_input;
pub use limits::{Limits, format_bytes};

use limits::Budget;

use accel_core::{Affine3A, BuildError, BuildParams, Intersector, MeshId, Scene, SceneBuilder, Vec3};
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
    /// The mesh it places: an index into [`SceneData::meshes`], and the id the mesh gets
    /// in the [`Scene`] that [`SceneData::build_scene`] builds.
    pub mesh: MeshId,
    /// Object to world transform (the product of the node's ancestors' transforms), the
    /// type [`SceneBuilder::add_instance`] takes.
    pub world_from_object: Affine3A,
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
    /// Every file the load read besides the scene file itself (a glTF's buffer files),
    /// canonical: what a program writing outputs must not overwrite.
    pub files_read: Vec<std::path::PathBuf>,
}

impl SceneData {
    /// Triangles over all meshes, each mesh counted once.
    pub fn mesh_triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len()).sum()
    }

    /// Triangles in the scene: each instance counts its mesh's triangles.
    pub fn instanced_triangle_count(&self) -> usize {
        self.instances.iter().filter_map(|i| self.meshes.get(i.mesh.index())).map(|m| m.indices.len()).sum()
    }

    /// Builds the scene: one BLAS per mesh (built once), the TLAS over the instances (with
    /// [`BuildParams::for_instances`] of `params`: leaves of one instance, and binned SAH
    /// where `params` asks for spatial splits, which are for triangles).
    pub fn build_scene(&self, params: &BuildParams) -> Result<Scene, BuildError> {
        self.build_scene_with(params, &params.for_instances(), Intersector::default())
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
            builder.add_instance(instance.mesh, instance.world_from_object)?;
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

/// The bundled demo scene (generated by `cargo xtask assets`), embedded so that the
/// command line and the viewer work from anywhere.
const DEMO_SCENE: &[u8] = include_bytes!("../../../assets/demo.glb");

/// The name the demo scene goes by in reports and errors.
pub const DEMO_NAME: &str = "assets/demo.glb";

/// Loads the bundled demo scene (5 meshes, 407 instances, 279 296 triangles).
///
/// ```
/// let demo = accel_import::load_demo()?;
/// assert_eq!(demo.instances.len(), 407);
/// # Ok::<(), accel_import::ImportError>(())
/// ```
pub fn load_demo() -> Result<SceneData, ImportError> {
    load_bytes(Path::new(DEMO_NAME), DEMO_SCENE, Format::Gltf)
}

impl SceneData {
    /// Bytes the meshes' vertices and triangles take in memory.
    pub fn geometry_bytes(&self) -> u64 {
        self.meshes
            .iter()
            .map(|m| (m.vertices.len() * size_of::<Vec3>() + m.indices.len() * size_of::<[u32; 3]>()) as u64)
            .sum()
    }
}

/// Loads an OBJ, `.obj.gz`, glTF or GLB file within the default [`Limits`].
pub fn load(path: &Path) -> Result<SceneData, ImportError> {
    load_with(path, &Limits::default())
}

/// Loads an OBJ, `.obj.gz`, glTF or GLB file within `limits`.
///
/// ```no_run
/// use accel_import::{ImportError, Limits};
/// match accel_import::load_with("huge.obj.gz".as_ref(), &Limits::default().with_max_bytes(8 << 30)) {
///     Ok(data) => println!("{} triangles", data.mesh_triangle_count()),
///     Err(e @ ImportError::OverLimit { .. }) => eprintln!("too large for 8 GiB: {e}"),
///     Err(e) => eprintln!("{e}"),
/// }
/// ```
pub fn load_with(path: &Path, limits: &Limits) -> Result<SceneData, ImportError> {
    let format = Format::of(path).ok_or_else(|| ImportError::UnknownExtension { path: path.to_owned() })?;
    let mut budget = Budget::new(path, limits);
    let bytes = input::read_charged(path, path, u64::MAX, &mut budget, "the file")?;
    load_guarded(path, &bytes, format, &mut budget)
}

/// Loads from bytes already in memory within the default [`Limits`]; `path` names the
/// file in errors and anchors relative references (a glTF's external buffers, which must
/// lie in `path`'s folder).
pub fn load_bytes(path: &Path, bytes: &[u8], format: Format) -> Result<SceneData, ImportError> {
    load_bytes_with(path, bytes, format, &Limits::default())
}

/// [`load_bytes`] within `limits` (the bytes given count against them too).
pub fn load_bytes_with(
    path: &Path,
    bytes: &[u8],
    format: Format,
    limits: &Limits,
) -> Result<SceneData, ImportError> {
    let mut budget = Budget::new(path, limits);
    budget.charge("the file", bytes.len() as u64, 1)?;
    load_guarded(path, bytes, format, &mut budget)
}

fn load_guarded(
    path: &Path,
    bytes: &[u8],
    format: Format,
    budget: &mut Budget,
) -> Result<SceneData, ImportError> {
    let result = guard::catch(|| match format {
        Format::Obj => obj::load(path, bytes, budget),
        Format::ObjGz => obj::load_gz(path, bytes, budget),
        Format::Gltf => gltf_scene::load(path, bytes, budget),
    });
    match result {
        Ok(loaded) => loaded,
        Err(message) => Err(ImportError::Panicked { path: path.to_owned(), message }),
    }
}
