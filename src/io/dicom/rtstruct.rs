//! DICOM RT Structure Sets (RTSTRUCT): the contours a radiotherapy planning
//! system draws on a CT, read into a label map on that CT's grid, with the
//! structures' names and colours.
//!
//! A structure set holds no voxels: each structure (ROI) is a stack of
//! closed polygons in patient coordinates (LPS mm), one or more a slice. So
//! it is drawn on the grid of the series it references (RT Referenced
//! Series), which must lie in its folder, as planning systems export the
//! two side by side; failing a series of that UID, the one series of its
//! Frame of Reference there. Each polygon goes to the nearest slice plane
//! (within half a slice spacing), and the pixels whose centres it encloses
//! are the structure's, by the even-odd rule: the polygons of one structure
//! on one slice are combined by exclusive or, so that a polygon inside
//! another is a hole, as dicompyler-core combines them for its dose-volume
//! histograms.
//!
//! Structures overlap by design (the body outline, EXTERNAL, holds the
//! organs; a planning target volume holds its tumour), but a label map has
//! one label a voxel. So the smaller structure is drawn where two overlap,
//! and the larger one shows around it: hiding or fading the body shows the
//! organs. A warning gives the voxels overlapped. Each structure's label is
//! its ROI Number, or, where those do not fit 1..65535, its place in the
//! Structure Set ROI Sequence.
//!
//! Point and open contours (markers, lines) enclose nothing and are passed
//! over, with a warning; so are polygons off the grid's slices.
//!
//! Read with the series reader's element walk ([`super::Elements`]), for
//! the reasons its module doc gives.

use super::{cross, dot, unit, Elements, Pixels, Slice, Tag};
use super::{FRAME_OF_REFERENCE_UID, IMAGE_ORIENTATION, IMAGE_POSITION, PIXEL_SPACING, SERIES_DESCRIPTION, SERIES_UID};
use crate::io::colors::LabelEntry;
use crate::progress::Progress;
use crate::volume::{Dims, ReadLimits, Volume};
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// RT Structure Set Storage.
const RT_STRUCTURE_SET_STORAGE: &str = "1.2.840.10008.5.1.4.1.1.481.3";

const STRUCTURE_SET_LABEL: Tag = (0x3006, 0x0002);
const REFERENCED_FRAME_OF_REFERENCES: Tag = (0x3006, 0x0010);
const RT_REFERENCED_STUDIES: Tag = (0x3006, 0x0012);
const RT_REFERENCED_SERIES: Tag = (0x3006, 0x0014);
const STRUCTURE_SET_ROIS: Tag = (0x3006, 0x0020);
const ROI_NUMBER: Tag = (0x3006, 0x0022);
const ROI_NAME: Tag = (0x3006, 0x0026);
const ROI_DISPLAY_COLOR: Tag = (0x3006, 0x002a);
const ROI_CONTOURS: Tag = (0x3006, 0x0039);
const CONTOURS: Tag = (0x3006, 0x0040);
const CONTOUR_GEOMETRIC_TYPE: Tag = (0x3006, 0x0042);
const CONTOUR_DATA: Tag = (0x3006, 0x0050);
const REFERENCED_ROI_NUMBER: Tag = (0x3006, 0x0084);

/// Whether a file's SOP class is an RT Structure Set's.
pub(super) fn is_structure_set(e: &Elements) -> bool {
    super::sop_class(e) == RT_STRUCTURE_SET_STORAGE
}

/// The series a structure set is drawn on, as it names them: the
/// referenced series' UIDs, and the Frames of Reference.
struct References {
    series: Vec<String>,
    frames: Vec<String>,
}

