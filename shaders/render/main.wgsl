// The entry point: one invocation a pixel, compositing the surfaces its
// ray crosses (as trace::render_ray).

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
