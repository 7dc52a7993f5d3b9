//! Top-down builders: the object-median split and binned SAH.
//!
//! Both work on the primitives' bounding boxes only, so one builder serves every level
//! (entity boxes, instance boxes, triangles). Primitives whose box is not valid (NaN,
//! infinite, or empty) are left out of the tree and counted in [`Bvh::excluded`].
//!
//! SAH constants: traversal cost `C_t = 1` and intersection cost `C_i = 1`, the same as the
//! reported cost of [`BvhStats::sah_cost`](super::BvhStats), so the builder minimises the
//! figure it is judged by. A node with `n` primitives becomes a leaf when `n <= max_leaf_size`
//! and `C_i · n · A(node) <= C_t · A(node) + C_i · (A(L)·n_L + A(R)·n_R)` for the best binned
//! split; above `max_leaf_size` it is always split.
//!
//! A build [in blocks](Bvh::build_in_blocks) of `b` counts each side's primitives rounded up
//! to a multiple of `b` in those costs: what a leaf test that runs `b` primitives at a time
//! (the triangle BLAS's four-lane packets) spends on a leaf, padding included. Its splits
//! then favour leaves that fill their blocks. A node of more than two blocks and at most
//! four (of packets: 9 to 16 triangles) is cut at the best of every position in centroid
//! order on each axis rather than at bin planes ([`Builder::exact_split`]): its sides are
//! most often the rays' leaves, and only a free cut can make them whole packets. On a
//! scene of many small objects that leaves markedly fewer padding lanes.

#[cfg(feature = "parallel")]
use super::NodeKind;
use super::whole_leaves::{LeafSplitter, WholeLeaves};
use super::{Bvh, BvhNode, MAX_DEPTH};
use crate::Aabb3;
use glam::Vec3A;
use std::cmp::Ordering;

/// Which top-down builder to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BuildStrategy {
    /// The classic TLAS build: split the axis of largest centroid extent at the
    /// median (`len / 2`) of the primitives sorted by centroid, ties broken by primitive
    /// index. Balanced, fast, and SAH-blind.
    Median,
    /// Binned surface area heuristic (Wald 2007) with `bins` equal-width centroid bins per
    /// axis (a node of `n < bins` primitives uses `n` bins).
    BinnedSah {
        /// Bins per axis, `MIN_BINS..=MAX_BINS`.
        bins: u32,
    },
    /// Binned SAH that may also cut space (SBVH): a triangle that straddles a cut goes
    /// to both sides, each holding the part on its side, so a triangle may sit in several
    /// leaves. Cheaper trees where large and small triangles overlap (rooms, buildings),
    /// for a slower build and more memory. Only a [`TriangleBlas`](crate::TriangleBlas)
    /// (and a [`Scene`](crate::Scene)'s meshes) can be built this way, since it clips
    /// triangles; [`Bvh::build`] refuses it. `bins` serve both the object and the
    /// spatial search, `MIN_BINS..=MAX_BINS`.
    Spatial {
        /// Bins per axis, `MIN_BINS..=MAX_BINS`.
        bins: u32,
    },
}

/// Parameters of a build.
///
/// ```
/// use accel_core::BuildParams;
/// let spec_tlas = BuildParams::median();
/// assert_eq!(spec_tlas.max_leaf_size, 4);
/// let fine = BuildParams::sah().with_bins(32).with_max_leaf_size(4);
/// assert!(fine.check().is_ok());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BuildParams {
    /// The split strategy.
    pub strategy: BuildStrategy,
    /// The largest leaf, `1..=MAX_LEAF_SIZE`. The median builder makes every node of at most
    /// this many primitives a leaf; SAH may stop earlier.
    pub max_leaf_size: u32,
    /// Rounds of reinsertion after the build, `0..=MAX_REINSERTION_PASSES` (0: none):
    /// subtrees move to where they lower the SAH cost (Bittner et al. 2013). Slower builds,
    /// cheaper trees; the leaves stay as built.
    pub reinsertion_passes: u32,
    /// With no reinsertion passes: a probing round over the worst-placed hundredth of the
    /// nodes, then one full round when that lowered the SAH cost by 1% or more. Meshes that
    /// top-down SAH splits well keep their tree exactly as built and pay for the probe
    /// alone, a small part of the build; scenes where it goes wrong (walls, floors and
    /// furniture in one room) get most of a reinsertion round's gain. A triangle BLAS,
    /// whose binned build keeps nodes of up to eight triangles whole, probes that tree
    /// first: only where it finds at least half of the 1% are the leaves split and the
    /// probe run again, and that probe decides (a tree whose whole leaves hide a gain
    /// from the first probe keeps its tree as built). The figures are in the repository's
    /// `docs/PERFORMANCE.md`. Per-frame rebuilds that want the cheapest SAH tree turn it
    /// off.
    pub reinsertion_probe: bool,
}

impl BuildParams {
    /// Fewest SAH bins accepted.
    pub const MIN_BINS: u32 = 8;
    /// Most SAH bins accepted.
    pub const MAX_BINS: u32 = 64;
    /// Default SAH bins: 16 bins sit within about 1% of the full SAH sweep's cost on
    /// typical meshes (Wald 2007; tinybvh's 8 bins give away a little more), at half the
    /// binning work of Embree's 32.
    pub const DEFAULT_BINS: u32 = 16;
    /// Largest leaf size accepted.
    pub const MAX_LEAF_SIZE: u32 = 64;
    /// Most reinsertion rounds accepted.
    pub const MAX_REINSERTION_PASSES: u32 = 16;

    /// The object-median build with leaves of at most 4.
    pub const fn median() -> Self {
        Self {
            strategy: BuildStrategy::Median,
            max_leaf_size: 4,
            reinsertion_passes: 0,
            reinsertion_probe: false,
        }
    }

    /// Binned SAH with [`Self::DEFAULT_BINS`] bins and leaves of at most 8 (the SAH decides
    /// below that), then the [probing reinsertion round](Self::reinsertion_probe): the
    /// default for triangle BLASes.
    pub const fn sah() -> Self {
        Self {
            strategy: BuildStrategy::BinnedSah { bins: Self::DEFAULT_BINS },
            max_leaf_size: 8,
            reinsertion_passes: 0,
            reinsertion_probe: true,
        }
    }

    /// The high-quality mode: [`Self::sah`], then reinsertion rounds until a round moves
    /// nothing (at most 4). Cheaper trees for a few times the build time; worth it for
    /// static geometry traced many times.
    pub const fn high_quality() -> Self {
        Self::sah().with_reinsertion(4)
    }

    /// The spatial-split build ([`BuildStrategy::Spatial`]) with [`Self::DEFAULT_BINS`]
    /// bins, leaves of at most 8 and the probing reinsertion round: the quality builder
    /// for triangle meshes traced many times.
    ///
    /// ```
    /// use accel_core::{BuildParams, TriangleBlas};
    /// use accel_core::generate::icosphere;
    /// let sphere = icosphere(3);
    /// let blas = TriangleBlas::from_indexed(&sphere.vertices, &sphere.indices, &BuildParams::spatial())?;
    /// // Every triangle is in the tree, some of them in more than one leaf.
    /// assert_eq!(blas.triangle_count(), sphere.indices.len());
    /// assert!(blas.bvh().references() >= sphere.indices.len());
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub const fn spatial() -> Self {
        Self { strategy: BuildStrategy::Spatial { bins: Self::DEFAULT_BINS }, ..Self::sah() }
    }

    /// The same parameters for a tree over boxes: a [spatial-split](BuildStrategy::Spatial)
    /// build, which needs triangles, becomes binned SAH with the same bins; others stay.
    /// What a scene's TLAS gets when its meshes are built with spatial splits.
    pub const fn for_boxes(self) -> Self {
        match self.strategy {
            BuildStrategy::Spatial { bins } => Self { strategy: BuildStrategy::BinnedSah { bins }, ..self },
            _ => self,
        }
    }

