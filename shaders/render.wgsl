// Surface rendering of a label volume: one invocation per pixel.
//
// The same algorithm as src/trace.rs, operation for operation: box
// intersection, the cuts' interval (src/cuts.rs), exact traversal
// (Amanatides and Woo) from surface to surface with exact jumps over empty
// blocks, Phong with a headlight and depth shading of each, composited
// front to back by opacity. Crossing times are always computed as
// (k - o) * inv_dir so that jumps land where the plain traversal would.
// One march serves both surface modes: it walks voxels and probes each for
// a visible label other than the one it comes from (voxel mode), or walks
// the trilinear cells between voxel centres and probes each for a zero
// crossing into a layer of the field (smooth mode; see src/surface.rs,
// whose Cell, crossing_bracket, reentry_bracket and refine are mirrored
// here). Costly work is kept out of the loops that lanes leave at
// different steps, so that the SIMD lanes of a group do it together (a
// software implementation runs a branch whenever any lane takes it): the
// march stops at cells that the marks say may hold a surface, and probes
// them after its loop; the probe only detects, and the hit is completed
// once, after the march. Where
// the ray enters through a cut face inside an object, the hit is a cap.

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
    // step per axis; w: the axis whose faces are most turned to the viewer
    step: vec4<i32>,
    // visible objects' box: lo inclusive, hi exclusive
    box_lo: vec4<i32>,
    box_hi: vec4<i32>,
    // width, height, skip (1/0), max steps
    image: vec4<u32>,
    // block shift, block grid size x, y, 0 (this frame's octant alone is bound)
    blocks: vec4<u32>,
    // dispatched pixels: x0, y0, x1, y1 (exclusive)
    region: vec4<u32>,
    // smooth (1/0), the field outside the volume, voxel size in mm (x, y)
    surface: vec4<f32>,
    // voxel size in mm (z)
    spacing_z: vec4<f32>,
    // 0, 0 (the layers are the pipeline constant LAYERS), voxels a layer, 0
    // (whether anything is cut is the pipeline constant CUTS)
    composite: vec4<u32>,
    // the kept box of the cuts in the grid's coordinates (FAR: not cut)
    cut_lo: vec4<f32>,
    cut_hi: vec4<f32>,
    // oblique clip planes w . x <= d in the grid's coordinates (w, d),
    // then their unit normals (mm); x: how many
    planes: array<vec4<f32>, 6>,
    plane_normals: array<vec4<f32>, 6>,
    n_planes: vec4<u32>,
    // Words of the field's pool per binding (0xffffffff: one holds it
    // all), a power of two, and its log2.
    field_parts: vec4<u32>,
    // The field's pages (src/gpu/field_pages.rs): pages along x and y,
    // pages a layer, mark words a layer; where the page entries and the
    // normal entries start in page_table, and mark words a row.
    pages: vec4<u32>,
    table_at: vec4<u32>,
    // Bricks (src/gpu/upload.rs): the long axis as a mask, the
    // bricks' depth in w; what each brick adds to a texel's coordinates.
    brick_long: vec4<i32>,
    brick_step: vec4<i32>,
    // The box the march runs in: box_lo to box_hi, in smooth mode cut to
    // the inside of the shell along the grid's faces that no surface
    // reaches (SurfaceField::box_within_shell); lo, then hi.
    march_box: array<vec4<f32>, 2>,
}

@group(0) @binding(0) var<uniform> u: Uniforms;
@group(0) @binding(1) var label_texture: texture_3d<u32>;
// Voxel mode's per-voxel normals (octahedral codes).
@group(0) @binding(2) var normal_texture: texture_3d<f32>;
// Per ray octant and block, the side (blocks) of the empty cube ahead of the
// block; 0 where a visible object is. Four blocks a word, x fastest (a
// buffer load is cheaper than a 3D texture load on software Vulkan).
@group(0) @binding(3) var<storage, read> jump_cubes: array<u32>;
@group(0) @binding(4) var<storage, read> objects: array<u32>;
@group(0) @binding(5) var out_color: texture_storage_2d<rgba8unorm, write>;
@group(0) @binding(6) var out_ids: texture_storage_2d<r32uint, write>;
// The smooth surface's field in pages of 8 x 8 x 8 cells where it varies
// (src/gpu/field_pages.rs), their values as 16-bit floats, two a word
// (then the normals' pages, where over the binding limit: see
// normal_words) (smooth mode; one word otherwise). Buffers, as buffer loads are cheaper
// than 3D texture loads on software Vulkan.
@group(0) @binding(7) var<storage, read> field_words: array<u32>;
// A pool over the storage-buffer binding limit goes on in these,
// `u.field_parts.x` words each (2^field_parts.y).
@group(0) @binding(8) var<storage, read> field_words_1: array<u32>;
@group(0) @binding(9) var<storage, read> field_words_2: array<u32>;
@group(0) @binding(10) var<storage, read> field_words_3: array<u32>;
// The cell marks (a bit a cell), the page entries of each layer and the
// normals' (see FieldPages::table and NormalPages::entries).
@group(0) @binding(11) var<storage, read> page_table: array<u32>;
// The smooth normals' pages, an octahedral code in 16 bits, two a word,
// where they have a buffer of their own (NORMALS_APART; else they follow
// the field's pages in its pool, and this is one word).
@group(0) @binding(12) var<storage, read> normal_words: array<u32>;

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
    return slab_between(vec3<f32>(lo), vec3<f32>(hi));
}