/// The series and Frames of Reference a structure set's file references.
fn references(e: &Elements) -> Result<References> {
    let mut refs = References { series: Vec::new(), frames: Vec::new() };
    for frame in e.items(REFERENCED_FRAME_OF_REFERENCES)? {
        refs.frames.extend(frame.text(FRAME_OF_REFERENCE_UID).filter(|u| !u.is_empty()));
        for study in frame.items(RT_REFERENCED_STUDIES)? {
            for series in study.items(RT_REFERENCED_SERIES)? {
                refs.series.extend(series.text(SERIES_UID).filter(|u| !u.is_empty()));
            }
        }
    }
    Ok(refs)
}

/// One image file of a structure set's folder: its name, series, Frame of
/// Reference and plane (or why it could not be read).
struct FolderImage {
    name: String,
    series: String,
    frame: String,
    plane: Result<GridPlane>,
}

/// An RT structure set's label map (a file: its elements `e`), drawn on the
/// grid of the series it references among `files` of folder `dir`; the
/// folder's files are read as the stage "reading" (their elements alone).
pub(super) fn read_in_folder(
    e: &Elements,
    dir: &Path,
    files: &[PathBuf],
    limits: &ReadLimits,
    progress: &dyn Progress,
) -> Result<Volume> {
    let refs = references(e)?;
    progress.start("reading", files.len() as u64);
    let images: Vec<FolderImage> = files
        .par_iter()
        .filter_map(|file| {
            let image = folder_image(file);
            progress.advance(1);
            let name = file.display().to_string();
            match image {
                Ok(None) => None,
                Ok(Some((series, frame, plane))) => Some(FolderImage { name, series, frame, plane }),
                // An unreadable file may be of the series: said if it is.
                Err(why) => Some(FolderImage { name, series: String::new(), frame: String::new(), plane: Err(why) }),
            }
        })
        .collect();
    let Some(series) = referenced_series(&refs, &images) else {
        let wanted = match (refs.series.first(), refs.frames.first()) {
            (Some(s), _) => format!("it references series {s}"),
            (None, Some(f)) => format!("it references a series of Frame of Reference {f}"),
            (None, None) => "it names none".to_string(),
        };
        bail!(
            "an RT structure set is drawn on the grid of the series it references; {wanted}, which is not in {}",
            dir.display()
        );
    };
    let mut grid = Vec::new();
    for image in images {
        match image.plane {
            Ok(p) if image.series == series => grid.push(p),
            Err(why) if image.series == series || image.series.is_empty() => return Err(why.context(image.name)),
            _ => {}
        }
    }
    read_on(e, grid, &series, limits)
}

/// An image file's series, Frame of Reference and plane; none for a file
/// that is not DICOM or holds no image.
fn folder_image(file: &Path) -> Result<Option<(String, String, Result<GridPlane>)>> {
    if !super::is_dicom_file(file) {
        return Ok(None);
    }
    let bytes = std::fs::read(file).context("cannot read")?;
    let e = super::elements(&bytes)?;
    if super::OwnFile::of(&e).is_some() || !super::holds_image(&e) {
        return Ok(None);
    }
    let series = e.text(SERIES_UID).unwrap_or_default();
    Ok(Some((series, e.text(FRAME_OF_REFERENCE_UID).unwrap_or_default(), grid_plane_of(&e))))
}

/// The series of `images` a structure set is drawn on: the first it
/// references that is there; failing that, the one series there of its
/// Frame of Reference.
fn referenced_series(refs: &References, images: &[FolderImage]) -> Option<String> {
    if let Some(s) = refs.series.iter().find(|s| images.iter().any(|i| i.series == **s)) {
        return Some(s.clone());
    }
    let mut of_frame: Vec<&str> =
        images.iter().filter(|i| refs.frames.contains(&i.frame)).map(|i| i.series.as_str()).collect();
    of_frame.sort();
    of_frame.dedup();
    (of_frame.len() == 1).then(|| of_frame[0].to_string())
}

/// One slice plane of the grid a structure set is drawn on: a slice of its
/// CT, without pixels.
#[derive(Clone, Debug)]
pub struct GridPlane {
    pub rows: usize,
    pub columns: usize,
    /// Between rows, then between columns (mm).
    pub pixel_spacing: [f64; 2],
    /// The directions of a row and of a column, LPS.
    pub orientation: [f64; 6],
    /// The first pixel's centre, LPS mm.
    pub position: [f64; 3],
}

