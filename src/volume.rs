//! In-memory volumes: dimensions, voxel size and samples, in LPS+ voxel order
//! (x fastest, then y, then z; x towards the patient's left, y posterior,
//! z superior). Every reader in [`crate::io`] produces a [`Volume`].

use crate::io::colors::LabelEntry;
use anyhow::{bail, Result};
use rayon::prelude::*;

/// Default cap on the bytes of voxel data a reader will accept (4 GiB).
pub const DEFAULT_MAX_VOXEL_BYTES: u64 = 4 << 30;

/// Largest side accepted on any axis; far past any scanner, small enough that
/// index arithmetic in `i32` (as the shader uses) cannot overflow.
pub const MAX_SIDE: u64 = 1 << 16;

/// Limits applied to every header before anything is allocated.
#[derive(Clone, Copy, Debug)]
pub struct ReadLimits {
    pub max_voxel_bytes: u64,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self { max_voxel_bytes: DEFAULT_MAX_VOXEL_BYTES }
    }
}

/// Volume dimensions in voxels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
}

impl Dims {
    pub fn new(nx: usize, ny: usize, nz: usize) -> Self {
        Self { nx, ny, nz }
    }
    pub fn len(&self) -> usize {
        self.nx * self.ny * self.nz
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn as_array(&self) -> [usize; 3] {
        [self.nx, self.ny, self.nz]
    }
    #[inline]
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.nx * (y + self.ny * z)
    }
    /// Checked conversion from header values: every side in 1..=MAX_SIDE and
    /// `voxels * bytes_per_voxel` within the limits. Returns the byte count.
    pub fn checked(sides: [i64; 3], bytes_per_voxel: u64, limits: &ReadLimits) -> Result<(Dims, u64)> {
        for (axis, &n) in ["x", "y", "z"].iter().zip(&sides) {
            if n < 1 || n as u64 > MAX_SIDE {
                bail!("dimension {axis} = {n} is out of range (1..={MAX_SIDE})");
            }
        }
        let voxels = sides[0] as u64 * sides[1] as u64 * sides[2] as u64;
        let bytes = voxels * bytes_per_voxel;
        if bytes > limits.max_voxel_bytes {
            bail!(
                "{} x {} x {} voxels need {} MiB, over the memory limit of {} MiB (raise it with --max-memory)",
                sides[0],
                sides[1],
                sides[2],
                bytes.div_ceil(1 << 20),
                limits.max_voxel_bytes >> 20
            );
        }
        Ok((Dims::new(sides[0] as usize, sides[1] as usize, sides[2] as usize), bytes))
    }
}

/// Checks that voxel sizes are finite and positive.
pub fn check_spacing(spacing: [f32; 3]) -> Result<()> {
    for (axis, s) in ["x", "y", "z"].iter().zip(spacing) {
        if !(s.is_finite() && s > 0.0) {
            bail!("voxel size along {axis} is {s}, it must be a finite positive number of mm");
        }
    }
    Ok(())
}