// slab() of a box whose faces need not be planes of the grid.
fn slab_between(lo: vec3<f32>, hi: vec3<f32>) -> Slab {
    let moving = u.step.xyz != vec3<i32>(0);
    let ta = (lo - o) * u.inv_dir.xyz;
    let tb = (hi - o) * u.inv_dir.xyz;
    let near = select(vec3<f32>(-FAR), min(ta, tb), moving);
    let far = select(vec3<f32>(FAR), max(ta, tb), moving);
    // A ray parallel to an axis must lie within that axis' extent.
    let within = moving | ((o >= lo) & (o < hi));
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

// When the plain traversal enters voxel or cell v from another: its last
// crossing of one of v's entry planes (as Ray::entry_time).
fn entry_time(v: vec3<i32>) -> f32 {
    let s = u.step.xyz;
    let t = select(vec3<f32>(-FAR), cross3(v + select(vec3<i32>(0), vec3<i32>(1), s < vec3<i32>(0))), s != vec3<i32>(0));
    return max(t.x, max(t.y, t.z));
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
    // voxel surfaces: the axis of the face the ray entered the voxel by
    axis: u32,
    // smooth surfaces and caps: the outward unit normal (mm space)
    normal: vec3<f32>,
    // on a cut face (lit with the plane's normal)
    cap: bool,
    // smooth surfaces: the layer of the field crossed
    layer: u32,
}

fn visible(label: u32) -> bool {
    // The object buffer has an entry for every stored value (a label, or
    // its code in a coded map: see `labels::Codebook`).
    return label != 0u && (objects[2u * label] & 0x1000000u) != 0u;
}

fn inside_volume(v: vec3<i32>) -> bool {
    return all(v >= vec3<i32>(0)) && all(v < u.dims.xyz);
}

// A volume longer than the 3D texture limit lies in bricks side by side:
// only then is a voxel's texel computed (as Bricks::texel).
override BRICKS: bool = false;

// The texel of voxel v (inside the volume) in the label and normal textures.
fn texel(v: vec3<i32>) -> vec3<i32> {
    if !BRICKS {
        return v;
    }
    let brick = dot(v, u.brick_long.xyz) / u.brick_long.w;
    return v + u.brick_step.xyz * brick;
}

fn label_of(v: vec3<i32>) -> u32 {
    return textureLoad(label_texture, texel(v), 0).r;
}

fn normal_code(v: vec3<i32>) -> vec2<f32> {
    return textureLoad(normal_texture, texel(v), 0).xy;
}

// The label of voxel v, 0 outside the volume.
fn label_at(v: vec3<i32>) -> u32 {
    if !inside_volume(v) {
        return 0u;
    }
    return label_of(v);
}

// Smooth or voxel surfaces: a pipeline constant, so that each mode's
// pipeline holds only its own probe (one pipeline per mode).
override SMOOTH_SURFACE: bool = false;

fn smooth_mode() -> bool {
    return SMOOTH_SURFACE;
}

// Compositing: a pipeline constant too. Without it (every drawn object
// opaque) the first surface ends each ray, so the state that lets a ray go
// on past a surface is never used, and that pipeline leaves it out; the
// image is the same.
override COMPOSITE: bool = false;

// Compositing in smooth mode: the field's layers, a pipeline constant so
// that the loop over them unrolls.
override LAYERS: u32 = 1u;

fn miss() -> Hit {
    return Hit(false, 0u, vec3<i32>(0), 0.0, 0u, vec3<f32>(0.0), false, 0u);
}

// The index of voxel v (in the volume) in x-fastest order.
fn voxel_index(v: vec3<i32>) -> u32 {
    let n = vec3<u32>(u.dims.xyz);
    let w = vec3<u32>(v);
    return w.x + n.x * (w.y + n.y * w.z);
}

// The field's pool is split across bindings (whole-body volumes): only then
// is the binding of a word looked for (lavapipe runs both sides of a
// branch).
override FIELD_SPLIT: bool = false;

// Word w of the pool, in whichever binding holds it: parts of 2^k words,
// so that a shift finds the part (an integer division per load is costly in
// SIMD lanes).
fn field_word(w: u32) -> u32 {
    let per = u.field_parts.x;
    if !FIELD_SPLIT || w < per {
        return field_words[w];
    }
    let part = w >> u.field_parts.y;
    let r = w & (per - 1u);
    if part == 1u {
        return field_words_1[r];
    } else if part == 2u {
        return field_words_2[r];
    }
    return field_words_3[r];
}

const PAGE_SIDE: u32 = 9u;

// The page of cell c (0 to dims per axis; its corners c - 1 and c lie in
// it), as FieldPages::page_of.
fn page_of(c: vec3<i32>) -> u32 {
    let p = vec3<u32>(c) >> vec3<u32>(3u);
    return p.x + u.pages.x * (p.y + u.pages.y * p.z);
}

// The offset of cell c's lowest corner in its page.
fn page_offset(c: vec3<i32>) -> u32 {
    let l = vec3<u32>(c) & vec3<u32>(7u);
    return l.x + PAGE_SIDE * (l.y + PAGE_SIDE * l.z);
}

// The page entry of cell c's page in layer `layer`.
fn page_entry(c: vec3<i32>, layer: u32) -> u32 {
    return page_table[u.table_at.x + layer * u.pages.z + page_of(c)];
}

// The 16 bits at offset `at` of the page of `entry` (as FieldPages::bits;
// pages of one value share one, so this is the same load everywhere).
fn page_bits(entry: u32, at: u32) -> u32 {
    let i = entry + at;
    return half_of(field_word(i >> 1u), i);
}

// Value i's 16 bits in its word (two a word, the even one low).
fn half_of(word: u32, i: u32) -> u32 {
    return (word >> ((i & 1u) * 16u)) & 0xffffu;
}

fn page_value(entry: u32, at: u32) -> f32 {
    return unpack2x16float(page_bits(entry, at)).x;
}

// The field of layer `layer` at voxel v, `outside` beyond the volume.
fn field_at(v: vec3<i32>, layer: u32) -> f32 {
    // A load at a clamped voxel and a select: no branch per corner. Voxel
    // v is the lowest corner of cell v + 1.
    let c = clamp(v, vec3<i32>(0), u.dims.xyz - vec3<i32>(1)) + vec3<i32>(1);
    let value = page_value(page_entry(c, layer), page_offset(c));
    return select(u.surface.y, value, inside_volume(v));
}

fn corner(i: u32) -> vec3<i32> {
    return vec3<i32>(vec3<u32>(i, i >> 1u, i >> 2u) & vec3<u32>(1u));
}

fn eval_cubic(c: vec4<f32>, s: f32) -> f32 {
    return ((c.x * s + c.y) * s + c.z) * s + c.w;
}

// Refines a bracket fa < 0 <= fb of a monotonic piece by false position
// with the Illinois rule (as surface::false_position).
fn false_position(c: vec4<f32>, sa0: f32, fa0: f32, sb0: f32, fb0: f32) -> f32 {
    var sa = sa0;
    var fa = fa0;
    var sb = sb0;
    var fb = fb0;
    var side = 0;
    for (var i = 0; i < 5; i++) {
        let sm = sa - fa * (sb - sa) / (fb - fa);
        let fm = eval_cubic(c, sm);
        if fm >= 0.0 {
            sb = sm;
            fb = fm;
            if side == -1 {
                fa = fa * 0.5;
            }
            side = -1;
        } else {
            sa = sm;
            fa = fm;
            if side == 1 {
                fb = fb * 0.5;
            }
            side = 1;
        }
    }
    return clamp(sa - fa * (sb - sa) / (fb - fa), sa, sb);
}

// The ends of the cubic's monotonic pieces on [0, len] (as
// surface::piece_ends): its turning points there (else len), in order,
// then len.
fn piece_ends(c: vec4<f32>, len: f32) -> vec3<f32> {
    let qa = 3.0 * c.x;
    let qb = 2.0 * c.y;
    let qc = c.z;
    var r0 = len;
    var r1 = len;
    if abs(qa) > 1e-12 {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc > 0.0 {
            let sq = sqrt(disc);
            let p = (-qb - sq) / (2.0 * qa);
            let q = (-qb + sq) / (2.0 * qa);
            r0 = min(p, q);
            r1 = max(p, q);
        }
    } else if abs(qb) > 1e-12 {
        r0 = -qc / qb;
    }
    let b0 = select(len, r0, r0 > 0.0 && r0 < len);
    let b1 = select(len, r1, r1 > 0.0 && r1 < len);
    return vec3<f32>(min(b0, b1), max(b0, b1), len);
}

// The bracket (sa, fa, sb, fb) of the first s in [0, len] where the cubic
// (a3, a2, a1, a0) turns from negative to non-negative, sa = -1 if none (as
// surface::crossing_bracket): the pieces between the turning points are
// monotonic, and the first whose end is not negative holds it.
fn crossing_bracket(c: vec4<f32>, len: f32) -> vec4<f32> {
    if c.w >= 0.0 {
        return vec4<f32>(0.0, c.w, 0.0, c.w);
    }
    // The pieces [0, lo], [lo, hi], [hi, len], unrolled (no local array).
    let e = piece_ends(c, len);
    let f_lo = eval_cubic(c, e.x);
    if f_lo >= 0.0 {
        return vec4<f32>(0.0, c.w, e.x, f_lo);
    }
    let f_hi = eval_cubic(c, e.y);
    if f_hi >= 0.0 {
        return vec4<f32>(e.x, f_lo, e.y, f_hi);
    }
    let f_len = eval_cubic(c, e.z);
    if f_len >= 0.0 {
        return vec4<f32>(e.y, f_hi, e.z, f_len);
    }
    return vec4<f32>(-1.0);
}

// As crossing_bracket, for a ray already inside at s = 0 (as
// surface::reentry_bracket): the first entry after a piece ending negative.
fn reentry_bracket(c: vec4<f32>, len: f32) -> vec4<f32> {
    let e = piece_ends(c, len);
    let f_lo = eval_cubic(c, e.x);
    let f_hi = eval_cubic(c, e.y);
    let f_len = eval_cubic(c, e.z);
    var left = f_lo < 0.0;
    if left && f_hi >= 0.0 {
        return vec4<f32>(e.x, f_lo, e.y, f_hi);
    }
    left = left || f_hi < 0.0;
    if left && f_len >= 0.0 {
        return vec4<f32>(e.y, f_hi, e.z, f_len);
    }
    return vec4<f32>(-1.0);
}

// The crossing in a bracket (as surface::refine).
fn refine(c: vec4<f32>, b: vec4<f32>) -> f32 {
    if b.y >= 0.0 {
        return b.x;
    }
    return false_position(c, b.x, b.y, b.z, b.w);
}

// Whether cell c has corners on both sides of the surface of a layer, from
// its lowest corner's bit in that layer's cell marks (the bits at the start
// of page_table, as FieldPages::marked; made from the lowest bits of the
// field's values, see surface::field::mark_cells); cells on the volume's
// low faces are looked at in full.
fn cell_may_hold_surface(c: vec3<i32>, layer: u32) -> bool {
    let lowest = c - vec3<i32>(1);
    if any(lowest < vec3<i32>(0)) {
        return true;
    }
    let w = vec3<u32>(lowest);
    let word = (w.y + u32(u.dims.y) * w.z) * u.table_at.z + (w.x >> 5u);
    return ((page_table[layer * u.pages.w + word] >> (w.x & 31u)) & 1u) != 0u;
}

// The 8 field values at the corners of cell c (voxels c - 1 to c), corner
// i at offset (i & 1, (i >> 1) & 1, (i >> 2) & 1): corners 0..3 in lo,
// 4..7 in hi.
struct Corners {
    lo: vec4<f32>,
    hi: vec4<f32>,
}

fn cell_corners(c: vec3<i32>, layer: u32) -> Corners {
    let base = c - vec3<i32>(1);
    if all(base >= vec3<i32>(0)) && all(c < u.dims.xyz) {
        // Inside the volume: one page, offsets from one corner, no clamps.
        let e = page_entry(c, layer);
        let i = page_offset(c);
        let sy = PAGE_SIDE;
        let sz = PAGE_SIDE * PAGE_SIDE;
        return Corners(
            vec4<f32>(page_value(e, i), page_value(e, i + 1u), page_value(e, i + sy), page_value(e, i + sy + 1u)),
            vec4<f32>(
                page_value(e, i + sz),
                page_value(e, i + sz + 1u),
                page_value(e, i + sz + sy),
                page_value(e, i + sz + sy + 1u),
            ),
        );
    }
    return Corners(
        vec4<f32>(
            field_at(base, layer),
            field_at(base + vec3<i32>(1, 0, 0), layer),
            field_at(base + vec3<i32>(0, 1, 0), layer),
            field_at(base + vec3<i32>(1, 1, 0), layer),
        ),
        vec4<f32>(
            field_at(base + vec3<i32>(0, 0, 1), layer),
            field_at(base + vec3<i32>(1, 0, 1), layer),
            field_at(base + vec3<i32>(0, 1, 1), layer),
            field_at(base + vec3<i32>(1, 1, 1), layer),
        ),
    );
}

// Coefficients of phi = k0 + k1 x + k2 y + k3 z + k4 xy + k5 xz + k6 yz +
// k7 xyz on the unit cell (as surface::Cell::new): k0..k3 in lo, k4..k7 in
// hi.
fn cell_coefficients(q: Corners) -> Corners {
    let c0 = q.lo.x;
    let c1 = q.lo.y;
    let c2 = q.lo.z;
    let c3 = q.lo.w;
    let c4 = q.hi.x;
    let c5 = q.hi.y;
    let c6 = q.hi.z;
    let c7 = q.hi.w;
    return Corners(
        vec4<f32>(c0, c1 - c0, c2 - c0, c4 - c0),
        vec4<f32>(
            c3 - c1 - c2 + c0,
            c5 - c1 - c4 + c0,
            c6 - c2 - c4 + c0,
            c7 - c3 - c5 - c6 + c1 + c2 + c4 - c0,
        ),
    );
}

// The field along the ray e + d s in the cell (as surface::Cell::cubic):
// (a3, a2, a1, a0).
fn cell_cubic(k: Corners, e: vec3<f32>, d: vec3<f32>) -> vec4<f32> {
    let k0 = k.lo.x;
    let k1 = k.lo.y;
    let k2 = k.lo.z;
    let k3 = k.lo.w;
    let k4 = k.hi.x;
    let k5 = k.hi.y;
    let k6 = k.hi.z;
    let k7 = k.hi.w;
    let x = e.x;
    let y = e.y;
    let z = e.z;
    let a0 = k0 + k1 * x + k2 * y + k3 * z + k4 * x * y + k5 * x * z + k6 * y * z + k7 * x * y * z;
    let a1 = k1 * d.x
        + k2 * d.y
        + k3 * d.z
        + k4 * (x * d.y + y * d.x)
        + k5 * (x * d.z + z * d.x)
        + k6 * (y * d.z + z * d.y)
        + k7 * (x * y * d.z + x * z * d.y + y * z * d.x);
    let a2 = k4 * d.x * d.y + k5 * d.x * d.z + k6 * d.y * d.z + k7 * (x * d.y * d.z + y * d.x * d.z + z * d.x * d.y);
    let a3 = k7 * d.x * d.y * d.z;
    return vec4<f32>(a3, a2, a1, a0);
}

// Gradient of the field at p in the cell (as surface::Cell::gradient).
fn cell_gradient(k: Corners, p: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        k.lo.y + k.hi.x * p.y + k.hi.y * p.z + k.hi.w * p.y * p.z,
        k.lo.z + k.hi.x * p.x + k.hi.z * p.z + k.hi.w * p.x * p.z,
        k.lo.w + k.hi.y * p.x + k.hi.z * p.y + k.hi.w * p.x * p.y,
    );
}

