//! DICOM's file structure, read in place: the preamble and magic code,
//! the transfer syntax (how the rest is coded, and whether this reader
//! decodes its pixels), and the top-level data elements, each length
//! checked against the bytes there, sequences and their items passed over
//! or read as data sets of their own, compressed Pixel Data split into its
//! fragments. What the elements mean (slices, series, segmentations) is
//! the parent module's.

use anyhow::{bail, Result};
use std::path::Path;

/// Where the magic code "DICM" lies: after the 128-byte preamble.
const MAGIC_AT: usize = 128;

const IMPLICIT_LITTLE: &str = "1.2.840.10008.1.2";
const EXPLICIT_LITTLE: &str = "1.2.840.10008.1.2.1";
const JPEG_LOSSLESS: &str = "1.2.840.10008.1.2.4.57";
const JPEG_LOSSLESS_SV1: &str = "1.2.840.10008.1.2.4.70";
const RLE_LOSSLESS: &str = "1.2.840.10008.1.2.5";
const JPEG_2000_LOSSLESS: &str = "1.2.840.10008.1.2.4.90";
const JPEG_2000: &str = "1.2.840.10008.1.2.4.91";

/// A data element's tag: (group, element).
pub(super) type Tag = (u16, u16);

const TRANSFER_SYNTAX: Tag = (0x0002, 0x0010);
pub(super) const PIXEL_DATA: Tag = (0x7fe0, 0x0010);

const ITEM: Tag = (0xfffe, 0xe000);
const ITEM_END: Tag = (0xfffe, 0xe00d);
const SEQUENCE_END: Tag = (0xfffe, 0xe0dd);
const UNDEFINED_LENGTH: u32 = 0xffff_ffff;
/// Sequences within sequences passed over, at most.
const MAX_DEPTH: usize = 32;

/// Whether `bytes` (a file's first bytes, 132 at least) are a DICOM file's.
pub fn has_magic(bytes: &[u8]) -> bool {
    bytes.get(MAGIC_AT..MAGIC_AT + 4) == Some(b"DICM")
}

/// Whether the file at `path` starts as a DICOM file does.
pub fn is_dicom_file(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; MAGIC_AT + 4];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && has_magic(&head)
}

/// The file's bytes from some place on, read little endian.
struct Cursor<'a> {
    pub(super) b: &'a [u8],
    pub(super) at: usize,
}

