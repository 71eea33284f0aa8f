//! Surface modes and the smooth surface's field.
//!
//! `Voxel` draws each object as its exact voxel surface (SPEC.md). `Smooth`
//! draws the zero level of a scalar field `phi` sampled at voxel centres and
//! interpolated trilinearly, so the surface passes between voxel centres and
//! its normal (the field's gradient) turns continuously:
//! - from a label map, `phi` is the mask of the visible objects filtered by a
//!   Gaussian whose width is set in millimetres (never under
//!   [`MIN_SIGMA_VOXELS`] along an axis, so thick slices lose their
//!   terraces), minus one half (Hadwiger et al. 2003's filtered mask);
//! - from a scan thresholded with `--threshold`, `phi` is the intensity's
//!   signed distance to the nearest threshold between a visible and a
//!   hidden label, so the surface is the iso-surface of the trilinearly
//!   interpolated scan at that threshold (what marching cubes gives).
//!
//! Either way `phi` is then clamped so that it is positive exactly at the
//! voxels of visible objects and negative elsewhere. That constraint is what
//! keeps one-voxel plates and vessels, which a filter alone would dissolve,
//! and it keeps skipping exact: a trilinear cell with no visible corner has
//! no positive value, so only cells next to a visible voxel can hold the
//! surface. Hidden objects are outside (the field is rebuilt when
//! visibility changes), and touching visible objects share one field, so
//! their common boundary has no gap or seam. Outside the volume `phi` is
//! [`SurfaceField::outside`], which closes objects cut by the volume's faces.
//!
//! Translucent objects need surfaces of their own, inside other objects
//! too (the bone under translucent skin), so the field has layers
//! ([`layer_plan`]): layer 0 for the opaque objects together, as above, and
//! one for each translucent object (up to [`MAX_LAYERS`]; further ones
//! share the last layer), taken together with the opaque objects. A ray
//! stops at an opaque object and never goes on inside one, so a
//! translucent object needs no surface where it touches an opaque one (the
//! skin on the bone): the ray meets layer 0's there. That spares the march
//! a second band of cells to probe, and the translucent object's outer
//! surface is the one it has when opaque. With every object opaque there
//! is one layer and the field is the one described above.
//!
//! The field is stored as 16-bit floats, the GPU's `r16float` texture: the
//! CPU reference reads the same values. The lowest mantissa bit of each
//! marks whether the cell above the voxel may hold the surface
//! ([`SurfaceField::mark_cells`]), which lets the shader pass most cells
//! with one load.

use crate::labels::LabelVolume;
use crate::volume::Slab;
use half::f16;
use rayon::prelude::*;

/// How objects are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SurfaceMode {
    /// The exact voxel surface of SPEC.md.
    Voxel,
    /// The sub-voxel surface of the interpolated field.
    #[default]
    Smooth,
}

impl std::str::FromStr for SurfaceMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "voxel" => Ok(SurfaceMode::Voxel),
            "smooth" => Ok(SurfaceMode::Smooth),
            _ => Err(format!("unknown surface mode {s:?} (smooth or voxel)")),
        }
    }
}

impl std::fmt::Display for SurfaceMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SurfaceMode::Voxel => "voxel",
            SurfaceMode::Smooth => "smooth",
        })
    }
}

/// Default Gaussian width (standard deviation, mm) of the smooth surface.
pub const DEFAULT_SMOOTH_MM: f32 = 1.0;
/// The least smoothing along an axis, in voxels of that axis: enough for the
/// steps between thick slices to blend.
pub const MIN_SIGMA_VOXELS: f32 = 0.75;
/// The constraint's margin: visible voxels get at least this, others at
/// most minus this (in units of the filtered mask).
const MASK_MARGIN: f32 = 1.0 / 64.0;

/// The least distance, in voxels, from a visible voxel's centre to the
/// surface towards a 6-neighbour outside (label maps): a one-voxel plate
/// stays half a voxel thick.
const THIN_REACH: f32 = 0.25;
/// The normals' filter is this much wider than the surface's.
const NORMAL_SIGMA_FACTOR: f32 = 2.0;

/// The surface mode and its parameter, as chosen by the user.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceOptions {
    pub mode: SurfaceMode,
    /// Gaussian width (mm) for label maps.
    pub smooth_mm: f32,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        Self { mode: SurfaceMode::Smooth, smooth_mm: DEFAULT_SMOOTH_MM }
    }
}

impl SurfaceOptions {
    pub fn voxel() -> Self {
        Self { mode: SurfaceMode::Voxel, ..Self::default() }
    }
}

/// The most layers of the field (see the module doc).
pub const MAX_LAYERS: usize = 4;
/// The layer of a label that is not drawn.
pub const NO_LAYER: u8 = u8::MAX;

