//! NIfTI-1 single-file volumes (`.nii`, `.nii.gz`), either byte order.
//!
//! The voxel-to-world transform (sform, else qform, else pixdim) is honoured:
//! axes are permuted and flipped so the returned volume is in the same LPS+
//! voxel order as `.scn`, and the voxel size is the length of each axis in
//! world space. Supported data types: uint8, int8, int16, uint16, int32,
//! uint32 (values up to 2^31 - 1), float32, float64.

use super::read_payload;
use crate::volume::{check_spacing, Dims, ReadLimits, Samples, Volume};
use anyhow::{bail, Context, Result};
use std::io::Read;

const HEADER_LEN: usize = 348;
/// Cap on header extensions skipped between the header and the voxels.
const MAX_EXTENSION_BYTES: u64 = 64 << 20;

/// Data types this reader accepts: (code, name, bytes per voxel).
pub const SUPPORTED_TYPES: [(i16, &str, u64); 8] = [
    (2, "uint8", 1),
    (4, "int16", 2),
    (8, "int32", 4),
    (16, "float32", 4),
    (64, "float64", 8),
    (256, "int8", 1),
    (512, "uint16", 2),
    (768, "uint32", 4),
];

/// The header fields surfcast uses.
#[derive(Clone, Debug)]
pub struct Header {
    pub sides: [i64; 3],
    pub datatype: i16,
    pub bytes_per_voxel: u64,
    pub pixdim: [f32; 3],
    pub vox_offset: u64,
    pub scl_slope: f32,
    pub scl_inter: f32,
    /// Voxel (i, j, k) to RAS+ world (mm), rows of a 3x4 matrix.
    pub affine: [[f64; 4]; 3],
    pub big_endian: bool,
}

struct Fields<'a> {
    b: &'a [u8],
    be: bool,
}

impl Fields<'_> {
    fn i16(&self, at: usize) -> i16 {
        let a = [self.b[at], self.b[at + 1]];
        if self.be {
            i16::from_be_bytes(a)
        } else {
            i16::from_le_bytes(a)
        }
    }
    fn f32(&self, at: usize) -> f32 {
        let a = [self.b[at], self.b[at + 1], self.b[at + 2], self.b[at + 3]];
        if self.be {
            f32::from_be_bytes(a)
        } else {
            f32::from_le_bytes(a)
        }
    }
}

