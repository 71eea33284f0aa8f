//! Making the smooth surface's field (see the parent module for what it
//! is): from a label map, the Gaussian-filtered mask of the visible
//! objects, constrained to the mask's sign, with its cell marks and the
//! band voxels' normals (from a wider filter); from a scan, the signed
//! distance to the thresholds.
//!
//! A label map's filtered mask is constant (0, or the kernel's sum) away
//! from its objects' borders, so [`label_field`] filters, constrains,
//! marks and takes normals only on the runs of voxels within the filter's
//! reach of a border (`blur::Runs`), and writes plus or minus one half
//! elsewhere: the same field to the bit, in a fraction of the time on
//! whole-body volumes. It does so a slab of slices at a time, handing each
//! slab's values to the pages, so that the field is never held whole.

use super::blur::{blur_planes, kernel_radius, BlurScratch, Runs};
use super::pages::{FieldPages, PageWriter, PAGE};
use super::{BandNormals, SurfaceField, DEFAULT_SMOOTH_MM, MIN_SIGMA_VOXELS};
use crate::labels::{Label, LabelVolume};
use crate::volume::{Slab, Slices};
use crate::with_labels;
use half::f16;
use half::slice::HalfFloatSliceExt;
use rayon::prelude::*;

/// The constraint's margin: visible voxels get at least this, others at
/// most minus this (in units of the filtered mask).
const MASK_MARGIN: f32 = 1.0 / 64.0;

/// The least distance, in voxels, from a visible voxel's centre to the
/// surface towards a 6-neighbour outside (label maps), where the filter
/// alone would bring it closer. Small, so that the voxels' faces do not
/// show through on thick objects.
const THIN_REACH: f32 = 0.25;
/// The same across a structure one voxel thin along the axis (both
/// neighbours along it outside): the voxel's face, as marching cubes on the
/// mask draws it, so that one-voxel vessels and plates keep their
/// thickness and no view of them falls between pixels.
const ONE_VOXEL_REACH: f32 = 0.5;
/// The normals' filter is this much wider than the surface's.
const NORMAL_SIGMA_FACTOR: f32 = 2.0;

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
/// [`Runs::sides_with`] of the visible mask, the dims and a filter's
/// radii), in slabs of about `slab_voxels`: the field is the same wherever
/// they include [`Runs::mixed_within`], whatever the slabs.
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
    let visible_labels = lv.members(is_visible);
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
            let thin = thin_axes(|q| inside.at(q[0] as usize + nx * (q[1] as usize + ny * q[2] as usize)), dims, v);
            let field = if thin.contains(&true) { &blurred } else { &wide };
            ridge_gradient(&|q| field.sample(dims, q, 0.0) - 0.5, v, spacing, thin)
        });
        normals.append(slab_normals);
    }
    SurfaceField { pages: pages.finish(), layers: 1, outside: -0.5, normals, face_insets: [[0.0; 3]; 2] }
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
    let plane = nx * ny;
    let [outside_bits, inside_bits] =
        [false, true].map(|inside| f16::from_f32(constrain(inside as u32 as f32 - 0.5, inside, MASK_MARGIN)).to_bits());
    // Selected by masking bits rather than indexing, which the compiler
    // packs: every voxel of every slice is given one of the two.
    let constant =
        |inside: bool| f16::from_bits(outside_bits ^ ((outside_bits ^ inside_bits) & (inside as u16).wrapping_neg()));
    out.par_chunks_mut(plane.max(1)).enumerate().for_each_init(
        // The values of a row, and a row beyond the volume's faces: a
        // filtered mask of 0, outside.
        || (vec![0f32; nx], vec![0f32; nx], vec![false; nx]),
        |(row_values, beyond, outside), (dz, out_plane)| {
            let z = z0 + dz;
            for (y, row) in out_plane.chunks_mut(nx.max(1)).enumerate() {
                let at = nx * (y + ny * z);
                row.iter_mut().zip(inside.run(at, nx)).for_each(|(out, &b)| *out = constant(b));
                // The rows of the 6-neighbours along y and z.
                let rows = [
                    (y > 0, at.wrapping_sub(nx)),
                    (y + 1 < ny, at + nx),
                    (z > 0, at.wrapping_sub(plane)),
                    (z + 1 < nz, at + plane),
                ]
                .map(|(within, at)| {
                    if within {
                        (blurred.run(at, nx), inside.run(at, nx))
                    } else {
                        (&beyond[..], &outside[..])
                    }
                });
                let own = (blurred.run(at, nx), inside.run(at, nx));
                for span in mixed.ranges(y, z, nx) {
                    // Along x, the voxels with both neighbours in the row
                    // at once, and those at the row's ends one by one.
                    let lo = span.start.max(1);
                    let hi = span.end.min(nx.saturating_sub(1)).max(lo);
                    for x in (span.start..lo).chain(hi..span.end) {
                        let side =
                            |x: Option<usize>| x.filter(|&x| x < nx).map_or((0.0, false), |x| (own.0[x], own.1[x]));
                        let [(b, is_in), left, right] = [Some(x), x.checked_sub(1), Some(x + 1)].map(side);
                        let [ym, yp, zm, zp] = rows.map(|(b, i)| (b[x], i[x]));
                        row_values[x] = thin_reach_value(b, is_in, [left, right, ym, yp, zm, zp]);
                    }
                    let n = hi - lo;
                    // (Rows of one or two voxels have none.)
                    if n > 0 {
                        let values = &mut row_values[lo..hi];
                        let (own_b, own_in) = (&own.0[lo..hi], &own.1[lo..hi]);
                        let [(l_b, l_in), (r_b, r_in)] =
                            [lo - 1, lo + 1].map(|from| (&own.0[from..from + n], &own.1[from..from + n]));
                        let [(ym_b, ym_in), (yp_b, yp_in), (zm_b, zm_in), (zp_b, zp_in)] =
                            rows.map(|(b, i)| (&b[lo..hi], &i[lo..hi]));
                        for k in 0..n {
                            let nearest = [
                                (l_b[k], l_in[k]),
                                (r_b[k], r_in[k]),
                                (ym_b[k], ym_in[k]),
                                (yp_b[k], yp_in[k]),
                                (zm_b[k], zm_in[k]),
                                (zp_b[k], zp_in[k]),
                            ];
                            values[k] = thin_reach_value(own_b[k], own_in[k], nearest);
                        }
                    }
                    // In bulk: one at a time is a call each.
                    row[span.clone()].convert_from_f32_slice(&row_values[span]);
                }
            }
        },
    );
}