/// Per label, the layer of the field its surface is in ([`NO_LAYER`] if
/// not drawn), and the number of layers: 0 for the opaque objects, then one
/// per translucent object in label order, the last shared by any beyond.
pub fn layer_plan(drawn: &[bool], opacity: &[f32]) -> (Vec<u8>, usize) {
    let mut layer_of = vec![NO_LAYER; drawn.len()];
    let mut layers = 1;
    for l in 1..drawn.len() {
        if !drawn[l] {
            continue;
        }
        layer_of[l] = if opacity[l] >= 1.0 {
            0
        } else if layers < MAX_LAYERS {
            layers += 1;
            (layers - 1) as u8
        } else {
            (MAX_LAYERS - 1) as u8
        };
    }
    (layer_of, layers)
}

/// The field of every layer: `build` makes one layer's field from the
/// labels it holds (a translucent layer holds the opaque objects too: see
/// the module doc). Normals are each voxel's own layer's.
pub fn layered_field(
    lv: &LabelVolume,
    layer_of: &[u8],
    layers: usize,
    build: impl Fn(&[bool]) -> SurfaceField,
) -> SurfaceField {
    let holds = |k: usize, l: u8| l as usize == k || (k > 0 && l == 0);
    let members = |k: usize| -> Vec<bool> { layer_of.iter().map(|&l| holds(k, l)).collect() };
    if layers == 1 {
        return build(&members(0));
    }
    let fields: Vec<SurfaceField> = (0..layers).map(|k| build(&members(k))).collect();
    let n = lv.labels.len();
    let normals = lv
        .labels
        .par_iter()
        .enumerate()
        .map(|(i, &l)| match layer_of.get(l as usize) {
            Some(&k) if (k as usize) < layers => fields[k as usize].normals[i],
            _ => [0, 0],
        })
        .collect();
    let outside = fields.iter().map(|f| f.outside).fold(f32::MIN, f32::max);
    let mut values = Vec::with_capacity(n * layers);
    for f in &fields {
        values.extend_from_slice(&f.values);
    }
    let inside: Vec<Vec<bool>> = (0..layers)
        .map(|k| lv.labels.par_iter().map(|&l| layer_of.get(l as usize).is_some_and(|&m| holds(k, m))).collect())
        .collect();
    let mut field = SurfaceField { values, layers, outside, normals };
    field.mark_cells(&inside.iter().map(|m| m.as_slice()).collect::<Vec<_>>(), lv.dims.as_array());
    field
}

/// The field of the smooth surface, per voxel (x fastest), layer after
/// layer.
#[derive(Clone, Debug)]
pub struct SurfaceField {
    pub values: Vec<f16>,
    /// How many layers `values` holds.
    pub layers: usize,
    /// The value read outside the volume (negative: nothing is there).
    pub outside: f32,
    /// The field's outward normal (octahedral, as `normals`) at every
    /// visible voxel that is a corner of a cell the surface may cross (one
    /// with a voxel outside in its 3 x 3 x 3 neighbourhood); zero elsewhere.
    /// In smooth mode these replace the per-voxel normals.
    pub normals: Vec<[i8; 2]>,
}

impl SurfaceField {
    /// The field of `layer` at voxel `v`, or `outside` beyond the volume.
    #[inline]
    pub fn at(&self, dims: [i32; 3], v: [i32; 3], layer: usize) -> f32 {
        if (0..3).any(|a| v[a] < 0 || v[a] >= dims[a]) {
            return self.outside;
        }
        let n = dims[0] as usize * dims[1] as usize * dims[2] as usize;
        let i = v[0] as usize + dims[0] as usize * (v[1] as usize + dims[1] as usize * v[2] as usize);
        self.values[layer * n + i].to_f32()
    }
}

/// Standard deviation of the label-map filter along each axis, in voxels.
pub fn sigma_voxels(smooth_mm: f32, spacing: [f32; 3]) -> [f32; 3] {
    let mm = if smooth_mm.is_finite() { smooth_mm.max(0.0) } else { DEFAULT_SMOOTH_MM };
    spacing.map(|s| (mm / s).max(MIN_SIGMA_VOXELS))
}