impl GridPlane {
    /// `planes` axial planes of `columns` x `rows` pixels, `slice_spacing`
    /// apart from `origin` up (for tests and fuzzing).
    pub fn axial_stack(
        (columns, rows, planes): (usize, usize, usize),
        pixel_spacing: [f64; 2],
        slice_spacing: f64,
        origin: [f64; 3],
    ) -> Vec<GridPlane> {
        (0..planes)
            .map(|k| GridPlane {
                rows,
                columns,
                pixel_spacing,
                orientation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                position: [origin[0], origin[1], origin[2] + slice_spacing * k as f64],
            })
            .collect()
    }
}

/// The grid of a series' planes (one shape and orientation, sorted along
/// their normal), as [`super::stack`] stacks them.
struct Grid {
    planes: Vec<GridPlane>,
    row: [f64; 3],
    col: [f64; 3],
    normal: [f64; 3],
    /// Each plane's place along the normal (mm), ascending.
    along: Vec<f64>,
    /// The mean distance between planes (mm).
    spacing: f64,
}

impl Grid {
    fn new(mut planes: Vec<GridPlane>) -> Result<Grid> {
        let Some(first) = planes.first().cloned() else { bail!("the referenced series has no slice") };
        let o = first.orientation;
        let (Some(row), Some(col)) = (unit([o[0], o[1], o[2]]), unit([o[3], o[4], o[5]])) else {
            bail!("the referenced series has a bad Image Orientation (Patient)")
        };
        let Some(normal) = unit(cross(row, col)).filter(|_| dot(row, col).abs() < 1e-3) else {
            bail!("the referenced series' Image Orientation (Patient) is not two perpendicular directions")
        };
        planes.sort_by(|a, b| dot(a.position, normal).total_cmp(&dot(b.position, normal)));
        let along: Vec<f64> = planes.iter().map(|p| dot(p.position, normal)).collect();
        let spacing =
            if along.len() > 1 { (along[along.len() - 1] - along[0]) / (along.len() - 1) as f64 } else { 1.0 };
        if !(spacing.is_finite() && spacing > 1e-3) {
            bail!("the referenced series' slices lie at one position");
        }
        Ok(Grid { planes, row, col, normal, along, spacing })
    }

    /// The plane nearest to `d` along the normal, within half a spacing.
    fn plane_at(&self, d: f64) -> Option<usize> {
        let i = self.along.partition_point(|&a| a < d);
        let near = [i.checked_sub(1), (i < self.along.len()).then_some(i)];
        near.into_iter()
            .flatten()
            .min_by(|&a, &b| (self.along[a] - d).abs().total_cmp(&(self.along[b] - d).abs()))
            .filter(|&k| (self.along[k] - d).abs() <= 0.5 * self.spacing)
    }
}

/// One structure: its ROI Number, label, name and colour.
struct Structure {
    number: f64,
    label: u16,
    name: Option<String>,
    color: Option<[u8; 3]>,
}

/// A closed polygon on plane `plane`, of structure `structure` (an index),
/// its vertices in the plane's pixel coordinates (column, row).
struct Polygon {
    structure: usize,
    plane: usize,
    points: Vec<[f64; 2]>,
}

/// What the drawing made, for the metadata: the polygons drawn, each
/// structure's voxels, the voxels overlapped, and what was passed over.
struct Drawing {
    polygons: usize,
    voxels: Vec<u64>,
    overlaps: u64,
    passed: PassedOver,
}

/// What was passed over, for the warnings.
#[derive(Default)]
struct PassedOver {
    open: usize,
    off_grid: usize,
    not_flat: usize,
}