/// The field's value at a voxel of filtered mask `blurred` (`is_in`: of
/// the mask), given its 6-neighbours' filtered masks and whether they are
/// in the mask (beyond the volume: 0 and out), in pairs along x, y and z:
/// the filtered mask minus one half, kept at least `reach_towards` of a
/// voxel out from the centre towards each neighbour outside, so that thin
/// plates and vessels keep their thickness; then constrained to the mask's
/// sign. Branch-free, so that a row of them vectorises.
#[inline(always)]
fn thin_reach_value(blurred: f32, is_in: bool, neighbours: [(f32, bool); 6]) -> f32 {
    let mut floor = f32::NEG_INFINITY;
    for pair in neighbours.chunks_exact(2) {
        let one_voxel_thin = !pair[0].1 && !pair[1].1;
        for &(b, inside) in pair {
            let f = reach_floor(b - 0.5, reach_towards(one_voxel_thin));
            floor = floor.max(if inside { f32::NEG_INFINITY } else { f });
        }
    }
    let value = blurred - 0.5;
    constrain(if is_in { value.max(floor) } else { value }, is_in, MASK_MARGIN)
}

/// The least reach towards a neighbour outside, along an axis across which
/// the voxel is one voxel thin or not.
fn reach_towards(one_voxel_thin: bool) -> f32 {
    if one_voxel_thin {
        ONE_VOXEL_REACH
    } else {
        THIN_REACH
    }
}

/// The least value at a visible voxel that puts the surface `reach` of the
/// way to a neighbour of value `outside` (< 0), as the field interpolates.
fn reach_floor(outside: f32, reach: f32) -> f32 {
    -outside * reach / (1.0 - reach)
}

