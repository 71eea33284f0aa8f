//! NRRD volumes (`.nrrd` with the data attached, `.nhdr` with a detached
//! data file) and 3D Slicer segmentations (`.seg.nrrd`).
//!
//! Encodings `raw` and `gzip`, either byte order, every integer type and
//! float/double. `space`, `space directions` (else `spacings`) give the
//! voxel-to-world transform, which [`super::orient`] turns into LPS+ order;
//! without `space` the axes are taken as LPS (as ITK does), and so are the
//! `3D-right-handed` and `scanner-xyz` spaces. A 4D volume
//! whose extra axis is a list (`kinds`, or a `none` space direction) holds
//! layers of labels: each (layer, label value) pair becomes one object, and
//! the `SegmentN_*` keys of a Slicer segmentation name and colour them.
//! Hand-written: the header is a short line-based text format, and the
//! NRRD crates there are do not cover detached data or these checks.

use super::colors::LabelEntry;
use super::orient::{self, reorient, Element};
use super::{read_payload, Payload, Raw};
use crate::volume::{Dims, ReadLimits, Samples, Volume, VolumeMeta};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

const MAX_LINE: u64 = 1 << 20;
const MAX_HEADER: u64 = 16 << 20;
/// Most layers a segmentation may have.
const MAX_LAYERS: i64 = 256;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Raw,
    Gzip,
}

/// The parsed header.
#[derive(Clone, Debug)]
pub struct Header {
    pub sizes: Vec<i64>,
    pub ty: Element,
    pub encoding: Encoding,
    pub big_endian: bool,
    /// Sign of each world axis in RAS+ terms (LPS: -1 -1 1).
    pub space_to_ras: [f64; 3],
    /// Per axis: `Some(vector)` or `None` for a `none` entry.
    pub directions: Option<Vec<Option<[f64; 3]>>>,
    /// The first voxel's centre (`space origin`), in the header's space.
    pub origin: Option<[f64; 3]>,
    pub spacings: Option<Vec<f64>>,
    pub kinds: Option<Vec<String>>,
    pub data_file: Option<String>,
    pub line_skip: u64,
    pub byte_skip: i64,
    /// `key:=value` pairs.
    pub keyvals: BTreeMap<String, String>,
    /// Bytes up to and including the blank line that ends the header.
    pub len: u64,
}

/// Reads one header line (without its `\n` or `\r\n`) and the bytes it
/// took; `None` at the end.
fn read_line<R: BufRead>(r: &mut R) -> Result<Option<(String, u64)>> {
    let mut buf = Vec::new();
    r.take(MAX_LINE).read_until(b'\n', &mut buf).context("cannot read the NRRD header")?;
    if buf.is_empty() {
        return Ok(None);
    }
    if buf.last() != Some(&b'\n') && buf.len() as u64 >= MAX_LINE {
        bail!("bad NRRD header: a line is longer than {MAX_LINE} bytes");
    }
    let len = buf.len() as u64;
    let mut s = String::from_utf8(buf).map_err(|_| anyhow::anyhow!("bad NRRD header: a line is not text"))?;
    s.truncate(s.trim_end_matches(['\n', '\r']).len());
    Ok(Some((s, len)))
}

fn element(name: &str) -> Result<Element> {
    Ok(match name {
        "signed char" | "int8" | "int8_t" => Element::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => Element::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => Element::I16,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => Element::U16,
        "int" | "signed int" | "int32" | "int32_t" => Element::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => Element::U32,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t" => Element::I64,
        "ulonglong" | "unsigned long long" | "unsigned long long int" | "uint64" | "uint64_t" => Element::U64,
        "float" => Element::F32,
        "double" => Element::F64,
        other => bail!("unsupported NRRD type {other:?} (integer types, float or double)"),
    })
}

fn number<T: std::str::FromStr>(field: &str, v: &str) -> Result<T> {
    v.trim().parse().map_err(|_| anyhow::anyhow!("bad NRRD header: {field} {v:?} is not a number"))
}