/// Reads a structure set's elements into a label map on the grid of
/// `planes` (its series' slices), in LPS+ voxel order.
pub(super) fn read_on(e: &Elements, planes: Vec<GridPlane>, series: &str, limits: &ReadLimits) -> Result<Volume> {
    let grid = Grid::new(planes)?;
    let (rows, columns) = (grid.planes[0].rows, grid.planes[0].columns);
    if grid.planes.iter().any(|p| (p.rows, p.columns) != (rows, columns)) {
        bail!("the referenced series mixes slices of different sizes");
    }
    Dims::checked([columns as i64, rows as i64, grid.planes.len() as i64], 2, limits)?;
    let contours = e.items(ROI_CONTOURS)?;
    let (structures, renumbered) = structures(e, &contours)?;
    let mut passed = PassedOver::default();
    let polygons = polygons(&contours, &structures, &grid, &mut passed)?;
    let (labels, overlaps) = draw(&grid, &structures, &polygons, rows * columns);
    // Each structure's voxels as drawn (the smaller ones over the larger).
    let mut index = vec![usize::MAX; 1 << 16];
    for (i, s) in structures.iter().enumerate() {
        index[s.label as usize] = i;
    }
    let mut voxels = vec![0u64; structures.len()];
    for &l in labels.iter().filter(|&&l| l != 0) {
        voxels[index[l as usize]] += 1;
    }
    let drawing = Drawing { polygons: polygons.len(), voxels, overlaps, passed };
    let wide = structures.iter().any(|s| s.label > 255);
    let frame = references(e)?.frames.into_iter().next().unwrap_or_default();
    let slices = label_slices(&grid, &labels, wide, series, &frame);
    drop(labels);
    let mut vol = super::stack(slices, limits).with_context(|| format!("the series {series}"))?;
    describe(&mut vol, e, &structures, &drawing, series);
    if renumbered {
        vol.meta.warnings.push(
            "the ROI Numbers are not labels 1..65535, each once: the structures are labelled 1..N in their order"
                .to_string(),
        );
    }
    Ok(vol)
}

/// The structures, in the order of the Structure Set ROI Sequence, with
/// their colours from `contours` (the ROI Contour Sequence); and whether
/// they were renumbered, their ROI Numbers not fitting labels.
fn structures(e: &Elements, contours: &[Elements]) -> Result<(Vec<Structure>, bool)> {
    let rois = e.items(STRUCTURE_SET_ROIS)?;
    if rois.is_empty() {
        bail!("an RT structure set without structures (no Structure Set ROI Sequence)");
    }
    let mut numbers = Vec::with_capacity(rois.len());
    for roi in &rois {
        let n = roi.numbers(ROI_NUMBER, "ROI Number")?.and_then(|v| v.first().copied());
        numbers.push(n.context("a structure without an ROI Number")?);
    }
    // ROI Numbers are labels where they fit, each once.
    let fits = numbers.iter().all(|&n| n.fract() == 0.0 && (1.0..=65535.0).contains(&n));
    let mut sorted = numbers.clone();
    sorted.sort_by(f64::total_cmp);
    sorted.dedup();
    let as_numbers = fits && sorted.len() == numbers.len();
    if rois.len() > 65535 {
        bail!("{} structures: at most 65535 are read", rois.len());
    }
    let colors = colors(contours, &numbers)?;
    let structures = rois
        .iter()
        .enumerate()
        .map(|(i, roi)| Structure {
            number: numbers[i],
            label: if as_numbers { numbers[i] as u16 } else { i as u16 + 1 },
            name: roi.text(ROI_NAME).filter(|n| !n.is_empty()),
            color: colors[i],
        })
        .collect();
    Ok((structures, !as_numbers))
}