    /// The same parameters for a scene's TLAS ([`Self::for_boxes`]), with leaves of one
    /// instance: an instance costs a BLAS walk, far more than the box test a leaf of one
    /// saves, and a ray's eight-lane node test then tests each instance's box, where a
    /// leaf of several had it test them one by one. What [`SceneBuilder::new`] gives the
    /// TLAS.
    ///
    /// [`SceneBuilder::new`]: crate::SceneBuilder::new
    ///
    /// ```
    /// use accel_core::BuildParams;
    /// assert_eq!(BuildParams::sah().for_instances().max_leaf_size, 1);
    /// ```
    pub const fn for_instances(self) -> Self {
        self.for_boxes().with_max_leaf_size(1)
    }

    /// The same parameters with `passes` rounds of reinsertion after the build.
    pub const fn with_reinsertion(self, passes: u32) -> Self {
        Self { reinsertion_passes: passes, ..self }
    }

    /// The same parameters with the probing reinsertion round on or off (see
    /// [`Self::reinsertion_probe`]); `BuildParams::sah().with_reinsertion_probe(false)` is
    /// plain binned SAH.
    pub const fn with_reinsertion_probe(self, probe: bool) -> Self {
        Self { reinsertion_probe: probe, ..self }
    }
    /// The same parameters with another bin count (turns a median build into SAH; a
    /// spatial-split build stays one).
    pub const fn with_bins(self, bins: u32) -> Self {
        let strategy = match self.strategy {
            BuildStrategy::Spatial { .. } => BuildStrategy::Spatial { bins },
            _ => BuildStrategy::BinnedSah { bins },
        };
        Self { strategy, ..self }
    }

    /// The same parameters with another largest leaf size.
    pub const fn with_max_leaf_size(self, max_leaf_size: u32) -> Self {
        Self { max_leaf_size, ..self }
    }

    /// Checks the ranges; every builder calls this first.
    pub fn check(&self) -> Result<(), BuildError> {
        if !(1..=Self::MAX_LEAF_SIZE).contains(&self.max_leaf_size) {
            return Err(BuildError::InvalidLeafSize(self.max_leaf_size));
        }
        if self.reinsertion_passes > Self::MAX_REINSERTION_PASSES {
            return Err(BuildError::InvalidReinsertionPasses(self.reinsertion_passes));
        }
        if let BuildStrategy::BinnedSah { bins } | BuildStrategy::Spatial { bins } = self.strategy
            && !(Self::MIN_BINS..=Self::MAX_BINS).contains(&bins)
        {
            return Err(BuildError::InvalidBinCount(bins));
        }
        Ok(())
    }
}

impl Default for BuildParams {
    fn default() -> Self {
        Self::sah()
    }
}

/// Why a build was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// `max_leaf_size` outside `1..=BuildParams::MAX_LEAF_SIZE`.
    #[error("leaf size {0} is outside 1..={max}", max = BuildParams::MAX_LEAF_SIZE)]
    InvalidLeafSize(u32),
    /// SAH bin count outside `BuildParams::MIN_BINS..=BuildParams::MAX_BINS`.
    #[error("SAH bin count {0} is outside {min}..={max}", min = BuildParams::MIN_BINS, max = BuildParams::MAX_BINS)]
    InvalidBinCount(u32),
    /// Reinsertion rounds above `BuildParams::MAX_REINSERTION_PASSES`.
    #[error("{0} reinsertion passes exceed the {max} accepted", max = BuildParams::MAX_REINSERTION_PASSES)]
    InvalidReinsertionPasses(u32),
    /// A leaf block outside `1..=BuildParams::MAX_LEAF_SIZE` (see [`Bvh::build_in_blocks`]).
    #[error("leaf block {0} is outside 1..={max}", max = BuildParams::MAX_LEAF_SIZE)]
    InvalidLeafBlock(u32),
    /// More primitives than the 32-bit node encoding can address.
    #[error("{0} primitives exceed the {MAX_PRIMITIVES} a BVH can address")]
    TooManyPrimitives(usize),
    /// An indexed mesh names a vertex that does not exist.
    #[error("triangle {triangle} uses vertex {index}, but there are only {vertex_count} vertices")]
    IndexOutOfRange {
        /// The triangle whose index is bad.
        triangle: usize,
        /// The bad vertex index.
        index: u32,
        /// How many vertices there are.
        vertex_count: usize,
    },
    /// A spatial-split build ([`BuildStrategy::Spatial`]) asked of a tree over boxes
    /// only: cutting space needs the primitives' geometry.
    #[error("spatial splits need triangles; this tree is built over boxes")]
    SpatialNeedsTriangles,
    /// An instance names a mesh that was never added.
    #[error("instance uses mesh {0}, which does not exist")]
    UnknownMesh(crate::MeshId),
}

/// Most primitives one BVH holds: node indices and leaf starts must fit an `i32`, and a
/// tree of `n` primitives has fewer than `2n` nodes.
pub const MAX_PRIMITIVES: usize = (i32::MAX as usize) / 2;

/// What every part of a build reads: the primitives' boxes in SIMD form (unions are two
/// instructions; their centroids come from them), and the parameters.
struct Shared {
    bounds: Vec<Box4>,
    params: BuildParams,
    /// The leaf tests' block: the SAH counts primitives in multiples of it.
    blocks: LeafBlocks,
    /// Nodes of at most this many primitives are leaves, unsplit (see [`build`]).
    whole: u32,
}

impl Shared {
    fn new(bounds: &[Aabb3], params: &BuildParams, block: u32, whole: u32) -> Self {
        let bounds = crate::parallel::map(bounds, |b| Box4 { min: b.min.into(), max: b.max.into() });
        Self { bounds, params: *params, blocks: LeafBlocks::new(block), whole }
    }

    /// Whether a node of `count` primitives is split by [`Builder::exact_split`]: one of
    /// more than two blocks and at most four, when blocks are packets. Its two sides are
    /// then most often the rays' leaves (a BLAS gathers subtrees of up to two packets into
    /// one), and only a cut at any position can make them whole packets where the bins'
    /// few planes leave one side with padding.
    #[inline]
    fn sweeps_exactly(&self, count: usize) -> bool {
        let block = self.blocks.block() as usize;
        block > 1 && count > 2 * block && count <= (4 * block).min(EXACT_SWEEP)
    }

    /// What `count` primitives cost a leaf test: the count rounded up to whole blocks.
    #[inline]
    fn tested(&self, count: u32) -> f32 {
        self.blocks.cost(count)
    }
}

/// How a leaf test takes primitives (or references): `block` at a time, so that `count`
/// of them cost the count rounded up to whole blocks. Made once per build: the sweeps ask
/// at every candidate plane, and a power of two's mask is found here, not there.
#[derive(Clone, Copy, Debug)]
pub(super) struct LeafBlocks {
    block: u32,
    /// `block - 1` when `block` is a power of two (a packet's four, or one); else `None`.
    mask: Option<u32>,
}

impl LeafBlocks {
    pub(super) fn new(block: u32) -> Self {
        Self { block, mask: block.is_power_of_two().then(|| block - 1) }
    }

    /// The primitives one leaf test takes together.
    pub(super) fn block(self) -> u32 {
        self.block
    }

    /// What `count` cost a leaf test: the count rounded up to whole blocks.
    #[inline(always)]
    pub(super) fn cost(self, count: u32) -> f32 {
        match self.mask {
            // A mask, not the division the sweeps would wait on at every candidate plane
            // (the division measured slower in paired builds); the same value, as
            // scaling by a power of two is exact in `f32`. In `u32`, whose conversion to
            // `f32` is one instruction where `u64`'s takes several; counts are far below
            // `u32::MAX` (at most `MAX_PRIMITIVES` and their spatial references), and the
            // saturation only keeps an impossible count from wrapping.
            Some(mask) => (count.saturating_add(mask) & !mask) as f32,
            None => count.div_ceil(self.block) as f32 * self.block as f32,
        }
    }
}

