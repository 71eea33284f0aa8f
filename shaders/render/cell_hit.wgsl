// Smooth mode: a crossing made a hit (as trace::smooth's cell_hit and
// cell_normal): the nearest corner inside and the normals of the visible
// corners, blended.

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
// trace::smooth::cell_hit): the crossing refined, the label of the nearest
// visible corner (the largest trilinear weight among the corners inside)
// and the normal (as trace::smooth::cell_normal): the visible corners' normals,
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
