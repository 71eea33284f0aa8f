//! DICOM series: the single-frame slices of one series (a CT or MR scan)
//! read into one volume. The input is the series' folder, or any one file
//! of it, whose folder is then searched for the rest by Series Instance
//! UID, as 3D Slicer and ITK-SNAP open a series; the stacks that share a
//! series (the echoes of a multi-echo MR, the time points of a dynamic
//! one) are told apart by Echo Numbers and Temporal Position Identifier,
//! each a volume of its own (the file given's stack is read). A
//! multi-frame image (enhanced CT or MR) is read as the series of its
//! frames (`enhanced`); a
//! segmentation (DICOM SEG), one multi-frame file, is read on its own into
//! a label map (`seg`); an RT structure set, contours, is drawn on the
//! grid of the series it references, found in its folder (`rtstruct`); an
//! RT dose grid, one multi-frame file, is read on its own into its doses
//! (`dose`).
//! Files of a folder that hold no image (plans, reports) are passed over.
//!
//! Accepted: the uncompressed little-endian transfer syntaxes (implicit and
//! explicit VR), and the compressed ones most archives send: JPEG lossless
//! (process 14, and its selection value 1), RLE lossless, and JPEG 2000
//! (lossless only, and lossless or lossy); one
//! sample a pixel of 8 or 16 bits, signed or not, the
//! bits beyond Bits Stored dropped, Rescale Slope and Intercept applied (a
//! CT's Hounsfield units). The slices must share their size, pixel spacing
//! and orientation, and lie evenly spaced along their normal, sorted by
//! Image Position (Patient) along it: a missing slice or two at one place
//! are errors naming the files; a gantry tilt is drawn unsheared, with a
//! warning. DICOM's patient axes are LPS already.
//!
//! Hand-written: dicom-rs, the maintained Rust implementation, sizes each
//! element's buffer by the length its header declares, before reading it
//! (fuzzing made it allocate 3 GB for a 600-byte file within 43 runs). This
//! reader walks the file's top-level elements in place, each length checked
//! against the bytes there, reads the attributes it needs and passes over
//! the rest, sequences included. (The tests write their files with
//! dicom-rs.) Compressed frames are decoded by `codecs`.

mod codecs;
mod dose;
mod elements;
mod enhanced;
mod groups;
mod rtstruct;
mod seg;

pub use elements::{has_magic, is_dicom_file};
pub use rtstruct::GridPlane;

use elements::*;

use super::orient::{ras_to_lps, reorient};
use crate::progress::Progress;
use crate::volume::{Dims, ReadLimits, Samples, Volume, VolumeMeta};
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use std::cmp::Ordering;
use std::path::{Path, PathBuf};

// The attributes the series, its stacks and its slices are read from.
const MEDIA_SOP_CLASS: Tag = (0x0002, 0x0002);
const SOP_CLASS: Tag = (0x0008, 0x0016);
const SLICE_THICKNESS: Tag = (0x0018, 0x0050);
const SERIES_UID: Tag = (0x0020, 0x000e);
const ECHO_NUMBERS: Tag = (0x0018, 0x0086);
const TEMPORAL_POSITION: Tag = (0x0020, 0x0100);
const FRAME_OF_REFERENCE_UID: Tag = (0x0020, 0x0052);
const SERIES_DESCRIPTION: Tag = (0x0008, 0x103e);
const IMAGE_POSITION: Tag = (0x0020, 0x0032);
const IMAGE_ORIENTATION: Tag = (0x0020, 0x0037);
const SAMPLES_PER_PIXEL: Tag = (0x0028, 0x0002);
const NUMBER_OF_FRAMES: Tag = (0x0028, 0x0008);
const ROWS: Tag = (0x0028, 0x0010);
const COLUMNS: Tag = (0x0028, 0x0011);
const PIXEL_SPACING: Tag = (0x0028, 0x0030);
const BITS_ALLOCATED: Tag = (0x0028, 0x0100);
const BITS_STORED: Tag = (0x0028, 0x0101);
const PIXEL_REPRESENTATION: Tag = (0x0028, 0x0103);
const RESCALE_INTERCEPT: Tag = (0x0028, 0x1052);
const RESCALE_SLOPE: Tag = (0x0028, 0x1053);