/// The field of the visible objects of a label map: the Gaussian-filtered
/// visible mask minus one half, constrained to the mask's sign.
pub fn label_field(lv: &LabelVolume, visible: &[bool], spacing: [f32; 3], smooth_mm: f32) -> SurfaceField {
    let is_visible = |l: u16| l != 0 && visible.get(l as usize).copied().unwrap_or(false);
    let dims = lv.dims.as_array();
    let inside: Vec<bool> = lv.labels.par_iter().map(|&l| is_visible(l)).collect();
    let mask = |inside: bool| inside as u32 as f32;
    let sigma = sigma_voxels(smooth_mm, spacing);
    let [nx, ny, nz] = dims;
    let plane = nx * ny;
    // Zeroed by the system as first touched (mask_values writes them all).
    let mut values: Vec<f16> = bytemuck::zeroed_vec(inside.len());
    let mut normals = vec![[0i8; 2]; inside.len()];
    let mut scratch = BlurScratch::default();
    let (mut blurred, mut wide) = (Slab::default(), Slab::default());
    // A slab of slices at a time: the filtered masks of a whole-body volume
    // would be 8 bytes a voxel. Each slab's filters cover one slice more on
    // either side, which the values and gradients read.
    let slab = (SLAB_VOXELS / plane.max(1)).max(16).min(nz.max(1));
    for z0 in (0..nz).step_by(slab) {
        let z1 = (z0 + slab).min(nz);
        let near = z0.saturating_sub(1)..(z1 + 1).min(nz);
        blur_planes(&inside, mask, dims, sigma, near.clone(), &mut scratch, &mut blurred);
        mask_values(&mut values[z0 * plane..z1 * plane], z0, &inside, &blurred, dims);
        // Normals from a wider filter, free of the constraint (which pins the
        // surface to voxel centres here and there); across structures one
        // voxel thin, where it says little, from the surface's own filter.
        blur_planes(&inside, mask, dims, sigma.map(|s| s * NORMAL_SIGMA_FACTOR), near, &mut scratch, &mut wide);
        band_normals(&inside, dims, (z0, &mut normals[z0 * plane..z1 * plane]), |v| {
            // One voxel thin along an axis: both neighbours along it are out.
            let is_in = |a: usize, step: i32| {
                let mut q = v;
                q[a] += step;
                (0..3).all(|b| q[b] >= 0 && (q[b] as usize) < dims[b])
                    && inside[q[0] as usize + nx * (q[1] as usize + ny * q[2] as usize)]
            };
            let thin = (0..3).any(|a| !is_in(a, -1) && !is_in(a, 1));
            let field = if thin { &blurred } else { &wide };
            ridge_gradient(&|q| field.sample(dims, q, 0.0) - 0.5, v, spacing).0
        });
    }
    let mut field = SurfaceField { values, layers: 1, outside: -0.5, normals };
    field.mark_cells(&[&inside], dims);
    field
}

/// Voxels the slabs of [`label_field`] hold, at most.
const SLAB_VOXELS: usize = 8 << 20;

/// The field's values on the slices from `z0` on (`out`): the filtered
/// mask minus one half, constrained to the mask's sign.
fn mask_values(out: &mut [f16], z0: usize, inside: &[bool], blurred: &Slab, dims: [usize; 3]) {
    let [nx, ny, _] = dims;
    let n = dims.map(|d| d as i64);
    out.par_chunks_mut((nx * ny).max(1)).enumerate().for_each(|(dz, plane)| {
        let z = z0 + dz;
        for (j, out) in plane.iter_mut().enumerate() {
            let i = j + nx * ny * z;
            let mut value = blurred.at(i) - 0.5;
            if inside[i] {
                // Keep the surface at least THIN_REACH of a voxel out from
                // the centre towards each 6-neighbour outside, so that thin
                // plates and vessels keep some thickness.
                let v = [(j % nx) as i64, (j / nx) as i64, z as i64];
                for a in 0..3 {
                    for step in [-1i64, 1] {
                        let mut q = v;
                        q[a] += step;
                        let outside_value = if q[a] < 0 || q[a] >= n[a] {
                            -0.5
                        } else {
                            let j = q[0] as usize + nx * (q[1] as usize + ny * q[2] as usize);
                            if inside[j] {
                                continue;
                            }
                            blurred.at(j) - 0.5
                        };
                        value = value.max(-outside_value * THIN_REACH / (1.0 - THIN_REACH));
                    }
                }
            }
            *out = f16::from_f32(constrain(value, inside[i], MASK_MARGIN));
        }
    });
}

/// The normals of the band voxels on the slices from `out.0` on (`out.1`):
/// minus `gradient` at each, encoded. The band: the visible voxels with a
/// voxel outside (or the volume's edge) in their 3 x 3 x 3 neighbourhood,
/// the corners of the cells the surface may cross; the others stay zero.
fn band_normals(
    inside: &[bool],
    dims: [usize; 3],
    out: (usize, &mut [[i8; 2]]),
    gradient: impl Fn([i32; 3]) -> glam::Vec3 + Sync,
) {
    let (nx, ny) = (dims[0], dims[1]);
    box_any(
        inside,
        dims,
        -1..=1,
        |&b| !b,
        true,
        out,
        |i, out_near, normal| {
            if inside[i] && out_near {
                *normal = encode_outward(gradient([(i % nx) as i32, ((i / nx) % ny) as i32, (i / (nx * ny)) as i32]));
            }
        },
    );
}

/// The octahedral code of minus `grad` (the field grows inwards), or zero.
fn encode_outward(grad: glam::Vec3) -> [i8; 2] {
    if grad.length_squared() > 0.0 {
        crate::normals::encode_octahedral(-grad.normalize())
    } else {
        [0, 0]
    }
}

/// The gradient (per mm) of `f` at `v` by central differences, except that
/// across a structure one voxel thin along an axis (the field falls on
/// both sides) the central difference, which vanishes there, is replaced
/// by the steeper side, as lighting is two-sided. Says whether any axis was
/// thin.
fn ridge_gradient(f: &impl Fn([i32; 3]) -> f32, v: [i32; 3], spacing: [f32; 3]) -> (glam::Vec3, bool) {
    let centre = f(v);
    let mut thin = false;
    let mut g = [0f32; 3];
    for a in 0..3 {
        let (mut lo, mut hi) = (v, v);
        lo[a] -= 1;
        hi[a] += 1;
        let (below, above) = (centre - f(lo), f(hi) - centre);
        let d = if below > 0.0 && above < 0.0 {
            thin = true;
            if below >= -above {
                below
            } else {
                above
            }
        } else {
            0.5 * (below + above)
        };
        g[a] = d / spacing[a];
    }
    (glam::Vec3::from(g), thin)
}