/// Parses and validates the 348-byte header.
pub fn parse_header(b: &[u8; HEADER_LEN], limits: &ReadLimits) -> Result<Header> {
    let le = i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let be = match (le, i32::from_be_bytes([b[0], b[1], b[2], b[3]])) {
        (348, _) => false,
        (_, 348) => true,
        _ => bail!("not a NIfTI-1 file: sizeof_hdr is {le}, not 348"),
    };
    let f = Fields { b, be };
    match &b[344..348] {
        b"n+1\0" => {}
        b"ni1\0" => {
            bail!("two-file NIfTI (.hdr/.img) is not supported; convert it to a single .nii")
        }
        _ => bail!("not a NIfTI-1 file: bad magic string"),
    }
    let ndim = f.i16(40);
    if !(1..=7).contains(&ndim) {
        bail!("bad NIfTI header: dim[0] = {ndim} (must be 1..7)");
    }
    let dim = |i: usize| {
        if i as i16 <= ndim {
            f.i16(40 + 2 * i) as i64
        } else {
            1
        }
    };
    let sides = [dim(1), dim(2), dim(3)];
    for i in 4..=7 {
        if dim(i) > 1 {
            bail!("only 3D NIfTI volumes are supported: dim[{i}] = {}", dim(i));
        }
    }
    let datatype = f.i16(70);
    let Some(&(_, _, bpv)) = SUPPORTED_TYPES.iter().find(|t| t.0 == datatype) else {
        let names: Vec<&str> = SUPPORTED_TYPES.iter().map(|t| t.1).collect();
        bail!("unsupported NIfTI datatype code {datatype} (supported: {})", names.join(", "));
    };
    let (_, _) = Dims::checked(sides, bpv, limits)?;
    let qfac = if f.f32(76) < 0.0 { -1.0 } else { 1.0 };
    let pixdim = [f.f32(80), f.f32(84), f.f32(88)];
    let vox_offset = f.f32(108);
    if !(vox_offset.is_finite() && vox_offset >= 0.0) || vox_offset as u64 > MAX_EXTENSION_BYTES {
        bail!("bad NIfTI header: vox_offset = {vox_offset}");
    }
    let vox_offset = (vox_offset as u64).max(HEADER_LEN as u64);
    let (scl_slope, scl_inter) = (f.f32(112), f.f32(116));
    let qform_code = f.i16(252);
    let sform_code = f.i16(254);
    let affine = if sform_code > 0 {
        let row = |at: usize| [f.f32(at) as f64, f.f32(at + 4) as f64, f.f32(at + 8) as f64, f.f32(at + 12) as f64];
        [row(280), row(296), row(312)]
    } else if qform_code > 0 {
        check_spacing(pixdim)?;
        quaternion_affine(
            [f.f32(256) as f64, f.f32(260) as f64, f.f32(264) as f64],
            [f.f32(268) as f64, f.f32(272) as f64, f.f32(276) as f64],
            pixdim.map(|p| p as f64),
            qfac,
        )
    } else {
        // "Method 1" of the NIfTI standard: scale only.
        check_spacing(pixdim)?;
        let p = pixdim.map(|p| p as f64);
        [[p[0], 0.0, 0.0, 0.0], [0.0, p[1], 0.0, 0.0], [0.0, 0.0, p[2], 0.0]]
    };
    if affine.iter().flatten().any(|v| !v.is_finite()) {
        bail!("bad NIfTI header: the voxel-to-world transform is not finite");
    }
    Ok(Header {
        sides,
        datatype,
        bytes_per_voxel: bpv,
        pixdim,
        vox_offset,
        scl_slope,
        scl_inter,
        affine,
        big_endian: be,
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

/// How voxel axis `i` of the file maps to the LPS+ output: output axis
/// `axis[i]`, reversed when `flip[i]`, and its length in mm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation {
    pub axis: [usize; 3],
    pub flip: [bool; 3],
    pub spacing: [f32; 3],
}

/// Finds the permutation and flips that bring the file's axes closest to
/// LPS+ (the same rule as nibabel's `io_orientation`, greedy by magnitude).
pub fn orientation(affine: &[[f64; 4]; 3]) -> Result<Orientation> {
    let col = |i: usize| [affine[0][i], affine[1][i], affine[2][i]];
    let mut spacing = [0f32; 3];
    let mut unit = [[0f64; 3]; 3];
    for i in 0..3 {
        let c = col(i);
        let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        if !(n.is_finite() && n > 0.0) {
            bail!("bad NIfTI header: voxel axis {i} has zero length in the voxel-to-world transform");
        }
        spacing[i] = n as f32;
        unit[i] = c.map(|v| v / n);
    }
    check_spacing(spacing)?;
    let mut axis = [usize::MAX; 3];
    let mut flip = [false; 3];
    let mut used_world = [false; 3];
    for _ in 0..3 {
        let mut best = (0usize, 0usize, -1.0f64);
        for (i, u) in unit.iter().enumerate() {
            if axis[i] != usize::MAX {
                continue;
            }
            for (j, &uj) in u.iter().enumerate() {
                if !used_world[j] && uj.abs() > best.2 {
                    best = (i, j, uj.abs());
                }
            }
        }
        let (i, j, _) = best;
        axis[i] = j;
        used_world[j] = true;
        // RAS+ world to LPS+: x and y change sign.
        let lps_sign = if j < 2 { -unit[i][j] } else { unit[i][j] };
        flip[i] = lps_sign < 0.0;
    }
    Ok(Orientation { axis, flip, spacing })
}

/// Reads a NIfTI-1 volume; `file_len` (when known) is checked against the
/// header before voxel memory is allocated.
pub fn read<R: Read>(mut r: R, file_len: Option<u64>, limits: &ReadLimits) -> Result<Volume> {
    let mut hb = [0u8; HEADER_LEN];
    r.read_exact(&mut hb).map_err(|_| anyhow::anyhow!("file is truncated: shorter than the 348-byte NIfTI header"))?;
    let h = parse_header(&hb, limits)?;
    let n = (h.sides[0] * h.sides[1] * h.sides[2]) as u64;
    let bytes = n * h.bytes_per_voxel;
    if let Some(len) = file_len {
        if len < h.vox_offset + bytes {
            bail!(
                "file is truncated: the header says {} x {} x {} voxels ({} bytes from offset {}), the file has {len} bytes",
                h.sides[0], h.sides[1], h.sides[2], bytes, h.vox_offset
            );
        }
    }
    let skip = h.vox_offset - HEADER_LEN as u64;
    let skipped =
        std::io::copy(&mut (&mut r).take(skip), &mut std::io::sink()).context("cannot read the header extensions")?;
    if skipped < skip {
        bail!("file is truncated before the voxel data (vox_offset {})", h.vox_offset);
    }
    let raw = read_payload(&mut r, bytes, false)?;
    let samples = decode(&raw, &h)?;
    let o = orientation(&h.affine)?;
    let in_dims = [h.sides[0] as usize, h.sides[1] as usize, h.sides[2] as usize];
    let mut out = [0usize; 3];
    let mut spacing = [0f32; 3];
    for i in 0..3 {
        out[o.axis[i]] = in_dims[i];
        spacing[o.axis[i]] = o.spacing[i];
    }
    let dims = Dims::new(out[0], out[1], out[2]);
    let identity = o.axis == [0, 1, 2] && o.flip == [false; 3];
    let samples = if identity { samples } else { samples.gather(dims.len(), reorder(in_dims, &o, dims)) };
    Ok(Volume::new(dims, spacing, samples))
}

/// Maps each output voxel (LPS+ order) to the index of its input voxel.
fn reorder(in_dims: [usize; 3], o: &Orientation, out: Dims) -> impl Fn(usize) -> usize {
    // Input stride along each output axis, and the input offset of output 0.
    let in_stride = [1, in_dims[0], in_dims[0] * in_dims[1]];
    let mut stride = [0isize; 3];
    let mut base = 0isize;
    for i in 0..3 {
        let s = in_stride[i] as isize;
        if o.flip[i] {
            stride[o.axis[i]] = -s;
            base += (in_dims[i] as isize - 1) * s;
        } else {
            stride[o.axis[i]] = s;
        }
    }
    move |i| {
        let (x, y, z) = ((i % out.nx) as isize, ((i / out.nx) % out.ny) as isize, (i / (out.nx * out.ny)) as isize);
        (base + x * stride[0] + y * stride[1] + z * stride[2]) as usize
    }
}

fn decode(raw: &[u8], h: &Header) -> Result<Samples> {
    macro_rules! conv {
        ($t:ty, $n:expr) => {
            raw.chunks_exact($n).map(|c| {
                let a: [u8; $n] = c.try_into().unwrap();
                if h.big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            })
        };
    }
    let samples = match h.datatype {
        2 => Samples::U8(raw.to_vec()),
        256 => Samples::I16(raw.iter().map(|&b| b as i8 as i16).collect()),
        4 => Samples::I16(conv!(i16, 2).collect()),
        512 => Samples::U16(conv!(u16, 2).collect()),
        8 => Samples::I32(conv!(i32, 4).collect()),
        768 => {
            let v: Vec<u32> = conv!(u32, 4).collect();
            if v.iter().any(|&x| x > i32::MAX as u32) {
                bail!("uint32 values above 2^31 - 1 are not supported");
            }
            Samples::I32(v.into_iter().map(|x| x as i32).collect())
        }
        16 => Samples::F32(conv!(f32, 4).collect()),
        64 => Samples::F32(conv!(f64, 8).map(|x| x as f32).collect()),
        other => bail!("unsupported NIfTI datatype {other}"),
    };
    let (slope, inter) = (h.scl_slope, h.scl_inter);
    let scaled = slope.is_finite() && slope != 0.0 && inter.is_finite() && (slope != 1.0 || inter != 0.0);
    Ok(if scaled {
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
