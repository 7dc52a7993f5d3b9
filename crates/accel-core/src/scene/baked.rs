//! The ray view of a scene: the meshes placed once (and cheap copies of those placed
//! several times) merged into one BLAS, so that a ray meets one tree where it met a TLAS
//! of overlapping boxes and a BLAS per object.
//!
//! A file of many objects (an OBJ's groups, a glTF's nodes) places most meshes once, and
//! the objects' boxes interleave: every ray walked the TLAS, then several BLASes whose
//! boxes it crossed. Those instances are *baked*: their triangles, carried into the world
//! by their transforms, are merged in instance order into one BLAS that the ray walks
//! answer from, beside the instances kept as they are (meshes placed so many times that
//! their copies would cost more than the budget of [`copied_meshes`] allows, and
//! instances an update has moved: see [`Scene::update_instances`]). A triangle placed
//! with the identity transform is the mesh's own, bit for bit; another is the world
//! triangle [`Scene::triangle`] gives. A hit on the merged BLAS is carried back to the
//! user's instance, mesh and input triangle.
//!
//! Shape, nearest-point, pair and path queries, and the walks that record the nodes they
//! enter (whose node ids name the user's BVHs), keep walking the instances.

use super::{Instance, InstanceId, MeshId, Scene, SceneHit};
use crate::bvh::{BuildError, BuildParams, WideBvh};
use crate::file::{FileError, Reader, Stored, Tag, Writer};
use crate::triangle::{Intersector, Triangle};
use crate::{Aabb3, EntityTlas, Hit, Ray, TriangleBlas};
use glam::{Affine3A, Vec3};
use std::sync::Arc;

/// What a ray TLAS entity stands for: this value for the merged BLAS, else an instance id.
const MERGED: u32 = u32::MAX;

/// The triangle that stands in for one the mesh's build left out: NaN corners, so the
/// merged build leaves it out too and the input ids after it stay in step.
const LEFT_OUT: Triangle = Triangle::new(Vec3::NAN, Vec3::NAN, Vec3::NAN);

/// The baked instances' triangles in one BLAS, and where each instance's begin.
#[derive(Clone, Debug)]
pub(crate) struct Merged {
    pub(crate) blas: TriangleBlas,
    /// The BLAS's bounds (in world space, as its triangles are).
    bounds: Aabb3,
    /// The baked instances, in instance order, and the meshes and transforms they placed
    /// when merged.
    instances: Vec<InstanceId>,
    meshes: Vec<MeshId>,
    transforms: Vec<Affine3A>,
    /// `starts[k]`: the merged id of instance `instances[k]`'s first triangle; one more
    /// entry at the end, the total.
    starts: Vec<u32>,
    /// `holders[j]`: the `k` of the `j`-th instance that holds triangles (empty instances
    /// hold no merged id).
    holders: Vec<u32>,
    /// `firsts[b]`: the `j` (into `holders`) of the instance holding merged id `64 * b`.
    firsts: Vec<u32>,
    /// `later[m]`: how many instances begin after the first id of merged id `m`'s group
    /// of 64, up to `m`: a hit's instance is `holders[firsts[m / 64] + later[m]]`, without
    /// a search or a branch on where the ray hit (one byte per triangle).
    later: Vec<u8>,
}

impl Merged {
    /// The instance a merged triangle id belongs to, and the triangle's id in its mesh.
    #[inline]
    pub(crate) fn locate(&self, merged: u32) -> (InstanceId, u32) {
        let (k, triangle) = self.locate_index(merged);
        (self.instances[k], triangle)
    }

    /// [`Self::locate`] as the index `k` of the baked instance (into `instances`,
    /// `meshes` and `transforms`) and the triangle's id in its mesh.
    #[inline]
    fn locate_index(&self, merged: u32) -> (usize, u32) {
        let m = merged as usize;
        let j = match (self.firsts.get(m / 64), self.later.get(m)) {
            (Some(&first), Some(&later)) => first as usize + later as usize,
            _ => 0,
        };
        let k = self.holders.get(j).map_or(0, |&k| k as usize);
        (k, merged.saturating_sub(self.starts.get(k).copied().unwrap_or(0)))
    }

    /// Whether this is the merge of `baked` as `instances` place them now: the same
    /// instances, placing the same meshes with the same transforms (a replaced instance
    /// may place another mesh, or the same one elsewhere).
    fn holds(&self, baked: &[InstanceId], instances: &[Instance]) -> bool {
        self.instances == baked
            && self.instances.iter().zip(self.meshes.iter().zip(&self.transforms)).all(|(id, (&mesh, m))| {
                let now = &instances[id.index()];
                now.mesh == mesh && now.world_from_object.to_cols_array() == m.to_cols_array()
            })
    }

