//! NIfTI-1 and NIfTI-2 volumes, either byte order: single files (`.nii`,
//! `.nii.gz`), two-file pairs (`.hdr` with its `.img`), and the Analyze 7.5
//! pairs NIfTI grew from (a 348-byte header with no magic, as SPM and FSL
//! wrote them); and the XML label table a header extension may carry.
//!
//! An Analyze header has no transform: its voxels are read as SPM, FSL,
//! ITK and nibabel read them, radiologically stored (x from the patient's
//! right to left, y posterior to anterior, z inferior to superior), with
//! SPM's scale factor (`funused1`, at NIfTI's `scl_slope`) and offset
//! (`funused2`). Its `orient` field, which those tools ignore too, is
//! reported when set.
//!
//! The voxel-to-world transform (sform, else qform, else pixdim) is honoured:
//! axes are permuted and flipped (by [`super::orient`]) so the returned
//! volume is in the same LPS+ voxel order as `.scn`, and the voxel size is
//! the length of each axis in world space. Voxel sizes of 0 read as 1 mm,
//! as niftilib (the reference implementation) reads them, with a warning.
//! Supported data types: uint8, int8, int16, uint16, int32, uint32 (values
//! up to 2^31 - 1), float32, float64. Hand-written: the headers are fixed binary layouts and the
//! crates there are would add nothing but dependencies.

use super::orient::{self, reorient, Element};
pub use super::orient::{orientation, Orientation};
use super::{label_xml, read_payload, Payload, Raw};
use crate::volume::{Dims, ReadLimits, Samples, Volume, VolumeMeta};
use anyhow::{bail, Context, Result};
use std::io::Read;
use std::path::{Path, PathBuf};

const HEADER_LEN: usize = 348;
const HEADER2_LEN: usize = 540;
/// NIFTI_INTENT_LABEL: the values are indices into a label table.
pub const INTENT_LABEL: i32 = 1002;
/// Cap on header extensions skipped between the header and the voxels.
const MAX_EXTENSION_BYTES: u64 = 64 << 20;

/// Data types this reader accepts: (code, name, bytes per voxel).
pub const SUPPORTED_TYPES: [(i16, &str, u64); 10] = [
    (2, "uint8", 1),
    (4, "int16", 2),
    (8, "int32", 4),
    (16, "float32", 4),
    (64, "float64", 8),
    (256, "int8", 1),
    (512, "uint16", 2),
    (768, "uint32", 4),
    // Written by Python pipelines from int64 arrays (nibabel before 5.0,
    // SimpleITK, MONAI); ITK and so 3D Slicer read them too.
    (1024, "int64", 8),
    (1280, "uint64", 8),
];

/// Data types of the standard this reader refuses, by what they hold, so
/// that the refusal says why (code, what it is).
const REFUSED_TYPES: [(i16, &str); 7] = [
    (1, "1-bit binary"),
    (32, "complex64"),
    (128, "RGB24, a colour image"),
    (1536, "float128"),
    (1792, "complex128"),
    (2048, "complex256"),
    (2304, "RGBA32, a colour image"),
];

/// Where a header's voxels are, as its magic string says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Storage {
    /// `n+1` or `n+2`: after the header, in its own file (`.nii`).
    Single,
    /// `ni1` or `ni2`: in an image file beside the header (`.hdr`, `.img`).
    Pair,
    /// No magic, a 348-byte header: an Analyze 7.5 pair.
    Analyze,
}

/// The header fields surfcast uses.
#[derive(Clone, Debug)]
pub struct Header {
    /// 1 or 2 (an Analyze header reads as 1).
    pub version: u8,
    pub storage: Storage,
    pub sides: [i64; 3],
    /// Volumes one after another (dims 4 to 7), of which the first is read.
    pub volumes: u64,
    pub datatype: i16,
    pub bytes_per_voxel: u64,
    pub pixdim: [f32; 3],
    /// Bytes of the fixed header (348 or 540).
    pub header_len: u64,
    pub vox_offset: u64,
    pub scl_slope: f32,
    pub scl_inter: f32,
    pub intent_code: i32,
    /// Voxel (i, j, k) to RAS+ world (mm), rows of a 3x4 matrix.
    pub affine: [[f64; 4]; 3],
    /// Whether the affine places the voxels in the scanner's space (an
    /// sform or a qform), not just scales them.
    pub placed: bool,
    pub big_endian: bool,
    /// What was read other than as written (a zero voxel size, say).
    pub warnings: Vec<String>,
}

