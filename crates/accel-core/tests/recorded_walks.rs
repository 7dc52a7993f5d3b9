//! Property tests of `NodeRecorder`: recording a walk changes neither its answer nor its
//! counters, and the nodes it reports are exactly the ones the walk could have entered.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_core::{
    Aabb3, Bvh, EntityTlas, NodeKind, NodeRecorder, QueryStats, Ray, SceneBuilder, TriangleBlas, Vec3,
};
use glam::Affine3A;
use proptest::prelude::*;
use std::collections::HashSet;

/// The wide walk's gather size: a lane over a subtree of at most this many triangles is
/// one packet leaf (documented on `TraversalStats::entered`; internal to the crate).
const RAY_LEAF_GATHER: usize = 8;

mod common;
use common::{all_params, boxes, point, ray, triangles};

/// Parent of every node, by index (`u32::MAX` for the root).
fn parents(bvh: &Bvh) -> Vec<u32> {
    let mut parent = vec![u32::MAX; bvh.nodes().len()];
    for (i, n) in bvh.nodes().iter().enumerate() {
        if let NodeKind::Inner { left, right } = n.kind() {
            parent[left as usize] = i as u32;
            parent[right as usize] = i as u32;
        }
    }
    parent
}

/// Primitives in the leaves below every node.
fn primitives_below(bvh: &Bvh) -> Vec<usize> {
    fn count(bvh: &Bvh, i: u32, out: &mut [usize]) -> usize {
        let n = match bvh.nodes()[i as usize].kind() {
            NodeKind::Leaf(range) => range.len(),
            NodeKind::Inner { left, right } => count(bvh, left, out) + count(bvh, right, out),
        };
        out[i as usize] = n;
        n
    }
    let mut out = vec![0; bvh.nodes().len()];
    if !out.is_empty() {
        count(bvh, 0, &mut out);
    }
    out
}

/// The nodes below `i`, `i` included.
fn subtree(bvh: &Bvh, i: u32) -> Vec<u32> {
    let mut out = vec![i];
    let mut k = 0;
    while k < out.len() {
        if let NodeKind::Inner { left, right } = bvh.nodes()[out[k] as usize].kind() {
            out.extend([left, right]);
        }
        k += 1;
    }
    out
}

/// The leaves holding `id`: one, or several where spatial splits put copies of it in more.
fn leaves_of(bvh: &Bvh, id: u32) -> Vec<u32> {
    let slots: Vec<usize> =
        bvh.indices().iter().enumerate().filter(|&(_, &x)| x == id).map(|(s, _)| s).collect();
    (0..bvh.nodes().len() as u32)
        .filter(|&i| {
            let n = &bvh.nodes()[i as usize];
            n.is_leaf() && slots.iter().any(|s| n.leaf_range().contains(s))
        })
        .collect()
}

/// Nodes whose box, and every ancestor's box, passes `test`: what a full overlap walk enters.
fn reachable(bvh: &Bvh, test: impl Fn(&Aabb3) -> bool) -> HashSet<u32> {
    let mut out = HashSet::new();
    let mut stack = vec![0u32];
    while let Some(i) = stack.pop() {
        let n = &bvh.nodes()[i as usize];
        if !test(&n.bounds()) {
            continue;
        }
        out.insert(i);
        if let NodeKind::Inner { left, right } = n.kind() {
            stack.extend([left, right]);
        }
    }
    out
}

