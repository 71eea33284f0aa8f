//! FreeSurfer volumes: `.mgh`, and `.mgz` (the same, gzipped).
//!
//! A 284-byte big-endian header (version 1, width, height, depth, frames,
//! type, dof, then, when `goodRASFlag` is set, the voxel sizes, the
//! direction cosines `Mdc` and the centre `c_ras`), then big-endian voxels
//! of type uchar, int, float or short, frame after frame (the first is
//! read). The vox2ras matrix made from them
//! (FreeSurfer's coronal LIA default without `goodRASFlag`) is turned into
//! LPS+ order by [`super::orient`]; with `goodRASFlag` it also places the
//! volume in the patient (for `--dose`). Float volumes whose values are all
//! integers serve as label maps (as every float volume does). Hand-written:
//! the header is one fixed binary layout.

use super::orient::{self, reorient, Element};
use super::{read_payload, Payload};
use crate::volume::{Dims, ReadLimits, Volume, VolumeMeta};
use anyhow::{bail, Context, Result};
use std::io::Read;

const HEADER_LEN: usize = 284;

/// The header fields surfcast uses.
#[derive(Clone, Debug)]
pub struct Header {
    pub sides: [i64; 3],
    pub frames: i64,
    pub ty: Element,
    /// Voxel size along each axis (mm).
    pub size: [f64; 3],
    /// Direction cosines of the three voxel axes in RAS+ (one row per axis).
    pub mdc: [[f64; 3]; 3],
    pub c_ras: [f64; 3],
    /// Whether `goodRASFlag` set the above (else FreeSurfer's default,
    /// which places nothing in the patient).
    pub placed: bool,
}

/// Parses and validates the header.
pub fn parse_header(b: &[u8; HEADER_LEN], limits: &ReadLimits) -> Result<Header> {
    let i32_at = |at: usize| i32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]);
    let f32_at = |at: usize| f32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]) as f64;
    let version = i32_at(0);
    if version != 1 {
        bail!("not an MGH file: version is {version}, not 1");
    }
    let sides = [i32_at(4) as i64, i32_at(8) as i64, i32_at(12) as i64];
    // Several frames (a functional series) follow one another: the first
    // is read, as a 4D NIfTI's first volume.
    let frames = i32_at(16) as i64;
    if frames < 1 {
        bail!("bad MGH header: {frames} frames");
    }
    let ty = match i32_at(20) {
        0 => Element::U8,
        1 => Element::I32,
        3 => Element::F32,
        4 => Element::I16,
        t => bail!("unsupported MGH data type {t} (0 uchar, 1 int, 3 float, 4 short)"),
    };
    Dims::checked(sides, ty.bytes(), limits)?;
    let good_ras = i16::from_be_bytes([b[28], b[29]]) > 0;
    let (size, mdc, c_ras) = if good_ras {
        let size = [f32_at(30), f32_at(34), f32_at(38)];
        let mdc = [0, 1, 2].map(|a| [0, 1, 2].map(|c| f32_at(42 + 12 * a + 4 * c)));
        (size, mdc, [f32_at(78), f32_at(82), f32_at(86)])
    } else {
        // FreeSurfer's default: coronal slices, LIA, 1 mm.
        ([1.0; 3], [[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]], [0.0; 3])
    };
    for (axis, s) in ["x", "y", "z"].iter().zip(size) {
        if !(s.is_finite() && s > 0.0) {
            bail!("bad MGH header: voxel size along {axis} is {s}");
        }
    }
    if mdc.iter().flatten().chain(&c_ras).any(|v| !v.is_finite()) {
        bail!("bad MGH header: the direction cosines or centre are not finite");
    }
    Ok(Header { sides, frames, ty, size, mdc, c_ras, placed: good_ras })
}

impl Header {
    /// vox2ras: voxel (i, j, k) to RAS+ mm, with the volume's centre at
    /// `c_ras`.
    pub fn vox2ras(&self) -> [[f64; 4]; 3] {
        let mut m = [[0f64; 4]; 3];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] = self.mdc[c][r] * self.size[c];
            }
            let centre: f64 = (0..3).map(|c| m[r][c] * self.sides[c] as f64 / 2.0).sum();
            m[r][3] = self.c_ras[r] - centre;
        }
        m
    }
}

/// Reads an MGH volume; `file_len` (when known) is checked against the
/// header before voxel memory is allocated.
pub fn read<R: Read>(mut r: R, file_len: Option<u64>, limits: &ReadLimits) -> Result<Volume> {
    let mut hb = [0u8; HEADER_LEN];
    r.read_exact(&mut hb).map_err(|_| anyhow::anyhow!("file is truncated: shorter than the 284-byte MGH header"))?;
    let h = parse_header(&hb, limits)?;
    let bytes = (h.sides[0] * h.sides[1] * h.sides[2]) as u64 * h.ty.bytes();
    // The file must hold every frame.
    let all = bytes.saturating_mul(h.frames as u64);
    let size = super::size_said(h.sides, h.frames as u64, "frames");
    if let Some(len) = file_len {
        if len < (HEADER_LEN as u64).saturating_add(all) {
            bail!("file is truncated: the header says {size} ({all} bytes), the file has {len} bytes");
        }
    }
    let raw = read_payload(&mut r, bytes, h.ty.bytes(), false, Payload::of(file_len))?;
    let samples = orient::decode(raw, h.ty, true)?;
    let sides = h.sides.map(|s| s as usize);
    let r = reorient(samples, sides, &h.vox2ras()).context("bad MGH header")?;
    let mut meta = VolumeMeta { origin: h.placed.then_some(r.first_voxel), ..Default::default() };
    if h.frames > 1 {
        meta.warnings.push(format!(
            "{} frames: the first is drawn (`mri_convert --frame K IN OUT` takes out frame K, from 0)",
            h.frames
        ));
    }
    Ok(Volume::new(r.dims, r.spacing, r.samples).with_meta(meta))
}
