//! A rendered frame: RGBA pixels and the label of the first hit per pixel,
//! as both renderers produce it, plus the finishing steps shared by `render`,
//! `bench` and the viewer's "Save PNG".

use anyhow::Result;
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// RGBA8, row-major, rows going down: the colour composited over black
    /// (premultiplied), and in alpha the coverage: 0 where the ray hits
    /// nothing, 255 behind an opaque hit, between for translucent objects.
    pub rgba: Vec<u8>,
    /// Label of the first hit per pixel, 0 where the ray hits nothing.
    pub ids: Vec<u16>,
}

impl Frame {
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self { width, height, rgba: vec![0u8; n * 4], ids: vec![0; n] }
    }

    /// The frame `k` times smaller along each side (its sides divisible by
    /// `k`), each pixel the mean of its `k` x `k` (premultiplied colour and
    /// coverage, rounded) and the label most of them hit (of those as many,
    /// the first in row order).
    pub fn downsampled(&self, k: u32) -> Frame {
        let (w, h) = (self.width / k, self.height / k);
        let (k, big_w) = (k as usize, self.width as usize);
        let mut out = Frame::new(w, h);
        let n = (k * k) as u32;
        let mut ids = Vec::with_capacity(k * k);
        for y in 0..h as usize {
            for x in 0..w as usize {
                let mut sum = [0u32; 4];
                ids.clear();
                for j in 0..k {
                    let row = (y * k + j) * big_w + x * k;
                    for i in row..row + k {
                        for (s, &c) in sum.iter_mut().zip(&self.rgba[4 * i..4 * i + 4]) {
                            *s += c as u32;
                        }
                        ids.push(self.ids[i]);
                    }
                }
                let at = y * w as usize + x;
                for (c, s) in out.rgba[4 * at..4 * at + 4].iter_mut().zip(sum) {
                    *c = ((s + n / 2) / n) as u8;
                }
                let count = |id: u16| ids.iter().filter(|&&o| o == id).count();
                out.ids[at] = ids
                    .iter()
                    .copied()
                    .max_by_key(|&id| (count(id), std::cmp::Reverse(ids.iter().position(|&o| o == id))))
                    .unwrap_or(0);
            }
        }
        out
    }

    /// Stretches the image so its brightest channel reaches 255 (the report's
    /// "for better visualisation"; background stays 0).
    pub fn normalize(&mut self) {
        let max = self.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).max().unwrap_or(0);
        if max == 0 || max == 255 {
            return;
        }
        let scale = 255.0 / max as f32;
        for p in self.rgba.chunks_exact_mut(4) {
            for c in &mut p[..3] {
                *c = (*c as f32 * scale).round().min(255.0) as u8;
            }
        }
    }

    /// Draws the objects' outlines (`--outlines`): a pixel whose id
    /// differs from a pixel up to `width` away along a row or a column, and
    /// is the larger of the two, is darkened to a fifth. So a silhouette's
    /// line lies on the object, and the line between two objects on the
    /// higher label's side, one line `width` wide either way. Its coverage
    /// stays, and so does the id image.
    pub fn outline(&mut self, width: u32) {
        let (w, h) = (self.width as usize, self.height as usize);
        let reach = width.max(1) as usize;
        let ids = &self.ids;
        let edge = |x: usize, y: usize| {
            let id = ids[y * w + x];
            id != 0
                && (1..=reach).any(|k| {
                    let lower = |i: usize| ids[i] < id;
                    (x >= k && lower(y * w + x - k))
                        || (x + k < w && lower(y * w + x + k))
                        || (y >= k && lower((y - k) * w + x))
                        || (y + k < h && lower((y + k) * w + x))
                })
        };
        let dark: Vec<usize> = (0..w * h).filter(|&i| edge(i % w, i / w)).collect();
        for i in dark {
            for c in &mut self.rgba[4 * i..4 * i + 3] {
                *c = (*c as u32 / 5) as u8;
            }
        }
    }

    /// The image over a black background: opaque RGBA.
    pub fn over_black(&self) -> Vec<u8> {
        self.on_background(Background::BLACK)
    }

    /// The image on a background: over a colour (the coverage alpha
    /// composites it, opaque RGBA), or with `None` the colour un-premultiplied
    /// and the coverage as alpha (0 and black where the ray hits nothing).
    /// Every picture `render`, `turntable` and `batch` write goes through
    /// here.
    pub fn on_background(&self, background: Background) -> Vec<u8> {
        let mut rgba = self.rgba.clone();
        match background {
            Background::Color(c) => {
                for p in rgba.chunks_exact_mut(4) {
                    let rest = 255 - p[3] as u32;
                    if rest > 0 {
                        for k in 0..3 {
                            p[k] = (p[k] as u32 + (rest * c[k] as u32 + 127) / 255).min(255) as u8;
                        }
                    }
                    p[3] = 255;
                }
            }
            Background::None => {
                for p in rgba.chunks_exact_mut(4) {
                    let a = p[3] as u32;
                    if a == 0 {
                        p[..3].fill(0);
                    } else if a < 255 {
                        for k in 0..3 {
                            p[k] = ((p[k] as u32 * 255 + a / 2) / a).min(255) as u8;
                        }
                    }
                }
            }
        }
        rgba
    }

    /// Writes the image over a black background.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        self.write_png_on(path, Background::BLACK)
    }

    /// Writes the image on a background ([`Frame::on_background`]).
    pub fn write_png_on(&self, path: &Path, background: Background) -> Result<()> {
        crate::io::png::write_rgba(path, self.width, self.height, &self.on_background(background))
    }

    pub fn write_ids(&self, path: &Path) -> Result<()> {
        crate::io::png::write_gray16(path, self.width, self.height, &self.ids)
    }
}

