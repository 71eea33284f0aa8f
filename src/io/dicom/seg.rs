//! DICOM SEG: a segmentation stored as DICOM (Segmentation Storage, and
//! Label Map Segmentation Storage), as 3D Slicer, dcmqi and highdicom
//! write it, read into a label map with its segments' names and colours.
//!
//! A SEG is one multi-frame file. Each frame is one plane of one segment
//! (BINARY: a bit a pixel, frames packed bit after bit; FRACTIONAL: a byte
//! a pixel, inside from half the Maximum Fractional Value up), or of all
//! of them (LABELMAP: a pixel is a segment number). Where each frame lies
//! comes from its functional groups (Plane Position, Plane Orientation,
//! Pixel Measures; per frame, else shared). Frames without any segment are
//! usually left out, so the label map spans the frames' planes from the
//! lowest to the highest, on the grid of Spacing Between Slices (else of
//! the nearest planes), the planes without a frame empty. Where segments
//! overlap, the lower segment number is drawn, with a warning.
//!
//! Read with the series reader's element walk ([`super::Elements`]), for
//! the reasons its module doc gives; only uncompressed SEGs are read.

use super::groups::{frame_count, Groups, PIXEL_MEASURES, PLANE_ORIENTATION, PLANE_POSITION, SPACING_BETWEEN_SLICES};
use super::{cross, dot, unit, Coding, Elements, Pixels, Slice, Tag};
use super::{BITS_ALLOCATED, IMAGE_ORIENTATION, IMAGE_POSITION, PIXEL_DATA};
use super::{PIXEL_SPACING, SERIES_DESCRIPTION, SERIES_UID, SLICE_THICKNESS};
use crate::io::colors::LabelEntry;
use crate::volume::{Dims, ReadLimits, Volume};
use anyhow::{bail, Context, Result};
use rayon::prelude::*;

/// Segmentation Storage: segments in frames of their own.
pub(super) const SEG_STORAGE: &str = "1.2.840.10008.5.1.4.1.1.66.4";
/// Label Map Segmentation Storage: frames of segment numbers.
pub(super) const LABEL_MAP_SEG_STORAGE: &str = "1.2.840.10008.5.1.4.1.1.66.7";

const SEGMENTATION_TYPE: Tag = (0x0062, 0x0001);
const SEGMENT_SEQUENCE: Tag = (0x0062, 0x0002);
const SEGMENT_NUMBER: Tag = (0x0062, 0x0004);
const SEGMENT_LABEL: Tag = (0x0062, 0x0005);
const SEGMENT_IDENTIFICATION: Tag = (0x0062, 0x000a);
const REFERENCED_SEGMENT_NUMBER: Tag = (0x0062, 0x000b);
const RECOMMENDED_CIELAB: Tag = (0x0062, 0x000d);
const MAX_FRACTIONAL_VALUE: Tag = (0x0062, 0x000e);

/// Whether a file's SOP class is a segmentation's.
pub(super) fn is_segmentation(e: &Elements) -> bool {
    let class = super::sop_class(e);
    class == SEG_STORAGE || class == LABEL_MAP_SEG_STORAGE
}

/// How a SEG's pixels say which segment they are in.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// A bit a pixel, a frame a segment.
    Binary,
    /// A byte a pixel, a frame a segment: inside from `half` up.
    Fractional { half: u32 },
    /// Segment numbers, 8 or 16 bits.
    LabelMap { bytes: usize },
}

/// One segment as the Segment Sequence describes it.
struct Segment {
    number: u16,
    label: Option<String>,
    color: Option<[u8; 3]>,
}

/// One frame: where it lies and, but for label maps, its segment.
struct Frame {
    position: [f64; 3],
    segment: u16,
}