// What the visible corners of a cell give at the hit: the nearest of them
// and the sum of their weighted normals, each turned towards the viewer.
struct Blend {
    best: u32,
    best_w: f32,
    sum: vec3<f32>,
}

// Smooth mode: the entry of cell c's page of normals (as
// NormalPages::entries; pages without normals share one of zeros).
fn normal_entry(c: vec3<i32>) -> u32 {
    return page_table[u.table_at.y + page_of(c)];
}

// Whether the smooth normals have a buffer of their own (else they follow
// the field's pages in its pool): a pipeline constant.
override NORMALS_APART: bool = true;

// The 16 bits at offset `at` of the normals' page of `entry`.
fn normal_bits(entry: u32, at: u32) -> u32 {
    if !NORMALS_APART {
        return page_bits(entry, at);
    }
    let i = entry + at;
    return half_of(normal_words[i >> 1u], i);
}

// The octahedral code at offset `at` of the normals' page of `entry`, as
// the voxel normal texture's rg8snorm reads it (as normals::decode_octahedral).
fn normal_at(entry: u32, at: u32) -> vec2<f32> {
    let bits = i32(normal_bits(entry, at));
    let code = vec2<f32>(vec2<i32>(extractBits(bits, 0u, 8u), extractBits(bits, 8u, 8u)));
    return max(code / 127.0, vec2<f32>(-1.0));
}

