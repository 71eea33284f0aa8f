//! Isodose surfaces on a label map (`--dose RD.dcm --isodose 30,50`): a
//! dose grid put on the labels' grid by where both lie in the patient,
//! each level's region (the voxels whose dose, interpolated trilinearly,
//! is at or over it) added as a label of its own, `30 Gy` (`30` for a
//! relative dose), after the file's labels.
//!
//! A voxel has one label, and regions overlap: where a level's region
//! meets an object of the label map, the smaller of the two is drawn, as
//! structures of a structure set are. So the organs and targets inside an
//! isodose stay whole and show through it when it is faded, an organ that
//! crosses it is drawn where it does, and the isodoses replace the body
//! outline (larger than all of them). Higher levels lie inside lower ones
//! and are smaller: each voxel gets the highest level it reaches.
//!
//! Both grids must be placed by their files (DICOM series, SEGs, structure
//! sets and dose grids are, NIfTI files with an sform or a qform, as
//! dcm2niix writes a CT, NRRD files with a space origin, as 3D Slicer
//! writes a segmentation, MetaImage files with an Offset, as ITK writes
//! them, and MGH files with goodRASFlag), in one Frame of Reference where both name
//! theirs, and share the patient's axes, as a planning
//! CT's and its dose grid's do: voxel centres are taken at their places
//! along the LPS axes, so an oblique grid is drawn as its nearest
//! axis-aligned one, as everywhere in surfcast.

use crate::io::colors::LabelEntry;
use crate::labels::LabelVolume;
use crate::volume::{Dims, Samples, Volume};
use anyhow::{bail, Result};
use rayon::prelude::*;

/// The labels with the isodoses of `dose` at `levels` (increasing) added
/// after the largest label, and the names and colours of those labels.
/// `origin` is where the labels' first voxel lies (LPS mm), in Frame of
/// Reference `frame` where the file names it; the dose grid says its own,
/// and must be in the same one.
pub fn add_isodoses(
    labels: &LabelVolume,
    (origin, frame): ([f64; 3], Option<&str>),
    dose: &Volume,
    levels: &[f64],
) -> Result<(LabelVolume, Vec<LabelEntry>, Vec<String>)> {
    let Some(dose_origin) = dose.meta.origin else {
        bail!("its place in the patient is not known (an RT dose grid's file gives it)");
    };
    if let (Some(labels_frame), Some(dose_frame)) = (frame, dose.meta.frame_of_reference.as_deref()) {
        if labels_frame != dose_frame {
            bail!(
                "its Frame of Reference ({dose_frame}) is not the label map's ({labels_frame}): a dose grid is drawn on the scan it was planned on"
            );
        }
    }
    if levels.is_empty() || levels.windows(2).any(|w| w[0] >= w[1]) {
        bail!("--isodose needs increasing levels");
    }
    let stats = labels.stats();
    let first = stats.len() as u64;
    if first + levels.len() as u64 > u16::MAX as u64 + 1 {
        bail!("{} labels and {} isodoses are over the 65535 labels a volume may have", first - 1, levels.len());
    }
    // Gy, or none for a relative dose.
    let unit = dose.meta.unit.as_deref().map_or(String::new(), |u| format!(" {u}"));
    // A dose grid's doses are float32 already: no copy of them.
    let doses = match &dose.samples {
        Samples::F32(v) => std::borrow::Cow::Borrowed(&v[..]),
        other => std::borrow::Cow::Owned(other.to_f32()),
    };
    let on_grid = DoseOnGrid::new(labels.dims, labels.spacing, origin, dose, dose_origin, &doses);
    // The highest level each voxel reaches (0 for none), level k from 1.
    let plane = labels.dims.nx * labels.dims.ny;
    let mut reached = vec![0u16; labels.dims.len()];
    let largest = reached
        .par_chunks_mut(plane.max(1))
        .enumerate()
        .map(|(z, out)| {
            let mut largest = 0f32;
            for (i, r) in out.iter_mut().enumerate() {
                let d = on_grid.at([i % labels.dims.nx, i / labels.dims.nx, z]);
                largest = largest.max(d);
                *r = levels.iter().take_while(|&&l| d as f64 >= l).count() as u16;
            }
            largest
        })
        .reduce(|| 0.0, f32::max);
    let mut at_or_over = vec![0u64; levels.len() + 1];
    for &r in &reached {
        at_or_over[r as usize] += 1;
    }
    // Voxels at or over level k: those reaching k or a higher level.
    for k in (1..levels.len()).rev() {
        at_or_over[k] += at_or_over[k + 1];
    }
    if at_or_over[1] == 0 {
        bail!(
            "no voxel of the label map gets {}{unit} or more (its largest dose there is {largest:.1}{unit})",
            levels[0]
        );
    }
    let count = |l: u16| stats.get(l as usize).map_or(0, |s| s.count);
    let mut merged = labels.to_vec();
    merged.par_iter_mut().zip(reached.par_iter()).for_each(|(l, &k)| {
        // The smaller region wins: the isodose over the object there, or
        // the object over it (the background is no object).
        if k > 0 && (*l == 0 || at_or_over[k as usize] < count(*l)) {
            *l = (first + k as u64 - 1) as u16;
        }
    });
    let names = levels
        .iter()
        .enumerate()
        .map(|(k, &level)| LabelEntry {
            label: (first + k as u64) as u32,
            name: Some(format!("{level}{unit}")),
            color: Some(dose_colour(k, levels.len())),
            visible: true,
            opacity: None,
        })
        .collect();
    let warnings = levels
        .iter()
        .zip(&at_or_over[1..])
        .filter(|(_, &n)| n == 0)
        .map(|(level, _)| format!("no voxel of the label map gets {level}{unit} or more: that isodose is empty"))
        .collect();
    Ok((LabelVolume::new(labels.dims, labels.spacing, merged), names, warnings))
}

