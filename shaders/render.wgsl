// Surface rendering of a label volume: one invocation per pixel.
//
// The same algorithm as src/trace.rs, operation for operation: box
// intersection, exact voxel traversal (Amanatides and Woo) to the first
// visible object, with exact jumps over empty blocks, then Phong with a
// headlight and depth shading. Crossing times are always computed as
// (k - o) * inv_dir so that jumps land where the plain traversal would.

struct Uniforms {
    origin: vec4<f32>,
    du: vec4<f32>,
    dv: vec4<f32>,
    dir: vec4<f32>,
    inv_dir: vec4<f32>,
    to_viewer: vec4<f32>,
    // ka, kd, ks, ns
    shading: vec4<f32>,
    // depth_scale, depth_min, depth on (1/0), ambient light
    depth: vec4<f32>,
    dims: vec4<i32>,
    step: vec4<i32>,
    // visible objects' box: lo inclusive, hi exclusive
    box_lo: vec4<i32>,
    box_hi: vec4<i32>,
    // width, height, skip (1/0), max steps
    image: vec4<u32>,
    // block shift, block grid size x, y, start of this frame's octant plane
    blocks: vec4<u32>,
    // dispatched pixels: x0, y0, x1, y1 (exclusive)
    region: vec4<u32>,
}

@group(0) @binding(0) var<uniform> u: Uniforms;
@group(0) @binding(1) var label_texture: texture_3d<u32>;
@group(0) @binding(2) var normal_texture: texture_3d<f32>;
// Per ray octant and block, the side (blocks) of the empty cube ahead of the
// block; 0 where a visible object is. Four blocks a word, x fastest (a
// buffer load is cheaper than a 3D texture load on software Vulkan).
@group(0) @binding(3) var<storage, read> jump_cubes: array<u32>;
@group(0) @binding(4) var<storage, read> objects: array<u32>;
@group(0) @binding(5) var out_color: texture_storage_2d<rgba8unorm, write>;
@group(0) @binding(6) var out_ids: texture_storage_2d<r32uint, write>;

const FAR: f32 = 1e30;

// Ray origin of this invocation, in voxel coordinates.
var<private> o: vec3<f32>;

fn cross(a: u32, k: i32) -> f32 {
    return (f32(k) - o[a]) * u.inv_dir[a];
}

// Next crossing time per axis from voxel v.
fn next_cross(v: vec3<i32>) -> vec3<f32> {
    let s = u.step.xyz;
    let k = v + select(vec3<i32>(0), vec3<i32>(1), s > vec3<i32>(0));
    let t = (vec3<f32>(k) - o) * u.inv_dir.xyz;
    return select(vec3<f32>(FAR), t, s != vec3<i32>(0));
}

struct Slab {
    hit: bool,
    t0: f32,
    t1: f32,
    axis: u32,
}

fn slab(lo: vec3<i32>, hi: vec3<i32>) -> Slab {
    let moving = u.step.xyz != vec3<i32>(0);
    let ta = cross3(lo);
    let tb = cross3(hi);
    let near = select(vec3<f32>(-FAR), min(ta, tb), moving);
    let far = select(vec3<f32>(FAR), max(ta, tb), moving);
    // A ray parallel to an axis must lie within that axis' extent.
    let within = moving | ((o >= vec3<f32>(lo)) & (o < vec3<f32>(hi)));
    let t0 = max(max(near.x, near.y), max(near.z, 0.0));
    let t1 = min(min(far.x, far.y), far.z);
    // The entry axis: the first whose near crossing is the (positive) entry.
    var axis = 0u;
    if near.x == t0 && near.x > 0.0 {
        axis = 0u;
    } else if near.y == t0 && near.y > 0.0 {
        axis = 1u;
    } else if near.z == t0 && near.z > 0.0 {
        axis = 2u;
    }
    return Slab(all(within) && t0 <= t1, t0, t1, axis);
}

// Crossing times of planes k, per axis.
fn cross3(k: vec3<i32>) -> vec3<f32> {
    return (vec3<f32>(k) - o) * u.inv_dir.xyz;
}