fn blend_corner(b: Blend, entry: u32, at: u32, i: u32, value: f32, p: vec3<f32>) -> Blend {
    if value <= 0.0 {
        return b;
    }
    let wv = select(vec3<f32>(1.0) - p, p, corner(i) == vec3<i32>(1));
    let w = wv.x * wv.y * wv.z;
    var r = b;
    if w > b.best_w {
        r.best = i;
        r.best_w = w;
    }
    let code = normal_at(entry, at);
    if any(code != vec2<f32>(0.0)) {
        let n = decode_normal(code);
        r.sum = r.sum + n * (w * sgn(dot(n, u.to_viewer.xyz)));
    }
    return r;
}

// Smooth mode: where the ray enters cell c at t, in cell coordinates.
fn cell_entry(c: vec3<i32>, t: f32) -> vec3<f32> {
    return o + u.dir.xyz * t - vec3<f32>(c);
}

// Smooth mode, once the march found the cell c of the first crossing (as
// trace::cell_hit): the crossing refined, the label of the nearest visible
// corner (the largest trilinear weight among the corners inside) and the
// normal (as trace::cell_normal): the visible corners' normals,
// interpolated, each turned towards the viewer; the field's gradient where
// no corner has one. Done once per ray, after the march, so that SIMD lanes
// share it.
fn cell_hit(c: vec3<i32>, t: f32, q: Corners, cubic: vec4<f32>, bracket: vec4<f32>) -> Hit {
    let s = refine(cubic, bracket);
    let d = u.dir.xyz;
    let p = clamp(cell_entry(c, t) + d * s, vec3<f32>(0.0), vec3<f32>(1.0));
    var b = Blend(0u, -1.0, vec3<f32>(0.0));
    let e = normal_entry(c);
    let i = page_offset(c);
    let sy = PAGE_SIDE;
    let sz = PAGE_SIDE * PAGE_SIDE;
    b = blend_corner(b, e, i, 0u, q.lo.x, p);
    b = blend_corner(b, e, i + 1u, 1u, q.lo.y, p);
    b = blend_corner(b, e, i + sy, 2u, q.lo.z, p);
    b = blend_corner(b, e, i + sy + 1u, 3u, q.lo.w, p);
    b = blend_corner(b, e, i + sz, 4u, q.hi.x, p);
    b = blend_corner(b, e, i + sz + 1u, 5u, q.hi.y, p);
    b = blend_corner(b, e, i + sz + sy, 6u, q.hi.z, p);
    b = blend_corner(b, e, i + sz + sy + 1u, 7u, q.hi.w, p);
    let voxel = c - vec3<i32>(1) + corner(b.best);
    let label = label_at(voxel);
    var normal = u.to_viewer.xyz;
    if dot(b.sum, b.sum) > 1e-12 {
        normal = normalize(b.sum);
    } else {
        let spacing = vec3<f32>(u.surface.z, u.surface.w, u.spacing_z.x);
        let grad = cell_gradient(cell_coefficients(q), p) / spacing;
        if dot(grad, grad) > 0.0 {
            normal = -normalize(grad);
        }
    }
    return Hit(true, label, voxel, t + s, 0u, normal, false, 0u);
}

