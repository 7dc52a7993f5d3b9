//! The open scene: its file, its triangles as loaded, and the structures built over them
//! with the panel's builder, with the figures the panel shows.

use crate::options::BuilderChoice;
use accel_core::{BuildError, BvhStats, Scene};
use accel_import::{ImportError, SceneData};
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use accel_import::DEMO_NAME;

/// Why a scene could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The file could not be read or parsed (the message names the file).
    #[error(transparent)]
    Import(#[from] ImportError),
    /// The file holds no triangles (it is empty, or holds only points or lines): there is
    /// nothing to show, which the viewer reports as a warning, keeping the open scene.
    #[error("{}: no triangles to show{}", path.display(), notes_suffix(notes))]
    NoTriangles {
        /// The file.
        path: PathBuf,
        /// The importer's notes on what it skipped (points, lines).
        notes: Vec<String>,
    },
    /// The structures could not be built.
    #[error("{}: {source}", path.display())]
    Build {
        /// The file.
        path: PathBuf,
        /// Why.
        source: BuildError,
    },
}

fn notes_suffix(notes: &[String]) -> String {
    if notes.is_empty() { String::new() } else { format!(" ({})", notes.join("; ")) }
}

/// The figures of one tree, or of many trees summed (nodes, leaves, bytes), with the
/// deepest depth and a primitive-weighted mean SAH cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TreeFigures {
    /// Trees summed (1 for the TLAS, the mesh count for BLASes).
    pub trees: usize,
    /// Nodes, inner and leaf.
    pub nodes: usize,
    /// Leaves.
    pub leaves: usize,
    /// Primitives in the trees.
    pub primitives: usize,
    /// Primitives the builds were given but left out as unusable (`Bvh::excluded`): for a
    /// BLAS, triangles that are degenerate (no area), have a NaN or infinite corner, or lie
    /// beyond the coordinate range; for the TLAS, instances whose box is not valid. With
    /// [`Self::primitives`] they make the count the file gave.
    pub excluded: usize,
    /// Deepest leaf (root = 0).
    pub max_depth: u32,
    /// SAH cost (accel's formula, `BvhStats::sah_cost`), weighted by primitive count over
    /// the trees.
    pub sah_cost: f64,
    /// Bytes the structures take: for a TLAS its tree's nodes and indices
    /// (`BvhStats::bytes`), for a BLAS everything its walks read (`TriangleBlas::bytes`:
    /// the tree, its wide view, the triangles and their packets) — what `accel stats`
    /// reports.
    pub bytes: usize,
}

impl TreeFigures {
    /// Adds a tree's figures; `bytes` is what the whole structure takes.
    fn add(&mut self, s: &BvhStats, bytes: usize) {
        let weight = |f: &Self| f.primitives as f64;
        let before = weight(self);
        self.trees += 1;
        self.nodes += s.nodes;
        self.leaves += s.leaves;
        self.primitives += s.primitives;
        self.excluded += s.excluded;
        self.max_depth = self.max_depth.max(s.max_depth);
        self.bytes += bytes;
        let after = weight(self);
        if after > 0.0 {
            self.sah_cost = (self.sah_cost * before + s.sah_cost * s.primitives as f64) / after;
        }
    }
}

/// A scene loaded and built.
pub struct Document {
    /// Where it came from ([`DEMO_NAME`] for the demo).
    pub path: PathBuf,
    /// The meshes and instances as loaded (the renderer draws these).
    pub data: SceneData,
    /// The built structures.
    pub scene: Scene,
    /// The builder used.
    pub builder: BuilderChoice,
    /// Seconds to load the file.
    pub load_seconds: f64,
    /// Seconds to build every BLAS and the TLAS.
    pub build_seconds: f64,
    /// The TLAS's figures.
    pub tlas: TreeFigures,
    /// Every mesh's BLAS, summed.
    pub blas: TreeFigures,
}

impl Document {
    /// Loads `path` (`None`: the demo scene) and builds it with `builder`.
    pub fn open(path: Option<&Path>, builder: BuilderChoice) -> Result<Self, OpenError> {
        let start = Instant::now();
        let (path, data) = match path {
            Some(p) => (p.to_owned(), accel_import::load(p)?),
            None => (PathBuf::from(DEMO_NAME), accel_import::load_demo()?),
        };
        let load_seconds = start.elapsed().as_secs_f64();
        // An empty scene would replace the open one with nothing to look at.
        if data.instanced_triangle_count() == 0 {
            return Err(OpenError::NoTriangles { path, notes: data.warnings });
        }
        Self::build(path, data, load_seconds, builder)
    }

    /// Builds loaded scene data with `builder`.
    pub fn build(
        path: PathBuf,
        data: SceneData,
        load_seconds: f64,
        builder: BuilderChoice,
    ) -> Result<Self, OpenError> {
        let params = builder.params();
        let fail = |source| OpenError::Build { path: path.clone(), source };
        params.check().map_err(fail)?;
        let start = Instant::now();
        let scene = data.build_scene(&params).map_err(fail)?;
        let build_seconds = start.elapsed().as_secs_f64();
        let mut tlas = TreeFigures::default();
        let tlas_stats = scene.tlas().bvh().stats();
        tlas.add(&tlas_stats, tlas_stats.bytes);
        let mut blas = TreeFigures::default();
        for mesh in scene.meshes() {
            blas.add(&mesh.bvh().stats(), mesh.bytes());
        }
        Ok(Self { path, data, scene, builder, load_seconds, build_seconds, tlas, blas })
    }

    /// Builds the same scene again with another builder.
    pub fn rebuild(&self, builder: BuilderChoice) -> Result<Self, OpenError> {
        Self::build(self.path.clone(), self.data.clone(), self.load_seconds, builder)
    }

    /// The file name shown in the panel.
    pub fn name(&self) -> String {
        self.path
            .file_name()
            .map_or_else(|| self.path.display().to_string(), |n| n.to_string_lossy().into_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_demo_opens_and_rebuilds_with_other_builders() {
        let doc = Document::open(None, BuilderChoice::default()).unwrap();
        assert_eq!(doc.tlas.primitives, doc.data.instances.len());
        assert_eq!(doc.blas.trees, doc.data.meshes.len());
        assert!(doc.blas.nodes > doc.blas.leaves && doc.blas.sah_cost > 1.0);
        let median = BuilderChoice { split: crate::options::SplitChoice::Median, ..BuilderChoice::default() };
        let again = doc.rebuild(median).unwrap();
        assert_eq!(again.blas.primitives, doc.blas.primitives);
        assert_ne!(again.blas.sah_cost, doc.blas.sah_cost);
        let bad = BuilderChoice { bins: 2, ..BuilderChoice::default() };
        assert!(matches!(doc.rebuild(bad), Err(OpenError::Build { .. })));
    }

    #[test]
    fn a_missing_file_is_an_error_naming_it() {
        let e = Document::open(Some(Path::new("no/such/scene.obj")), BuilderChoice::default()).err().unwrap();
        assert!(e.to_string().contains("no/such/scene.obj"), "{e}");
    }
}