/// One slice as read: its place and shape, and its pixels as stored.
#[derive(Clone, Debug)]
pub struct Slice {
    pub series: String,
    /// Which stack of its series the slice is in, when several share it
    /// (`echo 2`, `time point 3`; empty where the file says none): each
    /// is stacked apart.
    pub stack: String,
    /// Series Description, as the scanner names the series.
    pub description: String,
    /// How its pixels were stored: "uncompressed", "JPEG lossless", ...
    pub coding: &'static str,
    pub rows: usize,
    pub columns: usize,
    /// Between rows, then between columns (mm), as Pixel Spacing says.
    pub pixel_spacing: [f64; 2],
    /// The directions of a row and of a column (Image Orientation
    /// (Patient)), LPS.
    pub orientation: [f64; 6],
    /// The first pixel's centre (Image Position (Patient)), LPS mm.
    pub position: [f64; 3],
    /// Slice Thickness, for a series of one slice.
    pub thickness: Option<f64>,
    /// Frame of Reference UID: the patient coordinates its position is in
    /// (empty where the file gives none).
    pub frame_of_reference: String,
    pub pixels: Pixels,
    pub rescale: (f64, f64),
}

/// Pixel values, bits beyond Bits Stored dropped (signed ones extended).
#[derive(Clone, Debug, PartialEq)]
pub enum Pixels {
    U8(Vec<u8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
}

impl Pixels {
    fn kind(&self) -> &'static str {
        match self {
            Pixels::U8(_) => "8-bit",
            Pixels::U16(_) => "unsigned 16-bit",
            Pixels::I16(_) => "signed 16-bit",
        }
    }
}

/// Reads one DICOM file's bytes: a segmentation (DICOM SEG) into its label
/// map, an RT dose grid into its doses, another file as a series of one
/// slice.
pub fn read_file_bytes(bytes: &[u8], limits: &ReadLimits) -> Result<Volume> {
    let e = elements(bytes)?;
    if let Some(kind) = OwnFile::of(&e) {
        return kind.read(&e, limits);
    }
    stack(slices_of(e, "the file", limits)?, limits)
}

/// Reads an RT structure set's bytes into its label map on a given grid:
/// the planes of the series it is drawn on (for tests and fuzzing; files
/// find their series with [`read_series`]).
pub fn read_structure_set_bytes(bytes: &[u8], grid: Vec<GridPlane>, limits: &ReadLimits) -> Result<Volume> {
    let e = elements(bytes)?;
    if !rtstruct::is_structure_set(&e) {
        bail!("not an RT structure set");
    }
    rtstruct::read_on(&e, grid, "(given)", limits)
}

/// One file's elements made slices, each with the name messages give it: a
/// single-frame file's slice (`name`), or a multi-frame image's frames
/// (`name frame N`).
fn slices_of(e: Elements, name: &str, limits: &ReadLimits) -> Result<Vec<(String, Slice)>> {
    if groups::frame_count(&e)? > 1 {
        return enhanced::slices(&e, name, limits);
    }
    Ok(vec![(name.to_string(), slice_of(e, limits)?)])
}

/// A greyscale image's rows and columns (one sample a pixel).
fn image_size(e: &Elements) -> Result<(usize, usize)> {
    let samples = e.us(SAMPLES_PER_PIXEL, "Samples per Pixel")?.unwrap_or(1);
    if samples != 1 {
        bail!("{samples} samples a pixel (a colour image): surfcast reads greyscale images");
    }
    let rows = e.us(ROWS, "Rows")?.context("no Rows")? as usize;
    let columns = e.us(COLUMNS, "Columns")?.context("no Columns")? as usize;
    if rows == 0 || columns == 0 {
        bail!("bad image size: {columns} x {rows}");
    }
    Ok((rows, columns))
}

/// How a file's pixels are laid out: a frame's rows and columns, and the
/// bits of a sample.
struct PixelFormat {
    rows: usize,
    columns: usize,
    allocated: u32,
    stored: u32,
    signed: bool,
}

impl PixelFormat {
    /// An image's: 8 or 16 bits a sample.
    fn of(e: &Elements) -> Result<PixelFormat> {
        Self::of_sizes(e, [8, 16])
    }

