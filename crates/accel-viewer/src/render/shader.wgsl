// The viewer's shaders: shaded meshes, instanced line boxes, the heatmap overlay and the
// blit of the finished view into egui's pass.

struct Frame {
    view_projection: mat4x4<f32>,
    eye: vec4<f32>,
    light: vec4<f32>,
    // x: colouring (0 depth, 1 leaf size, 2 SAH), y: heatmap opacity.
    mode: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;

// How one draw of boxes is coloured (`BoxStyle`): params x, y are the depths at the
// ramp's ends, z the factor the colours are multiplied by, w 1 to colour by depth on the
// stops (when the frame colours by depth).
struct BoxStyle {
    params: vec4<f32>,
    stops: array<vec4<f32>, 6>,
};

@group(0) @binding(1) var<uniform> style: BoxStyle;

// --- meshes -------------------------------------------------------------------------

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
};

@vertex
fn mesh_vs(
    @location(0) position: vec3<f32>,
    @location(1) row0: vec4<f32>,
    @location(2) row1: vec4<f32>,
    @location(3) row2: vec4<f32>,
) -> MeshOut {
    let p = vec4<f32>(position, 1.0);
    let world = vec3<f32>(dot(row0, p), dot(row1, p), dot(row2, p));
    var out: MeshOut;
    out.clip = frame.view_projection * vec4<f32>(world, 1.0);
    out.world = world;
    return out;
}

@fragment
fn mesh_fs(in: MeshOut) -> @location(0) vec4<f32> {
    // The face normal from the screen-space derivatives of the world position: exact for
    // flat triangles, and it needs no normals in the file.
    var n = normalize(cross(dpdx(in.world), dpdy(in.world)));
    let to_eye = normalize(frame.eye.xyz - in.world);
    if (dot(n, to_eye) < 0.0) {
        n = -n;
    }
    let key = max(dot(n, normalize(frame.light.xyz)), 0.0);
    let head = max(dot(n, to_eye), 0.0);
    let base = vec3<f32>(0.74, 0.76, 0.80);
    let shade = base * (0.18 + 0.55 * key + 0.35 * head);
    return vec4<f32>(min(shade, vec3<f32>(1.0)), 1.0);
}

// --- boxes --------------------------------------------------------------------------

struct BoxOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
};

// The style's ramp at t (clamped), mixed between its six stops as `Ramp::at` does.
fn ramp(t: f32) -> vec3<f32> {
    let x = clamp(t, 0.0, 1.0) * 5.0;
    let i = min(u32(x), 4u);
    let f = x - f32(i);
    return mix(style.stops[i].rgb, style.stops[i + 1u].rgb, f);
}

// Corner `i` (0..8) of the cube [-1, 1]^3: bit 0 is x, bit 1 y, bit 2 z. The 12 edges
// come from an index buffer, so each box runs this shader 8 times, not 24.
fn cube_corner(i: u32) -> vec3<f32> {
    return vec3<f32>(f32(i & 1u), f32((i >> 1u) & 1u), f32((i >> 2u) & 1u)) * 2.0 - 1.0;
}

@vertex
fn box_vs(
    @builtin(vertex_index) corner: u32,
    @location(0) center: vec3<f32>,
    @location(1) colour_depth: u32,
    @location(2) axis_x: vec3<f32>,
    @location(3) colour_leaf: u32,
    @location(4) axis_y: vec3<f32>,
    @location(5) colour_sah: u32,
    @location(6) axis_z: vec3<f32>,
    @location(7) depth: u32,
) -> BoxOut {
    let c = cube_corner(corner);
    let world = center + c.x * axis_x + c.y * axis_y + c.z * axis_z;
    var packed = colour_depth;
    if (frame.mode.x > 1.5) {
        packed = colour_sah;
    } else if (frame.mode.x > 0.5) {
        packed = colour_leaf;
    }
    var out: BoxOut;
    out.clip = frame.view_projection * vec4<f32>(world, 1.0);
    var colour = unpack4x8unorm(packed);
    if (frame.mode.x < 0.5 && style.params.w > 0.5) {
        // Stretched over the depths shown: depth 3..5 is the whole ramp, not a third.
        let span = max(style.params.y - style.params.x, 1.0);
        colour = vec4<f32>(ramp((f32(depth) - style.params.x) / span), 1.0);
    }
    out.colour = vec4<f32>(colour.rgb * style.params.z, colour.a);
    return out;
}

@fragment
fn box_fs(in: BoxOut) -> @location(0) vec4<f32> {
    return in.colour;
}

// --- full-screen passes ---------------------------------------------------------------

struct ScreenOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

// One triangle that covers the viewport.
@vertex
fn screen_vs(@builtin(vertex_index) i: u32) -> ScreenOut {
    let x = f32((i << 1u) & 2u);
    let y = f32(i & 2u);
    var out: ScreenOut;
    out.clip = vec4<f32>(2.0 * x - 1.0, 1.0 - 2.0 * y, 0.0, 1.0);
    out.uv = vec2<f32>(x, y);
    return out;
}

@group(1) @binding(0) var picture: texture_2d<f32>;
@group(1) @binding(1) var picture_sampler: sampler;

@fragment
fn heat_fs(in: ScreenOut) -> @location(0) vec4<f32> {
    let c = textureSample(picture, picture_sampler, in.uv);
    return vec4<f32>(c.rgb, frame.mode.y);
}

@fragment
fn blit_fs(in: ScreenOut) -> @location(0) vec4<f32> {
    return textureSample(picture, picture_sampler, in.uv);
}
