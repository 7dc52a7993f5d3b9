//! `accel stats`: the structure report.

use super::{bounds_json, bvh_json};
use crate::budget::Budget;
use crate::cli::StatsArgs;
use crate::failure::Result;
use crate::output::{print, print_json, say};
use crate::scene_input;
use serde_json::json;
use std::process::ExitCode;

pub fn run(args: &StatsArgs, budget: &mut Budget) -> Result<ExitCode> {
    let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
    let scene = &loaded.scene;
    let tlas = scene.tlas().bvh().stats();
    let mut users = vec![0usize; scene.meshes().len()];
    for i in scene.instances() {
        users[i.mesh as usize] += 1;
    }
    let blas: Vec<_> = scene
        .meshes()
        .iter()
        .enumerate()
        .map(|(id, b)| (id, b, b.bvh().stats(), loaded.blas_seconds.get(id).copied().unwrap_or(0.0)))
        .collect();
    let blas_nodes: usize = blas.iter().map(|(_, _, s, _)| s.nodes).sum();
    let blas_bytes: usize = blas.iter().map(|(_, b, _, _)| b.bytes()).sum();
    let unique: usize = blas.iter().map(|(_, b, _, _)| b.triangle_count()).sum();
    let excluded: usize = blas.iter().map(|(_, _, s, _)| s.excluded).sum();
    let params = args.build.params();
    if args.common.json {
        print_json(&json!({
            "scene": loaded.path.display().to_string(),
            "builder": format!("{:?}", params.strategy),
            "max_leaf_size": params.max_leaf_size,
            "intersector": format!("{:?}", args.build.intersector()),
            "triangles": scene.instanced_triangle_count(),
            "unique_triangles": unique,
            "excluded_triangles": excluded,
            "meshes": scene.meshes().len(),
            "instances": scene.instances().len(),
            "bounds": bounds_json(&scene.bounds()),
            "load_seconds": loaded.load_seconds,
            "tlas": bvh_json(&tlas, loaded.tlas_seconds),
            "blas": blas.iter().map(|(id, b, s, secs)| {
                let mut v = bvh_json(s, *secs);
                v["mesh"] = json!(id);
                v["name"] = json!(loaded.data.meshes.get(*id).map_or("", |m| m.name.as_str()));
                v["triangles"] = json!(b.triangle_count());
                v["instances"] = json!(users[*id]);
                v["bytes"] = json!(b.bytes());
                v
            }).collect::<Vec<_>>(),
            "totals": {
                "nodes": tlas.nodes + blas_nodes,
                "bytes": tlas.bytes + blas_bytes,
                "build_seconds": loaded.build_seconds(),
                "blas_builds": scene.blas_builds(),
            },
            "instances_list": scene.instances().iter().enumerate().map(|(id, i)| json!({
                "id": id,
                "mesh": i.mesh,
                "world_bounds": bounds_json(&i.world_bounds),
            })).collect::<Vec<_>>(),
        }))?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = String::new();
    say!(out, "scene      {}", loaded.path.display());
    say!(
        out,
        "           {} meshes, {} instances, {} triangles ({} unique, {} excluded)",
        scene.meshes().len(),
        scene.instances().len(),
        scene.instanced_triangle_count(),
        unique,
        excluded
    );
    let b = scene.bounds();
    if !b.is_empty() {
        say!(
            out,
            "bounds     ({:.3}, {:.3}, {:.3}) .. ({:.3}, {:.3}, {:.3})",
            b.min.x,
            b.min.y,
            b.min.z,
            b.max.x,
            b.max.y,
            b.max.z
        );
    }
    let refinement = match (params.reinsertion_passes, params.reinsertion_probe) {
        (0, false) => String::new(),
        (0, true) => ", reinsertion probe".to_owned(),
        (passes, _) => format!(", up to {passes} reinsertion rounds"),
    };
    say!(
        out,
        "builder    {:?}, leaves ≤ {}{refinement}, {:?}\n",
        params.strategy,
        params.max_leaf_size,
        args.build.intersector()
    );
    say!(
        out,
        "{:<6} {:<14} {:>9} {:>7} {:>8} {:>8} {:>6} {:>6} {:>9} {:>11} {:>9}  leaf sizes",
        "level",
        "name",
        "triangles",
        "users",
        "nodes",
        "leaves",
        "depth",
        "mean",
        "SAH cost",
        "bytes",
        "build ms"
    );
    let mut row = |level: &str,
                   name: &str,
                   tris: usize,
                   users: &str,
                   s: &accel_core::BvhStats,
                   bytes: usize,
                   secs: f64| {
        let hist: Vec<String> = s
            .leaf_size_histogram
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(|(k, c)| format!("{k}:{c}"))
            .collect();
        say!(
            out,
            "{level:<6} {:<14} {tris:>9} {users:>7} {:>8} {:>8} {:>6} {:>6.1} {:>9.2} {bytes:>11} {:>9.2}  {}",
            truncate(name, 14),
            s.nodes,
            s.leaves,
            s.max_depth,
            s.mean_leaf_depth,
            s.sah_cost,
            secs * 1e3,
            hist.join(" ")
        );
    };
    row("TLAS", "instances", scene.instances().len(), "-", &tlas, tlas.bytes, loaded.tlas_seconds);
    for (id, blas, s, secs) in &blas {
        let name = loaded.data.meshes.get(*id).map_or("", |m| m.name.as_str());
        row(
            "BLAS",
            &format!("{id} {name}"),
            blas.triangle_count(),
            &users[*id].to_string(),
            s,
            blas.bytes(),
            *secs,
        );
    }
    say!(
        out,
        "\ntotal      {} nodes, {} bytes, built in {:.2} ms ({} BLAS builds for {} instances)",
        tlas.nodes + blas_nodes,
        tlas.bytes + blas_bytes,
        loaded.build_seconds() * 1e3,
        scene.blas_builds(),
        scene.instances().len()
    );
    print(&out)?;
    Ok(ExitCode::SUCCESS)
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        s.chars().take(n - 1).chain(std::iter::once('…')).collect()
    }
}
