//! Surface modes and the smooth surface's field.
//!
//! `Voxel` draws each object as its exact voxel surface (SPEC.md). `Smooth`
//! draws the zero level of a scalar field `phi` sampled at voxel centres and
//! interpolated trilinearly, so the surface passes between voxel centres and
//! its normal (the field's gradient) turns continuously:
//! - from a label map, `phi` is the mask of the visible objects filtered by a
//!   Gaussian whose width is set in millimetres (never under
//!   [`MIN_SIGMA_VOXELS`] along an axis, so thick slices lose their
//!   terraces), minus one half (Hadwiger et al. 2003's filtered mask);
//! - from a scan thresholded with `--threshold`, `phi` is the intensity's
//!   signed distance to the nearest threshold between a visible and a
//!   hidden label, so the surface is the iso-surface of the trilinearly
//!   interpolated scan at that threshold (what marching cubes gives);
//! - from a label map placed by its scan (`--place scene`), the same, at
//!   the intensities found to separate its labels (`placement`).
//!
//! Either way `phi` is then clamped so that it is positive exactly at the
//! voxels of visible objects and negative elsewhere. That constraint is what
//! keeps one-voxel plates and vessels, which a filter alone would dissolve,
//! and it keeps skipping exact: a trilinear cell with no visible corner has
//! no positive value, so only cells next to a visible voxel can hold the
//! surface. Hidden objects are outside (the field is rebuilt when
//! visibility changes), and touching visible objects share one field, so
//! their common boundary has no gap or seam. Outside the volume `phi` is
//! [`SurfaceField::outside`], which closes objects cut by the volume's faces.
//!
//! Translucent objects need surfaces of their own, inside other objects
//! too (the bone under translucent skin), so the field has layers
//! ([`layer_plan`]): layer 0 for the opaque objects together, as above, and
//! one for each translucent object (up to [`MAX_LAYERS`]; further ones
//! share the last layer), taken together with the opaque objects. A ray
//! stops at an opaque object and never goes on inside one, so a
//! translucent object needs no surface where it touches an opaque one (the
//! skin on the bone): the ray meets layer 0's there. That spares the march
//! a second band of cells to probe, and the translucent object's outer
//! surface is the one it has when opaque. With every object opaque there
//! is one layer and the field is the one described above.
//!
//! The field is 16-bit floats, held in pages ([`pages`]) that the CPU
//! reference and the GPU read alike. Each voxel's lowest mantissa bit
//! marks, as the field is made, whether the cell above the voxel may hold
//! the surface (`field::mark_cells`); the pages keep the marks as bits
//! apart, which lets the shader pass most cells with one load.
//!
//! How the field is made, from a label map or a scan, is in `field`; the
//! cell maths the traversal uses are in `cell`.

mod blur;
mod cell;
mod field;
pub mod pages;
mod placement;

pub use cell::{crossing_bracket, cubic_at, first_crossing, reentry_bracket, refine, Cell};
pub use field::{intensity_field, label_field, sigma_voxels};
pub use placement::{placed_field, significant, Boundaries, Boundary};

use crate::labels::LabelVolume;
use half::f16;
use pages::FieldPages;
use rayon::prelude::*;

/// How objects are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SurfaceMode {
    /// The exact voxel surface of SPEC.md.
    Voxel,
    /// The sub-voxel surface of the interpolated field.
    #[default]
    Smooth,
}

impl std::str::FromStr for SurfaceMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        // Any case, as the named views take it.
        match s.trim().to_ascii_lowercase().as_str() {
            "voxel" => Ok(SurfaceMode::Voxel),
            "smooth" => Ok(SurfaceMode::Smooth),
            _ => Err(format!("unknown surface mode {s:?} (smooth or voxel)")),
        }
    }
}

impl std::fmt::Display for SurfaceMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SurfaceMode::Voxel => "voxel",
            SurfaceMode::Smooth => "smooth",
        })
    }
}

