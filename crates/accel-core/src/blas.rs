//! The triangle BLAS: a BVH over one mesh's triangles with exact ray and box queries.

#[cfg(target_arch = "x86_64")]
use crate::bvh::{Avx, AvxRayTest};
use crate::bvh::{
    BuildError, BuildParams, BuildStrategy, Bvh, Frustum, LaneTest, NO_SOURCE, NoStats, PACKET_LANES,
    PacketRays, RAY_LEAF_GATHER, TraversalStats, WideBvh, WideRayTest, leaf_packets,
};
use crate::file::Slab;
use crate::packet::{Leaf, LeafTest, PacketRay, RaysOfPacket, TrianglePacket, WatertightPacketRay};
#[cfg(target_arch = "x86_64")]
use crate::packet_avx::{PacketRay8, WatertightPacketRay8};

mod copies;
mod stored;
use crate::parallel;
use crate::query::{MIN_PACKET_RAYS, PACKET_RAYS, coherent, may_be_coherent};
use crate::query::{
    Placement, QueryIter, QueryResult, SliceSink, Slots, cross_leaf_pairs, shape_queries, slot_pairs,
    visit_slots,
};
use crate::triangle::{Intersector, Triangle, TriangleHit};
use crate::update::UpdateError;
use crate::{Aabb3, Affine3A, Ray, Shape};
pub(crate) use copies::Copies;
use glam::Vec3;
use std::sync::OnceLock;

/// What a slot holds once its triangle has become unusable in a refit: NaN corners make
/// every test reject it (NaN bounds overlap nothing, NaN determinants are refused). It is
/// the padding lanes' triangle, bit for bit, which is what a load accepts in its place.
const NEVER_HIT: Triangle = crate::packet::EMPTY_LANE;

/// A ray's hit on a mesh: which triangle, where along the ray, where on the triangle.
///
/// The one hit of the crate, in layers: [`TriangleHit`] is a hit on one triangle (no id),
/// `Hit` adds the triangle's id in its mesh (what a [`TriangleBlas`] returns),
/// [`SceneHit`](crate::SceneHit) adds the instance (what a [`Scene`](crate::Scene)
/// returns), and [`PathHit`](crate::PathHit) adds where along a path (what
/// [`Scene::trace_path`](crate::Scene::trace_path) returns).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter (a distance when the direction has unit length).
    pub t: f32,
    /// Barycentric weight of the triangle's `v1`.
    pub u: f32,
    /// Barycentric weight of the triangle's `v2`.
    pub v: f32,
    /// Index of the triangle in the mesh as given to the build.
    pub triangle: u32,
}

/// A BVH over one mesh's triangles.
///
/// Triangles are stored once, four to a packet in the wide view's leaf order, so a leaf's
/// triangles are contiguous in memory; [`Hit::triangle`] and query results use the ids of
/// the input order. The binary tree ends where the rays' leaves end: a subtree the build
/// makes of at most 8 triangles is one leaf (up to `max_leaf_size` where that is more),
/// since the ray walks test such a subtree's triangles together anyway. Triangles with
/// NaN or infinite corners and [degenerate](Triangle::is_degenerate) ones (zero area,
/// collinear, slivers) are left out of the build and counted by `bvh().excluded()`: they
/// are never hit and never returned.
///
/// ```
/// use accel_core::{Aabb3, BuildParams, Ray, TriangleBlas, Vec3};
/// // A unit square in the z = 0 plane, as two triangles.
/// let vertices = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
/// let blas = TriangleBlas::from_indexed(&vertices, &[[0, 1, 2], [0, 2, 3]], &BuildParams::sah())?;
/// let hit = blas.closest_hit(&Ray::new(Vec3::new(0.25, 0.75, 1.0), -Vec3::Z)).unwrap();
/// assert_eq!((hit.t, hit.triangle), (1.0, 1));
/// assert!(blas.any_hit(&Ray::new(Vec3::new(2.0, 0.5, 1.0), -Vec3::Z)).is_none());
/// // Shape queries: the triangles that cross a box (exactly, not by their bounds).
/// let corner = Aabb3::new(Vec3::new(0.8, 0.0, -1.0), Vec3::new(1.0, 0.1, 1.0));
/// assert_eq!(blas.iter(corner).collect::<Vec<u32>>(), [0]);
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Debug)]
pub struct TriangleBlas {
    bvh: Bvh,
    /// The 8-wide view of `bvh` that ray queries walk (derived, refitted with it).
    wide: WideBvh,
    /// The triangles, four to a packet in slot order (the tree is
    /// [aligned](Bvh::align_leaves) to packets, so slot `s` is lane `s % 4` of packet
    /// `s / 4`, and padding slots hold the empty lane): what its leaf tests read, and the
    /// only copy the BLAS keeps (rewritten by every refit). A hit's id is its slot's
    /// index in `bvh`.
    packets: Slab<TrianglePacket>,
    /// Per input id, the slot of its triangle (`NO_SOURCE` for an excluded one): how
    /// [`TriangleBlas::triangle`] answers in the user's order. Made from the tree's
    /// indices by the first call that needs it, not by the build or the load: rays and
    /// shape queries never read it, so a BLAS that is only traced does not hold it.
    slot_of: OnceLock<Box<[u32]>>,
    /// The input ids the build left out (unusable triangles), in order: with the slots'
    /// ids they name every input id once, so a saved BLAS's input count is bounded by
    /// what its file holds (and with it the id map and every pass over the ids).
    excluded: Slab<u32>,
    /// The slots of triangles that [spatial splits](crate::BuildStrategy::Spatial) put in
    /// more than one leaf (derived from the tree, never saved; empty without them): how
    /// shape and pair queries name each triangle once.
    copies: Copies,
    intersector: Intersector,
}