// A ray on its way through the scene, from one surface to the next (as
// trace::March).
struct March {
    // the grid's size (voxels, or cells)
    n: vec3<i32>,
    // the voxel or cell the ray is in, entered at t through a face of axis
    v: vec3<i32>,
    t: f32,
    axis: u32,
    tmax: vec3<f32>,
    // where the march ends: the visible objects' box or the cuts
    t_end: f32,
    // where the cuts end the ray (FAR without cuts)
    t_cut_end: f32,
    // where the ray enters through a cut face (-1 if not), its normal
    cap_t: f32,
    cap_normal: vec3<f32>,
    // the last block found to hold a visible object
    occupied: vec3<i32>,
    steps_left: u32,
    // voxel mode: the label of the voxel the ray was in before
    prev_label: u32,
    // smooth mode: the layers the ray is inside, one bit each; after
    // passing a surface mid-cell, its layer (else -1)
    inside: u32,
    entered: i32,
}


// Frames with cuts: a pipeline constant, as a software implementation runs
// the cuts' code on every pixel, cut or not.
override CUTS: bool = false;

// The part of the ray the cuts keep (as cuts::kept_interval).
struct Kept {
    hit: bool,
    t0: f32,
    t1: f32,
    normal: vec3<f32>,
}

fn kept_interval() -> Kept {
    var k = Kept(true, 0.0, FAR, vec3<f32>(0.0));
    for (var a = 0u; a < 3u; a++) {
        if u.step[a] == 0 {
            if o[a] < u.cut_lo[a] || o[a] >= u.cut_hi[a] {
                k.hit = false;
            }
            continue;
        }
        let ta = (u.cut_lo[a] - o[a]) * u.inv_dir[a];
        let tb = (u.cut_hi[a] - o[a]) * u.inv_dir[a];
        let up = u.step[a] > 0;
        let near = select(tb, ta, up);
        let far = select(ta, tb, up);
        if near > k.t0 {
            k.t0 = near;
            k.normal = vec3<f32>(vec3<u32>(0u, 1u, 2u) == vec3<u32>(a));
        }
        k.t1 = min(k.t1, far);
    }
    for (var i = 0u; i < u.n_planes.x; i++) {
        let w = u.planes[i].xyz;
        let wd = dot(w, u.dir.xyz);
        let rhs = u.planes[i].w - dot(w, o);
        if abs(wd) < 1e-12 {
            if rhs < 0.0 {
                k.hit = false;
            }
            continue;
        }
        let t = rhs / wd;
        if wd > 0.0 {
            k.t1 = min(k.t1, t);
        } else if t > k.t0 {
            k.t0 = t;
            k.normal = u.plane_normals[i].xyz;
        }
    }
    k.hit = k.hit && k.t0 <= k.t1;
    return k;
}