/// Subtrees at least this large are built on two threads (with the `parallel` feature).
#[cfg(feature = "parallel")]
pub(super) const PARALLEL_THRESHOLD: usize = 4096;

/// Working state of one build, or of one subtree of it built on another thread.
struct Builder<'s, 'i> {
    shared: &'s Shared,
    /// The part of the index array this builder partitions; `indices[0]` is slot `offset`.
    indices: &'i mut [u32],
    offset: usize,
    /// This builder's nodes; child indices are local to it until merged into the parent's.
    nodes: Vec<BvhNode>,
    max_depth: u32,
    /// Nodes of at most this many primitives stay leaves (see [`build`]): the build's,
    /// or one block where leaves kept whole are split afterwards.
    whole: u32,
    /// SAH scratch reused by every node: the bins of the three axes, and the right-to-left
    /// accumulation of one axis.
    bins: Box<AxisBins>,
    right: Vec<Bin>,
    /// Per slot of the node being split (from its start), its bin on each axis, written
    /// while binning so that the partition reads one byte instead of the centroid again.
    slot_bins: Vec<[u8; 4]>,
}

/// A [`Builder`]'s SAH scratch, handed from one builder to the next where many small
/// builds run in turn (its bins are most of what making a builder costs).
struct Scratch {
    bins: Box<AxisBins>,
    right: Vec<Bin>,
    slot_bins: Vec<[u8; 4]>,
}

impl Scratch {
    /// Empty bins for the largest bin count, and no per-slot bins yet.
    fn new() -> Self {
        Self {
            bins: Box::new([[Bin::EMPTY; MAX_BINS]; 3]),
            right: vec![Bin::EMPTY; BuildParams::MAX_BINS as usize],
            slot_bins: Vec::new(),
        }
    }
}

impl Default for Scratch {
    fn default() -> Self {
        Self::new()
    }
}

/// A box in SIMD lanes, for the builder's inner loops. Only valid (finite) boxes and the
/// empty box ever enter it, so lane-wise min/max need no NaN care.
#[derive(Clone, Copy)]
struct Box4 {
    min: Vec3A,
    max: Vec3A,
}

impl Box4 {
    const EMPTY: Self = Self { min: Vec3A::INFINITY, max: Vec3A::NEG_INFINITY };