/// For each voxel `i` of the slices from `out.0` on, whether `pick` holds
/// for any voxel of `src` in the box of `offsets` along every axis (beyond
/// the volume: `edge`), given to `set` with the voxel's element of `out.1`. Slice by slice in parallel, each
/// row the OR of the rows of the box's (y, z) offsets, then a window along
/// x, so that it vectorises and needs no volume-sized temporaries.
fn box_any<T: Send>(
    src: &[bool],
    dims: [usize; 3],
    offsets: std::ops::RangeInclusive<i64>,
    pick: impl Fn(&bool) -> bool + Sync,
    edge: bool,
    out: (usize, &mut [T]),
    set: impl Fn(usize, bool, &mut T) + Sync,
) {
    let [nx, ny, nz] = dims.map(|n| n as i64);
    let (lo, hi) = (*offsets.start(), *offsets.end());
    let plane = (nx * ny).max(1) as usize;
    let (z0, out) = out;
    out.par_chunks_mut(plane).enumerate().for_each(|(dz, out_plane)| {
        let z = (z0 + dz) as i64;
        let mut rows_any = vec![false; nx as usize];
        for y in 0..ny {
            rows_any.fill(false);
            for dz in lo..=hi {
                for dy in lo..=hi {
                    let (yy, zz) = (y + dy, z + dz);
                    if yy < 0 || zz < 0 || yy >= ny || zz >= nz {
                        if edge {
                            rows_any.fill(true);
                        }
                        continue;
                    }
                    let at = (nx * (yy + ny * zz)) as usize;
                    rows_any.iter_mut().zip(&src[at..at + nx as usize]).for_each(|(a, b)| *a |= pick(b));
                }
            }
            for x in 0..nx {
                let near = (lo..=hi).any(|dx| {
                    let xx = x + dx;
                    if xx < 0 || xx >= nx {
                        edge
                    } else {
                        rows_any[xx as usize]
                    }
                });
                let j = (x + nx * y) as usize;
                set(j + plane * z as usize, near, &mut out_plane[j]);
            }
        }
    });
}

/// The buffers [`blur_planes`] works in, kept from slab to slab: each
/// fresh buffer costs a page fault every 4 KiB.
#[derive(Default)]
struct BlurScratch {
    x: Vec<f32>,
    y: Vec<f32>,
}

/// A separable Gaussian of `sigma` voxels per axis of `src` (read as
/// `value`; outside the volume counts as zero), on the slices `planes`,
/// into `out`: the x and y passes run on the slices the z pass's window
/// reaches. The buffers are reused from slab to slab as they are (each pass
/// writes all it reads): fresh ones cost page faults and zeroing that took
/// a quarter of the field's time on whole-body volumes.
fn blur_planes<T: Copy + Sync>(
    src: &[T],
    value: impl Fn(T) -> f32 + Sync,
    dims: [usize; 3],
    sigma: [f32; 3],
    planes: std::ops::Range<usize>,
    scratch: &mut BlurScratch,
    out: &mut Slab,
) {
    let [nx, ny, nz] = dims;
    let plane = nx * ny;
    let kernel_z = gaussian_kernel(sigma[2]);
    let rz = kernel_z.len() / 2;
    let read = planes.start.saturating_sub(rz)..(planes.end + rz).min(nz);
    let len = read.len() * plane;
    for buffer in [&mut scratch.x, &mut scratch.y] {
        buffer.resize(len, 0.0);
    }
    gaussian_pass_x(&src[read.start * plane..read.end * plane], &value, nx, &gaussian_kernel(sigma[0]), &mut scratch.x);
    gaussian_pass_y(&scratch.x, [nx, ny], &gaussian_kernel(sigma[1]), &mut scratch.y);
    out.values.resize(planes.len() * plane, 0.0);
    out.base = planes.start * plane;
    gaussian_pass_z(&scratch.y, read.start, dims, &kernel_z, (planes.start, &mut out.values));
}