    /// A hit on the merged BLAS as the user's: instance, mesh and input triangle.
    #[inline(always)]
    pub(crate) fn scene_hit(&self, hit: Hit) -> SceneHit {
        // The mesh as merged: the merge is dropped once an instance places another.
        let (k, triangle) = self.locate_index(hit.triangle);
        SceneHit { instance: self.instances[k], mesh: self.meshes[k], hit: Hit { triangle, ..hit } }
    }

    /// Baked instances.
    pub(crate) fn instance_count(&self) -> usize {
        self.instances.len()
    }
}

/// What a ray TLAS leaf entry stands for: what a ray walk tests next.
pub(crate) enum RayTarget<'a> {
    /// An instance, walked in its object space.
    Instance { id: InstanceId, instance: &'a Instance, mesh: &'a TriangleBlas },
    /// The merged BLAS, walked in world space.
    Merged { merged: &'a Merged },
}

impl RayTarget<'_> {
    /// Its box in the world.
    #[inline(always)]
    pub(crate) fn world_bounds(&self) -> &Aabb3 {
        match self {
            RayTarget::Instance { instance, .. } => &instance.world_bounds,
            RayTarget::Merged { merged } => &merged.bounds,
        }
    }

    /// The BLAS to walk.
    #[inline(always)]
    pub(crate) fn blas(&self) -> &TriangleBlas {
        match self {
            RayTarget::Instance { mesh, .. } => mesh,
            RayTarget::Merged { merged } => &merged.blas,
        }
    }

    /// The world ray `ray` in the BLAS's space.
    #[inline(always)]
    pub(crate) fn local_ray(&self, ray: &Ray) -> Ray {
        self.object_ray(ray).unwrap_or(*ray)
    }

    /// Whether the BLAS's space is not the world's: its rays are carried into it.
    #[inline(always)]
    pub(crate) fn moves_rays(&self) -> bool {
        matches!(self, RayTarget::Instance { instance, .. } if instance.object_from_world != Affine3A::IDENTITY)
    }

    /// The world ray `ray` carried into the BLAS's space, or `None` where that space is the
    /// world (the merged BLAS, an instance placed with the identity).
    #[inline(always)]
    pub(crate) fn object_ray(&self, ray: &Ray) -> Option<Ray> {
        match self {
            RayTarget::Instance { instance, .. } if self.moves_rays() => Some(instance.object_ray(ray)),
            _ => None,
        }
    }

    /// The instance whose BLAS walk a stats sink hears of (none for the merged BLAS).
    #[inline(always)]
    pub(crate) fn instance(&self) -> Option<InstanceId> {
        match self {
            RayTarget::Instance { id, .. } => Some(*id),
            RayTarget::Merged { .. } => None,
        }
    }

    /// A hit on the BLAS as the user's: instance, mesh and input triangle.
    #[inline(always)]
    pub(crate) fn scene_hit(&self, hit: Hit) -> SceneHit {
        match self {
            RayTarget::Instance { id, instance, .. } => SceneHit { instance: *id, mesh: instance.mesh, hit },
            RayTarget::Merged { merged } => merged.scene_hit(hit),
        }
    }
}

impl Scene {
    /// The ray view the ray walks read: the scene's, except for walks that record the
    /// nodes they enter (`records`), whose node ids name the user's BVHs.
    #[inline(always)]
    pub(crate) fn ray_view(&self, records: bool) -> Option<&RayView> {
        if records { None } else { self.rays.as_ref() }
    }

    /// The TLAS a ray walk with `view` reads, and its wide view.
    #[inline(always)]
    pub(crate) fn ray_tlas<'a>(&'a self, view: Option<&'a RayView>) -> (&'a EntityTlas, &'a WideBvh) {
        match view {
            Some(v) => (&v.tlas, &v.tlas_wide),
            None => (&self.tlas, &self.tlas_wide),
        }
    }

    /// The one thing a ray walk with `view` can meet, when there is one: the merged BLAS
    /// with every instance baked into it (most files of many objects), or a scene's only
    /// instance (a scan, one mesh). A plain ray query then walks its BLAS alone, without
    /// the TLAS above it.
    #[inline(always)]
    pub(crate) fn lone_target<'a>(&'a self, view: Option<&'a RayView>) -> Option<RayTarget<'a>> {
        match view {
            Some(v) => (v.entities.len() == 1).then_some(RayTarget::Merged { merged: &v.merged }),
            None => match self.instances.as_slice() {
                [only] if only.world_bounds.is_valid() => Some(RayTarget::Instance {
                    id: InstanceId(0),
                    instance: only,
                    mesh: &self.meshes[only.mesh.index()],
                }),
                _ => None,
            },
        }
    }

    /// What entity `entity` of the TLAS of [`Self::ray_tlas`] stands for.
    #[inline(always)]
    pub(crate) fn ray_target<'a>(&'a self, view: Option<&'a RayView>, entity: u32) -> RayTarget<'a> {
        let id = match view {
            None => entity,
            Some(v) => match v.entities.get(entity as usize) {
                Some(&id) if id != MERGED => id,
                _ => return RayTarget::Merged { merged: &v.merged },
            },
        };
        let instance = &self.instances[id as usize];
        RayTarget::Instance { id: InstanceId(id), instance, mesh: &self.meshes[instance.mesh.index()] }
    }
}

