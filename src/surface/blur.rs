//! The separable Gaussian filter of the smooth field: a kernel, one pass
//! per axis, and [`blur_planes`], which runs them on a slab of slices,
//! everywhere or only on the [`Runs`] that need it.
//!
//! A label map's filtered mask is constant wherever the filter reads only
//! visible voxels or only others, which is most of a whole-body volume.
//! [`Runs::mixed_within`] says where it is not, in runs of [`RUN`] voxels along
//! x; each pass then computes the runs the next one reads, and nothing
//! else. What it computes it sums in the same order as the full filter, so
//! those values are the same to the bit.

use crate::volume::{Slab, Slices};
use rayon::prelude::*;
use std::ops::Range;
use std::sync::Mutex;

/// The buffers [`blur_planes`] works in, kept from slab to slab: each
/// fresh buffer costs a page fault every 4 KiB.
#[derive(Default)]
pub(super) struct BlurScratch {
    /// A slice filtered along x, one per thread (each slice is filtered
    /// along y next, by the same thread).
    x: Vec<Mutex<Vec<f32>>>,
    y: Vec<f32>,
}

/// A separable Gaussian of `sigma` voxels per axis of `src` (read as
/// `value`; outside the volume counts as zero), on the slices `planes`,
/// into `out`: the x and y passes run on the slices the z pass's window
/// reaches. The buffers are reused from slab to slab as they are (each pass
/// writes all it reads): fresh ones cost page faults and zeroing that took
/// a quarter of the field's time on whole-body volumes.
///
/// With `need`, only its runs of `out` are computed (the others hold
/// whatever the buffers held), and only the runs of the x and y passes
/// they read.
#[allow(clippy::too_many_arguments)]
pub(super) fn blur_planes<T: Copy + Sync>(
    src: Slices<T>,
    value: impl Fn(T) -> f32 + Sync,
    dims: [usize; 3],
    sigma: [f32; 3],
    planes: Range<usize>,
    need: Option<&Runs>,
    scratch: &mut BlurScratch,
    out: &mut Slab,
) {
    let [nx, ny, nz] = dims;
    let plane = nx * ny;
    let kernels = sigma.map(gaussian_kernel);
    let radii = kernels.each_ref().map(|k| k.len() / 2);
    let read = planes.start.saturating_sub(radii[2])..(planes.end + radii[2]).min(nz);
    let len = read.len() * plane;
    scratch.y.resize(len, 0.0);
    scratch.x.resize_with(rayon::current_num_threads(), Default::default);
    // What each pass must compute for the next: the y pass the slices the
    // z pass's window reaches, the x pass the rows the y pass's does.
    let need_y = need.map(|z| z.widened_z(radii[2], 0, read.clone(), nz));
    let need_x = need_y.as_ref().map(|y| y.widened_y(radii[1], 0));
    let src = src.run(read.start * plane, read.len() * plane);
    let rows_x = RowRuns { need: need_x.as_ref(), z0: read.start, dims };
    let rows_y = RowRuns { need: need_y.as_ref(), z0: read.start, dims };
    let xy = [&kernels[0][..], &kernels[1][..]];
    gaussian_passes_xy(src, &value, [rows_x, rows_y], xy, &scratch.x, &mut scratch.y);
    out.values.resize(planes.len() * plane, 0.0);
    out.base = planes.start * plane;
    gaussian_pass_z(&scratch.y, read.start, RowRuns { need, z0: planes.start, dims }, &kernels[2], &mut out.values);
}

/// A normalised Gaussian of standard deviation `sigma` (voxels), three
/// sigmas to either side.
pub(super) fn gaussian_kernel(sigma: f32) -> Vec<f32> {
    let r = (3.0 * sigma).ceil().max(1.0) as i32;
    let w: Vec<f32> = (-r..=r).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f32 = w.iter().sum();
    w.into_iter().map(|x| x / sum).collect()
}

/// How far [`gaussian_kernel`] reaches to either side, in voxels.
pub(super) fn kernel_radius(sigma: f32) -> usize {
    gaussian_kernel(sigma).len() / 2
}