/// Parses `(x,y,z)` vectors and `none` entries.
fn vectors(field: &str, v: &str) -> Result<Vec<Option<[f64; 3]>>> {
    let bad = || anyhow::anyhow!("bad NRRD header: {field} {v:?} should be (x,y,z) vectors or none");
    let mut out = Vec::new();
    let mut rest = v.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
            continue;
        }
        let r = rest.strip_prefix('(').ok_or_else(bad)?;
        let end = r.find(')').ok_or_else(bad)?;
        let parts: Vec<&str> = r[..end].split(',').collect();
        if parts.len() != 3 {
            return Err(bad());
        }
        let mut c = [0f64; 3];
        for (k, p) in parts.iter().enumerate() {
            c[k] = p.trim().parse().map_err(|_| bad())?;
            if !c[k].is_finite() {
                return Err(bad());
            }
        }
        out.push(Some(c));
        rest = r[end + 1..].trim_start();
    }
    Ok(out)
}

/// Parses and validates the header, leaving `r` at the first data byte.
pub fn read_header<R: BufRead>(r: &mut R, limits: &ReadLimits) -> Result<Header> {
    let (magic, mut len) = read_line(r)?.unwrap_or_default();
    if !(magic.starts_with("NRRD") && magic.len() == 8 && magic[4..].bytes().all(|b| b.is_ascii_digit())) {
        bail!("not a NRRD file: it does not start with \"NRRD000N\"");
    }
    let mut fields: BTreeMap<String, String> = BTreeMap::new();
    let mut keyvals = BTreeMap::new();
    while let Some((line, n)) = read_line(r)? {
        len += n;
        if len > MAX_HEADER {
            bail!("bad NRRD header: longer than {MAX_HEADER} bytes");
        }
        if line.is_empty() {
            break;
        }
        if line.starts_with('#') {
            continue;
        }
        if let Some((k, v)) = line.split_once(":=") {
            keyvals.insert(k.to_string(), v.to_string());
        } else if let Some((k, v)) = line.split_once(": ") {
            let key = k.trim().to_lowercase();
            if fields.insert(key.clone(), v.trim().to_string()).is_some() {
                bail!("bad NRRD header: the field {key:?} appears twice");
            }
        } else {
            bail!("bad NRRD header: {:?} is neither a field nor a key:=value pair", truncate(&line));
        }
    }
    let get = |names: &[&str]| names.iter().find_map(|n| fields.get(*n)).map(|s| s.as_str());
    let dimension: i64 = number("dimension", get(&["dimension"]).context("bad NRRD header: no dimension field")?)?;
    if dimension >= 5 {
        bail!("{dimension}D NRRD volumes are not supported (3D, or 4D with a list of layers)");
    }
    if dimension < 3 {
        bail!("only 3D NRRD volumes are supported: dimension is {dimension}");
    }
    let dimension = dimension as usize;
    let sizes: Vec<i64> = get(&["sizes"])
        .context("bad NRRD header: no sizes field")?
        .split_whitespace()
        .map(|s| number("sizes", s))
        .collect::<Result<_>>()?;
    if sizes.len() != dimension {
        bail!("bad NRRD header: {} sizes for dimension {dimension}", sizes.len());
    }
    let ty = element(get(&["type"]).context("bad NRRD header: no type field")?)?;
    let encoding = match get(&["encoding"]).context("bad NRRD header: no encoding field")? {
        "raw" => Encoding::Raw,
        "gzip" | "gz" => Encoding::Gzip,
        other => bail!("unsupported NRRD encoding {other:?} (raw or gzip)"),
    };
    let big_endian = match get(&["endian"]) {
        Some("little") => false,
        Some("big") => true,
        None if ty.bytes() == 1 => false,
        None => bail!("bad NRRD header: no endian field for multi-byte data"),
        Some(other) => bail!("bad NRRD header: endian {other:?} (little or big)"),
    };
    let space_to_ras = match get(&["space"]) {
        None => [-1.0, -1.0, 1.0],
        Some(s) => match s.to_lowercase().as_str() {
            "left-posterior-superior" | "lps" | "3d-right-handed" | "scanner-xyz" => [-1.0, -1.0, 1.0],
            "right-anterior-superior" | "ras" => [1.0, 1.0, 1.0],
            "left-anterior-superior" | "las" => [-1.0, 1.0, 1.0],
            _ => bail!("unsupported NRRD space {s:?} (left-posterior-superior, right-anterior-superior or left-anterior-superior)"),
        },
    };
    if let Some(d) = get(&["space dimension"]) {
        if number::<i64>("space dimension", d)? != 3 {
            bail!("unsupported NRRD space dimension {d} (3)");
        }
    }
    let directions = match get(&["space directions"]) {
        Some(v) => {
            let d = vectors("space directions", v)?;
            if d.len() != dimension {
                bail!("bad NRRD header: {} space directions for dimension {dimension}", d.len());
            }
            Some(d)
        }
        None => None,
    };
    let origin = match get(&["space origin"]) {
        // `none` gives no origin, as for a space direction.
        Some(v) => match vectors("space origin", v)?.as_slice() {
            [o] => *o,
            _ => bail!("bad NRRD header: space origin {v:?} should be one (x,y,z) vector"),
        },
        None => None,
    };
    let spacings = match get(&["spacings"]) {
        Some(v) => {
            let s: Vec<f64> = v
                .split_whitespace()
                .map(|t| if t.eq_ignore_ascii_case("nan") { Ok(f64::NAN) } else { number("spacings", t) })
                .collect::<Result<_>>()?;
            if s.len() != dimension {
                bail!("bad NRRD header: {} spacings for dimension {dimension}", s.len());
            }
            Some(s)
        }
        None => None,
    };
    let kinds = match get(&["kinds"]) {
        Some(v) => {
            let k: Vec<String> = v.split_whitespace().map(|s| s.to_lowercase()).collect();
            if k.len() != dimension {
                bail!("bad NRRD header: {} kinds for dimension {dimension}", k.len());
            }
            Some(k)
        }
        None => None,
    };
    let data_file = get(&["data file", "datafile"]).map(str::to_string);
    let line_skip = match get(&["line skip", "lineskip"]) {
        Some(v) => number::<u64>("line skip", v)?,
        None => 0,
    };
    let byte_skip = match get(&["byte skip", "byteskip"]) {
        Some(v) => number::<i64>("byte skip", v)?,
        None => 0,
    };
    if byte_skip < -1 || (byte_skip == -1 && encoding != Encoding::Raw) {
        bail!("bad NRRD header: byte skip {byte_skip} (-1 is only allowed with raw encoding)");
    }
    let h = Header {
        sizes,
        ty,
        encoding,
        big_endian,
        space_to_ras,
        directions,
        origin,
        spacings,
        kinds,
        data_file,
        line_skip,
        byte_skip,
        keyvals,
        len,
    };
    let (_, layers) = h.layout()?;
    let spatial = h.spatial_sides()?;
    Dims::checked(spatial, ty.bytes() * layers as u64, limits)?;
    Ok(h)
}

