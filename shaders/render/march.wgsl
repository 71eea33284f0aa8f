// The march from surface to surface (as trace::March, with
// cuts::kept_interval and trace::smooth's find_crossing): its start, its
// steps and jumps, and its probes of voxels and cells.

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
        if vb.t0 > t {
            // Through a face of the shell on no plane of the grid, into the
            // cell the plain march is in there, at the time it entered it;
            // else onto the face's plane. One advance for both, as a
            // software implementation runs the code of both branches.
            let on_grid = f32(k) == select(hi[vb.axis], lo[vb.axis], s[vb.axis] > 0);
            v = advance(v, vb.t0, select(3u, vb.axis, on_grid), k);
            t = select(max(t, entry_time(v)), vb.t0, on_grid);
            axis = select(axis, vb.axis, on_grid);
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
// layers in `found`). False where the ray leaves the march first. Kept
// apart from the smooth probe so that the SIMD lanes of a group run that
// costly probe together: a software implementation runs the code of every
// branch in a loop at each of its rounds, taken by a lane or not.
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
            // `occupied` keeps a ray that came in through a cut face from
            // jumping its first block; without cuts the test is left out,
            // as a software implementation runs the code it guards anyway.
            if !CUTS || any(block != m.occupied) {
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
        // What to stop at (as trace::march::probe_voxel and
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
// b_old of c_old (as trace::smooth::nearer): refined only where the brackets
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
// len further (as trace::smooth::find_crossing): a crossing nearer than x's goes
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
