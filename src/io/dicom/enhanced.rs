//! Multi-frame images (enhanced CT and MR, and their legacy-converted
//! forms): one file holding a series' slices as frames, each placed by its
//! functional groups, read as the slices of a series. Uncompressed only.
//!
//! A file of several stacks (a localizer's three planes), echoes or time
//! points has frames at one place, which stacking refuses naming them.

use super::groups::{
    frame_count, Groups, PIXEL_MEASURES, PIXEL_VALUE_TRANSFORMATION, PLANE_ORIENTATION, PLANE_POSITION,
};
use super::{Coding, Elements, PixelFormat, Slice};
use super::{IMAGE_ORIENTATION, IMAGE_POSITION, PIXEL_DATA, PIXEL_SPACING, RESCALE_INTERCEPT, RESCALE_SLOPE};
use super::{SERIES_DESCRIPTION, SERIES_UID, SLICE_THICKNESS};
use crate::volume::ReadLimits;
use anyhow::{bail, Context, Result};

/// The frames of a multi-frame file `name` as slices, each named by the
/// file's name (not its folder: messages name the file already) and
/// number, `mf.dcm frame N`.
pub(super) fn slices(e: &Elements, name: &str, limits: &ReadLimits) -> Result<Vec<(String, Slice)>> {
    if e.coding != Coding::Native {
        bail!(
            "compressed multi-frame DICOM ({}) is not supported: convert it to uncompressed little endian first (e.g. gdcmconv --raw)",
            super::syntax_name(&e.syntax)
        );
    }
    let format = PixelFormat::of(e)?;
    let frames = frame_count(e)?;
    let frame_bytes = format.frame_bytes();
    let data = e.get(PIXEL_DATA).context("no Pixel Data")?;
    let need = frames as u64 * frame_bytes as u64;
    if (data.len() as u64) < need {
        bail!(
            "Pixel Data holds {} bytes, {frames} frames of {} x {} pixels of {} bits need {need}",
            data.len(),
            format.columns,
            format.rows,
            format.allocated
        );
    }
    if 2 * need > limits.max_voxel_bytes {
        bail!(
            "{frames} frames of {} x {} need over {} MiB, the memory limit (raise it with --max-memory)",
            format.columns,
            format.rows,
            limits.max_voxel_bytes >> 20
        );
    }
    let groups = Groups::of(e, frames)?;
    // Rescale and Slice Thickness where no functional group says them.
    let first =
        |e: &Elements, tag, what| -> Result<Option<f64>> { Ok(e.numbers(tag, what)?.and_then(|v| v.first().copied())) };
    let file_name = std::path::Path::new(name).file_name().map_or(name.into(), |n| n.to_string_lossy());
    let mut out = Vec::with_capacity(frames);
    for f in 0..frames {
        let frame_name = format!("{file_name} frame {}", f + 1);
        let named = |what: &str| format!("{frame_name}: no {what}");
        let position = groups
            .of_frame(f, PLANE_POSITION)?
            .with_context(|| named("Plane Position"))?
            .required(IMAGE_POSITION, "Image Position (Patient)", 3)
            .with_context(|| frame_name.clone())?;
        let orientation = groups
            .of_frame(f, PLANE_ORIENTATION)?
            .with_context(|| named("Plane Orientation"))?
            .required(IMAGE_ORIENTATION, "Image Orientation (Patient)", 6)
            .with_context(|| frame_name.clone())?;
        let measures = groups.of_frame(f, PIXEL_MEASURES)?.with_context(|| named("Pixel Measures"))?;
        let spacing = measures.required(PIXEL_SPACING, "Pixel Spacing", 2).with_context(|| frame_name.clone())?;
        if spacing.iter().any(|&s| s <= 0.0) {
            bail!("{frame_name}: bad Pixel Spacing: {} \\ {} mm", spacing[0], spacing[1]);
        }
        let transform = groups.of_frame(f, PIXEL_VALUE_TRANSFORMATION)?;
        let rescale_from = transform.as_ref().unwrap_or(e);
        let slope = first(rescale_from, RESCALE_SLOPE, "Rescale Slope")?.filter(|&s| s != 0.0).unwrap_or(1.0);
        let intercept = first(rescale_from, RESCALE_INTERCEPT, "Rescale Intercept")?.unwrap_or(0.0);
        let thickness = first(&measures, SLICE_THICKNESS, "Slice Thickness")?.filter(|&t| t > 0.0);
        let pixels = format.pixels(&data[f * frame_bytes..(f + 1) * frame_bytes]);
        let slice = Slice {
            series: e.text(SERIES_UID).unwrap_or_default(),
            description: e.text(SERIES_DESCRIPTION).unwrap_or_default(),
            coding: "uncompressed, multi-frame",
            rows: format.rows,
            columns: format.columns,
            pixel_spacing: [spacing[0], spacing[1]],
            orientation: std::array::from_fn(|i| orientation[i]),
            position: std::array::from_fn(|i| position[i]),
            thickness,
            pixels,
            rescale: (slope, intercept),
        };
        out.push((frame_name, slice));
    }
    Ok(out)
}
