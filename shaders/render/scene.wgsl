// What the march reads of the scene (as trace::Hit and trace::TraceData):
// the objects' visibility, the label and normal textures, whole or in
// bricks; the hit it reports; and the pipeline constants of the mode.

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
