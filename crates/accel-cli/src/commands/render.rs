//! `accel render`: ray-traced pictures of a scene, multi-threaded.

use super::thread_count;
use crate::budget::Budget;
use crate::cli::{RenderArgs, RenderMode};
use crate::failure::{Failure, Result};
use crate::output::{OutputFile, Report, emit};
use crate::picture::Image;
use crate::scene_input::{self, LoadedScene};
use accel_core::{SceneHit, SceneStats, Vec3};
use accel_picture::{PinholeCamera, heat, tile_order};
use rayon::prelude::*;
use serde::Serialize;
use std::process::ExitCode;
use std::time::Instant;

/// Height of the heatmap's legend strip, in pixels.
const LEGEND: u32 = 30;

/// Bytes a pixel takes: its ray (44 bytes) and hit (32) for the batch, its sample (hit and
/// node count, 40 bytes, twice while the rows are collected), its colour, and the PNG's
/// bytes and rows.
const BYTES_PER_PIXEL: u64 = 176;

pub fn run(args: &RenderArgs, budget: &mut Budget) -> Result<ExitCode> {
    let (w, h) = (args.width, args.height);
    if w == 0 || h == 0 || (w as u64) * (h as u64) > 64_000_000 {
        return Err(Failure::input(
            "--width and --height must be at least 1 and at most 64 megapixels in all",
        ));
    }
    if args.mode == RenderMode::Heatmap && h <= LEGEND + 8 {
        return Err(Failure::input(format!("a heatmap needs --height above {}", LEGEND + 8)));
    }
    let threads = thread_count(args.threads);
    // Opened first: an unwritable output (or the scene itself) fails before the render.
    let inputs: Vec<&std::path::Path> = args.scene.iter().map(|p| p.as_path()).collect();
    let output = OutputFile::create(&args.output, &inputs)?;
    budget.spend("the picture's pixels", w as usize * h as usize, BYTES_PER_PIXEL)?;
    let loaded = scene_input::load(args.scene.as_deref(), &args.build, budget)?;
    output.check_not_among(&loaded.data.files_read)?;
    let camera = PinholeCamera::framing(&loaded.scene.bounds());
    // The heatmap keeps a strip at the bottom for its legend.
    let image_h = if args.mode == RenderMode::Heatmap { h - LEGEND } else { h };
    let pool = super::thread_pool(threads)?;
    let bar = crate::progress::bar(image_h as u64, "rendering");
    let start = Instant::now();
    let samples: Vec<(Option<SceneHit>, u64)> = if args.mode == RenderMode::Heatmap {
        // The heatmap counts every pixel's walk: one ray at a time, a row per task (rows of
        // sky and rows of dense geometry balance).
        pool.install(|| {
            (0..image_h)
                .into_par_iter()
                .with_max_len(1)
                .flat_map_iter(|y| {
                    let row: Vec<_> = (0..w)
                        .map(|x| {
                            let ray = camera.ray(x, y, w, image_h);
                            let mut stats = SceneStats::default();
                            let hit = loaded.scene.closest_hit_with_stats(&ray, &mut stats);
                            (hit, stats.nodes_visited())
                        })
                        .collect();
                    bar.inc(1);
                    row
                })
                .collect()
        })
    } else {
        // Pictures without counts take the batch query, tile by tile: 4 × 4 pixels walked
        // as one packet.
        let rays = camera.rays_in_tiles(w, image_h);
        let mut hits = vec![None; rays.len()];
        pool.install(|| loaded.scene.closest_hit_batch(&rays, &mut hits));
        let mut samples = vec![(None, 0); rays.len()];
        for (hit, (x, y)) in hits.into_iter().zip(tile_order(w, image_h)) {
            samples[y as usize * w as usize + x as usize] = (hit, 0);
        }
        bar.inc(image_h as u64);
        samples
    };
    let seconds = start.elapsed().as_secs_f64();
    bar.finish_and_clear();

    let mut image = Image::new(w, h, [0, 0, 0]);
    let max_nodes = samples.iter().map(|s| s.1).max().unwrap_or(0);
    let (t_near, t_far) = samples
        .iter()
        .filter_map(|s| s.0.map(|h| h.hit.t))
        .fold((f32::INFINITY, 0.0f32), |(lo, hi), t| (lo.min(t), hi.max(t)));
    for (i, (hit, nodes)) in samples.iter().enumerate() {
        let (x, y) = ((i as u32 % w) as i64, (i as u32 / w) as i64);
        let ray = camera.ray(x as u32, y as u32, w, image_h);
        let colour = match (args.mode, hit) {
            (RenderMode::Heatmap, _) => heat(*nodes as f32 / max_nodes.max(1) as f32),
            (_, None) => sky(ray.direction()),
            (RenderMode::Depth, Some(h)) => {
                let f = if t_far > t_near { (h.hit.t - t_near) / (t_far - t_near) } else { 0.0 };
                let g = (255.0 * (1.0 - f).powf(1.5)) as u8;
                [g, g, g]
            }
            (RenderMode::Normals, Some(h)) => {
                let n = world_normal(&loaded, h, ray.direction());
                let c = (n * 0.5 + Vec3::splat(0.5)) * 255.0;
                [c.x as u8, c.y as u8, c.z as u8]
            }
            (RenderMode::Shaded, Some(h)) => shade(&loaded, h, ray.direction()),
        };
        image.set(x, y, colour);
    }
    if args.mode == RenderMode::Heatmap {
        draw_legend(&mut image, image_h, max_nodes);
    }
    image.write_png(output, &args.output)?;
    let report = RenderReport {
        scene: loaded.path.display().to_string(),
        output: args.output.display().to_string(),
        mode: format!("{:?}", args.mode).to_lowercase(),
        width: w,
        height: h,
        threads,
        build_seconds: loaded.build_seconds(),
        render_seconds: seconds,
        max_nodes_visited: max_nodes,
        hits: samples.iter().filter(|s| s.0.is_some()).count(),
    };
    emit(&report, args.common.json)?;
    Ok(ExitCode::SUCCESS)
}