/// The rows of a pass's output, from slice `z0` on, and the x ranges of
/// each that it computes: all of it, or the runs of `need`.
#[derive(Clone, Copy)]
struct RowRuns<'a> {
    need: Option<&'a Runs>,
    z0: usize,
    dims: [usize; 3],
}

impl RowRuns<'_> {
    /// Whether anything is computed on output row `row`.
    #[inline]
    fn any(&self, row: usize) -> bool {
        let ny = self.dims[1];
        self.need.is_none_or(|runs| runs.any_in_row(row % ny, self.z0 + row / ny))
    }

    /// Calls `f` with each x range to compute on output row `row`.
    #[inline]
    fn each(&self, row: usize, mut f: impl FnMut(Range<usize>)) {
        let [nx, ny, _] = self.dims;
        match self.need {
            None => f(0..nx),
            Some(runs) => runs.ranges(row % ny, self.z0 + row / ny, nx).for_each(f),
        }
    }
}

/// The filters along x and y, slice by slice, from `src` (read as `value`)
/// into `out`; outside the volume counts as zero. Each slice's rows are
/// filtered along x into the thread's slice of `x`, then the slice along y
/// while they are still in cache.
fn gaussian_passes_xy<T: Copy + Sync>(
    src: &[T],
    value: &(impl Fn(T) -> f32 + Sync),
    [rows_x, rows_y]: [RowRuns; 2],
    [kernel_x, kernel_y]: [&[f32]; 2],
    x: &[Mutex<Vec<f32>>],
    out: &mut [f32],
) {
    let [nx, ny, _] = rows_x.dims;
    let r = kernel_x.len() / 2;
    let plane = nx * ny;
    out.par_chunks_mut(plane).zip(src.par_chunks(plane)).enumerate().for_each_init(
        // A row's values between r zeros on either side (outside the
        // volume), so that tap k of output x reads padded[x + k].
        || vec![0f32; nx + 2 * r],
        |padded, (z, (o, s))| {
            let mut x_slice = x[rayon::current_thread_index().unwrap_or(0) % x.len()].lock().expect("not poisoned");
            // Each pass writes all that the next reads.
            x_slice.resize(plane, 0.0);
            for (y, (x_row, row)) in x_slice.chunks_mut(nx).zip(s.chunks(nx)).enumerate() {
                filter_row_x(row, value, rows_x, y + ny * z, kernel_x, padded, x_row);
            }
            filter_slice_y(&x_slice, rows_y, z, kernel_y, o);
        },
    );
}

/// The filter along x of row `i` (`row`, read as `value`) into `out`, tap
/// by tap across the row, so that it vectorises; each output sums its taps
/// in the same order as a window would.
fn filter_row_x<T: Copy>(
    row: &[T],
    value: &impl Fn(T) -> f32,
    rows: RowRuns,
    i: usize,
    kernel: &[f32],
    padded: &mut [f32],
    out: &mut [f32],
) {
    let r = kernel.len() / 2;
    if rows.need.is_none() && row.iter().all(|&v| value(v) == 0.0) {
        out.fill(0.0);
        return; // most rows of a label map's mask are empty
    }
    if !rows.any(i) {
        return;
    }
    // Read once, not once a tap.
    padded[r..r + row.len()].iter_mut().zip(row).for_each(|(a, &b)| *a = value(b));
    rows.each(i, |span| {
        let (from, to) = (span.start, span.end);
        let taps = kernel.iter().enumerate().map(|(k, &w)| (w, &padded[from + k..to + k]));
        weighted_sum(&mut out[span], taps);
    });
}

/// The filter along y of slice `z` (`src`) into `out`.
fn filter_slice_y(src: &[f32], rows: RowRuns, z: usize, kernel: &[f32], out: &mut [f32]) {
    let [nx, ny, _] = rows.dims;
    let busy = busy_rows(src, nx, rows.need.is_some());
    for y in 0..ny {
        rows.each(y + ny * z, |span| {
            let taps = axis_taps(kernel, y, ny, src, nx, &busy, |q| q, span.clone());
            weighted_sum(&mut out[y * nx + span.start..y * nx + span.end], taps);
        });
    }
}