impl<'a> Cursor<'a> {
    pub(super) fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.b.len() - self.at < n {
            bail!(
                "bad DICOM file: it ends inside an element ({n} bytes at offset {}, {} there)",
                self.at,
                self.b.len() - self.at
            );
        }
        self.at += n;
        Ok(&self.b[self.at - n..self.at])
    }
    fn u16(&mut self) -> Result<u16> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> Result<u32> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn tag(&mut self) -> Result<Tag> {
        Ok((self.u16()?, self.u16()?))
    }
    fn done(&self) -> bool {
        self.at >= self.b.len()
    }
    fn peek_group(&self) -> Option<u16> {
        self.b.get(self.at..self.at + 2).map(|g| u16::from_le_bytes([g[0], g[1]]))
    }

    /// The next element's tag and value, explicit VR or implicit, and
    /// whether its length was undefined (a sequence's items, up to their
    /// delimiter, or encapsulated pixel data).
    fn element(&mut self, explicit: bool, depth: usize) -> Result<(Tag, &'a [u8], bool)> {
        let tag = self.tag()?;
        let mut vr = None;
        let len = if explicit && tag.0 != 0xfffe {
            let code = self.take(2)?;
            vr = Some(code);
            if matches!(
                code,
                b"OB" | b"OD" | b"OF" | b"OL" | b"OV" | b"OW" | b"SQ" | b"SV" | b"UC" | b"UN" | b"UR" | b"UT" | b"UV"
            ) {
                self.take(2)?;
                self.u32()?
            } else {
                self.u16()? as u32
            }
        } else {
            self.u32()?
        };
        if len == UNDEFINED_LENGTH {
            // A sequence of unknown VR (UN) is coded implicitly inside.
            let items = self.pass_items(explicit && vr != Some(b"UN"), depth + 1)?;
            return Ok((tag, items, true));
        }
        Ok((tag, self.take(len as usize)?, false))
    }

    /// Passes over the items of a sequence of undefined length, up to its
    /// end (items of undefined length element by element); returns them,
    /// the delimiter left out.
    fn pass_items(&mut self, explicit: bool, depth: usize) -> Result<&'a [u8]> {
        if depth > MAX_DEPTH {
            bail!("bad DICOM file: sequences nested over {MAX_DEPTH} deep");
        }
        let start = self.at;
        loop {
            let at = self.at;
            let tag = self.tag()?;
            let len = self.u32()?;
            match tag {
                SEQUENCE_END => return Ok(&self.b[start..at]),
                ITEM => {
                    self.item(len, explicit, depth)?;
                }
                _ => bail!("bad DICOM file: ({:04x},{:04x}) inside a sequence, where an item was due", tag.0, tag.1),
            }
        }
    }

    /// An item's elements, once its header (of length `len`) is read: its
    /// bytes, up to its delimiter where its length is undefined.
    fn item(&mut self, len: u32, explicit: bool, depth: usize) -> Result<&'a [u8]> {
        if len != UNDEFINED_LENGTH {
            return self.take(len as usize);
        }
        let start = self.at;
        loop {
            let at = self.at;
            if (Cursor { b: self.b, at }).tag().ok() == Some(ITEM_END) {
                self.take(8)?;
                return Ok(&self.b[start..at]);
            }
            self.element(explicit, depth)?;
        }
    }

    /// Compressed Pixel Data (explicit VR, undefined length): its Basic
    /// Offset Table (the first item, maybe empty) and its fragments, each
    /// an item.
    fn fragments(&mut self) -> Result<(&'a [u8], Vec<&'a [u8]>)> {
        self.tag()?;
        self.take(4)?;
        if self.u32()? != UNDEFINED_LENGTH {
            bail!("bad DICOM file: compressed Pixel Data of a defined length (it must be in fragments)");
        }
        let mut items = Vec::new();
        loop {
            let tag = self.tag()?;
            let len = self.u32()?;
            match tag {
                SEQUENCE_END => break,
                ITEM if len != UNDEFINED_LENGTH => items.push(self.take(len as usize)?),
                _ => bail!(
                    "bad DICOM file: ({:04x},{:04x}) in compressed Pixel Data, where a fragment was due",
                    tag.0,
                    tag.1
                ),
            }
        }
        if items.is_empty() {
            bail!("bad DICOM file: compressed Pixel Data without its offset table");
        }
        let offset_table = items.remove(0);
        Ok((offset_table, items))
    }
}

/// How a file's pixels are coded: as they are, or compressed in fragments
/// (encapsulated).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Coding {
    Native,
    JpegLossless,
    Rle,
    /// JPEG 2000, lossless only (`.90`).
    Jpeg2000Lossless,
    /// JPEG 2000, lossless or lossy (`.91`).
    Jpeg2000,
    /// Another compressed syntax (JPEG-LS, HTJ2K, lossy JPEG, video):
    /// its elements are read (a folder's other series are told apart by
    /// them), its pixels refused.
    Refused,
}

impl Coding {
    /// How a slice read was stored, as `info` says it.
    pub(super) fn name(self, multi_frame: bool) -> &'static str {
        match (self, multi_frame) {
            (Coding::JpegLossless, false) => "JPEG lossless",
            (Coding::JpegLossless, true) => "JPEG lossless, multi-frame",
            (Coding::Rle, false) => "RLE lossless",
            (Coding::Rle, true) => "RLE lossless, multi-frame",
            (Coding::Jpeg2000Lossless, false) => "JPEG 2000 lossless",
            (Coding::Jpeg2000Lossless, true) => "JPEG 2000 lossless, multi-frame",
            (Coding::Jpeg2000, false) => "JPEG 2000",
            (Coding::Jpeg2000, true) => "JPEG 2000, multi-frame",
            (_, false) => "uncompressed",
            (_, true) => "uncompressed, multi-frame",
        }
    }

    /// The bytes a compressed frame starts with, where frames can be told
    /// apart by them: JPEG's start of image, JPEG 2000's start of
    /// codestream and its size marker.
    pub(super) fn frame_start(self) -> Option<&'static [u8]> {
        match self {
            Coding::JpegLossless => Some(&[0xff, 0xd8]),
            Coding::Jpeg2000Lossless | Coding::Jpeg2000 => Some(&[0xff, 0x4f, 0xff, 0x51]),
            _ => None,
        }
    }
}