impl Header {
    /// The bytes of every volume the file holds.
    fn all_bytes(&self) -> u64 {
        let n = (self.sides[0] * self.sides[1] * self.sides[2]) as u64;
        (n * self.bytes_per_voxel).saturating_mul(self.volumes)
    }

    /// Its size, as messages give it: `64 x 64 x 93 voxels`, and `x 5
    /// volumes` where there are more.
    fn size(&self) -> String {
        super::size_said(self.sides, self.volumes, "volumes")
    }
}

struct Fields<'a> {
    b: &'a [u8],
    be: bool,
}

impl Fields<'_> {
    fn get<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut a: [u8; N] = self.b[at..at + N].try_into().unwrap();
        if self.be {
            a.reverse();
        }
        a
    }
    fn i16(&self, at: usize) -> i16 {
        i16::from_le_bytes(self.get(at))
    }
    fn i32(&self, at: usize) -> i32 {
        i32::from_le_bytes(self.get(at))
    }
    fn i64(&self, at: usize) -> i64 {
        i64::from_le_bytes(self.get(at))
    }
    fn f32(&self, at: usize) -> f64 {
        f32::from_le_bytes(self.get(at)) as f64
    }
    fn f64(&self, at: usize) -> f64 {
        f64::from_le_bytes(self.get(at))
    }
}

/// The fields of either header version, before validation.
struct RawHeader {
    version: u8,
    storage: Storage,
    header_len: u64,
    big_endian: bool,
    dim: [i64; 8],
    datatype: i16,
    pixdim: [f64; 4],
    vox_offset: f64,
    scl: [f64; 2],
    qform_code: i32,
    sform_code: i32,
    quatern: [f64; 3],
    qoffset: [f64; 3],
    srow: [[f64; 4]; 3],
    intent_code: i32,
}

/// Parses and validates the 348-byte NIfTI-1 header of a single file
/// (magic `n+1`).
pub fn parse_header(b: &[u8; HEADER_LEN], limits: &ReadLimits) -> Result<Header> {
    single_file(parse_header1(b, limits)?)
}

/// `h`, if it is a single file's header: a pair's, or one without NIfTI's
/// magic, is refused as a `.nii`.
fn single_file(h: Header) -> Result<Header> {
    match h.storage {
        Storage::Single => Ok(h),
        Storage::Pair => bail!(
            "this is the header of a two-file NIfTI (magic ni1): its voxels are in the .img file beside it; name it .hdr"
        ),
        Storage::Analyze => bail!("not a NIfTI-1 file: bad magic string"),
    }
}

