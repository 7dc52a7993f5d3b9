//! The traversal-cost image of a view: one primary ray per pixel traced with accel-core on
//! every core, coloured by the nodes it visited at both levels.

use crate::camera::OrbitCamera;
use accel_core::{Scene, SceneStats};
use accel_picture::heat;
use rayon::prelude::*;
use std::time::Instant;

/// A heatmap image and its scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Heatmap {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Nodes visited per pixel (TLAS + BLAS), row by row from the top.
    pub nodes: Vec<u32>,
    /// The most nodes any pixel visited (at least 1).
    pub max_nodes: u32,
    /// The colour scale's top: the 99.5th percentile of the pixels' counts (at least 1),
    /// so that a few costly pixels do not wash the rest out; pixels above it show the top
    /// colour.
    pub scale_top: u32,
    /// Mean nodes visited per pixel.
    pub mean_nodes: f64,
    /// Seconds it took to trace.
    pub seconds: f64,
}

impl Heatmap {
    /// Traces a `width × height` view of `scene` seen by `camera`, one ray through the
    /// centre of each pixel ([`accel_picture::PinholeCamera::ray`], as `accel render`).
    pub fn trace(scene: &Scene, camera: &OrbitCamera, width: u32, height: u32) -> Self {
        let start = Instant::now();
        let (width, height) = (width.max(1), height.max(1));
        let view = camera.pinhole();
        let mut nodes = vec![0u32; width as usize * height as usize];
        // One task per row, so rows of sky and rows of geometry balance.
        nodes.par_chunks_mut(width as usize).enumerate().with_max_len(1).for_each(|(y, row)| {
            for (x, cell) in row.iter_mut().enumerate() {
                let ray = view.ray(x as u32, y as u32, width, height);
                let mut stats = SceneStats::default();
                scene.closest_hit_with_stats(&ray, &mut stats);
                *cell = stats.nodes_visited().min(u32::MAX as u64) as u32;
            }
        });
        let max_nodes = nodes.iter().copied().max().unwrap_or(0).max(1);
        let mean_nodes = nodes.iter().map(|&n| n as f64).sum::<f64>() / nodes.len() as f64;
        let mut sorted = nodes.clone();
        let at = ((sorted.len() - 1) as f64 * 0.995).round() as usize;
        let (_, &mut top, _) = sorted.select_nth_unstable(at);
        let scale_top = top.max(1);
        Self {
            width,
            height,
            nodes,
            max_nodes,
            scale_top,
            mean_nodes,
            seconds: start.elapsed().as_secs_f64(),
        }
    }

    /// The image as RGBA8, on the shared colour ramp ([`heat`]) from 0 to `top` nodes
    /// (its own scale is [`Self::scale_top`]; a fixed one compares traces); pixels above
    /// `top` show the top colour.
    pub fn rgba(&self, top: u32) -> Vec<u8> {
        let top = top.max(1) as f32;
        self.nodes
            .iter()
            .flat_map(|&n| {
                let [r, g, b] = heat(n as f32 / top);
                [r, g, b, 255]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use accel_core::{BuildParams, SceneBuilder, generate};
    use glam::Affine3A;

    #[test]
    fn pixels_count_what_a_single_ray_counts() {
        let sphere = generate::icosphere(3);
        let mut builder = SceneBuilder::new(BuildParams::sah());
        let mesh = builder.add_mesh(&sphere.vertices, &sphere.indices).unwrap();
        builder.add_instance(mesh, Affine3A::IDENTITY).unwrap();
        let scene = builder.build().unwrap();
        let mut camera = OrbitCamera::default();
        camera.frame(&scene.bounds());
        let map = Heatmap::trace(&scene, &camera, 40, 30);
        assert_eq!(map.nodes.len(), 1200);
        assert_eq!(map.rgba(map.scale_top).len(), 4800);
        let centre = (15 * 40 + 20) as usize;
        let ray = camera.ray_through([20.5 / 40.0, 15.5 / 30.0], 40.0 / 30.0);
        let mut stats = SceneStats::default();
        assert!(scene.closest_hit_with_stats(&ray, &mut stats).is_some());
        assert_eq!(map.nodes[centre] as u64, stats.nodes_visited());
        // Corners miss the sphere and cost less than the middle.
        assert!(map.nodes[0] < map.nodes[centre]);
        assert!(map.max_nodes >= map.nodes[centre] && map.mean_nodes > 0.0);
        assert!(map.scale_top <= map.max_nodes && map.scale_top >= map.nodes[0]);
        let top_colour = heat(1.0);
        let hottest = map.nodes.iter().position(|&n| n == map.max_nodes).unwrap();
        assert_eq!(map.rgba(map.scale_top)[4 * hottest..4 * hottest + 3], top_colour);
        // On a scale of one node every pixel (each ray tests the root at least) is the top.
        assert!(map.rgba(1).chunks(4).all(|p| p[..3] == top_colour));
    }
}