/// Two BLASes are equal when they hold the same tree, wide view, triangles and test;
/// whether either has made its id map yet does not count (it is the tree's inverse).
impl PartialEq for TriangleBlas {
    fn eq(&self, other: &Self) -> bool {
        // `copies` is derived from the tree.
        self.bvh == other.bvh
            && self.wide == other.wide
            && self.packets == other.packets
            && self.excluded[..] == other.excluded[..]
            && self.intersector == other.intersector
    }
}

impl crate::query::iter_sealed::Sealed for TriangleBlas {}

impl Slots for TriangleBlas {
    #[inline]
    fn slot_bvh(&self) -> &Bvh {
        &self.bvh
    }
    #[inline]
    fn slot_touches<Q: Shape>(&self, slot: usize, shape: &Q) -> bool {
        shape.touches_triangle(&self.slot_triangle(slot)) && self.reports_copy(slot, |b| shape.may_touch(b))
    }
}

impl TriangleBlas {
    /// Triangles one leaf test takes at a time (a packet's lanes). The build counts its
    /// leaves in these blocks ([`Bvh::build_in_blocks`]), so that few lanes are padding.
    pub const PACKET_TRIANGLES: u32 = PACKET_LANES as u32;

    /// Builds over a triangle soup (triangle `i` is `triangles[i]`). With
    /// [spatial splits](crate::BuildStrategy::Spatial) a triangle may sit in several
    /// leaves; every query still answers for it once.
    pub fn from_triangles(triangles: &[Triangle], params: &BuildParams) -> Result<Self, BuildError> {
        let bounds = usable_bounds(triangles);
        // Nodes the gather below makes one leaf stay leaves: it would undo any split of
        // them. The binned build splits them afterwards where reinsertion rounds run,
        // which move small leaves best; the spatial build keeps only nodes of one packet
        // whole, as its rounds get no such split.
        let whole = match params.strategy {
            BuildStrategy::Spatial { .. } => Self::PACKET_TRIANGLES,
            _ => RAY_LEAF_GATHER as u32,
        };
        let mut bvh = Bvh::build_triangles_over(triangles, &bounds, params, Self::PACKET_TRIANGLES, whole)?;
        // The binary tree ends where the rays' leaves end: no walk reads further. Its slots
        // become the packets' lanes: each leaf starts a packet, padding between.
        bvh.gather_leaves(RAY_LEAF_GATHER);
        bvh.align_leaves(PACKET_LANES);
        // Gathers that are pure functions of their index run on rayon's threads where
        // available (see `parallel`), and independent steps side by side.
        let (wide, packets) = parallel::join(
            || WideBvh::from_aligned_bvh(&bvh),
            || {
                parallel::map(packet_ids(&bvh), |ids| {
                    TrianglePacket::new(ids.map(|id| triangles.get(id as usize)))
                })
            },
        );
        // What `usable_bounds` leaves empty, and so every build leaves out.
        let excluded: Vec<u32> =
            (0..bounds.len() as u32).filter(|&i| !bounds[i as usize].is_valid()).collect();
        Ok(Self {
            copies: Copies::of(&bvh),
            bvh,
            wide,
            packets: packets.into(),
            slot_of: OnceLock::new(),
            excluded: excluded.into(),
            intersector: Intersector::default(),
        })
    }

    /// Builds over an indexed mesh; an index past `vertices` is an error, not a panic.
    pub fn from_indexed(
        vertices: &[Vec3],
        indices: &[[u32; 3]],
        params: &BuildParams,
    ) -> Result<Self, BuildError> {
        let triangles = Triangle::from_indexed(vertices, indices)?;
        Self::from_triangles(&triangles, params)
    }

    /// Refits to moved triangles (triangle `i` is now `triangles[i]`, in input order),
    /// keeping the tree; no allocation. Triangles excluded at build time stay out; one that
    /// has become unusable (NaN, degenerate) stays in its leaf but is never hit or
    /// returned. Check [`Bvh::sah_growth`] to decide when to rebuild instead.
    pub fn refit(&mut self, triangles: &[Triangle]) -> Result<(), UpdateError> {
        if triangles.len() != self.bvh.input_count() {
            return Err(UpdateError::CountMismatch { given: triangles.len(), built: self.bvh.input_count() });
        }
        let (indices, packets) = (self.bvh.indices(), self.packets.vec_mut());
        for (slot, &id) in indices.iter().enumerate().filter(|(_, id)| **id != NO_SOURCE) {
            let t = triangles[id as usize];
            put_triangle(packets, slot, if t.is_usable() { &t } else { &NEVER_HIT });
        }
        self.refit_structures();
        Ok(())
    }

    /// [`Self::refit`] for an indexed mesh whose vertices moved; an index past `vertices`
    /// is an error (and then nothing changes). No allocation.
    pub fn refit_indexed(&mut self, vertices: &[Vec3], indices: &[[u32; 3]]) -> Result<(), UpdateError> {
        if indices.len() != self.bvh.input_count() {
            return Err(UpdateError::CountMismatch { given: indices.len(), built: self.bvh.input_count() });
        }
        if let Some((triangle, &index)) = indices
            .iter()
            .enumerate()
            .find_map(|(t, idx)| idx.iter().find(|&&i| i as usize >= vertices.len()).map(|i| (t, i)))
        {
            return Err(BuildError::IndexOutOfRange { triangle, index, vertex_count: vertices.len() }.into());
        }
        let (slots, packets) = (self.bvh.indices(), self.packets.vec_mut());
        for (slot, &id) in slots.iter().enumerate().filter(|(_, id)| **id != NO_SOURCE) {
            let [a, b, c] = indices[id as usize];
            let t = Triangle::new(vertices[a as usize], vertices[b as usize], vertices[c as usize]);
            put_triangle(packets, slot, if t.is_usable() { &t } else { &NEVER_HIT });
        }
        self.refit_structures();
        Ok(())
    }

