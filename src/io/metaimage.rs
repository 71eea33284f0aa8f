//! MetaImage volumes (ITK's format): `.mha` (header and data in one file)
//! and `.mhd` (header, data in the file `ElementDataFile` names).
//!
//! Header keys read: `NDims`, `DimSize`, `ElementSpacing` (else
//! `ElementSize`), `ElementType` (MET_UCHAR, CHAR, USHORT, SHORT, UINT, INT,
//! LONG, ULONG, LONG_LONG, ULONG_LONG, FLOAT, DOUBLE), `ElementDataFile`
//! (`LOCAL` or a file name; it is the last key), `CompressedData` (zlib),
//! `BinaryDataByteOrderMSB` / `ElementByteOrderMSB`, `HeaderSize`,
//! `ElementNumberOfChannels`, `TransformMatrix` (the direction of voxel
//! axis i is numbers 3i..3i+3, in ITK's LPS+ world) and `Offset` (the first
//! voxel's centre, which places the volume in the patient for `--dose`). Without a
//! `TransformMatrix`, `AnatomicalOrientation` is used as ITK writes it: each
//! letter is the side an axis starts from (`RAI` is LPS+). Hand-written: a
//! short `Key = Value` text header.

use super::orient::{self, ras_to_lps, reorient, Element};
use super::{read_payload, Payload, Raw};
use crate::volume::{check_spacing, Dims, ReadLimits, Volume, VolumeMeta};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::io::{BufRead, Read};
use std::path::Path;

const MAX_LINE: u64 = 1 << 16;
const MAX_HEADER_LINES: usize = 1000;

/// The parsed header.
#[derive(Clone, Debug)]
pub struct Header {
    pub sides: [i64; 3],
    pub spacing: [f64; 3],
    pub ty: Element,
    pub big_endian: bool,
    pub compressed: bool,
    /// Voxel axis directions in LPS+ (one row per axis).
    pub directions: [[f64; 3]; 3],
    /// The first voxel's centre in LPS+ mm (`Offset`), where given.
    pub offset: Option<[f64; 3]>,
    /// `None` for `LOCAL`.
    pub data_file: Option<String>,
    pub header_size: i64,
    /// Bytes of the header text.
    pub len: u64,
}

fn element(name: &str) -> Result<Element> {
    Ok(match name {
        "MET_UCHAR" => Element::U8,
        "MET_CHAR" => Element::I8,
        "MET_USHORT" => Element::U16,
        "MET_SHORT" => Element::I16,
        "MET_UINT" | "MET_ULONG" => Element::U32,
        "MET_INT" | "MET_LONG" => Element::I32,
        "MET_ULONG_LONG" => Element::U64,
        "MET_LONG_LONG" => Element::I64,
        "MET_FLOAT" => Element::F32,
        "MET_DOUBLE" => Element::F64,
        other => bail!("unsupported MetaImage ElementType {:?} (MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE)", short(other)),
    })
}

fn short(s: &str) -> String {
    s.chars().take(60).collect()
}

fn numbers(key: &str, v: &str) -> Result<Vec<f64>> {
    v.split_whitespace()
        .map(|t| match t.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => bail!("bad MetaImage header: {key} {:?} is not a list of numbers", short(v)),
        })
        .collect()
}

fn boolean(key: &str, v: &str) -> Result<bool> {
    match v.to_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => bail!("bad MetaImage header: {key} {:?} is not True or False", short(v)),
    }
}