/// The structures the ray walks read: a TLAS over the merged BLAS and the kept
/// instances. Present only when instances are baked (see [`Placements::bakeable`]);
/// otherwise rays walk the scene's own TLAS.
#[derive(Clone, Debug)]
pub(crate) struct RayView {
    pub(crate) merged: Merged,
    /// By entity: [`MERGED`], or the id of a kept instance.
    entities: Vec<u32>,
    /// By entity: its world box, what the ray TLAS is built over and refitted to (kept
    /// between updates, so that a refit allocates nothing).
    bounds: Vec<Aabb3>,
    pub(crate) tlas: EntityTlas,
    pub(crate) tlas_wide: WideBvh,
}

/// The bake decision's working arrays, kept by the scene between updates: an update that
/// keeps what is baked allocates nothing.
#[derive(Clone, Debug, Default)]
pub(crate) struct BakeScratch {
    /// By mesh: its instances.
    uses: Vec<u32>,
    /// By mesh: whether all its instances may be baked.
    all_eligible: Vec<bool>,
    /// By mesh: copied into the merged BLAS (see [`copied_meshes`]).
    copied: Vec<bool>,
    /// The meshes placed several times, by the triangles their copies add.
    several: Vec<(u64, usize)>,
    /// The decision: the baked instances, in order.
    baked: Vec<InstanceId>,
}

/// What decides which instances are baked.
pub(crate) struct Placements<'a> {
    pub(crate) meshes: &'a [Arc<TriangleBlas>],
    pub(crate) instances: &'a [Instance],
    /// By instance: moved by an update since it was placed (kept as it is from then on, so
    /// that a scene moved every frame is not merged again every frame).
    pub(crate) moved: &'a [bool],
}

impl Placements<'_> {
    /// The instances that are baked: those of a mesh no other instance places, and all
    /// those of a mesh placed several times while the copies stay cheap (see
    /// [`copied_meshes`]) — each not moved since placed, with a usable transform and the
    /// scene's triangle test. Except where the meshes placed once come to one instance
    /// placed with the identity, whose own BLAS is already in the world: merged with
    /// nothing it would cost a second build of its mesh for no gain, so it is baked only
    /// with copies that hold at least a quarter as many triangles as it does (an
    /// assembly's body and its wheels, one tree instead of three; not a terrain and the
    /// few houses on it, which would copy the terrain to absorb them), and otherwise
    /// nothing is. (A lone instance placed elsewhere is baked: its rays then skip the
    /// carry into its space, and its tree is built around its triangles as the world sees
    /// them.)
    fn bakeable<'s>(&self, scratch: &'s mut BakeScratch) -> &'s [InstanceId] {
        let BakeScratch { uses, all_eligible, copied, several, baked } = scratch;
        let meshes = self.meshes.len();
        uses.clear();
        uses.resize(meshes, 0);
        // A mesh placed several times is copied only when every placement can be.
        all_eligible.clear();
        all_eligible.resize(meshes, true);
        for (k, i) in self.instances.iter().enumerate() {
            uses[i.mesh.index()] = uses[i.mesh.index()].saturating_add(1);
            all_eligible[i.mesh.index()] &= self.may_bake(k);
        }
        copied_meshes(self.meshes, uses, all_eligible, several, copied);
        // The baked instances, and beside them how many of them place a mesh placed once
        // (and the first such) and how many triangles the copies add: what the
        // lone-identity rule below weighs.
        baked.clear();
        let (mut once, mut first_once, mut copies) = (0usize, 0usize, 0u64);
        for (k, i) in self.instances.iter().enumerate() {
            let m = i.mesh.index();
            if !((uses[m] == 1 || copied[m]) && self.may_bake(k)) {
                continue;
            }
            if uses[m] == 1 {
                if once == 0 {
                    first_once = k;
                }
                once += 1;
            } else {
                copies += self.meshes[m].triangle_count() as u64;
            }
            baked.push(InstanceId(k as u32));
        }
        if let Some(lone) =
            self.instances.get(first_once).filter(|i| once == 1 && i.world_from_object == Affine3A::IDENTITY)
        {
            let own = self.meshes[lone.mesh.index()].triangle_count() as u64;
            if 4 * copies < own || copies == 0 {
                baked.clear();
            }
        }
        baked
    }

    /// Whether instance `k` can be baked at all: not moved since placed, with a usable
    /// transform and the scene's triangle test (the first mesh's).
    fn may_bake(&self, k: usize) -> bool {
        let (Some(first), Some(i)) = (self.meshes.first(), self.instances.get(k)) else { return false };
        !self.moved.get(k).copied().unwrap_or(false)
            && self.meshes.get(i.mesh.index()).is_some_and(|m| m.intersector() == first.intersector())
            && i.world_bounds.is_valid()
    }
}

