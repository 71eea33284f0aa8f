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
    // fine shift, coarse shift
    blocks: vec4<u32>,
}

@group(0) @binding(0) var<uniform> u: Uniforms;
@group(0) @binding(1) var label_texture: texture_3d<u32>;
@group(0) @binding(2) var normal_texture: texture_3d<f32>;
@group(0) @binding(3) var occupancy_fine: texture_3d<u32>;
@group(0) @binding(4) var occupancy_coarse: texture_3d<u32>;
@group(0) @binding(5) var<storage, read> objects: array<u32>;
@group(0) @binding(6) var out_color: texture_storage_2d<rgba8unorm, write>;
@group(0) @binding(7) var out_ids: texture_storage_2d<r32uint, write>;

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
    var r = Slab(true, 0.0, FAR, 0u);
    for (var a = 0u; a < 3u; a++) {
        if u.step[a] == 0 {
            if o[a] < f32(lo[a]) || o[a] >= f32(hi[a]) {
                r.hit = false;
            }
            continue;
        }
        let ta = cross(a, lo[a]);
        let tb = cross(a, hi[a]);
        let near = select(tb, ta, ta < tb);
        let far = select(ta, tb, ta < tb);
        if near > r.t0 {
            r.t0 = near;
            r.axis = a;
        }
        r.t1 = min(r.t1, far);
    }
    if !(r.t0 <= r.t1) {
        r.hit = false;
    }
    return r;
}

// The voxel the plain traversal is in right after crossing plane k of axis
// a at time te (crossings ordered by time, then axis).
fn advance(v_in: vec3<i32>, te: f32, a: u32, k: i32) -> vec3<i32> {
    var v = v_in;
    let sa = u.step[a];
    v[a] = select(k - 1, k, sa > 0);
    for (var b = 0u; b < 3u; b++) {
        let sb = u.step[b];
        if b == a || sb == 0 {
            continue;
        }
        let guess = i32(floor(o[b] + u.dir[b] * te));
        var g = select(min(guess, v[b]), max(guess, v[b]), sb > 0);
        for (var i = 0; i < 4; i++) {
            let t = cross(b, g + select(0, 1, sb > 0));
            if t < te || (t == te && b < a) {
                g += sb;
            } else {
                break;
            }
        }
        for (var i = 0; i < 4; i++) {
            if g == v[b] {
                break;
            }
            let t = cross(b, g + select(0, 1, sb < 0));
            if t < te || (t == te && b < a) {
                break;
            }
            g -= sb;
        }
        v[b] = g;
    }
    return v;
}

struct Exit {
    t: f32,
    axis: u32,
    k: i32,
}

fn block_exit(v: vec3<i32>, shift: u32) -> Exit {
    var e = Exit(FAR, 0u, 0);
    for (var a = 0u; a < 3u; a++) {
        let s = u.step[a];
        if s == 0 {
            continue;
        }
        let k = ((v[a] >> shift) + select(0, 1, s > 0)) << shift;
        let t = cross(a, k);
        if t < e.t {
            e = Exit(t, a, k);
        }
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
    return label != 0u && label < arrayLength(&objects) && (objects[label] & 0x1000000u) != 0u;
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
        v[box.axis] = select(n[box.axis] - 1, 0, s[box.axis] > 0);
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
    var coarse = vec3<i32>(-1);
    var fine = vec3<i32>(-1);
    let fine_shift = u.blocks.x;
    let coarse_shift = u.blocks.y;
    for (var i = 0u; i < u.image.w; i++) {
        if any(v < vec3<i32>(0)) || any(v >= n) || t > t_end {
            return miss;
        }
        if skip {
            let cb = v >> vec3<u32>(coarse_shift);
            let fb = v >> vec3<u32>(fine_shift);
            var empty_shift = 0u;
            if any(cb != coarse) {
                if textureLoad(occupancy_coarse, cb, 0).r != 0u {
                    coarse = cb;
                } else {
                    empty_shift = coarse_shift;
                }
            }
            if empty_shift == 0u && any(fb != fine) {
                if textureLoad(occupancy_fine, fb, 0).r != 0u {
                    fine = fb;
                } else {
                    empty_shift = fine_shift;
                }
            }
            if empty_shift != 0u {
                let e = block_exit(v, empty_shift);
                v = advance(v, e.t, e.axis, e.k);
                t = e.t;
                tmax = next_cross(v);
                continue;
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
    if gid.x >= u.image.x || gid.y >= u.image.y {
        return;
    }
    let fu = f32(gid.x) + 0.5;
    let fv = f32(gid.y) + 0.5;
    o = u.origin.xyz + fu * u.du.xyz + fv * u.dv.xyz;
    let hit = trace();
    let px = vec2<i32>(gid.xy);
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