    #[inline(always)]
    fn union(self, o: Self) -> Self {
        Self { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    #[inline(always)]
    fn grow(self, p: Vec3A) -> Self {
        Self { min: self.min.min(p), max: self.max.max(p) }
    }

    /// Twice the centroid, `min + max`: what the build bins and sorts by in place of the
    /// centroid, so that a primitive's box is all it reads. The order is the centroid's,
    /// and so are the bins wherever halving is exact and no difference of doubled
    /// centroids overflows (away from subnormal coordinates and from spreads past half
    /// the `f32` range): doubling scales every difference and bin boundary alike.
    #[inline(always)]
    fn doubled_centroid(&self) -> Vec3A {
        self.min + self.max
    }

    /// `xy + yz + zx` of the extent; 0 for the empty box.
    #[inline(always)]
    fn half_area(&self) -> f32 {
        let e = (self.max - self.min).max(Vec3A::ZERO);
        e.x * e.y + e.y * e.z + e.z * e.x
    }

    fn to_aabb(self) -> Aabb3 {
        if self.min.cmpgt(self.max).any() {
            Aabb3::EMPTY
        } else {
            Aabb3::new(self.min.into(), self.max.into())
        }
    }
}

/// One SAH bin: the bounds and count of the primitives whose centroid falls in it (so a
/// split's children inherit exact bounds without another pass). Their centroid bounds
/// come from the partition, which grows one box per primitive where bins would grow one
/// on each of the three axes.
#[derive(Clone, Copy)]
struct Bin {
    bounds: Box4,
    count: u32,
}

impl Bin {
    const EMPTY: Self = Self { bounds: Box4::EMPTY, count: 0 };

    #[inline(always)]
    fn merge(&mut self, o: &Bin) {
        self.bounds = self.bounds.union(o.bounds);
        self.count += o.count;
    }
}

/// Most bins a sweep uses, as an array length.
const MAX_BINS: usize = BuildParams::MAX_BINS as usize;

/// The bins of the three axes, `MAX_BINS` each (a node uses the first few).
type AxisBins = [[Bin; MAX_BINS]; 3];

/// A side's bounds and centroid bounds, as an SAH sweep finds them.
type SideBounds = (Box4, Box4);

/// Where a node is cut: the first slot of its right side (the slots partitioned), and each
/// side's [`SideBounds`] when an SAH sweep found them (a median split leaves them unknown).
struct Cut {
    mid: usize,
    sides: Option<(SideBounds, SideBounds)>,
}

/// Most primitives [`Builder::exact_split`] takes: four packets.
const EXACT_SWEEP: usize = 16;

/// `f32` bits as a `u32` whose order is the floats' (`total_cmp`'s) order.
#[inline(always)]
fn ordered_bits(x: f32) -> u32 {
    let bits = x.to_bits();
    if bits >> 31 == 1 { !bits } else { bits | 1 << 31 }
}

/// The chosen exact split of a small node.
struct ExactSplit {
    cost: f32,
    /// The node's slots in the chosen order: the first `left_count` go left.
    left_count: usize,
    order: [u32; EXACT_SWEEP],
}

/// The chosen binned split of a node.
struct SahSplit {
    axis: usize,
    /// Primitives in bins `0..=last_left_bin` go left.
    last_left_bin: usize,
    /// `A(L)·n_L + A(R)·n_R` in half-area units.
    cost: f32,
    /// Bounds of the two sides.
    left: Box4,
    right: Box4,
}

/// Maps a centroid coordinate to its bin; shared by binning and partitioning so that
/// both agree exactly.
#[derive(Clone, Copy)]
struct BinMap {
    origin: f32,
    scale: f32,
    last: usize,
}

/// The three axes' [`BinMap`]s in lanes, binning a centroid on all axes at once; an axis
/// without a map bins everything into bin 0 (and is never swept).
#[derive(Clone, Copy)]
struct BinMaps {
    origin: Vec3A,
    scale: Vec3A,
    last: Vec3A,
}

impl BinMaps {
    fn new(maps: &[Option<BinMap>; 3]) -> Self {
        let lane = |f: fn(&BinMap) -> f32| Vec3A::from(maps.map(|m| m.as_ref().map_or(0.0, f)));
        Self { origin: lane(|m| m.origin), scale: lane(|m| m.scale), last: lane(|m| m.last as f32) }
    }

    /// The bins of `c` on the three axes, one byte each (bins are below
    /// [`BuildParams::MAX_BINS`]), the fourth byte unused: what `BinMap::bin` gives on
    /// each (the same product, clamped before the cast instead of after: the same bin, NaN
    /// included). Four bytes, so that the partition's copy is one store.
    #[inline(always)]
    fn bins(&self, c: Vec3A) -> [u8; 4] {
        // SSE max returns its second operand for NaN, as the saturating cast maps NaN to 0.
        let f = ((c - self.origin) * self.scale).max(Vec3A::ZERO).min(self.last);
        // SAFETY: SSE2 is part of every x86-64 CPU and enabled for this build (the cfg), so
        // the instructions exist. In `0..=last` the first truncates as the saturating
        // casts do, one instruction for the three lanes where the casts took about six a
        // lane; the two packs narrow `0..=last` to bytes unchanged (`last < 256`), three
        // instructions where taking the lanes out one by one took about eight.
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        #[allow(unsafe_code)]
        unsafe {
            use std::arch::x86_64::{_mm_cvtsi128_si32, _mm_cvttps_epi32, _mm_packs_epi32, _mm_packus_epi16};
            let lanes = _mm_cvttps_epi32(f.into());
            let words = _mm_packs_epi32(lanes, lanes);
            _mm_cvtsi128_si32(_mm_packus_epi16(words, words)).to_le_bytes()
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
        {
            let [x, y, z] = f.as_uvec3().to_array();
            [x as u8, y as u8, z as u8, 0]
        }
    }
}

impl BinMap {
    /// The bin of one coordinate: the reference that [`BinMaps::bins`] is tested against.
    #[cfg(test)]
    fn bin(&self, c: f32) -> usize {
        // `as i32` saturates (and maps NaN to 0), so no index can leave 0..=last; it is
        // cheaper than a cast to usize, and gives the same bins.
        (((c - self.origin) * self.scale) as i32).clamp(0, self.last as i32) as usize
    }
}

/// The tree over `bounds` that `params` ask for (median or binned SAH, then reinsertion),
/// its leaves costed in blocks of `block`.
///
/// Nodes of at most `whole` primitives (and at most the leaf size) stay leaves without an
/// SAH sweep: a BLAS's binned build passes the size of subtree that it gathers into one
/// leaf after the build anyway ([`Bvh::gather_leaves`]), so splitting them is work the
/// gather undoes (much of a mesh's build, as most nodes are near the leaves); `1`
/// splits as the SAH says. When reinsertion rounds run, the leaves of more than one
/// `block` are split first, as a build with `whole == block` splits them: the rounds
/// move small leaves best, and the tree they start from is then that build's, node for
/// node.
pub(super) fn build(
    bounds: &[Aabb3],
    params: &BuildParams,
    block: u32,
    whole: u32,
) -> Result<Bvh, BuildError> {
    params.check()?;
    if let BuildStrategy::Spatial { .. } = params.strategy {
        return Err(BuildError::SpatialNeedsTriangles);
    }
    if !(1..=BuildParams::MAX_LEAF_SIZE).contains(&block) {
        return Err(BuildError::InvalidLeafBlock(block));
    }
    if bounds.len() > MAX_PRIMITIVES {
        return Err(BuildError::TooManyPrimitives(bounds.len()));
    }
    let mut indices: Vec<u32> = (0..bounds.len() as u32).filter(|&i| bounds[i as usize].is_valid()).collect();
    let excluded = (bounds.len() - indices.len()) as u32;
    let shared = Shared::new(bounds, params, block, whole);
    let len = indices.len();
    let (nodes, max_depth) =
        build_subtree(&shared, &mut indices, Span { offset: 0, start: 0, end: len, depth: 0, known: None });
    // The leaves kept whole above one block are split as the build splits, once the
    // reinsertion rounds will run (only SAH leaves can be larger than one block).
    let splitter = WholeLeafSplitter { shared: &shared };
    let keeps_whole =
        whole.min(params.max_leaf_size) > block && matches!(params.strategy, BuildStrategy::BinnedSah { .. });
    let leaves = keeps_whole.then_some(WholeLeaves { larger_than: block, splitter: &splitter });
    Ok(finish(nodes, indices, bounds.len(), excluded, max_depth, params, leaves))
}

/// Splits leaves that a build over `shared` kept whole (of more than one block and at
/// most its `whole` primitives) as the build splits nodes of one block or more, so that
/// the tree becomes the one built with only nodes of one block kept whole. The leaves are
/// split on rayon's threads (with the `parallel` feature), a builder's scratch serving
/// each task's leaves in turn; each leaf's subtree is the same on any thread.
struct WholeLeafSplitter<'s> {
    shared: &'s Shared,
}

/// Leaves split per task: a leaf's split is a few thousand instructions.
#[cfg(feature = "parallel")]
const SPLIT_TASK: usize = 64;

impl LeafSplitter for WholeLeafSplitter<'_> {
    fn split_all(&self, indices: &mut [u32], leaves: &[(usize, usize, u32)]) -> Vec<Vec<BvhNode>> {
        // Each leaf's slots as a part of `indices` of its own.
        let mut parts: Vec<(&mut [u32], usize, u32)> = Vec::with_capacity(leaves.len());
        let (mut rest, mut offset) = (indices, 0);
        for &(start, len, depth) in leaves {
            let (_, tail) = std::mem::take(&mut rest).split_at_mut(start - offset);
            let (slots, tail) = tail.split_at_mut(len);
            parts.push((slots, start, depth));
            (rest, offset) = (tail, start + len);
        }
        let shared = self.shared;
        let split = |scratch: &mut Option<Scratch>, (slots, start, depth): (&mut [u32], usize, u32)| {
            let end = start + slots.len();
            let mut builder = Builder::with_scratch(shared, slots, start, scratch.take().unwrap_or_default());
            builder.whole = shared.blocks.block();
            builder.build_node(start, end, depth, None);
            let nodes = std::mem::take(&mut builder.nodes);
            *scratch = Some(builder.into_scratch());
            nodes
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            parts.into_par_iter().with_min_len(SPLIT_TASK).map_init(|| None, split).collect()
        }
        #[cfg(not(feature = "parallel"))]
        {
            let mut scratch = None;
            parts.into_iter().map(|part| split(&mut scratch, part)).collect()
        }
    }
}

/// The tree a top-down build made, after the reinsertion rounds `params` ask for (which
/// split its large leaves first, when `leaves` says how), with its build-time SAH cost:
/// the last step of every builder.
pub(super) fn finish(
    mut nodes: Vec<BvhNode>,
    mut indices: Vec<u32>,
    input_count: usize,
    excluded: u32,
    mut max_depth: u32,
    params: &BuildParams,
    leaves: Option<WholeLeaves<'_>>,
) -> Bvh {
    if let Some(depth) = super::reinsert::optimize(
        &mut nodes,
        &mut indices,
        params.reinsertion_passes,
        params.reinsertion_probe,
        leaves,
    ) {
        max_depth = depth;
    }
    // Up to 2n - 1 nodes were reserved; SAH leaves hold several primitives, so give back
    // what the tree did not use.
    nodes.shrink_to_fit();
    let mut bvh = Bvh {
        nodes: nodes.into(),
        indices: indices.into(),
        input_count: input_count as u32,
        excluded,
        max_depth,
        params: *params,
        build_sah_cost: 0.0,
    };
    bvh.build_sah_cost = bvh.sah_cost_on_threads();
    bvh
}

/// The binned build's tree over `bounds` (every box valid) before any reinsertion, its
/// root at `depth` of a larger tree (so that the depth guard counts from that tree's
/// root): its nodes, the primitives of its slots, and its deepest leaf's depth in the
/// larger tree. What the spatial builder hands a subtree where no spatial split can pay
/// any more.
pub(super) fn build_nodes(
    bounds: &[Aabb3],
    params: &BuildParams,
    block: u32,
    whole: u32,
    depth: u32,
) -> (Vec<BvhNode>, Vec<u32>, u32) {
    debug_assert!(bounds.iter().all(Aabb3::is_valid));
    let mut indices: Vec<u32> = (0..bounds.len() as u32).collect();
    let shared = Shared::new(bounds, params, block, whole);
    let len = indices.len();
    let (nodes, max_depth) =
        build_subtree(&shared, &mut indices, Span { offset: 0, start: 0, end: len, depth, known: None });
    (nodes, indices, max_depth)
}

/// Where a subtree's build stands: its slots `start..end` (the index array it is handed
/// starts at slot `offset`), its depth, and its bounds and centroid bounds when the
/// parent's SAH sweep already has them.
#[derive(Clone, Copy)]
struct Span {
    offset: usize,
    start: usize,
    end: usize,
    depth: u32,
    known: Option<SideBounds>,
}

/// Builds the subtree over `span`: its nodes, child indices local to them, and its
/// deepest leaf's depth. With the `parallel` feature a large subtree is built as a
/// `Part` tree on rayon's threads and laid out once at the end, each node copied once.
fn build_subtree(shared: &Shared, indices: &mut [u32], span: Span) -> (Vec<BvhNode>, u32) {
    #[cfg(feature = "parallel")]
    if span.end - span.start >= PARALLEL_THRESHOLD {
        let (part, max_depth) = build_part(shared, indices, span);
        return (part.into_nodes(), max_depth);
    }
    let Span { offset, start, end, depth, known } = span;
    let mut builder = Builder::new(shared, indices, offset, (2 * (end - start)).max(1));
    builder.build_node(start, end, depth, known);
    (builder.nodes, builder.max_depth)
}

/// A large subtree built on rayon's threads: the same nodes, in the same order, that
/// the sequential build makes, but held as pieces until [`Part::into_nodes`] lays them
/// out in one pass.
#[cfg(feature = "parallel")]
fn build_part(shared: &Shared, indices: &mut [u32], span: Span) -> (Part, u32) {
    let Span { offset, start, end, depth, known } = span;
    if end - start < PARALLEL_THRESHOLD {
        let (nodes, max_depth) = build_subtree(shared, indices, span);
        return (Part::Nodes(nodes), max_depth);
    }
    let (bounds, split) = Builder::new(shared, indices, offset, 1).choose_split(start, end, depth, known);
    let Some(Cut { mid, sides }) = split else {
        return (Part::Nodes(vec![BvhNode::leaf(bounds, start as u32, (end - start) as u32)]), depth);
    };
    let (left_slots, right_slots) = indices.split_at_mut(mid - offset);
    let ((left, left_depth), (right, right_depth)) = rayon::join(
        || {
            let left = Span { offset, start, end: mid, depth: depth + 1, known: sides.map(|s| s.0) };
            build_part(shared, left_slots, left)
        },
        || {
            let right = Span { offset: mid, start: mid, end, depth: depth + 1, known: sides.map(|s| s.1) };
            build_part(shared, right_slots, right)
        },
    );
    (Part::Split { bounds, children: Box::new((left, right)) }, left_depth.max(right_depth))
}

/// A subtree as built on several threads: a node list built in one piece (child
/// indices local to it), or a large inner node over two parts.
#[cfg(feature = "parallel")]
enum Part {
    Nodes(Vec<BvhNode>),
    Split { bounds: Aabb3, children: Box<(Part, Part)> },
}

#[cfg(feature = "parallel")]
impl Part {
    /// Nodes in the subtree.
    fn len(&self) -> usize {
        match self {
            Part::Nodes(nodes) => nodes.len(),
            Part::Split { children, .. } => 1 + children.0.len() + children.1.len(),
        }
    }

