//! The `--json` keys of every command, held as docs/CONTRACTS.md states them: a key may be
//! added, never removed or renamed. Each command runs on a small scene written here, and
//! every key path (`a.b`, `list[].c`) listed must appear in its output.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use common::{accel, scratch};
use serde_json::Value;
use std::collections::BTreeSet;

/// Every key path of `v`: `key`, `key.inner`, `list[].key`.
fn key_paths(v: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(map) => {
            for (k, x) in map {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                out.insert(path.clone());
                key_paths(x, &path, out);
            }
        }
        Value::Array(items) => items.iter().for_each(|x| key_paths(x, &format!("{prefix}[]"), out)),
        _ => {}
    }
}

/// Each command's arguments (`{tri}`, `{paths}`, `{boxes}`, `{points}`, `{png}`, `{saved}` stand for files
/// written by the test) and the keys its `--json` report must have.
const CONTRACT: &[(&[&str], &[&str])] = &[
    (
        &["build", "{tri}", "-o", "{saved}"],
        &[
            "baked_instances",
            "build_seconds",
            "bytes_per_triangle",
            "file_bytes",
            "instances",
            "meshes",
            "output",
            "save_seconds",
            "scene",
            "triangles",
            "unique_triangles",
        ],
    ),
    (
        &["stats", "{tri}"],
        &[
            "blas",
            "blas[].build_seconds",
            "blas[].bytes",
            "blas[].bytes_per_triangle",
            "blas[].depth",
            "blas[].excluded",
            "blas[].instances",
            "blas[].leaf_size_histogram",
            "blas[].leaves",
            "blas[].mean_leaf_depth",
            "blas[].mesh",
            "blas[].name",
            "blas[].nodes",
            "blas[].primitives",
            "blas[].sah_cost",
            "blas[].triangles",
            "baked",
            "baked.bytes",
            "baked.bytes_per_triangle",
            "baked.instances",
            "baked.triangles",
            "bounds",
            "builder",
            "excluded_triangles",
            "instances",
            "instances_list",
            "instances_list[].id",
            "instances_list[].mesh",
            "instances_list[].world_bounds",
            "intersector",
            "saved_file",
            "load_seconds",
            "max_leaf_size",
            "meshes",
            "scene",
            "tlas",
            "tlas.build_seconds",
            "tlas.bytes",
            "tlas.depth",
            "tlas.excluded",
            "tlas.leaf_size_histogram",
            "tlas.leaves",
            "tlas.mean_leaf_depth",
            "tlas.nodes",
            "tlas.primitives",
            "tlas.sah_cost",
            "totals",
            "totals.blas_builds",
            "totals.build_seconds",
            "totals.bytes",
            "totals.nodes",
            "triangles",
            "unique_triangles",
        ],
    ),
    (
        &["trace", "{tri}", "--random", "100"],
        &[
            "blas_nodes_visited",
            "build_seconds",
            "hits",
            "instance_tests",
            "instance_tests_per_ray",
            "leaves_per_ray",
            "leaves_visited",
            "load_seconds",
            "mrays_per_s",
            "nodes_per_ray",
            "nodes_visited",
            "query",
            "rays",
            "scene",
            "source",
            "threads",
            "tlas_nodes_visited",
            "trace_seconds",
            "triangle_tests",
            "triangle_tests_per_ray",
        ],
    ),
    (
        &["trace", "{tri}", "--paths", "{paths}"],
        &[
            "build_seconds",
            "capsule_candidates",
            "envelope_candidates",
            "exact_hits",
            "hits",
            "leaves_visited",
            "load_seconds",
            "nodes_per_path",
            "nodes_visited",
            "paths",
            "query",
            "scene",
            "segments_tested",
            "source",
            "threads",
            "trace_seconds",
            "triangle_tests",
            "triangle_tests_per_path",
        ],
    ),
    (
        &["query", "{tri}", "--aabbs", "{boxes}"],
        &[
            "box_tests",
            "build_seconds",
            "candidates",
            "candidates_per_query",
            "entities",
            "entities_source",
            "kind",
            "leaves_visited",
            "nodes_per_query",
            "nodes_visited",
            "queries",
            "seconds",
        ],
    ),
    (
        &["query", "pairs", "{tri}"],
        &[
            "between",
            "between_entities",
            "entities",
            "entities_source",
            "exact",
            "node_pairs_visited",
            "pair_tests",
            "pairs",
            "seconds",
        ],
    ),
    (
        &["query", "nearest", "{tri}", "--points", "{points}"],
        &[
            "build_seconds",
            "found",
            "instances_per_query",
            "max_distance",
            "mean_distance",
            "nodes_per_query",
            "points",
            "scene",
            "seconds",
            "triangle_tests_per_query",
        ],
    ),
    (
        &["validate", "{tri}", "--rays", "200"],
        &[
            "brute_force_rays",
            "checks",
            "checks[].agree",
            "checks[].check",
            "checks[].checked",
            "checks[].degenerate",
            "checks[].disagree",
            "checks[].grazing",
            "checks[].note",
            "checks[].pass",
            "checks[].tie",
            "pass",
            "rays",
            "scene",
            "seconds",
        ],
    ),
    (
        &["render", "{tri}", "-o", "{png}", "--width", "64", "--height", "48"],
        &[
            "build_seconds",
            "height",
            "hits",
            "max_nodes_visited",
            "mode",
            "output",
            "render_seconds",
            "scene",
            "threads",
            "width",
        ],
    ),
    (
        &["animate", "{tri}", "--frames", "2"],
        &[
            "entities",
            "frames",
            "frames[].action",
            "frames[].frame",
            "frames[].nodes_per_query",
            "frames[].sah_cost",
            "frames[].sah_growth",
            "frames[].update_seconds",
            "margin",
            "churn",
            "max_sah_growth",
            "policy",
            "queries",
            "summary",
            "summary.final_nodes_per_query",
            "summary.final_sah_cost",
            "summary.fresh_build_nodes_per_query",
            "summary.fresh_build_sah_cost",
            "summary.max_update_us",
            "summary.mean_update_us",
            "summary.rebuilds",
            "workload",
        ],
    ),
    (
        &["bench", "{tri}", "--rays", "200", "--repeats", "1", "--presets"],
        &[
            "agreement_with_obvhs_bvh2",
            "agreement_with_obvhs_bvh2[].agree",
            "agreement_with_obvhs_bvh2[].of",
            "agreement_with_obvhs_bvh2[].rays",
            "build_presets",
            "build_presets.accel",
            "build_presets.accel[].builder",
            "build_presets.accel[].fastest_obvhs_reaching_cost",
            "build_presets.accel[].lowest_cost_obvhs",
            "build_presets.accel[].ratio_vs_fastest_reaching",
            "build_presets.accel[].ratio_vs_lowest_cost_obvhs",
            "build_presets.accel[].sah_cost",
            "build_presets.accel[].seconds",
            "build_presets.obvhs_bvh2",
            "build_presets.obvhs_bvh2[].preset",
            "build_presets.obvhs_bvh2[].sah_cost",
            "build_presets.obvhs_bvh2[].seconds",
            "build_ratio_vs_bvh2",
            "build_seconds",
            "build_seconds.accel",
            "build_seconds.accel_scene",
            "build_seconds.accel_scene_threaded",
            "build_seconds.accel_threaded",
            "build_seconds.obvhs_bvh2",
            "build_seconds.obvhs_cwbvh",
            "memory_bytes_per_triangle",
            "memory_bytes_per_triangle.accel",
            "memory_bytes_per_triangle.accel_scene",
            "memory_bytes_per_triangle.obvhs_bvh2",
            "memory_bytes_per_triangle.obvhs_cwbvh",
            "obvhs_config",
            "rays",
            "repeats",
            "sah_cost",
            "sah_cost.accel",
            "sah_cost.obvhs_bvh2",
            "saved",
            "saved.bytes",
            "saved.bytes_per_triangle",
            "saved.load_seconds",
            "saved.load_speedup",
            "saved.save_seconds",
            "scene",
            "threads",
            "trace",
            "trace[].accel_nodes_per_ray",
            "trace[].best_peer",
            "trace[].mrays_per_s",
            "trace[].mrays_per_s.accel",
            "trace[].mrays_per_s.accel_scene",
            "trace[].mrays_per_s.accel_scene_batch",
            "trace[].mrays_per_s.obvhs_bvh2",
            "trace[].mrays_per_s.obvhs_cwbvh",
            "trace[].query",
            "trace[].ratio_vs_best_obvhs",
            "trace[].scene_batch_ratio_vs_best_obvhs",
            "trace[].scene_ratio_vs_best_peer",
            "trace[].rays",
            "trace[].threaded",
            "trace[].threads",
            "triangles",
        ],
    ),
];