// The voxel the plain traversal is in right after crossing plane k of axis
// a at time te (crossings are ordered by time, then axis): a guess from the
// ray position, corrected by one step either way against the exact
// crossing times. All three axes at once.
fn advance(v: vec3<i32>, te: f32, a: u32, k: i32) -> vec3<i32> {
    let s = u.step.xyz;
    let up = s > vec3<i32>(0);
    let axis = vec3<u32>(0u, 1u, 2u);
    let other = (axis != vec3<u32>(a)) & (s != vec3<i32>(0));
    let lower = axis < vec3<u32>(a);
    let tev = vec3<f32>(te);
    let guess = vec3<i32>(floor(o + u.dir.xyz * te));
    var g = select(min(guess, v), max(guess, v), up);
    let t_next = cross3(g + select(vec3<i32>(0), vec3<i32>(1), up));
    let fwd = other & ((t_next < tev) | ((t_next == tev) & lower));
    g = g + select(vec3<i32>(0), s, fwd);
    let t_prev = cross3(g + select(vec3<i32>(1), vec3<i32>(0), up));
    let back = other & (g != v) & !((t_prev < tev) | ((t_prev == tev) & lower));
    g = g - select(vec3<i32>(0), s, back);
    // The crossed axis lands on the plane; selects rather than out[a],
    // which would be a per-lane scatter on SIMD implementations.
    let on_plane = select(vec3<i32>(k - 1), vec3<i32>(k), up);
    return select(select(v, g, other), on_plane, axis == vec3<u32>(a));
}

struct Exit {
    t: f32,
    axis: u32,
    k: i32,
}

// The exit crossing of the cube of blocks of 2^shift voxels that starts at
// the block holding v and extends radius more blocks ahead of the ray.
fn cube_exit(v: vec3<i32>, shift: u32, radius: i32) -> Exit {
    let s = u.step.xyz;
    let block = v >> vec3<u32>(shift);
    let k = select(block - vec3<i32>(radius), block + vec3<i32>(radius + 1), s > vec3<i32>(0)) << vec3<u32>(shift);
    let t = select(vec3<f32>(FAR), cross3(k), s != vec3<i32>(0));
    var e = Exit(t.x, 0u, k.x);
    if t.y < e.t {
        e = Exit(t.y, 1u, k.y);
    }
    if t.z < e.t {
        e = Exit(t.z, 2u, k.z);
    }
    return e;
}

struct Hit {
    found: bool,
    label: u32,
    voxel: vec3<i32>,
    t: f32,
}

fn visible(label: u32) -> bool {
    // The object buffer has an entry for every label up to the largest.
    return label != 0u && (objects[label] & 0x1000000u) != 0u;
}