fn truncate(s: &str) -> String {
    s.chars().take(60).collect()
}

impl Header {
    /// The layer axis of a 4D volume (if any) and the number of layers.
    fn layout(&self) -> Result<(Option<usize>, i64)> {
        if self.sizes.len() == 3 {
            if let Some(i) = self.directions.as_ref().and_then(|d| d.iter().position(|v| v.is_none())) {
                bail!("NRRD axis {i} has no space direction: only 3D volumes and 4D layered volumes are supported");
            }
            return Ok((None, 1));
        }
        let non_spatial = |i: usize| {
            self.kinds.as_ref().is_some_and(|k| !matches!(k[i].as_str(), "domain" | "space"))
                || self.directions.as_ref().is_some_and(|d| d[i].is_none())
        };
        let candidates: Vec<usize> = (0..4).filter(|&i| non_spatial(i)).collect();
        let axis = match candidates.as_slice() {
            [a] => *a,
            [] if self.kinds.is_none() && self.directions.is_none() => 3,
            _ => bail!(
                "a 4D NRRD needs exactly one non-spatial axis (the list of layers); this one has {}",
                candidates.len()
            ),
        };
        let n = self.sizes[axis];
        if !(1..=MAX_LAYERS).contains(&n) {
            bail!("a 4D NRRD with {n} layers is not supported (1..={MAX_LAYERS})");
        }
        Ok((Some(axis), n))
    }