// The ray's entry into the volume, the cuts and (with skipping) the visible
// objects' box (as trace::March::start); false if it meets none of them.
fn start_march(m: ptr<function, March>) -> bool {
    // The grid: voxels, or cells between voxel centres (shifted by half a
    // voxel, one more per axis).
    var n = u.dims.xyz;
    if smooth_mode() {
        o = o + vec3<f32>(0.5);
        n = n + vec3<i32>(1);
    }
    let s = u.step.xyz;
    let box = slab(vec3<i32>(0), n);
    if !box.hit {
        return false;
    }
    var v = clamp(vec3<i32>(floor(o + u.dir.xyz * box.t0)), vec3<i32>(0), n - vec3<i32>(1));
    if box.t0 > 0.0 {
        let entry_face = select(n - vec3<i32>(1), vec3<i32>(0), s > vec3<i32>(0));
        v = select(v, entry_face, vec3<u32>(0u, 1u, 2u) == vec3<u32>(box.axis));
    }
    var t = box.t0;
    var axis = box.axis;
    var cap_t = -1.0;
    var cap_normal = vec3<f32>(0.0);
    var t_cut_end = FAR;
    if CUTS {
        let kept = kept_interval();
        if !kept.hit {
            return false;
        }
        t_cut_end = kept.t1;
        if kept.t0 > t {
            // Into the voxel or cell just past the cut face.
            v = advance(v, kept.t0, 3u, 0);
            t = kept.t0;
            cap_t = kept.t0;
            cap_normal = kept.normal;
            axis = u32(u.step.w);
        }
    }
    var t_end = t_cut_end;
    if u.image.z != 0u {
        let lo = u.march_box[0].xyz;
        let hi = u.march_box[1].xyz;
        let vb = slab_between(lo, hi);
        if !vb.hit {
            return false;
        }
        t_end = min(t_end, vb.t1);
        let k = select(u.box_hi[vb.axis], u.box_lo[vb.axis], s[vb.axis] > 0);
        if vb.t0 > t && f32(k) != select(hi[vb.axis], lo[vb.axis], s[vb.axis] > 0) {
            // Through a face of the shell, on no plane of the grid: into the
            // cell the plain march is in there, at the time it entered it.
            v = advance(v, vb.t0, 3u, 0);
            t = max(t, entry_time(v));
        } else if vb.t0 > t {
            v = advance(v, vb.t0, vb.axis, k);
            t = vb.t0;
            axis = vb.axis;
        }
    }
    // Through a cut face the ray may start inside an object, where blocks
    // without surface are jumped: it looks at its first block.
    var occupied = vec3<i32>(-1);
    if cap_t == t {
        occupied = v >> vec3<u32>(u.blocks.x);
    }
    *m = March(n, v, t, axis, next_cross(v), t_end, t_cut_end, cap_t, cap_normal, occupied,
        u32(n.x + n.y + n.z) + 8u, 0u, 0u, -1);
    return true;
}

// The axis of the next plane the ray crosses (ties to the lower axis), as
// a mask.
fn next_axis_mask(m: ptr<function, March>) -> vec3<bool> {
    let ax = m.tmax.x <= m.tmax.y && m.tmax.x <= m.tmax.z;
    let ay = !ax && m.tmax.y <= m.tmax.z;
    return vec3<bool>(ax, ay, !ax && !ay);
}

// Moves on across the next plane (as trace::March::step).
fn step_on(m: ptr<function, March>, mask: vec3<bool>) {
    m.t = select(select(m.tmax.z, m.tmax.y, mask.y), m.tmax.x, mask.x);
    m.axis = select(select(2u, 1u, mask.y), 0u, mask.x);
    m.v = m.v + select(vec3<i32>(0), u.step.xyz, mask);
    m.tmax = select(m.tmax, next_cross(m.v), mask);
    if COMPOSITE {
        m.entered = -1;
    }
}

// The layers whose surface the march should look for in the cell it is in,
// one bit each (smooth mode): those whose surface may cross it (their
// marks), or every layer where the ray came in through a cut face, as it
// may start inside any (as trace::March::probe_layers). A ray that passed a
// surface in this cell is marked there still. The opaque objects' layer 0
// lies inside every translucent layer, which holds them too: a ray not
// inside them all cannot cross into it, and its marks are not read (with
// probe_cell's straight code, a translucent frame about 15 % faster).
// Where the thin-plate floor lifts layer 0's field over another layer's
// (never across zero), its surface may lie a fraction of a voxel outside
// that one's, and the ray meets that one first there.
fn probe_layers(m: ptr<function, March>) -> u32 {
    let layers = select(1u, LAYERS, COMPOSITE);
    if m.t == m.cap_t {
        return (1u << layers) - 1u;
    }
    var marked = 0u;
    for (var k = 1u; k < layers; k++) {
        marked |= select(0u, 1u << k, cell_may_hold_surface(m.v, k));
    }
    let translucent = ((1u << layers) - 1u) & ~1u;
    if (m.inside & translucent) == translucent {
        marked |= select(0u, 1u, cell_may_hold_surface(m.v, 0u));
    }
    return marked;
}

// Whether the ray has left the grid or gone past the march's end (as
// trace::March::ended).
fn march_ended(m: ptr<function, March>) -> bool {
    return any(m.v < vec3<i32>(0)) || any(m.v >= m.n) || m.t > m.t_end;
}

