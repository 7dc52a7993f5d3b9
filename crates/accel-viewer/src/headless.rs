//! Frames without a window: a wgpu device of its own (no surface, no display), the app run
//! through egui for a few frames, and the last frame read back as a PNG. The picture is the
//! window's, panel included, made by the same renderer.

use crate::app::{Startup, ViewerApp};
use crate::files;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a headless frame failed.
#[derive(Debug, thiserror::Error)]
pub enum HeadlessError {
    /// No usable wgpu adapter or device (not even a software one).
    #[error("no wgpu device for offscreen rendering: {0}")]
    Device(String),
    /// Waiting for the GPU failed.
    #[error("waiting for the GPU failed: {0}")]
    Poll(String),
    /// The start-up scene did not open.
    #[error("{0}")]
    Scene(String),
    /// The node to select is not in the scene.
    #[error("--select: {0}")]
    Select(String),
    /// The PNG could not be written.
    #[error("{}: {message}", path.display())]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        message: String,
    },
}

/// What to render headless.
#[derive(Clone, Debug)]
pub struct HeadlessFrame {
    /// The app's start.
    pub startup: Startup,
    /// Picture width in pixels.
    pub width: u32,
    /// Picture height in pixels.
    pub height: u32,
    /// A ray to pick first, at view fractions from the top left.
    pub pick: Option<[f32; 2]>,
    /// Degrees to turn the camera (yaw, then pitch) after picking, so the ray is seen from the side.
    pub turn: [f32; 2],
    /// Extra frames to time after the picture settles.
    pub timed_frames: usize,
    /// Fit the camera to the selected node (`Startup::select`) before turning.
    pub frame_selection: bool,
}

/// The outcome of a headless run.
#[derive(Clone, Debug)]
pub struct HeadlessReport {
    /// The wgpu adapter used (name and backend).
    pub adapter: String,
    /// Boxes drawn in the last frame.
    pub drawn_boxes: u32,
    /// Triangles drawn in the last frame.
    pub drawn_triangles: u64,
    /// Seconds per timed frame (UI, tessellation, view render, egui render, GPU wait).
    pub frame_seconds: Vec<f64>,
    /// The picture, RGBA8, rows from the top.
    pub rgba: Vec<u8>,
    /// Its width and height.
    pub size: [u32; 2],
    /// What the pick found, one line.
    pub pick: Option<String>,
    /// The selected node and what the view drew for it, one line.
    pub selection: Option<String>,
}

/// Creates an egui-wgpu render state without a window: any adapter wgpu finds (on these
/// machines Mesa's lavapipe for Vulkan, or llvmpipe through GL).
pub fn render_state() -> Result<egui_wgpu::RenderState, HeadlessError> {
    let setup = egui_wgpu::WgpuSetup::without_display_handle();
    let instance = pollster::block_on(setup.new_instance());
    let config = egui_wgpu::WgpuConfiguration { wgpu_setup: setup, ..Default::default() };
    pollster::block_on(egui_wgpu::RenderState::create(
        &config,
        &instance,
        None,
        egui_wgpu::RendererOptions::default(),
    ))
    .map_err(|e| HeadlessError::Device(e.to_string()))
}

/// One egui frame rendered into `texture`.
fn render_frame(
    state: &egui_wgpu::RenderState,
    ctx: &egui::Context,
    app: &mut ViewerApp,
    texture: &wgpu::Texture,
    size: [u32; 2],
) -> Result<(), HeadlessError> {
    let input = egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(size[0] as f32, size[1] as f32),
        )),
        ..Default::default()
    };
    let output = ctx.run_ui(input, |ui| app.ui(ui));
    let primitives = ctx.tessellate(output.shapes, output.pixels_per_point);
    let screen =
        egui_wgpu::ScreenDescriptor { size_in_pixels: size, pixels_per_point: output.pixels_per_point };
    let mut renderer = state.renderer.write();
    let mut textures = output.textures_delta;
    for (id, deltas) in textures.set.drain() {
        for delta in &deltas {
            renderer.update_texture(&state.device, &state.queue, id, delta);
        }
    }
    let mut encoder =
        state.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("headless") });
    let user = renderer.update_buffers(&state.device, &state.queue, &mut encoder, &primitives, &screen);
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    {
        let mut pass = encoder
            .begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("egui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                    depth_slice: None,
                })],
                ..Default::default()
            })
            .forget_lifetime();
        renderer.render(&mut pass, &primitives, &screen);
    }
    state.queue.submit(user.into_iter().chain(std::iter::once(encoder.finish())));
    for id in textures.free.drain() {
        renderer.free_texture(&id);
    }
    drop(renderer);
    state.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| HeadlessError::Poll(e.to_string()))?;
    Ok(())
}

/// Reads an RGBA8 or BGRA8 texture back as RGBA8 rows.
fn read_back(state: &egui_wgpu::RenderState, texture: &wgpu::Texture) -> Result<Vec<u8>, HeadlessError> {
    let (w, h) = (texture.width(), texture.height());
    let row = 4 * w;
    let padded = row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let buffer = state.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("read back"),
        size: padded as u64 * h as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder =
        state.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("read back") });
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded),
                rows_per_image: Some(h),
            },
        },
        wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
    );
    state.queue.submit(std::iter::once(encoder.finish()));
    let slice = buffer.slice(..);
    let (sender, receiver) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = sender.send(r);
    });
    state.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| HeadlessError::Poll(e.to_string()))?;
    receiver
        .recv()
        .map_err(|e| HeadlessError::Poll(e.to_string()))?
        .map_err(|e| HeadlessError::Poll(e.to_string()))?;
    let data = slice.get_mapped_range().map_err(|e| HeadlessError::Poll(e.to_string()))?;
    let bgra =
        matches!(texture.format(), wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb);
    let mut rgba = Vec::with_capacity((row * h) as usize);
    for line in data.chunks_exact(padded as usize) {
        for px in line[..row as usize].chunks_exact(4) {
            if bgra {
                rgba.extend_from_slice(&[px[2], px[1], px[0], 255]);
            } else {
                rgba.extend_from_slice(&[px[0], px[1], px[2], 255]);
            }
        }
    }
    Ok(rgba)
}

