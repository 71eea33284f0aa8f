//! File formats: volume readers (`.scn`, NIfTI-1/2 `.nii`, NRRD `.nrrd` /
//! `.nhdr` and Slicer `.seg.nrrd`, FreeSurfer `.mgh` / `.mgz`, MetaImage
//! `.mha` / `.mhd`, gzip-compressed where the format allows), colour tables,
//! and PNG output. Readers validate every header field against
//! [`ReadLimits`] and the file's real size before allocating voxel memory.

pub mod colors;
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
use std::io::Read;
use std::path::Path;

/// The volume formats surfcast reads, chosen by file name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Scn {
        gzip: bool,
    },
    /// NIfTI-1 or NIfTI-2.
    Nifti {
        gzip: bool,
    },
    /// `.nrrd` (`.seg.nrrd` too) and `.nhdr`; compression is the header's.
    Nrrd,
    /// `.mgh`, and `.mgz` (gzip).
    Mgh {
        gzip: bool,
    },
    /// `.mha` and `.mhd`; compression is the header's.
    MetaImage,
}

/// The extensions [`Format::from_path`] knows, for messages.
pub const EXTENSIONS: &str = ".scn, .scn.gz, .nii, .nii.gz, .nrrd, .seg.nrrd, .nhdr, .mgh, .mgz, .mgh.gz, .mha, .mhd";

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
        } else if ends(".nrrd") || ends(".nhdr") {
            Format::Nrrd
        } else if ends(".mgh") {
            Format::Mgh { gzip: false }
        } else if ends(".mgz") || ends(".mgh.gz") {
            Format::Mgh { gzip: true }
        } else if ends(".mha") || ends(".mhd") {
            Format::MetaImage
        } else {
            bail!("unknown volume format (expected {EXTENSIONS})")
        })
    }
}

/// Reads a volume, choosing the reader by extension. Errors name the file;
/// the reader's warnings go to stderr, once each, naming the file.
pub fn read_volume(path: &Path, limits: &ReadLimits) -> Result<Volume> {
    read_volume_with_progress(path, limits, &crate::progress::Silent)
}

/// [`read_volume`], reporting the file's bytes read (compressed bytes for
/// gzip) as the stage "reading". A detached data file (`.nhdr`, `.mhd`)
/// is read after the header's stage ends.
pub fn read_volume_with_progress(path: &Path, limits: &ReadLimits, progress: &dyn Progress) -> Result<Volume> {
    let run = || -> Result<Volume> {
        let format = Format::from_path(path)?;
        let file = std::fs::File::open(path).context("cannot open")?;
        let file_len = file.metadata().context("cannot stat")?.len();
        progress.start("reading", file_len);
        let reader = std::io::BufReader::with_capacity(1 << 20, CountingReader::new(file, progress));
        let dir = path.parent().map(|p| if p.as_os_str().is_empty() { Path::new(".") } else { p });
        match format {
            Format::Scn { gzip: false } => scn::read(reader, Some(file_len), limits),
            Format::Scn { gzip: true } => scn::read(gz(reader), None, limits),
            Format::Nifti { gzip: false } => nifti::read(reader, Some(file_len), limits),
            Format::Nifti { gzip: true } => nifti::read(gz(reader), None, limits),
            Format::Nrrd => nrrd::read(reader, Some(file_len), limits, dir),
            Format::Mgh { gzip: false } => mgh::read(reader, Some(file_len), limits),
            Format::Mgh { gzip: true } => mgh::read(gz(reader), None, limits),
            Format::MetaImage => metaimage::read(reader, Some(file_len), limits, dir),
        }
    };
    let vol = run();
    progress.finish();
    let vol = vol.with_context(|| format!("{}", path.display()))?;
    for w in &vol.meta.warnings {
        eprintln!("surfcast: warning: {}: {w}", path.display());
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

/// Reads exactly `expected` bytes (see [`Payload`] for how the buffer is
/// made). Fails on a short stream and, when `exact`, on trailing data.
pub(crate) fn read_payload<R: Read>(mut r: R, expected: u64, exact: bool, payload: Payload) -> Result<Vec<u8>> {
    let truncated = |got: u64| {
        anyhow::anyhow!("file is truncated: the header promises {expected} bytes of voxel data, only {got} are there")
    };
    let data = match payload {
        Payload::Checked => {
            let len = usize::try_from(expected).map_err(|_| truncated(0))?;
            // Zeroed by the system as first written: its pages are
            // touched first on every core (a fresh page costs a fault,
            // which the read would take on one core).
            let mut data = vec![0u8; len];
            data.par_chunks_mut(1 << 20).for_each(|chunk| chunk.iter_mut().step_by(4096).for_each(|b| *b = 0));
            let mut got = 0;
            while got < len {
                match r.read(&mut data[got..]) {
                    Ok(0) => return Err(truncated(got as u64)),
                    Ok(n) => got += n,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(anyhow::Error::new(e).context("cannot read voxel data")),
                }
            }
            data
        }
        Payload::Unchecked => {
            let mut data = Vec::new();
            let got = (&mut r)
                .take(expected)
                .read_to_end(&mut data)
                .context("cannot read voxel data (corrupt or truncated compressed stream?)")?
                as u64;
            if got < expected {
                return Err(truncated(got));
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