/// The normals of the band voxels of slices `planes`: minus `gradient` at
/// each, encoded, those not zero. The band: the visible voxels with a voxel
/// outside (or the volume's edge) in their 3 x 3 x 3 neighbourhood, the
/// corners of the cells the surface may cross. With `computed`, rows with
/// none of its runs are passed over: its runs hold every band voxel.
fn band_normals(
    inside: Slices<bool>,
    dims: [usize; 3],
    computed: Option<&Runs>,
    planes: std::ops::Range<usize>,
    gradient: impl Fn([i32; 3]) -> glam::Vec3 + Sync,
) -> BandNormals {
    let [nx, ny, nz] = dims;
    // The mask a bit a voxel, on the slices the band's boxes read: a row's
    // box is then a few words ORed, not a byte a voxel.
    let packed = planes.start.saturating_sub(1)..(planes.end + 1).min(nz);
    let bits = RowBits::pack(inside, dims, packed);
    let found = planes
        .into_par_iter()
        .map_init(
            || vec![0u64; bits.words + 1],
            |near, z| {
                let mut found = Vec::new();
                for y in 0..ny {
                    if computed.is_some_and(|runs| !runs.any_in_row(y, z)) {
                        continue;
                    }
                    let row = bits.row(y, z);
                    if row.iter().all(|&w| w == 0) {
                        continue;
                    }
                    bits.outside_near(y, z, near);
                    for (w, (&own, &out)) in row.iter().zip(near.iter()).enumerate() {
                        let mut band = own & out;
                        while band != 0 {
                            let x = 64 * w + band.trailing_zeros() as usize;
                            band &= band - 1;
                            let code = encode_outward(gradient([x as i32, y as i32, z as i32]));
                            if code != [0, 0] {
                                found.push((x + nx * (y + ny * z), code));
                            }
                        }
                    }
                }
                found
            },
        )
        .collect();
    BandNormals::from_planes(found)
}

/// A mask of some slices of a volume, a bit a voxel (x fastest, rows of
/// `words` words, bits beyond the row's end clear).
struct RowBits {
    bits: Vec<u64>,
    words: usize,
    dims: [usize; 3],
    planes: std::ops::Range<usize>,
}

impl RowBits {
    /// The bits of `inside` on the slices `planes`.
    fn pack(inside: Slices<bool>, dims: [usize; 3], planes: std::ops::Range<usize>) -> Self {
        let [nx, ny, _] = dims;
        let words = nx.div_ceil(64);
        let mut bits = vec![0u64; words * ny * planes.len()];
        bits.par_chunks_mut(words.max(1)).enumerate().for_each(|(r, out)| {
            let row = inside.run(nx * (planes.start * ny + r), nx);
            for (word, voxels) in out.iter_mut().zip(row.chunks(64)) {
                let mut w = 0u64;
                for (k, eight) in voxels.chunks(8).enumerate() {
                    // Eight bools (bytes of 0 or 1) to eight bits: byte i
                    // to bit i.
                    let mut bytes = [0u8; 8];
                    bytes.iter_mut().zip(eight).for_each(|(o, &b)| *o = b as u8);
                    let packed = u64::from_le_bytes(bytes).wrapping_mul(0x0102_0408_1020_4080) >> 56;
                    w |= packed << (8 * k);
                }
                *word = w;
            }
        });
        Self { bits, words, dims, planes }
    }

    /// The words of row (y, z).
    fn row(&self, y: usize, z: usize) -> &[u64] {
        let at = self.words * (y + self.dims[1] * (z - self.planes.start));
        &self.bits[at..at + self.words]
    }

    /// Into `near` (`words` + 1 long), per voxel of row (y, z): whether a
    /// voxel of its 3 x 3 x 3 box is outside the mask or beyond the
    /// volume. Needs the slices on either side of `z` (within the volume).
    fn outside_near(&self, y: usize, z: usize, near: &mut [u64]) {
        let [_, ny, nz] = self.dims;
        let words = self.words;
        near.fill(0);
        'rows: for zz in z as i64 - 1..=z as i64 + 1 {
            for yy in y as i64 - 1..=y as i64 + 1 {
                if yy < 0 || zz < 0 || yy >= ny as i64 || zz >= nz as i64 {
                    near.fill(!0);
                    break 'rows;
                }
                let row = self.row(yy as usize, zz as usize);
                near.iter_mut().zip(row).for_each(|(n, &w)| *n |= !w);
            }
        }
        // Beyond the row's end is outside: the ORs above set the bits past
        // nx (clear in the mask), and this the word past the last.
        near[words] = !0;
        // Along x: the voxel and its neighbours on either side; before x
        // = 0 is outside too.
        let mut carry = 1u64;
        for w in 0..words {
            let o = near[w];
            let next = near[w + 1];
            near[w] = o | (o << 1) | carry | (o >> 1) | (next << 63);
            carry = o >> 63;
        }
    }
}