/// Voxel samples, in the type the file stored them (a few types are widened).
#[derive(Clone, Debug, PartialEq)]
pub enum Samples {
    U8(Vec<u8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
    I32(Vec<i32>),
    F32(Vec<f32>),
}

impl Samples {
    pub fn len(&self) -> usize {
        match self {
            Samples::U8(v) => v.len(),
            Samples::U16(v) => v.len(),
            Samples::I16(v) => v.len(),
            Samples::I32(v) => v.len(),
            Samples::F32(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Bytes a sample takes.
    pub fn unit_bytes(&self) -> u64 {
        match self {
            Samples::U8(_) => 1,
            Samples::U16(_) | Samples::I16(_) => 2,
            Samples::I32(_) | Samples::F32(_) => 4,
        }
    }
    pub fn type_name(&self) -> &'static str {
        match self {
            Samples::U8(_) => "uint8",
            Samples::U16(_) => "uint16",
            Samples::I16(_) => "int16",
            Samples::I32(_) => "int32",
            Samples::F32(_) => "float32",
        }
    }
    /// Value at `i` as `f32` (exact for every integer type but large int32).
    #[inline]
    pub fn get_f32(&self, i: usize) -> f32 {
        match self {
            Samples::U8(v) => v[i] as f32,
            Samples::U16(v) => v[i] as f32,
            Samples::I16(v) => v[i] as f32,
            Samples::I32(v) => v[i] as f32,
            Samples::F32(v) => v[i],
        }
    }
    /// All values as `f32`, for intensity processing.
    pub fn to_f32(&self) -> Vec<f32> {
        (0..self.len()).map(|i| self.get_f32(i)).collect()
    }
    /// Minimum and maximum value (NaN values are ignored).
    pub fn range(&self) -> (f64, f64) {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for i in 0..self.len() {
            let v = self.get_f32(i) as f64;
            if v < lo {
                lo = v;
            }
            if v > hi {
                hi = v;
            }
        }
        (lo, hi)
    }
    /// A reordered copy of the samples into a volume of `dims`: output voxel
    /// `(x, y, z)` is `self[src(x, y, z)]`. With no index table (which
    /// would be several times the volume's size), row by row in parallel.
    pub fn gather(&self, dims: Dims, src: impl Fn(usize, usize, usize) -> usize + Sync) -> Samples {
        fn g<T: Copy + Send + Sync + Default>(
            v: &[T],
            dims: Dims,
            src: &(impl Fn(usize, usize, usize) -> usize + Sync),
        ) -> Vec<T> {
            let mut out = vec![T::default(); dims.len()];
            out.par_chunks_mut(dims.nx.max(1)).enumerate().for_each(|(row, o)| {
                let (y, z) = (row % dims.ny, row / dims.ny);
                o.iter_mut().enumerate().for_each(|(x, o)| *o = v[src(x, y, z)]);
            });
            out
        }
        match self {
            Samples::U8(v) => Samples::U8(g(v, dims, &src)),
            Samples::U16(v) => Samples::U16(g(v, dims, &src)),
            Samples::I16(v) => Samples::I16(g(v, dims, &src)),
            Samples::I32(v) => Samples::I32(g(v, dims, &src)),
            Samples::F32(v) => Samples::F32(g(v, dims, &src)),
        }
    }

    /// Reverses the samples (a volume of `dims`, x fastest) along the axes
    /// `flip` names, in place: what [`Samples::gather`] does for a flip
    /// alone, without a second volume to allocate.
    pub fn flip(&mut self, dims: Dims, flip: [bool; 3]) {
        fn f<T: Send>(v: &mut [T], dims: Dims, flip: [bool; 3]) {
            let (nx, plane) = (dims.nx.max(1), (dims.nx * dims.ny).max(1));
            if flip[0] && flip[1] {
                // Both in one pass (most NIfTI files: RAS+ to LPS+).
                v.par_chunks_mut(plane).for_each(|p| p.reverse());
            } else if flip[0] {
                v.par_chunks_mut(nx).for_each(|row| row.reverse());
            }
            if flip[1] && !flip[0] {
                v.par_chunks_mut(plane).for_each(|p| {
                    let (low, high) = p.split_at_mut(nx * (dims.ny / 2));
                    let high = &mut high[nx * (dims.ny % 2)..];
                    low.chunks_mut(nx).zip(high.chunks_mut(nx).rev()).for_each(|(a, b)| a.swap_with_slice(b));
                });
            }
            if flip[2] {
                let (low, high) = v.split_at_mut(plane * (dims.nz / 2));
                let high = &mut high[plane * (dims.nz % 2)..];
                low.par_chunks_mut(plane).zip(high.par_chunks_mut(plane).rev()).for_each(|(a, b)| a.swap_with_slice(b));
            }
        }
        match self {
            Samples::U8(v) => f(v, dims, flip),
            Samples::U16(v) => f(v, dims, flip),
            Samples::I16(v) => f(v, dims, flip),
            Samples::I32(v) => f(v, dims, flip),
            Samples::F32(v) => f(v, dims, flip),
        }
    }
}

/// What a file says besides its voxels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VolumeMeta {
    /// Names and colours of labels stored in the file (a NIfTI label table,
    /// the segments of a Slicer `.seg.nrrd`); `--colors` overrides them.
    pub label_table: Vec<LabelEntry>,
    /// The file says it is a label map (NIFTI_INTENT_LABEL, a segmentation).
    pub label_map: bool,
    /// Things worth saying once on stderr (overlapping segments, ...).
    pub warnings: Vec<String>,
    /// Where a reader says more than the format: a DICOM series' UID,
    /// description, slices and coding (`info` prints it).
    pub source: Option<String>,
    /// The unit of the values, where the file says one (a dose grid's
    /// Gy): the labels thresholds make are named by it, `30 Gy`.
    pub unit: Option<String>,
    /// Where the first voxel's centre lies in the patient, LPS mm, where
    /// the reader places it (DICOM's Image Position (Patient), a NIfTI's
    /// sform or qform, a NRRD's space origin, a MetaImage's Offset, an
    /// MGH's c_ras): a dose grid is put on the
    /// labels' grid by it (`--dose`).
    pub origin: Option<[f64; 3]>,
    /// The Frame of Reference UID of those positions (DICOM): a dose grid
    /// of another one is not put on the labels.
    pub frame_of_reference: Option<String>,
}

/// A scalar volume: dimensions, voxel size in mm, samples in LPS+ order.
#[derive(Clone, Debug)]
pub struct Volume {
    pub dims: Dims,
    pub spacing: [f32; 3],
    pub samples: Samples,
    pub meta: VolumeMeta,
}

impl Volume {
    pub fn new(dims: Dims, spacing: [f32; 3], samples: Samples) -> Self {
        assert_eq!(dims.len(), samples.len(), "samples do not match the dimensions");
        Self { dims, spacing, samples, meta: VolumeMeta::default() }
    }