/// Each structure's ROI Display Color, by its ROI Number.
fn colors(contours: &[Elements], numbers: &[f64]) -> Result<Vec<Option<[u8; 3]>>> {
    let mut out = vec![None; numbers.len()];
    for c in contours {
        let Some(n) = c.numbers(REFERENCED_ROI_NUMBER, "Referenced ROI Number")?.and_then(|v| v.first().copied())
        else {
            continue;
        };
        let color = c.numbers(ROI_DISPLAY_COLOR, "ROI Display Color")?.filter(|v| v.len() == 3);
        if let (Some(i), Some(v)) = (numbers.iter().position(|&m| m == n), color) {
            out[i] = Some([v[0], v[1], v[2]].map(|x| x.clamp(0.0, 255.0) as u8));
        }
    }
    Ok(out)
}

/// The structures' closed polygons (from `contours`, the ROI Contour
/// Sequence), each on its plane of the grid.
fn polygons(
    contours: &[Elements],
    structures: &[Structure],
    grid: &Grid,
    passed: &mut PassedOver,
) -> Result<Vec<Polygon>> {
    let mut out = Vec::new();
    for roi in contours {
        let n = roi.numbers(REFERENCED_ROI_NUMBER, "Referenced ROI Number")?.and_then(|v| v.first().copied());
        let Some(structure) = structures.iter().position(|s| Some(s.number) == n) else {
            bail!(
                "an ROI Contour Sequence item references ROI Number {}, which the Structure Set ROI Sequence does not describe",
                n.map_or("(none)".to_string(), |n| n.to_string())
            );
        };
        for contour in roi.items(CONTOURS)? {
            if contour.text(CONTOUR_GEOMETRIC_TYPE).as_deref() != Some("CLOSED_PLANAR") {
                passed.open += 1;
                continue;
            }
            let data = contour.numbers(CONTOUR_DATA, "Contour Data")?.unwrap_or_default();
            if data.len() % 3 != 0 {
                bail!("bad Contour Data: {} numbers, not x, y, z triples", data.len());
            }
            if data.len() < 9 {
                // Fewer than 3 points enclose nothing.
                continue;
            }
            match place(&data, grid) {
                Placed::On(plane, points) => out.push(Polygon { structure, plane, points }),
                Placed::OffGrid => passed.off_grid += 1,
                Placed::NotFlat => passed.not_flat += 1,
            }
        }
    }
    Ok(out)
}

enum Placed {
    On(usize, Vec<[f64; 2]>),
    OffGrid,
    NotFlat,
}

/// A polygon's plane of the grid and its vertices there, in pixels.
fn place(data: &[f64], grid: &Grid) -> Placed {
    let points = data.chunks_exact(3).map(|p| [p[0], p[1], p[2]]);
    let (mut lo, mut hi, mut sum) = (f64::MAX, f64::MIN, 0.0);
    for p in points.clone() {
        let d = dot(p, grid.normal);
        (lo, hi, sum) = (lo.min(d), hi.max(d), sum + d);
    }
    if hi - lo > 0.5 * grid.spacing {
        return Placed::NotFlat;
    }
    let Some(k) = grid.plane_at(sum / (data.len() / 3) as f64) else { return Placed::OffGrid };
    let plane = &grid.planes[k];
    let [dr, dc] = plane.pixel_spacing;
    let pixels = points
        .map(|p| {
            let off: [f64; 3] = std::array::from_fn(|a| p[a] - plane.position[a]);
            [dot(off, grid.row) / dc, dot(off, grid.col) / dr]
        })
        .collect();
    Placed::On(k, pixels)
}

/// The first and last of `rows` whose pixel centres polygon `points` may
/// enclose (none if it lies beyond them).
fn rows_spanned(points: &[[f64; 2]], rows: usize) -> Option<(usize, usize)> {
    let (lo, hi) = points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
    let first = lo.ceil().max(0.0);
    let last = hi.floor().min(rows as f64 - 1.0);
    (first <= last).then_some((first as usize, last as usize))
}

