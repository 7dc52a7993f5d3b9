//! Ray tracing on the GPU: a scene in accel-core's GPU layout
//! ([`accel_core::GpuScene`]) uploaded to storage buffers once, and rays walked by the WGSL
//! traversal in `trace.wgsl` in a compute pass, one ray per invocation. It answers with
//! the scene's ids (instance, mesh triangle) and draws the "GPU ray traced" view's
//! pictures (depth, normals, traversal heatmap) in the same pass.

mod view;

pub use view::{GpuShot, GpuView};

use accel_core::{GpuScene, Ray};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

/// Rays in one dispatch: 65,535 workgroups of 64 invocations is wgpu's default bound.
const RAYS_PER_DISPATCH: usize = 65_535 * 64;

/// A ray as the shader reads it.
#[derive(Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct GpuRay {
    origin: [f32; 3],
    t_min: f32,
    direction: [f32; 3],
    t_max: f32,
}

/// What the shader found for a ray.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct GpuHit {
    /// Ray parameter of the hit (0 for a miss).
    pub t: f32,
    /// Barycentric weight of the triangle's second corner.
    pub u: f32,
    /// Barycentric weight of its third corner.
    pub v: f32,
    /// The instance hit, or [`GpuHit::MISS`].
    pub instance: u32,
    /// The triangle's id in its mesh.
    pub triangle: u32,
    /// Nodes entered at both levels.
    pub nodes: u32,
    normal_xy: u32,
    normal_z: u32,
}

impl GpuHit {
    /// [`Self::instance`] of a ray that hit nothing.
    pub const MISS: u32 = u32::MAX;

    /// Whether the ray hit anything.
    pub fn is_hit(&self) -> bool {
        self.instance != Self::MISS
    }
}

/// Which picture the pass draws besides the hits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GpuPicture {
    /// Distance along the ray, white at `near` to black at `far`.
    Depth {
        /// The distance drawn white.
        near: f32,
        /// The distance drawn black.
        far: f32,
    },
    /// The world-space normal facing the ray, as a colour.
    Normals,
    /// Nodes entered at both levels, the top colour at `top`.
    Heatmap {
        /// The node count of the top colour.
        top: u32,
    },
}

#[derive(Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct Params {
    ray_count: u32,
    mode: u32,
    near: f32,
    far: f32,
    heat_top: f32,
    reserved: [u32; 3],
}

/// Why a GPU trace failed.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// Reading the results back failed.
    #[error("reading the GPU's results back failed: {0}")]
    ReadBack(String),
    /// The device has no storage buffers for compute shaders (wgpu's GL backend, the
    /// fallback where no Vulkan, Metal or DirectX 12 driver is found): it cannot trace.
    #[error(
        "this GPU adapter runs no compute shaders with storage buffers (a GL fallback); GPU tracing needs Vulkan, Metal or DirectX 12"
    )]
    NoStorageBuffers,
    /// The scene's arrays do not fit the device's storage buffers.
    #[error("the scene's {what} take {bytes} bytes; the GPU's storage buffers hold {limit}")]
    TooLarge {
        /// Which array.
        what: &'static str,
        /// Its size.
        bytes: u64,
        /// The device's limit.
        limit: u64,
    },
}

/// A scene on the GPU and the pipeline that traces it.
pub struct GpuTracer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    /// TLAS nodes, instances, BLAS nodes, triangles.
    scene: [wgpu::Buffer; 4],
    /// Bytes on the GPU for the scene.
    pub scene_bytes: u64,
}

