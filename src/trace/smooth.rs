//! Smooth mode's probe of a cell: the trilinear field along the ray and
//! where it crosses into a layer (`find_crossing`, in the shader's
//! `march.wgsl`), and the hit made of that crossing, with its label and
//! blended normal (`cell_hit`, the shader's `cell_hit.wgsl`).

use super::ray::Ray;
use super::{Hit, TraceData};
use crate::normals::{decode_octahedral, sign};
use crate::surface::{crossing_bracket, reentry_bracket, refine, Cell, SurfaceField};
use crate::view::ViewGeometry;
use glam::Vec3;

/// What [`find_crossing`] found in a cell for one layer.
pub(super) struct Crossing {
    corners: [f32; 8],
    cell: Cell,
    pub(super) cubic: [f32; 4],
    /// The bracket of the crossing into the layer, if the ray crosses.
    pub(super) bracket: Option<[f32; 4]>,
}

/// Whether crossing `x` comes before `old` in their cell (both have a
/// bracket): refined only where the brackets overlap (rare).
pub(super) fn nearer(x: &Crossing, old: &Crossing) -> bool {
    let (b, b_old) = (x.bracket.expect("a crossing"), old.bracket.expect("a crossing"));
    if b[2] < b_old[0] {
        return true;
    }
    if b[0] >= b_old[2] {
        return false;
    }
    refine(&x.cubic, &b) < refine(&old.cubic, &b_old)
}

/// Smooth mode: where the ray enters cell `c` at `t`, in cell coordinates.
#[inline]
fn cell_entry(ray: &Ray, c: [i32; 3], t: f32) -> [f32; 3] {
    std::array::from_fn(|a| ray.o[a] + ray.g.dir[a] * t - c[a] as f32)
}

/// Smooth mode: the trilinear field of `layer` in cell `c` (corners:
/// voxels `c - 1` to `c`) along the ray from `t` for `len`, and where it
/// turns non-negative: from the start, or, for a ray `inside` the layer
/// there (`None`: if the field is not negative there), after it has left.
/// `None` if no corner is inside the layer.
pub(super) fn find_crossing(
    ray: &Ray,
    c: [i32; 3],
    t: f32,
    len: f32,
    field: &SurfaceField,
    layer: usize,
    inside: Option<bool>,
) -> Option<Crossing> {
    let g = ray.g;
    let corners: [f32; 8] =
        std::array::from_fn(|i| field.at(g.dims, [0, 1, 2].map(|a| c[a] - 1 + ((i >> a) & 1) as i32), layer));
    if corners.iter().all(|&x| x < 0.0) {
        return None;
    }
    let cell = Cell::new(&corners);
    let cubic = cell.cubic(cell_entry(ray, c, t), g.dir.to_array());
    let bracket =
        if inside.unwrap_or(cubic[3] >= 0.0) { reentry_bracket(&cubic, len) } else { crossing_bracket(&cubic, len) };
    Some(Crossing { corners, cell, cubic, bracket })
}

/// Smooth mode, the crossing into `layer` found in cell `c`: refined, with
/// the label of the nearest corner inside the layer and the normal of
/// [`cell_normal`]. (The shader does this once per surface, after the
/// march, so that SIMD lanes share it.)
pub(super) fn cell_hit(ray: &Ray, c: [i32; 3], t: f32, x: &Crossing, layer: usize, data: &TraceData) -> Hit {
    let g = ray.g;
    let bracket = x.bracket.expect("a crossing has a bracket");
    let s = refine(&x.cubic, &bracket);
    let entry = cell_entry(ray, c, t);
    let p: [f32; 3] = std::array::from_fn(|a| (entry[a] + g.dir[a] * s).clamp(0.0, 1.0));
    // The nearest corner inside: the largest trilinear weight among them
    // (there is one, or the field would be negative).
    let mut best = (0usize, -1.0f32);
    for (i, &value) in x.corners.iter().enumerate() {
        let w: f32 = (0..3).map(|a| if (i >> a) & 1 == 1 { p[a] } else { 1.0 - p[a] }).product();
        if value > 0.0 && w > best.1 {
            best = (i, w);
        }
    }
    let voxel = [0, 1, 2].map(|a| c[a] - 1 + ((best.0 >> a) & 1) as i32);
    let label = data.label_at(voxel);
    let normal = cell_normal(g, c, &x.corners, &x.cell, p, data);
    Hit { label, voxel, t: t + s, axis: 0, normal: Some(normal), cap: false, layer: Some(layer) }
}

/// The smooth surface's normal at `p` in cell `c`: the per-voxel normals of
/// the visible corners, interpolated trilinearly (each turned towards the
/// viewer first, as lighting is two-sided), so that it turns continuously
/// from cell to cell; the field's gradient where no corner has one.
fn cell_normal(g: &ViewGeometry, c: [i32; 3], corners: &[f32; 8], cell: &Cell, p: [f32; 3], data: &TraceData) -> Vec3 {
    let mut sum = Vec3::ZERO;
    // None held (a scene that gave them to the GPU, the viewer's refined
    // whole-body field) reads as zeros: traced only to pick, which needs
    // none.
    let normals = &data.field.expect("smooth mode").normals;
    for (i, &value) in corners.iter().enumerate() {
        if value <= 0.0 {
            continue;
        }
        let code = normals.get(data.index([0, 1, 2].map(|a| c[a] - 1 + ((i >> a) & 1) as i32)));
        if code == [0, 0] {
            continue; // not a border voxel
        }
        let n = decode_octahedral(code);
        let w: f32 = (0..3).map(|a| if (i >> a) & 1 == 1 { p[a] } else { 1.0 - p[a] }).product();
        sum += n * (w * sign(n.dot(g.to_viewer)));
    }
    if sum.length_squared() > 1e-12 {
        return sum.normalize();
    }
    // Outward: against the gradient (the field grows inwards), in mm.
    let grad = Vec3::from(cell.gradient(p)) / g.spacing;
    if grad.length_squared() > 0.0 {
        -grad.normalize()
    } else {
        g.to_viewer
    }
}