    /// With a sample of either size (Bits Allocated) in `sizes`.
    fn of_sizes(e: &Elements, sizes: [u32; 2]) -> Result<PixelFormat> {
        let (rows, columns) = image_size(e)?;
        let allocated = e.us(BITS_ALLOCATED, "Bits Allocated")?.context("no Bits Allocated")? as u32;
        let stored = e.us(BITS_STORED, "Bits Stored")?.map_or(allocated, |b| b as u32);
        let signed = e.us(PIXEL_REPRESENTATION, "Pixel Representation")? == Some(1);
        if !sizes.contains(&allocated) || !(1..=allocated).contains(&stored) {
            bail!("{allocated} bits allocated ({stored} stored) a pixel: {} or {} are supported", sizes[0], sizes[1]);
        }
        Ok(PixelFormat { rows, columns, allocated, stored, signed })
    }

    /// The bytes of one frame.
    fn frame_bytes(&self) -> usize {
        self.rows * self.columns * self.allocated as usize / 8
    }

    fn pixels(&self, bytes: &[u8]) -> Pixels {
        pixels_of(bytes, self.allocated, self.stored, self.signed)
    }

    /// A compressed frame decoded, into a frame's bytes (or an error).
    fn decode(&self, coding: Coding, frame: &[u8]) -> Result<Vec<u8>> {
        match coding {
            Coding::JpegLossless => codecs::decode_jpeg_lossless(frame, self.rows, self.columns, self.allocated),
            Coding::Rle => codecs::decode_rle(frame, self.rows * self.columns, self.allocated),
            Coding::Jpeg2000Lossless | Coding::Jpeg2000 => {
                codecs::decode_jpeg2000(frame, self.rows, self.columns, self.allocated)
            }
            Coding::Native | Coding::Refused => unreachable!("decoded only where compressed in a syntax read"),
        }
    }
}

/// One file's elements made a slice, checking what this reader needs of
/// it; compressed pixels are decoded only where the slice fits `limits`.
fn slice_of(e: Elements, limits: &ReadLimits) -> Result<Slice> {
    let format = PixelFormat::of(&e)?;
    let (rows, columns, allocated, need) = (format.rows, format.columns, format.allocated, format.frame_bytes());
    let decoded;
    let data = match e.coding {
        Coding::Native => e.get(PIXEL_DATA).context("no Pixel Data")?,
        Coding::Refused => return Err(refusal(&e.syntax)),
        coding => {
            if need as u64 > limits.max_voxel_bytes {
                bail!(
                    "a {columns} x {rows} slice needs over {} MiB, the memory limit (raise it with --max-memory)",
                    limits.max_voxel_bytes >> 20
                );
            }
            if e.fragments.is_empty() {
                bail!("no Pixel Data (no compressed fragment)");
            }
            decoded = format.decode(coding, &e.fragments.concat())?;
            &decoded[..]
        }
    };
    if data.len() < need {
        bail!("Pixel Data holds {} bytes, {columns} x {rows} pixels of {allocated} bits need {need}", data.len());
    }
    let spacing = e.required(PIXEL_SPACING, "Pixel Spacing", 2)?;
    if spacing.iter().any(|&s| s <= 0.0) {
        bail!("bad Pixel Spacing: {} \\ {} mm", spacing[0], spacing[1]);
    }
    let orientation = e.required(IMAGE_ORIENTATION, "Image Orientation (Patient)", 6)?;
    let position = e.required(IMAGE_POSITION, "Image Position (Patient)", 3)?;
    let first = |tag, name| -> Result<Option<f64>> { Ok(e.numbers(tag, name)?.and_then(|v| v.first().copied())) };
    let slope = first(RESCALE_SLOPE, "Rescale Slope")?.filter(|&s| s != 0.0).unwrap_or(1.0);
    let intercept = first(RESCALE_INTERCEPT, "Rescale Intercept")?.unwrap_or(0.0);
    Ok(Slice {
        series: e.text(SERIES_UID).unwrap_or_default(),
        stack: stack_of(&e),
        description: e.text(SERIES_DESCRIPTION).unwrap_or_default(),
        coding: e.coding.name(false),
        rows,
        columns,
        pixel_spacing: [spacing[0], spacing[1]],
        orientation: std::array::from_fn(|i| orientation[i]),
        position: std::array::from_fn(|i| position[i]),
        thickness: first(SLICE_THICKNESS, "Slice Thickness")?.filter(|&t| t > 0.0),
        frame_of_reference: e.text(FRAME_OF_REFERENCE_UID).unwrap_or_default(),
        pixels: format.pixels(&data[..need]),
        rescale: (slope, intercept),
    })
}