/// Parses and validates a 348-byte header of any storage: NIfTI-1 by its
/// magic, else Analyze 7.5.
fn parse_header1(b: &[u8; HEADER_LEN], limits: &ReadLimits) -> Result<Header> {
    let le = i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let be = match (le, i32::from_be_bytes([b[0], b[1], b[2], b[3]])) {
        (348, _) => false,
        (_, 348) => true,
        _ => bail!("not a NIfTI file: sizeof_hdr is {le}, not 348 (NIfTI-1) or 540 (NIfTI-2)"),
    };
    let f = Fields { b, be };
    let storage = match &b[344..348] {
        b"n+1\0" => Storage::Single,
        b"ni1\0" => Storage::Pair,
        _ => Storage::Analyze,
    };
    let analyze = storage == Storage::Analyze;
    let row = |at: usize| [f.f32(at), f.f32(at + 4), f.f32(at + 8), f.f32(at + 12)];
    // Analyze keeps other fields where NIfTI has its transform codes and
    // intent (`orient` and `originator` at 252, `unused1` at 68).
    let nifti_only = |v: i32| if analyze { 0 } else { v };
    let mut h = validate(
        RawHeader {
            version: 1,
            storage,
            header_len: HEADER_LEN as u64,
            big_endian: be,
            dim: std::array::from_fn(|i| f.i16(40 + 2 * i) as i64),
            datatype: f.i16(70),
            pixdim: std::array::from_fn(|i| f.f32(76 + 4 * i)),
            vox_offset: f.f32(108),
            scl: [f.f32(112), f.f32(116)],
            qform_code: nifti_only(f.i16(252) as i32),
            sform_code: nifti_only(f.i16(254) as i32),
            quatern: [f.f32(256), f.f32(260), f.f32(264)],
            qoffset: [f.f32(268), f.f32(272), f.f32(276)],
            srow: [row(280), row(296), row(312)],
            intent_code: nifti_only(f.i16(68) as i32),
        },
        limits,
    )?;
    if analyze {
        let orient = b[252];
        if orient != 0 && orient != b'0' {
            let kind = match orient {
                1 => "1, coronal",
                2 => "2, sagittal",
                3 => "3, transverse flipped",
                4 => "4, coronal flipped",
                5 => "5, sagittal flipped",
                _ => "not one of 0 to 5",
            };
            h.warnings.push(format!(
                "Analyze orient is {kind}: ignored, as SPM, FSL and nibabel ignore it (read as transverse, x from right to left)"
            ));
        }
        // SPM2: an offset that is not finite is none.
        if !h.scl_inter.is_finite() {
            h.scl_inter = 0.0;
        }
    }
    Ok(h)
}

/// Parses and validates the 540-byte NIfTI-2 header (magic `n+2`, or `ni2`
/// for a pair), with the same rules as NIfTI-1.
pub fn parse_header2(b: &[u8; HEADER2_LEN], limits: &ReadLimits) -> Result<Header> {
    let le = i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let be = match (le, i32::from_be_bytes([b[0], b[1], b[2], b[3]])) {
        (540, _) => false,
        (_, 540) => true,
        _ => bail!("not a NIfTI-2 file: sizeof_hdr is {le}, not 540"),
    };
    let f = Fields { b, be };
    let storage = match &b[4..12] {
        b"n+2\0\r\n\x1a\n" => Storage::Single,
        b"ni2\0\r\n\x1a\n" => Storage::Pair,
        _ => bail!("not a NIfTI-2 file: bad magic string"),
    };
    let row = |at: usize| [f.f64(at), f.f64(at + 8), f.f64(at + 16), f.f64(at + 24)];
    validate(
        RawHeader {
            version: 2,
            storage,
            header_len: HEADER2_LEN as u64,
            big_endian: be,
            dim: std::array::from_fn(|i| f.i64(16 + 8 * i)),
            datatype: f.i16(12),
            pixdim: std::array::from_fn(|i| f.f64(104 + 8 * i)),
            vox_offset: f.i64(168) as f64,
            scl: [f.f64(176), f.f64(184)],
            qform_code: f.i32(344),
            sform_code: f.i32(348),
            quatern: [f.f64(352), f.f64(360), f.f64(368)],
            qoffset: [f.f64(376), f.f64(384), f.f64(392)],
            srow: [row(400), row(432), row(464)],
            intent_code: f.i32(504),
        },
        limits,
    )
}