fn check_ray_walk(
    bvh: &Bvh,
    ray: &Ray,
    recorder: &NodeRecorder,
    hit: Option<u32>,
) -> Result<(), TestCaseError> {
    let nodes: Vec<u32> = recorder.visits.iter().map(|v| v.node).collect();
    let unique: HashSet<u32> = nodes.iter().copied().collect();
    prop_assert_eq!(unique.len(), nodes.len(), "a node was entered twice: {:?}", nodes);
    let parent = parents(bvh);
    let below = primitives_below(bvh);
    // A packet leaf of the wide walk: an entered node with at most RAY_LEAF_GATHER
    // primitives whose parent holds more (or the root). It is entered whole.
    let is_packet_root = |n: u32| {
        below[n as usize] <= RAY_LEAF_GATHER
            && (parent[n as usize] == u32::MAX || below[parent[n as usize] as usize] > RAY_LEAF_GATHER)
    };
    let mut inside_packets = HashSet::new();
    for &n in nodes.iter().filter(|&&n| is_packet_root(n)) {
        let whole = subtree(bvh, n);
        prop_assert!(whole.iter().all(|m| unique.contains(m)), "packet {} entered in part", n);
        inside_packets.extend(whole.into_iter().skip(1));
    }
    for &n in &nodes {
        prop_assert!((n as usize) < bvh.nodes().len());
        if n != 0 && !inside_packets.contains(&n) {
            // Entered only through its box: the ray reaches it within the ray's range.
            let b = bvh.nodes()[n as usize].bounds();
            prop_assert!(ray.intersect_aabb(&b, ray.t_max).is_some(), "node {} entered but missed", n);
        }
    }
    for (k, &n) in nodes.iter().enumerate() {
        // Every entered node below the root has an entered ancestor earlier in the order.
        if n != 0 {
            let mut a = parent[n as usize];
            let mut found = false;
            while a != u32::MAX {
                if nodes[..k].contains(&a) {
                    found = true;
                    break;
                }
                a = parent[a as usize];
            }
            prop_assert!(found, "node {} entered before any ancestor", n);
        }
    }
    if let Some(id) = hit {
        let leaves = leaves_of(bvh, id);
        prop_assert!(!leaves.is_empty() && (bvh.has_spatial_splits() || leaves.len() == 1));
        prop_assert!(
            leaves.iter().any(|l| unique.contains(l)),
            "none of the hit's leaves {:?} was entered",
            leaves
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(256), ..ProptestConfig::default() })]

    #[test]
    fn recorded_ray_walks_answer_and_count_like_plain_ones(
        tris in triangles(),
        rays in proptest::collection::vec(ray(1.0), 1..24),
    ) {
        for params in all_params() {
            let blas = TriangleBlas::from_triangles(&tris, &params).unwrap();
            for r in &rays {
                let mut counted = QueryStats::default();
                let want = blas.closest_hit_with_stats(r, &mut counted);
                let mut recorder = NodeRecorder::default();
                let got = blas.closest_hit_with_stats(r, &mut recorder);
                prop_assert_eq!(got, want);
                prop_assert_eq!(recorder.stats, counted);
                if r.is_valid() && !blas.bvh().nodes().is_empty() {
                    check_ray_walk(blas.bvh(), r, &recorder, got.map(|h| h.triangle))?;
                }
                prop_assert!(recorder.visits.iter().all(|v| v.instance.is_none()));

                let mut counted = QueryStats::default();
                let want = blas.any_hit_with_stats(r, &mut counted);
                recorder.clear();
                let got = blas.any_hit_with_stats(r, &mut recorder);
                prop_assert_eq!(got, want);
                prop_assert_eq!(recorder.stats, counted);
                if r.is_valid() && !blas.bvh().nodes().is_empty() {
                    check_ray_walk(blas.bvh(), r, &recorder, got.map(|h| h.triangle))?;
                }
            }
        }
    }

    #[test]
    fn recorded_overlap_walks_enter_exactly_the_reachable_nodes(
        bounds in boxes(),
        probes in proptest::collection::vec((point(), point()), 1..16),
    ) {
        let s = bounds.first().map_or(1.0, |b| b.max.abs().max_element().max(b.min.abs().max_element()).max(1e-6));
        for params in all_params() {
            let tlas = EntityTlas::build(&bounds, &params.for_boxes()).unwrap();
            let mut out = vec![0u32; bounds.len()];
            for &(a, b) in &probes {
                let q = Aabb3::from_segment(a * s, b * s);
                let mut recorder = NodeRecorder::default();
                let mut counted = QueryStats::default();
                let want = tlas.query_with_stats(q, &mut out, &mut counted);
                let got = tlas.query_with_stats(q, &mut out, &mut recorder);
                prop_assert_eq!(got, want);
                prop_assert_eq!(recorder.stats, counted);
                let entered: HashSet<u32> = recorder.visits.iter().map(|v| v.node).collect();
                prop_assert_eq!(entered.len(), recorder.visits.len());
                prop_assert_eq!(entered, reachable(tlas.bvh(), |b| b.overlaps(&q)));
            }
        }
    }

    #[test]
    fn scene_walks_tag_blas_visits_with_their_instance(
        tris in triangles(),
        offsets in proptest::collection::vec(point(), 1..6),
        rays in proptest::collection::vec(ray(1.0), 1..16),
    ) {
        // Unbaked, so that the plain walk meets the instances the recorded one tags (a
        // lone translated instance would be baked; tests/baked.rs checks baked answers).
        let mut builder = SceneBuilder::new(accel_core::BuildParams::sah()).with_baking(false);
        let vertices: Vec<Vec3> = tris.iter().flat_map(|t| [t.v0, t.v1, t.v2]).collect();
        let indices: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        let mesh = builder.add_mesh(&vertices, &indices).unwrap();
        for &o in &offsets {
            builder.add_instance(mesh, Affine3A::from_translation(o)).unwrap();
        }
        let scene = builder.build().unwrap();
        for r in &rays {
            let mut recorded = accel_core::SceneStats::<NodeRecorder, NodeRecorder>::default();
            let got = scene.closest_hit_with_stats(r, &mut recorded);
            let (tlas, blas) = (recorded.tlas, recorded.blas);
            prop_assert_eq!(got, scene.closest_hit(r));
            let mut counted = accel_core::SceneStats::default();
            scene.closest_hit_with_stats(r, &mut counted);
            prop_assert_eq!((tlas.stats, blas.stats), (counted.tlas, counted.blas));
            prop_assert!(tlas.visits.iter().all(|v| v.instance.is_none()));
            prop_assert!(blas.visits.iter().all(|v| v.instance.is_some_and(|i| i.index() < offsets.len())));
            if let Some(h) = got {
                let bvh = scene.meshes()[0].bvh();
                let leaves = leaves_of(bvh, h.hit.triangle);
                prop_assert!(blas.visits.iter().any(|v| v.instance == Some(h.instance) && leaves.contains(&v.node)));
            }
        }
    }
}