/// The pixels of `bytes` (little endian), the bits past `stored` dropped:
/// masked, or sign-extended when `signed`.
fn pixels_of(bytes: &[u8], allocated: u32, stored: u32, signed: bool) -> Pixels {
    let shift = allocated - stored;
    match (allocated, signed) {
        (8, false) => Pixels::U8(bytes.iter().map(|&b| b & (0xffu8 >> shift)).collect()),
        (8, true) => Pixels::I16(bytes.iter().map(|&b| (((b << shift) as i8) >> shift) as i16).collect()),
        (_, false) => Pixels::U16(
            bytes.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]]) & (0xffffu16 >> shift)).collect(),
        ),
        (_, true) => Pixels::I16(
            bytes.chunks_exact(2).map(|c| ((u16::from_le_bytes([c[0], c[1]]) << shift) as i16) >> shift).collect(),
        ),
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = dot(v, v).sqrt();
    (n.is_finite() && n > 1e-6).then(|| v.map(|x| x / n))
}

/// Stacks the slices of one series, each with the name messages give it,
/// into a volume in LPS+ voxel order; its warnings say what was read other
/// than as written (a gantry tilt).
pub fn stack(mut slices: Vec<(String, Slice)>, limits: &ReadLimits) -> Result<Volume> {
    let Some((first_name, first)) = slices.first().cloned() else { bail!("no DICOM slice") };
    let row = unit([first.orientation[0], first.orientation[1], first.orientation[2]]);
    let col = unit([first.orientation[3], first.orientation[4], first.orientation[5]]);
    let (Some(row), Some(col)) = (row, col) else { bail!("{first_name}: bad Image Orientation (Patient)") };
    let Some(normal) = unit(cross(row, col)).filter(|_| dot(row, col).abs() < 1e-3) else {
        bail!("{first_name}: Image Orientation (Patient) is not two perpendicular directions")
    };
    for (name, s) in &slices {
        let same_orientation = s.orientation.iter().zip(&first.orientation).all(|(a, b)| (a - b).abs() < 1e-4);
        let same_spacing = s.pixel_spacing.iter().zip(&first.pixel_spacing).all(|(a, b)| (a - b).abs() < 1e-4);
        if (s.rows, s.columns) != (first.rows, first.columns)
            || !same_orientation
            || !same_spacing
            || s.pixels.kind() != first.pixels.kind()
        {
            bail!(
                "{name} is not shaped as {first_name} ({} x {} {} pixels of {:?} mm, orientation {:?}): the series mixes images",
                first.columns,
                first.rows,
                first.pixels.kind(),
                first.pixel_spacing,
                first.orientation
            );
        }
    }
    let (columns, rows) = (first.columns, first.rows);
    let bytes_per_voxel = if slices.iter().all(|(_, s)| s.rescale == (1.0, 0.0)) { 2 } else { 4 };
    let (dims, _) = Dims::checked([columns as i64, rows as i64, slices.len() as i64], bytes_per_voxel, limits)?;
    let along = |s: &Slice| dot(s.position, normal);
    slices.sort_by(|a, b| along(&a.1).total_cmp(&along(&b.1)));
    let mut warnings = Vec::new();
    let slice_spacing = if slices.len() == 1 {
        first.thickness.unwrap_or(1.0)
    } else {
        let gaps: Vec<f64> = slices.windows(2).map(|w| along(&w[1].1) - along(&w[0].1)).collect();
        if let Some(i) = gaps.iter().position(|&g| g < 1e-3) {
            bail!("{} and {} lie at one position: two series mixed, or a duplicate", slices[i].0, slices[i + 1].0);
        }
        let span = along(&slices[slices.len() - 1].1) - along(&slices[0].1);
        let mean = span / gaps.len() as f64;
        let (least, most) = gaps.iter().fold((f64::MAX, 0f64), |(lo, hi), &g| (lo.min(g), hi.max(g)));
        if most - least > 0.01 * mean + 1e-3 {
            let i = gaps.iter().position(|&g| g == most).unwrap_or(0);
            bail!(
                "the slices are unevenly spaced ({least:.3} to {most:.3} mm apart; the widest gap is between {} and {}): a missing slice?",
                slices[i].0,
                slices[i + 1].0
            );
        }
        // A gantry tilt: the slices' first pixels drift across the normal.
        let drift: [f64; 3] = std::array::from_fn(|a| slices[slices.len() - 1].1.position[a] - slices[0].1.position[a]);
        let sideways = cross(drift, normal);
        let tilt = dot(sideways, sideways).sqrt().atan2(dot(drift, normal)).to_degrees();
        if tilt > 0.05 {
            warnings
                .push(format!("the slices are sheared (a gantry tilt of {tilt:.1} degrees): drawn without the shear"));
        }
        mean
    };
    let samples = stacked(&slices, dims.len());
    let origin = slices[0].1.position;
    let [dr, dc] = first.pixel_spacing;
    let lps = [0, 1, 2].map(|a| [row[a] * dc, col[a] * dr, normal[a] * slice_spacing, origin[a]]);
    let sides = [columns, rows, slices.len()];
    let r = reorient(samples, sides, &ras_to_lps(&lps))?;
    let origin = Some(r.first_voxel);
    let description = quoted(&first.description);
    let source =
        format!("DICOM series {}{description}, {}, {}", first.series, slices_count(slices.len()), first.coding);
    let frame_of_reference = Some(first.frame_of_reference.clone()).filter(|f| !f.is_empty());
    let meta = VolumeMeta { warnings, source: Some(source), origin, frame_of_reference, ..Default::default() };
    Ok(Volume::new(r.dims, r.spacing, r.samples).with_meta(meta))
}