/// The filter along z into the slices from `rows.z0` on (`out`), from the
/// slices of `src` from `src_z0` on (all that the window reaches); outside
/// the volume counts as zero.
fn gaussian_pass_z(src: &[f32], src_z0: usize, rows: RowRuns, kernel: &[f32], out: &mut [f32]) {
    let [nx, ny, nz] = rows.dims;
    let busy = busy_rows(src, nx, rows.need.is_some());
    // A few slices at a time, row by row across them: the rows each output
    // row reads are read again by the same row of the next slices while
    // they are still in cache, not a whole slice later.
    let plane = nx * ny;
    out.par_chunks_mut((Z_TILE * plane).max(1)).enumerate().for_each(|(tile, o)| {
        let mut slices: Vec<&mut [f32]> = o.chunks_mut(plane.max(1)).collect();
        for y in 0..ny {
            for (dz, slice) in slices.iter_mut().enumerate() {
                let row = y + ny * (tile * Z_TILE + dz);
                let z = rows.z0 + tile * Z_TILE + dz;
                let o = &mut slice[y * nx..(y + 1) * nx];
                rows.each(row, |span| {
                    let taps = axis_taps(kernel, z, nz, src, nx, &busy, |q| y + ny * (q - src_z0), span.clone());
                    weighted_sum(&mut o[span], taps);
                });
            }
        }
    });
}

/// Per row (along x) of `src`, whether it holds anything: the others add
/// nothing, and the taps leave them out. After a sparse pass, every row
/// (only the rows it computed are read).
fn busy_rows(src: &[f32], nx: usize, sparse: bool) -> Vec<bool> {
    if sparse {
        return vec![true; src.len() / nx.max(1)];
    }
    src.par_chunks(nx.max(1)).map(|row| row.iter().any(|&v| v != 0.0)).collect()
}

/// The taps of `kernel` about position `at` of an axis `n` long, in order:
/// each weight with the columns `span` of the row of `src` (rows `nx`
/// long) that `row_of` gives for position q. Positions beyond the volume
/// (zeros) and rows that are not `busy` are left out.
#[allow(clippy::too_many_arguments)]
fn axis_taps<'a>(
    kernel: &'a [f32],
    at: usize,
    n: usize,
    src: &'a [f32],
    nx: usize,
    busy: &'a [bool],
    row_of: impl Fn(usize) -> usize + Clone + 'a,
    span: Range<usize>,
) -> impl Iterator<Item = (f32, &'a [f32])> + Clone + 'a {
    let r = kernel.len() / 2;
    kernel.iter().enumerate().filter_map(move |(k, &w)| {
        let q = (at + k).checked_sub(r).filter(|&q| q < n)?;
        let row = row_of(q);
        busy[row].then(|| (w, &src[nx * row + span.start..nx * row + span.end]))
    })
}

/// Output slices [`gaussian_pass_z`] makes together.
const Z_TILE: usize = 4;

/// `out` = the sum of `w * values` over `taps` (a weight and values as
/// long as `out`), in the taps' order, as a loop tap by tap adding into
/// `out` would make it, to the bit; blocks of outputs at a time summed in
/// registers, rather than through memory once a tap. The taps are gathered
/// once, not once a block (runs are often a block or two long).
#[inline]
fn weighted_sum<'a>(out: &mut [f32], taps: impl Iterator<Item = (f32, &'a [f32])> + Clone) {
    let mut gathered = [(0f32, &[][..]); MAX_TAPS];
    let mut n = 0;
    for tap in taps.clone() {
        if n == MAX_TAPS {
            return weighted_sum_gathered(out, taps);
        }
        gathered[n] = tap;
        n += 1;
    }
    weighted_sum_gathered(out, gathered[..n].iter().copied())
}

/// Taps [`weighted_sum`] gathers on the stack, at most; wider kernels are
/// walked as they come.
const MAX_TAPS: usize = 32;