fn trace() -> Hit {
    var miss = Hit(false, 0u, vec3<i32>(0), 0.0);
    let n = u.dims.xyz;
    let s = u.step.xyz;
    let skip = u.image.z != 0u;
    let box = slab(vec3<i32>(0), n);
    if !box.hit {
        return miss;
    }
    var v = clamp(vec3<i32>(floor(o + u.dir.xyz * box.t0)), vec3<i32>(0), n - vec3<i32>(1));
    if box.t0 > 0.0 {
        let entry_face = select(n - vec3<i32>(1), vec3<i32>(0), s > vec3<i32>(0));
        v = select(v, entry_face, vec3<u32>(0u, 1u, 2u) == vec3<u32>(box.axis));
    }
    var t = box.t0;
    var t_end = FAR;
    if skip {
        let lo = u.box_lo.xyz;
        let hi = u.box_hi.xyz;
        let vb = slab(lo, hi);
        if !vb.hit {
            return miss;
        }
        t_end = vb.t1;
        if vb.t0 > t {
            let k = select(hi[vb.axis], lo[vb.axis], s[vb.axis] > 0);
            v = advance(v, vb.t0, vb.axis, k);
            t = vb.t0;
        }
    }
    var tmax = next_cross(v);
    // The last block found to hold a visible object.
    var occupied = vec3<i32>(-1);
    let shift = u.blocks.x;
    for (var i = 0u; i < u.image.w; i++) {
        if any(v < vec3<i32>(0)) || any(v >= n) || t > t_end {
            return miss;
        }
        if skip {
            let block = v >> vec3<u32>(shift);
            if any(block != occupied) {
                let bi = u.blocks.w + u32(block.x) + u.blocks.y * (u32(block.y) + u.blocks.z * u32(block.z));
                let d = (jump_cubes[bi >> 2u] >> ((bi & 3u) * 8u)) & 255u;
                if d == 0u {
                    occupied = block;
                } else {
                    let e = cube_exit(v, shift, i32(d) - 1);
                    v = advance(v, e.t, e.axis, e.k);
                    t = e.t;
                    tmax = next_cross(v);
                    continue;
                }
            }
        }
        let label = textureLoad(label_texture, v, 0).r;
        if visible(label) {
            return Hit(true, label, v, t);
        }
        let ax = tmax.x <= tmax.y && tmax.x <= tmax.z;
        let ay = !ax && tmax.y <= tmax.z;
        let mask = vec3<bool>(ax, ay, !ax && !ay);
        t = select(select(tmax.z, tmax.y, ay), tmax.x, ax);
        v = v + select(vec3<i32>(0), s, mask);
        tmax = select(tmax, next_cross(v), mask);
    }
    return miss;
}

fn sgn(x: f32) -> f32 {
    return select(-1.0, 1.0, x >= 0.0);
}

// Octahedral decoding, as normals::decode_octahedral.
fn decode_normal(e: vec2<f32>) -> vec3<f32> {
    var x = e.x;
    var y = e.y;
    let z = 1.0 - abs(x) - abs(y);
    if z < 0.0 {
        let ox = x;
        let oy = y;
        x = (1.0 - abs(oy)) * sgn(ox);
        y = (1.0 - abs(ox)) * sgn(oy);
    }
    return normalize(vec3<f32>(x, y, z));
}

fn phong(cos_theta: f32, depth: f32) -> f32 {
    var d = 1.0;
    if u.depth.z != 0.0 {
        d = u.depth.y + (1.0 - u.depth.y) * (1.0 - depth);
    }
    let diffuse = max(cos_theta, 0.0);
    let cos2 = 2.0 * cos_theta * cos_theta - 1.0;
    var specular = 0.0;
    if cos2 > 0.0 {
        specular = pow(cos2, u.shading.w);
    }
    return u.shading.x * u.depth.w + d * (u.shading.y * diffuse + u.shading.z * specular);
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    // Only the region whose rays can meet the visible objects is
    // dispatched; the rest of the image was cleared to background.
    let pixel = u.region.xy + gid.xy;
    if any(pixel >= u.region.zw) {
        return;
    }
    let fu = f32(pixel.x) + 0.5;
    let fv = f32(pixel.y) + 0.5;
    o = u.origin.xyz + fu * u.du.xyz + fv * u.dv.xyz;
    let hit = trace();
    let px = vec2<i32>(pixel);
    if !hit.found {
        textureStore(out_color, px, vec4<f32>(0.0, 0.0, 0.0, 1.0));
        textureStore(out_ids, px, vec4<u32>(0u));
        return;
    }
    let normal = decode_normal(textureLoad(normal_texture, hit.voxel, 0).xy);
    let word = objects[hit.label];
    let color = vec3<f32>(f32(word & 255u), f32((word >> 8u) & 255u), f32((word >> 16u) & 255u)) / 255.0;
    // Two-sided: the hit voxel is seen from the viewer's side.
    let light = phong(abs(dot(normal, u.to_viewer.xyz)), hit.t * u.depth.x);
    textureStore(out_color, px, vec4<f32>(clamp(color * light, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0));
    textureStore(out_ids, px, vec4<u32>(hit.label, 0u, 0u, 0u));
}
