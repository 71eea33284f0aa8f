//! The exact Euclidean distance from each voxel to the nearest voxel of
//! another label (separable, truncated where it can no longer matter,
//! slab by slab), which the `Object` estimator takes the gradient of.

use crate::labels::{Label, LabelVolume};
use crate::with_labels;
use rayon::prelude::*;
use std::ops::Range;

/// Squared distance (mm^2) from each voxel of the slices `planes` to the
/// nearest voxel of another label (outside the volume counts as another
/// label), exact up to `cap` mm and clamped to `cap^2` beyond; slice after
/// slice, x fastest. Only the slices within `cap` of `planes` are read, so
/// a whole-body volume is done a slab at a time. The separable passes stay
/// exact for several labels because a voxel of another label contributes 0
/// to a partial minimum, so each pass masks by "same label as the output
/// voxel".
///
/// The result goes in `out`, and `scratch` holds a pass's values: both are
/// kept from slab to slab by the caller, as each fresh buffer costs a page
/// fault every 4 KiB (2.3 GB of them on a whole-body volume).
pub fn distance_to_other_label(
    lv: &LabelVolume,
    spacing: [f32; 3],
    cap: f32,
    planes: Range<usize>,
    out: &mut Vec<f32>,
    scratch: &mut Vec<f32>,
) {
    with_labels!(&lv.labels, lab => distance_to_other_label_of(lv, lab, spacing, cap, planes, out, scratch))
}

fn distance_to_other_label_of<L: Label>(
    lv: &LabelVolume,
    lab: &[L],
    spacing: [f32; 3],
    cap: f32,
    planes: Range<usize>,
    g: &mut Vec<f32>,
    h: &mut Vec<f32>,
) {
    let d = lv.dims;
    let (nx, ny, nz) = (d.nx, d.ny, d.nz);
    let plane = nx * ny;
    let cap2 = cap * cap;
    // The slices the z pass reads: `planes` widened by its window.
    let kz = ((cap / spacing[2]).ceil() as usize).min(nz);
    let read = planes.start.saturating_sub(kz)..(planes.end + kz).min(nz);
    // Pass x, on the slices read: distance along the row to the nearest
    // other label. Each pass writes every value of its output.
    g.resize(read.len() * plane, 0.0);
    g.par_chunks_mut(nx).zip(lab[read.start * plane..read.end * plane].par_chunks(nx)).for_each(|(out, row)| {
        let dx = spacing[0];
        let mut last: i64 = -1; // position of the last voxel of another label (or the face)
        for x in 0..nx {
            if x > 0 && row[x] != row[x - 1] {
                last = x as i64 - 1;
            }
            out[x] = (x as i64 - last) as f32 * dx;
        }
        let mut next = nx as i64;
        for x in (0..nx).rev() {
            if x + 1 < nx && row[x] != row[x + 1] {
                next = x as i64 + 1;
            }
            let v = ((next - x as i64) as f32 * dx).min(out[x]);
            out[x] = (v * v).min(cap2);
        }
    });
    // Passes y and z: windowed minimum of masked partial distances. `src`
    // holds the slices from `src_z0` on, `out` those from `out_z0` on;
    // `along_z`: the pass runs along z (else y; the stride alone cannot tell
    // them apart when ny is 1).
    let pass = |src: &[f32], src_z0: usize, along_z: bool, step: f32, out: &mut [f32], out_z0: usize| {
        let n = if along_z { nz } else { ny };
        let k_max = ((cap / step).ceil() as i64).min(n as i64);
        out.par_chunks_mut(plane).enumerate().for_each(|(dz, out_plane)| {
            let z = out_z0 + dz;
            for y in 0..ny {
                let pos = if along_z { z } else { y } as i64;
                let out_row = &mut out_plane[y * nx..(y + 1) * nx];
                let at_src = |yy: usize, zz: usize| (zz - src_z0) * plane + yy * nx;
                out_row.copy_from_slice(&src[at_src(y, z)..at_src(y, z) + nx]);
                let here = &lab[z * plane + y * nx..z * plane + (y + 1) * nx];
                for k in -k_max..=k_max {
                    if k == 0 {
                        continue;
                    }
                    let c = (k as f32 * step) * (k as f32 * step);
                    if c >= cap2 {
                        continue;
                    }
                    let p = pos + k;
                    if p < 0 || p >= n as i64 {
                        // Outside the volume: another label at distance |k|.
                        for v in out_row.iter_mut() {
                            *v = if c < *v { c } else { *v };
                        }
                        continue;
                    }
                    let (yy, zz) = if along_z { (y, p as usize) } else { (p as usize, z) };
                    let other = &src[at_src(yy, zz)..at_src(yy, zz) + nx];
                    let other_lab = &lab[zz * plane + yy * nx..zz * plane + (yy + 1) * nx];
                    // Branch-free so that it vectorises.
                    for ((o, (&ov, &ol)), &hl) in out_row.iter_mut().zip(other.iter().zip(other_lab)).zip(here) {
                        let v = if ol == hl { ov } else { 0.0 } + c;
                        *o = if v < *o { v } else { *o };
                    }
                }
            }
        });
    };
    h.resize(read.len() * plane, 0.0);
    pass(g, read.start, false, spacing[1], h, read.start);
    g.truncate(planes.len() * plane);
    pass(h, read.start, true, spacing[2], g, planes.start);
}