/// Which meshes placed several times are copied into the merged BLAS, one copy per
/// placement: a ray then meets one tree where it met the TLAS and a BLAS walk per
/// placement it reached (an assembly's wheels and bolts, each walk's set-up and the
/// carry into its space paid again), and the copies cost memory. So the meshes whose
/// copies add fewest triangles go first, while all the copies beyond each mesh's first
/// add up to at most the scene's own triangles (the merged BLAS at most doubles what the
/// meshes hold); instancing stays where it saves the most (a forest of one tree).
/// Written to `copied` (by mesh), with `several` as the working list of candidates: both
/// the scene's, refilled in place.
fn copied_meshes(
    meshes: &[Arc<TriangleBlas>],
    uses: &[u32],
    all_eligible: &[bool],
    several: &mut Vec<(u64, usize)>,
    copied: &mut Vec<bool>,
) {
    let own: u64 = meshes.iter().map(|m| m.triangle_count() as u64).sum();
    several.clear();
    several.extend(
        (0..meshes.len())
            .filter(|&m| uses[m] > 1 && all_eligible[m])
            .map(|m| (u64::from(uses[m] - 1) * meshes[m].triangle_count() as u64, m)),
    );
    several.sort_unstable();
    copied.clear();
    copied.resize(meshes.len(), false);
    let mut added = 0u64;
    for &(extra, m) in several.iter() {
        if added + extra > own {
            break;
        }
        added += extra;
        copied[m] = true;
    }
}

impl RayView {
    /// The ray view of `instances` placing `meshes`, or `None` when nothing is baked.
    /// The merged BLAS is built with `params`, the ray TLAS with `tlas_params`.
    pub(crate) fn build(
        placed: &Placements<'_>,
        scratch: &mut BakeScratch,
        params: &BuildParams,
        tlas_params: &BuildParams,
    ) -> Result<Option<Self>, BuildError> {
        let baked = placed.bakeable(scratch);
        let Some(intersector) = placed.meshes.first().map(|m| m.intersector()) else { return Ok(None) };
        if baked.is_empty() {
            return Ok(None);
        }
        let instances = placed.instances;
        let merged = merge(placed.meshes, instances, baked.to_vec(), params, intersector)?;
        let (mut entities, mut bounds) = (Vec::new(), Vec::new());
        fill_entities(&merged, instances, &mut entities, &mut bounds);
        let tlas = EntityTlas::build(&bounds, tlas_params)?;
        let tlas_wide = WideBvh::from_bvh(tlas.bvh());
        Ok(Some(Self { merged, entities, bounds, tlas, tlas_wide }))
    }

    /// Follows moved or replaced instances: when the same instances are still baked, as
    /// they were merged, and `rebaked` (a baked mesh's triangles moved) is false, the
    /// merged BLAS stays and the ray TLAS is updated over the kept instances' new boxes as
    /// `policy` says; otherwise the view is built again.
    pub(crate) fn follow(
        view: Option<Self>,
        placed: &Placements<'_>,
        scratch: &mut BakeScratch,
        params: &BuildParams,
        tlas_params: &BuildParams,
        policy: crate::UpdatePolicy,
        rebaked: bool,
    ) -> Result<Option<Self>, crate::UpdateError> {
        let baked = placed.bakeable(scratch);
        let instances = placed.instances;
        match view {
            Some(mut view) if !rebaked && view.merged.holds(baked, instances) => {
                // Refilled in place: an update of as many instances allocates nothing.
                fill_entities(&view.merged, instances, &mut view.entities, &mut view.bounds);
                let report = view.tlas.update(&view.bounds, policy)?;
                match report.action {
                    crate::UpdateAction::Refitted => {
                        let tlas = &view.tlas;
                        view.tlas_wide.refit(|slot| *tlas.slot_box(slot))
                    }
                    _ => view.tlas_wide = WideBvh::from_bvh(view.tlas.bvh()),
                }
                Ok(Some(view))
            }
            _ => Ok(Self::build(placed, scratch, params, tlas_params)?),
        }
    }

