//! RT Dose: a treatment plan's dose grid (RTDOSE, `RD.*.dcm`), as planning
//! systems export it beside the planning CT and its structure set. One
//! file: its frames are the grid's planes, placed along the normal of Image
//! Orientation (Patient) by the Grid Frame Offset Vector (PS3.3 C.8.8.3.2),
//! from Image Position (Patient); a pixel times Dose Grid Scaling is the
//! dose, in Gy (Dose Units GY) or relative to a reference (RELATIVE).
//!
//! Read as an intensity volume in those units, so that `--threshold 20,50`
//! draws the 20 and 50 Gy isodose surfaces (labels named `20 Gy`, `50 Gy`)
//! and `info --threshold` gives the voxels at or over each dose. Pixels: uncompressed, 16 or 32 bits,
//! unsigned, or signed (a dose difference, Dose Type ERROR). Planes must be
//! evenly spaced, as a series' slices must: the grid is not resampled, and
//! an uneven one is an error naming its widest gap. The dose is not put on
//! the CT's grid (a dose grid is coarser, and covers a part of it).

use super::groups::frame_count;
use super::{cross, dot, quoted, syntax_name, unit, Coding, Elements, PixelFormat, Tag};
use super::{FRAME_OF_REFERENCE_UID, IMAGE_ORIENTATION, IMAGE_POSITION, PIXEL_DATA, PIXEL_SPACING};
use super::{SERIES_DESCRIPTION, SLICE_THICKNESS};
use crate::io::orient::{ras_to_lps, reorient};
use crate::volume::{Dims, ReadLimits, Samples, Volume, VolumeMeta};
use anyhow::{bail, Context, Result};
use rayon::prelude::*;

/// RT Dose Storage.
pub(super) const RT_DOSE_STORAGE: &str = "1.2.840.10008.5.1.4.1.1.481.2";

const DOSE_UNITS: Tag = (0x3004, 0x0002);
const DOSE_TYPE: Tag = (0x3004, 0x0004);
const DOSE_SUMMATION_TYPE: Tag = (0x3004, 0x000a);
const GRID_FRAME_OFFSET_VECTOR: Tag = (0x3004, 0x000c);
const DOSE_GRID_SCALING: Tag = (0x3004, 0x000e);

/// Whether a file's elements are an RT dose grid's.
pub(super) fn is_dose(e: &Elements) -> bool {
    super::sop_class(e) == RT_DOSE_STORAGE
}

impl PixelFormat {
    /// The pixel values of one frame's bytes (little endian) into `out`,
    /// times `scaling`; the bits past Bits Stored dropped (signed values
    /// sign-extended).
    fn doses(&self, bytes: &[u8], scaling: f64, out: &mut [f32]) {
        let shift = self.allocated - self.stored;
        let value = |raw: u32| -> f64 {
            if self.signed {
                (((raw << shift) as i32) >> shift) as f64
            } else {
                (raw & (u32::MAX >> shift)) as f64
            }
        };
        if self.allocated == 16 {
            for (o, c) in out.iter_mut().zip(bytes.chunks_exact(2)) {
                // Widened to 32 bits with the sign bit on top, so one shift
                // rule serves both sizes.
                let raw = (u16::from_le_bytes([c[0], c[1]]) as u32) << 16;
                *o = (value(raw) / 65536.0 * scaling) as f32;
            }
        } else {
            for (o, c) in out.iter_mut().zip(bytes.chunks_exact(4)) {
                *o = (value(u32::from_le_bytes([c[0], c[1], c[2], c[3]])) * scaling) as f32;
            }
        }
    }
}

