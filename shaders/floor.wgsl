// The floor of a frame's cost: a dispatch over the same pixels as the
// renderer's (the whole image, 8 x 8 workgroups) that writes every pixel of
// the colour storage texture, and of the id one where frames write ids
// too, and traces nothing. `surfcast bench` times it beside the real frames
// (`floor_ms`).

struct FloorUniforms {
    // x: width, y: height.
    image: vec4<u32>,
}

@group(0) @binding(0) var<uniform> u: FloorUniforms;
@group(0) @binding(1) var out_color: texture_storage_2d<rgba8unorm, write>;
@group(0) @binding(2) var out_ids: texture_storage_2d<r32uint, write>;

// As the renderer's IDS.
override IDS: bool = true;

@compute @workgroup_size(8, 8)
fn floor_pass(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= u.image.x || gid.y >= u.image.y {
        return;
    }
    let p = vec2<i32>(gid.xy);
    // A value of its own in every pixel, so a test can tell it was written.
    textureStore(out_color, p, vec4<f32>(f32(gid.x & 255u) / 255.0, f32(gid.y & 255u) / 255.0, 0.0, 1.0));
    if IDS {
        textureStore(out_ids, p, vec4<u32>(gid.x + gid.y * u.image.x, 0u, 0u, 0u));
    }
}