/// The field of visible objects made by thresholds (label k for
/// intensities in `[T_k, T_k+1)`): the intensity's signed distance to the
/// nearest threshold that separates a visible label from a hidden one,
/// positive inside. Where that threshold is the only one near, the zero
/// level is exactly the iso-surface of the interpolated intensity.
///
/// Normals come from the same field filtered by the label maps' normal
/// filter, as a scan's gradient is noisy from voxel to voxel.
pub fn intensity_field(
    lv: &LabelVolume,
    intensity: &[f32],
    thresholds: &[f64],
    visible: &[bool],
    spacing: [f32; 3],
    smooth_mm: f32,
) -> SurfaceField {
    let is_visible = |l: usize| l != 0 && visible.get(l).copied().unwrap_or(false);
    // Thresholds where visibility changes between label k - 1 and label k.
    let edges: Vec<f32> = (1..=thresholds.len())
        .filter(|&k| is_visible(k) != is_visible(k - 1))
        .map(|k| thresholds[k - 1] as f32)
        .collect();
    let lowest = intensity.par_iter().cloned().reduce(|| f32::INFINITY, f32::min);
    let distance = |v: f32| edges.iter().map(|&e| (v - e).abs()).fold(f32::INFINITY, f32::min);
    // Small against any intensity step, yet a normal 16-bit float.
    let margin = 1e-3f32;
    let signed = |v: f32, inside: bool| {
        let d = distance(v);
        let d = if d.is_finite() { d } else { 1.0 };
        constrain(if inside { d } else { -d }, inside, margin)
    };
    let exact: Vec<f32> =
        intensity.par_iter().zip(lv.labels.par_iter()).map(|(&v, &l)| signed(v, is_visible(l as usize))).collect();
    let values: Vec<f16> = exact.par_iter().map(|&v| f16::from_f32(v)).collect();
    // Outside the volume reads as the darkest intensity would.
    let outside = if lowest.is_finite() { signed(lowest, false) } else { -1.0 };
    let dims = lv.dims.as_array();
    let inside: Vec<bool> = values.par_iter().map(|v| v.to_f32() > 0.0).collect();
    let sigma = sigma_voxels(smooth_mm, spacing).map(|s| s * NORMAL_SIGMA_FACTOR);
    let mut filtered = Slab::default();
    blur_planes(&exact, |v| v, dims, sigma, 0..dims[2], &mut BlurScratch::default(), &mut filtered);
    let exact = Slab { values: exact, base: 0 };
    let mut normals = vec![[0i8; 2]; inside.len()];
    band_normals(&inside, dims, (0, &mut normals), |v| {
        let (grad, thin) = ridge_gradient(&|q| filtered.sample(dims, q, outside), v, spacing);
        // Across structures the filter thins out, the field's own.
        if thin {
            ridge_gradient(&|q| exact.sample(dims, q, outside), v, spacing).0
        } else {
            grad
        }
    });
    let mut field = SurfaceField { values, layers: 1, outside, normals };
    field.mark_cells(&[&inside], dims);
    field
}

impl SurfaceField {
    /// Whether the surface may cross cell `c` (0..=n per axis, corners
    /// voxels `c - 1` to `c`), from the mark of its lowest corner; cells on
    /// the volume's low faces, whose lowest corner is outside, may (as the
    /// shader's `cell_may_hold_surface` says).
    pub fn marked(&self, dims: [usize; 3], c: [usize; 3]) -> bool {
        (0..self.layers).any(|k| self.marked_in(dims, c, k))
    }

    /// Whether the surface of `layer` may cross cell `c` (as [`marked`]).
    ///
    /// [`marked`]: SurfaceField::marked
    #[inline]
    pub fn marked_in(&self, dims: [usize; 3], c: [usize; 3], layer: usize) -> bool {
        let n = dims[0] * dims[1] * dims[2];
        if c.contains(&0) {
            // Its corners below are outside (negative): the surface may
            // cross it where a corner inside the volume is inside the layer.
            let lo = c.map(|v| v.saturating_sub(1));
            let hi = [0, 1, 2].map(|a| c[a].min(dims[a] - 1));
            return (lo[2]..=hi[2]).any(|z| {
                (lo[1]..=hi[1]).any(|y| {
                    (lo[0]..=hi[0]).any(|x| self.values[layer * n + x + dims[0] * (y + dims[1] * z)].to_f32() > 0.0)
                })
            });
        }
        let v = [0, 1, 2].map(|a| (c[a] - 1).min(dims[a] - 1));
        self.values[layer * n + v[0] + dims[0] * (v[1] + dims[1] * v[2])].to_bits() & 1 == 1
    }

    /// Per block of cells (`1 << shift` cells a side, `blocks` per axis, x
    /// fastest): whether one of its cells is [`marked`]. Interior cells
    /// read the marks of their lowest corner directly.
    ///
    /// [`marked`]: SurfaceField::marked
    pub fn marked_blocks(&self, dims: [usize; 3], shift: u32, blocks: [usize; 3]) -> Vec<bool> {
        let n = dims[0] * dims[1] * dims[2];
        let b = 1usize << shift;
        let [bx, by, _] = blocks;
        let mut out = vec![false; blocks.iter().product()];
        out.par_chunks_mut(bx).enumerate().for_each(|(row, holds)| {
            let (block_y, block_z) = (row % by, row / by);
            for (block_x, hold) in holds.iter_mut().enumerate() {
                let lo = [block_x * b, block_y * b, block_z * b];
                let hi = [0, 1, 2].map(|a| (lo[a] + b).min(dims[a] + 1));
                *hold = (lo[2]..hi[2]).any(|z| {
                    (lo[1]..hi[1]).any(|y| {
                        (lo[0]..hi[0]).any(|x| {
                            if x == 0 || y == 0 || z == 0 {
                                return self.marked(dims, [x, y, z]);
                            }
                            let i = x - 1 + dims[0] * (y - 1 + dims[1] * (z - 1));
                            (0..self.layers).any(|k| self.values[k * n + i].to_bits() & 1 == 1)
                        })
                    })
                });
            }
        });
        out
    }

