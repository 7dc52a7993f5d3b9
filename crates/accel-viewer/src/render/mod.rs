//! The wgpu renderer: it draws the view into its own colour and depth textures (shaded
//! meshes, line boxes, highlight, heatmap overlay), then copies that picture into whatever
//! pass shows it — egui's, in the window and in headless frames alike. Scene buffers are
//! uploaded once per build (the frame only says which ranges to draw), the highlight once
//! per pick, the heatmap once per trace. The picture itself is drawn again only when what
//! it shows changes: egui runs a frame for every hover, press and panel tooltip, and with
//! every box of a big scene drawn one picture takes a software renderer most of a second.

mod callback;

pub use callback::ViewCallback;

use crate::boxes::{BoxInstance, BoxSets};
use crate::colour::Ramp;
use crate::geometry::{InstanceTransform, MeshGeometry};
use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use std::ops::{Range, RangeInclusive};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use wgpu::util::DeviceExt;

/// The format of the view's own picture.
const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The view's background.
pub const BACKGROUND: [f64; 3] = [0.085, 0.09, 0.105];

static NEXT_GENERATION: AtomicU64 = AtomicU64::new(1);

/// A fresh id for an upload, so the renderer can tell a new one from the one it holds.
fn next_generation() -> u64 {
    NEXT_GENERATION.fetch_add(1, Ordering::Relaxed)
}

/// What the renderer has done since it was made, counted so that tests can tell a frame
/// that drew the view again (or uploaded the boxes again) from one that showed the last
/// picture. Shared with the app through [`SceneRenderer::stats`].
#[derive(Debug, Default)]
pub struct RenderStats {
    view_renders: AtomicU64,
    box_uploads: AtomicU64,
}

impl RenderStats {
    /// Times the view's picture was drawn (one render pass over meshes and boxes).
    pub fn view_renders(&self) -> u64 {
        self.view_renders.load(Ordering::Relaxed)
    }

    /// Times the scene's box buffer (every box of both levels) was uploaded.
    pub fn box_uploads(&self) -> u64 {
        self.box_uploads.load(Ordering::Relaxed)
    }
}

/// What a build gives the GPU: the meshes and every box, uploaded once.
#[derive(Debug)]
pub struct SceneUpload {
    generation: u64,
    /// The meshes and instance transforms.
    pub geometry: MeshGeometry,
    /// The boxes, sorted into segments.
    pub boxes: BoxSets,
}

impl SceneUpload {
    /// Wraps a build's geometry and boxes for upload.
    pub fn new(geometry: MeshGeometry, boxes: BoxSets) -> Arc<Self> {
        Arc::new(Self { generation: next_generation(), geometry, boxes })
    }
}

/// Boxes that change with user actions (a picked ray), uploaded when they change.
#[derive(Debug)]
pub struct HighlightUpload {
    generation: u64,
    /// The boxes.
    pub boxes: Vec<BoxInstance>,
}

impl HighlightUpload {
    /// Wraps boxes for upload.
    pub fn new(boxes: Vec<BoxInstance>) -> Arc<Self> {
        Arc::new(Self { generation: next_generation(), boxes })
    }
}

/// An RGBA8 image laid over the view (the heatmap), uploaded when it changes.
#[derive(Debug)]
pub struct OverlayUpload {
    generation: u64,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixels, RGBA8, rows from the top.
    pub rgba: Vec<u8>,
}

impl OverlayUpload {
    /// Wraps an image for upload; `rgba` must hold `width × height × 4` bytes (a shorter
    /// one is padded with black).
    pub fn new(width: u32, height: u32, mut rgba: Vec<u8>) -> Arc<Self> {
        let (width, height) = (width.max(1), height.max(1));
        rgba.resize(width as usize * height as usize * 4, 0);
        Arc::new(Self { generation: next_generation(), width, height, rgba })
    }
}

/// The per-frame constants, as the shader reads them.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct FrameUniforms {
    view_projection: [[f32; 4]; 4],
    eye: [f32; 4],
    light: [f32; 4],
    mode: [f32; 4],
}

