// Ray traversal of accel-core's GPU layout (`accel_core::GpuScene`, documented in the
// repository's docs/FORMAT.md): one ray per invocation walks the TLAS, carries itself into
// each instance's object space and walks that BLAS, nearest child first, with a stack per
// level. The triangle test is accel-core's Möller–Trumbore, operation for operation.

struct Node {
    left_min: vec3<f32>,
    left_index: u32,
    left_max: vec3<f32>,
    right_index: u32,
    right_min: vec3<f32>,
    left_count: u32,
    right_max: vec3<f32>,
    right_count: u32,
}

struct Triangle {
    v0: vec3<f32>,
    triangle: u32,
    v1: vec3<f32>,
    instance: u32,
    v2: vec3<f32>,
    reserved: u32,
}

struct Instance {
    row0: vec4<f32>,
    row1: vec4<f32>,
    row2: vec4<f32>,
    root: u32,
    instance: u32,
    reserved0: u32,
    reserved1: u32,
}

struct Ray {
    origin: vec3<f32>,
    t_min: f32,
    direction: vec3<f32>,
    t_max: f32,
}

// A miss has `instance == NONE`. `nodes` counts the nodes entered at both levels.
struct Hit {
    t: f32,
    u: f32,
    v: f32,
    instance: u32,
    triangle: u32,
    nodes: u32,
    // The unit world-space geometric normal facing the ray, as two signed 16-bit pairs
    // (x, y) and (z, 0): for the pictures.
    normal_xy: u32,
    normal_z: u32,
}

struct Params {
    ray_count: u32,
    // 0: hits only; 1: depth; 2: normals; 3: traversal heatmap.
    mode: u32,
    // Depth: the distances drawn black and white. Heatmap: the node count of the top colour.
    near: f32,
    far: f32,
    heat_top: f32,
    reserved0: u32,
    reserved1: u32,
    reserved2: u32,
}

@group(0) @binding(0) var<storage, read> tlas_nodes: array<Node>;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
@group(0) @binding(2) var<storage, read> blas_nodes: array<Node>;
@group(0) @binding(3) var<storage, read> triangles: array<Triangle>;
@group(0) @binding(4) var<storage, read> rays: array<Ray>;
@group(0) @binding(5) var<storage, read_write> hits: array<Hit>;
@group(0) @binding(6) var<storage, read_write> pixels: array<u32>;
@group(0) @binding(7) var<uniform> params: Params;

const NONE: u32 = 0xffffffffu;
const OWN_INSTANCE: u32 = 0xffffffffu;
// accel-core's MAX_DEPTH: no tree is deeper, and each level pushes one child at most.
const STACK: u32 = 64u;
const F32_MAX: f32 = 3.40282347e38;

// Entry distance of the box for the ray, or a value above `t_max` for a miss.
fn enter(lo: vec3<f32>, hi: vec3<f32>, o: vec3<f32>, inv: vec3<f32>, t_min: f32, t_max: f32) -> f32 {
    let a = (lo - o) * inv;
    let b = (hi - o) * inv;
    let near = max(max(min(a.x, b.x), min(a.y, b.y)), max(min(a.z, b.z), t_min));
    let far = min(min(max(a.x, b.x), max(a.y, b.y)), min(max(a.z, b.z), t_max));
    if near <= far {
        return near;
    }
    return F32_MAX;
}

struct TriHit {
    t: f32,
    u: f32,
    v: f32,
    hit: bool,
}

// accel-core's `Triangle::intersect`: Möller–Trumbore for t_min <= t < t_max.
fn intersect(tri: Triangle, o: vec3<f32>, d: vec3<f32>, t_min: f32, t_max: f32) -> TriHit {
    var miss = TriHit(0.0, 0.0, 0.0, false);
    let e1 = tri.v1 - tri.v0;
    let e2 = tri.v2 - tri.v0;
    let p = cross(d, e2);
    let det = dot(e1, p);
    if det == 0.0 || !(abs(det) <= F32_MAX) {
        return miss;
    }
    let inv_det = 1.0 / det;
    let s = o - tri.v0;
    let u = dot(s, p) * inv_det;
    if !(u >= 0.0 && u <= 1.0) {
        return miss;
    }
    let q = cross(s, e1);
    let v = dot(d, q) * inv_det;
    if !(v >= 0.0 && u + v <= 1.0) {
        return miss;
    }
    let t = dot(e2, q) * inv_det;
    if t >= t_min && t < t_max {
        return TriHit(t, u, v, true);
    }
    return miss;
}

