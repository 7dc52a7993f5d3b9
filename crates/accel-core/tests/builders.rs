//! Builder behaviour: the median build is exactly the object-median split, SAH beats it, depth
//! stays bounded on adversarial inputs, statistics add up, bad parameters are refused.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;
use accel_core::generate::{random_boxes, terrain};
use accel_core::{Aabb3, BuildError, BuildParams, Bvh, BvhNode, MAX_DEPTH, TriangleBlas, Vec3};
use common::usable_bounds;
use std::cmp::Ordering;

/// The object-median build written the obvious way: full sort at every node.
fn spec_median(bounds: &[Aabb3]) -> (Vec<(Aabb3, i32, i32)>, Vec<u32>) {
    fn node(bounds: &[Aabb3], ids: &mut [u32], start: usize, out: &mut Vec<(Aabb3, i32, i32)>) -> usize {
        let index = out.len();
        let b = ids.iter().fold(Aabb3::EMPTY, |acc, &i| acc.union(bounds[i as usize]));
        out.push((b, -(start as i32) - 1, ids.len() as i32));
        if ids.len() <= 4 {
            return index;
        }
        let c = ids.iter().fold(Aabb3::EMPTY, |acc, &i| acc.grow(bounds[i as usize].centroid()));
        let axis = c.largest_axis();
        ids.sort_by(|&a, &b| -> Ordering {
            let (ca, cb) = (bounds[a as usize].centroid()[axis], bounds[b as usize].centroid()[axis]);
            ca.total_cmp(&cb).then(a.cmp(&b))
        });
        let mid = ids.len() / 2;
        let (l, r) = ids.split_at_mut(mid);
        let left = node(bounds, l, start, out);
        let right = node(bounds, r, start + mid, out);
        out[index] = (b, left as i32, right as i32);
        index
    }
    let mut ids: Vec<u32> = (0..bounds.len() as u32).collect();
    let mut out = Vec::new();
    node(bounds, &mut ids, 0, &mut out);
    (out, ids)
}

#[test]
fn median_build_is_exactly_the_object_median_split() {
    for (n, seed) in [(1, 1), (5, 2), (9, 3), (1000, 4), (4097, 5)] {
        let mut boxes = random_boxes(n, 100.0, 3.0, seed);
        // Duplicates make ties that only the index order breaks.
        for i in (0..n).step_by(7) {
            boxes[i] = boxes[0];
        }
        let bvh = Bvh::build(&boxes, &BuildParams::median()).unwrap();
        bvh.validate(&boxes).unwrap();
        let (nodes, ids) = spec_median(&boxes);
        let ours: Vec<(Aabb3, i32, i32)> =
            bvh.nodes().iter().map(|n: &BvhNode| (n.bounds(), n.left, n.right)).collect();
        assert_eq!(ours, nodes, "n = {n}");
        assert_eq!(bvh.indices(), &ids[..], "n = {n}");
    }
}

#[test]
fn sah_costs_less_than_median_on_a_mesh_and_bins_help() {
    let mesh = terrain(64, 100.0, 9);
    let tris = mesh.triangles();
    let cost = |p: BuildParams| {
        let blas = TriangleBlas::from_triangles(&tris, &p).unwrap();
        blas.validate(&tris).unwrap();
        blas.bvh().stats().sah_cost
    };
    let median = cost(BuildParams::median());
    let sah8 = cost(BuildParams::sah().with_bins(8));
    let sah64 = cost(BuildParams::sah().with_bins(64));
    assert!(sah8 < median, "sah8 {sah8} median {median}");
    assert!(sah64 <= sah8 * 1.02, "sah64 {sah64} sah8 {sah8}");
}

/// Lanes a leaf test of `block` primitives at a time leaves empty, over all leaves.
fn padding(bvh: &Bvh, block: usize) -> usize {
    bvh.nodes()
        .iter()
        .filter(|n| n.is_leaf())
        .map(|n| n.leaf_range().len().next_multiple_of(block) - n.leaf_range().len())
        .sum()
}