    pub fn with_meta(mut self, meta: VolumeMeta) -> Self {
        self.meta = meta;
        self
    }

    /// This volume upsampled by `factor` on every axis and then stacked
    /// `copies` times along z (bench's `--upsample` and `--tile-z`; 0 counts
    /// as 1), after checking the result's size against `limits` as a reader
    /// checks a header: a factor typed by mistake gets an error, not an
    /// allocation the machine cannot make.
    pub fn enlarged(self, factor: usize, copies: usize, limits: &ReadLimits) -> Result<Volume> {
        let (factor, copies) = (factor.max(1), copies.max(1));
        if factor == 1 && copies == 1 {
            return Ok(self);
        }
        let d = self.dims;
        let side = |n: usize, k: usize| (n as u64).saturating_mul(k as u64).min(i64::MAX as u64) as i64;
        let sides = [side(d.nx, factor), side(d.ny, factor), side(d.nz.saturating_mul(factor), copies)];
        Dims::checked(sides, self.samples.unit_bytes(), limits)?;
        let vol = if factor > 1 { self.upsample(factor) } else { self };
        Ok(if copies > 1 { vol.tile_z(copies) } else { vol })
    }

    /// Nearest-neighbour upsampling by an integer factor on every axis (for
    /// benchmarks on larger volumes); voxel size shrinks by the same factor.
    pub fn upsample(&self, factor: usize) -> Volume {
        if factor <= 1 {
            return self.clone();
        }
        let d = self.dims;
        let out = Dims::new(d.nx * factor, d.ny * factor, d.nz * factor);
        let src = |x: usize, y: usize, z: usize| d.index(x / factor, y / factor, z / factor);
        let f = factor as f32;
        Volume::new(out, [self.spacing[0] / f, self.spacing[1] / f, self.spacing[2] / f], self.samples.gather(out, src))
            .with_meta(self.meta.clone())
    }

    /// `copies` copies of the volume stacked along z (benchmarks: a
    /// whole-body-sized volume from a head).
    pub fn tile_z(&self, copies: usize) -> Volume {
        if copies <= 1 {
            return self.clone();
        }
        let d = self.dims;
        let out = Dims::new(d.nx, d.ny, d.nz * copies);
        let src = |x: usize, y: usize, z: usize| d.index(x, y, z % d.nz);
        Volume::new(out, self.spacing, self.samples.gather(out, src)).with_meta(self.meta.clone())
    }
}

/// Some whole slices of a volume's voxels (x fastest), borrowed, voxel
/// index `i` at `i - base`: the part of a volume a slab's passes read.
#[derive(Clone, Copy, Debug)]
pub struct Slices<'a, T> {
    pub values: &'a [T],
    pub base: usize,
}

impl<'a, T: Copy> Slices<'a, T> {
    /// All of a volume's voxels.
    pub fn whole(values: &'a [T]) -> Self {
        Self { values, base: 0 }
    }