    /// Sets the lowest mantissa bit of each value of layer k to whether
    /// the cell whose lowest corner is this voxel (the voxel and its seven
    /// neighbours above) has corners on both sides of the layer's surface
    /// (`layers[k]`: the voxels inside layer k; beyond the volume is
    /// outside): only there can its trilinear field cross zero. The march
    /// reads one value a layer to pass any other cell, empty or deep
    /// inside an object, and the jump cubes skip blocks of them. The values
    /// are at least 1e-3 from zero, normal 16-bit floats whose sign the bit
    /// cannot change.
    fn mark_cells(&mut self, layers: &[&[bool]], dims: [usize; 3]) {
        let n = dims[0] * dims[1] * dims[2];
        for (k, inside) in layers.iter().enumerate() {
            let values = &mut self.values[k * n..(k + 1) * n];
            // Two passes over the cell's corners: one finds an inside
            // corner, the other an outside one.
            box_any(
                inside,
                dims,
                0..=1,
                |&b| b,
                false,
                (0, &mut *values),
                |_, any_in, v| {
                    *v = f16::from_bits((v.to_bits() & !1) | any_in as u16);
                },
            );
            box_any(
                inside,
                dims,
                0..=1,
                |&b| !b,
                true,
                (0, values),
                |_, any_out, v| {
                    *v = f16::from_bits(v.to_bits() & !(!any_out as u16));
                },
            );
        }
    }
}

/// `value` pushed to the side of zero that `inside` says, by `margin` at
/// least, and kept in the range of a 16-bit float.
#[inline]
fn constrain(value: f32, inside: bool, margin: f32) -> f32 {
    let v = value.clamp(-60000.0, 60000.0);
    if inside {
        v.max(margin)
    } else {
        v.min(-margin)
    }
}

/// A normalised Gaussian of standard deviation `sigma` (voxels), three
/// sigmas to either side.
fn gaussian_kernel(sigma: f32) -> Vec<f32> {
    let r = (3.0 * sigma).ceil().max(1.0) as i32;
    let w: Vec<f32> = (-r..=r).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f32 = w.iter().sum();
    w.into_iter().map(|x| x / sum).collect()
}

/// The filter along x, row by row, into `out`; outside the volume counts as
/// zero. Tap by tap across the row, so that it vectorises; each output sums
/// its taps in the same order as a window would.
fn gaussian_pass_x<T: Copy + Sync>(
    src: &[T],
    value: &(impl Fn(T) -> f32 + Sync),
    nx: usize,
    kernel: &[f32],
    out: &mut [f32],
) {
    let r = (kernel.len() / 2) as i64;
    out.par_chunks_mut(nx).zip(src.par_chunks(nx)).for_each(|(o, row)| {
        o.fill(0.0);
        if row.iter().all(|&v| value(v) == 0.0) {
            return; // most rows of a label map's mask are empty
        }
        for (k, &w) in kernel.iter().enumerate() {
            let d = k as i64 - r;
            let (lo, hi) = ((-d).max(0) as usize, (nx as i64 - d).clamp(0, nx as i64) as usize);
            if lo >= hi {
                continue;
            }
            let from = &row[(lo as i64 + d) as usize..(hi as i64 + d) as usize];
            o[lo..hi].iter_mut().zip(from).for_each(|(a, &b)| *a += w * value(b));
        }
    });
}

/// The filter along y, slice by slice, from `src` into `out` (slices of
/// `dims` voxels); outside the volume counts as zero.
fn gaussian_pass_y(src: &[f32], dims: [usize; 2], kernel: &[f32], out: &mut [f32]) {
    let [nx, ny] = dims;
    let r = (kernel.len() / 2) as i64;
    let plane = nx * ny;
    out.par_chunks_mut(plane).zip(src.par_chunks(plane)).for_each(|(o, p)| {
        // Written before it is read: a fresh page read first maps the zero
        // page, and the write after it costs a copy and a TLB flush on
        // every core.
        o.fill(0.0);
        // Rows (along x) holding anything: the others add nothing.
        let busy: Vec<bool> = p.chunks(nx).map(|row| row.iter().any(|&v| v != 0.0)).collect();
        for y in 0..ny as i64 {
            let orow = &mut o[y as usize * nx..(y as usize + 1) * nx];
            for (k, &w) in kernel.iter().enumerate() {
                let yy = y + k as i64 - r;
                if yy >= 0 && yy < ny as i64 && busy[yy as usize] {
                    let srow = &p[yy as usize * nx..(yy as usize + 1) * nx];
                    orow.iter_mut().zip(srow).for_each(|(a, &b)| *a += w * b);
                }
            }
        }
    });
}

