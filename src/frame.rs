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
