//! Command-line syntax (the contract of docs/CONTRACTS.md).

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// BVH acceleration structures for OBJ and glTF scenes: structure statistics, tracing,
/// queries, validation against brute force and obvhs, and pictures.
///
/// Without a SCENE, every command uses the bundled demo scene.
#[derive(Parser, Debug)]
#[command(name = "accel", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Memory the command may use for the scene, its files and what flags ask for (rays,
    /// pixels, entities, frames), checked before allocating: bytes or K/M/G/T, e.g. 8G.
    #[arg(long, global = true, value_name = "SIZE", env = "ACCEL_MAX_MEMORY",
          default_value = "2G", value_parser = crate::budget::parse_size)]
    pub max_memory: u64,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Structure report: scene, TLAS and each BLAS (nodes, leaves, depth, SAH cost,
    /// leaf sizes, bytes, build time), and totals.
    Stats(StatsArgs),
    /// Traces rays (from a file, a camera, or random) and reports hits and traversal work.
    Trace(TraceArgs),
    /// Answers box or point queries on a TLAS over a scene's instances or a file of boxes.
    Query(QueryArgs),
    /// Checks every query kind against brute force, and ray hits against obvhs.
    Validate(ValidateArgs),
    /// Renders a ray-traced picture (shaded, depth, normals, or a traversal heatmap).
    Render(RenderArgs),
    /// Moves the instances (or random entities) frame by frame and reports update time,
    /// SAH growth and query cost under an update policy.
    Animate(AnimateArgs),
    /// Builds a scene's BVHs once and saves them to a file that every command takes in
    /// place of the scene and loads without building.
    Build(BuildArgs),
    /// Side by side with obvhs on the same world-space triangles and rays: build time, SAH
    /// cost, closest-hit and any-hit throughput (primary and random rays), and the ratios.
    Bench(BenchArgs),
}

/// Options every command takes.
#[derive(Args, Debug, Clone)]
pub struct Common {
    /// Print exactly one JSON object on stdout (logs go to stderr).
    #[arg(long)]
    pub json: bool,
}

/// How the BVHs are built.
#[derive(Args, Debug, Clone)]
pub struct BuildOptions {
    /// Builder for the BLASes and the TLAS.
    #[arg(long, value_enum, default_value_t = Builder::Sah)]
    pub builder: Builder,
    /// Largest leaf (default: 8 for SAH, 4 for median). A BLAS makes every subtree of up
    /// to 8 triangles one leaf (the leaves its rays test together), so only a larger value
    /// changes a BLAS; the TLAS takes it as it is.
    #[arg(long, value_name = "N")]
    pub leaf_size: Option<u32>,
    /// SAH bins per axis (8..=64).
    #[arg(long, value_name = "N", default_value_t = accel_core::BuildParams::DEFAULT_BINS)]
    pub bins: u32,
    /// Skip the reinsertion probe that follows the `sah` and `spatial` builds: plain
    /// binned SAH (or spatial splits), the cheapest build.
    #[arg(long)]
    pub no_probe: bool,
    /// The watertight ray–triangle test (the default; the flag is kept for scripts that
    /// name it).
    #[arg(long, conflicts_with = "moller_trumbore")]
    pub watertight: bool,
    /// Use the Möller–Trumbore ray–triangle test instead of the watertight one: a ray
    /// through a shared edge or vertex can then slip between two triangles.
    #[arg(long)]
    pub moller_trumbore: bool,
    /// Keep every instance as placed: rays walk the TLAS and each instance's BLAS, instead
    /// of one BLAS merged from the meshes placed once and cheap copies of those placed
    /// several times (in world space).
    #[arg(long)]
    pub instanced: bool,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Builder {
    /// Binned surface area heuristic.
    Sah,
    /// Object-median split: halve at the median centroid of the widest axis.
    Median,
    /// High quality: binned SAH, then reinsertion rounds (cheaper trees, slower builds).
    Quality,
    /// Spatial splits (SBVH) for the BLASes: binned SAH that may also cut space, a
    /// triangle that straddles a cut going to both sides. Cheaper trees where large and
    /// small triangles overlap, for a slower build and more memory; the TLAS gets binned
    /// SAH.
    Spatial,
}

#[derive(Args, Debug)]
pub struct StatsArgs {
    /// A .obj, .obj.gz, .gltf or .glb file, or a BVH file saved by `accel build` (default:
    /// the bundled demo scene).
    pub scene: Option<PathBuf>,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["rays", "camera", "random", "paths"])))]