/// Reads a SEG's elements into a label map in LPS+ voxel order.
pub(super) fn read(e: &Elements, limits: &ReadLimits) -> Result<Volume> {
    if e.coding != Coding::Native {
        bail!(
            "a compressed DICOM SEG ({}) is not supported: convert it to uncompressed little endian first (e.g. gdcmconv --raw)",
            super::syntax_name(&e.syntax)
        );
    }
    let (rows, columns) = super::image_size(e)?;
    let allocated = e.us(BITS_ALLOCATED, "Bits Allocated")?.context("no Bits Allocated")?;
    let kind = kind_of(e, allocated)?;
    let segments = segments(e, kind)?;
    let count = frame_count(e)?;
    let groups = Groups::of(e, count)?;
    let frames = frames(&groups, count, kind, &segments)?;
    // The pixel data holds every frame: checked before any is looked at.
    let plane = rows * columns;
    let bits_per_frame = plane as u64 * allocated as u64;
    let data = e.get(PIXEL_DATA).context("no Pixel Data")?;
    let need = (frames.len() as u64 * bits_per_frame).div_ceil(8);
    if (data.len() as u64) < need {
        bail!(
            "Pixel Data holds {} bytes, {} frames of {columns} x {rows} pixels of {allocated} bits need {need}",
            data.len(),
            frames.len()
        );
    }
    let geometry = geometry(&groups, &frames)?;
    let wide = match kind {
        Kind::LabelMap { bytes } => bytes == 2,
        _ => segments.iter().any(|s| s.number > 255),
    };
    Dims::checked([columns as i64, rows as i64, geometry.planes as i64], 2, limits)?;
    let pixels = FramePixels { kind, data, plane, bits_per_frame, frames: &frames };
    let (labels, overlaps) = draw(&pixels, &geometry);
    let slices = planes_as_slices(e, &labels, &geometry, (rows, columns), wide);
    drop(labels);
    let mut vol = super::stack(slices, limits)?;
    describe(&mut vol, e, kind, &segments, frames.len(), overlaps);
    Ok(vol)
}

/// The frames' pixels, as the segment (label) each says a pixel is in.
struct FramePixels<'a> {
    kind: Kind,
    data: &'a [u8],
    /// Pixels a frame.
    plane: usize,
    bits_per_frame: u64,
    frames: &'a [Frame],
}

impl FramePixels<'_> {
    /// The label frame f gives pixel p: its segment, or the value itself
    /// (LABELMAP); 0 outside.
    fn label(&self, f: usize, p: usize) -> u16 {
        let at = f * self.plane + p;
        match self.kind {
            Kind::Binary => {
                let bit = f as u64 * self.bits_per_frame + p as u64;
                if self.data[(bit >> 3) as usize] >> (bit & 7) & 1 == 1 {
                    self.frames[f].segment
                } else {
                    0
                }
            }
            Kind::Fractional { half } if self.data[at] as u32 >= half => self.frames[f].segment,
            Kind::Fractional { .. } => 0,
            Kind::LabelMap { bytes: 1 } => self.data[at] as u16,
            Kind::LabelMap { .. } => u16::from_le_bytes([self.data[2 * at], self.data[2 * at + 1]]),
        }
    }
}

/// The label map, plane by plane (in parallel), and the voxels where two
/// segments overlap (the lower number is kept).
fn draw(pixels: &FramePixels, geometry: &Geometry) -> (Vec<u16>, u64) {
    let mut of_plane: Vec<Vec<usize>> = vec![Vec::new(); geometry.planes];
    for (f, &k) in geometry.plane_of.iter().enumerate() {
        of_plane[k].push(f);
    }
    let mut labels = vec![0u16; pixels.plane * geometry.planes];
    let overlaps = labels
        .par_chunks_mut(pixels.plane)
        .zip(&of_plane)
        .map(|(out, frames)| {
            let mut overlaps = 0u64;
            for &f in frames {
                for (p, o) in out.iter_mut().enumerate() {
                    let label = pixels.label(f, p);
                    if label != 0 {
                        overlaps += (*o != 0 && *o != label) as u64;
                        *o = if *o == 0 { label } else { (*o).min(label) };
                    }
                }
            }
            overlaps
        })
        .sum();
    (labels, overlaps)
}

/// The label map's planes as the slices of a series, for [`super::stack`],
/// on the geometry's grid of planes.
fn planes_as_slices(
    e: &Elements,
    labels: &[u16],
    geometry: &Geometry,
    (rows, columns): (usize, usize),
    wide: bool,
) -> Vec<(String, Slice)> {
    let template = Slice {
        series: e.text(SERIES_UID).unwrap_or_default(),
        stack: String::new(),
        description: e.text(SERIES_DESCRIPTION).unwrap_or_default(),
        coding: "uncompressed",
        rows,
        columns,
        pixel_spacing: geometry.pixel_spacing,
        orientation: geometry.orientation,
        position: geometry.origin,
        thickness: Some(geometry.spacing),
        frame_of_reference: e.text(super::FRAME_OF_REFERENCE_UID).unwrap_or_default(),
        pixels: Pixels::U8(Vec::new()),
        rescale: (1.0, 0.0),
    };
    let positions: Vec<[f64; 3]> = (0..geometry.planes)
        .map(|k| std::array::from_fn(|a| geometry.origin[a] + geometry.normal[a] * geometry.spacing * k as f64))
        .collect();
    super::label_slices(labels, &positions, &template, wide)
}