    /// Carries the slots' new triangles into the boxes.
    fn refit_structures(&mut self) {
        let packets = &self.packets[..];
        let slot_box = |slot: usize| packets[slot / PACKET_LANES].get(slot % PACKET_LANES).bounds();
        self.bvh.refit_slots(slot_box);
        self.wide.refit(slot_box);
    }

    /// The same BLAS with another ray–triangle test.
    pub fn with_intersector(mut self, intersector: Intersector) -> Self {
        self.intersector = intersector;
        self
    }

    /// The ray–triangle test in use.
    #[inline]
    pub fn intersector(&self) -> Intersector {
        self.intersector
    }

    /// The underlying BVH: the build's tree with its subtrees of at most 8 triangles
    /// gathered into leaves (see the type's documentation), which its statistics describe.
    #[inline]
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// Triangle `id` (the input order, as hits and queries name it) as the BLAS holds
    /// it, or `None` for an id past the mesh or a triangle left out of the build. After a
    /// refit that made it unusable, its corners are NaN (it is never hit). With it a hit's
    /// geometric normal is `blas.triangle(hit.triangle)?.normal()`. The first call makes
    /// the map from ids to slots (4 bytes a triangle, one allocation, thread-safe); every
    /// call after it is a lookup that allocates nothing.
    #[inline]
    pub fn triangle(&self, id: u32) -> Option<Triangle> {
        let slot = *self.slot_of().get(id as usize)?;
        (slot != NO_SOURCE).then(|| self.slot_triangle(slot as usize))
    }

    /// Triangles the BLAS was built over (excluded ones included).
    #[inline]
    pub fn triangle_count(&self) -> usize {
        self.bvh.input_count()
    }

    /// Bounds of the mesh.
    #[inline]
    pub fn bounds(&self) -> Aabb3 {
        self.bvh.bounds()
    }

    /// Bytes held: binary and wide nodes, indices (the slots' ids), the triangle packets,
    /// the ids the build left out, the table of copies spatial splits made, and the map from ids to slots once [`Self::triangle`]
    /// has made it.
    #[inline]
    pub fn bytes(&self) -> usize {
        self.bvh.bytes()
            + self.wide.bytes()
            + self.slot_of.get().map_or(0, |map| map.len() * std::mem::size_of::<u32>())
            + self.excluded.len() * std::mem::size_of::<u32>()
            + self.packets.len() * std::mem::size_of::<TrianglePacket>()
            + self.copies.bytes()
    }

    /// Every input id's triangle, as [`Self::triangle`] answers, in one pass over the
    /// slots and without making the id map: for the passes that read them all once (a
    /// scene merging its meshes, or checking a merge it loaded).
    pub(crate) fn triangles_by_id(&self) -> Vec<Option<Triangle>> {
        let mut by_id = vec![None; self.bvh.input_count()];
        for (slot, &id) in self.bvh.indices().iter().enumerate().filter(|(_, id)| **id != NO_SOURCE) {
            by_id[id as usize] = Some(self.slot_triangle(slot));
        }
        by_id
    }

    /// Whether the triangle in `slot` is reported there by a walk through `node_test`,
    /// rather than by a copy of it in an earlier slot that the walk reaches (see
    /// [`Copies`]): true for every slot of a tree without spatial splits.
    #[inline]
    pub(crate) fn reports_copy(&self, slot: usize, node_test: impl FnMut(&Aabb3) -> bool) -> bool {
        self.copies.reports(&self.bvh, self.bvh.indices()[slot], slot, node_test)
    }

    /// Per input id, its slot (any one of a triangle's copies): made once, on first use, from the tree's indices.
    fn slot_of(&self) -> &[u32] {
        self.slot_of.get_or_init(|| {
            let mut slot_of = vec![NO_SOURCE; self.bvh.input_count()];
            for (slot, &id) in self.bvh.indices().iter().enumerate().filter(|(_, id)| **id != NO_SOURCE) {
                slot_of[id as usize] = slot as u32;
            }
            slot_of.into_boxed_slice()
        })
    }

