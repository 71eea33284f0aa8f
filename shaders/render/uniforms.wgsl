// Surface rendering of a label volume: one invocation per pixel.
//
// The shader is the files of shaders/render/ in the order that
// src/gpu/shader.rs lists (this one first), each mirroring a part of the
// CPU reference (src/trace/), function for function.
//
// The same algorithm as src/trace/, operation for operation: box
// intersection, the cuts' interval (src/cuts.rs), exact traversal
// (Amanatides and Woo) from surface to surface with exact jumps over empty
// blocks, Phong with a headlight and depth shading of each, composited
// front to back by opacity. Crossing times are always computed as
// (k - o) * inv_dir so that jumps land where the plain traversal would.
// One march serves both surface modes: it walks voxels and probes each for
// a visible label other than the one it comes from (voxel mode), or walks
// the trilinear cells between voxel centres and probes each for a zero
// crossing into a layer of the field (smooth mode; see src/surface/,
// whose Cell, crossing_bracket, reentry_bracket and refine are mirrored
// here). Costly work is kept out of the loops that lanes leave at
// different steps, so that the SIMD lanes of a group do it together (a
// software implementation such as lavapipe runs the code of every branch,
// masked, whether a lane takes it or not: a branch that no lane ever took,
// added to the march's loop, made the voxel frame 1.5-1.8 times as long):
// the march stops at cells that the marks say may hold a surface, and probes
// them after its loop; the probe only detects, and the hit is completed
// once, after the march. Where the ray enters through a cut face inside an
// object, the hit is a cap.
//
// This file: the frame's uniforms and the bindings.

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