    /// The voxel at index `i`.
    #[inline(always)]
    pub fn at(&self, i: usize) -> T {
        self.values[i - self.base]
    }

    /// The `len` voxels from index `i` on.
    #[inline(always)]
    pub fn run(&self, i: usize, len: usize) -> &'a [T] {
        &self.values[i - self.base..i - self.base + len]
    }
}

/// Some whole slices of a volume's values (x fastest), from voxel index
/// `base` on: what slab-by-slab passes over whole-body volumes keep.
#[derive(Default)]
pub struct Slab {
    pub values: Vec<f32>,
    pub base: usize,
}

impl Slab {
    /// The value at voxel index `i` (on these slices).
    #[inline(always)]
    pub fn at(&self, i: usize) -> f32 {
        self.values[i - self.base]
    }

    /// The `len` values from voxel index `i` on.
    #[inline(always)]
    pub fn run(&self, i: usize, len: usize) -> &[f32] {
        &self.values[i - self.base..i - self.base + len]
    }

    /// The value at voxel `v`, or `outside` beyond the volume.
    #[inline]
    pub fn sample(&self, dims: [usize; 3], v: [i32; 3], outside: f32) -> f32 {
        if (0..3).any(|a| v[a] < 0 || v[a] as usize >= dims[a]) {
            outside
        } else {
            self.at(v[0] as usize + dims[0] * (v[1] as usize + dims[1] * v[2] as usize))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_enlarged_volume_is_its_voxels_repeated_within_the_limit() {
        let dims = Dims::new(3, 2, 2);
        let vol = Volume::new(dims, [1.0, 2.0, 3.0], Samples::U16((0..12).collect()));
        let big = vol.clone().enlarged(2, 3, &ReadLimits::default()).unwrap();
        assert_eq!(big.dims, Dims::new(6, 4, 12));
        assert_eq!(big.spacing, [0.5, 1.0, 1.5]);
        let Samples::U16(v) = &big.samples else { panic!("the type is kept") };
        for (z, y, x) in [(0, 0, 0), (11, 3, 5), (5, 2, 1), (7, 1, 4)] {
            let src = dims.index(x / 2, y / 2, (z % 4) / 2) as u16;
            assert_eq!(v[big.dims.index(x, y, z)], src, "voxel {x} {y} {z}");
        }
        let same = vol.clone().enlarged(0, 1, &ReadLimits::default()).unwrap();
        assert_eq!((same.dims, &same.samples), (dims, &vol.samples), "0 counts as 1");
        // 6 x 4 x 12 two-byte voxels are 576 bytes: one byte fewer is over.
        let tight = ReadLimits { max_voxel_bytes: 575 };
        let err = vol.clone().enlarged(2, 3, &tight).unwrap_err().to_string();
        assert!(err.contains("6 x 4 x 12") && err.contains("memory limit"), "{err}");
        assert!(vol.enlarged(2, 3, &ReadLimits { max_voxel_bytes: 576 }).is_ok());
    }

    #[test]
    fn flips_in_place_are_the_gathers_they_stand_for() {
        let dims = Dims::new(5, 4, 3);
        let values: Vec<u16> = (0..dims.len() as u16).collect();
        for bits in 0..8 {
            let flip = [bits & 1 != 0, bits & 2 != 0, bits & 4 != 0];
            let mut flipped = Samples::U16(values.clone());
            flipped.flip(dims, flip);
            let at = |v: usize, n: usize, f: bool| if f { n - 1 - v } else { v };
            let want = Samples::U16(values.clone())
                .gather(dims, |x, y, z| dims.index(at(x, 5, flip[0]), at(y, 4, flip[1]), at(z, 3, flip[2])));
            assert!(flipped == want, "flips {flip:?}");
        }
    }
}