#[test]
fn building_in_blocks_fills_the_blocks_and_keeps_every_primitive() {
    let mesh = terrain(64, 100.0, 9);
    let tris = mesh.triangles();
    let bounds = usable_bounds(&tris);
    for params in [BuildParams::sah(), BuildParams::sah().with_bins(32), BuildParams::high_quality()] {
        let plain = Bvh::build(&bounds, &params).unwrap();
        let blocked = Bvh::build_in_blocks(&bounds, &params, 4).unwrap();
        blocked.validate(&bounds).unwrap();
        let (before, after) = (padding(&plain, 4), padding(&blocked, 4));
        // Triangles over empty lanes: about a fifth of the lanes were padding before.
        assert!(after * 20 < tris.len(), "{params:?}: {after} empty lanes for {} triangles", tris.len());
        assert!(after * 2 < before, "{params:?}: {after} empty lanes in blocks, {before} without");
        // The price in plain SAH cost is small.
        let (cost, blocked_cost) = (plain.stats().sah_cost, blocked.stats().sah_cost);
        assert!(blocked_cost < cost * 1.08, "{params:?}: SAH {blocked_cost} in blocks, {cost} without");
    }
    // Blocks of one are the plain build, bit for bit; the median build has no costs to round.
    let params = BuildParams::sah();
    assert_eq!(Bvh::build_in_blocks(&bounds, &params, 1).unwrap(), Bvh::build(&bounds, &params).unwrap());
    let median = BuildParams::median();
    assert_eq!(Bvh::build_in_blocks(&bounds, &median, 4).unwrap(), Bvh::build(&bounds, &median).unwrap());
}

#[test]
fn reinsertion_lowers_the_sah_cost_and_keeps_every_primitive() {
    let mesh = terrain(48, 100.0, 3);
    let tris = mesh.triangles();
    // Clutter of mixed sizes, where top-down splits go wrong most: what reinsertion fixes.
    let mut clutter = random_boxes(3000, 100.0, 0.5, 11);
    clutter.extend(random_boxes(300, 100.0, 20.0, 12));
    for (name, boxes) in [("terrain", usable_bounds(&tris)), ("clutter", clutter)] {
        for base in [BuildParams::sah(), BuildParams::median(), BuildParams::sah().with_max_leaf_size(1)] {
            let plain = Bvh::build(&boxes, &base.with_reinsertion_probe(false)).unwrap();
            let refined = Bvh::build(&boxes, &base.with_reinsertion(4)).unwrap();
            refined.validate(&boxes).unwrap();
            let (a, b) = (plain.stats(), refined.stats());
            assert_eq!(a.leaf_size_histogram, b.leaf_size_histogram, "{name}: leaves stay as built");
            assert_eq!((a.nodes, a.primitives), (b.nodes, b.primitives));
            assert!(
                b.sah_cost <= a.sah_cost * (1.0 + 1e-9),
                "{name} {base:?}: {} -> {}",
                a.sah_cost,
                b.sah_cost
            );
            eprintln!("{name} {base:?}: {} -> {}", a.sah_cost, b.sah_cost);
            if name == "clutter" {
                // Observed: 0.6% (median) to 1.7% (SAH, 1-leaves) cheaper; a no-op fails.
                assert!(b.sah_cost < a.sah_cost * 0.997, "{name} {base:?}: {} -> {}", a.sah_cost, b.sah_cost);
            }
            assert_eq!(refined, Bvh::build(&boxes, &base.with_reinsertion(4)).unwrap(), "deterministic");
        }
    }
}