fn validate(h: RawHeader, limits: &ReadLimits) -> Result<Header> {
    let ndim = h.dim[0];
    if !(1..=7).contains(&ndim) {
        bail!("bad NIfTI header: dim[0] = {ndim} (must be 1..7)");
    }
    let dim = |i: usize| if i as i64 <= ndim { h.dim[i] } else { 1 };
    let sides = [dim(1), dim(2), dim(3)];
    // A 4D or 5D file (time points, diffusion directions, a vector's
    // components) holds volumes one after another: the first is read, as
    // ITK-SNAP opens one; the file must hold them all.
    let volumes = (4..=7).fold(1u64, |n, i| n.saturating_mul(dim(i).max(1) as u64));
    let datatype = h.datatype;
    let Some(&(_, _, bpv)) = SUPPORTED_TYPES.iter().find(|t| t.0 == datatype) else {
        let names: Vec<&str> = SUPPORTED_TYPES.iter().map(|t| t.1).collect();
        let what = match REFUSED_TYPES.iter().find(|t| t.0 == datatype) {
            Some((_, name)) => format!(" ({name})"),
            None => String::new(),
        };
        bail!("unsupported NIfTI datatype code {datatype}{what}; supported: {}", names.join(", "));
    };
    let (_, _) = Dims::checked(sides, bpv, limits)?;
    let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
    let mut warnings = Vec::new();
    if volumes > 1 {
        let extra: Vec<String> = (4..=7).filter(|&i| dim(i) > 1).map(|i| format!("dim[{i}] = {}", dim(i))).collect();
        warnings.push(format!(
            "{volumes} volumes ({}): the first is drawn (`fslroi IN OUT K 1` takes out volume K, from 0)",
            extra.join(", ")
        ));
    }
    let pixdim = grid_spacings(&h, &mut warnings);
    let vox_offset = h.vox_offset;
    if !(vox_offset.is_finite() && vox_offset >= 0.0) || vox_offset as u64 > MAX_EXTENSION_BYTES {
        bail!("bad NIfTI header: vox_offset = {vox_offset}");
    }
    // A pair's offset is into its image file; a single file's voxels
    // follow the header.
    let vox_offset =
        if h.storage == Storage::Single { (vox_offset as u64).max(h.header_len) } else { vox_offset as u64 };
    let affine = if h.storage == Storage::Analyze {
        // Radiological storage: x runs from the patient's right to left.
        let p = pixdim.map(|p| p.abs() as f64);
        [[-p[0], 0.0, 0.0, 0.0], [0.0, p[1], 0.0, 0.0], [0.0, 0.0, p[2], 0.0]]
    } else if h.sform_code > 0 {
        h.srow
    } else if h.qform_code > 0 {
        quaternion_affine(h.quatern, h.qoffset, pixdim.map(|p| p.abs() as f64), qfac)
    } else {
        // "Method 1" of the NIfTI standard: scale only; a negative size
        // flips its axis, as in niftilib (Analyze's radiological x).
        let p = pixdim.map(|p| p as f64);
        [[p[0], 0.0, 0.0, 0.0], [0.0, p[1], 0.0, 0.0], [0.0, 0.0, p[2], 0.0]]
    };
    if affine.iter().flatten().any(|v| !v.is_finite()) {
        bail!("bad NIfTI header: the voxel-to-world transform is not finite");
    }
    Ok(Header {
        version: h.version,
        storage: h.storage,
        sides,
        volumes,
        datatype,
        bytes_per_voxel: bpv,
        pixdim,
        header_len: h.header_len,
        vox_offset,
        scl_slope: h.scl[0] as f32,
        scl_inter: h.scl[1] as f32,
        intent_code: h.intent_code,
        affine,
        placed: h.storage != Storage::Analyze && (h.sform_code > 0 || h.qform_code > 0),
        big_endian: h.big_endian,
        warnings,
    })
}

/// The grid spacings pixdim[1..=3], read as niftilib reads them, so that a
/// file other tools open opens here too: 0 or not finite is 1 mm, with a
/// warning. A negative one, with a qform, is read as its magnitude, with a
/// warning (niftilib would read 1 mm), as in an Analyze header (nibabel
/// reads that so); without a transform it flips its axis (see
/// `validate`). Unused, and not warned of, with an sform.
fn grid_spacings(h: &RawHeader, warnings: &mut Vec<String>) -> [f32; 3] {
    std::array::from_fn(|i| {
        let p = h.pixdim[i + 1] as f32;
        if h.sform_code > 0 {
            p
        } else if p == 0.0 || !p.is_finite() {
            warnings.push(format!("pixdim[{}] is {p}: read as 1 mm", i + 1));
            1.0
        } else if p < 0.0 && (h.qform_code > 0 || h.storage == Storage::Analyze) {
            warnings.push(format!("pixdim[{}] is {p}: read as {} mm", i + 1, -p));
            p
        } else {
            p
        }
    })
}