/// The colour of isodose k of n, low to high: from blue through green and
/// yellow to red, as planning systems colour their isodose lines.
fn dose_colour(k: usize, n: usize) -> [u8; 3] {
    const RAMP: [[f32; 3]; 5] =
        [[40., 90., 255.], [0., 200., 220.], [60., 210., 60.], [255., 220., 0.], [240., 30., 30.]];
    let t = if n <= 1 { 1.0 } else { k as f32 / (n - 1) as f32 } * (RAMP.len() - 1) as f32;
    let i = (t as usize).min(RAMP.len() - 2);
    let f = t - i as f32;
    std::array::from_fn(|c| (RAMP[i][c] + (RAMP[i + 1][c] - RAMP[i][c]) * f).round() as u8)
}

/// A dose grid sampled at the voxel centres of a label map's grid.
struct DoseOnGrid<'a> {
    /// Per axis, for each of the label map's voxel planes: the dose grid's
    /// lower neighbour plane and the weight of the upper one; `None` beyond
    /// the dose grid's voxel centres. (The grids share their axes, so this
    /// is worked out once per plane, not per voxel.)
    along: [Vec<Option<(usize, f32)>>; 3],
    dims: Dims,
    doses: &'a [f32],
}

impl<'a> DoseOnGrid<'a> {
    fn new(
        labels: Dims,
        spacing: [f32; 3],
        origin: [f64; 3],
        dose: &Volume,
        dose_origin: [f64; 3],
        doses: &'a [f32],
    ) -> Self {
        let (sides, n) = (labels.as_array(), dose.dims.as_array());
        let along = std::array::from_fn(|a| {
            let start = (origin[a] - dose_origin[a]) / dose.spacing[a] as f64;
            let step = spacing[a] as f64 / dose.spacing[a] as f64;
            let last = (n[a] - 1) as f64;
            (0..sides[a])
                .map(|i| {
                    let u = start + step * i as f64;
                    // Within a millionth of a voxel of the last plane is on it.
                    (u >= -1e-6 && u <= last + 1e-6).then(|| {
                        let u = u.clamp(0.0, last);
                        let base = (u.floor() as usize).min(n[a].saturating_sub(2));
                        (base, (u - base as f64) as f32)
                    })
                })
                .collect()
        });
        DoseOnGrid { along, dims: dose.dims, doses }
    }

    /// The dose at the centre of label voxel `v`, interpolated trilinearly
    /// between the dose grid's voxel centres; 0 beyond them, where the plan
    /// gave no dose.
    fn at(&self, v: [usize; 3]) -> f32 {
        let (Some(x), Some(y), Some(z)) = (self.along[0][v[0]], self.along[1][v[1]], self.along[2][v[2]]) else {
            return 0.0;
        };
        let (base, frac) = ([x.0, y.0, z.0], [x.1, y.1, z.1]);
        let n = self.dims.as_array();
        let mut sum = 0.0;
        for corner in 0..8 {
            let mut w = 1.0;
            let mut idx = [0usize; 3];
            for a in 0..3 {
                let up = (corner >> a) & 1 == 1;
                idx[a] = (base[a] + up as usize).min(n[a] - 1);
                w *= if up { frac[a] } else { 1.0 - frac[a] };
            }
            if w > 0.0 {
                sum += w * self.doses[self.dims.index(idx[0], idx[1], idx[2])];
            }
        }
        sum
    }
}
