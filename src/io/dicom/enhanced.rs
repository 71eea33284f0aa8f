//! Multi-frame images (enhanced CT and MR, and their legacy-converted
//! forms): one file holding a series' slices as frames, each placed by its
//! functional groups, read as the slices of a series: uncompressed, or
//! compressed as the series reader reads slices (JPEG lossless, RLE), a
//! frame in one fragment or more (by the Basic Offset Table, else by where
//! each JPEG frame starts).
//!
//! A file of several stacks (a localizer's three planes), echoes or time
//! points has frames at one place, which stacking refuses naming them.

use super::groups::{
    frame_count, Groups, PIXEL_MEASURES, PIXEL_VALUE_TRANSFORMATION, PLANE_ORIENTATION, PLANE_POSITION,
};
use super::{Coding, Elements, PixelFormat, Slice};
use super::{FRAME_OF_REFERENCE_UID, SERIES_DESCRIPTION, SERIES_UID, SLICE_THICKNESS};
use super::{IMAGE_ORIENTATION, IMAGE_POSITION, PIXEL_DATA, PIXEL_SPACING, RESCALE_INTERCEPT, RESCALE_SLOPE};
use crate::volume::ReadLimits;
use anyhow::{bail, Context, Result};
use std::borrow::Cow;

/// The frames of a multi-frame file `name` as slices, each named by the
/// file's name (not its folder: messages name the file already) and
/// number, `mf.dcm frame N`.
pub(super) fn slices(e: &Elements, name: &str, limits: &ReadLimits) -> Result<Vec<(String, Slice)>> {
    let format = PixelFormat::of(e)?;
    let frames = frame_count(e)?;
    let frame_bytes = format.frame_bytes();
    let need = frames as u64 * frame_bytes as u64;
    if 2 * need > limits.max_voxel_bytes {
        bail!(
            "{frames} frames of {} x {} need over {} MiB, the memory limit (raise it with --max-memory)",
            format.columns,
            format.rows,
            limits.max_voxel_bytes >> 20
        );
    }
    // One per-frame item a frame (which bounds the frames by the file's
    // size), before any frame is decoded.
    let groups = Groups::of(e, frames)?;
    let frame_data: Vec<Cow<[u8]>> = match e.coding {
        Coding::Native => {
            let data = e.get(PIXEL_DATA).context("no Pixel Data")?;
            if (data.len() as u64) < need {
                bail!(
                    "Pixel Data holds {} bytes, {frames} frames of {} x {} pixels of {} bits need {need}",
                    data.len(),
                    format.columns,
                    format.rows,
                    format.allocated
                );
            }
            data.chunks_exact(frame_bytes).take(frames).map(Cow::Borrowed).collect()
        }
        Coding::Refused => return Err(super::refusal(&e.syntax)),
        coding => compressed_frames(e, frames)?
            .iter()
            .enumerate()
            .map(|(f, frame)| format.decode(coding, frame).map(Cow::Owned).with_context(|| format!("frame {}", f + 1)))
            .collect::<Result<_>>()?,
    };
    // An element's first number.
    let first =
        |e: &Elements, tag, what| -> Result<Option<f64>> { Ok(e.numbers(tag, what)?.and_then(|v| v.first().copied())) };
    let file_name = std::path::Path::new(name).file_name().map_or(name.into(), |n| n.to_string_lossy());
    let series = e.text(SERIES_UID).unwrap_or_default();
    let description = e.text(SERIES_DESCRIPTION).unwrap_or_default();
    let frame_of_reference = e.text(FRAME_OF_REFERENCE_UID).unwrap_or_default();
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
        let pixels = format.pixels(&frame_data[f]);
        let slice = Slice {
            series: series.clone(),
            stack: String::new(),
            description: description.clone(),
            coding: e.coding.name(true),
            rows: format.rows,
            columns: format.columns,
            pixel_spacing: [spacing[0], spacing[1]],
            orientation: std::array::from_fn(|i| orientation[i]),
            position: std::array::from_fn(|i| position[i]),
            thickness,
            frame_of_reference: frame_of_reference.clone(),
            pixels,
            rescale: (slope, intercept),
        };
        out.push((frame_name, slice));
    }
    Ok(out)
}

/// The compressed frames of a multi-frame file: by its Basic Offset Table
/// (byte offsets of each frame's first fragment, from the first
/// fragment's item header), else a fragment a frame, else (JPEG) a frame
/// from each fragment that starts a JPEG stream (the SOI marker).
fn compressed_frames<'a>(e: &Elements<'a>, frames: usize) -> Result<Vec<Cow<'a, [u8]>>> {
    let fragments = &e.fragments;
    // Where each fragment starts: its item header (8 bytes), then its data.
    let mut starts = Vec::with_capacity(fragments.len());
    let mut at = 0u64;
    for f in fragments {
        starts.push(at);
        at += 8 + f.len() as u64;
    }
    let first_fragments: Vec<usize> = if !e.offset_table.is_empty() {
        if e.offset_table.len() != 4 * frames {
            bail!(
                "bad compressed Pixel Data: an offset table of {} bytes for {frames} frames (4 bytes a frame)",
                e.offset_table.len()
            );
        }
        let offsets = e.offset_table.chunks_exact(4).map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]) as u64);
        offsets
            .enumerate()
            .map(|(f, offset)| {
                starts.binary_search(&offset).ok().with_context(|| {
                    format!("bad compressed Pixel Data: frame {}'s offset {offset} starts no fragment", f + 1)
                })
            })
            .collect::<Result<_>>()?
    } else if fragments.len() == frames {
        (0..frames).collect()
    } else if let Some(start) = e.coding.frame_start() {
        (0..fragments.len()).filter(|&i| fragments[i].starts_with(start)).collect()
    } else {
        bail!("bad compressed Pixel Data: {} fragments for {frames} frames, and no offset table", fragments.len());
    };
    if first_fragments.len() != frames
        || first_fragments.first() != Some(&0)
        || !first_fragments.is_sorted_by(|a, b| a < b)
    {
        bail!(
            "bad compressed Pixel Data: {} fragments do not split into {frames} frames (the frames start at fragments {:?})",
            fragments.len(),
            &first_fragments[..first_fragments.len().min(8)]
        );
    }
    let ends = first_fragments.iter().skip(1).copied().chain([fragments.len()]);
    Ok(first_fragments
        .iter()
        .zip(ends)
        .map(|(&a, b)| if b == a + 1 { Cow::Borrowed(fragments[a]) } else { Cow::Owned(fragments[a..b].concat()) })
        .collect())
}