/// Default Gaussian width (standard deviation, mm) of the smooth surface.
pub const DEFAULT_SMOOTH_MM: f32 = 1.0;
/// The least smoothing along an axis, in voxels of that axis: enough for the
/// steps between thick slices to blend.
pub const MIN_SIGMA_VOXELS: f32 = 0.75;
/// Where a label map's smooth surfaces lie.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Placement {
    /// The filtered masks' zero level.
    #[default]
    Labels,
    /// The scan's iso-surfaces at the intensities that separate the labels
    /// (see `placement`), where a scan is given.
    Scene,
}

impl std::str::FromStr for Placement {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "labels" => Ok(Placement::Labels),
            "scene" => Ok(Placement::Scene),
            _ => Err(format!("unknown placement {s:?} (labels or scene)")),
        }
    }
}

impl std::fmt::Display for Placement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Placement::Labels => "labels",
            Placement::Scene => "scene",
        })
    }
}

/// The surface mode and its parameters, as chosen by the user.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceOptions {
    pub mode: SurfaceMode,
    /// Gaussian width (mm) for label maps.
    pub smooth_mm: f32,
    /// Where a label map's smooth surfaces lie.
    pub place: Placement,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        Self { mode: SurfaceMode::Smooth, smooth_mm: DEFAULT_SMOOTH_MM, place: Placement::Labels }
    }
}

impl SurfaceOptions {
    pub fn voxel() -> Self {
        Self { mode: SurfaceMode::Voxel, ..Self::default() }
    }
}

/// The most layers of the field (see the module doc).
pub const MAX_LAYERS: usize = 4;
/// The layer of a label that is not drawn.
pub const NO_LAYER: u8 = u8::MAX;

/// Per label, the layer of the field its surface is in ([`NO_LAYER`] if
/// not drawn), and the number of layers: 0 for the opaque objects, then one
/// per translucent object in label order, the last shared by any beyond.
pub fn layer_plan(drawn: &[bool], opacity: &[f32]) -> (Vec<u8>, usize) {
    let mut layer_of = vec![NO_LAYER; drawn.len()];
    let mut layers = 1;
    for l in 1..drawn.len() {
        if !drawn[l] {
            continue;
        }
        layer_of[l] = if opacity[l] >= 1.0 {
            0
        } else if layers < MAX_LAYERS {
            layers += 1;
            (layers - 1) as u8
        } else {
            (MAX_LAYERS - 1) as u8
        };
    }
    (layer_of, layers)
}

/// The field of every layer: `build` makes one layer's field from the
/// labels it holds (a translucent layer holds the opaque objects too: see
/// the module doc). Normals are each voxel's own layer's.
pub fn layered_field(
    lv: &LabelVolume,
    layer_of: &[u8],
    layers: usize,
    build: impl Fn(&[bool]) -> SurfaceField,
) -> SurfaceField {
    let holds = |k: usize, l: u8| l as usize == k || (k > 0 && l == 0);
    let members = |k: usize| -> Vec<bool> { layer_of.iter().map(|&l| holds(k, l)).collect() };
    let dims = lv.dims.as_array();
    if layers == 1 {
        return build(&members(0)).with_face_insets(dims);
    }
    let fields: Vec<SurfaceField> = (0..layers).map(|k| build(&members(k))).collect();
    // Each voxel's own layer's normal.
    let layer_at = |i: usize| layer_of.get(lv.label(i) as usize).copied();
    let mut kept: Vec<(usize, [i8; 2])> = fields
        .iter()
        .enumerate()
        .flat_map(|(k, f)| f.normals.iter().filter(move |&(i, _)| layer_at(i) == Some(k as u8)))
        .collect();
    kept.par_sort_unstable_by_key(|&(i, _)| i);
    let normals = BandNormals::from_sorted(kept);
    let outside = fields.iter().map(|f| f.outside).fold(f32::MIN, f32::max);
    // Each layer's marks are its own field's.
    let pages = FieldPages::layered(fields.into_iter().map(|f| f.pages).collect());
    SurfaceField { pages, layers, outside, normals, face_insets: [[0.0; 3]; 2] }.with_face_insets(dims)
}