    /// The closest hit with `ray.t_min <= t < ray.t_max`, or `None`; of hits at exactly
    /// the same `t`, one of them. An invalid ray (see [`Ray::is_valid`]) hits nothing.
    #[inline]
    pub fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        self.closest_hit_with_stats(ray, &mut NoStats)
    }

    /// [`Self::closest_hit`], counting the walk into `stats`.
    #[inline]
    pub fn closest_hit_with_stats<S: TraversalStats>(&self, ray: &Ray, stats: &mut S) -> Option<Hit> {
        self.find::<false, S>(ray, stats).map(|found| self.hit_at(found))
    }

    /// Some hit with `ray.t_min <= t < ray.t_max` — the first the walk finds, not the
    /// closest — or `None`: the occlusion (shadow-ray) query, which stops at the first hit.
    #[inline]
    pub fn any_hit(&self, ray: &Ray) -> Option<Hit> {
        self.any_hit_with_stats(ray, &mut NoStats)
    }

    /// [`Self::any_hit`], counting the walk into `stats`.
    #[inline]
    pub fn any_hit_with_stats<S: TraversalStats>(&self, ray: &Ray, stats: &mut S) -> Option<Hit> {
        self.find::<true, S>(ray, stats).map(|found| self.hit_at(found))
    }

    /// The ray walk behind every ray query: the closest hit, or with `ANY` the first hit
    /// found, and where it was found.
    ///
    /// On x86-64 CPUs with AVX (checked once, then cached by std) the walk runs compiled
    /// with AVX, its node test on all eight lanes at once; elsewhere on the portable test.
    /// Both give the same answers, bit for bit (the lane tests are tested equal). The
    /// triangle test is chosen here, once per ray, so that each compiled walk holds one
    /// leaf test: two in one function made the compiler inline neither leaf test.
    #[inline]
    fn find<const ANY: bool, S: TraversalStats>(
        &self,
        ray: &Ray,
        stats: &mut S,
    ) -> Option<(TriangleHit, FoundAt)> {
        if !ray.is_valid() {
            return None;
        }
        self.find_valid::<ANY, S>(ray, stats)
    }

    /// [`Self::closest_hit_with_stats`] (or with `ANY` the any-hit) of a ray the caller
    /// has found [valid](Ray::is_valid): a scene that checked a world ray hands it on
    /// without a second check.
    #[inline]
    pub(crate) fn hit_of_valid<const ANY: bool, S: TraversalStats>(
        &self,
        ray: &Ray,
        stats: &mut S,
    ) -> Option<Hit> {
        debug_assert!(ray.is_valid());
        self.find_valid::<ANY, S>(ray, stats).map(|found| self.hit_at(found))
    }

    /// [`Self::find`] of a valid ray.
    #[inline]
    #[allow(unsafe_code)]
    fn find_valid<const ANY: bool, S: TraversalStats>(
        &self,
        ray: &Ray,
        stats: &mut S,
    ) -> Option<(TriangleHit, FoundAt)> {
        #[cfg(target_arch = "x86_64")]
        if let Some(avx) = Avx::detect() {
            // SAFETY: `avx` proves that this CPU runs the AVX instructions the walk is
            // compiled with.
            return unsafe {
                match self.intersector {
                    Intersector::MollerTrumbore => self.find_avx::<ANY, S, PacketRay8>(avx, ray, stats),
                    Intersector::Watertight => self.find_avx::<ANY, S, WatertightPacketRay8>(avx, ray, stats),
                }
            };
        }
        match self.intersector {
            Intersector::MollerTrumbore => self.find_portable::<ANY, S, PacketRay>(ray, stats),
            Intersector::Watertight => self.find_portable::<ANY, S, WatertightPacketRay>(ray, stats),
        }
    }

    /// [`Self::find_in_packets`] compiled with AVX: the node test on eight lanes at a time,
    /// a leaf's packets tested two at a time (`P` is [`PacketRay8`] or its watertight
    /// twin), the rest in VEX encoding. Against the portable walk, on the same triangles
    /// and rays, the eight-lane node test measured faster on the shared scenes' primary and
    /// random rays, closest and any hits alike, and testing a leaf's packets in pairs
    /// faster again on nearly all of them, level on the rest (docs/PERFORMANCE.md,
    /// "Against obvhs").
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn find_avx<const ANY: bool, S: TraversalStats, P: LeafTest<Proof = Avx>>(
        &self,
        avx: Avx,
        ray: &Ray,
        stats: &mut S,
    ) -> Option<(TriangleHit, FoundAt)> {
        self.find_in_packets::<ANY, S, AvxRayTest, P>(avx, ray, stats)
    }

    /// [`Self::find_in_packets`] on the portable lane test, with leaf test `P`.
    #[inline(never)]
    fn find_portable<const ANY: bool, S: TraversalStats, P: LeafTest<Proof = ()>>(
        &self,
        ray: &Ray,
        stats: &mut S,
    ) -> Option<(TriangleHit, FoundAt)> {
        self.find_in_packets::<ANY, S, WideRayTest, P>((), ray, stats)
    }

    /// The public hit for a walk's result.
    #[inline]
    fn hit_at(&self, (h, at): (TriangleHit, FoundAt)) -> Hit {
        Hit { t: h.t, u: h.u, v: h.v, triangle: self.bvh.indices()[at.packet * PACKET_LANES + at.lane] }
    }

    shape_queries! {
        id: u32,
        stats: TraversalStats,
        no_stats: crate::NoStats,
        iter: QueryIter<'_, Self, Q>,
        iter_with_stats: QueryIter<'_, Self, Q, S>,
        what: "ids of the triangles",
    }

    /// Calls `f(a, b)` for every triangle `a` of this mesh and `b` of `other` that
    /// intersect ([`Triangle::intersects_triangle`]: exactly, touching included), `other`
    /// being placed in this mesh's space by `self_from_other` (the identity when both are
    /// in one space): the narrow phase of a collision, or a check that two meshes do not
    /// overlap. Ids are input order; the order of the pairs is the walk's, the same on
    /// every call. Both trees are walked together, so parts apart are never opened.
    /// Allocates nothing.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, TriangleBlas, Vec3};
    /// use accel_core::generate::icosphere;
    /// let sphere = icosphere(2);
    /// let a = TriangleBlas::from_indexed(&sphere.vertices, &sphere.indices, &BuildParams::sah())?;
    /// // A second sphere 1.5 radii away cuts the first in a circle; 2.5 away, it misses it.
    /// let mut crossing = Vec::new();
    /// a.for_each_intersecting_pair(&a, &Affine3A::from_translation(Vec3::X * 1.5), |i, j| crossing.push((i, j)));
    /// assert!(crossing.len() > 10);
    /// let mut apart = 0;
    /// a.for_each_intersecting_pair(&a, &Affine3A::from_translation(Vec3::X * 2.5), |_, _| apart += 1);
    /// assert_eq!(apart, 0);
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    #[inline]
    pub fn for_each_intersecting_pair(
        &self,
        other: &TriangleBlas,
        self_from_other: &Affine3A,
        f: impl FnMut(u32, u32),
    ) {
        self.for_each_intersecting_pair_with_stats(other, self_from_other, f, &mut NoStats);
    }

    /// [`Self::for_each_intersecting_pair`], counting the walk into `stats`: node pairs
    /// tested as nodes, leaf pairs as leaves, triangle pairs tested and found as primitive
    /// tests and candidates.
    #[inline]
    pub fn for_each_intersecting_pair_with_stats<S: TraversalStats>(
        &self,
        other: &TriangleBlas,
        self_from_other: &Affine3A,
        mut f: impl FnMut(u32, u32),
        stats: &mut S,
    ) {
        self.visit_intersecting_pairs(other, self_from_other, stats, |a, b| {
            f(a, b);
            false
        });
    }

    /// The pairs of [`Self::for_each_intersecting_pair`] written to the front of `out`;
    /// the [`QueryResult`] says how many, and whether `out` was too small for them all
    /// (the walk stops when it is full).
    #[inline]
    pub fn intersecting_pairs(
        &self,
        other: &TriangleBlas,
        self_from_other: &Affine3A,
        out: &mut [(u32, u32)],
    ) -> QueryResult {
        self.intersecting_pairs_with_stats(other, self_from_other, out, &mut NoStats)
    }

    /// [`Self::intersecting_pairs`], counting the walk into `stats`.
    #[inline]
    pub fn intersecting_pairs_with_stats<S: TraversalStats>(
        &self,
        other: &TriangleBlas,
        self_from_other: &Affine3A,
        out: &mut [(u32, u32)],
        stats: &mut S,
    ) -> QueryResult {
        let mut sink = SliceSink::new(out);
        self.visit_intersecting_pairs(other, self_from_other, stats, |a, b| !sink.push((a, b)));
        sink.finish()
    }

    /// The walk behind both forms: `found(a, b)` returns `true` to stop.
    fn visit_intersecting_pairs<S: TraversalStats>(
        &self,
        other: &TriangleBlas,
        self_from_other: &Affine3A,
        stats: &mut S,
        mut found: impl FnMut(u32, u32) -> bool,
    ) {
        let placement = Placement::of(self_from_other);
        let (ids_a, ids_b) = (self.bvh.indices(), other.bvh.indices());
        cross_leaf_pairs(&self.bvh, &other.bvh, placement, stats, |[leaf_a, leaf_b], a, b, stats| {
            // The second leaf's triangles carried into this mesh's space once, not once per
            // pair. Both meshes hold only triangles usable in their own space (or, after a
            // refit, NaN ones), so the test needs no usability check of its own.
            // This leaf's triangles read out of their packets once too, and each pair's
            // bounds compared before the exact test: leaves hold up to 8 triangles, and
            // most pairs of two overlapping leaves are far apart.
            const MAX: usize = BuildParams::MAX_LEAF_SIZE as usize;
            let (mut placed, mut placed_box) = ([NEVER_HIT; MAX], [Aabb3::EMPTY; MAX]);
            for ((p, bx), j) in placed.iter_mut().zip(&mut placed_box).zip(b.clone()) {
                *p = match placement {
                    Placement::Same => other.slot_triangle(j),
                    Placement::Affine(m) => other.slot_triangle(j).transformed(&m),
                };
                *bx = p.bounds();
            }
            let (mut own, mut own_box) = ([NEVER_HIT; MAX], [Aabb3::EMPTY; MAX]);
            for ((t, bx), i) in own.iter_mut().zip(&mut own_box).zip(a.clone()) {
                *t = self.slot_triangle(i);
                *bx = t.bounds();
            }
            let (first_a, first_b) = (a.start, b.start);
            slot_pairs(
                a,
                b,
                false,
                stats,
                |i, j| {
                    let (i, j) = (i - first_a, j - first_b);
                    own_box[i].overlaps(&placed_box[j]) && own[i].meets(&placed[j])
                },
                |i, j| {
                    // Copies made by spatial splits: the pair is reported by its first
                    // pair of copies the walk reaches.
                    let (id_a, id_b) = (ids_a[i], ids_b[j]);
                    self.copies.reports_pair(
                        &self.bvh,
                        (id_a, i, leaf_a),
                        &other.copies,
                        &other.bvh,
                        (id_b, j, leaf_b),
                        placement,
                    ) && found(id_a, id_b)
                },
            )
        });
    }

    /// Checks the BVH's invariants (see [`Bvh::validate`]) against `triangles`, the mesh as
    /// built or last refitted: every usable triangle in exactly one leaf (in one or more,
    /// each meeting it, with [spatial splits](crate::BuildStrategy::Spatial)), every box
    /// holding what is below it.
    pub fn validate(&self, triangles: &[Triangle]) -> Result<(), crate::ValidationError> {
        self.bvh.validate(&usable_bounds(triangles))
    }

    /// The nearest-point walk over the wide view and its packets, with the mesh placed by
    /// `to_world` (none: as it is): each reached triangle's nearest point to `p` (with its
    /// slot) goes to `near`, with `best`, the squared distance beyond which nothing is
    /// looked at (which `near` lowers).
    #[inline]
    pub(crate) fn nearest_in_packets<S: TraversalStats>(
        &self,
        p: Vec3,
        to_world: Option<&Affine3A>,
        best: &mut f64,
        stats: &mut S,
        mut near: impl FnMut(usize, crate::TrianglePoint, &mut f64, &mut S),
    ) {
        use crate::query::box_distance_squared;
        let packets = &self.packets[..];
        self.wide.nearest_walk(
            &self.bvh,
            |b| match to_world {
                None => box_distance_squared(b, p),
                Some(m) => box_distance_squared(&b.transformed(m), p),
            },
            best,
            stats,
            |packet, lane, slot, best, stats| {
                // A leaf lane holds up to eight triangles: a triangle whose box is out of
                // reach is not worth its exact test.
                let t = packets[packet].get(lane);
                let t = to_world.map_or(t, |m| t.transformed(m));
                if box_distance_squared(&t.bounds(), p) <= *best {
                    near(slot as usize, t.closest_point(p), best, stats);
                }
            },
        );
    }

    /// The triangle in `slot` (leaf order), as the walks test it.
    #[inline]
    pub(crate) fn slot_triangle(&self, slot: usize) -> Triangle {
        self.packets[slot / PACKET_LANES].get(slot % PACKET_LANES)
    }

    /// The one overlap walk behind the slice and callback forms.
    #[inline]
    fn visit<Q: Shape, S: TraversalStats>(&self, shape: &Q, stats: &mut S, f: impl FnMut(u32) -> bool) {
        visit_slots(self, shape, stats, f);
    }

    #[inline]
    fn walk<Q: Shape, S: TraversalStats>(&self, shape: Q, stats: S) -> QueryIter<'_, Self, Q, S> {
        QueryIter::new(self, shape, stats)
    }

    /// The walk with leaf test `P` (four or eight triangles per step): a packet's nearest
    /// lane lowers `t_max` (closest hit), or its first hit lane ends the walk (`ANY`).
    #[inline(always)]
    fn find_in_packets<const ANY: bool, S: TraversalStats, L: LaneTest, P: LeafTest<Proof = L::Proof>>(
        &self,
        proof: L::Proof,
        ray: &Ray,
        stats: &mut S,
    ) -> Option<(TriangleHit, FoundAt)> {
        // Made at the first leaf the walk reaches: a ray that reaches none pays nothing.
        let mut prepared: Option<P> = None;
        let mut found = None;
        // The packet array once: a `Slab` deref per leaf is a match the loop repeats.
        let all_packets: &[TrianglePacket] = &self.packets;
        self.wide.traverse_ray::<ANY, S, L>(
            &self.bvh,
            ray,
            proof,
            #[inline(always)]
            |packets, count, t_max, stats| {
                for _ in 0..count {
                    stats.primitive_test();
                }
                let first = packets.start;
                let Some(leaf) = all_packets.get(packets) else { return false };
                let prepared = prepared.get_or_insert_with(|| P::new(ray, proof));
                match prepared.leaf::<ANY, S>(leaf, t_max, stats) {
                    Some((hit, at, lane)) => {
                        found = Some((hit, FoundAt { packet: first + at, lane }));
                        ANY
                    }
                    None => false,
                }
            },
            stats,
        );
        found
    }
}