// One step of either level's walk: `later` (a child to visit after `next`, or NONE) waits
// on the stack; the node to visit is `next`, or else the stack's top, or NONE when the
// walk is over.
fn advance(stack: ptr<function, array<u32, STACK>>, depth: ptr<function, u32>, next: u32, later: u32) -> u32 {
    if later != NONE && *depth < STACK {
        (*stack)[*depth] = later;
        *depth += 1u;
    }
    if next != NONE {
        return next;
    }
    if *depth == 0u {
        return NONE;
    }
    *depth -= 1u;
    return (*stack)[*depth];
}

struct BlasHit {
    t: f32,
    u: f32,
    v: f32,
    // Index into `triangles`, or NONE.
    index: u32,
    nodes: u32,
}

// The nearest hit below `t_max` in the BLAS at `root`, in its object space.
fn walk_blas(root: u32, o: vec3<f32>, d: vec3<f32>, t_min: f32, t_max_in: f32) -> BlasHit {
    var best = BlasHit(t_max_in, 0.0, 0.0, NONE, 0u);
    let inv = 1.0 / d;
    var stack: array<u32, STACK>;
    var depth = 0u;
    var node = root;
    loop {
        best.nodes += 1u;
        let n = blas_nodes[node];
        let tl = enter(n.left_min, n.left_max, o, inv, t_min, best.t);
        let tr = enter(n.right_min, n.right_max, o, inv, t_min, best.t);
        // Leaves are tested at once; inner children are entered nearest first.
        var next = NONE;
        var later = NONE;
        if tl < F32_MAX {
            if n.left_count > 0u {
                for (var k = 0u; k < n.left_count; k += 1u) {
                    let h = intersect(triangles[n.left_index + k], o, d, t_min, best.t);
                    if h.hit {
                        best = BlasHit(h.t, h.u, h.v, n.left_index + k, best.nodes);
                    }
                }
            } else {
                next = n.left_index;
            }
        }
        if tr < F32_MAX && tr <= best.t {
            if n.right_count > 0u {
                for (var k = 0u; k < n.right_count; k += 1u) {
                    let h = intersect(triangles[n.right_index + k], o, d, t_min, best.t);
                    if h.hit {
                        best = BlasHit(h.t, h.u, h.v, n.right_index + k, best.nodes);
                    }
                }
            } else if next == NONE || tl > tr {
                later = next;
                next = n.right_index;
            } else {
                later = n.right_index;
            }
        }
        node = advance(&stack, &depth, next, later);
        if node == NONE {
            break;
        }
    }
    return best;
}

fn object_point(inst: Instance, p: vec3<f32>) -> vec3<f32> {
    let h = vec4<f32>(p, 1.0);
    return vec3<f32>(dot(inst.row0, h), dot(inst.row1, h), dot(inst.row2, h));
}

fn object_vector(inst: Instance, d: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(inst.row0.xyz, d), dot(inst.row1.xyz, d), dot(inst.row2.xyz, d));
}