#[test]
fn the_reinsertion_probe_leaves_well_split_inputs_nearly_as_built() {
    let terrain_boxes = usable_bounds(&terrain(48, 100.0, 3).triangles());
    let mut clutter = random_boxes(3000, 100.0, 0.5, 11);
    clutter.extend(random_boxes(300, 100.0, 20.0, 12));
    for (name, boxes) in [("terrain", terrain_boxes), ("clutter", clutter)] {
        let plain = Bvh::build(&boxes, &BuildParams::sah().with_reinsertion_probe(false)).unwrap();
        let probed = Bvh::build(&boxes, &BuildParams::sah()).unwrap();
        probed.validate(&boxes).unwrap();
        assert_eq!(probed, Bvh::build(&boxes, &BuildParams::sah()).unwrap(), "{name}: deterministic");
        let (a, b) = (plain.stats(), probed.stats());
        assert_eq!(a.leaf_size_histogram, b.leaf_size_histogram, "{name}: leaves stay as built");
        eprintln!("{name}: {} -> {} with the probe", a.sah_cost, b.sah_cost);
        assert!(b.sah_cost <= a.sah_cost * (1.0 + 1e-9), "{name}: {} -> {}", a.sah_cost, b.sah_cost);
        // Top-down SAH splits both well (a full round gains under 1% on them, unlike the
        // kitchen's 18%: see the real-scene test): the probe gains less than 1%, so the
        // tree stays exactly as built. The full-round branch is tested on a random tree in
        // `reinsert`'s unit tests.
        assert_eq!((plain.nodes(), plain.indices()), (probed.nodes(), probed.indices()), "{name}");
    }
    // Median builds and explicit rounds do not probe.
    let boxes = random_boxes(2000, 100.0, 3.0, 5);
    let median = BuildParams::median();
    assert!(!median.reinsertion_probe);
    let with = Bvh::build(&boxes, &BuildParams::sah().with_reinsertion(2)).unwrap();
    let without =
        Bvh::build(&boxes, &BuildParams::sah().with_reinsertion(2).with_reinsertion_probe(false)).unwrap();
    assert_eq!(
        (with.nodes(), with.indices()),
        (without.nodes(), without.indices()),
        "with rounds asked for, the probe changes nothing"
    );
}

#[test]
fn depth_stays_bounded_on_adversarial_inputs() {
    let n = 20_000;
    let line: Vec<Aabb3> = (0..n)
        .map(|i| Aabb3::new(Vec3::new(i as f32, 0.0, 0.0), Vec3::new(i as f32 + 0.5, 1.0, 1.0)))
        .collect();
    // Exponential spacing: every SAH split would peel one primitive off the end.
    let exponential: Vec<Aabb3> = (0..n)
        .map(|i| {
            let x = 1.0009f32.powi(i as i32 * 10 % 100_000) * if i % 2 == 0 { 1.0 } else { -1.0 };
            Aabb3::new(Vec3::splat(x), Vec3::splat(x) + 1e-3)
        })
        .collect();
    let chain: Vec<Aabb3> = (0..n)
        .map(|i| {
            let x = 2f32.powi((i % 120) as i32) + i as f32;
            Aabb3::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x * 1.0001, 1.0, 1.0))
        })
        .collect();
    let identical = vec![Aabb3::new(Vec3::ONE, Vec3::splat(2.0)); n];
    let mut deepest = 0;
    for boxes in [line, exponential, chain, identical] {
        for params in [
            BuildParams::median(),
            BuildParams::sah(),
            BuildParams::sah().with_max_leaf_size(1).with_bins(64),
            BuildParams::high_quality().with_max_leaf_size(1),
        ] {
            let bvh = Bvh::build(&boxes, &params).unwrap();
            bvh.validate(&boxes).unwrap();
            let stats = bvh.stats();
            assert!(stats.max_depth <= MAX_DEPTH, "{params:?}: depth {}", stats.max_depth);
            deepest = deepest.max(stats.max_depth);
            let max_leaf = stats.leaf_size_histogram.len() - 1;
            assert!(max_leaf <= params.max_leaf_size as usize, "{params:?}: leaf of {max_leaf}");
        }
    }
    eprintln!("deepest leaf over the adversarial inputs: {deepest}");
    // The inputs must really drive SAH past the balanced depth (~12), or the guard is untested.
    assert!(deepest > 32, "deepest {deepest}");
}

#[test]
fn coincident_centroids_fall_back_to_halving() {
    let boxes = vec![Aabb3::new(Vec3::ZERO, Vec3::ONE); 1000];
    let bvh = Bvh::build(&boxes, &BuildParams::sah()).unwrap();
    bvh.validate(&boxes).unwrap();
    let stats = bvh.stats();
    // Halving 1000 down to leaves of at most 8: depth 7, all leaves full-ish.
    assert_eq!(stats.max_depth, 7);
    assert!(stats.leaf_size_histogram.iter().skip(9).all(|&c| c == 0));
}

