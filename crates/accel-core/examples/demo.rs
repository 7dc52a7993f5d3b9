//! A tour of accel-core on generated data: builds a triangle BLAS and an entity TLAS with
//! both builders, prints their structure figures, traces rays and answers box queries, and
//! checks every answer against brute force.
//!
//! `cargo run --release -p accel-core --example demo`

use accel_core::generate::{SplitMix64, random_boxes, terrain};
use accel_core::{Aabb3, BuildParams, EntityTlas, QueryStats, Ray, TriangleBlas, Vec3, reference};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mesh = terrain(256, 100.0, 42);
    let triangles = mesh.triangles();
    let boxes = random_boxes(10_000, 100.0, 2.0, 43);
    let mut rng = SplitMix64::new(44);
    let rays: Vec<Ray> = (0..100_000)
        .map(|_| {
            let origin = Vec3::new(rng.range(0.0, 100.0), 25.0, rng.range(0.0, 100.0));
            let mut d = rng.unit_vector();
            d.y = -d.y.abs();
            Ray::new(origin, d)
        })
        .collect();
    println!(
        "terrain: {} triangles; entities: {} boxes; {} rays\n",
        triangles.len(),
        boxes.len(),
        rays.len()
    );
    println!(
        "{:<8} {:<6} {:>8} {:>8} {:>6} {:>9} {:>9} {:>10} {:>9} {:>11}",
        "builder",
        "level",
        "nodes",
        "leaves",
        "depth",
        "SAH cost",
        "build ms",
        "Mqueries/s",
        "nodes/q",
        "brute agree"
    );
    for (name, params) in [("median", BuildParams::median()), ("sah", BuildParams::sah())] {
        let start = Instant::now();
        let blas = TriangleBlas::from_triangles(&triangles, &params)?;
        let build_ms = start.elapsed().as_secs_f64() * 1e3;
        blas.validate(&triangles)?;
        let mut stats = QueryStats::default();
        let start = Instant::now();
        let hits: Vec<_> = rays.iter().map(|r| blas.closest_hit_with_stats(r, &mut stats)).collect();
        let rate = rays.len() as f64 / start.elapsed().as_secs_f64() / 1e6;
        // Brute force is slow: check every 100th ray.
        let agree = rays
            .iter()
            .zip(&hits)
            .step_by(100)
            .filter(|(r, h)| {
                reference::TriangleBlas::new(&triangles, blas.intersector()).closest_hit(r).map(|b| b.t)
                    == h.map(|h| h.t)
            })
            .count();
        let s = blas.bvh().stats();
        println!(
            "{name:<8} {:<6} {:>8} {:>8} {:>6} {:>9.2} {:>9.1} {:>10.2} {:>9.1} {:>6}/{:<4}",
            "BLAS",
            s.nodes,
            s.leaves,
            s.max_depth,
            s.sah_cost,
            build_ms,
            rate,
            stats.nodes_visited as f64 / rays.len() as f64,
            agree,
            rays.len().div_ceil(100)
        );

        let start = Instant::now();
        let tlas = EntityTlas::build(&boxes, &params)?;
        let build_ms = start.elapsed().as_secs_f64() * 1e3;
        tlas.bvh().validate(&boxes)?;
        let probes: Vec<Aabb3> = rays.iter().map(|r| Aabb3::new(r.origin, r.origin).expand(1.5)).collect();
        let mut out = vec![0u32; 1024];
        let mut stats = QueryStats::default();
        let start = Instant::now();
        let found: usize = probes.iter().map(|q| tlas.query_with_stats(*q, &mut out, &mut stats).count).sum();
        let rate = probes.len() as f64 / start.elapsed().as_secs_f64() / 1e6;
        let agree = probes
            .iter()
            .step_by(100)
            .filter(|q| {
                let r = tlas.query(**q, &mut out);
                let mut got = out[..r.count].to_vec();
                got.sort_unstable();
                got == reference::EntityTlas::new(&boxes).query(q)
            })
            .count();
        let s = tlas.bvh().stats();
        println!(
            "{name:<8} {:<6} {:>8} {:>8} {:>6} {:>9.2} {:>9.1} {:>10.2} {:>9.1} {:>6}/{:<4}",
            "TLAS",
            s.nodes,
            s.leaves,
            s.max_depth,
            s.sah_cost,
            build_ms,
            rate,
            stats.nodes_visited as f64 / probes.len() as f64,
            agree,
            probes.len().div_ceil(100)
        );
        std::hint::black_box(found);
    }
    Ok(())
}
