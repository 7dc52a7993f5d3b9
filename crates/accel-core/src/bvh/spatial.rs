//! The spatial-split builder (SBVH, Stich, Friedrich and Dietrich 2009): binned SAH whose
//! nodes may also cut space, so that a primitive that straddles the cut goes to both
//! sides, each side holding only the part of it on that side.
//!
//! Where primitives of very different sizes overlap (a room's walls and floor over its
//! furniture), no split of the primitives themselves separates them: both sides' boxes
//! span the room. A spatial split cuts the long primitives instead, so rays test fewer
//! nodes and triangles, at the price of primitives that sit in more than one leaf.
//!
//! Each node weighs the best object split (binned by centroid, as
//! [`BuildStrategy::BinnedSah`] does) against the best spatial split (the node's box cut
//! into equal bins, each reference clipped into every bin it spans), by the same SAH
//! costs, leaf blocks included. The spatial search runs only where the object split's two
//! sides overlap by more than [`SPATIAL_MIN_OVERLAP`] of the root's area. A reference that
//! straddles the chosen plane is split in two only when that is cheaper than sending it
//! whole to either side (Stich's "reference unsplitting"), and only while the build's
//! budget of extra references ([`SPATIAL_EXTRA_REFERENCES`] of the primitives) lasts.
//!
//! The builder knows boxes only; its owner clips: `clip(primitive, within, axis, at)`
//! gives the boxes of the parts of the primitive inside `within` on either side of the
//! plane `axis = at` (an empty box where no part lies), conservatively.

#[cfg(feature = "parallel")]
use super::build::PARALLEL_THRESHOLD;
use super::build::{LeafBlocks, ceil_log2};
use super::{BuildError, BuildParams, BuildStrategy, Bvh, BvhNode, MAX_DEPTH, MAX_PRIMITIVES};
use crate::Aabb3;

/// How much of the root's half area the object split's two sides must share before a
/// node also searches for a spatial split: Stich et al.'s α (they use 1e-5). A node no
/// larger than this cannot get one, and its subtree is left to the binned builder, so
/// the larger value keeps the searches, most of the build's time, to the top of the tree,
/// where the cuts that pay are.
pub const SPATIAL_MIN_OVERLAP: f32 = 1e-3;

/// The most references one primitive may have (a part cut at most 6 times over): what
/// bounds the work of naming a triangle once in shape and pair queries, and what a load
/// accepts.
pub const SPATIAL_MAX_COPIES: u32 = 64;

/// The most references a build may add, as a share of its primitives: memory grows with
/// every copy. A node may spend what its parent left it, shared by size, and searches
/// only cuts whose straddlers fit in that share.
pub const SPATIAL_EXTRA_REFERENCES: f32 = 0.5;

/// A primitive as one node sees it: the box of its part inside the node, and its index.
#[derive(Clone, Copy)]
struct Reference {
    bounds: Aabb3,
    primitive: u32,
    /// How many times the part it stands for was cut in two on the way here: a
    /// primitive has at most `2^splits` references, and a reference at
    /// [`SPLIT_DEPTH`] is never cut again.
    splits: u32,
}

/// The most times one part of a primitive is cut in two, so that no primitive has more
/// than [`SPATIAL_MAX_COPIES`] references.
const SPLIT_DEPTH: u32 = SPATIAL_MAX_COPIES.ilog2();

/// How a node is cut.
#[derive(Clone, Copy)]
enum Split {
    /// Centroids in bins `0..=last_left_bin` of `axis` go left.
    Object { axis: usize, origin: f32, scale: f32, bins: usize, last_left_bin: usize },
    /// Space is cut at `axis = at`; `left` and `right` are the two sides' boxes and
    /// counts as the sweep found them (what reference unsplitting compares against).
    Spatial { axis: usize, at: f32, left: (Aabb3, u32), right: (Aabb3, u32) },
}