/// What was rendered, and how long it took.
#[derive(Serialize)]
struct RenderReport {
    scene: String,
    output: String,
    mode: String,
    width: u32,
    height: u32,
    threads: usize,
    build_seconds: f64,
    render_seconds: f64,
    max_nodes_visited: u64,
    hits: usize,
}

impl Report for RenderReport {
    fn text(&self) -> String {
        format!(
            "wrote {} ({}x{}, {}) in {:.1} ms on {} threads\n",
            self.output,
            self.width,
            self.height,
            self.mode,
            self.render_seconds * 1e3,
            self.threads
        )
    }
}

/// The unit world-space geometric normal at a hit, turned to face the viewer.
fn world_normal(loaded: &LoadedScene, hit: &SceneHit, view: Vec3) -> Vec3 {
    let instance = &loaded.scene.instances()[hit.instance.index()];
    let mesh = &loaded.data.meshes[instance.mesh.index()];
    let Some(&[a, b, c]) = mesh.indices.get(hit.hit.triangle as usize) else { return -view };
    let p = |i: u32| mesh.vertices[i as usize];
    let object_normal = (p(b) - p(a)).cross(p(c) - p(a));
    // Normals transform by the inverse transpose.
    let n = (instance.object_from_world.matrix3.transpose() * glam::Vec3A::from(object_normal))
        .normalize_or_zero();
    let n = Vec3::from(n);
    if n.dot(view) > 0.0 { -n } else { n }
}

fn shade(loaded: &LoadedScene, hit: &SceneHit, view: Vec3) -> [u8; 3] {
    let n = world_normal(loaded, hit, view);
    let light = Vec3::new(0.45, 0.8, 0.35).normalize();
    let mesh = loaded.scene.instances()[hit.instance.index()].mesh;
    const PALETTE: [[f32; 3]; 6] = [
        [0.55, 0.62, 0.4],
        [0.6, 0.58, 0.55],
        [0.25, 0.55, 0.25],
        [0.8, 0.55, 0.4],
        [0.7, 0.7, 0.75],
        [0.6, 0.5, 0.75],
    ];
    let base = PALETTE[mesh.index() % PALETTE.len()];
    let lit = 0.25 + 0.75 * n.dot(light).max(0.0);
    base.map(|c| ((c * lit).sqrt().min(1.0) * 255.0) as u8)
}

fn sky(direction: Vec3) -> [u8; 3] {
    let t = (direction.y * 0.5 + 0.5).clamp(0.0, 1.0);
    [(235.0 - 90.0 * t) as u8, (240.0 - 60.0 * t) as u8, 250]
}

/// A colour bar with "0" at its left, the maximum at its right, and what it measures.
fn draw_legend(image: &mut Image, top: u32, max_nodes: u64) {
    let w = image.width as i64;
    image.fill(0, top as i64, w, LEGEND as i64, [20, 20, 24]);
    let label = "NODES VISITED / RAY";
    let max_text = format!("MAX {max_nodes}");
    let bar_x = 12;
    let bar_w = (w - 24 - 6 * (label.len() as i64 + max_text.len() as i64 + 6)).max(16);
    for i in 0..bar_w {
        image.fill(bar_x + i, top as i64 + 6, 1, 10, heat(i as f32 / (bar_w - 1).max(1) as f32));
    }
    let white = [240, 240, 240];
    image.text(bar_x, top as i64 + 19, "0", 1, white);
    let right = bar_x + bar_w;
    image.text(
        right - 6 * max_nodes.to_string().len() as i64,
        top as i64 + 19,
        &max_nodes.to_string(),
        1,
        white,
    );
    let tx = right + 12;
    let used = image.text(tx, top as i64 + 8, label, 1, white);
    image.text(tx + used + 12, top as i64 + 8, &max_text, 1, white);
}