impl TriangleBlas {
    /// `hits[i] = self.closest_hit(&rays[i])` (or with `ANY`, `any_hit`) for a group of
    /// up to [`PACKET_RAYS`] rays of a batch, walked as one packet where they are
    /// coherent.
    #[allow(unsafe_code)]
    pub(crate) fn packet<const ANY: bool>(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        let n = rays.len().min(hits.len()).min(PACKET_RAYS);
        let (rays, hits) = (&rays[..n], &mut hits[..n]);
        hits.fill(None);
        let mut t_max = [f32::INFINITY; PACKET_RAYS];
        let t_max = &mut t_max[..n];
        if n < MIN_PACKET_RAYS || !may_be_coherent(rays) {
            return self.one_by_one::<ANY>(rays, t_max, hits);
        }
        let lanes = PacketRays::new(rays);
        if !coherent(&lanes, &self.bounds()) {
            return self.one_by_one::<ANY>(rays, t_max, hits);
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(avx) = Avx::detect() {
            // SAFETY: `avx` proves that this CPU runs AVX.
            return unsafe {
                match self.intersector {
                    Intersector::MollerTrumbore => {
                        self.packet_avx::<ANY, PacketRay8>(avx, rays, &lanes, t_max, hits)
                    }
                    Intersector::Watertight => {
                        self.packet_avx::<ANY, WatertightPacketRay8>(avx, rays, &lanes, t_max, hits)
                    }
                }
            };
        }
        match self.intersector {
            Intersector::MollerTrumbore => self.walk_lanes::<ANY, PacketRay>((), rays, &lanes, t_max, hits),
            Intersector::Watertight => {
                self.walk_lanes::<ANY, WatertightPacketRay>((), rays, &lanes, t_max, hits)
            }
        }
    }

    /// [`Self::walk_lanes`] compiled with AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn packet_avx<const ANY: bool, P: LeafTest<Proof = Avx>>(
        &self,
        avx: Avx,
        rays: &[Ray],
        lanes: &PacketRays<{ PACKET_RAYS / 4 }>,
        t_max: &mut [f32],
        hits: &mut [Option<Hit>],
    ) {
        self.walk_lanes::<ANY, P>(avx, rays, lanes, t_max, hits);
    }
}