/// A split and its SAH cost `A(L)·n_L + A(R)·n_R` (half areas, counts in blocks).
#[derive(Clone, Copy)]
struct Candidate {
    split: Split,
    cost: f32,
    /// The half area both sides share (object splits; spatial splits share none).
    overlap: f32,
}

/// One bin of a sweep: the box of what falls in it, and counts.
#[derive(Clone, Copy)]
struct Bin {
    bounds: Aabb3,
    /// Object bins: references whose centroid falls here. Spatial bins: references that
    /// start here.
    count: u32,
    /// Spatial bins: references that end here.
    ends: u32,
}

impl Bin {
    const EMPTY: Self = Self { bounds: Aabb3::EMPTY, count: 0, ends: 0 };

    #[inline]
    fn merge(&mut self, o: &Bin) {
        self.bounds = self.bounds.union(o.bounds);
        self.count += o.count;
        self.ends += o.ends;
    }
}

/// A spatial build under way: its settings, the tree so far (nodes in depth-first order,
/// the slots' primitives) and the bins every node's sweeps reuse.
struct SpatialBuilder<'c, C> {
    clip: &'c C,
    params: BuildParams,
    bins: usize,
    /// The leaf tests' block, which the SAH counts references in.
    blocks: LeafBlocks,
    /// What the binned subtrees keep whole (see [`super::build::build`]).
    whole: u32,
    /// [`SPATIAL_MIN_OVERLAP`] of the root's half area: the overlap a node's object split
    /// must exceed for the node to search for a spatial split.
    min_overlap: f32,
    nodes: Vec<BvhNode>,
    indices: Vec<u32>,
    max_depth: u32,
    scratch: Vec<Bin>,
}

/// Builds the spatial-split tree over `bounds` with `clip` (see the module docs). The
/// result's slots may name a primitive more than once, in different leaves; each leaf's
/// box holds the parts of its primitives that it stands for, not necessarily their whole
/// boxes.
pub(super) fn build<C>(
    bounds: &[Aabb3],
    clip: &C,
    params: &BuildParams,
    block: u32,
    whole: u32,
) -> Result<Bvh, BuildError>
where
    C: Fn(u32, &Aabb3, usize, f32) -> (Aabb3, Aabb3) + Sync,
{
    params.check()?;
    let BuildStrategy::Spatial { bins } = params.strategy else {
        return super::build::build(bounds, params, block, whole);
    };
    if !(1..=BuildParams::MAX_LEAF_SIZE).contains(&block) {
        return Err(BuildError::InvalidLeafBlock(block));
    }
    if bounds.len() > MAX_PRIMITIVES {
        return Err(BuildError::TooManyPrimitives(bounds.len()));
    }
    let refs: Vec<Reference> = (0..bounds.len() as u32)
        .filter(|&i| bounds[i as usize].is_valid())
        .map(|i| Reference { bounds: bounds[i as usize], primitive: i, splits: 0 })
        .collect();
    let excluded = (bounds.len() - refs.len()) as u32;
    let root_bounds = refs.iter().fold(Aabb3::EMPTY, |b, r| b.union(r.bounds));
    // The budget keeps the slots, and so the node encoding, within `MAX_PRIMITIVES`.
    let extra = ((refs.len() as f64 * f64::from(SPATIAL_EXTRA_REFERENCES)) as usize)
        .min(MAX_PRIMITIVES.saturating_sub(refs.len()));
    let mut builder = SpatialBuilder {
        clip,
        params: *params,
        bins: bins as usize,
        blocks: LeafBlocks::new(block),
        whole,
        min_overlap: root_bounds.half_area() * SPATIAL_MIN_OVERLAP,
        nodes: Vec::with_capacity(2 * refs.len().max(1)),
        indices: Vec::with_capacity(refs.len() + refs.len() / 4),
        max_depth: 0,
        scratch: vec![Bin::EMPTY; 2 * BuildParams::MAX_BINS as usize],
    };
    builder.build_node(refs, 0, extra);
    let SpatialBuilder { nodes, mut indices, max_depth, .. } = builder;
    indices.shrink_to_fit();
    Ok(super::build::finish(nodes, indices, bounds.len(), excluded, max_depth, params, None))
}