/// Reads an RT dose grid into a volume of doses, in LPS+ voxel order.
pub(super) fn read(e: &Elements, limits: &ReadLimits) -> Result<Volume> {
    let format = PixelFormat::of_sizes(e, [16, 32])?;
    let frames = frame_count(e)?;
    let (rows, columns) = (format.rows, format.columns);
    // Checked before anything is allocated: the doses take 4 bytes a voxel.
    let (_, _) = Dims::checked([columns as i64, rows as i64, frames as i64], 4, limits)?;
    if e.coding != Coding::Native {
        bail!(
            "a compressed RT dose grid ({}) is not read: convert it to uncompressed little endian first (e.g. gdcmconv --raw)",
            syntax_name(&e.syntax)
        );
    }
    let frame_bytes = format.frame_bytes();
    let data = e.get(PIXEL_DATA).context("no Pixel Data")?;
    let need = frames as u64 * frame_bytes as u64;
    if (data.len() as u64) < need {
        bail!(
            "Pixel Data holds {} bytes, {frames} frames of {columns} x {rows} pixels of {} bits need {need}",
            data.len(),
            format.allocated
        );
    }
    let scaling = e
        .numbers(DOSE_GRID_SCALING, "Dose Grid Scaling")?
        .and_then(|v| v.first().copied())
        .context("no Dose Grid Scaling (the factor that makes its pixels doses)")?;
    if scaling <= 0.0 {
        bail!("bad Dose Grid Scaling: {scaling} (it must be positive)");
    }
    let spacing = e.required(PIXEL_SPACING, "Pixel Spacing", 2)?;
    if spacing.iter().any(|&s| s <= 0.0) {
        bail!("bad Pixel Spacing: {} \\ {} mm", spacing[0], spacing[1]);
    }
    let orientation = e.required(IMAGE_ORIENTATION, "Image Orientation (Patient)", 6)?;
    let position = e.required(IMAGE_POSITION, "Image Position (Patient)", 3)?;
    let (Some(row), Some(col)) = (unit([0, 1, 2].map(|a| orientation[a])), unit([3, 4, 5].map(|a| orientation[a])))
    else {
        bail!("bad Image Orientation (Patient)")
    };
    let Some(normal) = unit(cross(row, col)).filter(|_| dot(row, col).abs() < 1e-3) else {
        bail!("Image Orientation (Patient) is not two perpendicular directions")
    };
    let along = plane_offsets(e, frames, &position, normal)?;
    // The planes in order along the normal, evenly spaced.
    let mut order: Vec<usize> = (0..frames).collect();
    order.sort_by(|&a, &b| along[a].total_cmp(&along[b]));
    let plane_spacing = match frames {
        1 => e.numbers(SLICE_THICKNESS, "Slice Thickness")?.and_then(|v| v.first().copied()).filter(|&t| t > 0.0),
        _ => Some(even_spacing(&order, &along)?),
    };
    let plane_spacing = plane_spacing.unwrap_or(1.0);
    let plane = rows * columns;
    let mut doses = vec![0f32; plane * frames];
    doses.par_chunks_mut(plane).zip(order.par_iter()).for_each(|(out, &f)| {
        format.doses(&data[f * frame_bytes..(f + 1) * frame_bytes], scaling, out);
    });
    let first = along[order[0]];
    let origin: [f64; 3] = std::array::from_fn(|a| position[a] + normal[a] * first);
    let lps = [0, 1, 2].map(|a| [row[a] * spacing[1], col[a] * spacing[0], normal[a] * plane_spacing, origin[a]]);
    let sides = [columns, rows, frames];
    let r = reorient(Samples::F32(doses), sides, &ras_to_lps(&lps))?;
    let origin = Some(r.first_voxel);
    let unit = (e.text(DOSE_UNITS).unwrap_or_default().eq_ignore_ascii_case("GY")).then(|| "Gy".to_string());
    let frame_of_reference = e.text(FRAME_OF_REFERENCE_UID).filter(|f| !f.is_empty());
    let source = Some(describe(e, frames, plane_spacing));
    let meta = VolumeMeta { source, unit, origin, frame_of_reference, ..Default::default() };
    Ok(Volume::new(r.dims, r.spacing, r.samples).with_meta(meta))
}