/// What is under the image where rays hit nothing or translucent objects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Background {
    /// An opaque colour, RGB.
    Color([u8; 3]),
    /// None: the PNG keeps the coverage as its alpha channel.
    None,
}

impl Background {
    pub const BLACK: Background = Background::Color([0, 0, 0]);

    /// Whether text drawn over it should be dark.
    pub fn is_light(self) -> bool {
        match self {
            Background::Color(c) => 0.299 * c[0] as f32 + 0.587 * c[1] as f32 + 0.114 * c[2] as f32 > 140.0,
            Background::None => false,
        }
    }
}

impl std::str::FromStr for Background {
    type Err = String;
    /// `RRGGBB` (hex, an optional `#`) or `none`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("none") || t.eq_ignore_ascii_case("transparent") {
            return Ok(Background::None);
        }
        let hex = t.strip_prefix('#').unwrap_or(t);
        if hex.len() == 6 && hex.chars().all(|c| c.is_ascii_hexdigit()) {
            let v = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).unwrap();
            return Ok(Background::Color([v(0), v(2), v(4)]));
        }
        Err(format!("{s:?} is not a background: RRGGBB (hex, e.g. ffffff) or none"))
    }
}

/// How far two frames are apart: mean absolute difference of the grey
/// values and the fraction of pixels that differ by more than 3 levels in
/// any channel.
#[derive(Clone, Copy, Debug)]
pub struct FrameDiff {
    pub mean_abs: f64,
    pub frac_over_3: f64,
    pub ids_differ: usize,
}

pub fn compare(a: &Frame, b: &Frame) -> FrameDiff {
    assert_eq!((a.width, a.height), (b.width, b.height), "frames of different sizes");
    let n = a.ids.len().max(1);
    let mut sum = 0u64;
    let mut over = 0usize;
    for (p, q) in a.rgba.chunks_exact(4).zip(b.rgba.chunks_exact(4)) {
        let d: Vec<u32> = (0..3).map(|c| (p[c] as i32 - q[c] as i32).unsigned_abs()).collect();
        sum += d.iter().sum::<u32>() as u64;
        if d.iter().any(|&x| x > 3) {
            over += 1;
        }
    }
    let ids_differ = a.ids.iter().zip(&b.ids).filter(|(x, y)| x != y).count();
    FrameDiff { mean_abs: sum as f64 / (3 * n) as f64, frac_over_3: over as f64 / n as f64, ids_differ }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downsampling_averages_each_block_and_takes_the_label_most_hit() {
        // A 4 x 2 frame into 2 x 1: blocks of 2 x 2.
        let mut f = Frame::new(4, 2);
        f.rgba = (0..32).map(|i| (i * 8) as u8).collect();
        f.ids = vec![3, 5, 7, 7, 5, 3, 7, 2];
        let d = f.downsampled(2);
        assert_eq!((d.width, d.height), (2, 1));
        // Pixel 0 averages big pixels 0, 1, 4, 5; pixel 1 pixels 2, 3, 6, 7.
        let mean = |px: [usize; 4], c: usize| {
            let s: u32 = px.iter().map(|&p| f.rgba[4 * p + c] as u32).sum();
            ((s + 2) / 4) as u8
        };
        for c in 0..4 {
            assert_eq!(d.rgba[c], mean([0, 1, 4, 5], c));
            assert_eq!(d.rgba[4 + c], mean([2, 3, 6, 7], c));
        }
        // 3 and 5 twice each: the first in row order; 7 three times.
        assert_eq!(d.ids, [3, 7]);
    }
}