impl FrameUniforms {
    /// Constants for a camera at `eye`, a colouring index (0 depth, 1 leaf size, 2 SAH) and
    /// an overlay opacity.
    pub fn new(view_projection: Mat4, eye: Vec3, colouring: u32, overlay_opacity: f32) -> Self {
        let light = Vec3::new(0.45, 0.85, 0.35).normalize();
        Self {
            view_projection: view_projection.to_cols_array_2d(),
            eye: eye.extend(1.0).to_array(),
            light: light.extend(0.0).to_array(),
            mode: [colouring as f32, overlay_opacity, 0.0, 0.0],
        }
    }
}

/// How one draw of boxes is coloured, as the shader reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct BoxStyle {
    /// x, y: the depths at the ramp's ends; z: the factor the colours are multiplied by;
    /// w: 1 to colour by depth on `stops` (when the frame colours by depth), 0 to keep
    /// the boxes' own colours.
    params: [f32; 4],
    /// The ramp's six stops (RGB, 0..1; w unused).
    stops: [[f32; 4]; 6],
}

impl BoxStyle {
    /// The boxes' own colours times `dim` (1: as they are). A picked ray dims the tree's
    /// boxes so that the few it entered, drawn in full, stand out among thousands.
    pub fn dimmed(dim: f32) -> Self {
        Self { params: [0.0, 0.0, dim, 0.0], stops: [[0.0; 4]; 6] }
    }

    /// Colours by depth on `ramp` stretched over `depths` (its first depth the ramp's
    /// first colour, its last the last), so that any range shown uses the whole ramp;
    /// other colourings keep the boxes' own colours. Times `dim`, as [`Self::dimmed`].
    pub fn depth_ramp(ramp: Ramp, depths: RangeInclusive<u32>, dim: f32) -> Self {
        let stops = ramp.stops().map(|[r, g, b]| [r, g, b, 255].map(|c| f32::from(c) / 255.0));
        Self { params: [*depths.start() as f32, *depths.end() as f32, dim, 1.0], stops }
    }
}

impl Default for BoxStyle {
    fn default() -> Self {
        Self::dimmed(1.0)
    }
}

/// A range of the scene's boxes drawn in one style.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxDraw {
    /// Boxes of `scene.boxes.boxes`.
    pub range: Range<u32>,
    /// Their colouring.
    pub style: BoxStyle,
}

/// Most box draws a frame makes ([`FrameRequest::box_draws`]; one per hierarchy): each
/// has its own style buffer, since a buffer written twice in a frame holds only the last.
pub const MAX_BOX_DRAWS: usize = 2;

/// Everything one frame of the view needs: sizes, constants, which uploads and which box
/// ranges. Cheap to build every frame: the big data sits behind `Arc`s.
#[derive(Clone, Debug)]
pub struct FrameRequest {
    /// The picture's size in pixels.
    pub size: [u32; 2],
    /// Per-frame constants.
    pub uniforms: FrameUniforms,
    /// The scene's meshes and boxes.
    pub scene: Option<Arc<SceneUpload>>,
    /// Ranges of `scene.boxes.boxes` to draw and their styles (at most
    /// [`MAX_BOX_DRAWS`]; more are not drawn).
    pub box_draws: Vec<BoxDraw>,
    /// Boxes drawn through the geometry (true) or depth-tested against it.
    pub xray: bool,
    /// Highlight boxes (always drawn through the geometry).
    pub highlight: Option<Arc<HighlightUpload>>,
    /// An image over the view.
    pub overlay: Option<Arc<OverlayUpload>>,
}

/// Everything the view's picture depends on, so that a frame asking for the same picture
/// as the last one drawn copies the retained one instead of drawing it again.
#[derive(Clone, Debug, PartialEq)]
struct PictureKey {
    size: [u32; 2],
    uniforms: FrameUniforms,
    scene: Option<u64>,
    box_draws: Vec<BoxDraw>,
    xray: bool,
    highlight: Option<u64>,
    overlay: Option<u64>,
}

