//! File formats: volume readers (`.scn`, NIfTI-1/2 `.nii` and `.hdr` /
//! `.img` pairs (Analyze 7.5 too), NRRD `.nrrd` /
//! `.nhdr` and Slicer `.seg.nrrd`, FreeSurfer `.mgh` / `.mgz`, MetaImage
//! `.mha` / `.mhd`, gzip-compressed where the format allows, DICOM series),
//! colour tables,
//! and PNG output. Readers validate every header field against
//! [`ReadLimits`] and the file's real size before allocating voxel memory.

pub mod colors;
pub mod dicom;
pub mod label_xml;
pub mod metaimage;
pub mod mgh;
pub mod nifti;
pub mod nrrd;
pub mod orient;
pub mod png;
pub mod scn;

use crate::progress::{CountingReader, Progress};
use crate::volume::{ReadLimits, Volume};
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use std::io::{BufRead, Read};
use std::path::Path;

/// The volume formats surfcast reads, chosen by file name (a folder, or a
/// file with DICOM's magic code and no known extension, is DICOM).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Scn {
        gzip: bool,
    },
    /// NIfTI-1 or NIfTI-2.
    Nifti {
        gzip: bool,
    },
    /// A two-file NIfTI-1 or NIfTI-2, or Analyze 7.5: `.hdr` and `.img`
    /// (either gzipped, as its first bytes say). From bytes: the fixed
    /// header, then the image file.
    NiftiPair,
    /// `.nrrd` (`.seg.nrrd` too) and `.nhdr`; compression is the header's.
    Nrrd,
    /// `.mgh`, and `.mgz` (gzip).
    Mgh {
        gzip: bool,
    },
    /// `.mha` and `.mhd`; compression is the header's.
    MetaImage,
    /// A DICOM file (`.dcm`, or any name with DICOM's magic code): from
    /// disk, its series (or a folder's); from bytes, that one slice.
    Dicom,
}

/// The extensions [`Format::from_path`] knows, for messages.
pub const EXTENSIONS: &str =
    ".scn, .scn.gz, .nii, .nii.gz, .hdr/.img, .nrrd, .seg.nrrd, .nhdr, .mgh, .mgz, .mgh.gz, .mha, .mhd, .dcm, or a DICOM folder";

impl Format {
    pub fn from_path(path: &Path) -> Result<Format> {
        let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
        let ends = |e: &str| name.ends_with(e);
        Ok(if ends(".scn") {
            Format::Scn { gzip: false }
        } else if ends(".scn.gz") {
            Format::Scn { gzip: true }
        } else if ends(".nii") {
            Format::Nifti { gzip: false }
        } else if ends(".nii.gz") {
            Format::Nifti { gzip: true }
        } else if ends(".hdr") || ends(".img") || ends(".hdr.gz") || ends(".img.gz") {
            // Some scanners' DICOM files are named .img.
            if path.is_file() && dicom::is_dicom_file(path) {
                Format::Dicom
            } else {
                Format::NiftiPair
            }
        } else if ends(".nrrd") || ends(".nhdr") {
            Format::Nrrd
        } else if ends(".mgh") {
            Format::Mgh { gzip: false }
        } else if ends(".mgz") || ends(".mgh.gz") {
            Format::Mgh { gzip: true }
        } else if ends(".mha") || ends(".mhd") {
            Format::MetaImage
        } else if ends(".dcm") || path.is_dir() || dicom::is_dicom_file(path) {
            Format::Dicom
        } else {
            bail!("unknown volume format (expected {EXTENSIONS})")
        })
    }