    /// The subtree's nodes in the sequential build's order (each node, then its left
    /// subtree, then its right), written on rayon's threads.
    fn into_nodes(self) -> Vec<BvhNode> {
        let mut out = crate::parallel::map_indices(self.len(), |_| BvhNode::leaf(Aabb3::EMPTY, 0, 0));
        self.write(&mut out, 0);
        out
    }

    /// Writes the subtree into `out`, which it fills exactly, its root at node `at`.
    fn write(self, out: &mut [BvhNode], at: u32) {
        match self {
            Part::Nodes(nodes) => {
                for (slot, node) in out.iter_mut().zip(nodes) {
                    *slot = match node.kind() {
                        NodeKind::Inner { left, right } => {
                            BvhNode::inner(node.bounds(), left + at, right + at)
                        }
                        NodeKind::Leaf(_) => node,
                    };
                }
            }
            Part::Split { bounds, children } => {
                let (left, right) = *children;
                let left_len = left.len();
                let Some((root, rest)) = out.split_first_mut() else { return };
                *root = BvhNode::inner(bounds, at + 1, at + 1 + left_len as u32);
                let (left_out, right_out) = rest.split_at_mut(left_len.min(rest.len()));
                rayon::join(
                    || left.write(left_out, at + 1),
                    || right.write(right_out, at + 1 + left_len as u32),
                );
            }
        }
    }
}

/// `⌈log2 n⌉`: the depth a median split needs below a node of `n` primitives.
#[inline]
pub(super) fn ceil_log2(n: usize) -> u32 {
    if n <= 1 { 0 } else { usize::BITS - (n - 1).leading_zeros() }
}

impl<'s, 'i> Builder<'s, 'i> {
    fn new(shared: &'s Shared, indices: &'i mut [u32], offset: usize, capacity: usize) -> Self {
        let mut builder = Self::with_scratch(shared, indices, offset, Scratch::new());
        builder.nodes.reserve(capacity);
        builder
    }

    /// A builder with no nodes yet, on `scratch`.
    fn with_scratch(shared: &'s Shared, indices: &'i mut [u32], offset: usize, scratch: Scratch) -> Self {
        let Scratch { bins, right, slot_bins } = scratch;
        Self {
            shared,
            indices,
            offset,
            nodes: Vec::new(),
            max_depth: 0,
            whole: shared.whole,
            bins,
            right,
            slot_bins,
        }
    }

    /// The scratch, for the next builder.
    fn into_scratch(self) -> Scratch {
        Scratch { bins: self.bins, right: self.right, slot_bins: self.slot_bins }
    }

    /// The index-array slots `start..end` (global slot numbers).
    #[inline(always)]
    fn slots(&self, start: usize, end: usize) -> &[u32] {
        &self.indices[start - self.offset..end - self.offset]
    }

    /// Builds the subtree over `indices[start..end]` at `depth`, whose bounds and centroid
    /// bounds are `known` when the parent's SAH sweep already has them; returns its index.
    fn build_node(&mut self, start: usize, end: usize, depth: u32, known: Option<SideBounds>) -> u32 {
        let index = self.nodes.len() as u32;
        let (bounds, split) = self.choose_split(start, end, depth, known);
        self.nodes.push(BvhNode::leaf(bounds, start as u32, (end - start) as u32));
        let Some(Cut { mid, sides }) = split else { return index };
        let left = self.build_node(start, mid, depth + 1, sides.map(|s| s.0));
        let right = self.build_node(mid, end, depth + 1, sides.map(|s| s.1));
        self.nodes[index as usize] = BvhNode::inner(bounds, left, right);
        index
    }

    /// The bounds of the node over `indices[start..end]` at `depth`, and where it is cut
    /// (`None`: it stays a leaf).
    fn choose_split(
        &mut self,
        start: usize,
        end: usize,
        depth: u32,
        known: Option<SideBounds>,
    ) -> (Aabb3, Option<Cut>) {
        self.max_depth = self.max_depth.max(depth);
        let (bounds4, centroid_bounds4) = known.unwrap_or_else(|| self.range_bounds(start, end));
        let (bounds, centroid_bounds) = (bounds4.to_aabb(), centroid_bounds4.to_aabb());
        let count = end - start;
        let max_leaf = self.shared.params.max_leaf_size as usize;
        if count <= 1 || (count <= self.whole as usize && count <= max_leaf) {
            return (bounds, None);
        }
        // The depth guard: once SAH splits have used up the slack, median splits (which
        // halve the count) take over, so no input can push a leaf past MAX_DEPTH.
        let must_balance = depth + ceil_log2(count) + 1 >= MAX_DEPTH;
        let cut = match self.shared.params.strategy {
            // Small nodes whose sides become leaves: every position, not the bins' planes.
            BuildStrategy::BinnedSah { .. } if !must_balance && self.shared.sweeps_exactly(count) => {
                match self.exact_split(start, end) {
                    Some(split) => {
                        let leaf_cost = self.shared.tested(count as u32) * bounds.half_area();
                        if count <= max_leaf && leaf_cost <= bounds.half_area() + split.cost {
                            return (bounds, None);
                        }
                        let (left, right) = split.order[..count].split_at(split.left_count);
                        let sides = (self.side_bounds(left), self.side_bounds(right));
                        self.slots_mut(start, end).copy_from_slice(&split.order[..count]);
                        Cut { mid: start + split.left_count, sides: Some(sides) }
                    }
                    None if count <= max_leaf => return (bounds, None),
                    None => Cut { mid: start + count / 2, sides: None },
                }
            }
            BuildStrategy::BinnedSah { bins } if !must_balance => {
                // A node of n primitives fills at most n bins: sweeping more is wasted work,
                // and most nodes are small.
                let bins = (bins as usize).min(count.max(2));
                match self.best_sah_split(start, end, &centroid_bounds, bins) {
                    Some(split) => {
                        // Costs in half-area units; C_t = C_i = 1 (see the module docs).
                        let leaf_cost = self.shared.tested(count as u32) * bounds.half_area();
                        let split_cost = bounds.half_area() + split.cost;
                        if count <= max_leaf && leaf_cost <= split_cost {
                            return (bounds, None);
                        }
                        let (mid, [left, right]) = self.partition(start, end, &split);
                        Cut { mid, sides: Some(((split.left, left), (split.right, right))) }
                    }
                    // All centroids coincide: nothing to tell them apart, so halve by index.
                    None if count <= max_leaf => return (bounds, None),
                    None => Cut { mid: start + count / 2, sides: None },
                }
            }
            // The object-median split, and the depth guard's.
            _ => {
                if count <= max_leaf {
                    return (bounds, None);
                }
                Cut { mid: self.median_split(start, end, &centroid_bounds), sides: None }
            }
        };
        (bounds, Some(cut))
    }