impl TriangleBlas {
    /// The hits of up to [`PACKET_RAYS`] rays below their reaches: for each ray `i` with
    /// a hit at `t < t_max[i]` (closest, or with `ANY` the first found), `hits[i]` becomes
    /// it and `t_max[i]` its `t`; the others are left as they are. The caller has found
    /// the rays [`coherent`] (or they are a coherent packet's rays carried into object
    /// space): they are walked as one packet with leaf test `P` when there are at least
    /// [`MIN_PACKET_RAYS`] of them, they share their directions' signs and `P` is this
    /// BLAS's triangle test, else one by one; the hits are the single walk's. Invalid rays
    /// hit nothing.
    #[inline(always)]
    pub(crate) fn packet_hits<const ANY: bool, P: LeafTest>(
        &self,
        proof: P::Proof,
        rays: &[Ray],
        t_max: &mut [f32],
        hits: &mut [Option<Hit>],
    ) {
        let n = rays.len().min(t_max.len()).min(hits.len()).min(PACKET_RAYS);
        let (rays, t_max, hits) = (&rays[..n], &mut t_max[..n], &mut hits[..n]);
        if n >= MIN_PACKET_RAYS && P::INTERSECTOR == self.intersector {
            self.walk_lanes::<ANY, P>(proof, rays, &PacketRays::new(rays), t_max, hits);
        } else {
            self.one_by_one::<ANY>(rays, t_max, hits);
        }
    }