/// The field of the smooth surface: per voxel (in pages, see [`pages`])
/// and layer, a 16-bit float, and the cell marks.
#[derive(Clone, Debug)]
pub struct SurfaceField {
    pub pages: FieldPages,
    /// How many layers the pages hold.
    pub layers: usize,
    /// The value read outside the volume (negative: nothing is there).
    pub outside: f32,
    /// The field's outward normal (octahedral, as `normals`) at every
    /// visible voxel that is a corner of a cell the surface may cross (one
    /// with a voxel outside in its 3 x 3 x 3 neighbourhood); zero elsewhere.
    /// In smooth mode these replace the per-voxel normals.
    pub normals: BandNormals,
    /// How far (in cells) the surface stays from each face of the grid of
    /// cells: low x, y, z, then high (see [`SurfaceField::with_face_insets`],
    /// which [`layered_field`] calls; zero, no shell, before).
    pub face_insets: [[f32; 3]; 2],
}

/// The normals of a field's band voxels (see [`SurfaceField::normals`]),
/// those not zero, in voxel order: a whole-body band is a hundredth of its
/// voxels, though it meets half of the memory pages of a voxel array.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BandNormals {
    /// Voxel indices, ascending.
    pub voxels: Vec<usize>,
    pub codes: Vec<[i8; 2]>,
}

impl BandNormals {
    fn from_sorted(pairs: Vec<(usize, [i8; 2])>) -> Self {
        let (voxels, codes) = pairs.into_iter().unzip();
        Self { voxels, codes }
    }

    /// Those of the slices' lists, slice after slice.
    fn from_planes(planes: Vec<Vec<(usize, [i8; 2])>>) -> Self {
        Self::from_sorted(planes.into_iter().flatten().collect())
    }

    fn append(&mut self, mut other: BandNormals) {
        self.voxels.append(&mut other.voxels);
        self.codes.append(&mut other.codes);
    }

    /// The normal of voxel index `i`, zero where none is held.
    #[inline]
    pub fn get(&self, i: usize) -> [i8; 2] {
        match self.voxels.binary_search(&i) {
            Ok(k) => self.codes[k],
            Err(_) => [0, 0],
        }
    }

    /// Each voxel index and its normal.
    pub fn iter(&self) -> impl Iterator<Item = (usize, [i8; 2])> + '_ {
        self.voxels.iter().copied().zip(self.codes.iter().copied())
    }

    pub fn len(&self) -> usize {
        self.voxels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.voxels.is_empty()
    }
}

/// The box a ray marches in, of the grid's cells (smooth mode, `field`
/// given) or voxels `lo` to `hi` (exclusive) of a grid `grid` a side: cut
/// to the inside of the field's shell ([`SurfaceField::box_within_shell`]),
/// or the box itself. The renderer's uniforms and `trace` both take it
/// from here.
pub fn march_box(field: Option<&SurfaceField>, lo: [i32; 3], hi: [i32; 3], grid: [i32; 3]) -> [[f32; 3]; 2] {
    match field {
        Some(f) => f.box_within_shell(lo, hi, grid),
        None => [lo.map(|k| k as f32), hi.map(|k| k as f32)],
    }
}

impl SurfaceField {
    /// The field with its [`face_insets`](SurfaceField::face_insets), for a
    /// volume of `dims`. The cells on a face of the grid have their far
    /// corners outside the volume, where the field is `outside` (negative):
    /// along the face's normal the field there goes linearly from that
    /// value to a bilinear mix of the face voxels', at most `m`, their
    /// greatest, so it is negative less than `-outside / (m - outside)` of
    /// a cell from the face. Rays that skim a face within that shell (a
    /// scan cut at the neck: a row of pixels along the cut, each marching
    /// the whole head through cells that hold the closing surface above
    /// it) are dropped or start beyond it; a thousandth of a cell is kept
    /// for rounding.
    pub fn with_face_insets(mut self, dims: [usize; 3]) -> Self {
        if self.outside >= 0.0 || dims.contains(&0) || self.pages.is_empty() {
            return self;
        }
        let greatest = |a: usize, at: usize| -> f32 {
            let (b, c) = ((a + 1) % 3, (a + 2) % 3);
            (0..dims[c])
                .into_par_iter()
                .map(|j| {
                    let mut m = f32::MIN;
                    for i in 0..dims[b] {
                        let mut v = [0; 3];
                        (v[a], v[b], v[c]) = (at, i, j);
                        for layer in 0..self.layers {
                            m = m.max(f16::from_bits(self.pages.value(layer, v)).to_f32());
                        }
                    }
                    m
                })
                .reduce(|| f32::MIN, f32::max)
        };
        let depth = |m: f32| (-self.outside / (m.max(0.0) - self.outside) - 1e-3).clamp(0.0, 1.0);
        self.face_insets =
            [0, 1].map(|side| std::array::from_fn(|a| depth(greatest(a, if side == 0 { 0 } else { dims[a] - 1 }))));
        self
    }