/// The slices' pixels in order, one volume, rescaled where a slice says so.
fn stacked(slices: &[(String, Slice)], len: usize) -> Samples {
    let plain = slices.iter().all(|(_, s)| s.rescale == (1.0, 0.0));
    if !plain {
        let mut out = Vec::with_capacity(len);
        for (_, s) in slices {
            let (slope, intercept) = s.rescale;
            let at = |v: f64| (v * slope + intercept) as f32;
            match &s.pixels {
                Pixels::U8(v) => out.extend(v.iter().map(|&x| at(x as f64))),
                Pixels::U16(v) => out.extend(v.iter().map(|&x| at(x as f64))),
                Pixels::I16(v) => out.extend(v.iter().map(|&x| at(x as f64))),
            }
        }
        return Samples::F32(out);
    }
    macro_rules! join {
        ($variant:ident, $out:ident) => {{
            let mut out = Vec::with_capacity(len);
            for (_, s) in slices {
                if let Pixels::$variant(v) = &s.pixels {
                    out.extend_from_slice(v);
                }
            }
            Samples::$out(out)
        }};
    }
    match &slices[0].1.pixels {
        Pixels::U8(_) => join!(U8, U8),
        Pixels::U16(_) => join!(U16, U16),
        Pixels::I16(_) => join!(I16, I16),
    }
}

/// The files of a series: `path`'s folder (`path` itself, or the folder of
/// the file given), and the series wanted (the file's; for a folder, its
/// only one). Names starting with a dot and DICOMDIR are passed over.
fn candidates(path: &Path) -> Result<(PathBuf, Vec<PathBuf>)> {
    let dir = if path.is_dir() { path.to_path_buf() } else { path.parent().unwrap_or(Path::new(".")).to_path_buf() };
    let dir = if dir.as_os_str().is_empty() { PathBuf::from(".") } else { dir };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.path())
        .filter(|p| {
            let name = p.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
            !name.starts_with('.') && !name.eq_ignore_ascii_case("DICOMDIR")
        })
        .collect();
    files.sort();
    Ok((dir, files))
}