    /// [`Self::packet_hits`] for rays already in lanes (`lanes` holds `rays`, of equal
    /// lengths with `t_max` and `hits`): one packet walk where they make a [`Frustum`],
    /// else one by one.
    #[inline(always)]
    fn walk_lanes<const ANY: bool, P: LeafTest>(
        &self,
        proof: P::Proof,
        rays: &[Ray],
        lanes: &PacketRays<{ PACKET_RAYS / 4 }>,
        t_max: &mut [f32],
        hits: &mut [Option<Hit>],
    ) {
        match Frustum::of(lanes) {
            Some(frustum) => self.walk_packet::<ANY, P>(proof, &frustum, rays, lanes, t_max, hits),
            None => self.one_by_one::<ANY>(rays, t_max, hits),
        }
    }

    /// [`Self::packet_hits`] ray by ray, each by the single walk (a call, so that the
    /// packet walk that falls back on it holds no second walk).
    #[inline(never)]
    fn one_by_one<const ANY: bool>(&self, rays: &[Ray], t_max: &mut [f32], hits: &mut [Option<Hit>]) {
        for ((ray, t), hit) in rays.iter().zip(t_max.iter_mut()).zip(hits.iter_mut()) {
            let mut ray = *ray;
            ray.t_max = ray.t_max.min(*t);
            if let Some(found) = self.find::<ANY, NoStats>(&ray, &mut NoStats) {
                let found = self.hit_at(found);
                *t = found.t;
                *hit = Some(found);
            }
        }
    }

    /// [`Self::packet_hits`] for rays that make `frustum`, with leaf test `P`.
    #[inline(always)]
    fn walk_packet<const ANY: bool, P: LeafTest>(
        &self,
        proof: P::Proof,
        frustum: &Frustum,
        rays: &[Ray],
        packet_rays: &PacketRays<{ PACKET_RAYS / 4 }>,
        t_max: &mut [f32],
        hits: &mut [Option<Hit>],
    ) {
        let mut packet = RaysOfPacket::<P>::new(rays, packet_rays, proof);
        let mut reach = packet_rays.reach();
        for (i, t) in t_max.iter().enumerate() {
            reach[i / 4][i % 4] = reach[i / 4][i % 4].min(*t);
        }
        // Per ray, its hit and where: the packet's index and its lane.
        let mut found: [Option<(TriangleHit, usize, usize)>; PACKET_RAYS] = [None; PACKET_RAYS];
        let all_packets: &[TrianglePacket] = &self.packets;
        self.wide.traverse_packet(
            frustum,
            &mut reach,
            #[inline(always)]
            |node, lanes, reach| {
                for &lane in lanes {
                    let mut bits = packet_rays.lane_hits(frustum.near_side(), node, lane, reach);
                    if bits == 0 {
                        continue;
                    }
                    let (packets, count) = leaf_packets(node, lane);
                    let first = packets.start;
                    let Some(leaf) = all_packets.get(packets) else { continue };
                    let whole = Leaf { packets: leaf, first, count };
                    if P::leaf_of_rays::<ANY>(&mut packet, bits, whole, reach, &mut found) {
                        continue;
                    }
                    while bits != 0 {
                        let r = bits.trailing_zeros() as usize % PACKET_RAYS;
                        bits &= bits - 1;
                        let t = &mut reach[r / 4][r % 4];
                        if let Some((hit, at, lane)) =
                            packet.prepared(r).leaf::<ANY, NoStats>(leaf, t, &mut NoStats)
                        {
                            found[r] = Some((hit, first + at, lane));
                            if ANY {
                                *t = f32::NEG_INFINITY;
                            }
                        }
                    }
                }
            },
        );
        for ((f, t), hit) in found.into_iter().zip(t_max.iter_mut()).zip(hits.iter_mut()) {
            if let Some((h, packet, lane)) = f {
                let found = self.hit_at((h, FoundAt { packet, lane }));
                *t = found.t;
                *hit = Some(found);
            }
        }
    }
}

/// Where a ray walk found its hit: a lane of a packet.
#[derive(Clone, Copy)]
struct FoundAt {
    packet: usize,
    lane: usize,
}

/// Puts `t` in packet lane `at` (`4 × packet + lane`).
#[inline]
fn put_triangle(packets: &mut [TrianglePacket], slot: usize, t: &Triangle) {
    packets[slot / PACKET_LANES].set(slot % PACKET_LANES, t);
}

/// The ids of an aligned tree's slots, a packet's four at a time (padding is
/// `NO_SOURCE`).
pub(crate) fn packet_ids(bvh: &Bvh) -> &[[u32; PACKET_LANES]] {
    bytemuck::cast_slice(bvh.indices())
}

