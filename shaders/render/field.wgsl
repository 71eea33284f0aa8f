// The smooth surface's field (as surface::FieldPages and surface::Cell):
// its pages and cell marks, a cell's corners, and the cubic along the ray
// through a cell, bracketed and refined.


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

// Cells on the volume's faces take the corner-by-corner path below. The
// page's apron holds those corners too, and one path with a select for the
// corners beyond the volume gives the same values, but it made lavapipe's
// smooth frame 18 % slower.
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