    fn spatial_axes(&self) -> Result<Vec<usize>> {
        let (layer, _) = self.layout()?;
        Ok((0..self.sizes.len()).filter(|&i| Some(i) != layer).collect())
    }

    fn spatial_sides(&self) -> Result<[i64; 3]> {
        let a = self.spatial_axes()?;
        Ok([self.sizes[a[0]], self.sizes[a[1]], self.sizes[a[2]]])
    }

    /// Voxel (i, j, k) of the spatial axes to RAS+ mm.
    fn affine_ras(&self) -> Result<[[f64; 4]; 3]> {
        let axes = self.spatial_axes()?;
        let mut m = [[0f64; 4]; 3];
        for (c, &a) in axes.iter().enumerate() {
            let v = match &self.directions {
                Some(d) => d[a].context("bad NRRD header: a spatial axis has no space direction")?,
                None => {
                    let s = self.spacings.as_ref().map(|s| s[a]).filter(|s| s.is_finite()).unwrap_or(1.0);
                    let mut v = [0.0; 3];
                    v[c] = s;
                    v
                }
            };
            for r in 0..3 {
                m[r][c] = v[r] * self.space_to_ras[r];
            }
        }
        for r in 0..3 {
            m[r][3] = self.origin.map_or(0.0, |o| o[r]) * self.space_to_ras[r];
        }
        Ok(m)
    }
}

/// Reads a NRRD volume. `file_len` is the size of the header's file when
/// known; `dir` is the folder of the header, for detached data (`None`:
/// detached data cannot be read).
pub fn read<R: BufRead>(mut r: R, file_len: Option<u64>, limits: &ReadLimits, dir: Option<&Path>) -> Result<Volume> {
    let h = read_header(&mut r, limits)?;
    let sides = h.spatial_sides()?;
    let (layer_axis, layers) = h.layout()?;
    let voxels = (sides[0] * sides[1] * sides[2]) as u64;
    let bytes = voxels * layers as u64 * h.ty.bytes();
    let raw = match &h.data_file {
        None => read_data(&mut r, file_len.map(|l| l.saturating_sub(h.len)), bytes, &h)?,
        Some(name) => {
            let path = detached_path(name, dir)?;
            let f = std::fs::File::open(&path)
                .map_err(|e| anyhow::anyhow!("the detached data file {} cannot be opened: {e}", path.display()))?;
            let len = f.metadata().ok().map(|m| m.len());
            read_data(std::io::BufReader::with_capacity(1 << 20, f), len, bytes, &h)
                .with_context(|| format!("data file {}", path.display()))?
        }
    };
    let samples = orient::decode(raw, h.ty, h.big_endian)?;
    let affine = h.affine_ras()?;
    let s3 = sides.map(|s| s as usize);
    let mut meta = VolumeMeta::default();
    let segments = segments(&h.keyvals, layer_axis.is_some())?;
    let samples = match layer_axis {
        Some(axis) if layers > 1 => {
            let (merged, table, warning) = merge_layers(&samples, axis, s3, layers as usize, &segments)?;
            meta.label_table = table;
            meta.label_map = true;
            meta.warnings.extend(warning);
            Samples::U16(merged)
        }
        _ => {
            if !segments.is_empty() {
                meta.label_map = true;
                meta.label_table = segments.iter().map(|s| s.entry(s.value)).collect();
            }
            samples
        }
    };
    let r = reorient(samples, s3, &affine).context("bad NRRD header")?;
    // Placed in the patient where the header gives both the axes and where
    // they start (Slicer's segmentations, cropped to their extent, do).
    meta.origin = (h.origin.is_some() && h.directions.is_some()).then_some(r.first_voxel);
    Ok(Volume::new(r.dims, r.spacing, r.samples).with_meta(meta))
}