impl<C> SpatialBuilder<'_, C>
where
    C: Fn(u32, &Aabb3, usize, f32) -> (Aabb3, Aabb3) + Sync,
{
    /// What `count` references cost a leaf test (see [`LeafBlocks`]).
    #[inline]
    fn tested(&self, count: u32) -> f32 {
        self.blocks.cost(count)
    }

    /// Builds the subtree over `refs` at `depth`, which may add up to `budget` references;
    /// returns its node index. What a split leaves of its budget is shared between its
    /// sides by their sizes, so that the top of the tree cannot spend it all.
    fn build_node(&mut self, refs: Vec<Reference>, depth: u32, budget: usize) -> u32 {
        let index = self.nodes.len() as u32;
        self.max_depth = self.max_depth.max(depth);
        let bounds = refs.iter().fold(Aabb3::EMPTY, |b, r| b.union(r.bounds));
        // No split below a node smaller than the overlap a spatial search needs can be
        // spatial (two sides share at most the smaller side's area): the rest of the
        // subtree is plain binned SAH, which the binned builder makes much faster.
        if bounds.half_area() <= self.min_overlap && refs.len() > 1 {
            self.append_binned(&refs, depth);
            return index;
        }
        let mut budget = budget;
        let Some((left, right)) = self.cut(&refs, &bounds, depth, &mut budget) else {
            let start = self.indices.len() as u32;
            self.indices.extend(refs.iter().map(|r| r.primitive));
            self.nodes.push(BvhNode::leaf(bounds, start, refs.len() as u32));
            return index;
        };
        drop(refs);
        self.nodes.push(BvhNode::leaf(bounds, 0, 0));
        let share = (budget as u128 * left.len() as u128 / (left.len() + right.len()) as u128) as usize;
        // Large nodes' sides are built on rayon's threads, each into a tree of its own,
        // then appended in the order the sequential build lays them out: the same tree at
        // every thread count. A small side is still worth a thread: a room's walls split
        // from its furniture leave one side small and the other most of the work below.
        #[cfg(feature = "parallel")]
        if left.len() + right.len() >= PARALLEL_THRESHOLD
            && left.len().min(right.len()) >= PARALLEL_THRESHOLD / 16
        {
            let (mut lower, mut upper) = (self.fork(), self.fork());
            rayon::join(
                || lower.build_node(left, depth + 1, share),
                || upper.build_node(right, depth + 1, budget - share),
            );
            let l = self.append(lower.nodes, lower.indices, lower.max_depth);
            let r = self.append(upper.nodes, upper.indices, upper.max_depth);
            self.nodes[index as usize] = BvhNode::inner(bounds, l, r);
            return index;
        }
        let l = self.build_node(left, depth + 1, share);
        let r = self.build_node(right, depth + 1, budget - share);
        self.nodes[index as usize] = BvhNode::inner(bounds, l, r);
        index
    }

    /// An empty builder with the same settings, for a subtree built on another thread.
    #[cfg(feature = "parallel")]
    fn fork(&self) -> Self {
        SpatialBuilder {
            clip: self.clip,
            params: self.params,
            bins: self.bins,
            blocks: self.blocks,
            whole: self.whole,
            min_overlap: self.min_overlap,
            nodes: Vec::new(),
            indices: Vec::new(),
            max_depth: 0,
            scratch: vec![Bin::EMPTY; 2 * BuildParams::MAX_BINS as usize],
        }
    }

    /// Appends a subtree built on its own (its root is its node 0 and its leaves count
    /// slots from 0), renumbered into this tree, whose deepest leaf is now at least
    /// `max_depth` deep; returns where its root went.
    fn append(&mut self, nodes: Vec<BvhNode>, slots: Vec<u32>, max_depth: u32) -> u32 {
        let (node_base, slot_base) = (self.nodes.len() as u32, self.indices.len() as u32);
        self.max_depth = self.max_depth.max(max_depth);
        self.indices.extend(slots);
        self.nodes.extend(nodes.into_iter().map(|n| match n.kind() {
            super::NodeKind::Inner { left, right } => {
                BvhNode::inner(n.bounds(), left + node_base, right + node_base)
            }
            super::NodeKind::Leaf(range) => {
                BvhNode::leaf(n.bounds(), range.start as u32 + slot_base, range.len() as u32)
            }
        }));
        node_base
    }

    /// The node's two sides, or `None` when it stays a leaf.
    fn cut(
        &mut self,
        refs: &[Reference],
        bounds: &Aabb3,
        depth: u32,
        budget: &mut usize,
    ) -> Option<(Vec<Reference>, Vec<Reference>)> {
        let count = refs.len();
        let max_leaf = self.params.max_leaf_size as usize;
        if count <= 1 {
            return None;
        }
        // The depth guard: as in the binned build, median splits take over once the slack
        // is used up, so no leaf sits past MAX_DEPTH; and no spatial split, whose sides
        // may each hold most of the references, runs that close to it.
        let must_balance = depth + ceil_log2(count) + 1 >= MAX_DEPTH;
        let centroids = refs.iter().fold(Aabb3::EMPTY, |b, r| b.grow(r.bounds.centroid()));
        let object = if must_balance { None } else { self.best_object_split(refs, &centroids) };
        let spatial = match object {
            Some(o) if *budget > 0 && depth + ceil_log2(count) + 8 < MAX_DEPTH => {
                if o.overlap > self.min_overlap {
                    self.best_spatial_split(refs, bounds, *budget)
                } else {
                    None
                }
            }
            _ => None,
        };
        let best = match (object, spatial) {
            (Some(o), Some(s)) if s.cost < o.cost => Some(s),
            (o, _) => o,
        };
        let Some(best) = best else {
            if count <= max_leaf {
                return None;
            }
            return Some(median_halves(refs, &centroids));
        };
        // Costs in half-area units; C_t = C_i = 1, as in the binned build.
        let area = bounds.half_area();
        if count <= max_leaf && self.tested(count as u32) * area <= area + best.cost {
            return None;
        }
        let sides = self.partition(refs, best.split, budget);
        // A spatial split that leaves every reference on one side (all straddle it and
        // all were sent whole) would never end: fall back on the object split.
        match (sides, object) {
            (Some(sides), _) => Some(sides),
            (None, Some(o)) => {
                self.partition(refs, o.split, budget).or_else(|| Some(median_halves(refs, &centroids)))
            }
            (None, None) => Some(median_halves(refs, &centroids)),
        }
    }

    /// Appends the binned build's subtree over `refs` at `depth`, its nodes and slots
    /// renumbered into this tree's.
    fn append_binned(&mut self, refs: &[Reference], depth: u32) {
        let boxes: Vec<Aabb3> = refs.iter().map(|r| r.bounds).collect();
        let binned =
            BuildParams { strategy: BuildStrategy::BinnedSah { bins: self.bins as u32 }, ..self.params };
        let (nodes, slots, max_depth) =
            super::build::build_nodes(&boxes, &binned, self.blocks.block(), self.whole, depth);
        let slots = slots.iter().map(|&k| refs[k as usize].primitive).collect();
        self.append(nodes, slots, max_depth);
    }

    /// The cheapest split of the references by centroid bins.
    fn best_object_split(&mut self, refs: &[Reference], centroids: &Aabb3) -> Option<Candidate> {
        let bins = self.bins.min(refs.len().max(2));
        let mut best: Option<Candidate> = None;
        for axis in 0..3 {
            let extent = centroids.max[axis] - centroids.min[axis];
            let scale = bins as f32 / extent;
            if !(extent > 0.0 && scale.is_finite()) {
                continue;
            }
            let origin = centroids.min[axis];
            let binned = &mut self.scratch[..bins];
            binned.fill(Bin::EMPTY);
            for r in refs {
                let b = bin_of(r.bounds.centroid()[axis], origin, scale, bins);
                binned[b].bounds = binned[b].bounds.union(r.bounds);
                binned[b].count += 1;
            }
            let blocks = self.blocks;
            sweep(&mut self.scratch, bins, |b, left, right| {
                if left.count == 0 || right.count == 0 {
                    return;
                }
                let cost = left.bounds.half_area() * blocks.cost(left.count)
                    + right.bounds.half_area() * blocks.cost(right.count);
                if best.is_none_or(|s| cost < s.cost) {
                    best = Some(Candidate {
                        split: Split::Object { axis, origin, scale, bins, last_left_bin: b },
                        cost,
                        overlap: left.bounds.intersection(right.bounds).half_area(),
                    });
                }
            });
        }
        best
    }

    /// The cheapest cut of the node's box at a bin boundary, each reference clipped into
    /// the bins it spans. Only cuts whose straddlers fit in `budget` count (reference
    /// unsplitting may then send some whole).
    fn best_spatial_split(&mut self, refs: &[Reference], bounds: &Aabb3, budget: usize) -> Option<Candidate> {
        let bins = self.bins;
        let mut best: Option<Candidate> = None;
        // The node's longest axis only: each other axis would cost as much again, and its
        // cuts are rarely the cheapest.
        let axis = bounds.largest_axis();
        let (lo, hi) = (bounds.min[axis], bounds.max[axis]);
        let width = (hi - lo) / bins as f32;
        if !(width > 0.0 && width.is_finite()) {
            return None;
        }
        let scale = 1.0 / width;
        let plane = |b: usize| lo + width * b as f32;
        let binned = &mut self.scratch[..bins];
        binned.fill(Bin::EMPTY);
        for r in refs {
            let first = bin_of(r.bounds.min[axis], lo, scale, bins);
            let last = bin_of(r.bounds.max[axis], lo, scale, bins).max(first);
            binned[first].count += 1;
            binned[last].ends += 1;
            let mut rest = r.bounds;
            for (b, bin) in binned.iter_mut().enumerate().take(last).skip(first) {
                let (part, beyond) = (self.clip)(r.primitive, &rest, axis, plane(b + 1));
                bin.bounds = bin.bounds.union(part);
                rest = beyond;
            }
            binned[last].bounds = binned[last].bounds.union(rest);
        }
        let blocks = self.blocks;
        sweep(&mut self.scratch, bins, |b, left, right| {
            // Each reference starts left of the cut, ends right of it, or both.
            let straddling = (left.count + right.ends) as usize - refs.len();
            if left.count == 0 || right.ends == 0 || straddling > budget {
                return;
            }
            let cost = left.bounds.half_area() * blocks.cost(left.count)
                + right.bounds.half_area() * blocks.cost(right.ends);
            if best.is_none_or(|s| cost < s.cost) {
                best = Some(Candidate {
                    split: Split::Spatial {
                        axis,
                        at: plane(b + 1),
                        left: (left.bounds, left.count),
                        right: (right.bounds, right.ends),
                    },
                    cost,
                    overlap: 0.0,
                });
            }
        });
        best
    }

    /// The references of each side of `split`, or `None` when one side would be empty.
    fn partition(
        &mut self,
        refs: &[Reference],
        split: Split,
        budget: &mut usize,
    ) -> Option<(Vec<Reference>, Vec<Reference>)> {
        let (mut left, mut right) = (Vec::with_capacity(refs.len()), Vec::with_capacity(refs.len()));
        match split {
            Split::Object { axis, origin, scale, bins, last_left_bin } => {
                for r in refs {
                    if bin_of(r.bounds.centroid()[axis], origin, scale, bins) <= last_left_bin {
                        left.push(*r);
                    } else {
                        right.push(*r);
                    }
                }
            }
            Split::Spatial { axis, at, left: (lbox, lcount), right: (rbox, rcount) } => {
                let (nl, nr) = (self.tested(lcount), self.tested(rcount));
                let (al, ar) = (lbox.half_area(), rbox.half_area());
                for r in refs {
                    if r.bounds.max[axis] <= at {
                        left.push(*r);
                        continue;
                    }
                    if r.bounds.min[axis] >= at {
                        right.push(*r);
                        continue;
                    }
                    let (l, rt) = (self.clip)(r.primitive, &r.bounds, axis, at);
                    if l.is_empty() {
                        right.push(Reference { bounds: rt, ..*r });
                        continue;
                    }
                    if rt.is_empty() {
                        left.push(Reference { bounds: l, ..*r });
                        continue;
                    }
                    // Reference unsplitting: the straddler goes whole to a side when that
                    // costs less than both sides testing a part of it.
                    let both = al * nl + ar * nr;
                    let whole_left = lbox.union(r.bounds).half_area() * nl + ar * self.tested(rcount - 1);
                    let whole_right = al * self.tested(lcount - 1) + rbox.union(r.bounds).half_area() * nr;
                    if *budget > 0 && r.splits < SPLIT_DEPTH && both <= whole_left && both <= whole_right {
                        *budget -= 1;
                        let splits = r.splits + 1;
                        left.push(Reference { bounds: l, splits, ..*r });
                        right.push(Reference { bounds: rt, splits, ..*r });
                    } else if whole_left <= whole_right {
                        left.push(*r);
                    } else {
                        right.push(*r);
                    }
                }
            }
        }
        // A side may keep every reference (all but the split ones whole on it): its box
        // still shrinks, the budget falls, and the depth guard ends spatial splits.
        (!left.is_empty() && !right.is_empty()).then_some((left, right))
    }
}