fn quaternion_affine(bcd: [f64; 3], offset: [f64; 3], pixdim: [f64; 3], qfac: f64) -> [[f64; 4]; 3] {
    let [b, c, d] = bcd;
    let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
    let r = [
        [a * a + b * b - c * c - d * d, 2.0 * (b * c - a * d), 2.0 * (b * d + a * c)],
        [2.0 * (b * c + a * d), a * a + c * c - b * b - d * d, 2.0 * (c * d - a * b)],
        [2.0 * (b * d - a * c), 2.0 * (c * d + a * b), a * a + d * d - c * c - b * b],
    ];
    let s = [pixdim[0], pixdim[1], pixdim[2] * qfac];
    let mut m = [[0.0; 4]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = r[i][j] * s[j];
        }
        m[i][3] = offset[i];
    }
    m
}

/// Reads a single-file NIfTI-1 or NIfTI-2 volume (told apart by
/// `sizeof_hdr`, 348 or 540, in either byte order); `file_len` (when known)
/// is checked against the header before voxel memory is allocated.
pub fn read<R: Read>(mut r: R, file_len: Option<u64>, limits: &ReadLimits) -> Result<Volume> {
    let h = single_file(read_header(&mut r, limits)?)?;
    let bytes = h.all_bytes();
    if let Some(len) = file_len {
        if len < h.vox_offset.saturating_add(bytes) {
            bail!(
                "file is truncated: the header says {} ({} bytes from offset {}), the file has {len} bytes",
                h.size(),
                bytes,
                h.vox_offset
            );
        }
    }
    // The extension flag and extensions lie between the header and the voxels.
    let skip = h.vox_offset - h.header_len;
    let mut between = Vec::new();
    (&mut r).take(skip).read_to_end(&mut between).context("cannot read the header extensions")?;
    if (between.len() as u64) < skip {
        bail!("file is truncated before the voxel data (vox_offset {})", h.vox_offset);
    }
    let meta = meta_of(&h, &between);
    voxels(r, file_len, &h, meta)
}

/// The header file of a two-file NIfTI-1 or NIfTI-2 volume, or of an
/// Analyze 7.5 one, from its stream: the fixed header, then any
/// extensions.
pub fn read_pair_header<H: Read>(mut header: H, limits: &ReadLimits) -> Result<PairHeader> {
    let h = read_header(&mut header, limits)?;
    if h.storage == Storage::Single {
        bail!("the header says its voxels follow it in the same file (magic n+1), not in an .img file: name it .nii");
    }
    // The extension flag and extensions follow the header in its file.
    let mut rest = Vec::new();
    if h.storage == Storage::Pair {
        header.take(MAX_EXTENSION_BYTES).read_to_end(&mut rest).context("cannot read the header extensions")?;
    }
    let mut meta = meta_of(&h, &rest);
    meta.source = Some(match h.storage {
        Storage::Analyze if scaled(&h) => format!(
            "Analyze 7.5 pair, x stored from right to left (as SPM and FSL assume), SPM scale {} and offset {}",
            h.scl_slope, h.scl_inter
        ),
        Storage::Analyze => "Analyze 7.5 pair, x stored from right to left (as SPM and FSL assume)".to_string(),
        _ => format!("NIfTI-{} pair (.hdr and .img)", h.version),
    });
    Ok(PairHeader { header: h, meta })
}

/// A pair's header, read (see [`read_pair_header`]).
pub struct PairHeader {
    header: Header,
    meta: VolumeMeta,
}

impl PairHeader {
    /// The volume, from the stream of the image file (`image_name`, for
    /// messages), whose length (when known) is checked against the header
    /// before voxel memory is allocated.
    pub fn read_image<I: Read>(self, mut image: I, image_name: &str, image_len: Option<u64>) -> Result<Volume> {
        let h = &self.header;
        let bytes = h.all_bytes();
        let skip = h.vox_offset;
        let truncated = |len: u64| {
            anyhow::anyhow!(
                "the image file {image_name} is truncated: the header says {} ({bytes} bytes from offset {skip}), the image file has {len} bytes",
                h.size()
            )
        };
        if let Some(len) = image_len {
            if len < skip.saturating_add(bytes) {
                return Err(truncated(len));
            }
        }
        let skipped = std::io::copy(&mut (&mut image).take(skip), &mut std::io::sink())
            .with_context(|| format!("cannot read the image file {image_name}"))?;
        if skipped < skip {
            return Err(truncated(skipped));
        }
        voxels(image, image_len.map(|l| l - skip), h, self.meta).with_context(|| format!("image file {image_name}"))
    }
}