    /// The box of cells `lo` to `hi` (exclusive) of a grid of `grid` cells
    /// a side, cut to the inside of the shell that the face insets leave:
    /// the box a smooth ray marches in (its faces need not be planes of the
    /// grid).
    pub fn box_within_shell(&self, lo: [i32; 3], hi: [i32; 3], grid: [i32; 3]) -> [[f32; 3]; 2] {
        let [inset_lo, inset_hi] = self.face_insets;
        [
            std::array::from_fn(|a| (lo[a] as f32).max(inset_lo[a])),
            std::array::from_fn(|a| (hi[a] as f32).min(grid[a] as f32 - inset_hi[a])),
        ]
    }

    /// The field of `layer` at voxel `v`, or `outside` beyond the volume.
    #[inline]
    pub fn at(&self, dims: [i32; 3], v: [i32; 3], layer: usize) -> f32 {
        if (0..3).any(|a| v[a] < 0 || v[a] >= dims[a]) {
            return self.outside;
        }
        f16::from_bits(self.pages.value(layer, v.map(|x| x as usize))).to_f32()
    }
}

impl SurfaceField {
    /// Whether the surface may cross cell `c` (0..=n per axis, corners
    /// voxels `c - 1` to `c`), from the mark of its lowest corner; cells on
    /// the volume's low faces, whose lowest corner is outside, may (as the
    /// shader's `cell_may_hold_surface` says).
    pub fn marked(&self, dims: [usize; 3], c: [usize; 3]) -> bool {
        (0..self.layers).any(|k| self.marked_in(dims, c, k))
    }

    /// Whether the surface of `layer` may cross cell `c` (as [`marked`]).
    ///
    /// [`marked`]: SurfaceField::marked
    #[inline]
    pub fn marked_in(&self, dims: [usize; 3], c: [usize; 3], layer: usize) -> bool {
        if c.contains(&0) {
            // Its corners below are outside (negative): the surface may
            // cross it where a corner inside the volume is inside the layer.
            let lo = c.map(|v| v.saturating_sub(1));
            let hi = [0, 1, 2].map(|a| c[a].min(dims[a] - 1));
            return (lo[2]..=hi[2]).any(|z| {
                (lo[1]..=hi[1])
                    .any(|y| (lo[0]..=hi[0]).any(|x| f16::from_bits(self.pages.value(layer, [x, y, z])).to_f32() > 0.0))
            });
        }
        let v = [0, 1, 2].map(|a| (c[a] - 1).min(dims[a] - 1));
        self.pages.marked(layer, v, dims[1])
    }