pub struct TraceArgs {
    /// A .obj, .obj.gz, .gltf or .glb file, or a BVH file saved by `accel build` (default:
    /// the bundled demo scene).
    pub scene: Option<PathBuf>,
    /// A ray file: `ox oy oz dx dy dz [tmin tmax]` a line, `#` comments.
    #[arg(long, value_name = "FILE")]
    pub rays: Option<PathBuf>,
    /// Primary rays of the default camera, W × H.
    #[arg(long, num_args = 2, value_names = ["W", "H"])]
    pub camera: Option<Vec<u32>>,
    /// N random rays: origins in the scene bounds, uniform directions.
    #[arg(long, value_name = "N")]
    pub random: Option<usize>,
    /// Seed for --random.
    #[arg(long, value_name = "S", default_value_t = 1, conflicts_with_all = ["rays", "camera", "paths"])]
    pub seed: u64,
    /// Curved rays as polylines: `r x0 y0 z0 x1 y1 z1 …` a line (radius bound, then at
    /// least two points); each is pruned by its segments' envelopes and capsules.
    #[arg(long, value_name = "FILE")]
    pub paths: Option<PathBuf>,
    /// Any-hit (shadow) queries instead of closest hit (not for --paths, which report the
    /// first hit along the path).
    #[arg(long, conflicts_with = "paths")]
    pub any_hit: bool,
    /// Worker threads (default: all cores, at most 1024); 1 traces on the main thread only.
    #[arg(long, value_name = "N", value_parser = thread_count)]
    pub threads: Option<usize>,
    /// Write a hit file: `i t instance triangle u v` or `i miss` a line, in input order.
    #[arg(long, value_name = "OUT")]
    pub hits: Option<PathBuf>,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("entity_source").args(["scene", "entities"])))]
#[command(group(clap::ArgGroup::new("query_source").required(true).args(["aabbs", "points"])))]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct QueryArgs {
    /// Another kind of query than boxes and points on the entities.
    #[command(subcommand)]
    pub kind: Option<QueryKind>,
    /// A scene whose instances (their world bounds) are the entities (default: the demo
    /// scene, unless --entities is given).
    pub scene: Option<PathBuf>,
    /// An entity file: `minx miny minz maxx maxy maxz` a line; ids are line order.
    #[arg(long, value_name = "FILE")]
    pub entities: Option<PathBuf>,
    /// A query file of boxes (`minx miny minz maxx maxy maxz`).
    #[arg(long, value_name = "FILE")]
    pub aabbs: Option<PathBuf>,
    /// A query file of points (`x y z`).
    #[arg(long, value_name = "FILE")]
    pub points: Option<PathBuf>,
    /// Write a result file: `i id id …` a line, ids ascending.
    #[arg(long, value_name = "OUT")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