/// The SAH sweep over the first `bins` bins of `scratch` (the rest of it, from
/// `MAX_BINS`, holds the right-to-left sums): `candidate(b, left, right)` for the cut after
/// bin `b`, with the sums of the bins on each side.
fn sweep(scratch: &mut [Bin], bins: usize, mut candidate: impl FnMut(usize, &Bin, &Bin)) {
    let (binned, suffix) = scratch.split_at_mut(BuildParams::MAX_BINS as usize);
    let (binned, suffix) = (&binned[..bins], &mut suffix[..bins]);
    let mut acc = Bin::EMPTY;
    for b in (1..bins).rev() {
        acc.merge(&binned[b]);
        suffix[b] = acc;
    }
    let mut left = Bin::EMPTY;
    for b in 0..bins - 1 {
        left.merge(&binned[b]);
        candidate(b, &left, &suffix[b + 1]);
    }
}

/// The bin of a coordinate among `bins` from `origin`, `scale` bins a unit; NaN and
/// coordinates outside fall in the end bins.
#[inline]
fn bin_of(c: f32, origin: f32, scale: f32, bins: usize) -> usize {
    (((c - origin) * scale) as i32).clamp(0, bins as i32 - 1) as usize
}

/// The two halves of the references ordered by centroid on the widest centroid axis (ties
/// by primitive): the depth guard's split, and the last resort when no bin tells the
/// centroids apart.
fn median_halves(refs: &[Reference], centroids: &Aabb3) -> (Vec<Reference>, Vec<Reference>) {
    let axis = centroids.largest_axis();
    let mut sorted = refs.to_vec();
    sorted.sort_unstable_by(|a, b| {
        a.bounds.centroid()[axis].total_cmp(&b.bounds.centroid()[axis]).then(a.primitive.cmp(&b.primitive))
    });
    let right = sorted.split_off(sorted.len() / 2);
    (sorted, right)
}