/// The octahedral code of minus `grad` (the field grows inwards), or zero.
fn encode_outward(grad: glam::Vec3) -> [i8; 2] {
    if grad.length_squared() > 0.0 {
        crate::normals::encode_octahedral(-grad.normalize())
    } else {
        [0, 0]
    }
}

/// The axes along which the structure at voxel `v` is one voxel thin: both
/// its neighbours along the axis are outside (`is_in` false, or beyond the
/// volume of `dims`).
fn thin_axes(is_in: impl Fn([i32; 3]) -> bool, dims: [usize; 3], v: [i32; 3]) -> [bool; 3] {
    let within = |q: [i32; 3]| (0..3).all(|b| q[b] >= 0 && (q[b] as usize) < dims[b]);
    let inside = |a: usize, step: i32| {
        let mut q = v;
        q[a] += step;
        within(q) && is_in(q)
    };
    std::array::from_fn(|a| !inside(a, -1) && !inside(a, 1))
}

/// The gradient (per mm) of `f` at `v` by central differences, except that
/// along an axis across which the structure is one voxel thin (`thin`, and
/// the field falls on both sides) the central difference, which vanishes
/// there, is replaced by the steeper side, as lighting is two-sided. Only
/// there: where a smooth convex surface faces an axis (a forehead seen from
/// the front), the field falls on both sides of its apex too, and the
/// steeper side would tilt its normals one way and the next voxel's the
/// other, a seam along the apex.
fn ridge_gradient(f: &impl Fn([i32; 3]) -> f32, v: [i32; 3], spacing: [f32; 3], thin: [bool; 3]) -> glam::Vec3 {
    let centre = f(v);
    let mut g = [0f32; 3];
    for a in 0..3 {
        let (mut lo, mut hi) = (v, v);
        lo[a] -= 1;
        hi[a] += 1;
        let (below, above) = (centre - f(lo), f(hi) - centre);
        let d = if thin[a] && below > 0.0 && above < 0.0 {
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
    glam::Vec3::from(g)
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
    let signed = |v: f32, inside: bool| scan_value(distance(v), inside);
    let exact: Vec<f32> = with_labels!(&lv.labels, lab => intensity
        .par_iter()
        .zip(lab.par_iter())
        .map(|(&v, &l)| signed(v, is_visible(lv.codebook.label(l.value()) as usize)))
        .collect());
    // Outside the volume reads as the darkest intensity would.
    let outside = if lowest.is_finite() { signed(lowest, false) } else { -1.0 };
    scan_field(lv.dims.as_array(), exact, outside, spacing, smooth_mm)
}

/// The margin of a scan's field at voxels on the wrong side of its
/// threshold: small against any intensity step, yet a normal 16-bit float.
pub(super) const SCAN_MARGIN: f32 = 1e-3;

/// A scan's intensity `value` as a field value: its distance `d` to the
/// nearest threshold (infinite where none), signed and constrained by
/// `inside`.
#[inline]
pub(super) fn scan_value(d: f32, inside: bool) -> f32 {
    let d = if d.is_finite() { d } else { 1.0 };
    constrain(if inside { d } else { -d }, inside, SCAN_MARGIN)
}

/// The field whose values at the voxels are `exact` (a scan's signed
/// distances to its thresholds, constrained to the labels' sign; `outside`
/// beyond the volume), with its cell marks, and normals from the same
/// values filtered by the label maps' normal filter, as a scan's gradient
/// is noisy from voxel to voxel.
pub(super) fn scan_field(
    dims: [usize; 3],
    exact: Vec<f32>,
    outside: f32,
    spacing: [f32; 3],
    smooth_mm: f32,
) -> SurfaceField {
    let values: Vec<f16> = exact.par_iter().map(|&v| f16::from_f32(v)).collect();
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
        let [nx, ny, _] = dims;
        let thin = thin_axes(|q| inside[q[0] as usize + nx * (q[1] as usize + ny * q[2] as usize)], dims, v);
        // Across structures one voxel thin, which the filter thins out, the
        // field's own.
        let field = if thin.contains(&true) { &exact } else { &filtered };
        ridge_gradient(&|q| field.sample(dims, q, outside), v, spacing, thin)
    });
    let mut values = values;
    mark_cells(&mut values, 0, Slices::whole(&inside), None, dims);
    let pages = FieldPages::from_dense(bytemuck::cast_slice(&values), dims, 1);
    SurfaceField { pages, layers: 1, outside, normals, face_insets: [[0.0; 3]; 2] }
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
                        any[a..b].iter_mut().zip(&mut all[a..b]).zip(row).for_each(|((o_any, o_all), &r)| {
                            *o_any |= r;
                            *o_all &= r;
                        });
                    }
                    if b == nx {
                        (any[nx], all[nx]) = (false, false);
                    }
                    // Zipped slices of one length, the voxel's and the
                    // next's, which the compiler packs (indexing by x and
                    // x + 1 it did not).
                    let (x0, x1) = (span.start, span.end);
                    let any_pairs = any[x0..x1].iter().zip(&any[x0 + 1..x1 + 1]);
                    let all_pairs = all[x0..x1].iter().zip(&all[x0 + 1..x1 + 1]);
                    let row = &mut out[nx * y + x0..nx * y + x1];
                    for ((value, (&any0, &any1)), (&all0, &all1)) in row.iter_mut().zip(any_pairs).zip(all_pairs) {
                        let mark = (any0 | any1) & !(all0 & all1);
                        *value = f16::from_bits((value.to_bits() & !1) | mark as u16);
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
    use crate::surface::tests::test_labels;

    /// A mask of `dims` voxels, each in with probability `p` (a fixed
    /// sequence): plates, rods and lone voxels of every kind.
    fn speckled(dims: [usize; 3], p: f32) -> Vec<bool> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        (0..dims.iter().product::<usize>())
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((state >> 40) as f32 / (1u64 << 24) as f32) < p
            })
            .collect()
    }

    #[test]
    fn band_voxels_are_the_mask_voxels_with_an_outside_voxel_in_their_box() {
        // Rows shorter than a word, of whole words, and between.
        let mut passed_over = 0;
        for dims in [[130, 6, 5], [64, 4, 3], [1, 3, 4], [70, 1, 2]] {
            let [nx, ny, nz] = dims;
            let mask = speckled(dims, 0.93);
            let at = |x: i64, y: i64, z: i64| {
                let within = x >= 0 && y >= 0 && z >= 0 && x < nx as i64 && y < ny as i64 && z < nz as i64;
                within && mask[x as usize + nx * (y as usize + ny * z as usize)]
            };
            for planes in [0..nz, 1..nz] {
                let band = band_normals(Slices::whole(&mask), dims, None, planes.clone(), |_| glam::Vec3::X);
                let want: Vec<usize> = (nx * ny * planes.start..nx * ny * planes.end)
                    .filter(|&i| {
                        let v = [i % nx, (i / nx) % ny, i / (nx * ny)].map(|c| c as i64);
                        let boxed =
                            (-1..=1).flat_map(|dz| (-1..=1).flat_map(move |dy| (-1..=1).map(move |dx| [dx, dy, dz])));
                        mask[i] && boxed.into_iter().any(|d| !at(v[0] + d[0], v[1] + d[1], v[2] + d[2]))
                    })
                    .collect();
                assert!(!want.is_empty(), "{dims:?}: no band");
                let visible = mask[nx * ny * planes.start..nx * ny * planes.end].iter().filter(|&&b| b).count();
                passed_over += visible - want.len();
                assert_eq!(band.voxels, want, "band voxels of {dims:?} on slices {planes:?}");
            }
        }
        assert!(passed_over > 0, "every visible voxel is in the band: the test shows little");
    }

    #[test]
    fn the_marked_cells_are_those_with_corners_on_both_sides() {
        // Each cell's 8 corners looked up one by one (beyond the volume is
        // outside), on every run and on the mixed runs alone, from the
        // first slice and from the second (a slab's offset). Values start
        // with arbitrary lowest bits: those passed over keep them.
        let mut marked = 0;
        for dims in [[200, 5, 4], [33, 3, 3], [1, 4, 3]] {
            let [nx, ny, nz] = dims;
            let plane = nx * ny;
            let mut mask = speckled(dims, 0.7);
            // Empty beyond x = 64, so that some runs are not mixed.
            mask.iter_mut().enumerate().filter(|(i, _)| i % nx >= 64).for_each(|(_, b)| *b = false);
            let at = |x: usize, y: usize, z: usize| x < nx && y < ny && z < nz && mask[x + nx * (y + ny * z)];
            let whole = Slices::whole(&mask);
            let mixed = Runs::mixed(&mask, dims, [1, 1, 1]);
            let start: Vec<f16> =
                (0..mask.len()).map(|i| f16::from_bits(0x3800 | i.is_multiple_of(3) as u16)).collect();
            for (runs, z0) in [(None, 0), (Some(&mixed), 0), (None, 1), (Some(&mixed), 1)] {
                let mut values = start.clone();
                mark_cells(&mut values[z0 * plane..], z0, whole, runs, dims);
                for (i, (&got, &was)) in values.iter().zip(&start).enumerate().skip(z0 * plane) {
                    let [x, y, z] = [i % nx, (i / nx) % ny, i / plane];
                    let computed = runs.is_none_or(|r| r.ranges(y, z, nx).any(|s| s.contains(&x)));
                    let corners: Vec<bool> = (0..8).map(|c| at(x + (c & 1), y + (c >> 1 & 1), z + (c >> 2))).collect();
                    let want = if computed {
                        let mark = corners.contains(&true) && corners.contains(&false);
                        marked += mark as usize;
                        f16::from_bits((was.to_bits() & !1) | mark as u16)
                    } else {
                        was
                    };
                    assert_eq!(got.to_bits(), want.to_bits(), "voxel {x} {y} {z} of {dims:?}, runs {}", runs.is_some());
                }
                assert!(values[..z0 * plane] == start[..z0 * plane], "slices before z0 changed");
            }
            let computed_voxels =
                (0..ny * nz).flat_map(|r| mixed.ranges(r % ny, r / ny, nx)).map(|s| s.len()).sum::<usize>();
            assert!(nx < 64 || computed_voxels < mask.len(), "every run of {dims:?} is mixed: the test shows little");
        }
        assert!(marked > 500, "few cells marked ({marked}): the test shows little");
    }

    #[test]
    fn the_field_values_keep_thin_reach_towards_every_neighbour_outside() {
        // The values voxel by voxel, as the rule reads: the filtered mask
        // minus a half, at least THIN_REACH of a voxel from each visible
        // voxel's centre towards each 6-neighbour outside (beyond the
        // volume too), ONE_VOXEL_REACH where the neighbour on the other
        // side is outside too, constrained to the mask's sign. Rows of one
        // and two voxels have no voxel with both x-neighbours in the row.
        let (mut floored, mut across_one_voxel) = (0, 0);
        for dims in [[67, 9, 7], [1, 5, 4], [2, 4, 3]] {
            let [nx, ny, nz] = dims;
            let mask = speckled(dims, 0.6);
            let mut blurred = Slab::default();
            let sigma = [1.1, 0.9, 0.8];
            let whole = Slices::whole(&mask);
            let value = |b: bool| b as u32 as f32;
            blur_planes(whole, value, dims, sigma, 0..nz, None, &mut BlurScratch::default(), &mut blurred);
            let mut values = vec![f16::ZERO; mask.len()];
            mask_values(&mut values, 0, whole, &blurred, &Runs::every(dims), dims);
            for (i, &got) in values.iter().enumerate() {
                let v = [i % nx, (i / nx) % ny, i / (nx * ny)];
                let mut want = blurred.at(i) - 0.5;
                if mask[i] {
                    for a in 0..3 {
                        for step in [-1i64, 1] {
                            let mut q = v.map(|c| c as i64);
                            q[a] += step;
                            let beyond = q[a] < 0 || q[a] >= dims[a] as i64;
                            let j = if beyond { 0 } else { (q[0] + nx as i64 * (q[1] + ny as i64 * q[2])) as usize };
                            if beyond || !mask[j] {
                                let outside = if beyond { -0.5 } else { blurred.at(j) - 0.5 };
                                // Across a one-voxel structure, the face.
                                let mut other = q;
                                other[a] -= 2 * step;
                                let other_out = other[a] < 0
                                    || other[a] >= dims[a] as i64
                                    || !mask[(other[0] + nx as i64 * (other[1] + ny as i64 * other[2])) as usize];
                                let reach = if other_out { ONE_VOXEL_REACH } else { THIN_REACH };
                                let floor = -outside * reach / (1.0 - reach);
                                floored += (floor > want) as usize;
                                across_one_voxel += (floor > want && other_out) as usize;
                                want = want.max(floor);
                            }
                        }
                    }
                }
                let want = f16::from_f32(constrain(want, mask[i], MASK_MARGIN));
                assert_eq!(got.to_bits(), want.to_bits(), "voxel {v:?} of {dims:?}");
            }
        }
        assert!(floored > 50, "the floor rarely applies ({floored}): the test shows little");
        assert!(across_one_voxel > 20, "few one-voxel floors ({across_one_voxel}): the test shows little");
    }

    /// The mean angle (degrees) between the band normals of `field` and
    /// the outward radial direction from `c` (voxel coordinates), over
    /// those within `cos_cone` of a pole (an axis direction) and over the
    /// rest; and how many there were in the cones.
    fn mean_against_radial(field: &SurfaceField, dims: [usize; 3], c: [f32; 3], cos_cone: f32) -> (f32, f32, usize) {
        let (mut poles, mut elsewhere, mut n, mut m) = (0.0f32, 0.0f32, 0, 0);
        for (i, code) in field.normals.iter() {
            let v = [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])];
            let radial = glam::Vec3::from(std::array::from_fn(|a| v[a] as f32 - c[a])).normalize();
            let angle = crate::normals::decode_octahedral(code).dot(radial).clamp(-1.0, 1.0).acos().to_degrees();
            if radial.abs().max_element() > cos_cone {
                poles += angle;
                n += 1;
            } else {
                elsewhere += angle;
                m += 1;
            }
        }
        (poles / n.max(1) as f32, elsewhere / m.max(1) as f32, n)
    }

    #[test]
    fn normals_stay_smooth_where_a_convex_surface_faces_an_axis() {
        // A noisy scan of a ball thresholded at 1000: near each pole the
        // field falls on both sides along the axes across it, as across a
        // one-voxel plate, but nothing there is thin. The normals there
        // are as good as elsewhere (the old rule took one-sided
        // differences there, of the noisy unfiltered field for a scan: a
        // seam along a forehead seen from the front).
        let dims = [40usize, 40, 40];
        let c = [19.5f32; 3];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let intensity: Vec<f32> = (0..dims.iter().product::<usize>())
            .map(|i| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let noise = ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 20.0;
                let v = [i % 40, (i / 40) % 40, i / 1600];
                let r = (0..3).map(|a| (v[a] as f32 - c[a]).powi(2)).sum::<f32>().sqrt();
                1000.0 + 100.0 * (14.0 - r) + noise
            })
            .collect();
        let labels = intensity.iter().map(|&v| (v >= 1000.0) as u16).collect();
        let lv = LabelVolume::new(crate::volume::Dims::new(40, 40, 40), [1.0; 3], labels);
        let field = intensity_field(&lv, &intensity, &[1000.0], &[false, true], [1.0; 3], 1.0);
        let (poles, elsewhere, n) = mean_against_radial(&field, dims, c, 0.97);
        eprintln!("normals against radial: mean {poles:.2} degrees near the poles ({n}), {elsewhere:.2} elsewhere");
        assert!(n > 50, "few normals near the poles: the test shows little");
        // (The old rule: 1.80 degrees near the poles, 0.72 elsewhere.)
        assert!(poles <= elsewhere, "{poles} degrees near the poles, {elsewhere} elsewhere");
        // The same for a label map's filtered mask.
        let field = label_field(&lv, &[false, true], [1.0; 3], 1.0);
        let (poles, elsewhere, _) = mean_against_radial(&field, dims, c, 0.97);
        eprintln!("the mask's: mean {poles:.2} degrees near the poles, {elsewhere:.2} elsewhere");
        // The mask's caps are flat voxel faces, a terrace at their edges:
        // twice as far off as elsewhere (the old rule: 2.45 and 1.07).
        assert!(poles <= 2.1 * elsewhere, "{poles} degrees near the poles, {elsewhere} elsewhere");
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
                &lv.to_vec().iter().map(|&l| visible[l as usize]).collect::<Vec<_>>(),
                dims,
                sigma_voxels(1.3, lv.spacing).map(kernel_radius),
            );
            let flagged = (0..dims[1] * dims[2]).filter(|&r| mixed.any_in_row(r % dims[1], r / dims[1])).count();
            assert!(flagged < dims[1] * dims[2], "every row is mixed: the test shows nothing");
        }
    }
}