// The world ray's nearest hit in the scene.
fn trace(ray: Ray) -> Hit {
    var hit = Hit(ray.t_max, 0.0, 0.0, NONE, NONE, 0u, 0u, 0u);
    var normal = vec3<f32>(0.0, 0.0, 0.0);
    let inv = 1.0 / ray.direction;
    var stack: array<u32, STACK>;
    var depth = 0u;
    var node = 0u;
    loop {
        hit.nodes += 1u;
        let n = tlas_nodes[node];
        let tl = enter(n.left_min, n.left_max, ray.origin, inv, ray.t_min, hit.t);
        let tr = enter(n.right_min, n.right_max, ray.origin, inv, ray.t_min, hit.t);
        var next = NONE;
        var later = NONE;
        for (var side = 0u; side < 2u; side += 1u) {
            let t_enter = select(tr, tl, side == 0u);
            let count = select(n.right_count, n.left_count, side == 0u);
            let index = select(n.right_index, n.left_index, side == 0u);
            if t_enter >= F32_MAX || t_enter > hit.t {
                continue;
            }
            if count == 0u {
                if next == NONE {
                    next = index;
                } else if t_enter < tl {
                    later = next;
                    next = index;
                } else {
                    later = index;
                }
                continue;
            }
            for (var k = 0u; k < count; k += 1u) {
                let inst = instances[index + k];
                var o = ray.origin;
                var d = ray.direction;
                if inst.instance != OWN_INSTANCE {
                    o = object_point(inst, ray.origin);
                    d = object_vector(inst, ray.direction);
                }
                let b = walk_blas(inst.root, o, d, ray.t_min, hit.t);
                hit.nodes += b.nodes;
                if b.index != NONE {
                    let tri = triangles[b.index];
                    hit.t = b.t;
                    hit.u = b.u;
                    hit.v = b.v;
                    hit.triangle = tri.triangle;
                    hit.instance = select(inst.instance, tri.instance, inst.instance == OWN_INSTANCE);
                    let object_normal = cross(tri.v1 - tri.v0, tri.v2 - tri.v0);
                    // Normals go to the world by the transpose of world-to-object.
                    normal = inst.row0.xyz * object_normal.x + inst.row1.xyz * object_normal.y
                        + inst.row2.xyz * object_normal.z;
                }
            }
        }
        node = advance(&stack, &depth, next, later);
        if node == NONE {
            break;
        }
    }
    let len = length(normal);
    if len > 0.0 {
        normal = normal / len;
    }
    if dot(normal, ray.direction) > 0.0 {
        normal = -normal;
    }
    hit.normal_xy = pack2x16snorm(normal.xy);
    hit.normal_z = pack2x16snorm(vec2<f32>(normal.z, 0.0));
    return hit;
}

fn rgba(c: vec3<f32>) -> u32 {
    let b = vec3<u32>(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)) * 255.0 + 0.5);
    return b.x | (b.y << 8u) | (b.z << 16u) | (255u << 24u);
}

// accel-picture's heat ramp (its `heat`): dark blue through blue, cyan, green and yellow
// to red, the same stops, so the GPU's heatmap reads like the CPU's.
fn heat(x: f32) -> vec3<f32> {
    var stops = array<vec3<f32>, 6>(
        vec3<f32>(0.05, 0.03, 0.25),
        vec3<f32>(0.1, 0.3, 0.85),
        vec3<f32>(0.1, 0.8, 0.85),
        vec3<f32>(0.3, 0.85, 0.2),
        vec3<f32>(0.95, 0.85, 0.1),
        vec3<f32>(0.85, 0.1, 0.05),
    );
    let s = clamp(x, 0.0, 1.0) * 5.0;
    let i = min(u32(s), 4u);
    return mix(stops[i], stops[i + 1u], s - f32(i));
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.ray_count {
        return;
    }
    let ray = rays[i];
    let hit = trace(ray);
    var out = hit;
    if hit.instance == NONE {
        out.t = 0.0;
    }
    hits[i] = out;
    if params.mode == 0u {
        return;
    }
    var c = vec3<f32>(0.1, 0.1, 0.12);
    if params.mode == 3u {
        c = heat(f32(hit.nodes) / max(params.heat_top, 1.0));
    } else if hit.instance != NONE {
        if params.mode == 1u {
            let x = (hit.t * length(ray.direction) - params.near) / max(params.far - params.near, 1e-20);
            c = vec3<f32>(1.0 - clamp(x, 0.0, 1.0));
        } else {
            let n = vec3<f32>(unpack2x16snorm(hit.normal_xy), unpack2x16snorm(hit.normal_z).x);
            c = n * 0.5 + 0.5;
        }
    }
    pixels[i] = rgba(c);
}