    /// Whether instance `id` is baked.
    pub(crate) fn bakes(&self, id: InstanceId) -> bool {
        self.merged.instances.binary_search(&id).is_ok()
    }
}

/// The baked instances' triangles merged into one BLAS, instance by instance.
fn merge(
    meshes: &[Arc<TriangleBlas>],
    instances: &[Instance],
    baked: Vec<InstanceId>,
    params: &BuildParams,
    intersector: Intersector,
) -> Result<Merged, BuildError> {
    let total: usize =
        baked.iter().map(|id| meshes[instances[id.index()].mesh.index()].triangle_count()).sum();
    let total32 = u32::try_from(total).map_err(|_| BuildError::TooManyPrimitives(total))?;
    let mut triangles = Vec::with_capacity(total);
    let mut starts = Vec::with_capacity(baked.len() + 1);
    // Whether every triangle a mesh's build took is still one a build would take once
    // carried into the world (rounding in the transform can flatten a sliver).
    let mut still_usable = true;
    for id in &baked {
        starts.push(triangles.len() as u32);
        let instance = &instances[id.index()];
        let mesh = &meshes[instance.mesh.index()];
        let m = instance.world_from_object;
        triangles.extend(mesh.triangles_by_id().into_iter().map(|t| {
            let placed = baked_triangle(t, &m);
            still_usable &= t.is_none() || placed.is_usable();
            placed
        }));
    }
    starts.push(total32);
    let kept = if still_usable { kept_tree(meshes, instances, &baked, &triangles) } else { None };
    let blas = match kept {
        Some(blas) => blas,
        None => TriangleBlas::from_triangles(&triangles, params)?,
    };
    Ok(Merged::assemble(blas.with_intersector(intersector), baked, starts, instances))
}

/// The merged BLAS of a lone baked instance, `triangles` being its mesh's carried into
/// the world in input order (each one the mesh's build took still usable, each it left
/// out `LEFT_OUT`), as its mesh's own tree refitted to them (linear work, where
/// a build is `n log n` and most of a scene's build time) — when its transform maps the
/// axes onto the axes with one scale: quarter turns, mirrors and a uniform scale, how a
/// glTF node stands a Z-up mesh up. Every box then maps onto the box of its mapped
/// triangles and every area scales alike, so the tree is as good in the world as in its
/// object space: a world ray meets the nodes it would meet carried into the object space,
/// and its SAH cost is the object space's. (The refit makes the boxes, so the boxes are
/// exact whatever the transform; only the tree's quality rests on it.) `None` otherwise,
/// and for a tree with spatial splits (whose leaves hold parts of triangles, which a
/// refit would widen to whole ones).
fn kept_tree(
    meshes: &[Arc<TriangleBlas>],
    instances: &[Instance],
    baked: &[InstanceId],
    triangles: &[Triangle],
) -> Option<TriangleBlas> {
    let [id] = baked else { return None };
    let instance = &instances[id.index()];
    let mesh = &meshes[instance.mesh.index()];
    if !maps_axes_alike(&instance.world_from_object) || mesh.bvh().has_spatial_splits() {
        return None;
    }
    let mut blas = TriangleBlas::clone(mesh);
    blas.refit(triangles).ok()?;
    Some(blas)
}

/// Whether `m` is finite and its linear part has one non-zero entry in each row and
/// column, all of one magnitude: a signed permutation of the axes times a uniform scale.
fn maps_axes_alike(m: &Affine3A) -> bool {
    let columns = m.matrix3.to_cols_array_2d();
    let scale = columns.iter().flatten().fold(0.0f32, |s, &v| s.max(v.abs()));
    let mut rows_used = [false; 3];
    for column in &columns {
        let mut nonzero = column.iter().enumerate().filter(|&(_, &v)| v != 0.0);
        let (Some((row, &v)), None) = (nonzero.next(), nonzero.next()) else { return false };
        if v.abs() != scale || std::mem::replace(&mut rows_used[row], true) {
            return false;
        }
    }
    m.is_finite() && scale.is_normal()
}