/// The top-level elements of a file, as read: tag and value bytes; for
/// compressed pixels, the fragments of the Pixel Data and its offset table.
pub(super) struct Elements<'a> {
    found: Vec<(Tag, &'a [u8])>,
    /// Whether the data set is coded with explicit VR (its items too).
    explicit: bool,
    pub(super) syntax: String,
    pub(super) coding: Coding,
    pub(super) fragments: Vec<&'a [u8]>,
    pub(super) offset_table: &'a [u8],
}

impl<'a> Elements<'a> {
    /// The elements of a data set inside a sequence's item.
    fn of_item(bytes: &'a [u8], explicit: bool) -> Result<Elements<'a>> {
        let mut c = Cursor { b: bytes, at: 0 };
        let mut found = Vec::new();
        while !c.done() {
            let (tag, v, _) = c.element(explicit, 1)?;
            found.push((tag, v));
        }
        Ok(Elements {
            found,
            explicit,
            syntax: String::new(),
            coding: Coding::Native,
            fragments: Vec::new(),
            offset_table: &[],
        })
    }
    /// The items of sequence `tag` (none where it is absent), each a data
    /// set.
    pub(super) fn items(&self, tag: Tag) -> Result<Vec<Elements<'a>>> {
        let Some(bytes) = self.get(tag) else { return Ok(Vec::new()) };
        let mut c = Cursor { b: bytes, at: 0 };
        let mut out = Vec::new();
        while !c.done() {
            let found = c.tag()?;
            let len = c.u32()?;
            if found != ITEM {
                bail!("bad DICOM file: ({:04x},{:04x}) inside a sequence, where an item was due", found.0, found.1);
            }
            out.push(Elements::of_item(c.item(len, self.explicit, 1)?, self.explicit)?);
        }
        Ok(out)
    }
    /// The first item of sequence `tag`, if any.
    pub(super) fn first_item(&self, tag: Tag) -> Result<Option<Elements<'a>>> {
        Ok(self.items(tag)?.into_iter().next())
    }
    pub(super) fn get(&self, tag: Tag) -> Option<&'a [u8]> {
        self.found.iter().find(|(t, _)| *t == tag).map(|(_, v)| *v)
    }
    /// A text value, without its padding.
    pub(super) fn text(&self, tag: Tag) -> Option<String> {
        self.get(tag).map(|v| String::from_utf8_lossy(v).trim_matches(['\0', ' ']).to_string())
    }
    /// An unsigned short (US), its first value.
    pub(super) fn us(&self, tag: Tag, name: &str) -> Result<Option<u16>> {
        match self.get(tag) {
            None => Ok(None),
            Some(v) if v.len() >= 2 => Ok(Some(u16::from_le_bytes([v[0], v[1]]))),
            Some(_) => bail!("bad {name}"),
        }
    }
    /// Decimal strings (DS, IS), backslash apart, each finite.
    pub(super) fn numbers(&self, tag: Tag, name: &str) -> Result<Option<Vec<f64>>> {
        let Some(text) = self.text(tag) else { return Ok(None) };
        let parse = |s: &str| s.trim_matches(['\0', ' ']).parse::<f64>().ok().filter(|x| x.is_finite());
        match text.split('\\').map(parse).collect::<Option<Vec<f64>>>() {
            Some(v) => Ok(Some(v)),
            None => bail!("bad {name}: {text:?}"),
        }
    }
    pub(super) fn required(&self, tag: Tag, name: &str, n: usize) -> Result<Vec<f64>> {
        match self.numbers(tag, name)? {
            Some(v) if v.len() == n => Ok(v),
            Some(v) => bail!("bad {name}: {n} numbers expected, {} there", v.len()),
            None => bail!("no {name}"),
        }
    }
}