    /// The format with its compression as the file's first bytes say
    /// (`gzipped`: they are gzip's magic), where the format may be either;
    /// and whether that differs from the name. Files are often renamed
    /// (`.nii` left on a gzipped file, or `.gz` on a plain one), and the
    /// bytes, not the name, decide what decodes them.
    fn as_stored(self, gzipped: bool) -> (Format, bool) {
        let (format, named_gzip) = match self {
            Format::Scn { gzip } => (Format::Scn { gzip: gzipped }, gzip),
            Format::Nifti { gzip } => (Format::Nifti { gzip: gzipped }, gzip),
            Format::Mgh { gzip } => (Format::Mgh { gzip: gzipped }, gzip),
            other => return (other, false),
        };
        (format, named_gzip != gzipped)
    }
}

/// gzip's first two bytes.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// Whether the stream starts with gzip's magic (looked at, not consumed).
fn starts_gzipped(r: &mut impl BufRead) -> std::io::Result<bool> {
    Ok(r.fill_buf()?.starts_with(&GZIP_MAGIC))
}

/// Reads a volume, choosing the reader by extension and gzip by the first
/// bytes (a renamed file is read as stored, with a warning). Errors name
/// the file; the reader's warnings go to stderr, once each, naming the file.
pub fn read_volume(path: &Path, limits: &ReadLimits) -> Result<Volume> {
    read_volume_with_progress(path, limits, &crate::progress::Silent)
}

/// [`read_volume`], reporting the file's bytes read (compressed bytes for
/// gzip) as the stage "reading". A detached data file (`.nhdr`, `.mhd`)
/// is read after the header's stage ends.
pub fn read_volume_with_progress(path: &Path, limits: &ReadLimits, progress: &dyn Progress) -> Result<Volume> {
    let run = || -> Result<Volume> {
        let format = Format::from_path(path)?;
        if format == Format::Dicom {
            return dicom::read_series(path, limits, progress);
        }
        if format == Format::NiftiPair {
            return read_pair_files(path, limits, progress);
        }
        let file = std::fs::File::open(path).context("cannot open")?;
        let file_len = file.metadata().context("cannot stat")?.len();
        progress.start("reading", file_len);
        let mut reader = std::io::BufReader::with_capacity(1 << 20, CountingReader::new(file, progress));
        let dir = path.parent().map(|p| if p.as_os_str().is_empty() { Path::new(".") } else { p });
        let gzipped = starts_gzipped(&mut reader).context("cannot read")?;
        let (format, renamed) = format.as_stored(gzipped);
        let read = match format {
            Format::Scn { gzip: false } => scn::read(reader, Some(file_len), limits),
            Format::Scn { gzip: true } => scn::read(gz(reader), None, limits),
            Format::Nifti { gzip: false } => nifti::read(reader, Some(file_len), limits),
            Format::Nifti { gzip: true } => nifti::read(gz(reader), None, limits),
            Format::Nrrd => nrrd::read(reader, Some(file_len), limits, dir),
            Format::Mgh { gzip: false } => mgh::read(reader, Some(file_len), limits),
            Format::Mgh { gzip: true } => mgh::read(gz(reader), None, limits),
            Format::MetaImage => metaimage::read(reader, Some(file_len), limits, dir),
            Format::Dicom => unreachable!("read as a series above"),
            Format::NiftiPair => unreachable!("read from its two files above"),
        };
        read.map(|mut vol| {
            if renamed {
                let what =
                    if gzipped { "gzip-compressed, though not named .gz" } else { "not compressed, though named .gz" };
                vol.meta.warnings.push(format!("the file is {what}: read as it is stored"));
            }
            vol
        })
    };
    let vol = run();
    progress.finish();
    let vol = vol.with_context(|| format!("{}", path.display()))?;
    for w in &vol.meta.warnings {
        progress.warn(&format!("{}: {w}", path.display()));
    }
    Ok(vol)
}

