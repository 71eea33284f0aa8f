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
/// surface towards a 6-neighbour outside (label maps): a one-voxel plate
/// stays half a voxel thick.
const THIN_REACH: f32 = 0.25;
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
    use crate::surface::tests::test_labels;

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
}