/// [`weighted_sum`] of taps that are cheap to walk again: whole blocks,
/// then blocks of [`NARROW_BLOCK`], then one output at a time.
#[inline(always)]
fn weighted_sum_gathered<'a>(out: &mut [f32], taps: impl Iterator<Item = (f32, &'a [f32])> + Clone) {
    let wide = out.len() / BLOCK * BLOCK;
    let narrow = out.len() / NARROW_BLOCK * NARROW_BLOCK;
    sum_blocks::<BLOCK>(&mut out[..wide], 0, taps.clone());
    sum_blocks::<NARROW_BLOCK>(&mut out[wide..narrow], wide, taps.clone());
    sum_blocks::<1>(&mut out[narrow..], narrow, taps);
}

/// [`weighted_sum`] into `out`, a whole number of blocks of `N` from
/// position `from` of the taps' values on.
#[inline(always)]
fn sum_blocks<'a, const N: usize>(out: &mut [f32], from: usize, taps: impl Iterator<Item = (f32, &'a [f32])> + Clone) {
    for (j, block) in out.chunks_exact_mut(N).enumerate() {
        let at = from + j * N;
        let mut acc = [0f32; N];
        for (w, values) in taps.clone() {
            let values: &[f32; N] = values[at..at + N].try_into().expect("a whole block");
            for (a, &v) in acc.iter_mut().zip(values) {
                *a += w * v;
            }
        }
        block.copy_from_slice(&acc);
    }
}

/// Voxels along x in one run of [`Runs`].
pub(super) const RUN: usize = 32;

/// Outputs [`weighted_sum`] sums in registers at once; and, for what is
/// left of a span, a quarter of that.
const BLOCK: usize = 32;
const NARROW_BLOCK: usize = 8;

/// Per row (y, z) of some slices, a flag per run of [`RUN`] voxels along x
/// (the last run of a row may be shorter): which runs a pass must compute.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Runs {
    per_row: usize,
    ny: usize,
    /// The first slice these rows are on.
    z0: usize,
    flags: Vec<u8>,
}

/// The flags of [`Runs::mixed_within`] before they are combined.
const HOLDS_IN: u8 = 1;
const HOLDS_OUT: u8 = 2;

impl Runs {
    /// Per run of `inside` (a mask of `dims` voxels): whether it holds
    /// voxels of the mask, others, or both; what [`Runs::mixed_within`]
    /// reads.
    #[cfg(test)]
    pub(super) fn sides(inside: &[bool], dims: [usize; 3]) -> Runs {
        Runs::sides_with(dims, |at, row| row.copy_from_slice(&inside[at..at + row.len()]))
    }

    /// The sides of the mask (as `Runs::sides` gives in tests) whose row
    /// from voxel index `at` on `fill_row(at, row)` writes.
    pub(super) fn sides_with(dims: [usize; 3], fill_row: impl Fn(usize, &mut [bool]) + Sync) -> Runs {
        let [nx, ny, nz] = dims;
        let per_row = nx.div_ceil(RUN).max(1);
        let mut flags = vec![0u8; per_row * ny * nz];
        flags.par_chunks_mut(per_row).enumerate().for_each_init(
            || vec![false; nx],
            |row, (r, out)| {
                fill_row(r * nx, row);
                for (f, run) in out.iter_mut().zip(row.chunks(RUN)) {
                    let ins = run.iter().filter(|&&b| b).count();
                    *f = if ins > 0 { HOLDS_IN } else { 0 } | if ins < run.len() { HOLDS_OUT } else { 0 };
                }
            },
        );
        Runs { per_row, ny, z0: 0, flags }
    }