/// The header and image files of the pair `path` is one of (`.hdr`,
/// `.img`, either gzipped as `.gz`): the other one beside it, with the same
/// stem, in the case of the given one's extension or the other.
pub fn pair_files(path: &Path) -> Result<(PathBuf, PathBuf)> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let lower = name.to_lowercase();
    let (stem, given_header) = [(".hdr", true), (".hdr.gz", true), (".img", false), (".img.gz", false)]
        .into_iter()
        .find(|(ext, _)| lower.ends_with(ext))
        .map(|(ext, header)| (&name[..name.len() - ext.len()], header))
        .context("not a .hdr or .img file")?;
    let other = if given_header { "img" } else { "hdr" };
    let found = [other.to_string(), other.to_uppercase()]
        .iter()
        .flat_map(|e| [format!("{stem}.{e}"), format!("{stem}.{e}.gz"), format!("{stem}.{e}.GZ")])
        .map(|n| path.with_file_name(n))
        .find(|p| p.is_file());
    let Some(found) = found else {
        let what = if given_header { "image" } else { "header" };
        bail!("the {what} file of this .hdr/.img pair is missing: no {stem}.{other} (or {stem}.{other}.gz) beside it");
    };
    Ok(if given_header { (path.to_path_buf(), found) } else { (found, path.to_path_buf()) })
}

/// The fixed header of either version, told apart by its first 4 bytes.
fn read_header<R: Read>(r: &mut R, limits: &ReadLimits) -> Result<Header> {
    let mut first = [0u8; 4];
    r.read_exact(&mut first)
        .map_err(|_| anyhow::anyhow!("file is truncated: shorter than the 348-byte NIfTI header"))?;
    let (le, be) = (i32::from_le_bytes(first), i32::from_be_bytes(first));
    if le == 540 || be == 540 {
        let mut hb = [0u8; HEADER2_LEN];
        hb[..4].copy_from_slice(&first);
        r.read_exact(&mut hb[4..])
            .map_err(|_| anyhow::anyhow!("file is truncated: shorter than the 540-byte NIfTI-2 header"))?;
        parse_header2(&hb, limits)
    } else {
        let mut hb = [0u8; HEADER_LEN];
        hb[..4].copy_from_slice(&first);
        r.read_exact(&mut hb[4..])
            .map_err(|_| anyhow::anyhow!("file is truncated: shorter than the 348-byte NIfTI header"))?;
        parse_header1(&hb, limits)
    }
}

/// What the header and the bytes after it (the extension flag, then the
/// extensions) say of the volume.
fn meta_of(h: &Header, after_header: &[u8]) -> VolumeMeta {
    let mut meta =
        VolumeMeta { label_map: h.intent_code == INTENT_LABEL, warnings: h.warnings.clone(), ..Default::default() };
    if after_header.first().is_some_and(|&flag| flag != 0) {
        extensions(&after_header[4.min(after_header.len())..], h.big_endian, &mut meta);
    }
    meta
}

/// The voxels from `r` on (their stream's length `len` from there, when
/// known: checked already), decoded, scaled and reoriented to LPS+.
fn voxels<R: Read>(r: R, len: Option<u64>, h: &Header, mut meta: VolumeMeta) -> Result<Volume> {
    let bytes = (h.sides[0] * h.sides[1] * h.sides[2]) as u64 * h.bytes_per_voxel;
    let ty = element(h)?;
    let raw = read_payload(r, bytes, ty.bytes(), false, Payload::of(len))?;
    let samples = decode(raw, ty, h)?;
    let sides = [h.sides[0] as usize, h.sides[1] as usize, h.sides[2] as usize];
    let r = reorient(samples, sides, &h.affine).context("bad NIfTI header")?;
    meta.origin = h.placed.then_some(r.first_voxel);
    Ok(Volume::new(r.dims, r.spacing, r.samples).with_meta(meta))
}

