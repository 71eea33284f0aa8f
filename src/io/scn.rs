//! IFT `.scn` volumes: four text lines (`SCN`, `nx ny nz`, `dx dy dz`,
//! `bits`), each ending in exactly one `\n`, then raw little-endian voxels
//! (8 = uint8, 16 = uint16, 32 = int32) in LPS+ order, x fastest.

use super::orient::{self, Element};
use super::{read_payload, Payload};
use crate::volume::{check_spacing, Dims, ReadLimits, Samples, Volume};
use anyhow::{bail, Context, Result};
use std::io::{BufRead, Write};

const MAX_LINE: usize = 256;

/// The parsed header.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub dims: Dims,
    pub spacing: [f32; 3],
    pub bits: u32,
    /// Bytes of the four header lines.
    pub len: u64,
}

fn read_line<R: BufRead>(r: &mut R, what: &str) -> Result<String> {
    let mut buf = Vec::new();
    std::io::Read::take(&mut *r, MAX_LINE as u64)
        .read_until(b'\n', &mut buf)
        .with_context(|| format!("cannot read the {what} line"))?;
    if buf.last() != Some(&b'\n') {
        if buf.len() >= MAX_LINE {
            bail!("not an SCN file: the {what} line is longer than {MAX_LINE} bytes");
        }
        bail!("file is truncated in the header ({what} line)");
    }
    buf.pop();
    String::from_utf8(buf).map_err(|_| anyhow::anyhow!("not an SCN file: the {what} line is not text"))
}

fn numbers<T: std::str::FromStr>(line: &str, what: &str) -> Result<[T; 3]> {
    let parts: Vec<&str> = line.split_whitespace().collect();
    if parts.len() != 3 {
        bail!("bad SCN header: the {what} line {line:?} should hold three numbers");
    }
    let mut out = Vec::with_capacity(3);
    for p in parts {
        out.push(
            p.parse::<T>().map_err(|_| anyhow::anyhow!("bad SCN header: {p:?} in the {what} line is not a number"))?,
        );
    }
    Ok(out.try_into().ok().expect("three parsed values"))
}

/// Parses the header, leaving the reader at the first voxel byte.
pub fn read_header<R: BufRead>(r: &mut R, limits: &ReadLimits) -> Result<Header> {
    let magic = read_line(r, "first")?;
    if magic.trim_end() != "SCN" {
        bail!("not an SCN file: it does not start with \"SCN\"");
    }
    let dims_line = read_line(r, "dimensions")?;
    let sides: [i64; 3] = numbers(&dims_line, "dimensions")?;
    let spacing_line = read_line(r, "voxel size")?;
    let spacing: [f32; 3] = numbers(&spacing_line, "voxel size")?;
    check_spacing(spacing)?;
    let bits_line = read_line(r, "bits")?;
    let bits: u32 =
        bits_line.trim().parse().map_err(|_| anyhow::anyhow!("bad SCN header: bits {bits_line:?} is not a number"))?;
    if !matches!(bits, 8 | 16 | 32) {
        bail!("unsupported SCN bits {bits} (8, 16 or 32)");
    }
    let (dims, _) = Dims::checked(sides, bits as u64 / 8, limits)?;
    let len = (magic.len() + dims_line.len() + spacing_line.len() + bits_line.len() + 4) as u64;
    Ok(Header { dims, spacing, bits, len })
}

/// Reads an SCN volume; `file_len` (when known) is checked against the header
/// before any voxel memory is allocated.
pub fn read<R: BufRead>(mut r: R, file_len: Option<u64>, limits: &ReadLimits) -> Result<Volume> {
    let h = read_header(&mut r, limits)?;
    let bytes = h.dims.len() as u64 * (h.bits as u64 / 8);
    if let Some(len) = file_len {
        let have = len.saturating_sub(h.len);
        if have < bytes {
            bail!("file is truncated: the header says {} x {} x {} voxels of {} bits ({bytes} bytes), the file holds {have}", h.dims.nx, h.dims.ny, h.dims.nz, h.bits);
        }
        if have > bytes {
            bail!("file holds more voxel data ({have} bytes) than the header says ({bytes}; wrong dimensions in the header?)");
        }
    }
    let ty = match h.bits {
        8 => Element::U8,
        16 => Element::U16,
        _ => Element::I32,
    };
    let raw = read_payload(&mut r, bytes, ty.bytes(), true, Payload::of(file_len))?;
    let samples = orient::decode(raw, ty, false)?;
    Ok(Volume::new(h.dims, h.spacing, samples))
}

/// Writes an SCN volume (uint8, uint16 or int32 samples).
pub fn write<W: Write>(mut w: W, vol: &Volume) -> Result<()> {
    let (bits, data): (u32, Vec<u8>) = match &vol.samples {
        Samples::U8(v) => (8, v.clone()),
        Samples::U16(v) => (16, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
        Samples::I32(v) => (32, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
        other => bail!("SCN cannot store {} samples", other.type_name()),
    };
    let d = vol.dims;
    let s = vol.spacing;
    write!(w, "SCN\n{} {} {}\n{:.6} {:.6} {:.6}\n{}\n", d.nx, d.ny, d.nz, s[0], s[1], s[2], bits)?;
    w.write_all(&data)?;
    Ok(())
}
