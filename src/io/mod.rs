//! File formats: volume readers (`.scn`, `.nii`, gzip-compressed or not),
//! colour tables, and PNG output. Readers validate every header field against
//! [`ReadLimits`] and the file's real size before allocating voxel memory.

pub mod colors;
pub mod nifti;
pub mod png;
pub mod scn;

use crate::volume::{ReadLimits, Volume};
use anyhow::{bail, Context, Result};
use std::io::Read;
use std::path::Path;

/// The volume formats surfcast reads, chosen by file name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Scn { gzip: bool },
    Nifti { gzip: bool },
}

impl Format {
    pub fn from_path(path: &Path) -> Result<Format> {
        let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
        Ok(if name.ends_with(".scn") {
            Format::Scn { gzip: false }
        } else if name.ends_with(".scn.gz") {
            Format::Scn { gzip: true }
        } else if name.ends_with(".nii") {
            Format::Nifti { gzip: false }
        } else if name.ends_with(".nii.gz") {
            Format::Nifti { gzip: true }
        } else {
            bail!("unknown volume format (expected .scn, .scn.gz, .nii or .nii.gz)")
        })
    }
}

/// Reads a volume, choosing the reader by extension. Errors name the file.
pub fn read_volume(path: &Path, limits: &ReadLimits) -> Result<Volume> {
    let run = || -> Result<Volume> {
        let format = Format::from_path(path)?;
        let file = std::fs::File::open(path).context("cannot open")?;
        let file_len = file.metadata().context("cannot stat")?.len();
        let reader = std::io::BufReader::with_capacity(1 << 20, file);
        match format {
            Format::Scn { gzip: false } => scn::read(reader, Some(file_len), limits),
            Format::Scn { gzip: true } => scn::read(gz(reader), None, limits),
            Format::Nifti { gzip: false } => nifti::read(reader, Some(file_len), limits),
            Format::Nifti { gzip: true } => nifti::read(gz(reader), None, limits),
        }
    };
    run().with_context(|| format!("{}", path.display()))
}

/// Reads a volume from bytes in memory (used by tests and the fuzz targets).
pub fn read_volume_bytes(bytes: &[u8], format: Format, limits: &ReadLimits) -> Result<Volume> {
    let len = Some(bytes.len() as u64);
    match format {
        Format::Scn { gzip: false } => scn::read(bytes, len, limits),
        Format::Scn { gzip: true } => scn::read(gz(bytes), None, limits),
        Format::Nifti { gzip: false } => nifti::read(bytes, len, limits),
        Format::Nifti { gzip: true } => nifti::read(gz(bytes), None, limits),
    }
}

fn gz<R: Read>(r: R) -> std::io::BufReader<flate2::read::MultiGzDecoder<R>> {
    std::io::BufReader::with_capacity(1 << 20, flate2::read::MultiGzDecoder::new(r))
}

/// Reads exactly `expected` bytes, growing the buffer as data arrives, so a
/// header that lies about the size of a compressed stream cannot make us
/// allocate more than the stream really holds. Fails on a short stream and,
/// when `exact`, on trailing data.
pub(crate) fn read_payload<R: Read>(mut r: R, expected: u64, exact: bool) -> Result<Vec<u8>> {
    let mut data = Vec::new();
    let got = (&mut r)
        .take(expected)
        .read_to_end(&mut data)
        .context("cannot read voxel data (corrupt or truncated compressed stream?)")? as u64;
    if got < expected {
        bail!("file is truncated: the header promises {expected} bytes of voxel data, only {got} are there");
    }
    if exact {
        let mut probe = [0u8; 1];
        if r.read(&mut probe).unwrap_or(0) > 0 {
            bail!("file holds more voxel data than the header's {expected} bytes (wrong dimensions in the header?)");
        }
    }
    Ok(data)
}