/// Reads the DICOM series at `path` (a folder, or one file of the series),
/// reporting the files read as the stage "reading". Files that are not
/// DICOM are passed over; a folder of several series is an error that
/// lists them.
pub fn read_series(path: &Path, limits: &ReadLimits, progress: &dyn Progress) -> Result<Volume> {
    let (dir, files) = candidates(path)?;
    let wanted = if path.is_dir() {
        None
    } else {
        // Its series, from its elements alone (its pixels are read below);
        // a segmentation or a dose grid is read on its own.
        let bytes = std::fs::read(path).context("cannot read")?;
        let e = elements(&bytes)?;
        if rtstruct::is_structure_set(&e) {
            return rtstruct::read_in_folder(&e, &dir, &files, limits, progress);
        }
        if let Some(kind) = OwnFile::of(&e) {
            return read_alone(kind, &e, progress, limits);
        }
        Some((e.text(SERIES_UID).unwrap_or_default(), stack_of(&e)))
    };
    progress.start("reading", files.len() as u64);
    // Where messages name the folder: the caller names a folder given.
    let at = if path.is_dir() { String::new() } else { format!("{}: ", dir.display()) };
    // The pixels kept so far: under the memory limit, checked file by file
    // (each file's bytes are its size, read whole, then let go).
    let mut kept = 0u64;
    // Each series' slices, by series and stack.
    let mut series: Vec<(SeriesStack, Vec<(String, Slice)>)> = Vec::new();
    // The other stacks of the file given's series, passed over.
    let mut other_stacks: Vec<String> = Vec::new();
    // Series in a syntax this reader refuses, told apart from the others
    // only once all files are read.
    let mut refused: Vec<RefusedSeries> = Vec::new();
    // Files read on their own (a DICOM SEG, an RT structure set or dose
    // grid beside its scan): their series, file and kind.
    let mut own_files: Vec<(String, String, OwnFile)> = Vec::new();
    let read = |file: &PathBuf| -> Result<Option<FileRead>> {
        if !is_dicom_file(file) {
            return Ok(None);
        }
        let name = file.display().to_string();
        let bytes = std::fs::read(file).with_context(|| format!("{name}: cannot read"))?;
        // The file given is named by the caller already.
        let given = !path.is_dir() && file.file_name() == path.file_name();
        let named = |e: anyhow::Error| if given { e } else { e.context(name.clone()) };
        let e = elements(&bytes).map_err(named)?;
        let uid = e.text(SERIES_UID).unwrap_or_default();
        // Another series than the file given is passed over before its
        // pixels are looked at.
        if wanted.as_ref().is_some_and(|(w, _)| *w != uid) {
            return Ok(None);
        }
        if let Some(kind) = OwnFile::of(&e) {
            return Ok(Some(FileRead::OwnFile(uid, name, kind)));
        }
        if !holds_image(&e) {
            return Ok(None);
        }
        // And so is another stack of its series.
        let stack = stack_of(&e);
        if wanted.as_ref().is_some_and(|(_, w)| *w != stack) {
            return Ok(Some(FileRead::OtherStack(stack)));
        }
        // What a file not read is, for the folder's list: a syntax this
        // reader refuses.
        let syntax = (e.coding == Coding::Refused).then(|| syntax_name(&e.syntax));
        match (slices_of(e, &name, limits).map_err(named), syntax) {
            (Ok(slices), _) => Ok(Some(FileRead::Slices(slices))),
            (Err(why), Some(syntax)) if wanted.is_none() => Ok(Some(FileRead::Refused(uid, name, syntax, why))),
            (Err(why), _) => Err(why),
        }
    };
    // A few files at a time in parallel (decoding compressed slices is most
    // of the time), in order, so that the limit is checked file by file.
    let batch = 4 * rayon::current_num_threads();
    for files in files.chunks(batch) {
        let slices: Vec<Result<Option<FileRead>>> = files.par_iter().map(read).collect();
        for slice in slices {
            progress.advance(1);
            let slices = match slice? {
                None => continue,
                Some(FileRead::Refused(uid, name, syntax, why)) => {
                    match refused.iter_mut().find(|r| r.uid == uid) {
                        Some(r) => r.files += 1,
                        None => refused.push(RefusedSeries { uid, files: 1, first: name, syntax, why }),
                    }
                    continue;
                }
                Some(FileRead::OwnFile(uid, name, kind)) => {
                    own_files.push((uid, name, kind));
                    continue;
                }
                Some(FileRead::OtherStack(stack)) => {
                    if !other_stacks.contains(&stack) {
                        other_stacks.push(stack);
                    }
                    continue;
                }
                Some(FileRead::Slices(slices)) => slices,
            };
            for (name, slice) in slices {
                kept += 2 * (slice.rows * slice.columns) as u64;
                if kept > limits.max_voxel_bytes {
                    bail!(
                        "{at}the series' slices need over {} MiB, the memory limit (raise it with --max-memory)",
                        limits.max_voxel_bytes >> 20
                    );
                }
                let key = SeriesStack { uid: slice.series.clone(), stack: slice.stack.clone() };
                match series.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, slices)) => slices.push((name, slice)),
                    None => series.push((key, vec![(name, slice)])),
                }
            }
        }
    }
    // The refused series that no readable file belongs to.
    let others: Vec<&RefusedSeries> = refused.iter().filter(|r| !series.iter().any(|(k, _)| k.uid == r.uid)).collect();
    match (series.len() + others.len() + own_files.len(), refused.is_empty()) {
        (0, true) => bail!("{at}no DICOM slice there"),
        // A folder holding one file read on its own, alone.
        (1, true) if series.is_empty() => {
            let (_, name, kind) = &own_files[0];
            if *kind == OwnFile::StructureSet {
                bail!("{name}: an RT structure set is drawn on the grid of the series it references, and no series is beside it");
            }
            let bytes = std::fs::read(name).with_context(|| format!("{name}: cannot read"))?;
            let e = elements(&bytes).with_context(|| name.clone())?;
            read_alone(*kind, &e, &crate::progress::Silent, limits).with_context(|| name.clone())
        }
        // One series, some (or all) of whose files are refused: the first.
        (1, false) => Err(refused.remove(0).why),
        (1, true) => {
            let mut vol = stack(series.remove(0).1, limits)?;
            if let (Some((_, stack)), false) = (&wanted, other_stacks.is_empty()) {
                // Said where the source is: one stack of several.
                other_stacks.push(stack.clone());
                other_stacks.sort_by(|a, b| stack_order(a).partial_cmp(&stack_order(b)).unwrap_or(Ordering::Equal));
                let n = other_stacks.len();
                let list = if n <= 6 { format!(" ({})", other_stacks.join("; ")) } else { String::new() };
                let source = vol.meta.source.get_or_insert_with(String::new);
                source.push_str(&format!(", {stack}, one of {n} in the series{list}"));
            }
            Ok(vol)
        }
        (n, _) => {
            // A series of several stacks: each is listed apart.
            let stacks = |uid: &str| series.iter().filter(|(k, _)| k.uid == uid).count();
            let read = series.iter().map(|(k, s)| {
                let stack = if stacks(&k.uid) > 1 { format!(" {}", k.stack) } else { String::new() };
                format!("{}{stack} ({}, e.g. {})", k.uid, slices_count(s.len()), s[0].0)
            });
            let not_read = others
                .iter()
                .map(|r| format!("{} ({}, e.g. {}; not read: {})", r.uid, slices_count(r.files), r.first, r.syntax));
            let own_files = own_files.iter().map(|(uid, name, kind)| format!("{uid} ({}, {name})", kind.name()));
            let list: Vec<String> = read.chain(not_read).chain(own_files).collect();
            bail!("{at}the folder holds {n} DICOM series: give one file of the one to read: {}", list.join("; "))
        }
    }
}