fn detached_path(name: &str, dir: Option<&Path>) -> Result<PathBuf> {
    if name == "LIST" || name.split_whitespace().count() > 1 {
        bail!("NRRD data split over several files (data file {:?}) is not supported", truncate(name));
    }
    let Some(dir) = dir else {
        bail!("the data is in a detached file ({name:?}), which cannot be read from memory");
    };
    let p = Path::new(name);
    Ok(if p.is_absolute() { p.to_path_buf() } else { dir.join(p) })
}

/// Reads `bytes` of decoded voxel data from `r`, which holds `avail` bytes
/// when known, after the line and byte skips.
fn read_data<R: BufRead>(mut r: R, avail: Option<u64>, bytes: u64, h: &Header) -> Result<Raw> {
    let mut skipped = 0u64;
    for _ in 0..h.line_skip {
        let mut sink = Vec::new();
        let n = (&mut r).take(MAX_LINE).read_until(b'\n', &mut sink).context("cannot read the data")? as u64;
        if n == 0 {
            bail!("file is truncated: the data ends within the line skip");
        }
        skipped += n;
    }
    let avail = avail.map(|a| a.saturating_sub(skipped));
    match h.encoding {
        Encoding::Raw => {
            let skip = if h.byte_skip == -1 {
                let a = avail.context("byte skip -1 needs the file's size")?;
                if a < bytes {
                    bail!("file is truncated: the header promises {bytes} bytes of voxel data, the file holds {a}");
                }
                a - bytes
            } else {
                h.byte_skip as u64
            };
            if let Some(a) = avail {
                if a < skip + bytes {
                    bail!("file is truncated: the header promises {bytes} bytes of voxel data after {skip} skipped, the file holds {a}");
                }
            }
            skip_bytes(&mut r, skip)?;
            read_payload(&mut r, bytes, h.ty.bytes(), false, Payload::of(avail))
        }
        Encoding::Gzip => {
            let mut z = flate2::read::MultiGzDecoder::new(r);
            skip_bytes(&mut z, h.byte_skip as u64)?;
            read_payload(z, bytes, h.ty.bytes(), false, Payload::Unchecked)
        }
    }
}

fn skip_bytes<R: Read>(r: &mut R, n: u64) -> Result<()> {
    let got = std::io::copy(&mut r.take(n), &mut std::io::sink()).context("cannot read the data")?;
    if got < n {
        bail!("file is truncated: the data ends within the byte skip of {n}");
    }
    Ok(())
}

/// One segment of a Slicer segmentation.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub index: u32,
    pub id: Option<String>,
    pub name: Option<String>,
    pub color: Option<[u8; 3]>,
    pub value: u32,
    pub layer: u32,
}

impl Segment {
    fn entry(&self, label: u32) -> LabelEntry {
        LabelEntry {
            label,
            name: self.name.clone().or_else(|| self.id.clone()),
            color: self.color,
            visible: true,
            opacity: None,
        }
    }
}

/// The `SegmentN_*` keys. Without `LabelValue` a segment is value N + 1 in
/// a 3D file and value 1 on layer N in a layered one (older Slicer files).
pub fn segments(keyvals: &BTreeMap<String, String>, layered: bool) -> Result<Vec<Segment>> {
    let mut by_index: BTreeMap<u32, BTreeMap<&str, &str>> = BTreeMap::new();
    for (k, v) in keyvals {
        let Some(rest) = k.strip_prefix("Segment") else { continue };
        let Some((n, field)) = rest.split_once('_') else { continue };
        let Ok(n) = n.parse::<u32>() else { continue };
        if n > u16::MAX as u32 {
            bail!("bad segmentation: segment index {n} is over 65535");
        }
        by_index.entry(n).or_default().insert(field, v.as_str());
    }
    let mut out = Vec::new();
    for (n, f) in by_index {
        if !f.contains_key("ID") && !f.contains_key("Name") && !f.contains_key("LabelValue") {
            continue;
        }
        let int = |field: &str, default: u32| -> Result<u32> {
            match f.get(field) {
                None => Ok(default),
                Some(v) => match v.trim().parse::<u32>() {
                    Ok(x) if x <= u16::MAX as u32 => Ok(x),
                    _ => bail!("bad segmentation: Segment{n}_{field} {:?} is not an integer in 0..65535", truncate(v)),
                },
            }
        };
        let value = int("LabelValue", if layered { 1 } else { n + 1 })?;
        let layer = int("Layer", if layered { n } else { 0 })?;
        let color = match f.get("Color") {
            None => None,
            Some(v) => {
                let c: Vec<f64> = v.split_whitespace().filter_map(|t| t.parse().ok()).collect();
                if c.len() != 3 || c.iter().any(|x| !(0.0..=1.0).contains(x)) {
                    bail!("bad segmentation: Segment{n}_Color {:?} should be three numbers in 0..1", truncate(v));
                }
                Some([0, 1, 2].map(|i| (c[i] * 255.0).round() as u8))
            }
        };
        let text = |field: &str| f.get(field).map(|s| s.trim().to_string()).filter(|s| !s.is_empty());
        out.push(Segment { index: n, id: text("ID"), name: text("Name"), color, value, layer });
    }
    Ok(out)
}