/// The label map's metadata: the segments as its label table, the overlap
/// warning, and what `info` says it was read as.
fn describe(vol: &mut Volume, e: &Elements, kind: Kind, segments: &[Segment], frames: usize, overlaps: u64) {
    let described = |s: &&Segment| s.number != 0;
    vol.meta.label_table = segments
        .iter()
        .filter(described)
        .map(|s| LabelEntry {
            label: s.number as u32,
            name: s.label.clone(),
            color: s.color,
            visible: true,
            opacity: None,
        })
        .collect();
    vol.meta.label_map = true;
    if overlaps > 0 {
        vol.meta.warnings.push(format!(
            "segments overlap in {overlaps} voxels; the lower segment number is drawn there (surfcast draws one label a voxel)"
        ));
    }
    let description = super::quoted(&e.text(SERIES_DESCRIPTION).unwrap_or_default());
    let kind_name = match kind {
        Kind::Binary => "BINARY",
        Kind::Fractional { .. } => "FRACTIONAL",
        Kind::LabelMap { .. } => "LABELMAP",
    };
    let count = segments.iter().filter(described).count();
    vol.meta.source = Some(format!(
        "DICOM SEG {}{description}, {count} segment{}, {frames} frames ({kind_name})",
        e.text(SERIES_UID).unwrap_or_default(),
        if count == 1 { "" } else { "s" },
    ));
}

/// The SEG's kind, from Segmentation Type and Bits Allocated.
fn kind_of(e: &Elements, allocated: u16) -> Result<Kind> {
    let kind = e.text(SEGMENTATION_TYPE).unwrap_or_default();
    Ok(match (kind.as_str(), allocated) {
        ("BINARY", 1) => Kind::Binary,
        ("FRACTIONAL", 8) => {
            let max = e.us(MAX_FRACTIONAL_VALUE, "Maximum Fractional Value")?.context("no Maximum Fractional Value")?;
            if max == 0 || max > 255 {
                bail!("bad Maximum Fractional Value: {max}");
            }
            Kind::Fractional { half: (max as u32).div_ceil(2) }
        }
        ("LABELMAP", 8 | 16) => Kind::LabelMap { bytes: allocated as usize / 8 },
        ("BINARY" | "FRACTIONAL" | "LABELMAP", _) => {
            bail!("bad DICOM SEG: a {kind} segmentation with {allocated} bits allocated a pixel")
        }
        _ => bail!("bad DICOM SEG: Segmentation Type {kind:?} (BINARY, FRACTIONAL or LABELMAP expected)"),
    })
}

/// The Segment Sequence: each segment's number, label and colour.
fn segments(e: &Elements, kind: Kind) -> Result<Vec<Segment>> {
    let mut out: Vec<Segment> = Vec::new();
    for item in e.items(SEGMENT_SEQUENCE)? {
        let number = item.us(SEGMENT_NUMBER, "Segment Number")?.context("a segment without its Segment Number")?;
        if out.iter().any(|s| s.number == number) {
            bail!("bad DICOM SEG: segment {number} is described twice");
        }
        let color = match item.get(RECOMMENDED_CIELAB) {
            Some(v) if v.len() >= 6 => {
                let at = |i: usize| u16::from_le_bytes([v[2 * i], v[2 * i + 1]]);
                Some(lab_to_rgb([at(0), at(1), at(2)]))
            }
            _ => None,
        };
        let label = item.text(SEGMENT_LABEL).filter(|l| !l.is_empty());
        out.push(Segment { number, label, color });
    }
    if out.iter().all(|s| s.number == 0) && !matches!(kind, Kind::LabelMap { .. }) {
        bail!("bad DICOM SEG: no segment in its Segment Sequence");
    }
    Ok(out)
}