    /// From the [`Runs::sides_with`] of a volume `nx` voxels wide: the runs
    /// whose box filter of `radius` voxels per axis reads both voxels of
    /// the mask and others (beyond the volume is outside), where a filtered
    /// mask is not constant. The others read as 0 or as the kernel's sum.
    pub(super) fn mixed_within(&self, nx: usize, radius: [usize; 3]) -> Runs {
        let per_row = self.per_row;
        let mut flags = vec![0u8; self.flags.len()];
        flags.par_chunks_mut(per_row).zip(self.flags.par_chunks(per_row)).for_each(|(out, own)| {
            // The runs each run's window reaches along x, and beyond the
            // volume's faces.
            for (s, f) in out.iter_mut().enumerate() {
                let lo = (s * RUN) as i64 - radius[0] as i64;
                let hi = ((s + 1) * RUN).min(nx) as i64 - 1 + radius[0] as i64;
                let edge = if lo < 0 || hi >= nx as i64 { HOLDS_OUT } else { 0 };
                let (a, b) = (lo.max(0) as usize / RUN, (hi.min(nx as i64 - 1) as usize) / RUN);
                *f = own[a..=b].iter().fold(edge, |acc, &g| acc | g);
            }
        });
        let nz = self.planes().end;
        let runs = Runs { flags, ..*self }.widened_y(radius[1], HOLDS_OUT);
        let mut runs = runs.widened_z(radius[2], HOLDS_OUT, 0..nz, nz);
        runs.flags.par_iter_mut().for_each(|f| *f = (*f == HOLDS_IN | HOLDS_OUT) as u8);
        runs
    }

    /// [`Runs::mixed_within`] of the runs of `inside`.
    #[cfg(test)]
    pub(super) fn mixed(inside: &[bool], dims: [usize; 3], radius: [usize; 3]) -> Runs {
        Runs::sides(inside, dims).mixed_within(dims[0], radius)
    }

    /// Every run of a volume: the full filter.
    #[cfg(test)]
    pub(super) fn every(dims: [usize; 3]) -> Runs {
        let per_row = dims[0].div_ceil(RUN).max(1);
        Runs { per_row, ny: dims[1], z0: 0, flags: vec![1; per_row * dims[1] * dims[2]] }
    }

    /// The slices these rows are on.
    fn planes(&self) -> Range<usize> {
        self.z0..self.z0 + self.flags.len() / (self.per_row * self.ny).max(1)
    }

    /// The flags of row (y, z).
    #[inline]
    fn row(&self, y: usize, z: usize) -> &[u8] {
        let at = self.per_row * (y + self.ny * (z - self.z0));
        &self.flags[at..at + self.per_row]
    }

    /// Whether any run of row (y, z) is flagged.
    #[inline]
    pub(super) fn any_in_row(&self, y: usize, z: usize) -> bool {
        self.row(y, z).iter().any(|&f| f != 0)
    }