/// Fills polygon `points` (pixel coordinates) into `mask` (rows of
/// `columns`) by exclusive or: the pixels whose centres it encloses, by the
/// even-odd rule, a centre on a left edge inside and on a right one not.
fn fill(points: &[[f64; 2]], mask: &mut [bool], columns: usize) {
    let Some((first, last)) = rows_spanned(points, mask.len() / columns) else { return };
    let mut xs = Vec::new();
    for j in first..=last {
        let y = j as f64;
        xs.clear();
        for (i, a) in points.iter().enumerate() {
            let b = &points[(i + 1) % points.len()];
            if (a[1] <= y) != (b[1] <= y) {
                xs.push(a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]));
            }
        }
        xs.sort_by(f64::total_cmp);
        let row = &mut mask[j * columns..(j + 1) * columns];
        for span in xs.chunks_exact(2) {
            let from = span[0].ceil().clamp(0.0, columns as f64) as usize;
            let to = span[1].ceil().clamp(0.0, columns as f64) as usize;
            for m in &mut row[from..to.max(from)] {
                *m = !*m;
            }
        }
    }
}

/// The label map, plane by plane (in parallel): each structure's polygons
/// filled, the smaller structure drawn where two overlap; and the voxels
/// overlapped.
fn draw(grid: &Grid, structures: &[Structure], polygons: &[Polygon], plane: usize) -> (Vec<u16>, u64) {
    let columns = grid.planes[0].columns;
    let mut of_plane: Vec<Vec<&Polygon>> = (0..grid.planes.len()).map(|_| Vec::new()).collect();
    for p in polygons {
        of_plane[p.plane].push(p);
    }
    // A plane's mask of one structure, its polygons combined: the pixels
    // of the rows they span (cleared first), none if it has no polygon
    // there.
    let rows = grid.planes[0].rows;
    let structure_mask = |polygons: &[&Polygon], s: usize, mask: &mut Vec<bool>| -> std::ops::Range<usize> {
        mask.resize(plane, false);
        let of_structure = || polygons.iter().filter(move |p| p.structure == s);
        let spans = of_structure().filter_map(|p| rows_spanned(&p.points, rows));
        let Some((first, last)) = spans.reduce(|a, b| (a.0.min(b.0), a.1.max(b.1))) else { return 0..0 };
        let span = first * columns..(last + 1) * columns;
        mask[span.clone()].fill(false);
        for p in of_structure() {
            fill(&p.points, mask, columns);
        }
        span
    };
    // Each structure's voxels, then the order of drawing: larger first.
    let sizes = of_plane
        .par_iter()
        .map(|polygons| {
            let mut mask = Vec::new();
            let mut sizes = vec![0u64; structures.len()];
            for (s, size) in sizes.iter_mut().enumerate() {
                let span = structure_mask(polygons, s, &mut mask);
                *size += mask[span].iter().filter(|&&m| m).count() as u64;
            }
            sizes
        })
        .reduce(|| vec![0u64; structures.len()], |a, b| a.iter().zip(&b).map(|(x, y)| x + y).collect());
    let mut order: Vec<usize> = (0..structures.len()).collect();
    order.sort_by_key(|&s| (std::cmp::Reverse(sizes[s]), s));
    let mut labels = vec![0u16; plane * grid.planes.len()];
    let overlaps = labels
        .par_chunks_mut(plane)
        .zip(&of_plane)
        .map(|(out, polygons)| {
            let mut mask = Vec::new();
            let mut overlaps = 0u64;
            for &s in &order {
                let span = structure_mask(polygons, s, &mut mask);
                let label = structures[s].label;
                for (o, _) in out[span.clone()].iter_mut().zip(&mask[span]).filter(|(_, &m)| m) {
                    overlaps += (*o != 0) as u64;
                    *o = label;
                }
            }
            overlaps
        })
        .sum();
    (labels, overlaps)
}

