//! Compressed DICOM frames decoded into a frame's little-endian samples of
//! Bits Allocated: JPEG lossless (process 14), JPEG 2000 and RLE lossless.
//! Each frame's own header is checked against the slice (its size, one
//! component, its precision) before a decoder allocates by it.
//!
//! JPEG lossless frames are decoded by jpeg-decoder, once their frame
//! header is found to be one component of the slice's size (it allocates
//! by that header); JPEG 2000 frames by hayro-jpeg2000 (pure Rust, where
//! the other decoders bind OpenJPEG's C), once their SIZ marker is found
//! to be one component of the slice's size in a few tiles; RLE, a
//! byte-wise PackBits per segment, is decoded here, into buffers the
//! slice's size (no crate decodes DICOM's RLE apart from a whole DICOM
//! toolkit, and it is some forty lines).

use anyhow::{bail, Context, Result};

/// The JPEG markers that start a frame (SOF0 to SOF15, less DHT, JPG and
/// DAC).
fn starts_frame(marker: u8) -> bool {
    (0xc0..=0xcf).contains(&marker) && !matches!(marker, 0xc4 | 0xc8 | 0xcc)
}

/// A JPEG stream's frame header: (process marker, precision, height, width,
/// components), found by walking its segments up to the first frame.
fn jpeg_frame_header(jpeg: &[u8]) -> Result<(u8, u8, usize, usize, u8)> {
    if jpeg.get(..2) != Some(&[0xff, 0xd8]) {
        bail!("bad JPEG lossless pixels: no JPEG start of image");
    }
    let mut at = 2;
    loop {
        let Some(&[0xff, marker]) = jpeg.get(at..at + 2) else {
            bail!("bad JPEG lossless pixels: no frame header");
        };
        at += 2;
        match marker {
            // fill bytes, and markers without a segment
            0xff => at -= 1,
            0x01 | 0xd0..=0xd7 => {}
            0xd9 | 0xda => bail!("bad JPEG lossless pixels: no frame header"),
            _ => {
                let Some(&[hi, lo]) = jpeg.get(at..at + 2) else { bail!("bad JPEG lossless pixels: truncated") };
                let len = u16::from_be_bytes([hi, lo]) as usize;
                if starts_frame(marker) {
                    let Some(h) = jpeg.get(at + 2..at + 8) else { bail!("bad JPEG lossless pixels: truncated") };
                    let height = u16::from_be_bytes([h[1], h[2]]) as usize;
                    let width = u16::from_be_bytes([h[3], h[4]]) as usize;
                    return Ok((marker, h[0], height, width, h[5]));
                }
                at += len.max(2);
            }
        }
    }
}

/// A JPEG lossless frame (process 14) as little-endian samples of
/// `allocated` bits, checked to be one component of `columns` x `rows`
/// before it is decoded.
pub(super) fn decode_jpeg_lossless(jpeg: &[u8], rows: usize, columns: usize, allocated: u32) -> Result<Vec<u8>> {
    let (marker, precision, height, width, components) = jpeg_frame_header(jpeg)?;
    if marker != 0xc3 {
        bail!("bad JPEG lossless pixels: the frame is not lossless (marker {marker:02X})");
    }
    if (height, width, components) != (rows, columns, 1) {
        bail!(
            "bad JPEG lossless pixels: a frame of {width} x {height} pixels and {components} components, \
             where the slice is {columns} x {rows} and greyscale"
        );
    }
    if precision as u32 > allocated {
        bail!("bad JPEG lossless pixels: {precision}-bit samples in {allocated} bits allocated");
    }
    let mut decoder = jpeg_decoder::Decoder::new(jpeg);
    decoder.set_max_decoding_buffer_size(rows * columns);
    let samples = decoder.decode().map_err(|e| anyhow::anyhow!("bad JPEG lossless pixels: {e}"))?;
    let wide = precision > 8;
    if samples.len() != rows * columns * (1 + wide as usize) {
        bail!("bad JPEG lossless pixels: {} bytes decoded for {columns} x {rows} pixels", samples.len());
    }
    Ok(match (wide, allocated) {
        (false, 8) => samples,
        (false, _) => samples.iter().flat_map(|&b| [b, 0]).collect(),
        (true, _) => samples.chunks_exact(2).flat_map(|c| u16::from_ne_bytes([c[0], c[1]]).to_le_bytes()).collect(),
    })
}