    /// The x ranges of the flagged runs of row (y, z) (of `nx` voxels),
    /// neighbours merged.
    #[inline]
    pub(super) fn ranges(&self, y: usize, z: usize, nx: usize) -> impl Iterator<Item = Range<usize>> + '_ {
        let row = self.row(y, z);
        let mut s = 0;
        std::iter::from_fn(move || {
            while s < row.len() && row[s] == 0 {
                s += 1;
            }
            if s == row.len() {
                return None;
            }
            let start = s;
            while s < row.len() && row[s] != 0 {
                s += 1;
            }
            Some(start * RUN..(s * RUN).min(nx))
        })
    }

    /// Each run's flags ORed with those of the runs up to `r` rows away
    /// along y, and with `edge` where that reaches beyond the volume.
    fn widened_y(&self, r: usize, edge: u8) -> Runs {
        let (per_row, ny) = (self.per_row, self.ny);
        let mut flags = vec![0u8; self.flags.len()];
        flags.par_chunks_mut(per_row * ny).zip(self.flags.par_chunks(per_row * ny)).for_each(|(out, p)| {
            for y in 0..ny {
                let o = &mut out[y * per_row..(y + 1) * per_row];
                if y < r || y + r >= ny {
                    o.fill(edge);
                }
                for yy in y.saturating_sub(r)..(y + r + 1).min(ny) {
                    o.iter_mut().zip(&p[yy * per_row..(yy + 1) * per_row]).for_each(|(a, &b)| *a |= b);
                }
            }
        });
        Runs { flags, ..*self }
    }

    /// On the slices `planes`, each run's flags ORed with those of the
    /// runs up to `r` slices away along z (these runs cover them, clipped
    /// to the volume's `nz` slices), and with `edge` where that reaches
    /// beyond the volume.
    fn widened_z(&self, r: usize, edge: u8, planes: Range<usize>, nz: usize) -> Runs {
        let plane = self.per_row * self.ny;
        let mut flags = vec![0u8; planes.len() * plane];
        let have = self.planes();
        flags.par_chunks_mut(plane.max(1)).enumerate().for_each(|(dz, out)| {
            let z = planes.start + dz;
            if z < r || z + r >= nz {
                out.fill(edge);
            }
            for zz in z.saturating_sub(r)..(z + r + 1).min(nz) {
                assert!(have.contains(&zz), "slice {zz} is not in the runs' {have:?}");
                let at = (zz - self.z0) * plane;
                out.iter_mut().zip(&self.flags[at..at + plane]).for_each(|(a, &b)| *a |= b);
            }
        });
        Runs { flags, z0: planes.start, ..*self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kernel_is_normalised() {
        let k = gaussian_kernel(1.3);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(k.len(), 9);
    }

    #[test]
    fn weighted_sums_are_the_tap_by_tap_sums_to_the_bit() {
        // Lengths across whole blocks, blocks of 8 and what is left; tap
        // counts up to and past what is gathered on the stack.
        let mut seed = 12345u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32
        };
        for taps in [1, 7, 17, MAX_TAPS, MAX_TAPS + 3] {
            for len in [0, 1, 7, 8, 9, 31, 32, 33, 40, 47, 64, 77, 96] {
                let values: Vec<Vec<f32>> = (0..taps).map(|_| (0..len).map(|_| next() - 0.3).collect()).collect();
                let weights: Vec<f32> = (0..taps).map(|_| next()).collect();
                let mut want = vec![0f32; len];
                for (w, v) in weights.iter().zip(&values) {
                    want.iter_mut().zip(v).for_each(|(a, &v)| *a += w * v);
                }
                let mut got = vec![f32::NAN; len];
                weighted_sum(&mut got, weights.iter().copied().zip(values.iter().map(|v| &v[..])));
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{taps} taps, {len} values");
            }
        }
    }

    /// A mask of a ball and a slab touching the volume's low x face, with
    /// anisotropic radii, for the sparse filter's tests.
    fn test_mask(dims: [usize; 3]) -> Vec<bool> {
        let [nx, ny, nz] = dims;
        (0..nx * ny * nz)
            .map(|i| {
                let (x, y, z) = ((i % nx) as f32, ((i / nx) % ny) as f32, (i / (nx * ny)) as f32);
                let ball = (x - 70.0).powi(2) + (y - 20.0).powi(2) + ((z - 14.0) * 1.5).powi(2) < 100.0;
                ball || (x < 3.0 && y > 30.0)
            })
            .collect()
    }

    #[test]
    fn a_run_is_mixed_where_its_window_holds_both_sides() {
        let dims = [100, 41, 29];
        let inside = test_mask(dims);
        let radius = [5, 2, 3];
        let runs = Runs::mixed(&inside, dims, radius);
        let [nx, ny, nz] = dims.map(|d| d as i64);
        // Whether the box of x in `xs` and the radii along y and z around
        // (y, z) holds voxels of both sides (beyond the volume is out).
        let both_sides = |xs: Range<i64>, y: i64, z: i64| {
            let (mut ins, mut outs) = (false, false);
            for x in xs {
                for yy in y - 2..=y + 2 {
                    for zz in z - 3..=z + 3 {
                        let held = x >= 0 && yy >= 0 && zz >= 0 && x < nx && yy < ny && zz < nz;
                        let v = held && inside[(x + nx * (yy + ny * zz)) as usize];
                        ins |= v;
                        outs |= !v;
                    }
                }
            }
            ins && outs
        };
        for z in 0..nz {
            for y in 0..ny {
                for (s, &flag) in runs.row(y as usize, z as usize).iter().enumerate() {
                    let (x0, x1) = ((s * RUN) as i64, ((s + 1) * RUN).min(nx as usize) as i64);
                    // Flagged where the window holds both sides; and, since
                    // whole runs are read, never where the window widened
                    // to the runs it touches does not.
                    if both_sides(x0 - 5..x1 + 5, y, z) {
                        assert_eq!(flag, 1, "run {s} of row {y} {z}");
                    }
                    let (w0, w1) = (
                        ((x0 - 5).max(0) / RUN as i64) * RUN as i64,
                        ((x1 + 5).min(nx) as usize).next_multiple_of(RUN) as i64,
                    );
                    if flag == 1 {
                        assert!(both_sides(w0.min(x0 - 5)..w1.max(x1 + 5), y, z), "run {s} of row {y} {z}");
                    }
                }
            }
        }
        assert!(runs.flags.contains(&0) && runs.flags.contains(&1));
    }

    #[test]
    fn the_filter_equals_a_plain_convolution_to_the_bit() {
        // 100 voxels along x: blocks of RUN and a rest.
        let dims = [100, 41, 29];
        let [nx, ny, nz] = dims;
        let inside = test_mask(dims);
        let sigma = [1.7, 0.9, 1.2];
        let mut dense = Slab::default();
        let src = Slices::whole(&inside);
        blur_planes(src, |b: bool| b as u32 as f32, dims, sigma, 0..nz, None, &mut BlurScratch::default(), &mut dense);
        // One axis at a time, each output summing its taps in order from
        // zero, outside the volume left out.
        let mut values: Vec<f32> = inside.iter().map(|&b| b as u32 as f32).collect();
        for (axis, &s) in sigma.iter().enumerate() {
            let kernel = gaussian_kernel(s);
            let r = (kernel.len() / 2) as i64;
            let stride = [1, nx, nx * ny][axis];
            let filtered = (0..values.len())
                .map(|i| {
                    let at = [i % nx, (i / nx) % ny, i / (nx * ny)][axis] as i64;
                    let mut sum = 0f32;
                    for (k, &w) in kernel.iter().enumerate() {
                        let q = at + k as i64 - r;
                        if q >= 0 && q < dims[axis] as i64 {
                            sum += w * values[(i as i64 + (q - at) * stride as i64) as usize];
                        }
                    }
                    sum
                })
                .collect();
            values = filtered;
        }
        for (i, v) in values.iter().enumerate() {
            assert_eq!(dense.at(i).to_bits(), v.to_bits(), "voxel {i}");
        }
        assert!(values.iter().any(|&v| v > 0.0 && v < 1.0));
    }

    #[test]
    fn a_sparse_filter_computes_its_runs_to_the_bit() {
        let dims = [100, 41, 29];
        let inside = test_mask(dims);
        let mask = |b: bool| b as u32 as f32;
        let sigma = [1.7, 0.9, 1.2];
        let radius = sigma.map(kernel_radius);
        let need = Runs::mixed(&inside, dims, radius);
        let plane = dims[0] * dims[1];
        let src = Slices::whole(&inside);
        for planes in [0..dims[2], 3..17, 20..29] {
            let (mut dense, mut sparse) = (Slab::default(), Slab::default());
            blur_planes(src, mask, dims, sigma, planes.clone(), None, &mut BlurScratch::default(), &mut dense);
            // Scratch holding garbage, as it does from a slab before.
            let mut scratch = BlurScratch {
                x: (0..2).map(|_| Mutex::new(vec![7.0; plane])).collect(),
                y: vec![7.0; 3 * dims[0] * dims[1] * dims[2]],
            };
            blur_planes(src, mask, dims, sigma, planes.clone(), Some(&need), &mut scratch, &mut sparse);
            let (mut computed, mut constant) = (0, 0);
            for i in planes.start * plane..planes.end * plane {
                let (x, y, z) = (i % dims[0], (i / dims[0]) % dims[1], i / plane);
                if need.row(y, z)[x / RUN] == 1 {
                    assert_eq!(dense.at(i).to_bits(), sparse.at(i).to_bits(), "voxel {x} {y} {z}");
                    computed += 1;
                } else {
                    // Constant: no visible voxel near, or nothing else.
                    let v = dense.at(i);
                    assert!(v == 0.0 || (v - 1.0).abs() < 1e-5, "voxel {x} {y} {z}: {v}");
                    assert_eq!(v == 0.0, !inside[i]);
                    constant += 1;
                }
            }
            assert!(computed > 0 && constant > 0, "{computed} {constant}");
        }
    }
}
