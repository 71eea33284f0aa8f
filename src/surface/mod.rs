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
//! The field is 16-bit floats, held in pages ([`pages`]) that the CPU
//! reference and the GPU read alike. Each voxel's lowest mantissa bit
//! marks, as the field is made, whether the cell above the voxel may hold
//! the surface (`mark_cells`); the pages keep the marks as bits apart,
//! which lets the shader pass most cells with one load.
//!
//! A label map's filtered mask is constant (0, or the kernel's sum) away
//! from its objects' borders, so [`label_field`] filters, constrains,
//! marks and takes normals only on the runs of voxels within the filter's
//! reach of a border (`blur::Runs`), and writes plus or minus one half
//! elsewhere: the same field to the bit, in a fraction of the time on
//! whole-body volumes. It does so a slab of slices at a time, handing each
//! slab's values to the pages, so that the field is never held whole. The
//! cell maths the traversal uses are in `cell`.

mod blur;
mod cell;
pub mod pages;

pub use cell::{crossing_bracket, cubic_at, first_crossing, reentry_bracket, refine, Cell};

use crate::labels::{Label, LabelVolume};
use crate::volume::{Slab, Slices};
use crate::with_labels;
use blur::{blur_planes, kernel_radius, BlurScratch, Runs};
use half::f16;
use half::slice::HalfFloatSliceExt;
use pages::{FieldPages, PageWriter, PAGE};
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
    // Each voxel's own layer's normal.
    let layer_at = |i: usize| layer_of.get(lv.labels.get(i) as usize).copied();
    let mut kept: Vec<(usize, [i8; 2])> = fields
        .iter()
        .enumerate()
        .flat_map(|(k, f)| f.normals.iter().filter(move |&(i, _)| layer_at(i) == Some(k as u8)))
        .collect();
    kept.par_sort_unstable_by_key(|&(i, _)| i);
    let normals = BandNormals::from_sorted(kept);
    let outside = fields.iter().map(|f| f.outside).fold(f32::MIN, f32::max);
    // Each layer's marks are its own field's.
    let pages = FieldPages::layered(fields.into_iter().map(|f| f.pages).collect());
    SurfaceField { pages, layers, outside, normals }
}

/// The field of the smooth surface: per voxel (in pages, see [`pages`])
/// and layer, a 16-bit float, and the cell marks.
#[derive(Clone, Debug)]
pub struct SurfaceField {
    pub pages: FieldPages,
    /// How many layers the pages hold.
    pub layers: usize,
    /// The value read outside the volume (negative: nothing is there).
    pub outside: f32,
    /// The field's outward normal (octahedral, as `normals`) at every
    /// visible voxel that is a corner of a cell the surface may cross (one
    /// with a voxel outside in its 3 x 3 x 3 neighbourhood); zero elsewhere.
    /// In smooth mode these replace the per-voxel normals.
    pub normals: BandNormals,
}

/// The normals of a field's band voxels (see [`SurfaceField::normals`]),
/// those not zero, in voxel order: a whole-body band is a hundredth of its
/// voxels, though it meets half of the memory pages of a voxel array.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BandNormals {
    /// Voxel indices, ascending.
    pub voxels: Vec<usize>,
    pub codes: Vec<[i8; 2]>,
}

impl BandNormals {
    fn from_sorted(pairs: Vec<(usize, [i8; 2])>) -> Self {
        let (voxels, codes) = pairs.into_iter().unzip();
        Self { voxels, codes }
    }

    /// Those of the slices' lists, slice after slice.
    fn from_planes(planes: Vec<Vec<(usize, [i8; 2])>>) -> Self {
        Self::from_sorted(planes.into_iter().flatten().collect())
    }

    fn append(&mut self, mut other: BandNormals) {
        self.voxels.append(&mut other.voxels);
        self.codes.append(&mut other.codes);
    }

    /// The normal of voxel index `i`, zero where none is held.
    #[inline]
    pub fn get(&self, i: usize) -> [i8; 2] {
        match self.voxels.binary_search(&i) {
            Ok(k) => self.codes[k],
            Err(_) => [0, 0],
        }
    }