/// Where each frame lies along the grid's normal, from Image Position
/// (Patient) (mm): the Grid Frame Offset Vector, relative to the first
/// plane where it starts at 0; else, as the standard allows for axial grids,
/// the planes' z coordinates.
fn plane_offsets(e: &Elements, frames: usize, position: &[f64], normal: [f64; 3]) -> Result<Vec<f64>> {
    let offsets = match e.numbers(GRID_FRAME_OFFSET_VECTOR, "Grid Frame Offset Vector")? {
        Some(v) => v,
        None if frames == 1 => vec![0.0],
        None => bail!("no Grid Frame Offset Vector (where its {frames} planes lie)"),
    };
    if offsets.len() != frames {
        bail!("the Grid Frame Offset Vector gives {} offsets for {frames} frames", offsets.len());
    }
    if offsets[0] == 0.0 {
        return Ok(offsets);
    }
    if normal[2].abs() < 1.0 - 1e-4 {
        bail!(
            "the Grid Frame Offset Vector starts at {} mm, so it gives the planes' z coordinates, which only an axial grid may give",
            offsets[0]
        );
    }
    Ok(offsets.iter().map(|z| (z - position[2]) / normal[2]).collect())
}

/// The spacing of planes at offsets `along`, taken in `order`, or an error
/// naming the frames where they are not evenly spaced.
fn even_spacing(order: &[usize], along: &[f64]) -> Result<f64> {
    let gaps: Vec<f64> = order.windows(2).map(|w| along[w[1]] - along[w[0]]).collect();
    // Frames are named from 1, as viewers number them.
    let frame = |i: usize| order[i] + 1;
    if let Some(i) = gaps.iter().position(|&g| g < 1e-3) {
        bail!(
            "frames {} and {} lie at one offset ({} mm) of the Grid Frame Offset Vector",
            frame(i),
            frame(i + 1),
            along[order[i]]
        );
    }
    let mean = (along[order[order.len() - 1]] - along[order[0]]) / gaps.len() as f64;
    let (least, most) = gaps.iter().fold((f64::MAX, 0f64), |(lo, hi), &g| (lo.min(g), hi.max(g)));
    if most - least > 0.01 * mean + 1e-3 {
        let i = gaps.iter().position(|&g| g == most).unwrap_or(0);
        bail!(
            "the dose planes are unevenly spaced ({least:.3} to {most:.3} mm apart; the widest gap is between frames {} and {}): surfcast does not resample a dose grid",
            frame(i),
            frame(i + 1)
        );
    }
    Ok(mean)
}

/// What `info` says the grid is: `DICOM RT dose grid "Plan 1", physical
/// dose of the plan, in Gy, 10 planes 3 mm apart`.
fn describe(e: &Elements, frames: usize, plane_spacing: f64) -> String {
    let text = |tag| e.text(tag).unwrap_or_default().to_ascii_uppercase();
    let kind = match text(DOSE_TYPE).as_str() {
        "PHYSICAL" => "physical dose",
        "EFFECTIVE" => "effective dose",
        "ERROR" => "dose difference",
        _ => "dose",
    };
    let of = match text(DOSE_SUMMATION_TYPE).as_str() {
        "PLAN" => " of the plan",
        "MULTI_PLAN" => " of several plans",
        "FRACTION" => " of a fraction",
        "BEAM" => " of a beam",
        "BRACHY" => " of a brachytherapy application",
        "FRACTION_SESSION" => " of a fraction's session",
        "BEAM_SESSION" => " of a beam's session",
        "BRACHY_SESSION" => " of a brachytherapy session",
        "CONTROL_POINT" => " of a control point",
        "RECORD" => " of a treatment record",
        _ => "",
    };
    let units = match text(DOSE_UNITS).as_str() {
        "GY" => "in Gy".to_string(),
        "RELATIVE" => "relative (no unit)".to_string(),
        "" => "in units it does not say".to_string(),
        other => format!("in {other}"),
    };
    let planes = match frames {
        1 => "1 plane".to_string(),
        n => format!("{n} planes {plane_spacing:.3} mm apart"),
    };
    let description = quoted(&e.text(SERIES_DESCRIPTION).unwrap_or_default());
    format!("DICOM RT dose grid{description}, {kind}{of}, {units}, {planes}")
}