/// Runs the app headless: settles the UI, picks and turns if asked, times the extra
/// frames, and returns the last picture.
pub fn run(frame: &HeadlessFrame) -> Result<HeadlessReport, HeadlessError> {
    let state = render_state()?;
    let info = state.adapter.get_info();
    let adapter = format!("{} ({:?})", info.name, info.backend);
    let ctx = egui::Context::default();
    let mut app = ViewerApp::new(&state, frame.startup.clone());
    if app.document().is_none() {
        return Err(HeadlessError::Scene(app.error().unwrap_or("the scene did not open").to_owned()));
    }
    if let Some(e) = app.select_error() {
        return Err(HeadlessError::Select(e.to_owned()));
    }
    let size = [frame.width.clamp(64, 8192), frame.height.clamp(64, 8192)];
    let texture = state.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("headless frame"),
        size: wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: state.target_format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    // egui lays a new UI out over a couple of passes; three frames settle it.
    for _ in 0..3 {
        render_frame(&state, &ctx, &mut app, &texture, size)?;
    }
    let mut pick = None;
    if let Some(at) = frame.pick {
        app.pick_at(at);
        pick = app.pick().map(|p| match &p.hit {
            Some(h) => format!(
                "hit instance {} triangle {} at t = {:.4}; {} TLAS + {} BLAS nodes tested, {} triangle tests",
                h.hit.instance,
                h.hit.hit.triangle,
                h.hit.hit.t,
                p.tlas.nodes_visited,
                p.blas.nodes_visited,
                p.blas.primitive_tests
            ),
            None => {
                format!("no hit; {} TLAS + {} BLAS nodes tested", p.tlas.nodes_visited, p.blas.nodes_visited)
            }
        });
    }
    // A pick with the outline open selects the node it lands on: the node asked for wins.
    if let Some(path) = &frame.startup.select
        && frame.pick.is_some()
    {
        app.select(path).map_err(|e| HeadlessError::Select(e.to_string()))?;
    }
    if frame.frame_selection {
        app.frame_selection();
    }
    if frame.turn != [0.0, 0.0] {
        app.camera.yaw += frame.turn[0].to_radians();
        app.camera.pitch = (app.camera.pitch + frame.turn[1].to_radians()).clamp(-1.55, 1.55);
    }
    render_frame(&state, &ctx, &mut app, &texture, size)?;
    let mut frame_seconds = Vec::with_capacity(frame.timed_frames);
    for _ in 0..frame.timed_frames {
        let start = Instant::now();
        render_frame(&state, &ctx, &mut app, &texture, size)?;
        frame_seconds.push(start.elapsed().as_secs_f64());
    }
    let rgba = read_back(&state, &texture)?;
    let path = app.selection_path();
    let selection = app.selection_highlight().zip(path).map(|(h, path)| {
        format!(
            "{path}: {} boxes and segments drawn, {} of {} primitives, in {} of {} placements",
            h.boxes.len(),
            h.primitives_drawn,
            h.primitives_total,
            h.placements,
            h.placements_total
        )
    });
    Ok(HeadlessReport {
        adapter,
        drawn_boxes: app.drawn_boxes(),
        drawn_triangles: app.drawn_triangles(),
        frame_seconds,
        rgba,
        size,
        pick,
        selection,
    })
}

/// Writes RGBA8 rows as a PNG at `path`, whole or not at all (a temporary file in the same
/// folder, renamed over `path` once complete): a failure never leaves a truncated picture
/// under the name asked for.
pub fn write_png(path: &Path, rgba: &[u8], size: [u32; 2]) -> Result<(), HeadlessError> {
    let png =
        encode_png(rgba, size).map_err(|message| HeadlessError::Write { path: path.to_owned(), message })?;
    files::replace(path, &png).map_err(|(path, message)| HeadlessError::Write { path, message })
}

/// Writes RGBA8 rows as a new PNG in `dir`, `{stem}-{n}.png` with the first `n` from 1 not
/// taken, and returns its path: whole or not at all like [`write_png`], and never over a
/// file that is there, even one another program made meanwhile.
pub fn write_new_png(dir: &Path, stem: &str, rgba: &[u8], size: [u32; 2]) -> Result<PathBuf, HeadlessError> {
    let png =
        encode_png(rgba, size).map_err(|message| HeadlessError::Write { path: dir.to_owned(), message })?;
    files::create_numbered(dir, stem, "png", &png)
        .map_err(|(path, message)| HeadlessError::Write { path, message })
}

/// RGBA8 rows, `size[0]` pixels wide, as the bytes of a PNG file.
fn encode_png(rgba: &[u8], size: [u32; 2]) -> Result<Vec<u8>, String> {
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, size[0], size[1]);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(rgba).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(png)
}