/// The frames, each with its plane's position and (but for label maps) its
/// segment, from the per-frame functional groups.
fn frames(groups: &Groups, count: usize, kind: Kind, segments: &[Segment]) -> Result<Vec<Frame>> {
    let mut out = Vec::with_capacity(count);
    for f in 0..count {
        let position = groups
            .of_frame(f, PLANE_POSITION)?
            .with_context(|| format!("frame {}: no Plane Position", f + 1))?
            .required(IMAGE_POSITION, "Image Position (Patient)", 3)
            .with_context(|| format!("frame {}", f + 1))?;
        let segment = if matches!(kind, Kind::LabelMap { .. }) {
            0
        } else {
            let id = groups
                .of_frame(f, SEGMENT_IDENTIFICATION)?
                .with_context(|| format!("frame {}: no Segment Identification", f + 1))?;
            let n = id
                .us(REFERENCED_SEGMENT_NUMBER, "Referenced Segment Number")?
                .with_context(|| format!("frame {}: no Referenced Segment Number", f + 1))?;
            if n == 0 || !segments.iter().any(|s| s.number == n) {
                bail!("frame {}: segment {n}, which the Segment Sequence does not describe", f + 1);
            }
            n
        };
        out.push(Frame { position: std::array::from_fn(|a| position[a]), segment });
    }
    Ok(out)
}

/// Where the label map's planes lie, and which plane each frame is.
struct Geometry {
    orientation: [f64; 6],
    normal: [f64; 3],
    pixel_spacing: [f64; 2],
    /// Between planes, along the normal (mm).
    spacing: f64,
    /// The lowest plane's first pixel.
    origin: [f64; 3],
    planes: usize,
    plane_of: Vec<usize>,
}

/// The planes the frames lie on: one orientation and pixel spacing, the
/// planes on one grid along the normal (frames of one plane at one place).
fn geometry(groups: &Groups, frames: &[Frame]) -> Result<Geometry> {
    let orientation = groups.of_frame(0, PLANE_ORIENTATION)?.context("no Plane Orientation")?.required(
        IMAGE_ORIENTATION,
        "Image Orientation (Patient)",
        6,
    )?;
    let measures = groups.of_frame(0, PIXEL_MEASURES)?.context("no Pixel Measures")?;
    let pixel_spacing = measures.required(PIXEL_SPACING, "Pixel Spacing", 2)?;
    if pixel_spacing.iter().any(|&s| s <= 0.0) {
        bail!("bad Pixel Spacing: {} \\ {} mm", pixel_spacing[0], pixel_spacing[1]);
    }
    let positive = |tag, name| -> Result<Option<f64>> {
        Ok(measures.numbers(tag, name)?.and_then(|v| v.first().copied()).filter(|&x| x > 0.0))
    };
    let between = positive(SPACING_BETWEEN_SLICES, "Spacing Between Slices")?;
    let thickness = positive(SLICE_THICKNESS, "Slice Thickness")?;
    // Frames of other orientations or pixel spacings (rare) would need
    // resampling.
    for f in 1..frames.len() {
        if let Some(o) = groups.own(f, PLANE_ORIENTATION)? {
            let o = o.required(IMAGE_ORIENTATION, "Image Orientation (Patient)", 6)?;
            if o.iter().zip(&orientation).any(|(a, b)| (a - b).abs() > 1e-4) {
                bail!("frame {} is not oriented as frame 1: the SEG mixes planes", f + 1);
            }
        }
        if let Some(m) = groups.own(f, PIXEL_MEASURES)? {
            let s = m.required(PIXEL_SPACING, "Pixel Spacing", 2)?;
            if s.iter().zip(&pixel_spacing).any(|(a, b)| (a - b).abs() > 1e-4) {
                bail!("frame {} has another Pixel Spacing than frame 1: the SEG mixes planes", f + 1);
            }
        }
    }
    let row = unit([orientation[0], orientation[1], orientation[2]]);
    let col = unit([orientation[3], orientation[4], orientation[5]]);
    let (Some(row), Some(col)) = (row, col) else { bail!("bad Image Orientation (Patient)") };
    let Some(normal) = unit(cross(row, col)).filter(|_| dot(row, col).abs() < 1e-3) else {
        bail!("Image Orientation (Patient) is not two perpendicular directions")
    };
    // Every frame's plane has the lowest one's pixels: no shift within the
    // plane (a tiled or cropped SEG is not read).
    let along: Vec<f64> = frames.iter().map(|f| dot(f.position, normal)).collect();
    let lowest = (0..frames.len()).min_by(|&a, &b| along[a].total_cmp(&along[b])).unwrap_or(0);
    let (d0, p0) = (along[lowest], frames[lowest].position);
    for (f, frame) in frames.iter().enumerate() {
        let off: [f64; 3] = std::array::from_fn(|a| frame.position[a] - p0[a]);
        let tolerance = 0.01 * pixel_spacing[0].min(pixel_spacing[1]);
        if dot(off, row).abs() > tolerance || dot(off, col).abs() > tolerance {
            bail!(
                "frame {} lies {:.3} mm along its rows and {:.3} mm along its columns from frame {}: a SEG of shifted (tiled or cropped) frames is not supported",
                f + 1,
                dot(off, row),
                dot(off, col),
                lowest + 1
            );
        }
    }
    let mut distinct: Vec<f64> = along.clone();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup_by(|a, b| (*a - *b).abs() < 1e-3);
    let nearest = distinct.windows(2).map(|w| w[1] - w[0]).fold(f64::MAX, f64::min);
    let spacing = match (between, distinct.len()) {
        (Some(s), _) => s,
        (None, 1) => thickness.unwrap_or(1.0),
        (None, _) => nearest,
    };
    let span = distinct[distinct.len() - 1] - d0;
    let steps = span / spacing;
    if !steps.is_finite() || steps > i32::MAX as f64 {
        bail!("the frames span {span:.3} mm, {steps:.0} planes of {spacing} mm");
    }
    let mut plane_of = Vec::with_capacity(frames.len());
    for (f, &d) in along.iter().enumerate() {
        let k = (d - d0) / spacing;
        if (k - k.round()).abs() > 0.05 {
            bail!(
                "frame {} lies {:.3} mm from the lowest plane, not on the grid of {spacing} mm planes: unevenly spaced frames",
                f + 1,
                d - d0
            );
        }
        plane_of.push(k.round() as usize);
    }
    let planes = steps.round() as usize + 1;
    Ok(Geometry {
        orientation: std::array::from_fn(|i| orientation[i]),
        normal,
        pixel_spacing: [pixel_spacing[0], pixel_spacing[1]],
        spacing,
        origin: p0,
        planes,
        plane_of,
    })
}

