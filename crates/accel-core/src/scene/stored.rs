//! A scene in a saved file, and the public save and load.

use super::baked::{BakeScratch, Placements, RayView};
use super::{Instance, MeshId, Scene};
use crate::bvh::{params_from_words, params_words};
use crate::file::{self, FileError, FileKind, Reader, Stored, Tag, Writer};
use crate::{Aabb3, EntityTlas, TriangleBlas};
use bytemuck::{Pod, Zeroable};
use glam::Affine3A;
use std::path::Path;
use std::sync::Arc;

/// A scene's numbers, as stored.
#[derive(Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct SceneRecord {
    meshes: u32,
    instances: u32,
    blas_builds: u32,
    bake: u32,
    has_ray_view: u32,
    blas_params: [u32; 5],
}

/// An instance as stored: the rest of [`Instance`] is made again from these.
#[derive(Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct InstanceRecord {
    mesh: u32,
    moved: u32,
    reserved: [u32; 2],
    world_from_object: [f32; 12],
}

impl Stored for Scene {
    const KIND: FileKind = FileKind::Scene;

    fn write_into<'a>(&'a self, w: &mut Writer<'a>) {
        w.record(
            Tag::SceneHeader,
            SceneRecord {
                meshes: self.meshes.len() as u32,
                instances: self.instances.len() as u32,
                blas_builds: self.blas_builds.min(u32::MAX as usize) as u32,
                bake: u32::from(self.bake),
                has_ray_view: u32::from(self.rays.is_some()),
                blas_params: params_words(&self.blas_params),
            },
        );
        for mesh in &self.meshes {
            mesh.write_into(w);
        }
        let records = self.instances.iter().zip(&self.moved).map(|(i, &moved)| InstanceRecord {
            mesh: i.mesh.0,
            moved: u32::from(moved),
            reserved: [0; 2],
            world_from_object: i.world_from_object.to_cols_array(),
        });
        w.owned_array(Tag::SceneInstances, records.collect());
        self.tlas.write_into(w);
        self.tlas_wide.write(w);
        if let Some(view) = &self.rays {
            view.write(w);
        }
    }

    fn read_from(r: &mut Reader) -> Result<Self, FileError> {
        let bad = |m: String| FileError::malformed(format!("scene: {m}"));
        let rec: SceneRecord = r.record(Tag::SceneHeader)?;
        let flag = |v: u32, what: &str| match v {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(bad(format!("{what} flag {v}"))),
        };
        let (bake, has_ray_view) = (flag(rec.bake, "bake")?, flag(rec.has_ray_view, "ray view")?);
        let blas_params = params_from_words(rec.blas_params).map_err(bad)?;
        // No room is made from the count: each mesh takes sections, and a count past the
        // file's runs out of them.
        let mut meshes = Vec::new();
        for k in 0..rec.meshes {
            meshes.push(Arc::new(TriangleBlas::read_named(r, &format!("mesh {k}"))?));
        }
        let records: Vec<InstanceRecord> = r.vec(Tag::SceneInstances)?;
        if records.len() != rec.instances as usize {
            return Err(bad(format!("{} instances where the header says {}", records.len(), rec.instances)));
        }
        let mut instances = Vec::with_capacity(records.len());
        let mut moved = Vec::with_capacity(records.len());
        for (k, ir) in records.iter().enumerate() {
            let Some(mesh) = meshes.get(ir.mesh as usize) else {
                return Err(bad(format!("instance {k} places mesh {}, of {}", ir.mesh, meshes.len())));
            };
            let m = Affine3A::from_cols_array(&ir.world_from_object);
            instances.push(Instance::new(MeshId(ir.mesh), m, mesh.bounds()));
            moved.push(flag(ir.moved, "moved")?);
        }
        let bounds: Vec<Aabb3> = instances.iter().map(|i| i.world_bounds).collect();
        let tlas = EntityTlas::read_named(r, "scene tlas", &bounds)?;
        let tlas_wide = tlas.read_wide(r, "scene tlas")?;
        let rays = match has_ray_view {
            false => None,
            true if bake => {
                let placed = Placements { meshes: &meshes, instances: &instances, moved: &moved };
                Some(RayView::read(r, &placed)?)
            }
            true => return Err(bad("a ray view in a scene that does not bake".into())),
        };
        Ok(Scene {
            meshes,
            instances,
            tlas,
            tlas_wide,
            blas_builds: rec.blas_builds as usize,
            bounds,
            rays,
            bake,
            moved,
            blas_params,
            bake_scratch: BakeScratch::default(),
        })
    }
}