/// A file read on its own, from its elements (a file: one step of
/// reading).
fn read_alone(kind: OwnFile, e: &Elements, progress: &dyn Progress, limits: &ReadLimits) -> Result<Volume> {
    progress.start("reading", 1);
    let vol = kind.read(e, limits);
    progress.advance(1);
    vol
}

/// A label map's planes (`labels`, plane after plane) as the slices of a
/// series, for [`stack`]: each a copy of `template` at its position, its
/// pixels in bytes unless a label is past 255 (`wide`). SEGs and structure
/// sets go through the series' own stacking this way.
fn label_slices(labels: &[u16], positions: &[[f64; 3]], template: &Slice, wide: bool) -> Vec<(String, Slice)> {
    labels
        .chunks_exact(template.rows * template.columns)
        .zip(positions)
        .enumerate()
        .map(|(k, (plane, &position))| {
            let pixels =
                if wide { Pixels::U16(plane.to_vec()) } else { Pixels::U8(plane.iter().map(|&l| l as u8).collect()) };
            (format!("plane {k}"), Slice { position, pixels, ..template.clone() })
        })
        .collect()
}

/// A file's SOP class: the data set's, else its file meta's.
fn sop_class(e: &Elements) -> String {
    e.text(SOP_CLASS).or_else(|| e.text(MEDIA_SOP_CLASS)).unwrap_or_default()
}

