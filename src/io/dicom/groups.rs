//! The functional groups of a multi-frame file (an enhanced CT or MR
//! image, a SEG): what each frame is and where it lies, in the per-frame
//! groups' items, else in the shared groups' one item (PS3.3 C.7.6.16).

use super::{Elements, Tag, NUMBER_OF_FRAMES};
use anyhow::{bail, Result};

const SHARED_GROUPS: Tag = (0x5200, 0x9229);
const PER_FRAME_GROUPS: Tag = (0x5200, 0x9230);
/// Pixel Spacing, Slice Thickness, Spacing Between Slices.
pub(super) const PIXEL_MEASURES: Tag = (0x0028, 0x9110);
/// Image Position (Patient).
pub(super) const PLANE_POSITION: Tag = (0x0020, 0x9113);
/// Image Orientation (Patient).
pub(super) const PLANE_ORIENTATION: Tag = (0x0020, 0x9116);
/// Rescale Slope and Intercept.
pub(super) const PIXEL_VALUE_TRANSFORMATION: Tag = (0x0028, 0x9145);
pub(super) const SPACING_BETWEEN_SLICES: Tag = (0x0018, 0x0088);

/// A file's Number of Frames (1 where it says none).
pub(super) fn frame_count(e: &Elements) -> Result<usize> {
    match e.numbers(NUMBER_OF_FRAMES, "Number of Frames")?.and_then(|n| n.first().copied()) {
        Some(n) if n >= 1.0 && n.fract() == 0.0 && n <= u32::MAX as f64 => Ok(n as usize),
        Some(n) => bail!("bad Number of Frames: {n}"),
        None => Ok(1),
    }
}

/// The functional groups of a file of `frames` frames.
pub(super) struct Groups<'a> {
    shared: Option<Elements<'a>>,
    per_frame: Vec<Elements<'a>>,
}

impl<'a> Groups<'a> {
    /// Reads them, checking that there is one per-frame item a frame.
    pub(super) fn of(e: &Elements<'a>, frames: usize) -> Result<Groups<'a>> {
        let shared = e.first_item(SHARED_GROUPS)?;
        let per_frame = e.items(PER_FRAME_GROUPS)?;
        if per_frame.len() != frames {
            bail!("bad multi-frame DICOM: {frames} frames, but {} per-frame functional groups", per_frame.len());
        }
        Ok(Groups { shared, per_frame })
    }

    /// Frame f's (from 0) item of group `tag`: its own, else the shared one.
    pub(super) fn of_frame(&self, f: usize, tag: Tag) -> Result<Option<Elements<'a>>> {
        match self.per_frame[f].first_item(tag)? {
            Some(item) => Ok(Some(item)),
            None => match &self.shared {
                Some(s) => s.first_item(tag),
                None => Ok(None),
            },
        }
    }

    /// Frame f's own item of group `tag`, if it has one (the shared one
    /// not looked at).
    pub(super) fn own(&self, f: usize, tag: Tag) -> Result<Option<Elements<'a>>> {
        self.per_frame[f].first_item(tag)
    }
}