impl Scene {
    /// Saves the scene to `path` in accel's BVH file format (the repository's
    /// `docs/FORMAT.md`): every BLAS, the instances, the TLAS and the merged BLAS of the
    /// baked instances, in the layout the queries read. Written atomically: a crash or a
    /// full disk leaves the old file or none, never a part of one.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, Ray, Scene, SceneBuilder, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// let quad = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y], &[[0, 1, 2], [0, 2, 3]])?;
    /// for i in 0..3 {
    ///     builder.add_instance(quad, Affine3A::from_translation(Vec3::new(2.0 * i as f32, 0.0, 0.0)))?;
    /// }
    /// let scene = builder.build()?;
    /// let path = std::env::temp_dir().join(format!("quads-{}.accel", std::process::id()));
    /// scene.save(&path)?;
    /// let loaded = Scene::load(&path)?;
    /// let ray = Ray::new(Vec3::new(4.25, 0.5, 1.0), -Vec3::Z);
    /// assert_eq!(loaded.closest_hit(&ray), scene.closest_hit(&ray));
    /// # std::fs::remove_file(&path)?;
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), FileError> {
        self.save_with(path, &[])
    }

    /// [`Self::save`] with bytes of your own after the scene (names, materials, an asset
    /// id): kept and checksummed with it, never read by accel. [`Self::load_with`] gives
    /// them back.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, Scene, SceneBuilder, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// let tri = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::Y], &[[0, 1, 2]])?;
    /// builder.add_instance(tri, Affine3A::IDENTITY)?;
    /// let path = std::env::temp_dir().join(format!("named-{}.accel", std::process::id()));
    /// builder.build()?.save_with(&path, b"mesh 0: floor")?;
    /// let (scene, names) = Scene::load_with(&path)?;
    /// assert_eq!((scene.instances().len(), names.as_slice()), (1, &b"mesh 0: floor"[..]));
    /// # std::fs::remove_file(&path)?;
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn save_with(&self, path: impl AsRef<Path>, user_data: &[u8]) -> Result<(), FileError> {
        file::save_as(self, path.as_ref(), user_data)
    }

    /// Loads a scene saved by [`Self::save`]: the file is memory-mapped, checked in one
    /// pass over its bytes, and read in place (no copy, no build); queries on it run as
    /// on the scene that was saved, with the same answers. A file that is truncated,
    /// damaged, of another format version or layout, or hostile is refused with a
    /// [`FileError`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, FileError> {
        Self::load_with(path).map(|(scene, _)| scene)
    }

    /// [`Self::load`], with the bytes [`Self::save_with`] kept (empty when none were).
    pub fn load_with(path: impl AsRef<Path>) -> Result<(Self, Vec<u8>), FileError> {
        file::load_as(path.as_ref())
    }

    /// The bytes [`Self::save`] writes, for embedding in a file of your own.
    pub fn to_bytes(&self) -> Vec<u8> {
        file::bytes_of(self, &[])
    }

    /// Writes what [`Self::save_with`] writes to `out` as it goes, without holding a copy
    /// of the file in memory: for a file opened by your own code (which then owns making
    /// the write atomic).
    pub fn write_to(&self, out: &mut impl std::io::Write, user_data: &[u8]) -> std::io::Result<()> {
        file::write_as(self, out, user_data)
    }

    /// Reads bytes made by [`Self::to_bytes`] (copied once into aligned memory), checked
    /// as [`Self::load`] checks a file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, FileError> {
        file::from_bytes_as(bytes).map(|(scene, _)| scene)
    }
}
