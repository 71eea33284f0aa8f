// The ray's geometry in the grid (as trace::ray): crossing times, slabs,
// where a plane crossing lands the plain traversal, and the exits of empty
// cubes of blocks.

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