/// NIfTI header extensions (`esize`, `ecode`, data): an XML `LabelTable`
/// in any of them (the Caret and CIFTI extensions carry one) names the
/// labels. A table that does not parse is reported and ignored.
fn extensions(mut b: &[u8], be: bool, meta: &mut VolumeMeta) {
    while b.len() >= 8 {
        let word = |at: usize| {
            let a = [b[at], b[at + 1], b[at + 2], b[at + 3]];
            if be {
                i32::from_be_bytes(a)
            } else {
                i32::from_le_bytes(a)
            }
        };
        let (esize, ecode) = (word(0), word(4));
        if esize < 8 || esize as usize > b.len() {
            meta.warnings.push(format!("ignoring a malformed header extension (esize {esize})"));
            return;
        }
        let data = &b[8..esize as usize];
        if meta.label_table.is_empty() && memfind(data, b"<LabelTable").is_some() {
            match label_xml::parse(&String::from_utf8_lossy(data)) {
                Ok(t) => meta.label_table = t,
                Err(e) => meta.warnings.push(format!("ignoring the label table of extension code {ecode}: {e:#}")),
            }
        }
        b = &b[esize as usize..];
    }
}

fn memfind(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// The element type of `h`'s voxels.
fn element(h: &Header) -> Result<Element> {
    Ok(match h.datatype {
        2 => Element::U8,
        256 => Element::I8,
        4 => Element::I16,
        512 => Element::U16,
        8 => Element::I32,
        768 => Element::U32,
        16 => Element::F32,
        64 => Element::F64,
        1024 => Element::I64,
        1280 => Element::U64,
        other => bail!("unsupported NIfTI datatype {other}"),
    })
}

/// Whether the header scales the stored values (`scl_slope`, `scl_inter`).
fn scaled(h: &Header) -> bool {
    let (slope, inter) = (h.scl_slope, h.scl_inter);
    slope.is_finite() && slope != 0.0 && inter.is_finite() && (slope != 1.0 || inter != 0.0)
}

fn decode(raw: Raw, ty: Element, h: &Header) -> Result<Samples> {
    let samples = orient::decode(raw, ty, h.big_endian)?;
    let (slope, inter) = (h.scl_slope, h.scl_inter);
    Ok(if scaled(h) {
        Samples::F32((0..samples.len()).map(|i| samples.get_f32(i) * slope + inter).collect())
    } else {
        samples
    })
}

/// Writes a little-endian single-file NIfTI-1 (for tests and conversions).
/// `affine` maps voxel indices to RAS+ mm and is stored as the sform.
pub fn write_bytes(dims: [usize; 3], affine: [[f32; 4]; 3], datatype: i16, data: &[u8]) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    let dim: [i16; 8] = [3, dims[0] as i16, dims[1] as i16, dims[2] as i16, 1, 1, 1, 1];
    for (i, d) in dim.iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    let bpv = SUPPORTED_TYPES.iter().find(|t| t.0 == datatype).map(|t| t.2).unwrap_or(1);
    h[70..72].copy_from_slice(&datatype.to_le_bytes());
    h[72..74].copy_from_slice(&((bpv * 8) as i16).to_le_bytes());
    let norm = |c: usize| (0..3).map(|r| affine[r][c] * affine[r][c]).sum::<f32>().sqrt();
    let pixdim = [1.0, norm(0), norm(1), norm(2), 1.0, 1.0, 1.0, 1.0];
    for (i, p) in pixdim.iter().enumerate() {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&p.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[254..256].copy_from_slice(&1i16.to_le_bytes());
    for (r, at) in [280usize, 296, 312].iter().enumerate() {
        for c in 0..4 {
            h[at + 4 * c..at + 4 * c + 4].copy_from_slice(&affine[r][c].to_le_bytes());
        }
    }
    h[344..348].copy_from_slice(b"n+1\0");
    h.extend_from_slice(data);
    h
}