/// The most tiles a JPEG 2000 frame may have (the decoder keeps state per
/// tile; DICOM's frames are coded as one tile, or a few).
const MAX_JPEG_2000_TILES: u64 = 4096;

/// A JPEG 2000 frame's codestream: the frame itself, or the contiguous
/// codestream box of a JP2 file (which DICOM says not to send, but some
/// writers do).
fn jpeg2000_codestream(frame: &[u8]) -> Result<&[u8]> {
    if !frame.starts_with(&[0, 0, 0, 12, b'j', b'P', b' ', b' ']) {
        return Ok(frame);
    }
    let mut at = 0usize;
    while let Some(head) = frame.get(at..at + 8) {
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as usize;
        let (start, end) = match len {
            0 => (at + 8, frame.len()),
            // A 64-bit length (only a huge box has one).
            1 => bail!("bad JPEG 2000 pixels: a JP2 box of a 64-bit length"),
            n if n >= 8 => (at + 8, at.saturating_add(n).min(frame.len())),
            _ => bail!("bad JPEG 2000 pixels: a JP2 box of {len} bytes"),
        };
        if &head[4..8] == b"jp2c" {
            return Ok(&frame[start..end]);
        }
        at = end;
    }
    bail!("bad JPEG 2000 pixels: a JP2 file without its codestream")
}

/// A JPEG 2000 codestream's image size, from its SIZ marker (which starts
/// it, after SOC): (width, height, components, tiles, the first
/// component's precision and sign, whether it is subsampled).
struct Jpeg2000Size {
    width: u64,
    height: u64,
    components: u16,
    tiles: u64,
    precision: u8,
    signed: bool,
    subsampled: bool,
}

fn jpeg2000_size(stream: &[u8]) -> Result<Jpeg2000Size> {
    let Some(siz) = stream.get(..45).filter(|s| s.starts_with(&[0xff, 0x4f, 0xff, 0x51])) else {
        bail!("bad JPEG 2000 pixels: no JPEG 2000 codestream (SOC and SIZ markers)");
    };
    let word = |at: usize| u32::from_be_bytes([siz[at], siz[at + 1], siz[at + 2], siz[at + 3]]) as u64;
    let (x, y, x0, y0) = (word(8), word(12), word(16), word(20));
    let (tile_w, tile_h, tile_x0, tile_y0) = (word(24), word(28), word(32), word(36));
    if x0 >= x || y0 >= y || tile_w == 0 || tile_h == 0 || tile_x0 > x0 || tile_y0 > y0 {
        bail!("bad JPEG 2000 pixels: bad image or tile size in the SIZ marker");
    }
    Ok(Jpeg2000Size {
        width: x - x0,
        height: y - y0,
        components: u16::from_be_bytes([siz[40], siz[41]]),
        tiles: (x - tile_x0).div_ceil(tile_w) * (y - tile_y0).div_ceil(tile_h),
        precision: (siz[42] & 0x7f) + 1,
        signed: siz[42] & 0x80 != 0,
        subsampled: siz[43] != 1 || siz[44] != 1,
    })
}