    /// Each voxel index and its normal.
    pub fn iter(&self) -> impl Iterator<Item = (usize, [i8; 2])> + '_ {
        self.voxels.iter().copied().zip(self.codes.iter().copied())
    }

    pub fn len(&self) -> usize {
        self.voxels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.voxels.is_empty()
    }
}

impl SurfaceField {
    /// The field of `layer` at voxel `v`, or `outside` beyond the volume.
    #[inline]
    pub fn at(&self, dims: [i32; 3], v: [i32; 3], layer: usize) -> f32 {
        if (0..3).any(|a| v[a] < 0 || v[a] >= dims[a]) {
            return self.outside;
        }
        f16::from_bits(self.pages.value(layer, v.map(|x| x as usize))).to_f32()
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
    let mixed = |sides: &Runs, dims: [usize; 3], radius| sides.mixed_within(dims[0], radius);
    label_field_computing(lv, visible, spacing, smooth_mm, SLAB_VOXELS, mixed)
}

/// [`label_field`], computing on the runs that `computed` gives (from the
/// [`Runs::sides`] of the visible mask, the dims and a filter's radii), in
/// slabs of about `slab_voxels`: the field is the same wherever they
/// include [`Runs::mixed_within`], whatever the slabs.
fn label_field_computing(
    lv: &LabelVolume,
    visible: &[bool],
    spacing: [f32; 3],
    smooth_mm: f32,
    slab_voxels: usize,
    computed: impl Fn(&Runs, [usize; 3], [usize; 3]) -> Runs,
) -> SurfaceField {
    let is_visible = |l: u16| l != 0 && visible.get(l as usize).copied().unwrap_or(false);
    let dims = lv.dims.as_array();
    let visible_labels = lv.labels.members(is_visible);
    let mask = |inside: bool| inside as u32 as f32;
    let sigma = sigma_voxels(smooth_mm, spacing);
    // Normals come from a wider filter, free of the constraint (which pins
    // the surface to voxel centres here and there); across structures one
    // voxel thin, where it says little, from the surface's own filter.
    let wide_sigma = sigma.map(|s| s * NORMAL_SIGMA_FACTOR);
    // Elsewhere the filtered mask is constant, the field is plus or minus
    // one half, no cell holds the surface and no voxel needs a normal: the
    // filter, values and marks are computed on these runs alone, a fifth of
    // a whole-body volume.
    let sides = Runs::sides_with(dims, |at, row| lv.labels.mask_run(&visible_labels, at, row));
    let mixed = computed(&sides, dims, sigma.map(kernel_radius));
    // The band voxels and the voxels their gradients read are within two
    // voxels of both sides: the normals and their wider filter are
    // computed there alone (and the surface's filter, which reaches three
    // voxels at least, is there too).
    let band = computed(&sides, dims, [2; 3]);
    drop(sides);
    let [nx, ny, nz] = dims;
    let plane = nx * ny;
    let mut normals = BandNormals::default();
    let mut scratch = BlurScratch::default();
    let (mut blurred, mut wide) = (Slab::default(), Slab::default());
    // A slab of slices at a time: the filtered masks of a whole-body volume
    // would be 8 bytes a voxel, its field 2 and the mask 1 (and each fresh
    // page costs a fault). Each slab's filters cover one
    // slice more on either side, which the values and gradients read. The
    // slabs start on page rows; the values of each, and the slice before
    // it (the apron of its first page row), go to the pages.
    let slab = (slab_voxels / plane.max(1)).max(2 * PAGE) / PAGE * PAGE;
    let slab = slab.min(nz.max(1));
    let mut window: Vec<f16> = bytemuck::zeroed_vec((slab + 1) * plane);
    let mut pages = PageWriter::new(dims);
    // The visible mask, made slab by slab too, on the slices the slab's
    // passes read: its filters reach beyond the slab's slices and the
    // one on either side.
    let reach = 1 + kernel_radius(sigma[2]).max(kernel_radius(wide_sigma[2]));
    let mut mask_window = Vec::new();
    for z0 in (0..nz).step_by(slab) {
        let z1 = (z0 + slab).min(nz);
        let near = z0.saturating_sub(1)..(z1 + 1).min(nz);
        let (m0, m1) = (z0.saturating_sub(reach), (z1 + reach).min(nz));
        mask_window.resize((m1 - m0) * plane, false);
        lv.labels.mask_into(&visible_labels, m0 * plane, &mut mask_window);
        let inside = Slices { values: &mask_window[..], base: m0 * plane };
        blur_planes(inside, mask, dims, sigma, near.clone(), Some(&mixed), &mut scratch, &mut blurred);
        let held = (z1 - z0 + 1) * plane;
        let values = &mut window[plane..held];
        mask_values(values, z0, inside, &blurred, &mixed, dims);
        mark_cells(values, z0, inside, Some(&mixed), dims);
        let (from, z) = if z0 == 0 { (plane, 0) } else { (0, z0 - 1) };
        pages.write(bytemuck::cast_slice(&window[from..held]), z);
        // The last slice: the apron of the next slab's first page row.
        window.copy_within(held - plane..held, 0);
        blur_planes(inside, mask, dims, wide_sigma, near, Some(&band), &mut scratch, &mut wide);
        let slab_normals = band_normals(inside, dims, Some(&band), z0..z1, |v| {
            // One voxel thin along an axis: both neighbours along it are out.
            let is_in = |a: usize, step: i32| {
                let mut q = v;
                q[a] += step;
                (0..3).all(|b| q[b] >= 0 && (q[b] as usize) < dims[b])
                    && inside.at(q[0] as usize + nx * (q[1] as usize + ny * q[2] as usize))
            };
            let thin = (0..3).any(|a| !is_in(a, -1) && !is_in(a, 1));
            let field = if thin { &blurred } else { &wide };
            ridge_gradient(&|q| field.sample(dims, q, 0.0) - 0.5, v, spacing).0
        });
        normals.append(slab_normals);
    }
    SurfaceField { pages: pages.finish(), layers: 1, outside: -0.5, normals }
}

/// Voxels the slabs of [`label_field`] hold, at most.
const SLAB_VOXELS: usize = 8 << 20;

/// The field's values on the slices from `z0` on (`out`): the filtered
/// mask minus one half, constrained to the mask's sign, on the `mixed`
/// runs; plus or minus one half on the others, which is what 16 bits make
/// of the constant filtered mask there (0, or the kernel's sum, 1 to
/// within 1e-6).
fn mask_values(out: &mut [f16], z0: usize, inside: Slices<bool>, blurred: &Slab, mixed: &Runs, dims: [usize; 3]) {
    let [nx, ny, nz] = dims;
    let constant =
        [false, true].map(|inside| f16::from_f32(constrain(inside as u32 as f32 - 0.5, inside, MASK_MARGIN)));
    out.par_chunks_mut((nx * ny).max(1)).enumerate().for_each_init(
        || vec![0f32; nx],
        |row_values, (dz, out_plane)| {
            let z = z0 + dz;
            // The 6-neighbours' index steps, and whether a step leaves the
            // volume (along y and z, the same for the whole row).
            let strides = [1, nx as isize, (nx * ny) as isize];
            let z_edges = [z == 0, z + 1 == nz];
            for (y, row) in out_plane.chunks_mut(nx.max(1)).enumerate() {
                let at = nx * (y + ny * z);
                row.iter_mut().zip(inside.run(at, nx)).for_each(|(out, &b)| *out = constant[b as usize]);
                let y_edges = [y == 0, y + 1 == ny];
                for span in mixed.ranges(y, z, nx) {
                    for x in span.clone() {
                        let i = at + x;
                        let is_in = inside.at(i);
                        let mut value = blurred.at(i) - 0.5;
                        // Keep the surface at least THIN_REACH of a voxel
                        // out from the centre towards each 6-neighbour
                        // outside, so that thin plates and vessels keep some
                        // thickness.
                        if is_in {
                            let edges = [[x == 0, x + 1 == nx], y_edges, z_edges];
                            for (a, &stride) in strides.iter().enumerate() {
                                for (side, step) in [-stride, stride].into_iter().enumerate() {
                                    let outside_value = if edges[a][side] {
                                        -0.5
                                    } else {
                                        let j = i.wrapping_add_signed(step);
                                        if inside.at(j) {
                                            continue;
                                        }
                                        blurred.at(j) - 0.5
                                    };
                                    value = value.max(-outside_value * THIN_REACH / (1.0 - THIN_REACH));
                                }
                            }
                        }
                        row_values[x] = constrain(value, is_in, MASK_MARGIN);
                    }
                    // In bulk: one at a time is a call each.
                    row[span.clone()].convert_from_f32_slice(&row_values[span]);
                }
            }
        },
    );
}

/// The normals of the band voxels of slices `planes`: minus `gradient` at
/// each, encoded, those not zero. The band: the visible voxels with a voxel
/// outside (or the volume's edge) in their 3 x 3 x 3 neighbourhood, the
/// corners of the cells the surface may cross.
fn band_normals(
    inside: Slices<bool>,
    dims: [usize; 3],
    computed: Option<&Runs>,
    planes: std::ops::Range<usize>,
    gradient: impl Fn([i32; 3]) -> glam::Vec3 + Sync,
) -> BandNormals {
    let (nx, ny) = (dims[0], dims[1]);
    let found = planes
        .into_par_iter()
        .map(|z| {
            let mut found = Vec::new();
            box_plane(
                inside,
                dims,
                -1..=1,
                |&b| !b,
                true,
                computed,
                z,
                |i, out_near| {
                    if inside.at(i) && out_near {
                        let code = encode_outward(gradient([(i % nx) as i32, ((i / nx) % ny) as i32, z as i32]));
                        if code != [0, 0] {
                            found.push((i, code));
                        }
                    }
                },
            );
            found
        })
        .collect();
    BandNormals::from_planes(found)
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

/// For each voxel of slice `z` (on the `computed` runs, if given), whether
/// `pick` holds for any voxel of `src` in the box of `offsets` along every
/// axis (beyond the volume: `edge`), given to `visit` with the voxel's
/// index: each run of a row the OR of the rows of the box's (y, z)
/// offsets over the run and the window's reach, then a window along x, so
/// that it vectorises, reads only near the runs and needs no volume-sized
/// temporaries.
#[allow(clippy::too_many_arguments)]
fn box_plane(
    src: Slices<bool>,
    dims: [usize; 3],
    offsets: std::ops::RangeInclusive<i64>,
    pick: impl Fn(&bool) -> bool,
    edge: bool,
    computed: Option<&Runs>,
    z: usize,
    mut visit: impl FnMut(usize, bool),
) {
    let [nx, ny, nz] = dims.map(|n| n as i64);
    let (lo, hi) = (*offsets.start(), *offsets.end());
    let plane = (nx * ny).max(1) as usize;
    let z = z as i64;
    let mut rows_any = vec![false; nx as usize];
    let mut near_row = vec![false; nx as usize];
    let mut spans = Vec::new();
    for y in 0..ny {
        spans.clear();
        match computed {
            Some(runs) => spans.extend(runs.ranges(y as usize, z as usize, nx as usize)),
            None => spans.push(0..nx as usize),
        }
        let row = (nx * y) as usize + plane * z as usize;
        for span in spans.drain(..) {
            // The voxels whose rows the span's window reads.
            let (a, b) = ((span.start as i64 + lo).max(0) as usize, (span.end as i64 + hi).min(nx) as usize);
            rows_any[a..b].fill(false);
            for dz in lo..=hi {
                for dy in lo..=hi {
                    let (yy, zz) = (y + dy, z + dz);
                    if yy < 0 || zz < 0 || yy >= ny || zz >= nz {
                        if edge {
                            rows_any[a..b].fill(true);
                        }
                        continue;
                    }
                    let at = (nx * (yy + ny * zz)) as usize;
                    rows_any[a..b].iter_mut().zip(src.run(at + a, b - a)).for_each(|(r, s)| *r |= pick(s));
                }
            }
            // The window along x, tap by tap across the span.
            near_row[span.clone()].fill(false);
            for dx in lo..=hi {
                // The x of the span whose neighbour x + dx is in the volume.
                let from = (span.start as i64).max(-dx) as usize;
                let to = (span.end as i64).min(nx - dx).max(from as i64) as usize;
                if edge {
                    near_row[span.start..from.min(span.end)].fill(true);
                    near_row[to.max(span.start).min(span.end)..span.end].fill(true);
                }
                if from < to {
                    let taps = &rows_any[(from as i64 + dx) as usize..(to as i64 + dx) as usize];
                    near_row[from..to].iter_mut().zip(taps).for_each(|(n, &t)| *n |= t);
                }
            }
            for x in span {
                visit(row + x, near_row[x]);
            }
        }
    }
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
    let exact: Vec<f32> = with_labels!(&lv.labels, lab => intensity
        .par_iter()
        .zip(lab.par_iter())
        .map(|(&v, &l)| signed(v, is_visible(l.widen() as usize)))
        .collect());
    let values: Vec<f16> = exact.par_iter().map(|&v| f16::from_f32(v)).collect();
    // Outside the volume reads as the darkest intensity would.
    let outside = if lowest.is_finite() { signed(lowest, false) } else { -1.0 };
    let dims = lv.dims.as_array();
    let inside: Vec<bool> = values.par_iter().map(|v| v.to_f32() > 0.0).collect();
    let sigma = sigma_voxels(smooth_mm, spacing).map(|s| s * NORMAL_SIGMA_FACTOR);
    let mut filtered = Slab::default();
    blur_planes(
        Slices::whole(&exact),
        |v| v,
        dims,
        sigma,
        0..dims[2],
        None,
        &mut BlurScratch::default(),
        &mut filtered,
    );
    let exact = Slab { values: exact, base: 0 };
    let normals = band_normals(Slices::whole(&inside), dims, None, 0..dims[2], |v| {
        let (grad, thin) = ridge_gradient(&|q| filtered.sample(dims, q, outside), v, spacing);
        // Across structures the filter thins out, the field's own.
        if thin {
            ridge_gradient(&|q| exact.sample(dims, q, outside), v, spacing).0
        } else {
            grad
        }
    });
    let mut values = values;
    mark_cells(&mut values, 0, Slices::whole(&inside), None, dims);
    let pages = FieldPages::from_dense(bytemuck::cast_slice(&values), dims, 1);
    SurfaceField { pages, layers: 1, outside, normals }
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
        if c.contains(&0) {
            // Its corners below are outside (negative): the surface may
            // cross it where a corner inside the volume is inside the layer.
            let lo = c.map(|v| v.saturating_sub(1));
            let hi = [0, 1, 2].map(|a| c[a].min(dims[a] - 1));
            return (lo[2]..=hi[2]).any(|z| {
                (lo[1]..=hi[1])
                    .any(|y| (lo[0]..=hi[0]).any(|x| f16::from_bits(self.pages.value(layer, [x, y, z])).to_f32() > 0.0))
            });
        }
        let v = [0, 1, 2].map(|a| (c[a] - 1).min(dims[a] - 1));
        self.pages.marked(layer, v, dims[1])
    }

    /// Per block of cells (`1 << shift` cells a side, `blocks` per axis, x
    /// fastest): whether one of its cells is [`marked`]. Interior cells
    /// read the marks of their lowest corner: per row of blocks, the marks
    /// of its voxel rows are ORed along x first, so that it vectorises.
    ///
    /// [`marked`]: SurfaceField::marked
    pub fn marked_blocks(&self, dims: [usize; 3], shift: u32, blocks: [usize; 3]) -> Vec<bool> {
        let b = 1usize << shift;
        let [bx, by, _] = blocks;
        // The cells of block `block` along axis `a` (0..=dims[a]).
        let cells = |a: usize, block: usize| block * b..((block + 1) * b).min(dims[a] + 1);
        let mut out = vec![false; blocks.iter().product()];
        out.par_chunks_mut(bx).enumerate().for_each_init(
            || vec![0u32; self.pages.row_words],
            |marks, (row, holds)| {
                let (block_y, block_z) = (row % by, row / by);
                // Per voxel x, a bit: whether a cell of the row with that
                // lowest corner (y and z from 1 on) is marked in any layer.
                marks.fill(0);
                for z in cells(2, block_z).filter(|&z| z > 0) {
                    for y in cells(1, block_y).filter(|&y| y > 0) {
                        for k in 0..self.layers {
                            let words = self.pages.mark_row(k, y - 1, z - 1, dims[1]);
                            marks.iter_mut().zip(words).for_each(|(m, w)| *m |= w);
                        }
                    }
                }
                // Most rows of blocks hold no mark at all.
                if marks.iter().any(|&w| w != 0) {
                    let marked = |x: usize| marks[x / 32] >> (x % 32) & 1 == 1;
                    for (block_x, hold) in holds.iter_mut().enumerate() {
                        *hold = cells(0, block_x).any(|x| x > 0 && marked(x - 1));
                    }
                }
                // Cells on the volume's low faces: their lowest corner is
                // outside.
                let on_faces = if block_y == 0 || block_z == 0 { holds.len() } else { 1 };
                for (block_x, hold) in holds.iter_mut().enumerate().take(on_faces) {
                    if *hold {
                        continue;
                    }
                    *hold = cells(2, block_z).any(|z| {
                        cells(1, block_y).any(|y| {
                            cells(0, block_x).any(|x| (x == 0 || y == 0 || z == 0) && self.marked(dims, [x, y, z]))
                        })
                    });
                }
            },
        );
        out
    }
}

/// Sets the lowest mantissa bit of each value of the slices from `z0` on
/// (`values`) to whether the cell whose lowest corner is this voxel (the
/// voxel and its seven neighbours above) has corners on both sides of the
/// surface (`inside`: the voxels inside; beyond the volume is outside):
/// only there can its trilinear field cross zero. The march reads one mark
/// a layer to pass any other cell, empty or deep inside an object, and the
/// jump cubes skip blocks of them. The values are at least 1e-3 from zero,
/// normal 16-bit floats whose sign the bit cannot change. With `computed`,
/// only its runs are marked: the values of the others are plus or minus
/// one half, whose bit is clear.
fn mark_cells(values: &mut [f16], z0: usize, inside: Slices<bool>, computed: Option<&Runs>, dims: [usize; 3]) {
    let [nx, ny, nz] = dims;
    let plane = (nx * ny).max(1);
    // One pass over each run's 4 rows of corners (y and z, and one above
    // each): whether any is inside, whether all are (beyond the volume is
    // outside); then along x, the voxel and the next.
    values.par_chunks_mut(plane).enumerate().for_each_init(
        || (vec![false; nx + 1], vec![false; nx + 1], Vec::new()),
        |(any, all, spans), (dz, out)| {
            let z = z0 + dz;
            for y in 0..ny {
                spans.clear();
                match computed {
                    Some(runs) => spans.extend(runs.ranges(y, z, nx)),
                    None => spans.push(0..nx),
                }
                for span in spans.drain(..) {
                    let (a, b) = (span.start, (span.end + 1).min(nx));
                    any[a..b].fill(false);
                    all[a..b].fill(true);
                    for (yy, zz) in [(y, z), (y + 1, z), (y, z + 1), (y + 1, z + 1)] {
                        if yy >= ny || zz >= nz {
                            all[a..b].fill(false);
                            continue;
                        }
                        let row = inside.run(nx * (yy + ny * zz) + a, b - a);
                        any[a..b].iter_mut().zip(row).for_each(|(o, &r)| *o |= r);
                        all[a..b].iter_mut().zip(row).for_each(|(o, &r)| *o &= r);
                    }
                    if b == nx {
                        (any[nx], all[nx]) = (false, false);
                    }
                    let row = &mut out[nx * y..nx * (y + 1)];
                    for x in span {
                        let mark = (any[x] | any[x + 1]) & !(all[x] & all[x + 1]);
                        row[x] = f16::from_bits((row[x].to_bits() & !1) | mark as u16);
                    }
                }
            }
        },
    );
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Labels 1 (a ball cut by the low x face, a one-voxel plate and a
    /// one-voxel rod) and 2 (a ball touching label 1's), on a volume whose
    /// rows are not a whole number of runs.
    fn test_labels() -> LabelVolume {
        let dims = crate::volume::Dims::new(75, 46, 37);
        let [nx, ny, _] = [75usize, 46, 37];
        let labels = (0..75 * 46 * 37)
            .map(|i| {
                let (x, y, z) = ((i % nx) as f32, ((i / nx) % ny) as f32, (i / (nx * ny)) as f32);
                let ball = |c: [f32; 3], r: f32| (x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2) < r * r;
                if ball([3.0, 20.0, 18.0], 9.0)
                    || (x == 40.0 && y > 5.0 && z > 4.0 && z < 30.0)
                    || (y == 40.0 && z == 9.0)
                {
                    1
                } else if ball([58.0, 22.0, 18.0], 11.0) {
                    2
                } else {
                    0
                }
            })
            .collect();
        LabelVolume::new(dims, [0.8, 0.8, 2.0], labels)
    }

    #[test]
    fn the_field_computed_on_the_mixed_runs_alone_equals_the_full_one() {
        let lv = test_labels();
        let dims = lv.dims.as_array();
        for visible in [[false, true, true], [false, true, false], [false, false, true]] {
            let sparse = label_field(&lv, &visible, lv.spacing, 1.3);
            let every = |_: &Runs, dims, _| Runs::every(dims);
            let full = label_field_computing(&lv, &visible, lv.spacing, 1.3, SLAB_VOXELS, every);
            assert!(sparse.pages == full.pages, "values or marks differ for {visible:?}");
            assert!(sparse.normals == full.normals, "normals differ for {visible:?}");
            // In slabs of 16 slices (3 here), each handing its pages on.
            let mixed = |sides: &Runs, dims: [usize; 3], radius| sides.mixed_within(dims[0], radius);
            let slabs = label_field_computing(&lv, &visible, lv.spacing, 1.3, 1, mixed);
            assert!(slabs.pages == sparse.pages, "values or marks differ in slabs for {visible:?}");
            assert!(slabs.normals == sparse.normals, "normals differ in slabs for {visible:?}");
            assert!(sparse.normals.len() > 100);
            let mixed = Runs::mixed(
                &lv.labels.par_map(|l| visible[l as usize]),
                dims,
                sigma_voxels(1.3, lv.spacing).map(kernel_radius),
            );
            let flagged = (0..dims[1] * dims[2]).filter(|&r| mixed.any_in_row(r % dims[1], r / dims[1])).count();
            assert!(flagged < dims[1] * dims[2], "every row is mixed: the test shows nothing");
        }
    }

    #[test]
    fn marked_blocks_are_the_blocks_of_the_marked_cells() {
        let lv = test_labels();
        let dims = lv.dims.as_array();
        let (layer_of, layers) = layer_plan(&[false, true, true], &[1.0, 0.4, 1.0]);
        assert_eq!(layers, 2);
        let field = layered_field(&lv, &layer_of, layers, |m| label_field(&lv, m, lv.spacing, 1.0));
        for shift in [1, 2] {
            let b = 1usize << shift;
            let blocks = dims.map(|d| (d + 1).div_ceil(b));
            let holds = field.marked_blocks(dims, shift, blocks);
            let mut some = 0;
            for (i, &hold) in holds.iter().enumerate() {
                let block = [i % blocks[0], (i / blocks[0]) % blocks[1], i / (blocks[0] * blocks[1])];
                let cells = |a: usize| block[a] * b..((block[a] + 1) * b).min(dims[a] + 1);
                let any = cells(2).any(|z| cells(1).any(|y| cells(0).any(|x| field.marked(dims, [x, y, z]))));
                assert_eq!(hold, any, "block {block:?} of {b}");
                some += hold as usize;
            }
            assert!(some > 0 && some < holds.len());
        }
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
            let marked = f.pages.marked(0, [x, y, z], 3);
            assert_eq!(marked, x <= 1 && y <= 1 && z <= 1, "voxel {x} {y} {z}");
            assert_eq!(f.at([3; 3], [x, y, z].map(|c| c as i32), 0) > 0.0, i == 13);
        }
    }
}
