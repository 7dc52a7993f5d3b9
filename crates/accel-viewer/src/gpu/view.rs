//! The "GPU ray traced" view: a picture of the scene traced by [`GpuTracer`] for the
//! view's camera, one primary ray per pixel (the rays `accel render` and the heatmap
//! trace), laid over the view like the heatmap, and traced again when the camera stops,
//! the view is resized, the scene is rebuilt or another picture is chosen.

use super::{GpuHit, GpuPicture, GpuTracer};
use crate::camera::OrbitCamera;
use crate::options::GpuLook;
use crate::render::OverlayUpload;
use accel_core::{GpuScene, Ray, Scene};
use std::sync::Arc;
use std::time::Instant;

/// What a picture depends on: when it changes, the picture is traced again.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PictureKey {
    camera: OrbitCamera,
    size: [u32; 2],
    scene: u64,
    look: GpuLook,
}

/// A traced picture and its figures.
#[derive(Debug)]
pub struct GpuShot {
    key: PictureKey,
    upload: Arc<OverlayUpload>,
    /// Width and height in pixels (one ray each).
    pub size: [u32; 2],
    /// Seconds the trace took: rays up, the pass, the hits and colours back.
    pub seconds: f64,
    /// Mean nodes entered per ray.
    pub mean_nodes: f64,
    /// The node count of the heatmap's top colour (the 99.5th percentile of the rays').
    pub heat_top: u32,
}

/// The GPU's side of the view: its device, the open scene uploaded, the last picture.
pub struct GpuView {
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// The adapter's name, as the panel shows it.
    pub adapter: String,
    tracer: Option<(u64, GpuTracer)>,
    shot: Option<GpuShot>,
    /// Why the last upload or trace failed.
    pub error: Option<String>,
}

impl GpuView {
    /// The view on `render_state`'s device.
    pub fn new(render_state: &egui_wgpu::RenderState) -> Self {
        Self {
            device: render_state.device.clone(),
            queue: render_state.queue.clone(),
            adapter: render_state.adapter.get_info().name,
            tracer: None,
            shot: None,
            error: None,
        }
    }

    /// The last picture, if any.
    pub fn shot(&self) -> Option<&GpuShot> {
        self.shot.as_ref()
    }

    /// Bytes of the open scene on the GPU.
    pub fn scene_bytes(&self) -> Option<u64> {
        self.tracer.as_ref().map(|(_, t)| t.scene_bytes)
    }

    /// Forgets the scene and the picture (another scene opened, or the view left).
    pub fn clear(&mut self) {
        self.tracer = None;
        self.shot = None;
    }

    /// The picture of `scene` (build number `serial`) through `camera` at `size`, traced
    /// again when any of them changed, unless the camera is `moving`; `None` while only a
    /// picture of another view is at hand (a ghost over the geometry).
    pub fn refresh(
        &mut self,
        scene: &Scene,
        serial: u64,
        camera: &OrbitCamera,
        size: [u32; 2],
        look: GpuLook,
        moving: bool,
    ) -> Option<Arc<OverlayUpload>> {
        let key = PictureKey { camera: *camera, size, scene: serial, look };
        let stale = self.shot.as_ref().is_none_or(|s| s.key != key);
        if stale && !moving {
            match self.trace(scene, serial, key) {
                Ok(shot) => {
                    self.shot = Some(shot);
                    self.error = None;
                }
                Err(e) => {
                    self.shot = None;
                    self.error = Some(e.to_string());
                }
            }
        }
        self.shot.as_ref().filter(|s| s.key == key).map(|s| s.upload.clone())
    }

    fn trace(&mut self, scene: &Scene, serial: u64, key: PictureKey) -> Result<GpuShot, super::GpuError> {
        if self.tracer.as_ref().is_none_or(|(s, _)| *s != serial) {
            self.tracer = None;
            self.tracer = Some((serial, GpuTracer::new(&self.device, &self.queue, &GpuScene::new(scene))?));
        }
        let Some((_, tracer)) = &self.tracer else { unreachable!("uploaded above") };
        let start = Instant::now();
        let [w, h] = [key.size[0].max(1), key.size[1].max(1)];
        let view = key.camera.pinhole();
        let rays: Vec<Ray> =
            (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| view.ray(x, y, w, h)).collect();
        let (picture, heat_top) = match key.look {
            GpuLook::Depth => {
                let b = scene.bounds();
                let (d, r) = (key.camera.eye().distance(b.centroid()), 0.5 * b.extent().length());
                (GpuPicture::Depth { near: (d - r).max(0.0), far: d + r }, 0)
            }
            GpuLook::Normals => (GpuPicture::Normals, 0),
            GpuLook::Heatmap => {
                // The scale is the rays' own 99.5th percentile, so one pass counts first.
                let top = percentile_nodes(&tracer.trace(&rays)?);
                (GpuPicture::Heatmap { top }, top)
            }
        };
        let (hits, rgba) = tracer.picture(&rays, picture)?;
        let mean_nodes = hits.iter().map(|h| f64::from(h.nodes)).sum::<f64>() / hits.len().max(1) as f64;
        Ok(GpuShot {
            key,
            upload: OverlayUpload::new(w, h, rgba),
            size: [w, h],
            seconds: start.elapsed().as_secs_f64(),
            mean_nodes,
            heat_top,
        })
    }
}

/// The 99.5th percentile of the rays' node counts (at least 1), as the CPU heatmap's scale.
fn percentile_nodes(hits: &[GpuHit]) -> u32 {
    let mut nodes: Vec<u32> = hits.iter().map(|h| h.nodes).collect();
    if nodes.is_empty() {
        return 1;
    }
    let at = ((nodes.len() - 1) as f64 * 0.995).round() as usize;
    let (_, &mut top, _) = nodes.select_nth_unstable(at);
    top.max(1)
}