impl PictureKey {
    fn of(frame: &FrameRequest) -> Self {
        Self {
            size: frame.size,
            uniforms: frame.uniforms,
            scene: frame.scene.as_ref().map(|s| s.generation),
            box_draws: frame.box_draws.clone(),
            xray: frame.xray,
            highlight: frame.highlight.as_ref().map(|h| h.generation),
            overlay: frame.overlay.as_ref().map(|o| o.generation),
        }
    }
}

struct SceneBuffers {
    generation: u64,
    positions: wgpu::Buffer,
    indices: wgpu::Buffer,
    instances: wgpu::Buffer,
    draws: Vec<(Range<u32>, Range<u32>)>,
    boxes: wgpu::Buffer,
    box_count: u32,
}

struct HighlightBuffer {
    generation: u64,
    buffer: wgpu::Buffer,
    count: u32,
}

struct OverlayTexture {
    generation: u64,
    bind_group: wgpu::BindGroup,
}

struct Target {
    size: [u32; 2],
    colour: wgpu::TextureView,
    depth: wgpu::TextureView,
    bind_group: wgpu::BindGroup,
}

/// The GPU side of the view. It lives in egui-wgpu's callback resources; see
/// [`ViewCallback`].
pub struct SceneRenderer {
    mesh_pipeline: wgpu::RenderPipeline,
    box_pipeline_xray: wgpu::RenderPipeline,
    box_pipeline_depth: wgpu::RenderPipeline,
    overlay_pipeline: wgpu::RenderPipeline,
    blit_pipeline: wgpu::RenderPipeline,
    frame_buffer: wgpu::Buffer,
    cube_edges: wgpu::Buffer,
    /// The frame's constants with the plain box style (meshes, overlay, highlight, blit).
    frame_bind_group: wgpu::BindGroup,
    /// One style buffer per box draw, each bound with the frame's constants.
    box_styles: Vec<(wgpu::Buffer, wgpu::BindGroup)>,
    picture_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    scene: Option<SceneBuffers>,
    highlight: Option<HighlightBuffer>,
    overlay: Option<OverlayTexture>,
    target: Option<Target>,
    /// What the picture in `target` shows; `None` before the first or after a resize.
    drawn: Option<PictureKey>,
    stats: Arc<RenderStats>,
}

fn buffer_with(device: &wgpu::Device, label: &str, bytes: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
    // Never zero-sized: an empty scene still binds valid buffers.
    let padded;
    let contents = if bytes.is_empty() {
        padded = [0u8; 64];
        &padded[..]
    } else {
        bytes
    };
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
}

/// The cube's 12 edges as a line list over its 8 corners (bit 0 x, bit 1 y, bit 2 z).
const CUBE_EDGES: [u16; 24] = [0, 1, 2, 3, 4, 5, 6, 7, 0, 2, 1, 3, 4, 6, 5, 7, 0, 4, 1, 5, 2, 6, 3, 7];

const BOX_ATTRIBUTES: [wgpu::VertexAttribute; 8] = wgpu::vertex_attr_array![
    0 => Float32x3, 1 => Uint32, 2 => Float32x3, 3 => Uint32, 4 => Float32x3, 5 => Uint32, 6 => Float32x3,
    7 => Uint32
];
const INSTANCE_ATTRIBUTES: [wgpu::VertexAttribute; 3] =
    wgpu::vertex_attr_array![1 => Float32x4, 2 => Float32x4, 3 => Float32x4];
const POSITION_ATTRIBUTES: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];