/// Parses the header, leaving `r` at the first byte after the
/// `ElementDataFile` line.
pub fn read_header<R: BufRead>(r: &mut R, limits: &ReadLimits) -> Result<Header> {
    let mut keys: BTreeMap<String, String> = BTreeMap::new();
    let mut len = 0u64;
    let mut done = false;
    for _ in 0..MAX_HEADER_LINES {
        let mut buf = Vec::new();
        r.take(MAX_LINE).read_until(b'\n', &mut buf).context("cannot read the MetaImage header")?;
        if buf.is_empty() {
            break;
        }
        if buf.last() != Some(&b'\n') && buf.len() as u64 >= MAX_LINE {
            bail!("not a MetaImage file: a header line is longer than {MAX_LINE} bytes");
        }
        len += buf.len() as u64;
        let line =
            String::from_utf8(buf).map_err(|_| anyhow::anyhow!("not a MetaImage file: the header is not text"))?;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((k, v)) = line.split_once('=') else {
            bail!("not a MetaImage file: {:?} is not a Key = Value line", short(line));
        };
        let key = k.trim().to_string();
        let last = key.eq_ignore_ascii_case("ElementDataFile");
        keys.insert(key.to_lowercase(), v.trim().to_string());
        if last {
            done = true;
            break;
        }
    }
    if !done {
        bail!("not a MetaImage file: no ElementDataFile line ends the header");
    }
    let get = |k: &str| keys.get(&k.to_lowercase()).map(|s| s.as_str());
    if let Some(t) = get("ObjectType") {
        if !t.eq_ignore_ascii_case("Image") {
            bail!("MetaImage ObjectType {:?} is not supported (Image)", short(t));
        }
    }
    let ndims = get("NDims").context("bad MetaImage header: no NDims")?;
    let ndims: usize = ndims.parse().map_err(|_| anyhow::anyhow!("bad MetaImage header: NDims {:?}", short(ndims)))?;
    if ndims >= 5 {
        bail!("{ndims}D MetaImage volumes are not supported (3D only)");
    }
    if ndims < 3 {
        bail!("only 3D MetaImage volumes are supported: NDims is {ndims}");
    }
    let dim_size = numbers("DimSize", get("DimSize").context("bad MetaImage header: no DimSize")?)?;
    if dim_size.len() != ndims || dim_size.iter().any(|d| d.fract() != 0.0) {
        bail!("bad MetaImage header: DimSize should be {ndims} integers");
    }
    if ndims == 4 && dim_size[3] != 1.0 {
        bail!("only 3D MetaImage volumes are supported: the 4th dimension is {}", dim_size[3]);
    }
    let sides = [0, 1, 2].map(|i| dim_size[i].clamp(-1.0, 1e12) as i64);
    if let Some(c) = get("ElementNumberOfChannels") {
        if c.trim() != "1" {
            bail!("MetaImage with ElementNumberOfChannels {:?} is not supported (1)", short(c));
        }
    }
    if let Some(b) = get("BinaryData") {
        if !boolean("BinaryData", b)? {
            bail!("ASCII MetaImage data (BinaryData = False) is not supported");
        }
    }
    let ty = element(get("ElementType").context("bad MetaImage header: no ElementType")?)?;
    Dims::checked(sides, ty.bytes(), limits)?;
    let spacing = match get("ElementSpacing").or_else(|| get("ElementSize")) {
        Some(v) => {
            let s = numbers("ElementSpacing", v)?;
            if s.len() != ndims {
                bail!("bad MetaImage header: ElementSpacing should hold {ndims} numbers");
            }
            [s[0], s[1], s[2]]
        }
        None => [1.0; 3],
    };
    check_spacing(spacing.map(|s| s as f32)).context("bad MetaImage header")?;
    let big_endian = match get("BinaryDataByteOrderMSB").or_else(|| get("ElementByteOrderMSB")) {
        Some(v) => boolean("BinaryDataByteOrderMSB", v)?,
        None => false,
    };
    let compressed = match get("CompressedData") {
        Some(v) => boolean("CompressedData", v)?,
        None => false,
    };
    let matrix = get("TransformMatrix").or_else(|| get("Rotation")).or_else(|| get("Orientation"));
    let directions = match matrix {
        Some(v) => {
            let m = numbers("TransformMatrix", v)?;
            if m.len() != ndims * ndims {
                bail!("bad MetaImage header: TransformMatrix should hold {} numbers", ndims * ndims);
            }
            [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[i * ndims + j]))
        }
        None => match get("AnatomicalOrientation") {
            Some(o) => anatomical(o)?,
            None => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        },
    };
    let offset = match get("Offset").or_else(|| get("Position")).or_else(|| get("Origin")) {
        Some(v) => {
            let o = numbers("Offset", v)?;
            if o.len() != ndims {
                bail!("bad MetaImage header: Offset should hold {ndims} numbers");
            }
            Some([o[0], o[1], o[2]])
        }
        None => None,
    };
    let header_size = match get("HeaderSize") {
        Some(v) => v
            .parse::<i64>()
            .ok()
            .filter(|&h| h >= -1)
            .with_context(|| format!("bad MetaImage header: HeaderSize {:?} (a byte count, or -1)", short(v)))?,
        None => 0,
    };
    if header_size == -1 && compressed {
        bail!("bad MetaImage header: HeaderSize -1 with compressed data");
    }
    let file = get("ElementDataFile").unwrap_or("LOCAL");
    let data_file = if file.eq_ignore_ascii_case("LOCAL") { None } else { Some(file.to_string()) };
    Ok(Header { sides, spacing, ty, big_endian, compressed, directions, offset, data_file, header_size, len })
}

