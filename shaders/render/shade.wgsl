// Shading a hit (as trace::shade): the normal's cosine for each kind of
// hit, and Phong with depth shading.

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

// cos(theta) of a voxel hit (as trace::shade::voxel_cos), two-sided.
fn voxel_cos(hit: Hit) -> f32 {
    if FACE_LIT {
        return face_cos(hit);
    }
    let normal = decode_normal(normal_code(hit.voxel));
    return thin_cos(hit, abs(dot(normal, u.to_viewer.xyz)), hit.axis);
}

// cos(theta) of a voxel hit lit by the face the ray entered it by (as
// trace::shade::face_cos).
fn face_cos(hit: Hit) -> f32 {
    return abs(u.to_viewer[hit.axis]);
}

// A voxel one voxel thin along axis is lit at least like that face (as
// trace::shade::thin_cos).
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