/// The filter along z into the slices from `out.0` on (`out.1`), from the
/// slices of `src` from `src_z0` on (all that the window reaches); outside
/// the volume counts as zero.
fn gaussian_pass_z(src: &[f32], src_z0: usize, dims: [usize; 3], kernel: &[f32], out: (usize, &mut [f32])) {
    let [nx, ny, nz] = dims;
    let r = (kernel.len() / 2) as i64;
    let (out_z0, out) = out;
    // Rows (along x) holding anything: the others add nothing.
    let busy: Vec<bool> = src.par_chunks(nx).map(|row| row.iter().any(|&v| v != 0.0)).collect();
    out.par_chunks_mut(nx).enumerate().for_each(|(row, o)| {
        let (y, z) = (row % ny, out_z0 + row / ny);
        o.fill(0.0);
        for (k, &w) in kernel.iter().enumerate() {
            let zz = z as i64 + k as i64 - r;
            if zz >= 0 && zz < nz as i64 {
                let src_row = y + ny * (zz as usize - src_z0);
                if busy[src_row] {
                    let at = nx * src_row;
                    o.iter_mut().zip(&src[at..at + nx]).for_each(|(a, &b)| *a += w * b);
                }
            }
        }
    });
}

/// The 8 field values at the corners of a trilinear cell, corner `i` at
/// offset `(i & 1, (i >> 1) & 1, (i >> 2) & 1)`, and the cell maths the
/// smooth traversal needs; `shaders/render.wgsl` has the same functions.
#[derive(Clone, Copy, Debug)]
pub struct Cell {
    /// Coefficients of `phi(x, y, z) = k0 + k1 x + k2 y + k3 z + k4 xy +
    /// k5 xz + k6 yz + k7 xyz` on the unit cell.
    k: [f32; 8],
}

impl Cell {
    pub fn new(c: &[f32; 8]) -> Self {
        let k = [
            c[0],
            c[1] - c[0],
            c[2] - c[0],
            c[4] - c[0],
            c[3] - c[1] - c[2] + c[0],
            c[5] - c[1] - c[4] + c[0],
            c[6] - c[2] - c[4] + c[0],
            c[7] - c[3] - c[5] - c[6] + c[1] + c[2] + c[4] - c[0],
        ];
        Self { k }
    }

    /// The field along the ray `p + d * s` as cubic coefficients
    /// `[a3, a2, a1, a0]` in `s`.
    pub fn cubic(&self, p: [f32; 3], d: [f32; 3]) -> [f32; 4] {
        let k = &self.k;
        let [x, y, z] = p;
        let [dx, dy, dz] = d;
        let a0 = k[0] + k[1] * x + k[2] * y + k[3] * z + k[4] * x * y + k[5] * x * z + k[6] * y * z + k[7] * x * y * z;
        let a1 = k[1] * dx
            + k[2] * dy
            + k[3] * dz
            + k[4] * (x * dy + y * dx)
            + k[5] * (x * dz + z * dx)
            + k[6] * (y * dz + z * dy)
            + k[7] * (x * y * dz + x * z * dy + y * z * dx);
        let a2 = k[4] * dx * dy + k[5] * dx * dz + k[6] * dy * dz + k[7] * (x * dy * dz + y * dx * dz + z * dx * dy);
        let a3 = k[7] * dx * dy * dz;
        [a3, a2, a1, a0]
    }

    /// Gradient of the field at `p` (cell units).
    pub fn gradient(&self, p: [f32; 3]) -> [f32; 3] {
        let k = &self.k;
        let [x, y, z] = p;
        [
            k[1] + k[4] * y + k[5] * z + k[7] * y * z,
            k[2] + k[4] * x + k[6] * z + k[7] * x * z,
            k[3] + k[5] * x + k[6] * y + k[7] * x * y,
        ]
    }
}

#[inline]
fn eval_cubic(c: &[f32; 4], s: f32) -> f32 {
    ((c[0] * s + c[1]) * s + c[2]) * s + c[3]
}

/// The first `s` in `[0, len]` where the cubic `c` turns from negative to
/// non-negative, if any: [`crossing_bracket`], then [`refine`].
pub fn first_crossing(c: &[f32; 4], len: f32) -> Option<f32> {
    crossing_bracket(c, len).map(|b| refine(c, &b))
}

/// A bracket `[sa, fa, sb, fb]` of the first `s` in `[0, len]` where the
/// cubic `c` (`[a3, a2, a1, a0]`) turns from negative to non-negative: split
/// at the cubic's turning points so that each piece is monotonic, and take
/// the first piece whose end is not negative.
pub fn crossing_bracket(c: &[f32; 4], len: f32) -> Option<[f32; 4]> {
    if c[3] >= 0.0 {
        return Some([0.0, c[3], 0.0, c[3]]);
    }
    let (mut sa, mut fa) = (0.0f32, c[3]);
    for sb in piece_ends(c, len) {
        let fb = eval_cubic(c, sb);
        if fb >= 0.0 {
            return Some([sa, fa, sb, fb]);
        }
        (sa, fa) = (sb, fb);
    }
    None
}

/// As [`crossing_bracket`], for a ray already inside at `s = 0` (it
/// entered there or before): the first entry after it has left, which a
/// monotonic piece ending negative shows.
pub fn reentry_bracket(c: &[f32; 4], len: f32) -> Option<[f32; 4]> {
    let (mut sa, mut fa, mut left) = (0.0f32, c[3], false);
    for sb in piece_ends(c, len) {
        let fb = eval_cubic(c, sb);
        if left && fb >= 0.0 {
            return Some([sa, fa, sb, fb]);
        }
        left |= fb < 0.0;
        (sa, fa) = (sb, fb);
    }
    None
}