/// `AnatomicalOrientation` as ITK writes it: per axis the side it starts
/// from (`R`: the axis runs right to left, along +x of LPS+).
fn anatomical(o: &str) -> Result<[[f64; 3]; 3]> {
    let letters: Vec<char> = o.trim().to_uppercase().chars().take(4).collect();
    if letters.len() < 3 || letters.iter().take(3).any(|c| *c == '?') {
        return Ok([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    }
    let mut out = [[0f64; 3]; 3];
    let mut used = [false; 3];
    for (i, c) in letters.iter().take(3).enumerate() {
        let (axis, sign) = match c {
            'R' => (0, 1.0),
            'L' => (0, -1.0),
            'A' => (1, 1.0),
            'P' => (1, -1.0),
            'I' => (2, 1.0),
            'S' => (2, -1.0),
            _ => bail!("bad MetaImage header: AnatomicalOrientation {:?}", short(o)),
        };
        if used[axis] {
            bail!("bad MetaImage header: AnatomicalOrientation {:?} names an axis twice", short(o));
        }
        used[axis] = true;
        out[i][axis] = sign;
    }
    Ok(out)
}

/// Reads a MetaImage volume. `file_len` is the size of the header's file
/// when known; `dir` is its folder, for `.mhd` data files (`None`: a data
/// file cannot be read).
pub fn read<R: BufRead>(mut r: R, file_len: Option<u64>, limits: &ReadLimits, dir: Option<&Path>) -> Result<Volume> {
    let h = read_header(&mut r, limits)?;
    let bytes = (h.sides[0] * h.sides[1] * h.sides[2]) as u64 * h.ty.bytes();
    let raw = match &h.data_file {
        None => read_data(&mut r, file_len.map(|l| l.saturating_sub(h.len)), bytes, &h)?,
        Some(name) => {
            if name.eq_ignore_ascii_case("LIST") || name.contains('%') || name.split_whitespace().count() > 1 {
                bail!("MetaImage data split over several files (ElementDataFile {:?}) is not supported", short(name));
            }
            let Some(dir) = dir else {
                bail!("the data is in a separate file ({name:?}), which cannot be read from memory");
            };
            let path = dir.join(name);
            let f = std::fs::File::open(&path)
                .map_err(|e| anyhow::anyhow!("the data file {} cannot be opened: {e}", path.display()))?;
            let len = f.metadata().ok().map(|m| m.len());
            read_data(std::io::BufReader::with_capacity(1 << 20, f), len, bytes, &h)
                .with_context(|| format!("data file {}", path.display()))?
        }
    };
    let samples = orient::decode(raw, h.ty, h.big_endian)?;
    let mut lps = [[0f64; 4]; 3];
    for r in 0..3 {
        for c in 0..3 {
            lps[r][c] = h.directions[c][r] * h.spacing[c];
        }
        lps[r][3] = h.offset.map_or(0.0, |o| o[r]);
    }
    let sides = h.sides.map(|s| s as usize);
    let r = reorient(samples, sides, &ras_to_lps(&lps)).context("bad MetaImage header")?;
    // Placed in the patient where the header says where the voxels start
    // (ITK writes an Offset always; a hand-written header may not).
    let meta = VolumeMeta { origin: h.offset.and(Some(r.first_voxel)), ..Default::default() };
    Ok(Volume::new(r.dims, r.spacing, r.samples).with_meta(meta))
}

fn read_data<R: BufRead>(mut r: R, avail: Option<u64>, bytes: u64, h: &Header) -> Result<Raw> {
    let skip = if h.header_size == -1 {
        let a = avail.context("HeaderSize -1 needs the file's size")?;
        a.checked_sub(bytes).with_context(|| {
            format!("file is truncated: the header promises {bytes} bytes of voxel data, the file holds {a}")
        })?
    } else {
        h.header_size as u64
    };
    let got = std::io::copy(&mut (&mut r).take(skip), &mut std::io::sink()).context("cannot read the data")?;
    if got < skip {
        bail!("file is truncated: the data ends within HeaderSize {skip}");
    }
    if h.compressed {
        return read_payload(flate2::read::ZlibDecoder::new(r), bytes, h.ty.bytes(), false, Payload::Unchecked);
    }
    if let Some(a) = avail {
        if a < skip + bytes {
            bail!(
                "file is truncated: the header promises {bytes} bytes of voxel data, the file holds {}",
                a - skip.min(a)
            );
        }
    }
    read_payload(r, bytes, h.ty.bytes(), false, Payload::of(avail))
}