impl Merged {
    /// The merged BLAS `blas` of the `baked` instances, whose triangles begin at `starts`
    /// (and the total after them).
    fn assemble(
        blas: TriangleBlas,
        baked: Vec<InstanceId>,
        starts: Vec<u32>,
        instances: &[Instance],
    ) -> Self {
        let total = starts.last().copied().unwrap_or(0);
        // The instances with triangles, and each merged id's count of them begun since
        // its group's first id.
        let holders: Vec<u32> =
            (0..baked.len()).filter(|&k| starts[k] < starts[k + 1]).map(|k| k as u32).collect();
        let mut firsts = Vec::with_capacity(total.div_ceil(64) as usize);
        let mut later = Vec::with_capacity(total as usize);
        let mut j = 0usize;
        for m in 0..total {
            while holders.get(j + 1).is_some_and(|&k| starts[k as usize] <= m) {
                j += 1;
            }
            if m % 64 == 0 {
                firsts.push(j as u32);
            }
            // At most 63 instances begin after a group's first id.
            later.push((j - firsts.last().map_or(0, |&f| f as usize)) as u8);
        }
        let meshes = baked.iter().map(|id| instances[id.index()].mesh).collect();
        let transforms = baked.iter().map(|id| instances[id.index()].world_from_object).collect();
        Merged {
            bounds: blas.bounds(),
            blas,
            instances: baked,
            meshes,
            transforms,
            starts,
            holders,
            firsts,
            later,
        }
    }
}

/// A mesh's triangle (`None`: one its build left out) placed by `m`, as the merged BLAS
/// takes it.
fn baked_triangle(triangle: Option<Triangle>, m: &Affine3A) -> Triangle {
    // The identity keeps the mesh's own bits (a product by it can turn -0 into +0).
    match triangle {
        Some(tri) if *m == Affine3A::IDENTITY => tri,
        Some(tri) => tri.transformed(m),
        None => LEFT_OUT,
    }
}

/// The ray TLAS's entities, written to `entities` — the merged BLAS first, then the
/// instances not baked — and their world boxes to `bounds`.
fn fill_entities(merged: &Merged, instances: &[Instance], entities: &mut Vec<u32>, bounds: &mut Vec<Aabb3>) {
    let mut baked = merged.instances.iter().peekable();
    entities.clear();
    entities.push(MERGED);
    for k in 0..instances.len() as u32 {
        if baked.peek().is_some_and(|id| id.0 == k) {
            baked.next();
        } else {
            entities.push(k);
        }
    }
    bounds.clear();
    bounds.extend(
        entities
            .iter()
            .map(|&e| if e == MERGED { merged.bounds } else { instances[e as usize].world_bounds }),
    );
}