    /// Per block of cells (`1 << shift` cells a side, `blocks` per axis, x
    /// fastest): whether one of its cells is [`marked`]. Interior cells
    /// read the marks of their lowest corner: per row of blocks, the marks
    /// of its voxel rows are ORed along x first, so that it vectorises.
    ///
    /// [`marked`]: SurfaceField::marked
    pub fn marked_blocks(&self, dims: [usize; 3], shift: u32, blocks: [usize; 3]) -> Vec<bool> {
        let b = 1usize << shift;
        let [bx, by, _] = blocks;
        // The cells of block `block` along axis `a` (0..=dims[a]).
        let cells = |a: usize, block: usize| block * b..((block + 1) * b).min(dims[a] + 1);
        let mut out = vec![false; blocks.iter().product()];
        out.par_chunks_mut(bx).enumerate().for_each_init(
            || vec![0u32; self.pages.row_words],
            |marks, (row, holds)| {
                let (block_y, block_z) = (row % by, row / by);
                // Per voxel x, a bit: whether a cell of the row with that
                // lowest corner (y and z from 1 on) is marked in any layer.
                marks.fill(0);
                for z in cells(2, block_z).filter(|&z| z > 0) {
                    for y in cells(1, block_y).filter(|&y| y > 0) {
                        for k in 0..self.layers {
                            let words = self.pages.mark_row(k, y - 1, z - 1, dims[1]);
                            marks.iter_mut().zip(words).for_each(|(m, w)| *m |= w);
                        }
                    }
                }
                // Most rows of blocks hold no mark at all.
                if marks.iter().any(|&w| w != 0) {
                    let marked = |x: usize| marks[x / 32] >> (x % 32) & 1 == 1;
                    for (block_x, hold) in holds.iter_mut().enumerate() {
                        *hold = cells(0, block_x).any(|x| x > 0 && marked(x - 1));
                    }
                }
                // Cells on the volume's low faces: their lowest corner is
                // outside.
                let on_faces = if block_y == 0 || block_z == 0 { holds.len() } else { 1 };
                for (block_x, hold) in holds.iter_mut().enumerate().take(on_faces) {
                    if *hold {
                        continue;
                    }
                    *hold = cells(2, block_z).any(|z| {
                        cells(1, block_y).any(|y| {
                            cells(0, block_x).any(|x| (x == 0 || y == 0 || z == 0) && self.marked(dims, [x, y, z]))
                        })
                    });
                }
            },
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Labels 1 (a ball cut by the low x face, a one-voxel plate and a
    /// one-voxel rod) and 2 (a ball touching label 1's), on a volume whose
    /// rows are not a whole number of runs.
    pub(super) fn test_labels() -> LabelVolume {
        let dims = crate::volume::Dims::new(75, 46, 37);
        let [nx, ny, _] = [75usize, 46, 37];
        let labels = (0..75 * 46 * 37)
            .map(|i| {
                let (x, y, z) = ((i % nx) as f32, ((i / nx) % ny) as f32, (i / (nx * ny)) as f32);
                let ball = |c: [f32; 3], r: f32| (x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2) < r * r;
                if ball([3.0, 20.0, 18.0], 9.0)
                    || (x == 40.0 && y > 5.0 && z > 4.0 && z < 30.0)
                    || (y == 40.0 && z == 9.0)
                {
                    1
                } else if ball([58.0, 22.0, 18.0], 11.0) {
                    2
                } else {
                    0
                }
            })
            .collect();
        LabelVolume::new(dims, [0.8, 0.8, 2.0], labels)
    }

    #[test]
    fn marked_blocks_are_the_blocks_of_the_marked_cells() {
        let lv = test_labels();
        let dims = lv.dims.as_array();
        let (layer_of, layers) = layer_plan(&[false, true, true], &[1.0, 0.4, 1.0]);
        assert_eq!(layers, 2);
        let field = layered_field(&lv, &layer_of, layers, |m| label_field(&lv, m, lv.spacing, 1.0));
        for shift in [1, 2] {
            let b = 1usize << shift;
            let blocks = dims.map(|d| (d + 1).div_ceil(b));
            let holds = field.marked_blocks(dims, shift, blocks);
            let mut some = 0;
            for (i, &hold) in holds.iter().enumerate() {
                let block = [i % blocks[0], (i / blocks[0]) % blocks[1], i / (blocks[0] * blocks[1])];
                let cells = |a: usize| block[a] * b..((block[a] + 1) * b).min(dims[a] + 1);
                let any = cells(2).any(|z| cells(1).any(|y| cells(0).any(|x| field.marked(dims, [x, y, z]))));
                assert_eq!(hold, any, "block {block:?} of {b}");
                some += hold as usize;
            }
            assert!(some > 0 && some < holds.len());
        }
    }

    /// The trilinear field at `p` in the cells' grid (voxel coordinates
    /// shifted by one half, as the march's).
    fn field_at_point(field: &SurfaceField, dims: [usize; 3], p: [f32; 3]) -> f32 {
        let n = dims.map(|d| d as i32);
        let c: [i32; 3] = std::array::from_fn(|a| (p[a].floor() as i32).clamp(0, n[a]));
        (0..8usize)
            .map(|i| {
                let v: [i32; 3] = std::array::from_fn(|a| c[a] - 1 + (i >> a & 1) as i32);
                let w: f32 = (0..3)
                    .map(|a| if i >> a & 1 == 1 { p[a] - c[a] as f32 } else { 1.0 + c[a] as f32 - p[a] })
                    .product();
                w * field.at(n, v, 0)
            })
            .sum()
    }

    #[test]
    fn the_surface_stays_out_of_the_shell_the_face_insets_leave() {
        // Label 1 is cut by the low x face (a ball and a rod), the high x
        // face (the rod) and the high y face (the plate); nothing touches
        // the others.
        let lv = test_labels();
        let dims = lv.dims.as_array();
        let field = label_field(&lv, &[false, true, true], lv.spacing, 1.0).with_face_insets(dims);
        let touched = [[true, false, false], [true, true, false]];
        for side in 0..2 {
            for a in 0..3 {
                let inset = field.face_insets[side][a];
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                // Where the face's voxels are, in the grid; and the point at
                // `depth` from the face above the grid point (i, j).
                let face_voxel = if side == 0 { 0 } else { dims[a] - 1 };
                let point = |i: f32, j: f32, depth: f32| {
                    let mut p = [0.0; 3];
                    p[a] = if side == 0 { depth } else { (dims[a] + 1) as f32 - depth };
                    (p[b], p[c]) = (i, j);
                    p
                };
                if !touched[side][a] {
                    assert_eq!(inset, 0.999, "face {side} {a}: nothing is inside on it");
                    continue;
                }
                assert!(inset > 0.3 && inset < 0.9, "face {side} {a}: inset {inset}");
                // Nowhere in the shell is the field inside: at every half
                // cell across the face, at depths up to the inset.
                let mut greatest = (f32::MIN, 0.0, 0.0);
                for i in 0..=2 * (dims[b] + 1) {
                    for j in 0..=2 * (dims[c] + 1) {
                        let (i, j) = (i as f32 * 0.5, j as f32 * 0.5);
                        for k in 0..=8 {
                            let depth = inset * k as f32 / 8.0;
                            let f = field_at_point(&field, dims, point(i, j, depth));
                            assert!(f < 0.0, "face {side} {a}: the field is {f} at depth {depth} above ({i}, {j})");
                        }
                        // Voxel centres are whole grid points one past their index.
                        if i.fract() == 0.0
                            && j.fract() == 0.0
                            && i >= 1.0
                            && j >= 1.0
                            && i <= dims[b] as f32
                            && j <= dims[c] as f32
                        {
                            let mut v = [0; 3];
                            (v[a], v[b], v[c]) = (face_voxel, i as usize - 1, j as usize - 1);
                            let value = f16::from_bits(field.pages.value(0, v)).to_f32();
                            if value > greatest.0 {
                                greatest = (value, i, j);
                            }
                        }
                    }
                }
                // And the inset is tight: above the face's greatest voxel,
                // the surface is a thousandth of a cell past it.
                let (_, i, j) = greatest;
                let f = field_at_point(&field, dims, point(i, j, inset + 2e-3));
                assert!(f >= 0.0, "face {side} {a}: the field is {f} just past the inset above ({i}, {j})");
            }
        }
    }

    #[test]
    fn cells_are_marked_where_a_corner_is_inside() {
        // One visible voxel at (1, 1, 1) of a 3^3 volume: the cells whose
        // lowest corner is (0 or 1, 0 or 1, 0 or 1) have it as a corner.
        let dims = crate::volume::Dims::new(3, 3, 3);
        let mut labels = vec![0u16; 27];
        labels[13] = 1;
        let lv = LabelVolume::new(dims, [1.0; 3], labels);
        let f = label_field(&lv, &[false, true], [1.0; 3], 1.0);
        for i in 0..27 {
            let (x, y, z) = (i % 3, (i / 3) % 3, i / 9);
            let marked = f.pages.marked(0, [x, y, z], 3);
            assert_eq!(marked, x <= 1 && y <= 1 && z <= 1, "voxel {x} {y} {z}");
            assert_eq!(f.at([3; 3], [x, y, z].map(|c| c as i32), 0) > 0.0, i == 13);
        }
    }
}