    /// The cheapest split of a small node over every position in centroid order on each
    /// axis (ties by primitive index), where bins would offer only a few; `None` when
    /// all centroids coincide.
    fn exact_split(&self, start: usize, end: usize) -> Option<ExactSplit> {
        let shared = self.shared;
        let slots = self.slots(start, end);
        let n = slots.len();
        let mut best: Option<ExactSplit> = None;
        let mut keyed = [0u64; EXACT_SWEEP];
        let mut right = [0.0f32; EXACT_SWEEP];
        let id = |key: u64| key as u32 as usize;
        let blocks = shared.blocks;
        for axis in 0..3 {
            for (k, &i) in keyed.iter_mut().zip(slots) {
                let c = shared.bounds[i as usize].doubled_centroid();
                *k = (u64::from(ordered_bits(c[axis])) << 32) | u64::from(i);
            }
            // One integer per primitive, its centroid above its id: an order with no
            // ties, so the split is the same whatever order the slots came in.
            keyed[..n].sort_unstable();
            let keyed = &keyed[..n];
            if keyed[0] >> 32 == keyed[n - 1] >> 32 {
                continue;
            }
            let mut acc = Box4::EMPTY;
            for k in (1..n).rev() {
                acc = acc.union(shared.bounds[id(keyed[k])]);
                right[k] = acc.half_area() * blocks.cost((n - k) as u32);
            }
            let mut left = Box4::EMPTY;
            let mut improved = false;
            for k in 1..n {
                left = left.union(shared.bounds[id(keyed[k - 1])]);
                let cost = left.half_area() * blocks.cost(k as u32) + right[k];
                if best.as_ref().is_none_or(|b| cost < b.cost) {
                    best = Some(ExactSplit { cost, left_count: k, order: [0; EXACT_SWEEP] });
                    improved = true;
                }
            }
            if improved && let Some(best) = best.as_mut() {
                for (o, &k) in best.order.iter_mut().zip(keyed.iter()) {
                    *o = id(k) as u32;
                }
            }
        }
        best
    }

    /// The bounds and centroid bounds of the primitives `ids`.
    fn side_bounds(&self, ids: &[u32]) -> SideBounds {
        let shared = self.shared;
        ids.iter().fold((Box4::EMPTY, Box4::EMPTY), |(b, c), &i| {
            let own = shared.bounds[i as usize];
            (b.union(own), c.grow(own.doubled_centroid()))
        })
    }

    fn slots_mut(&mut self, start: usize, end: usize) -> &mut [u32] {
        &mut self.indices[start - self.offset..end - self.offset]
    }

    fn range_bounds(&self, start: usize, end: usize) -> (Box4, Box4) {
        let mut bounds = Box4::EMPTY;
        let mut centroids = Box4::EMPTY;
        for &i in self.slots(start, end) {
            bounds = bounds.union(self.shared.bounds[i as usize]);
            centroids = centroids.grow(self.shared.bounds[i as usize].doubled_centroid());
        }
        (bounds, centroids)
    }

    /// The object-median split: order by centroid on the widest centroid axis (ties by
    /// primitive index) and cut at `len / 2`. A selection gives the same two halves as a
    /// full sort in O(n); halves that become leaves are then sorted so that each leaf's
    /// order is exactly that of the full sort too.
    fn median_split(&mut self, start: usize, end: usize, centroid_bounds: &Aabb3) -> usize {
        let axis = centroid_bounds.largest_axis();
        let boxes = &self.shared.bounds;
        let key = |i: u32| boxes[i as usize].doubled_centroid()[axis];
        let order = |a: &u32, b: &u32| -> Ordering { key(*a).total_cmp(&key(*b)).then(a.cmp(b)) };
        let max_leaf = self.shared.params.max_leaf_size as usize;
        let slice = &mut self.indices[start - self.offset..end - self.offset];
        let half = slice.len() / 2;
        slice.select_nth_unstable_by(half, order);
        let (lower, upper) = slice.split_at_mut(half);
        for side in [lower, upper] {
            if side.len() <= max_leaf {
                side.sort_unstable_by(order);
            }
        }
        start + half
    }

    /// The map of `bins` bins over `centroid_bounds` (of doubled centroids) on `axis`:
    /// the extent is taken of the halves, which cannot overflow where the doubled one
    /// would, and the scale halved to match.
    fn bin_map(centroid_bounds: &Aabb3, axis: usize, bins: usize) -> Option<BinMap> {
        let extent = centroid_bounds.max[axis] * 0.5 - centroid_bounds.min[axis] * 0.5;
        let scale = bins as f32 * 0.5 / extent;
        (extent > 0.0 && scale.is_finite()).then_some(BinMap {
            origin: centroid_bounds.min[axis],
            scale,
            last: bins - 1,
        })
    }