impl RayView {
    /// Writes the view: the baked instances, the merged BLAS, the ray TLAS and its wide
    /// view (the rest is made again on load from the scene's instances).
    pub(crate) fn write<'a>(&'a self, w: &mut Writer<'a>) {
        w.owned_array(Tag::MergedInstances, self.merged.instances.iter().map(|id| id.0).collect());
        self.merged.blas.write_into(w);
        self.tlas.write_into(w);
        self.tlas_wide.write(w);
    }

    /// Reads the view [`Self::write`] wrote for the scene `placed`, checking that it is
    /// one the scene could make: instances it can bake, in order (a file written before
    /// meshes placed several times were copied bakes fewer than the scene would now: it is
    /// read as it is, and made again at the scene's first update), their triangles in the
    /// merged BLAS bit for bit, and a ray TLAS over the merged BLAS and the kept
    /// instances' boxes.
    pub(crate) fn read(r: &mut Reader, placed: &Placements<'_>) -> Result<Self, FileError> {
        let bad = |m: &str| FileError::malformed(format!("ray view: {m}"));
        let ids: Vec<u32> = r.vec(Tag::MergedInstances)?;
        let in_order = ids.windows(2).all(|w| w[0] < w[1]);
        if ids.is_empty() || !in_order || !ids.iter().all(|&id| placed.may_bake(id as usize)) {
            return Err(bad("its instances are not ones the scene can bake"));
        }
        let baked: Vec<InstanceId> = ids.into_iter().map(InstanceId).collect();
        let blas = TriangleBlas::read_named(r, "merged blas")?;
        let (meshes, instances) = (placed.meshes, placed.instances);
        if placed.meshes.first().map(|m| m.intersector()) != Some(blas.intersector()) {
            return Err(bad("the merged BLAS has another triangle test than the scene"));
        }
        let mut starts = Vec::with_capacity(baked.len() + 1);
        let mut next = 0u64;
        // The merged triangles by id, once: a passing read leaves no id map behind.
        let merged = blas.triangles_by_id();
        for id in &baked {
            starts.push(next as u32);
            let instance = &instances[id.index()];
            let mesh = &meshes[instance.mesh.index()];
            for (t, tri) in mesh.triangles_by_id().into_iter().enumerate() {
                let want = baked_triangle(tri, &instance.world_from_object);
                let same = match merged.get(next as usize + t) {
                    Some(Some(have)) => bytemuck::bytes_of(have) == bytemuck::bytes_of(&want),
                    Some(None) => !want.is_usable(),
                    None => false,
                };
                if !same {
                    return Err(bad("a merged triangle is not its instance's"));
                }
            }
            next += mesh.triangle_count() as u64;
        }
        if next != blas.bvh().input_count() as u64 {
            return Err(bad("the merged BLAS has another count of triangles"));
        }
        starts.push(next as u32);
        let merged = Merged::assemble(blas, baked, starts, instances);
        let (mut entities, mut bounds) = (Vec::new(), Vec::new());
        fill_entities(&merged, instances, &mut entities, &mut bounds);
        let tlas = EntityTlas::read_named(r, "ray tlas", &bounds)?;
        let tlas_wide = tlas.read_wide(r, "ray tlas")?;
        Ok(Self { merged, entities, bounds, tlas, tlas_wide })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `locate` against a scan of the starts, for instances of every size around a
    /// group of 64 ids, empty ones included.
    #[test]
    fn locate_finds_each_id_like_a_scan() {
        let sizes = [0u32, 1, 3, 0, 0, 63, 64, 65, 1, 1, 1, 200, 0, 128, 2, 7, 0, 129, 64, 1, 0];
        let mut starts = vec![0u32];
        for s in sizes {
            starts.push(starts.last().unwrap() + s);
        }
        let tri = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y);
        let blas = TriangleBlas::from_triangles(&[tri], &BuildParams::sah()).unwrap();
        let instances: Vec<Instance> = (0..sizes.len())
            .map(|k| Instance::new(MeshId(k as u32), Affine3A::IDENTITY, blas.bounds()))
            .collect();
        let baked = (0..sizes.len() as u32).map(InstanceId).collect();
        let merged = Merged::assemble(blas, baked, starts.clone(), &instances);
        for id in 0..*starts.last().unwrap() {
            // The last instance whose start is at or below the id: the one holding it.
            let k = (0..sizes.len()).rev().find(|&k| starts[k] <= id && sizes[k] > 0).unwrap();
            assert_eq!(merged.locate_index(id), (k, id - starts[k]), "id {id}");
        }
    }

    /// A lone instance turned by quarter turns and scaled alike on every axis keeps its
    /// mesh's tree, refitted into the world: the same nodes in the same order, every box
    /// holding its world triangles, the world triangles' hits; any other turn, or a
    /// scale that differs by axis, gets a build of its own.
    #[test]
    fn a_lone_instance_turned_by_quarter_turns_keeps_its_tree() {
        use glam::{Mat3, Quat};
        let sphere = crate::generate::icosphere(3);
        let quarter = Affine3A::from_mat3_translation(
            Mat3::from_cols(Vec3::new(0.0, 0.0, -2.0), Vec3::new(2.0, 0.0, 0.0), Vec3::new(0.0, -2.0, 0.0)),
            Vec3::new(5.0, -1.0, 3.0),
        );
        let turned = Affine3A::from_rotation_translation(Quat::from_rotation_y(0.5), Vec3::X);
        let stretched = Affine3A::from_scale(Vec3::new(1.0, 2.0, 1.0));
        assert!(maps_axes_alike(&quarter) && maps_axes_alike(&Affine3A::IDENTITY));
        assert!(!maps_axes_alike(&turned) && !maps_axes_alike(&stretched));
        assert!(!maps_axes_alike(&Affine3A::from_scale(Vec3::ZERO)));
        // The mesh's tree from the median builder, which the scene's SAH build of the
        // world triangles would not make: a kept tree shows.
        let own = Arc::new(
            TriangleBlas::from_indexed(&sphere.vertices, &sphere.indices, &BuildParams::median()).unwrap(),
        );
        for (m, kept) in [(quarter, true), (turned, false), (stretched, false)] {
            let mut builder = crate::SceneBuilder::new(BuildParams::sah());
            let mesh = builder.add_blas(own.clone());
            builder.add_instance(mesh, m).unwrap();
            let scene = builder.build().unwrap();
            let view = scene.rays.as_ref().expect("a transformed lone instance is baked");
            let own = scene.mesh(mesh).unwrap().bvh();
            let merged = view.merged.blas.bvh();
            let same_tree = own.nodes().len() == merged.nodes().len()
                && own.indices() == merged.indices()
                && own.nodes().iter().zip(merged.nodes()).all(|(a, b)| a.is_leaf() == b.is_leaf());
            assert_eq!(same_tree, kept, "{m:?}");
            // Every box holds its triangles in the world, whichever way it was made.
            let world: Vec<Triangle> = (0..sphere.indices.len() as u32)
                .map(|t| {
                    scene.triangle(crate::SceneTriangle { instance: InstanceId(0), triangle: t }).unwrap()
                })
                .collect();
            assert!(view.merged.blas.validate(&world).is_ok(), "{m:?}");
            let mut rng = crate::generate::SplitMix64::new(7);
            let (mut hits, mut checked) = (0, 0);
            for _ in 0..2000 {
                let from = m.transform_point3(Vec3::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0), 4.0));
                let to = m.transform_point3(Vec3::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), 0.0));
                let ray = Ray::new(from, to - from);
                let brute = (0..sphere.indices.len() as u32)
                    .filter_map(|t| {
                        let tri =
                            scene.triangle(crate::SceneTriangle { instance: InstanceId(0), triangle: t })?;
                        tri.intersect_with(scene.mesh(mesh).unwrap().intersector(), &ray, f32::INFINITY)
                            .map(|h| (h.t, t))
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                let hit = scene.closest_hit(&ray);
                assert_eq!(hit.map(|h| h.hit.t), brute.map(|b| b.0), "{m:?} {ray:?}");
                hits += usize::from(hit.is_some());
                checked += 1;
            }
            assert!(hits > checked / 2, "{hits} of {checked}: too few hits to mean anything");
        }
    }

    /// A file whose ray view bakes fewer instances than the scene would now (as one
    /// written before meshes placed several times were copied) loads as it was written,
    /// answers every ray as the instances do, and is baked as the scene would be now at
    /// its first update.
    #[test]
    fn a_view_baking_fewer_instances_loads_as_written() {
        use crate::generate::icosphere;
        use crate::{SceneBuilder, UpdatePolicy};
        // A body of 80 triangles and a wheel of 20 placed three times: copies of at least a
        // quarter of the body's triangles, within the budget.
        let (sphere, small) = (icosphere(1), icosphere(0));
        let wheel_vertices: Vec<Vec3> = small.vertices.iter().map(|&v| v * 0.4).collect();
        let build = |bake: bool| {
            let mut b = SceneBuilder::new(BuildParams::sah()).with_baking(bake);
            let body = b.add_mesh(&sphere.vertices, &sphere.indices).unwrap();
            let wheel = b.add_mesh(&wheel_vertices, &small.indices).unwrap();
            b.add_instance(body, Affine3A::from_translation(Vec3::Z * 0.5)).unwrap();
            for x in [-1.5f32, 1.5, 3.0] {
                b.add_instance(wheel, Affine3A::from_translation(Vec3::new(x, -0.8, 0.2))).unwrap();
            }
            b.build().unwrap()
        };
        let (mut scene, instanced) = (build(true), build(false));
        assert_eq!(scene.baked_instances(), 4, "the body and its three wheels");
        // The view of the older rule: the body alone (placed away from the origin, so
        // baked by itself), its copies held as moved, so kept.
        let tlas_params = *scene.tlas.bvh().params();
        let older = Placements {
            meshes: &scene.meshes,
            instances: &scene.instances,
            moved: &[false, true, true, true],
        };
        let view = RayView::build(&older, &mut BakeScratch::default(), &scene.blas_params, &tlas_params)
            .unwrap()
            .unwrap();
        assert_eq!(view.merged.instances, [InstanceId(0)]);
        scene.rays = Some(view);
        let mut loaded = Scene::from_bytes(&scene.to_bytes()).expect("an older view loads");
        assert_eq!(loaded.baked_instances(), 1, "read as it was written");
        let mut rng = crate::generate::SplitMix64::new(3);
        let mut hits = 0;
        for _ in 0..2000 {
            let o = Vec3::new(rng.range(-4.0, 5.0), rng.range(-3.0, 3.0), rng.range(-4.0, 4.0));
            let d = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            let ray = Ray::new(o, d);
            let (got, want) = (loaded.closest_hit(&ray), instanced.closest_hit(&ray));
            assert_eq!(
                got.map(|h| (h.instance, h.mesh, h.hit.triangle)),
                want.map(|h| (h.instance, h.mesh, h.hit.triangle))
            );
            assert_eq!(loaded.any_hit(&ray).is_some(), want.is_some());
            hits += usize::from(got.is_some_and(|h| h.instance != InstanceId(0)));
        }
        assert!(hits > 20, "only {hits} rays reached a kept wheel");
        // Its first update bakes as the scene would now: nothing moved, so all four.
        let transforms: Vec<Affine3A> = loaded.instances.iter().map(|i| i.world_from_object).collect();
        loaded.update_instances(&transforms, UpdatePolicy::Refit).unwrap();
        assert_eq!(loaded.baked_instances(), 4);
    }
}