/// Reads a volume from bytes in memory (used by tests and the fuzz
/// targets). Detached data files cannot be read this way.
pub fn read_volume_bytes(bytes: &[u8], format: Format, limits: &ReadLimits) -> Result<Volume> {
    let len = Some(bytes.len() as u64);
    match format {
        Format::Scn { gzip: false } => scn::read(bytes, len, limits),
        Format::Scn { gzip: true } => scn::read(gz(bytes), None, limits),
        Format::Nifti { gzip: false } => nifti::read(bytes, len, limits),
        Format::Nifti { gzip: true } => nifti::read(gz(bytes), None, limits),
        Format::Nrrd => nrrd::read(bytes, len, limits, None),
        Format::Mgh { gzip: false } => mgh::read(bytes, len, limits),
        Format::Mgh { gzip: true } => mgh::read(gz(bytes), None, limits),
        Format::MetaImage => metaimage::read(bytes, len, limits, None),
        Format::Dicom => dicom::read_file_bytes(bytes, limits),
        Format::NiftiPair => {
            let header_len = if bytes.starts_with(&540i32.to_le_bytes()) || bytes.starts_with(&540i32.to_be_bytes()) {
                540
            } else {
                348
            };
            let (header, image) = bytes.split_at(header_len.min(bytes.len()));
            nifti::read_pair_header(header, limits)?.read_image(image, "(bytes)", Some(image.len() as u64))
        }
    }
}

/// A `.hdr`/`.img` pair, from either file's path: each file is gzipped or
/// not as its first bytes say; the progress is the image file's bytes.
fn read_pair_files(path: &Path, limits: &ReadLimits, progress: &dyn Progress) -> Result<Volume> {
    // A mistyped name is that, before it is a pair without a partner.
    std::fs::metadata(path).context("cannot open")?;
    let (header_path, image_path) = nifti::pair_files(path)?;
    let cannot = |what: &str, p: &Path| format!("cannot {what} {}", p.display());
    let header_file = std::fs::File::open(&header_path).with_context(|| cannot("open", &header_path))?;
    let mut header = std::io::BufReader::new(header_file);
    let header_gz = starts_gzipped(&mut header).with_context(|| cannot("read", &header_path))?;
    let header =
        if header_gz { nifti::read_pair_header(gz(header), limits) } else { nifti::read_pair_header(header, limits) };
    // Named when the image file was the one given.
    let header = match header {
        Err(e) if header_path != path => Err(e.context(format!("header file {}", header_path.display()))),
        other => other,
    }?;
    let image_file = std::fs::File::open(&image_path).with_context(|| cannot("open", &image_path))?;
    let image_len = image_file.metadata().with_context(|| cannot("stat", &image_path))?.len();
    progress.start("reading", image_len);
    let mut image = std::io::BufReader::with_capacity(1 << 20, CountingReader::new(image_file, progress));
    let image_gz = starts_gzipped(&mut image).with_context(|| cannot("read", &image_path))?;
    let name = image_path.file_name().unwrap_or_default().to_string_lossy().into_owned();
    if image_gz {
        header.read_image(gz(image), &name, None)
    } else {
        header.read_image(image, &name, Some(image_len))
    }
}

fn gz<R: Read>(r: R) -> std::io::BufReader<flate2::read::MultiGzDecoder<R>> {
    std::io::BufReader::with_capacity(1 << 20, flate2::read::MultiGzDecoder::new(r))
}

/// What a reader knows of the stream its voxel data comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Payload {
    /// A file whose length was checked against the header: the data is
    /// there, so its buffer is allocated at once and filled in one pass
    /// (growing it instead copies and zeroes a whole-body volume twice
    /// over, half of reading it).
    Checked,
    /// A compressed stream, or one of unknown length: the buffer grows as
    /// data arrives, so a header that lies about the size cannot make us
    /// allocate more than the stream really holds.
    Unchecked,
}

impl Payload {
    /// `Checked` where the file's length is known (and was checked).
    pub(crate) fn of(len: Option<u64>) -> Self {
        if len.is_some() {
            Payload::Checked
        } else {
            Payload::Unchecked
        }
    }
}