// Marches on, jumping empty blocks, to the next voxel or cell worth a
// probe (as trace::March::next_candidate): in voxel mode, where the ray
// enters a visible object from anything else (the probe itself, one load;
// its label in `found`); in smooth mode, a cell with `probe_layers` (those
// layers in `found`). False
// where the ray leaves the march first. Kept apart from the smooth probe so
// that the SIMD lanes of a group run that costly probe together: a software
// implementation runs a branch whenever any lane takes it.
fn next_candidate(m: ptr<function, March>, found: ptr<function, u32>) -> bool {
    let skip = u.image.z != 0u;
    let shift = u.blocks.x;
    while m.steps_left > 0u {
        m.steps_left -= 1u;
        if march_ended(m) {
            return false;
        }
        if skip && (!COMPOSITE || m.entered < 0) {
            let block = m.v >> vec3<u32>(shift);
            if any(block != m.occupied) {
                let bi = u.blocks.w + u32(block.x) + u.blocks.y * (u32(block.y) + u.blocks.z * u32(block.z));
                let d = (jump_cubes[bi >> 2u] >> ((bi & 3u) * 8u)) & 255u;
                if d == 0u {
                    m.occupied = block;
                } else {
                    // Jumped blocks hold no visible voxel (voxel mode), or
                    // no surface (smooth mode): the ray is in the same
                    // layers after them as before. Compositing in voxel
                    // mode jumps the insides of objects too: the ray is in
                    // the label it jumped from.
                    if COMPOSITE && !smooth_mode() {
                        let jumped_from = label_of(m.v);
                        m.prev_label = select(0u, jumped_from, visible(jumped_from));
                    }
                    let e = cube_exit(m.v, shift, i32(d) - 1);
                    m.v = advance(m.v, e.t, e.axis, e.k);
                    m.t = e.t;
                    m.axis = e.axis;
                    m.tmax = next_cross(m.v);
                    // The voxel or cell it lands in is looked at in the
                    // same round: one round fewer a jump.
                    if march_ended(m) {
                        return false;
                    }
                }
            }
        }
        // What to stop at (as trace::probe_voxel and
        // trace::March::probe_layers).
        if smooth_mode() {
            let layers = probe_layers(m);
            if layers != 0u {
                *found = layers;
                return true;
            }
        } else {
            let l = label_of(m.v);
            if visible(l) && (!COMPOSITE || l != m.prev_label) {
                *found = l;
                return true;
            }
            if COMPOSITE {
                m.prev_label = l;
            }
        }
        step_on(m, next_axis_mask(m));
    }
    return false;
}

// What the smooth probe of a cell found: the first crossing into a layer
// there (the nearest, if several), with what completing the hit needs.
struct Crossing {
    found: bool,
    layer: u32,
    corners: Corners,
    cubic: vec4<f32>,
    bracket: vec4<f32>,
}

// Whether the crossing in bracket b of cubic c comes before the one in
// b_old of c_old (as trace::nearer): refined only where the brackets
// overlap (rare).
fn nearer(c: vec4<f32>, b: vec4<f32>, c_old: vec4<f32>, b_old: vec4<f32>) -> bool {
    if b.z < b_old.x {
        return true;
    }
    if b.x >= b_old.z {
        return false;
    }
    return refine(c, b) < refine(c_old, b_old);
}

// The probe of layer k of the cell the ray is in, from the ray's place to
// len further (as trace::find_crossing): a crossing nearer than x's goes
// in x; `inside_after` gets whether the ray is inside the layer at the
// cell's exit, t_next.
fn probe_layer(m: ptr<function, March>, k: u32, len: f32, t_next: f32, x: ptr<function, Crossing>,
    inside_after: ptr<function, u32>) {
    let q = cell_corners(m.v, k);
    if !any(max(q.lo, q.hi) >= vec4<f32>(0.0)) {
        return;
    }
    let cb = cell_cubic(cell_coefficients(q), cell_entry(m.v, m.t), u.dir.xyz);
    // Inside the layer where the probe starts (as trace::March::inside_rule).
    var inside = COMPOSITE && (m.inside & (1u << k)) != 0u;
    if COMPOSITE && m.entered >= 0 {
        inside = u32(m.entered) == k || (u32(m.entered) != k && cb.w >= 0.0);
    }
    var br: vec4<f32>;
    if inside {
        br = reentry_bracket(cb, len);
    } else {
        br = crossing_bracket(cb, len);
    }
    // Which layers the ray is in where it leaves the cell matters only when
    // it may go on past a surface.
    if COMPOSITE && eval_cubic(cb, max(t_next - m.t, 0.0)) >= 0.0 {
        *inside_after |= 1u << k;
    }
    // Several layers crossing in one cell (rare): the nearest.
    if br.x >= 0.0 && (!x.found || nearer(cb, br, x.cubic, x.bracket)) {
        *x = Crossing(true, k, q, cb, br);
    }
}

// Smooth mode: the first crossing into one of `layers` (bits) in the cell
// the ray is in (as trace::March::probe_cell); updates which layers the ray
// is inside where it leaves the cell. Compositing looks at the layers one by
// one, in order: each lane's first marked layer together, then a second
// where a lane has one (rare), in straight code, as a loop over them made
// the translucent frame about 15 % slower (its state in memory, not in
// registers); only with more than two layers a loop for the rest.
fn probe_cell(m: ptr<function, March>, layers: u32, mask: vec3<bool>) -> Crossing {
    let t_next = select(select(m.tmax.z, m.tmax.y, mask.y), m.tmax.x, mask.x);
    let len = max(min(t_next, m.t_cut_end) - m.t, 0.0);
    var x = Crossing(false, 0u, Corners(vec4<f32>(0.0), vec4<f32>(0.0)), vec4<f32>(0.0), vec4<f32>(0.0));
    // A layer whose surface cannot cross the cell leaves the ray as it was.
    var inside_after = m.inside & ~layers;
    if COMPOSITE {
        probe_layer(m, firstTrailingBit(layers), len, t_next, &x, &inside_after);
        var todo = layers & (layers - 1u);
        if todo != 0u {
            probe_layer(m, firstTrailingBit(todo), len, t_next, &x, &inside_after);
            todo &= todo - 1u;
        }
        if LAYERS > 2u {
            while todo != 0u {
                let k = firstTrailingBit(todo);
                todo &= todo - 1u;
                probe_layer(m, k, len, t_next, &x, &inside_after);
            }
        }
        m.inside = inside_after;
    } else {
        probe_layer(m, 0u, len, t_next, &x, &inside_after);
    }
    return x;
}