    fn best_sah_split(
        &mut self,
        start: usize,
        end: usize,
        centroid_bounds: &Aabb3,
        bins: usize,
    ) -> Option<SahSplit> {
        let maps = [0, 1, 2].map(|axis| Self::bin_map(centroid_bounds, axis, bins));
        if maps.iter().all(Option::is_none) {
            return None;
        }
        let slots = &self.indices[start - self.offset..end - self.offset];
        let shared = self.shared;
        let lanes = BinMaps::new(&maps);
        // One pass over the primitives bins all three axes (axis k uses entries
        // `k * stride ..`): each box and centroid is loaded once, not three times. Each
        // slot's bins are kept for the partition.
        let fill = |binned: &mut AxisBins, slots: &[u32], slot_bins: &mut [[u8; 4]]| {
            // The tables as local slices: their addresses and lengths stay in registers,
            // where reading them through `shared` reloaded them for every primitive.
            let boxes = shared.bounds.as_slice();
            for (&i, kept) in slots.iter().zip(slot_bins) {
                let b = boxes[i as usize];
                let c = b.doubled_centroid();
                let k = lanes.bins(c);
                for (axis, &bin) in k[..3].iter().enumerate() {
                    // A bin is at most `last < MAX_BINS`: the mask changes nothing, and
                    // lets the index go unchecked.
                    let bin = &mut binned[axis][bin as usize & (MAX_BINS - 1)];
                    bin.bounds = bin.bounds.union(b);
                    bin.count += 1;
                }
                *kept = k;
            }
        };
        // Reused scratch: clearing only `bins` entries per axis keeps small nodes cheap.
        for axis in 0..3 {
            self.bins[axis][..bins].fill(Bin::EMPTY);
        }
        if self.slot_bins.len() < slots.len() {
            self.slot_bins.resize(slots.len(), [0; 4]);
        }
        let slot_bins = &mut self.slot_bins[..slots.len()];
        #[cfg(feature = "parallel")]
        if slots.len() >= PARALLEL_THRESHOLD {
            // Bins merge exactly (unions and counts), so chunking changes nothing.
            use rayon::prelude::*;
            let merged = slots
                .par_chunks(PARALLEL_THRESHOLD)
                .zip(slot_bins.par_chunks_mut(PARALLEL_THRESHOLD))
                .map(|(chunk, kept)| {
                    let mut local = Box::new([[Bin::EMPTY; MAX_BINS]; 3]);
                    fill(&mut local, chunk, kept);
                    local
                })
                .reduce(
                    || Box::new([[Bin::EMPTY; MAX_BINS]; 3]),
                    |mut a, b| {
                        a.iter_mut().flatten().zip(b.iter().flatten()).for_each(|(x, y)| x.merge(y));
                        a
                    },
                );
            self.bins = merged;
        } else {
            fill(&mut self.bins, slots, slot_bins);
        }
        #[cfg(not(feature = "parallel"))]
        fill(&mut self.bins, slots, slot_bins);
        let mut best: Option<SahSplit> = None;
        let blocks = shared.blocks;
        for (axis, map) in maps.iter().enumerate() {
            if map.is_none() {
                continue;
            }
            let binned = &self.bins[axis][..bins];
            // Right-to-left sweep: everything right of each split plane.
            let right = &mut self.right[..bins];
            let mut acc = Bin::EMPTY;
            for b in (1..bins).rev() {
                acc.merge(&binned[b]);
                right[b] = acc;
            }
            let mut left = Bin::EMPTY;
            for b in 0..bins - 1 {
                left.merge(&binned[b]);
                let r = &right[b + 1];
                if left.count == 0 || r.count == 0 {
                    continue;
                }
                let cost = left.bounds.half_area() * blocks.cost(left.count)
                    + r.bounds.half_area() * blocks.cost(r.count);
                if best.as_ref().is_none_or(|s| cost < s.cost) {
                    best =
                        Some(SahSplit { axis, last_left_bin: b, cost, left: left.bounds, right: r.bounds });
                }
            }
        }
        best
    }

    /// Moves the slots whose bin on the split axis is at most `last_left_bin` to the
    /// front, reading the bins the SAH pass kept; returns where the right side starts,
    /// and the two sides' centroid bounds.
    fn partition(&mut self, start: usize, end: usize, split: &SahSplit) -> (usize, [Box4; 2]) {
        let slice = &mut self.indices[start - self.offset..end - self.offset];
        let kept = &self.slot_bins[..slice.len()];
        let boxes = &self.shared.bounds;
        let axis = split.axis;
        let mut left = 0;
        let mut sides = [Box4::EMPTY; 2];
        // Slot `i` is still the one binned at `i` when the scan reaches it: swaps only
        // touch positions already scanned.
        for (i, bins) in kept.iter().enumerate() {
            let c = boxes[slice[i] as usize].doubled_centroid();
            if bins[axis] as usize <= split.last_left_bin {
                sides[0] = sides[0].grow(c);
                slice.swap(left, i);
                left += 1;
            } else {
                sides[1] = sides[1].grow(c);
            }
        }
        (start + left, sides)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mask that rounds to whole power-of-two blocks gives the division's value, bit
    /// for bit, small counts and counts past `f32`'s exact integers alike.
    #[test]
    fn leaf_blocks_round_as_the_division_does() {
        let counts = (0u32..300).chain([(1 << 24) - 1, 1 << 24, (1 << 24) + 1, (1 << 30) - 3, 1 << 30]);
        for count in counts {
            for block in 1..=BuildParams::MAX_LEAF_SIZE {
                let want = count.div_ceil(block) as f32 * block as f32;
                let got = LeafBlocks::new(block).cost(count);
                assert_eq!(got.to_bits(), want.to_bits(), "{count} in blocks of {block}");
            }
        }
    }
    use glam::Vec3;

    /// A binned subtree handed off deep in a larger tree counts its depth from that
    /// tree's root: on spacing that makes every SAH split peel one box off, it runs into
    /// the depth guard sooner, and no leaf passes `MAX_DEPTH`.
    #[test]
    fn binned_subtrees_count_depth_from_the_larger_tree() {
        let boxes: Vec<Aabb3> = (0..3000)
            .map(|i| {
                let x = 2f32.powi(i % 60) + i as f32;
                Aabb3::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x * 1.0001 + 1.0, 1.0, 1.0))
            })
            .collect();
        let params = BuildParams::sah().with_max_leaf_size(1).with_bins(64);
        let (_, _, alone) = build_nodes(&boxes, &params, 1, 1, 0);
        assert!(alone > 16, "the input must drive SAH past the balanced depth (12): {alone}");
        let (nodes, slots, deep) = build_nodes(&boxes, &params, 1, 1, 50);
        assert!((50..=MAX_DEPTH).contains(&deep), "depth {deep}");
        assert_eq!((slots.len(), nodes.len()), (3000, 5999));
    }

    /// Building in parts on rayon's threads gives the sequential builder's nodes, slot
    /// order and depth, bit for bit.
    #[cfg(feature = "parallel")]
    #[test]
    fn building_in_parts_equals_the_sequential_build() {
        let boxes = crate::generate::random_boxes(40_000, 100.0, 1.5, 11);
        for params in [BuildParams::sah(), BuildParams::median(), BuildParams::sah().with_max_leaf_size(2)] {
            let shared = Shared::new(&boxes, &params, 1, 1);
            let mut in_parts: Vec<u32> = (0..boxes.len() as u32).collect();
            let mut in_order = in_parts.clone();
            let len = in_parts.len();
            let (nodes, depth) = build_subtree(
                &shared,
                &mut in_parts,
                Span { offset: 0, start: 0, end: len, depth: 0, known: None },
            );
            let mut sequential = Builder::new(&shared, &mut in_order, 0, 2 * len);
            sequential.build_node(0, len, 0, None);
            assert!(nodes == sequential.nodes, "{params:?}: the nodes differ");
            assert_eq!(depth, sequential.max_depth, "{params:?}");
            assert_eq!(in_parts, in_order, "{params:?}: the slot order differs");
        }
    }

    proptest::proptest! {
        /// A tree built with the nodes of up to eight primitives kept whole, its leaves of
        /// more than one block then split (what a BLAS's build does before reinsertion
        /// rounds), is the tree built with only nodes of one block kept whole, node for
        /// node and slot for slot: random boxes, and boxes from a coarse grid (shared
        /// centroids, coinciding boxes), in blocks of four and of one.
        #[test]
        fn splitting_the_whole_leaves_gives_the_finer_build(
            count in 1usize..600,
            seed in 0u64..1000,
            grid in proptest::bool::ANY,
            block in proptest::sample::select(vec![1u32, 4]),
            leaf in proptest::sample::select(vec![4u32, 8]),
        ) {
            let mut boxes = crate::generate::random_boxes(count, 20.0, 3.0, seed);
            if grid {
                for b in &mut boxes {
                    *b = Aabb3::new(b.min.round(), b.min.round() + crate::Vec3::ONE);
                }
            }
            let params = BuildParams::sah().with_max_leaf_size(leaf);
            let whole = |keep: u32| {
                let shared = Shared::new(&boxes, &params, block, keep);
                let mut indices: Vec<u32> = (0..boxes.len() as u32).collect();
                let span = Span { offset: 0, start: 0, end: boxes.len(), depth: 0, known: None };
                let (nodes, _) = build_subtree(&shared, &mut indices, span);
                (shared, nodes, indices)
            };
            let (_, fine, fine_indices) = whole(block);
            let (shared, coarse, coarse_indices) = whole(8);
            let splitter = WholeLeafSplitter { shared: &shared };
            let leaves = WholeLeaves { larger_than: block, splitter: &splitter };
            let (split, split_indices, _) = super::super::whole_leaves::split_layout(&coarse, &coarse_indices, leaves);
            proptest::prop_assert!(split == fine, "the nodes differ");
            proptest::prop_assert_eq!(split_indices, fine_indices);
        }
    }