#[test]
fn statistics_add_up() {
    let boxes = random_boxes(5000, 100.0, 2.0, 77);
    for params in [BuildParams::median(), BuildParams::sah()] {
        let bvh = Bvh::build(&boxes, &params).unwrap();
        let s = bvh.stats();
        assert_eq!(s.nodes, 2 * s.leaves - 1);
        assert_eq!(s.leaf_size_histogram.iter().sum::<usize>(), s.leaves);
        let prims: usize = s.leaf_size_histogram.iter().enumerate().map(|(k, c)| k * c).sum();
        assert_eq!(prims, 5000);
        assert_eq!(s.bytes, s.nodes * 32 + 5000 * 4);
        assert!(s.mean_leaf_depth > 0.0 && s.mean_leaf_depth <= s.max_depth as f64);
        // The cost of a tree is at least that of its root and at least one leaf level.
        assert!(s.sah_cost > 1.0);
    }
    // A single leaf: cost = count (the root is the only node, a leaf).
    let one = Bvh::build(&boxes[..3], &BuildParams::median()).unwrap();
    assert_eq!(one.stats().sah_cost, 3.0);
    assert_eq!(Bvh::build(&[], &BuildParams::sah()).unwrap().stats().sah_cost, 0.0);
}

#[test]
fn invalid_boxes_are_excluded_and_counted() {
    let mut boxes = random_boxes(100, 10.0, 1.0, 5);
    boxes[3] = Aabb3::new(Vec3::splat(f32::NAN), Vec3::ONE);
    boxes[50] = Aabb3::new(Vec3::ZERO, Vec3::new(f32::INFINITY, 1.0, 1.0));
    boxes[70] = Aabb3::EMPTY;
    let bvh = Bvh::build(&boxes, &BuildParams::sah()).unwrap();
    bvh.validate(&boxes).unwrap();
    assert_eq!(bvh.excluded(), 3);
    assert_eq!(bvh.primitive_count(), 97);
    assert!(bvh.bounds().is_valid(), "a NaN box must not poison the root");
    assert!(!bvh.indices().contains(&3));
}

#[test]
fn bad_parameters_and_indices_are_typed_errors() {
    let boxes = random_boxes(10, 1.0, 1.0, 1);
    assert_eq!(Bvh::build(&boxes, &BuildParams::sah().with_bins(4)), Err(BuildError::InvalidBinCount(4)));
    assert_eq!(Bvh::build(&boxes, &BuildParams::sah().with_bins(65)), Err(BuildError::InvalidBinCount(65)));
    let too_many = BuildParams::MAX_REINSERTION_PASSES + 1;
    assert_eq!(
        Bvh::build(&boxes, &BuildParams::sah().with_reinsertion(too_many)),
        Err(BuildError::InvalidReinsertionPasses(too_many))
    );
    assert_eq!(
        Bvh::build(&boxes, &BuildParams::median().with_max_leaf_size(0)),
        Err(BuildError::InvalidLeafSize(0))
    );
    for block in [0, BuildParams::MAX_LEAF_SIZE + 1] {
        assert_eq!(
            Bvh::build_in_blocks(&boxes, &BuildParams::sah(), block),
            Err(BuildError::InvalidLeafBlock(block))
        );
    }
    let err =
        TriangleBlas::from_indexed(&[Vec3::ZERO, Vec3::X], &[[0, 1, 2]], &BuildParams::sah()).unwrap_err();
    assert_eq!(err, BuildError::IndexOutOfRange { triangle: 0, index: 2, vertex_count: 2 });
    assert!(err.to_string().contains("vertex 2"));
}

#[test]
fn empty_and_single_inputs() {
    for params in [BuildParams::median(), BuildParams::sah()] {
        let empty = Bvh::build(&[], &params).unwrap();
        empty.validate(&[]).unwrap();
        assert_eq!(empty.nodes().len(), 1);
        assert!(empty.root().is_leaf());
        let one = [Aabb3::new(Vec3::ZERO, Vec3::ONE)];
        let single = Bvh::build(&one, &params).unwrap();
        single.validate(&one).unwrap();
        assert_eq!(single.depth(), 0);
    }
}