impl SceneRenderer {
    /// Creates the pipelines; `output_format` is the format of the pass the finished
    /// picture is copied into (egui's target).
    pub fn new(device: &wgpu::Device, output_format: wgpu::TextureFormat) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("accel-viewer shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let picture_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("picture"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&frame_layout)],
            immediate_size: 0,
        });
        let screen_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("screen"),
            bind_group_layouts: &[Some(&frame_layout), Some(&picture_layout)],
            immediate_size: 0,
        });
        let depth = |write: bool, compare: wgpu::CompareFunction| wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(write),
            depth_compare: Some(compare),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        };
        let target = |format: wgpu::TextureFormat, blend: Option<wgpu::BlendState>| {
            [Some(wgpu::ColorTargetState { format, blend, write_mask: wgpu::ColorWrites::ALL })]
        };
        let opaque = target(COLOUR_FORMAT, Some(wgpu::BlendState::REPLACE));
        let blended = target(COLOUR_FORMAT, Some(wgpu::BlendState::ALPHA_BLENDING));
        let output = target(output_format, Some(wgpu::BlendState::REPLACE));

        let mesh_buffers = [
            Some(wgpu::VertexBufferLayout {
                array_stride: 12,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &POSITION_ATTRIBUTES,
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<InstanceTransform>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &INSTANCE_ATTRIBUTES,
            }),
        ];
        let box_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<BoxInstance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &BOX_ATTRIBUTES,
        })];
        let pipeline = |label: &str,
                        layout: &wgpu::PipelineLayout,
                        vs: &str,
                        fs: &str,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        topology: wgpu::PrimitiveTopology,
                        depth_stencil: Option<wgpu::DepthStencilState>,
                        targets: &[Option<wgpu::ColorTargetState>]| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState { topology, ..wgpu::PrimitiveState::default() },
                depth_stencil,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        use wgpu::CompareFunction::{Always, LessEqual};
        use wgpu::PrimitiveTopology::{LineList, TriangleList};
        let mesh_pipeline = pipeline(
            "meshes",
            &scene_layout,
            "mesh_vs",
            "mesh_fs",
            &mesh_buffers,
            TriangleList,
            Some(depth(true, LessEqual)),
            &opaque,
        );
        let box_pipeline_xray = pipeline(
            "boxes x-ray",
            &scene_layout,
            "box_vs",
            "box_fs",
            &box_buffers,
            LineList,
            Some(depth(false, Always)),
            &opaque,
        );
        let box_pipeline_depth = pipeline(
            "boxes",
            &scene_layout,
            "box_vs",
            "box_fs",
            &box_buffers,
            LineList,
            Some(depth(false, LessEqual)),
            &opaque,
        );
        let overlay_pipeline = pipeline(
            "overlay",
            &screen_layout,
            "screen_vs",
            "heat_fs",
            &[],
            TriangleList,
            Some(depth(false, Always)),
            &blended,
        );
        let blit_pipeline =
            pipeline("blit", &screen_layout, "screen_vs", "blit_fs", &[], TriangleList, None, &output);

        let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame"),
            size: std::mem::size_of::<FrameUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let style_bind_group = |label: &str, style: &wgpu::Buffer| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: &frame_layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: frame_buffer.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: style.as_entire_binding() },
                ],
            })
        };
        let style_buffer = |label: &str, style: BoxStyle| {
            buffer_with(
                device,
                label,
                bytemuck::bytes_of(&style),
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            )
        };
        let plain_style = style_buffer("plain box style", BoxStyle::default());
        let frame_bind_group = style_bind_group("frame", &plain_style);
        let box_styles = (0..MAX_BOX_DRAWS)
            .map(|_| {
                let buffer = style_buffer("box style", BoxStyle::default());
                let group = style_bind_group("box style", &buffer);
                (buffer, group)
            })
            .collect();
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("picture"),
            mag_filter: wgpu::FilterMode::Nearest,
            min_filter: wgpu::FilterMode::Nearest,
            ..wgpu::SamplerDescriptor::default()
        });
        let cube_edges =
            buffer_with(device, "cube edges", bytemuck::cast_slice(&CUBE_EDGES), wgpu::BufferUsages::INDEX);
        Self {
            mesh_pipeline,
            box_pipeline_xray,
            box_pipeline_depth,
            overlay_pipeline,
            blit_pipeline,
            frame_buffer,
            cube_edges,
            frame_bind_group,
            box_styles,
            picture_layout,
            sampler,
            scene: None,
            highlight: None,
            overlay: None,
            target: None,
            drawn: None,
            stats: Arc::default(),
        }
    }

    /// The renderer's counters, shared: they keep counting after the renderer moves into
    /// egui-wgpu's callback resources.
    pub fn stats(&self) -> Arc<RenderStats> {
        self.stats.clone()
    }

    fn picture_bind_group(&self, device: &wgpu::Device, view: &wgpu::TextureView) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("picture"),
            layout: &self.picture_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(view) },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&self.sampler) },
            ],
        })
    }

    fn sync_scene(&mut self, device: &wgpu::Device, upload: &SceneUpload) {
        if self.scene.as_ref().is_some_and(|s| s.generation == upload.generation) {
            return;
        }
        let g = &upload.geometry;
        let vertex = wgpu::BufferUsages::VERTEX;
        self.stats.box_uploads.fetch_add(1, Ordering::Relaxed);
        self.scene = Some(SceneBuffers {
            generation: upload.generation,
            positions: buffer_with(device, "positions", bytemuck::cast_slice(&g.positions), vertex),
            indices: buffer_with(
                device,
                "indices",
                bytemuck::cast_slice(&g.indices),
                wgpu::BufferUsages::INDEX,
            ),
            instances: buffer_with(device, "instances", bytemuck::cast_slice(&g.instances), vertex),
            draws: g.draws.iter().map(|d| (d.indices.clone(), d.instances.clone())).collect(),
            boxes: buffer_with(device, "boxes", bytemuck::cast_slice(&upload.boxes.boxes), vertex),
            box_count: upload.boxes.boxes.len() as u32,
        });
    }

    fn sync_highlight(&mut self, device: &wgpu::Device, upload: Option<&HighlightUpload>) {
        match upload {
            None => self.highlight = None,
            Some(h) if self.highlight.as_ref().is_some_and(|c| c.generation == h.generation) => {}
            Some(h) => {
                self.highlight = Some(HighlightBuffer {
                    generation: h.generation,
                    buffer: buffer_with(
                        device,
                        "highlight",
                        bytemuck::cast_slice(&h.boxes),
                        wgpu::BufferUsages::VERTEX,
                    ),
                    count: h.boxes.len() as u32,
                });
            }
        }
    }

    fn sync_overlay(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, upload: Option<&OverlayUpload>) {
        let Some(image) = upload else {
            self.overlay = None;
            return;
        };
        if self.overlay.as_ref().is_some_and(|o| o.generation == image.generation) {
            return;
        }
        let size = wgpu::Extent3d { width: image.width, height: image.height, depth_or_array_layers: 1 };
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("overlay"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOUR_FORMAT,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        queue.write_texture(
            texture.as_image_copy(),
            &image.rgba,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(4 * image.width),
                rows_per_image: Some(image.height),
            },
            size,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        self.overlay = Some(OverlayTexture {
            generation: image.generation,
            bind_group: self.picture_bind_group(device, &view),
        });
    }

    fn sync_target(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        let size = [size[0].clamp(1, 8192), size[1].clamp(1, 8192)];
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let texture = |label, format, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let colour = texture(
            "view colour",
            COLOUR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
        )
        .create_view(&wgpu::TextureViewDescriptor::default());
        let depth = texture("view depth", DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT)
            .create_view(&wgpu::TextureViewDescriptor::default());
        let bind_group = self.picture_bind_group(device, &colour);
        self.target = Some(Target { size, colour, depth, bind_group });
        // A new texture holds no picture yet.
        self.drawn = None;
    }

    /// Uploads what changed and records the view's render pass into `encoder`, unless the
    /// picture drawn last is the one `frame` asks for: then [`Self::paint`] shows that one
    /// again. Only what the picture shows counts, so a hover or a press in the view (a
    /// frame each) costs a copy, and the frame after a click starts at once and draws the
    /// pick, rather than queueing behind full redraws of an unchanged view.
    pub fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        frame: &FrameRequest,
    ) {
        let key = PictureKey::of(frame);
        if self.target.is_some() && self.drawn.as_ref() == Some(&key) {
            return;
        }
        self.render(device, queue, encoder, frame);
        self.drawn = self.target.is_some().then_some(key);
    }

    /// Uploads what changed and records the view's render pass into `encoder`.
    fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        frame: &FrameRequest,
    ) {
        if let Some(scene) = &frame.scene {
            self.sync_scene(device, scene);
        } else {
            self.scene = None;
        }
        self.sync_highlight(device, frame.highlight.as_deref());
        self.sync_overlay(device, queue, frame.overlay.as_deref());
        self.sync_target(device, frame.size);
        queue.write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(&frame.uniforms));
        let Some(target) = &self.target else { return };
        self.stats.view_renders.fetch_add(1, Ordering::Relaxed);
        let [r, g, b] = BACKGROUND;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("view"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.colour,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a: 1.0 }),
                    store: wgpu::StoreOp::Store,
                },
                depth_slice: None,
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            ..wgpu::RenderPassDescriptor::default()
        });
        pass.set_bind_group(0, &self.frame_bind_group, &[]);
        const BOX_BYTES: u64 = std::mem::size_of::<BoxInstance>() as u64;
        const INSTANCE_BYTES: u64 = std::mem::size_of::<InstanceTransform>() as u64;
        if let Some(scene) = &self.scene {
            pass.set_pipeline(&self.mesh_pipeline);
            pass.set_vertex_buffer(0, scene.positions.slice(..));
            pass.set_index_buffer(scene.indices.slice(..), wgpu::IndexFormat::Uint32);
            for (indices, instances) in &scene.draws {
                if indices.is_empty() || instances.is_empty() {
                    continue;
                }
                // The instance range is bound as a buffer offset: no draw relies on a
                // first-instance index, which the GL fallback may lack.
                pass.set_vertex_buffer(
                    1,
                    scene.instances.slice(
                        instances.start as u64 * INSTANCE_BYTES..instances.end as u64 * INSTANCE_BYTES,
                    ),
                );
                pass.draw_indexed(indices.clone(), 0, 0..instances.len() as u32);
            }
            // The heatmap goes over the meshes and under the boxes, which stay readable.
            if let Some(overlay) = &self.overlay {
                pass.set_pipeline(&self.overlay_pipeline);
                pass.set_bind_group(1, &overlay.bind_group, &[]);
                pass.draw(0..3, 0..1);
            }
            pass.set_pipeline(if frame.xray { &self.box_pipeline_xray } else { &self.box_pipeline_depth });
            pass.set_index_buffer(self.cube_edges.slice(..), wgpu::IndexFormat::Uint16);
            for (draw, (style, group)) in frame.box_draws.iter().zip(&self.box_styles) {
                let range = &draw.range;
                let end = range.end.min(scene.box_count);
                if range.start >= end {
                    continue;
                }
                queue.write_buffer(style, 0, bytemuck::bytes_of(&draw.style));
                pass.set_bind_group(0, group, &[]);
                pass.set_vertex_buffer(
                    0,
                    scene.boxes.slice(range.start as u64 * BOX_BYTES..end as u64 * BOX_BYTES),
                );
                pass.draw_indexed(0..24, 0, 0..end - range.start);
            }
        }
        if let Some(h) = self.highlight.as_ref().filter(|h| h.count > 0) {
            // In its own colours, undimmed: the plain style.
            pass.set_bind_group(0, &self.frame_bind_group, &[]);
            pass.set_pipeline(&self.box_pipeline_xray);
            pass.set_index_buffer(self.cube_edges.slice(..), wgpu::IndexFormat::Uint16);
            pass.set_vertex_buffer(0, h.buffer.slice(..h.count as u64 * BOX_BYTES));
            pass.draw_indexed(0..24, 0, 0..h.count);
        }
    }

    /// Copies the finished picture into `pass` (its viewport set to the view's rectangle).
    pub fn paint(&self, pass: &mut wgpu::RenderPass<'static>) {
        let Some(target) = &self.target else { return };
        pass.set_pipeline(&self.blit_pipeline);
        pass.set_bind_group(0, &self.frame_bind_group, &[]);
        pass.set_bind_group(1, &target.bind_group, &[]);
        pass.draw(0..3, 0..1);
    }
}