    proptest::proptest! {
        /// Reinsertion over a tree with leaves of up to eight primitives, told to split
        /// them, ends where it ends over the same tree split first, node for node and slot
        /// for slot, wherever it changes the tree (always with rounds asked for); with the
        /// probe alone it may instead leave the tree as it was, untouched, when the probe
        /// over the whole leaves finds too little. Trees as the build makes them with such
        /// leaves kept whole, and shuffled ones, over boxes among which a few floors lie
        /// across the world (where the probes call for rounds in most cases).
        #[test]
        fn rounds_over_whole_leaves_end_as_over_the_tree_split_first(
            count in 1usize..1500,
            seed in 0u64..1000,
            passes in 0u32..3,
            shuffled in proptest::bool::ANY,
        ) {
            let mut boxes = crate::generate::random_boxes(count, 20.0, 2.0, seed);
            // A few floors across the world among small boxes, as a room's floor and walls
            // among its furniture: what top-down splits place worst, and rounds fix.
            let wide = crate::Vec3::new(20.0, 0.0, 20.0);
            for b in boxes.iter_mut().step_by(50) {
                *b = Aabb3::new(b.min - wide, b.max + wide);
            }
            let params = BuildParams::sah().with_reinsertion(passes);
            let shared = Shared::new(&boxes, &params, 4, 8);
            let (mut whole, mut whole_indices) = if shuffled {
                super::super::reinsert::tests::shuffled_tree(&boxes, seed, 8)
            } else {
                let mut indices: Vec<u32> = (0..boxes.len() as u32).collect();
                let span = Span { offset: 0, start: 0, end: boxes.len(), depth: 0, known: None };
                (build_subtree(&shared, &mut indices, span).0, indices)
            };
            let (as_built, as_built_indices) = (whole.clone(), whole_indices.clone());
            let splitter = WholeLeafSplitter { shared: &shared };
            let leaves = WholeLeaves { larger_than: 4, splitter: &splitter };
            let (mut split, mut split_indices, _) =
                super::super::whole_leaves::split_layout(&whole, &whole_indices, leaves);
            super::super::reinsert::optimize(&mut split, &mut split_indices, passes, true, None);
            let splitter = WholeLeafSplitter { shared: &shared };
            let leaves = WholeLeaves { larger_than: 4, splitter: &splitter };
            let changed =
                super::super::reinsert::optimize(&mut whole, &mut whole_indices, passes, true, Some(leaves));
            if changed.is_some() || passes > 0 {
                proptest::prop_assert!(whole == split, "the nodes differ from the split tree's");
                proptest::prop_assert_eq!(whole_indices, split_indices);
            } else {
                proptest::prop_assert!(whole == as_built, "the tree as built was changed");
                proptest::prop_assert_eq!(whole_indices, as_built_indices);
            }
        }
    }

    /// The brute-force twin of [`Builder::exact_split`]: per axis, the primitives sorted
    /// by centroid (ties by id), every cut's cost from unions made afresh; the first
    /// cheapest on the lowest axis wins, as in the sweep.
    fn exact_by_brute_force(shared: &Shared, ids: &[u32]) -> Option<(f32, usize, Vec<u32>)> {
        let mut best: Option<(f32, usize, Vec<u32>)> = None;
        for axis in 0..3 {
            let mut order = ids.to_vec();
            let key = |i: u32| shared.bounds[i as usize].doubled_centroid()[axis];
            order.sort_by(|&a, &b| key(a).total_cmp(&key(b)).then(a.cmp(&b)));
            if key(order[0]).to_bits() == key(order[order.len() - 1]).to_bits() {
                continue;
            }
            for k in 1..order.len() {
                let side = |part: &[u32]| {
                    part.iter().fold(Box4::EMPTY, |b, &i| b.union(shared.bounds[i as usize])).half_area()
                        * shared.tested(part.len() as u32)
                };
                let cost = side(&order[..k]) + side(&order[k..]);
                if best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, k, order.clone()));
                }
            }
        }
        best
    }

    proptest::proptest! {
        /// The exact sweep finds the brute force's cut, cost and order, bit for bit: on
        /// boxes from a coarse grid (shared centroids, coinciding axes, all centroids in
        /// one point) and on arbitrary ones.
        #[test]
        fn the_exact_sweep_is_the_cheapest_cut(
            corners in proptest::collection::vec(
                (proptest::array::uniform3(-3i32..3), proptest::array::uniform3(0i32..3), -1e3f32..1e3),
                9..=16,
            ),
            coarse in proptest::bool::ANY,
        ) {
            let bounds: Vec<Aabb3> = corners
                .iter()
                .map(|&(lo, size, v)| {
                    let lo = Vec3::new(lo[0] as f32, lo[1] as f32, lo[2] as f32);
                    let lo = if coarse { lo } else { lo * v };
                    Aabb3::new(lo, lo + Vec3::new(size[0] as f32, size[1] as f32, size[2] as f32))
                })
                .collect();
            let shared = Shared::new(&bounds, &BuildParams::sah(), 4, 4);
            proptest::prop_assert!(shared.sweeps_exactly(bounds.len()));
            let mut indices: Vec<u32> = (0..bounds.len() as u32).rev().collect();
            let builder = Builder::new(&shared, &mut indices, 0, 0);
            let got = builder.exact_split(0, bounds.len());
            let want = exact_by_brute_force(&shared, &(0..bounds.len() as u32).rev().collect::<Vec<_>>());
            match (got, want) {
                (None, None) => {}
                (Some(g), Some((cost, k, order))) => {
                    proptest::prop_assert_eq!(g.cost.to_bits(), cost.to_bits());
                    proptest::prop_assert_eq!(g.left_count, k);
                    proptest::prop_assert_eq!(&g.order[..bounds.len()], &order[..]);
                }
                (g, w) => proptest::prop_assert!(false, "sweep {:?}, brute force {:?}", g.map(|g| g.cost), w.map(|w| w.0)),
            }
        }
    }

    /// The three-lane binning gives each axis the bin of the scalar map, at the edges,
    /// outside the range and for NaN too.
    #[test]
    fn lane_bins_equal_the_scalar_map() {
        let bounds = Aabb3::new(Vec3::new(-1.0, 0.0, 3.0), Vec3::new(1.0, 0.0, 1e7));
        for bins in [2usize, 8, 16, 64] {
            let maps = [0, 1, 2].map(|axis| Builder::bin_map(&bounds, axis, bins));
            assert!(maps[1].is_none(), "a flat axis has no map");
            let lanes = BinMaps::new(&maps);
            let mut state = 1u32;
            let mut next = || {
                state = state.wrapping_mul(1664525).wrapping_add(1013904223);
                (state >> 8) as f32 / (1 << 24) as f32
            };
            let special = [f32::NAN, -1.0, 1.0, 3.0, 1e7, 1e7f32.next_up(), -1e30, 1e30, 0.0, -0.0];
            for k in 0..2000 {
                let pick = |v: f32, lo: f32, hi: f32| {
                    if k < special.len() { special[k] } else { lo + (hi - lo) * v }
                };
                let c = Vec3::new(pick(next(), -1.5, 1.5), 0.0, pick(next(), 0.0, 1.1e7));
                let got = lanes.bins(c.into());
                for axis in [0, 2] {
                    let want = maps[axis].as_ref().map(|m| m.bin(c[axis]));
                    assert_eq!(Some(usize::from(got[axis])), want, "axis {axis}, {c:?}, {bins} bins");
                }
                assert_eq!(got[1], 0);
            }
        }
    }
}