/// Whether a file's elements hold an image (else a plan, a report, a
/// presentation state: passed over in a folder).
fn holds_image(e: &Elements) -> bool {
    e.get(ROWS).is_some() || e.get(PIXEL_DATA).is_some() || !e.fragments.is_empty()
}

/// A series in a syntax this reader refuses, as [`read_series`] met it:
/// its files, the first one, the syntax and that file's error.
struct RefusedSeries {
    uid: String,
    files: usize,
    first: String,
    syntax: String,
    why: anyhow::Error,
}

/// A series of slices in a folder: its UID and stack (the echoes of a
/// multi-echo MR, or the time points of a dynamic one, share one UID, and
/// each is a volume of its own, as 3D Slicer and dcm2niix split them).
#[derive(Clone, Debug, PartialEq, Eq)]
struct SeriesStack {
    uid: String,
    stack: String,
}

/// Which stack of its series a file's image is in: `echo 2`, `time point
/// 3`, `echo 2, time point 3`, from Echo Numbers and Temporal Position
/// Identifier as written (empty where it gives neither).
fn stack_of(e: &Elements) -> String {
    let parts = [("echo", ECHO_NUMBERS), ("time point", TEMPORAL_POSITION)];
    let named: Vec<String> = parts
        .iter()
        .filter_map(|(name, tag)| e.text(*tag).filter(|v| !v.is_empty()).map(|v| format!("{name} {v}")))
        .collect();
    named.join(", ")
}

/// The numbers of a stack's name, to sort stacks by (`echo 10` after
/// `echo 9`).
fn stack_order(stack: &str) -> Vec<f64> {
    stack.split(|c: char| !(c.is_ascii_digit() || c == '.')).filter_map(|n| n.parse().ok()).collect()
}

/// A Series Description as messages quote it after the UID (nothing for
/// none).
fn quoted(description: &str) -> String {
    match description {
        "" => String::new(),
        d => format!(" \"{d}\""),
    }
}

/// "1 slice", "7 slices".
fn slices_count(n: usize) -> String {
    format!("{n} slice{}", if n == 1 { "" } else { "s" })
}

/// What [`read_series`] makes of one file of the folder: its slices (with
/// their names), a file read on its own, or a file in a refused syntax: its
/// series, name, syntax and error.
enum FileRead {
    /// Its slices, each with its name (a multi-frame file's frames).
    Slices(Vec<(String, Slice)>),
    /// A DICOM SEG, an RT structure set or dose grid: its series, name and
    /// kind.
    OwnFile(String, String, OwnFile),
    Refused(String, String, String, anyhow::Error),
    /// Another stack of the series of the file given: its name.
    OtherStack(String),
}

/// The files read on their own, not as a series' slices, that a folder may
/// hold beside its scan.
#[derive(Clone, Copy, Debug, PartialEq)]
enum OwnFile {
    Seg,
    StructureSet,
    Dose,
}

impl OwnFile {
    fn of(e: &Elements) -> Option<OwnFile> {
        if seg::is_segmentation(e) {
            Some(OwnFile::Seg)
        } else if rtstruct::is_structure_set(e) {
            Some(OwnFile::StructureSet)
        } else if dose::is_dose(e) {
            Some(OwnFile::Dose)
        } else {
            None
        }
    }

    fn name(self) -> &'static str {
        match self {
            OwnFile::Seg => "a DICOM SEG",
            OwnFile::StructureSet => "an RT structure set",
            OwnFile::Dose => "an RT dose grid",
        }
    }

    /// The file read from its elements alone: a structure set needs its
    /// series, so it is refused.
    fn read(self, e: &Elements, limits: &ReadLimits) -> Result<Volume> {
        match self {
            OwnFile::Seg => seg::read(e, limits),
            OwnFile::Dose => dose::read(e, limits),
            OwnFile::StructureSet => bail!(
                "an RT structure set is drawn on the grid of the series it references: give its file in that series' folder"
            ),
        }
    }
}