// The hit at the ray's voxel or cell, once a probe found it: of `label`
// (voxel mode), or at crossing x (smooth mode); a cap on a cut face.
fn surface_hit(m: ptr<function, March>, label: u32, x: Crossing) -> Hit {
    var hit = Hit(true, label, m.v, m.t, m.axis, vec3<f32>(0.0), false, 0u);
    if smooth_mode() {
        hit = cell_hit(m.v, m.t, x.corners, x.cubic, x.bracket);
        hit.layer = x.layer;
    }
    if hit.t == m.cap_t {
        hit.cap = true;
        hit.normal = m.cap_normal;
    }
    return hit;
}

// Marches on to the next surface (as trace::March::next_surface): where the
// ray enters a visible object from anything else (voxel mode), or crosses
// into a layer of the field (smooth mode); a cut face inside an object is
// one too. The probes only detect; the hit is completed after the march,
// so that the lanes of a group do that together.
fn next_surface(m: ptr<function, March>) -> Hit {
    // voxel mode: the label found; smooth mode: the layers to probe
    var found = 0u;
    var x: Crossing;
    loop {
        if !next_candidate(m, &found) {
            return miss();
        }
        if !smooth_mode() {
            break;
        }
        // The cell's exit: where the probe ends, and where the march goes
        // on if it finds nothing.
        let mask = next_axis_mask(m);
        x = probe_cell(m, found, mask);
        if x.found {
            break;
        }
        step_on(m, mask);
    }
    return surface_hit(m, found, x);
}

// After a translucent surface: on past it (as trace::March::pass).
fn pass_surface(m: ptr<function, March>, hit: Hit) {
    if smooth_mode() {
        // The same cell again, from the hit on.
        m.t = hit.t;
        m.inside |= 1u << hit.layer;
        m.entered = i32(hit.layer);
    } else {
        // On to the next voxel, out of the hit one.
        m.prev_label = hit.label;
        step_on(m, next_axis_mask(m));
    }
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

// A preview, with no normals yet: voxels lit by their entry faces (a
// pipeline constant, as trace's face_lit).
override FACE_LIT: bool = false;

// cos(theta) of a voxel hit (as trace::voxel_cos), two-sided.
fn voxel_cos(hit: Hit) -> f32 {
    if FACE_LIT {
        return face_cos(hit);
    }
    let normal = decode_normal(normal_code(hit.voxel));
    return thin_cos(hit, abs(dot(normal, u.to_viewer.xyz)), hit.axis);
}

// cos(theta) of a voxel hit lit by the face the ray entered it by (as
// trace::face_cos).
fn face_cos(hit: Hit) -> f32 {
    return abs(u.to_viewer[hit.axis]);
}

// A voxel one voxel thin along axis is lit at least like that face (as
// trace::thin_cos).
fn thin_cos(hit: Hit, cos_theta: f32, axis: u32) -> f32 {
    let along = vec3<i32>(vec3<u32>(0u, 1u, 2u) == vec3<u32>(axis));
    let thin = label_at(hit.voxel - along) != hit.label && label_at(hit.voxel + along) != hit.label;
    if thin {
        return max(cos_theta, abs(u.to_viewer[axis]));
    }
    return cos_theta;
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

// Phong with a headlight and depth shading of a hit, in 0..1 (as
// trace::shade_linear).
fn shade(hit: Hit) -> vec3<f32> {
    let word = objects[2u * hit.label];
    let color = vec3<f32>(f32(word & 255u), f32((word >> 8u) & 255u), f32((word >> 16u) & 255u)) / 255.0;
    var cos_theta: f32;
    if hit.cap {
        // A cap is flat: lit with the cut plane's normal alone.
        cos_theta = abs(dot(hit.normal, u.to_viewer.xyz));
    } else if smooth_mode() {
        cos_theta = thin_cos(hit, abs(dot(hit.normal, u.to_viewer.xyz)), u32(u.step.w));
    } else {
        cos_theta = voxel_cos(hit);
    }
    let light = phong(cos_theta, hit.t * u.depth.x);
    return clamp(color * light, vec3<f32>(0.0), vec3<f32>(1.0));
}

// Compositing stops once this much is covered (as trace::OPAQUE_ENOUGH).
const OPAQUE_ENOUGH: f32 = 0.99;

// Whether frames write the id image: a pipeline constant, as a software
// implementation pays for every store (a voxel frame 4-8 % more), and most
// frames are only looked at.
override IDS: bool = true;

fn store_id(px: vec2<i32>, label: u32) {
    if IDS {
        textureStore(out_ids, px, vec4<u32>(label, 0u, 0u, 0u));
    }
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
    // Every surface the ray crosses, front to back, each adding its shaded
    // colour by the "over" rule, until an opaque one or until enough is
    // covered (as trace::render_ray).
    let px = vec2<i32>(pixel);
    var m: March;
    if !COMPOSITE {
        // Opaque: the first surface is the pixel.
        if start_march(&m) {
            let hit = next_surface(&m);
            if hit.found {
                textureStore(out_color, px, vec4<f32>(shade(hit), 1.0));
                store_id(px, hit.label);
                return;
            }
        }
        textureStore(out_color, px, vec4<f32>(0.0));
        store_id(px, 0u);
        return;
    }
    var color = vec3<f32>(0.0);
    var alpha = 0.0;
    var first = 0u;
    if start_march(&m) {
        loop {
            let hit = next_surface(&m);
            if !hit.found {
                break;
            }
            if first == 0u {
                first = hit.label;
            }
            let opacity = bitcast<f32>(objects[2u * hit.label + 1u]);
            color = color + (1.0 - alpha) * opacity * shade(hit);
            alpha = alpha + (1.0 - alpha) * opacity;
            if opacity >= 1.0 || alpha >= OPAQUE_ENOUGH {
                break;
            }
            pass_surface(&m, hit);
        }
    }
    textureStore(out_color, px, vec4<f32>(color, alpha));
    store_id(px, first);
}