/// A JPEG 2000 frame as little-endian samples of `allocated` bits, checked
/// to be one component of `columns` x `rows` in a few tiles before it is
/// decoded (the decoder allocates by its header). A signed codestream's
/// samples come back from the decoder shifted up by half their range, as
/// unsigned ones are coded: they are shifted back, and stored as two's
/// complement, as DICOM stores signed pixels.
pub(super) fn decode_jpeg2000(frame: &[u8], rows: usize, columns: usize, allocated: u32) -> Result<Vec<u8>> {
    let stream = jpeg2000_codestream(frame)?;
    let size = jpeg2000_size(stream)?;
    if (size.width, size.height, size.components) != (columns as u64, rows as u64, 1) || size.subsampled {
        bail!(
            "bad JPEG 2000 pixels: a frame of {} x {} pixels and {} components, where the slice is {columns} x {rows} and greyscale",
            size.width,
            size.height,
            size.components
        );
    }
    if size.tiles > MAX_JPEG_2000_TILES {
        bail!("bad JPEG 2000 pixels: {} tiles (at most {MAX_JPEG_2000_TILES} are read)", size.tiles);
    }
    if size.precision as u32 > allocated {
        bail!("bad JPEG 2000 pixels: {}-bit samples in {allocated} bits allocated", size.precision);
    }
    let bad = |e: hayro_jpeg2000::DecodeError| anyhow::anyhow!("bad JPEG 2000 pixels: {e}");
    let image =
        hayro_jpeg2000::Image::from_codestream(stream, 1, &hayro_jpeg2000::DecodeSettings::default()).map_err(bad)?;
    let mut context = hayro_jpeg2000::DecoderContext::default();
    let decoded = image.decode(&mut context).map_err(bad)?;
    let [component] = decoded.components() else {
        bail!("bad JPEG 2000 pixels: {} components decoded", decoded.components().len());
    };
    let samples = component.samples();
    if samples.len() != rows * columns {
        bail!("bad JPEG 2000 pixels: {} samples decoded for {columns} x {rows} pixels", samples.len());
    }
    let max = (1i64 << size.precision) - 1;
    let shift = if size.signed { 1i64 << (size.precision - 1) } else { 0 };
    let value = |v: f32| (v.round() as i64).clamp(0, max) - shift;
    Ok(if allocated == 8 {
        samples.iter().map(|&v| value(v) as u8).collect()
    } else {
        samples.iter().flat_map(|&v| (value(v) as u16).to_le_bytes()).collect()
    })
}

/// An RLE lossless frame (DICOM PS3.5 annex G) as little-endian samples of
/// `allocated` bits: one segment a byte of the sample, most significant
/// first, each `pixels` bytes once decoded.
pub(super) fn decode_rle(frame: &[u8], pixels: usize, allocated: u32) -> Result<Vec<u8>> {
    let word = |i: usize| frame.get(4 * i..4 * i + 4).map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]) as usize);
    let segments = word(0).context("bad RLE pixels: no RLE header")?;
    let bytes = allocated as usize / 8;
    if segments != bytes {
        bail!("bad RLE pixels: {segments} segments, where {allocated}-bit greyscale has {bytes}");
    }
    let mut out = vec![0u8; pixels * bytes];
    for s in 0..segments {
        let start = word(1 + s).context("bad RLE pixels: no RLE header")?;
        let end = if s + 1 < segments { word(2 + s).unwrap_or(0) } else { frame.len() };
        let Some(segment) = frame.get(start..end).filter(|_| start >= 64) else {
            bail!("bad RLE pixels: segment {s} at bytes {start} to {end} of {}", frame.len());
        };
        // Byte `bytes - 1 - s` of each little-endian sample.
        let got = unpack_bits(segment, pixels, |i, b| out[i * bytes + bytes - 1 - s] = b);
        if got < pixels {
            bail!("bad RLE pixels: segment {s} decodes to {got} bytes, {pixels} expected");
        }
    }
    Ok(out)
}

/// PackBits: each `put(i, byte)` for i below `len`, from runs (a count
/// byte n: n + 1 literal bytes follow for n < 128, one byte repeated 257 - n
/// times for n > 128, nothing for 128); the bytes put.
fn unpack_bits(segment: &[u8], len: usize, mut put: impl FnMut(usize, u8)) -> usize {
    let (mut at, mut i) = (0, 0);
    while i < len && at < segment.len() {
        let n = segment[at] as usize;
        at += 1;
        if n < 128 {
            for &b in segment.iter().skip(at).take((n + 1).min(len - i)) {
                put(i, b);
                i += 1;
            }
            at += n + 1;
        } else if n > 128 {
            let Some(&b) = segment.get(at) else { break };
            for _ in 0..(257 - n).min(len - i) {
                put(i, b);
                i += 1;
            }
            at += 1;
        }
    }
    i
}