/// Voxel data as read, in storage aligned for its element (1, 2, 4 or 8
/// bytes): samples in the machine's byte order are then taken as they are
/// and others swapped in place (see [`orient::decode`]), rather than
/// decoded into a second buffer, which for a whole-body 16-bit map was a
/// fresh 470 MB and 0.3 s.
pub enum Raw {
    B1(Vec<u8>),
    B2(Vec<u16>),
    B4(Vec<u32>),
    B8(Vec<u64>),
}

impl Raw {
    /// `elements` zeroed elements of `unit` bytes.
    fn zeroed(unit: u64, elements: usize) -> Result<Raw> {
        Ok(match unit {
            1 => Raw::B1(bytemuck::zeroed_vec(elements)),
            2 => Raw::B2(bytemuck::zeroed_vec(elements)),
            4 => Raw::B4(bytemuck::zeroed_vec(elements)),
            8 => Raw::B8(bytemuck::zeroed_vec(elements)),
            _ => bail!("voxel elements of {unit} bytes are not supported"),
        })
    }

    pub fn bytes_mut(&mut self) -> &mut [u8] {
        match self {
            Raw::B1(v) => v,
            Raw::B2(v) => bytemuck::cast_slice_mut(v),
            Raw::B4(v) => bytemuck::cast_slice_mut(v),
            Raw::B8(v) => bytemuck::cast_slice_mut(v),
        }
    }

    /// The bytes an element takes.
    pub fn unit(&self) -> usize {
        match self {
            Raw::B1(_) => 1,
            Raw::B2(_) => 2,
            Raw::B4(_) => 4,
            Raw::B8(_) => 8,
        }
    }