/// Queries that are not box or point overlaps.
#[derive(Subcommand, Debug)]
pub enum QueryKind {
    /// The nearest point of the scene's surface (world space) to each point of a file.
    Nearest(NearestArgs),
    /// The pairs of entities whose boxes overlap: a scene's instances (world bounds) or an
    /// entity file's boxes, or instances across two scenes.
    Pairs(PairsArgs),
}

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("pair_source").args(["scene", "entities"])))]
pub struct PairsArgs {
    /// A .obj, .obj.gz, .gltf or .glb file, or a saved BVH file, whose instances are the
    /// entities (default: the bundled demo scene, unless --entities is given).
    pub scene: Option<PathBuf>,
    /// An entity file: `minx miny minz maxx maxy maxz` a line; ids are line order.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["between", "exact"])]
    pub entities: Option<PathBuf>,
    /// A second scene: pairs of an instance of the first (a) and one of this (b).
    #[arg(long, value_name = "SCENE_B")]
    pub between: Option<PathBuf>,
    /// Only instance pairs whose triangles intersect (exactly), not only their bounds.
    #[arg(long)]
    pub exact: bool,
    /// Write a pair file: `a b` a line, sorted (`a < b` within one scene or file).
    #[arg(long, value_name = "OUT")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

#[derive(Args, Debug)]
pub struct NearestArgs {
    /// A .obj, .obj.gz, .gltf or .glb file, or a BVH file saved by `accel build` (default:
    /// the bundled demo scene).
    pub scene: Option<PathBuf>,
    /// A query file of points (`x y z`).
    #[arg(long, value_name = "FILE")]
    pub points: PathBuf,
    /// Write a result file: `i distance x y z instance triangle` a line, or `i none`.
    #[arg(long, value_name = "OUT")]
    pub out: Option<PathBuf>,
    /// Look no farther than this (world units); points with nothing as near are `none`.
    #[arg(long, value_name = "D", default_value_t = f32::INFINITY, value_parser = parse_max_distance)]
    pub max_distance: f32,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

/// A distance limit: a number `>= 0` (`inf` for none).
fn parse_max_distance(text: &str) -> std::result::Result<f32, String> {
    match text.parse::<f32>() {
        Ok(d) if d >= 0.0 => Ok(d),
        Ok(_) => Err("must be a number >= 0 (or inf)".into()),
        Err(e) => Err(e.to_string()),
    }
}

#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// A .obj, .obj.gz, .gltf or .glb file, or a BVH file saved by `accel build` (default:
    /// the bundled demo scene).
    pub scene: Option<PathBuf>,
    /// Random rays to compare with obvhs (a sample of them also with brute force).
    #[arg(long, value_name = "N", default_value_t = 20_000)]
    pub rays: usize,
    /// Seed for the random rays and query boxes.
    #[arg(long, value_name = "S", default_value_t = 7)]
    pub seed: u64,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderMode {
    /// Lambert shading from the geometric normal.
    Shaded,
    /// Distance, near bright, far dark.
    Depth,
    /// World-space normals as colours.
    Normals,
    /// Nodes visited per pixel, with a colour legend.
    Heatmap,
}

#[derive(Args, Debug)]
pub struct BuildArgs {
    /// A .obj, .obj.gz, .gltf or .glb file (default: the bundled demo scene).
    pub scene: Option<PathBuf>,
    /// The BVH file to write (written to a temporary file, then renamed).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: PathBuf,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A .obj, .obj.gz, .gltf or .glb file, or a BVH file saved by `accel build` (default:
    /// the bundled demo scene).
    pub scene: Option<PathBuf>,
    /// The PNG to write.
    #[arg(short = 'o', long = "output", value_name = "FILE.png")]
    pub output: PathBuf,
    /// What each pixel shows.
    #[arg(long, value_enum, default_value_t = RenderMode::Shaded)]
    pub mode: RenderMode,
    /// Width in pixels.
    #[arg(long, value_name = "W", default_value_t = 960)]
    pub width: u32,
    /// Height in pixels.
    #[arg(long, value_name = "H", default_value_t = 540)]
    pub height: u32,
    /// Worker threads (default: all cores, at most 1024).
    #[arg(long, value_name = "N", value_parser = thread_count)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// Rebuild the TLAS every frame.
    Rebuild,
    /// Refit the TLAS every frame.
    Refit,
    /// Refit, and rebuild once the SAH cost has grown past --max-sah-growth.
    Auto,
    /// An incremental DynamicTlas: each entity moved on its own (a fat --margin spares
    /// small moves), churned ones removed and inserted (needs --entities).
    Dynamic,
}

#[derive(Args, Debug)]
pub struct AnimateArgs {
    /// A scene whose instances move (default: the demo scene, unless --entities is given).
    pub scene: Option<PathBuf>,
    /// Animate N random entity boxes instead of a scene's instances.
    #[arg(long, value_name = "N", conflicts_with = "scene")]
    pub entities: Option<usize>,
    /// Frames to simulate.
    #[arg(long, value_name = "N", default_value_t = 60)]
    pub frames: usize,
    /// How the TLAS follows the motion.
    #[arg(long, value_enum, default_value_t = Policy::Auto)]
    pub policy: Policy,
    /// The SAH growth that makes --policy auto rebuild (a finite number above 0).
    #[arg(long, value_name = "G", default_value_t = 1.3, value_parser = sah_growth)]
    pub max_sah_growth: f64,
    /// Box queries per frame that measure query cost.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub queries: usize,
    /// --policy dynamic: stored boxes are grown by M, so moves within M leave the tree
    /// alone (a finite number, at least 0).
    #[arg(long, value_name = "M", default_value_t = 0.5, value_parser = margin)]
    pub margin: f32,
    /// Share of the entities (0 to 1) that disappear each frame and reappear somewhere
    /// else (needs --entities): removed and inserted under --policy dynamic, the same
    /// indices given new boxes under the others.
    #[arg(long, value_name = "F", default_value_t = 0.0, value_parser = churn)]
    pub churn: f64,
    /// Seed for the motion, the entities and the queries.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// A .obj, .obj.gz, .gltf or .glb file, or a BVH file saved by `accel build` (default:
    /// the bundled demo scene).
    pub scene: Option<PathBuf>,
    /// Rays per kind (primary camera rays and random rays).
    #[arg(long, value_name = "N", default_value_t = 262_144)]
    pub rays: usize,
    /// Threads for the multi-threaded runs (default: all cores, at most 1024).
    #[arg(long, value_name = "N", value_parser = thread_count)]
    pub threads: Option<usize>,
    /// Timed repetitions of each measurement (1 to 1000); the median is reported.
    #[arg(long, value_name = "N", default_value_t = 3,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1000))]
    pub repeats: usize,
    /// Seed for the random rays.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Also build with every obvhs preset (fastest to very slow) and accel's SAH and
    /// quality builders, one thread each, and report for each accel builder the fastest
    /// preset that reaches its SAH cost.
    #[arg(long)]
    pub presets: bool,
    #[command(flatten)]
    pub build: BuildOptions,
    #[command(flatten)]
    pub common: Common,
}

/// `--threads`: 1 to [`MAX_THREADS`](crate::budget::MAX_THREADS).
fn thread_count(text: &str) -> Result<usize, String> {
    let n: usize = text.parse().map_err(|_| format!("'{text}' is not a whole number"))?;
    match n {
        0 => Err("must be at least 1".into()),
        n if n > crate::budget::MAX_THREADS => {
            Err(format!("{n} is more than the {} threads accel starts", crate::budget::MAX_THREADS))
        }
        n => Ok(n),
    }
}

/// `--max-sah-growth`: a finite number above 0 (NaN would never rebuild).
fn margin(text: &str) -> Result<f32, String> {
    match text.parse::<f32>() {
        Ok(m) if m.is_finite() && m >= 0.0 => Ok(m),
        _ => Err(format!("'{text}' is not a finite number at least 0")),
    }
}

fn churn(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if (0.0..=1.0).contains(&f) => Ok(f),
        _ => Err(format!("'{text}' is not a number from 0 to 1")),
    }
}

fn sah_growth(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(g) if g.is_finite() && g > 0.0 => Ok(g),
        _ => Err(format!("'{text}' is not a finite number above 0")),
    }
}