impl GpuTracer {
    /// Uploads `scene` and builds the pipeline.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, scene: &GpuScene) -> Result<Self, GpuError> {
        let limit = device.limits().max_storage_buffer_binding_size;
        if limit == 0 || device.limits().max_storage_buffers_per_shader_stage == 0 {
            return Err(GpuError::NoStorageBuffers);
        }
        let upload = |what: &'static str, bytes: &[u8]| -> Result<wgpu::Buffer, GpuError> {
            if bytes.len() as u64 > limit {
                return Err(GpuError::TooLarge { what, bytes: bytes.len() as u64, limit });
            }
            // A binding is never empty: an empty array goes up as 64 zero bytes.
            let zeros = [0u8; 64];
            Ok(device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(what),
                contents: if bytes.is_empty() { &zeros } else { bytes },
                usage: wgpu::BufferUsages::STORAGE,
            }))
        };
        let scene_buffers = [
            upload("TLAS nodes", bytemuck::cast_slice(&scene.tlas_nodes))?,
            upload("instances", bytemuck::cast_slice(&scene.instances))?,
            upload("BLAS nodes", bytemuck::cast_slice(&scene.blas_nodes))?,
            upload("triangles", bytemuck::cast_slice(&scene.triangles))?,
        ];
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("trace.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("trace.wgsl").into()),
        });
        let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("trace"),
            entries: &[
                storage(0, true),
                storage(1, true),
                storage(2, true),
                storage(3, true),
                storage(4, true),
                storage(5, false),
                storage(6, false),
                wgpu::BindGroupLayoutEntry {
                    binding: 7,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("trace"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("trace"),
            layout: Some(&pipeline_layout),
            module: &shader,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        Ok(Self {
            device: device.clone(),
            queue: queue.clone(),
            pipeline,
            layout,
            scene_bytes: scene.bytes() as u64,
            scene: scene_buffers,
        })
    }

    /// The closest hit of each ray.
    pub fn trace(&self, rays: &[Ray]) -> Result<Vec<GpuHit>, GpuError> {
        Ok(self.run(rays, None)?.0)
    }

    /// The closest hit of each ray and `picture`'s colour for it (RGBA8, ray by ray).
    pub fn picture(&self, rays: &[Ray], picture: GpuPicture) -> Result<(Vec<GpuHit>, Vec<u8>), GpuError> {
        self.run(rays, Some(picture))
    }

    fn run(&self, rays: &[Ray], picture: Option<GpuPicture>) -> Result<(Vec<GpuHit>, Vec<u8>), GpuError> {
        let mut hits = Vec::with_capacity(rays.len());
        let mut rgba = Vec::with_capacity(if picture.is_some() { 4 * rays.len() } else { 0 });
        for chunk in rays.chunks(RAYS_PER_DISPATCH) {
            let (h, p) = self.dispatch(chunk, picture)?;
            hits.extend(h);
            rgba.extend(p);
        }
        Ok((hits, rgba))
    }

    /// One dispatch over at most [`RAYS_PER_DISPATCH`] rays.
    fn dispatch(
        &self,
        rays: &[Ray],
        picture: Option<GpuPicture>,
    ) -> Result<(Vec<GpuHit>, Vec<u8>), GpuError> {
        let n = rays.len().max(1);
        let gpu_rays: Vec<GpuRay> = rays
            .iter()
            .map(|r| GpuRay {
                origin: r.origin.into(),
                t_min: r.t_min,
                direction: r.direction().into(),
                t_max: r.t_max,
            })
            .collect();
        let (mode, near, far, top) = match picture {
            None => (0, 0.0, 0.0, 1.0),
            Some(GpuPicture::Depth { near, far }) => (1, near, far, 1.0),
            Some(GpuPicture::Normals) => (2, 0.0, 0.0, 1.0),
            Some(GpuPicture::Heatmap { top }) => (3, 0.0, 0.0, top as f32),
        };
        let params =
            Params { ray_count: rays.len() as u32, mode, near, far, heat_top: top, reserved: [0; 3] };
        let d = &self.device;
        let ray_buffer = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("rays"),
            contents: if gpu_rays.is_empty() { &[0u8; 32] } else { bytemuck::cast_slice(&gpu_rays) },
            usage: wgpu::BufferUsages::STORAGE,
        });
        let hit_bytes = (n * std::mem::size_of::<GpuHit>()) as u64;
        let pixel_bytes = (n * 4) as u64;
        let storage_out = |label, size| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        };
        let hit_buffer = storage_out("hits", hit_bytes);
        let pixel_buffer = storage_out("pixels", pixel_bytes);
        let param_buffer = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("trace"),
            layout: &self.layout,
            entries: &[
                entry(0, &self.scene[0]),
                entry(1, &self.scene[1]),
                entry(2, &self.scene[2]),
                entry(3, &self.scene[3]),
                entry(4, &ray_buffer),
                entry(5, &hit_buffer),
                entry(6, &pixel_buffer),
                entry(7, &param_buffer),
            ],
        });
        let read_hits = read_buffer(d, "hits read back", hit_bytes);
        let read_pixels = read_buffer(d, "pixels read back", pixel_bytes);
        let mut encoder = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("trace") });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("trace"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(n.div_ceil(64) as u32, 1, 1);
        }
        encoder.copy_buffer_to_buffer(&hit_buffer, 0, &read_hits, 0, hit_bytes);
        if picture.is_some() {
            encoder.copy_buffer_to_buffer(&pixel_buffer, 0, &read_pixels, 0, pixel_bytes);
        }
        self.queue.submit(std::iter::once(encoder.finish()));
        let mut hits: Vec<GpuHit> = bytemuck::pod_collect_to_vec(&self.map(&read_hits)?);
        hits.truncate(rays.len());
        let mut rgba = Vec::new();
        if picture.is_some() {
            rgba = self.map(&read_pixels)?;
            rgba.truncate(4 * rays.len());
        }
        Ok((hits, rgba))
    }

    /// Waits for `buffer` and copies it out.
    fn map(&self, buffer: &wgpu::Buffer) -> Result<Vec<u8>, GpuError> {
        let slice = buffer.slice(..);
        let (sender, receiver) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = sender.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::ReadBack(e.to_string()))?;
        receiver
            .recv()
            .map_err(|e| GpuError::ReadBack(e.to_string()))?
            .map_err(|e| GpuError::ReadBack(e.to_string()))?;
        let data = slice.get_mapped_range().map_err(|e| GpuError::ReadBack(e.to_string()))?;
        Ok(data.to_vec())
    }
}

fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource: buffer.as_entire_binding() }
}

fn read_buffer(device: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}