/// Reads the file meta group and the data set's top-level elements, up to
/// the pixel data: the transfer syntax decides how the data set is coded.
pub(super) fn elements(bytes: &[u8]) -> Result<Elements<'_>> {
    if !has_magic(bytes) {
        bail!("not a DICOM file: no \"DICM\" after the 128-byte preamble");
    }
    let mut c = Cursor { b: bytes, at: MAGIC_AT + 4 };
    let mut found = Vec::new();
    // The meta group is explicit VR little endian, whatever follows.
    while c.peek_group() == Some(0x0002) {
        let (tag, v, _) = c.element(true, 0)?;
        found.push((tag, v));
    }
    let meta = Elements {
        found,
        explicit: true,
        syntax: String::new(),
        coding: Coding::Native,
        fragments: Vec::new(),
        offset_table: &[],
    };
    let syntax = meta.text(TRANSFER_SYNTAX).unwrap_or_default();
    let (explicit, coding) = match syntax.as_str() {
        EXPLICIT_LITTLE => (true, Coding::Native),
        IMPLICIT_LITTLE => (false, Coding::Native),
        JPEG_LOSSLESS | JPEG_LOSSLESS_SV1 => (true, Coding::JpegLossless),
        RLE_LOSSLESS => (true, Coding::Rle),
        JPEG_2000_LOSSLESS => (true, Coding::Jpeg2000Lossless),
        JPEG_2000 => (true, Coding::Jpeg2000),
        // The JPEG family's and video's: encapsulated, explicit VR.
        other if other.starts_with("1.2.840.10008.1.2.4.") => (true, Coding::Refused),
        "" => bail!("bad DICOM file: no transfer syntax in its meta group"),
        other => return Err(refusal(other)),
    };
    let mut found = meta.found;
    while !c.done() {
        if coding != Coding::Native && (Cursor { b: c.b, at: c.at }).tag().ok() == Some(PIXEL_DATA) {
            // (Refused pixels are not looked at.)
            let (offset_table, fragments) =
                if coding == Coding::Refused { (&[][..], Vec::new()) } else { c.fragments()? };
            return Ok(Elements { found, explicit, syntax, coding, fragments, offset_table });
        }
        match c.element(explicit, 0)? {
            (PIXEL_DATA, _, true) => bail!("encapsulated pixel data under an uncompressed transfer syntax"),
            (PIXEL_DATA, v, false) => {
                found.push((PIXEL_DATA, v));
                break;
            }
            (tag, v, _) => found.push((tag, v)),
        }
    }
    Ok(Elements { found, explicit, syntax, coding, fragments: Vec::new(), offset_table: &[] })
}

/// What the transfer syntaxes this reader refuses hold.
pub(super) fn syntax_name(uid: &str) -> String {
    let name = match uid {
        "1.2.840.10008.1.2.1.99" => "deflated DICOM",
        "1.2.840.10008.1.2.2" => "big-endian DICOM",
        "1.2.840.10008.1.2.4.50" => "compressed pixel data (JPEG baseline)",
        "1.2.840.10008.1.2.4.51" => "compressed pixel data (JPEG extended)",
        "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => "compressed pixel data (JPEG-LS)",
        "1.2.840.10008.1.2.4.90" | "1.2.840.10008.1.2.4.91" => "compressed pixel data (JPEG 2000)",
        "1.2.840.10008.1.2.4.92" | "1.2.840.10008.1.2.4.93" => "compressed pixel data (JPEG 2000 multi-component)",
        "1.2.840.10008.1.2.4.201" | "1.2.840.10008.1.2.4.202" | "1.2.840.10008.1.2.4.203" => {
            "compressed pixel data (High-Throughput JPEG 2000)"
        }
        _ => "compressed pixel data",
    };
    format!("{name}, transfer syntax {uid}")
}

/// The error of a transfer syntax this reader refuses, with what to do.
pub(super) fn refusal(uid: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{}, is not supported: convert the series to uncompressed little endian first (e.g. gdcmconv --raw, or dcmdjpeg)",
        syntax_name(uid)
    )
}