#[test]
fn every_documented_json_key_is_still_there() {
    let dir = scratch("json-keys");
    let file = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_owned()
    };
    let tri = file("tri.obj", "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n");
    let paths = file("one.paths", "0.1 0 0 2 0 0 -2\n");
    let boxes = file("one.boxes", "0 0 0 1 1 1\n");
    let points = file("one.points", "0 0 1\n");
    let png = dir.join("t.png").to_str().unwrap().to_owned();
    let saved = dir.join("tri.accel").to_str().unwrap().to_owned();
    for (args, keys) in CONTRACT {
        let mut real: Vec<&str> = args
            .iter()
            .map(|a| match *a {
                "{tri}" => tri.as_str(),
                "{paths}" => paths.as_str(),
                "{boxes}" => boxes.as_str(),
                "{points}" => points.as_str(),
                "{png}" => png.as_str(),
                "{saved}" => saved.as_str(),
                other => other,
            })
            .collect();
        real.push("--json");
        let run = accel(&real);
        assert_eq!(run.code, 0, "{args:?}: {}", run.stderr);
        let mut found = BTreeSet::new();
        key_paths(&run.json(), "", &mut found);
        let missing: Vec<&&str> = keys.iter().filter(|k| !found.contains(**k)).collect();
        assert!(missing.is_empty(), "{args:?} lost documented keys: {missing:?}");
    }
    let _ = std::fs::remove_dir_all(dir);
}