/// A Recommended Display CIELab Value (L*a*b* scaled to 16 bits each, as
/// PS3.3 C.10.7.1.1 says) in sRGB, by the D65 formulas of pixelmed, which
/// dcmqi and highdicom use too.
pub(crate) fn lab_to_rgb(v: [u16; 3]) -> [u8; 3] {
    let l = v[0] as f64 * 100.0 / 65535.0;
    let a = v[1] as f64 * 255.0 / 65535.0 - 128.0;
    let b = v[2] as f64 * 255.0 / 65535.0 - 128.0;
    let fy = (l + 16.0) / 116.0;
    let f = |c: f64| if c * c * c > 0.008856 { c * c * c } else { (c - 16.0 / 116.0) / 7.787 };
    let (x, y, z) = (0.95047 * f(a / 500.0 + fy), f(fy), 1.08883 * f(fy - b / 200.0));
    let linear = [
        3.2406 * x - 1.5372 * y - 0.4986 * z,
        -0.9689 * x + 1.8758 * y + 0.0415 * z,
        0.0557 * x - 0.2040 * y + 1.0570 * z,
    ];
    linear.map(|c| {
        let g = if c > 0.0031308 { 1.055 * c.powf(1.0 / 2.4) - 0.055 } else { 12.92 * c };
        (g * 255.0).round().clamp(0.0, 255.0) as u8
    })
}

#[cfg(test)]
mod tests {
    use super::lab_to_rgb;

    #[test]
    fn cielab_values_come_back_as_the_rgb_they_were_made_from() {
        // highdicom's CIELabColor.from_rgb of these colours (make.py of
        // tests/data/dicom-seg).
        assert_eq!(lab_to_rgb([56638, 32899, 42533]), [241, 214, 145]);
        assert_eq!(lab_to_rgb([36892, 37741, 38069]), [177, 122, 101]);
        assert_eq!(lab_to_rgb([38399, 29410, 23264]), [0, 151, 206]);
        assert_eq!(lab_to_rgb([65535, 32896, 32896]), [255, 255, 255]);
        assert_eq!(lab_to_rgb([0, 32896, 32896]), [0, 0, 0]);
    }
}