/// Merges the layers of a 4D label volume (file order, layer axis `axis`)
/// into one label map over the spatial axes: one new label per (layer,
/// value) pair, numbered in that order, the first layer winning where
/// layers overlap. Returns the map, its label table and a warning when
/// layers overlap.
fn merge_layers(
    samples: &Samples,
    axis: usize,
    sides: [usize; 3],
    layers: usize,
    segments: &[Segment],
) -> Result<(Vec<u16>, Vec<LabelEntry>, Option<String>)> {
    let voxels = sides[0] * sides[1] * sides[2];
    // Index of (voxel v, layer l): the layer axis has stride `ls`, and the
    // spatial index splits around it.
    let mut full = [0usize; 4];
    let mut k = 0;
    for (i, f) in full.iter_mut().enumerate() {
        *f = if i == axis {
            layers
        } else {
            k += 1;
            sides[k - 1]
        };
    }
    let ls: usize = full[..axis].iter().product();
    let index = |v: usize, l: usize| {
        let low = v % ls;
        let high = v / ls;
        low + ls * (l + layers * high)
    };
    let value = |i: usize| -> Result<u16> {
        let x = samples.get_f32(i);
        if !(x.fract() == 0.0 && (0.0..=65535.0).contains(&x)) {
            bail!("a layered NRRD must hold labels (integers in 0..65535); it holds {x}");
        }
        Ok(x as u16)
    };
    // The (layer, value) pairs present, and those the segments name, get
    // new labels in (layer, value) order.
    let mut new_label: Vec<Vec<u16>> = Vec::with_capacity(layers);
    let mut present = vec![false; 65536];
    let mut next = 0u32;
    for l in 0..layers {
        present.fill(false);
        for v in 0..voxels {
            present[value(index(v, l))? as usize] = true;
        }
        for s in segments.iter().filter(|s| s.layer as usize == l) {
            present[s.value as usize] = true;
        }
        present[0] = false;
        let mut map = vec![0u16; 65536];
        for (val, _) in present.iter().enumerate().filter(|(_, &p)| p) {
            next += 1;
            if next > u16::MAX as u32 {
                bail!("a layered NRRD with more than 65535 (layer, label) pairs is not supported");
            }
            map[val] = next as u16;
        }
        new_label.push(map);
    }
    let mut out = vec![0u16; voxels];
    let mut overlaps = 0u64;
    for (v, o) in out.iter_mut().enumerate() {
        for l in 0..layers {
            let x = value(index(v, l))?;
            if x != 0 {
                if *o == 0 {
                    *o = new_label[l][x as usize];
                } else {
                    overlaps += 1;
                }
            }
        }
    }
    let mut table = Vec::new();
    for s in segments {
        if (s.layer as usize) < layers && s.value > 0 {
            table.push(s.entry(new_label[s.layer as usize][s.value as usize] as u32));
        }
    }
    let warning = (overlaps > 0).then(|| {
        format!("segments on different layers overlap in {overlaps} voxels; the first layer's segment is drawn there")
    });
    Ok((out, table, warning))
}