    /// Bytes held.
    pub fn len(&self) -> usize {
        let elements = match self {
            Raw::B1(v) => v.len(),
            Raw::B2(v) => v.len(),
            Raw::B4(v) => v.len(),
            Raw::B8(v) => v.len(),
        };
        self.unit() * elements
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Grows or shrinks to `bytes` (a whole number of elements), zeroed.
    fn resize(&mut self, bytes: usize) {
        match self {
            Raw::B1(v) => v.resize(bytes, 0),
            Raw::B2(v) => v.resize(bytes / 2, 0),
            Raw::B4(v) => v.resize(bytes / 4, 0),
            Raw::B8(v) => v.resize(bytes / 8, 0),
        }
    }
}

/// A file's size as its errors say it: `64 x 64 x 93 voxels`, and `x 5
/// volumes` (or frames: `unit`) where it holds `count` of them.
pub(crate) fn size_said([x, y, z]: [i64; 3], count: u64, unit: &str) -> String {
    match count {
        1 => format!("{x} x {y} x {z} voxels"),
        n => format!("{x} x {y} x {z} voxels x {n} {unit}"),
    }
}

/// Reads exactly `expected` bytes of elements of `unit` bytes (see
/// [`Payload`] for how the buffer is made). Fails on a short stream and,
/// when `exact`, on trailing data.
pub(crate) fn read_payload<R: Read>(mut r: R, expected: u64, unit: u64, exact: bool, payload: Payload) -> Result<Raw> {
    let truncated = |got: u64| {
        anyhow::anyhow!("file is truncated: the header promises {expected} bytes of voxel data, only {got} are there")
    };
    if unit == 0 || !expected.is_multiple_of(unit) {
        bail!("{expected} bytes of voxel data are not a whole number of {unit}-byte elements");
    }
    let len = usize::try_from(expected).map_err(|_| truncated(0))?;
    // Fills `data` from `got` on, to its end or the stream's.
    let mut fill = |data: &mut Raw, mut got: usize| -> Result<usize> {
        let bytes = data.bytes_mut();
        while got < bytes.len() {
            match r.read(&mut bytes[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) if payload == Payload::Checked => {
                    return Err(anyhow::Error::new(e).context("cannot read voxel data"))
                }
                Err(e) => {
                    return Err(anyhow::Error::new(e)
                        .context("cannot read voxel data (corrupt or truncated compressed stream?)"))
                }
            }
        }
        Ok(got)
    };
    let data = match payload {
        Payload::Checked => {
            // Zeroed by the system as first written: its pages are
            // touched first on every core (a fresh page costs a fault,
            // which the read would take on one core).
            let mut data = Raw::zeroed(unit, len / unit as usize)?;
            data.bytes_mut()
                .par_chunks_mut(1 << 20)
                .for_each(|chunk| chunk.iter_mut().step_by(4096).for_each(|b| *b = 0));
            let got = fill(&mut data, 0)?;
            if got < len {
                return Err(truncated(got as u64));
            }
            data
        }
        Payload::Unchecked => {
            // Grown by doubling as data arrives, never past `expected`.
            let mut data = Raw::zeroed(unit, 0)?;
            let mut got = 0;
            loop {
                let room = len.min((2 * data.len()).max(1 << 16)) / unit as usize * unit as usize;
                data.resize(room);
                got = fill(&mut data, got)?;
                if got < data.len() || got == len {
                    break;
                }
            }
            if got < len {
                return Err(truncated(got as u64));
            }
            data
        }
    };
    if exact {
        let mut probe = [0u8; 1];
        if r.read(&mut probe).unwrap_or(0) > 0 {
            bail!("file holds more voxel data than the header's {expected} bytes (wrong dimensions in the header?)");
        }
    }
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::orient::{decode, Element};
    use super::*;
    use crate::volume::Samples;

    /// A stream that hands out at most `step` bytes a read.
    struct Trickle<'a> {
        data: &'a [u8],
        step: usize,
    }

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = buf.len().min(self.step).min(self.data.len());
            buf[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            Ok(n)
        }
    }

    #[test]
    fn payloads_read_whole_in_pieces_and_decode_in_either_byte_order() {
        let values: Vec<i64> = (0..70_000i64).map(|i| (i * 7919) % 65_536 - 32_768).collect();
        for be in [false, true] {
            let enc = |n: usize| -> Vec<u8> {
                values
                    .iter()
                    .flat_map(|&v| {
                        let b = v.to_be_bytes();
                        let mut w = b[8 - n..].to_vec();
                        if !be {
                            w.reverse();
                        }
                        w
                    })
                    .collect()
            };
            for (ty, n) in [(Element::I16, 2), (Element::U16, 2), (Element::I32, 4), (Element::I64, 8)] {
                let bytes = enc(n);
                for payload in [Payload::Checked, Payload::Unchecked] {
                    for step in [3, 1 << 20] {
                        let raw =
                            read_payload(Trickle { data: &bytes, step }, bytes.len() as u64, n as u64, true, payload)
                                .unwrap();
                        assert_eq!(raw.len(), bytes.len());
                        let samples = decode(raw, ty, be).unwrap();
                        let got: Vec<i64> = match samples {
                            Samples::I16(v) => v.iter().map(|&x| x as i64).collect(),
                            Samples::U16(v) => v.iter().map(|&x| x as i16 as i64).collect(),
                            Samples::I32(v) => v.iter().map(|&x| x as i64).collect(),
                            other => panic!("{ty:?} decoded as {other:?}"),
                        };
                        assert!(got == values, "{ty:?}, big-endian {be}, {payload:?}, reads of {step}");
                    }
                    // One element short, and one more than promised.
                    let short = read_payload(&bytes[..bytes.len() - n], bytes.len() as u64, n as u64, false, payload);
                    assert!(short.err().unwrap().to_string().contains("truncated"), "{ty:?} short");
                    let mut long = bytes.clone();
                    long.extend(&bytes[..n]);
                    let long = read_payload(&long[..], bytes.len() as u64, n as u64, true, payload);
                    assert!(long.err().unwrap().to_string().contains("more voxel data"), "{ty:?} long");
                }
            }
        }
        // A length that is not a whole number of elements is refused.
        assert!(read_payload(&[0u8; 6][..], 5, 2, false, Payload::Checked).is_err());
    }
}