/// The ends of the cubic's monotonic pieces on `[0, len]`: its turning
/// points there (else `len`), in order, then `len`.
#[inline]
fn piece_ends(c: &[f32; 4], len: f32) -> [f32; 3] {
    // Turning points: roots of 3 a3 s^2 + 2 a2 s + a1.
    let (qa, qb, qc) = (3.0 * c[0], 2.0 * c[1], c[2]);
    let (mut r0, mut r1) = (len, len);
    if qa.abs() > 1e-12 {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc > 0.0 {
            let sq = disc.sqrt();
            let (u, w) = ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa));
            (r0, r1) = (u.min(w), u.max(w));
        }
    } else if qb.abs() > 1e-12 {
        r0 = -qc / qb;
    }
    let split = |r: f32| if r > 0.0 && r < len { r } else { len };
    let (b0, b1) = (split(r0), split(r1));
    [b0.min(b1), b0.max(b1), len]
}

/// The value of the cubic `c` at `s`.
#[inline]
pub fn cubic_at(c: &[f32; 4], s: f32) -> f32 {
    eval_cubic(c, s)
}

/// The crossing inside a bracket of [`crossing_bracket`].
pub fn refine(c: &[f32; 4], b: &[f32; 4]) -> f32 {
    if b[1] >= 0.0 {
        return b[0];
    }
    false_position(c, b[0], b[1], b[2], b[3])
}

/// Refines a bracket `fa < 0 <= fb` of a monotonic piece by false
/// position with the Illinois rule (an end kept twice has its value
/// halved), which converges fast on curved pieces too.
fn false_position(c: &[f32; 4], mut sa: f32, mut fa: f32, mut sb: f32, mut fb: f32) -> f32 {
    let mut side = 0i32;
    for _ in 0..5 {
        let sm = sa - fa * (sb - sa) / (fb - fa);
        let fm = eval_cubic(c, sm);
        if fm >= 0.0 {
            (sb, fb) = (sm, fm);
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            (sa, fa) = (sm, fm);
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    (sa - fa * (sb - sa) / (fb - fa)).clamp(sa, sb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_of_a_linear_field_is_exact() {
        // phi = x - 0.3 along x from 0: crossing at 0.3.
        let c: [f32; 8] = std::array::from_fn(|i| (i & 1) as f32 - 0.3);
        let cell = Cell::new(&c);
        let cubic = cell.cubic([0.0, 0.5, 0.5], [1.0, 0.0, 0.0]);
        let s = first_crossing(&cubic, 1.0).unwrap();
        assert!((s - 0.3).abs() < 1e-5, "{s}");
        assert_eq!(cell.gradient([0.3, 0.5, 0.5]), [1.0, 0.0, 0.0]);
    }

    #[test]
    fn a_bump_inside_the_segment_is_found() {
        // Only the edge x = y = 1 is inside; a ray from (0, 0.9) to
        // (0.9, 0) is outside at both ends and inside in the middle.
        let mut c = [-0.2f32; 8];
        c[3] = 1.0;
        c[7] = 1.0;
        let cell = Cell::new(&c);
        let cubic = cell.cubic([0.0, 0.9, 0.5], [0.9, -0.9, 0.0]);
        assert!(eval_cubic(&cubic, 0.0) < 0.0 && eval_cubic(&cubic, 1.0) < 0.0);
        let s = first_crossing(&cubic, 1.0).unwrap();
        let v = eval_cubic(&cubic, s);
        assert!(v.abs() < 1e-4 && s > 0.0 && s < 0.5, "{s} {v}");
        // Farther from the edge it stays outside.
        let cubic = cell.cubic([0.0, 0.5, 0.5], [0.5, -0.5, 0.0]);
        assert_eq!(first_crossing(&cubic, 1.0), None);
    }

    #[test]
    fn cells_are_marked_where_a_corner_is_inside() {
        // One visible voxel at (1, 1, 1) of a 3^3 volume: the cells whose
        // lowest corner is (0 or 1, 0 or 1, 0 or 1) have it as a corner.
        let dims = crate::volume::Dims::new(3, 3, 3);
        let mut labels = vec![0u16; 27];
        labels[13] = 1;
        let lv = LabelVolume::new(dims, [1.0; 3], labels);
        let f = label_field(&lv, &[false, true], [1.0; 3], 1.0);
        for i in 0..27 {
            let (x, y, z) = (i % 3, (i / 3) % 3, i / 9);
            let marked = f.values[i].to_bits() & 1 == 1;
            assert_eq!(marked, x <= 1 && y <= 1 && z <= 1, "voxel {x} {y} {z}");
            assert_eq!(f.values[i].to_f32() > 0.0, i == 13);
        }
    }

    #[test]
    fn the_kernel_is_normalised() {
        let k = gaussian_kernel(1.3);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(k.len(), 9);
    }
}