impl BuildOptions {
    /// Whether every flag is at its default: what a saved scene, already built, accepts.
    pub fn is_default(&self) -> bool {
        self.builder == Builder::Sah
            && self.leaf_size.is_none()
            && self.bins == accel_core::BuildParams::DEFAULT_BINS
            && !self.no_probe
            && !self.watertight
            && !self.moller_trumbore
            && !self.instanced
    }

    /// The core build parameters these options describe.
    pub fn params(&self) -> accel_core::BuildParams {
        let base = match self.builder {
            Builder::Sah => accel_core::BuildParams::sah().with_bins(self.bins),
            Builder::Median => accel_core::BuildParams::median(),
            Builder::Quality => accel_core::BuildParams::high_quality().with_bins(self.bins),
            Builder::Spatial => accel_core::BuildParams::spatial().with_bins(self.bins),
        };
        let base = if self.no_probe { base.with_reinsertion_probe(false) } else { base };
        match self.leaf_size {
            Some(n) => base.with_max_leaf_size(n),
            None => base,
        }
    }

    /// The ray–triangle test chosen.
    pub fn intersector(&self) -> accel_core::Intersector {
        if self.moller_trumbore {
            accel_core::Intersector::MollerTrumbore
        } else {
            accel_core::Intersector::Watertight
        }
    }
}