// `from_triangles` keeps nodes of up to `RAY_LEAF_GATHER` primitives whole, and always
// those of one packet, because its gather makes them one leaf.
const _: () = assert!(RAY_LEAF_GATHER >= PACKET_LANES);

/// Each triangle's bounds, or the empty box for one that is not
/// [usable](Triangle::is_usable): the boxes a BLAS is built over (and validated against).
/// Tested four at a time ([`TrianglePacket::usable_lanes`]): most triangles are shown
/// usable in `f32` there, where one at a time each took the exact `f64` test.
pub(crate) fn usable_bounds(triangles: &[Triangle]) -> Vec<Aabb3> {
    let mut bounds = vec![Aabb3::EMPTY; triangles.len()];
    parallel::fill_chunks(triangles, &mut bounds, PACKET_LANES, |four, out| {
        let usable = TrianglePacket::new(std::array::from_fn(|lane| four.get(lane))).usable_lanes();
        for ((t, b), usable) in four.iter().zip(out).zip(usable) {
            if usable {
                *b = t.bounds();
            }
        }
    });
    bounds
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::QueryStats;
    use crate::generate::{SplitMix64, terrain};

    /// The bounds a BLAS builds over, four triangles tested at a time, are the scalar
    /// test's one by one: every count left over by the fours, usable triangles beside
    /// repeated corners, slivers, NaN and out-of-range corners.
    #[test]
    fn usable_bounds_agree_with_the_scalar_test() {
        let v = Vec3::new;
        let kinds = [
            Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y),
            Triangle::new(Vec3::ZERO, Vec3::ZERO, Vec3::Y),
            Triangle::new(Vec3::ZERO, v(1.0, 1e-9, 0.0), v(2.0, 0.0, 0.0)),
            Triangle::new(v(f32::NAN, 0.0, 0.0), Vec3::X, Vec3::Y),
            Triangle::new(v(1e30, 0.0, 0.0), Vec3::X, Vec3::Y),
            Triangle::new(v(0.5, 0.5, 3.0), v(-1.0, 2.0, 0.0), v(4.0, 0.0, 1.0)),
        ];
        let mut rng = SplitMix64::new(7);
        for n in 0..23 {
            let soup: Vec<Triangle> =
                (0..n).map(|_| kinds[(rng.next_u64() % kinds.len() as u64) as usize]).collect();
            let want: Vec<Aabb3> =
                soup.iter().map(|t| if t.is_usable() { t.bounds() } else { Aabb3::EMPTY }).collect();
            assert_eq!(usable_bounds(&soup), want, "{n} triangles");
        }
    }

    /// Where the CPU has AVX, the AVX walk and the portable walk find the same hits
    /// (distance, barycentrics, triangle) and visit the same nodes, with both triangle
    /// tests, for closest and any hits: the walk every ray query takes on such a CPU is
    /// checked against the one the brute-force property tests check elsewhere.
    #[cfg(target_arch = "x86_64")]
    #[test]
    #[allow(unsafe_code)]
    fn the_avx_walk_finds_what_the_portable_walk_finds() {
        let Some(avx) = Avx::detect() else {
            eprintln!("skipped: this CPU has no AVX");
            return;
        };
        let tris = terrain(48, 100.0, 5).triangles();
        let mut rng = SplitMix64::new(9);
        let mut hits = 0;
        fn walks<P: LeafTest<Proof = ()>, Q: LeafTest<Proof = Avx>>(
            blas: &TriangleBlas,
            avx: Avx,
            ray: &Ray,
        ) -> [(Option<Hit>, QueryStats); 4] {
            let found = |at: Option<(TriangleHit, FoundAt)>| at.map(|f| blas.hit_at(f));
            let mut s = [QueryStats::default(); 4];
            let portable = found(blas.find_portable::<false, _, P>(ray, &mut s[0]));
            // SAFETY: `avx` proves the CPU has AVX.
            let wide = found(unsafe { blas.find_avx::<false, _, Q>(avx, ray, &mut s[1]) });
            let any_portable = found(blas.find_portable::<true, _, P>(ray, &mut s[2]));
            // SAFETY: as above.
            let any_wide = found(unsafe { blas.find_avx::<true, _, Q>(avx, ray, &mut s[3]) });
            [(portable, s[0]), (wide, s[1]), (any_portable, s[2]), (any_wide, s[3])]
        }
        for intersector in [Intersector::MollerTrumbore, Intersector::Watertight] {
            let blas = TriangleBlas::from_triangles(&tris, &BuildParams::sah())
                .unwrap()
                .with_intersector(intersector);
            for _ in 0..4000 {
                let origin =
                    Vec3::new(rng.range(-10.0, 110.0), rng.range(-5.0, 40.0), rng.range(-10.0, 110.0));
                let ray = Ray::new(origin, rng.unit_vector());
                let [(portable, a), (wide, b), (any_portable, _), (any_wide, _)] = match intersector {
                    Intersector::MollerTrumbore => walks::<PacketRay, PacketRay8>(&blas, avx, &ray),
                    Intersector::Watertight => {
                        walks::<WatertightPacketRay, WatertightPacketRay8>(&blas, avx, &ray)
                    }
                };
                assert_eq!(wide, portable, "{ray:?}");
                assert_eq!(b, a, "{ray:?}");
                assert_eq!(any_wide.is_some(), any_portable.is_some(), "{ray:?}");
                assert_eq!(portable, blas.closest_hit(&ray), "{ray:?}");
                hits += portable.is_some() as usize;
            }
        }
        assert!(hits > 1000, "{hits} hits: too few to mean anything");
    }
}