/// The label map's planes as the slices of a series, for [`super::stack`],
/// at the grid's planes, in the structure set's Frame of Reference.
fn label_slices(grid: &Grid, labels: &[u16], wide: bool, series: &str, frame: &str) -> Vec<(String, Slice)> {
    let first = &grid.planes[0];
    let template = Slice {
        series: series.to_string(),
        stack: String::new(),
        description: String::new(),
        coding: "uncompressed",
        rows: first.rows,
        columns: first.columns,
        pixel_spacing: first.pixel_spacing,
        orientation: first.orientation,
        position: first.position,
        thickness: Some(grid.spacing),
        frame_of_reference: frame.to_string(),
        pixels: Pixels::U8(Vec::new()),
        rescale: (1.0, 0.0),
    };
    let positions: Vec<[f64; 3]> = grid.planes.iter().map(|p| p.position).collect();
    super::label_slices(labels, &positions, &template, wide)
}

/// The label map's metadata: the structures as its label table, what was
/// passed over and overlapped, and what `info` says it was read as.
fn describe(vol: &mut Volume, e: &Elements, structures: &[Structure], drawing: &Drawing, series: &str) {
    let (passed, overlaps, polygons) = (&drawing.passed, drawing.overlaps, drawing.polygons);
    vol.meta.label_table = structures
        .iter()
        .map(|s| LabelEntry {
            label: s.label as u32,
            name: s.name.clone(),
            color: s.color,
            visible: true,
            opacity: None,
        })
        .collect();
    vol.meta.label_map = true;
    let warnings = &mut vol.meta.warnings;
    if overlaps > 0 {
        warnings.push(format!(
            "structures overlap in {overlaps} voxels; the smaller structure is drawn there (surfcast draws one label a voxel)"
        ));
    }
    let counted = |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    let mut passed_over = Vec::new();
    if passed.open > 0 {
        passed_over
            .push(counted(passed.open, "point or open contour", "point or open contours") + " (enclosing nothing)");
    }
    if passed.off_grid > 0 {
        passed_over.push(counted(passed.off_grid, "polygon", "polygons") + " off the series' slices");
    }
    if passed.not_flat > 0 {
        passed_over.push(counted(passed.not_flat, "polygon", "polygons") + " not in a slice's plane");
    }
    if !passed_over.is_empty() {
        warnings.push(format!("passed over {}", passed_over.join(", ")));
    }
    let empty: Vec<String> = structures
        .iter()
        .zip(&drawing.voxels)
        .filter(|(_, &n)| n == 0)
        .map(|(s, _)| format!("{} ({})", s.name.as_deref().unwrap_or("unnamed"), s.label))
        .collect();
    if !empty.is_empty() {
        warnings.push(format!("no voxel drawn of {}", empty.join(", ")));
    }
    let label = super::quoted(&e.text(STRUCTURE_SET_LABEL).unwrap_or_default());
    let description = super::quoted(&e.text(SERIES_DESCRIPTION).unwrap_or_default());
    let count = structures.len();
    vol.meta.source = Some(format!(
        "DICOM RT structure set{label}{description}, {count} structure{}, {polygons} polygons, drawn on DICOM series {series}",
        if count == 1 { "" } else { "s" },
    ));
}

/// The grid of a series' slices, from their files' elements alone (their
/// pixels are not decoded); a multi-frame image is refused.
fn grid_plane_of(e: &Elements) -> Result<GridPlane> {
    if super::groups::frame_count(e)? > 1 {
        bail!("a structure set drawn on a multi-frame image is not supported");
    }
    let (rows, columns) = super::image_size(e)?;
    let spacing = e.required(PIXEL_SPACING, "Pixel Spacing", 2)?;
    if spacing.iter().any(|&s| s <= 0.0) {
        bail!("bad Pixel Spacing: {} \\ {} mm", spacing[0], spacing[1]);
    }
    let orientation = e.required(IMAGE_ORIENTATION, "Image Orientation (Patient)", 6)?;
    let position = e.required(IMAGE_POSITION, "Image Position (Patient)", 3)?;
    Ok(GridPlane {
        rows,
        columns,
        pixel_spacing: [spacing[0], spacing[1]],
        orientation: std::array::from_fn(|i| orientation[i]),
        position: std::array::from_fn(|i| position[i]),
    })
}
