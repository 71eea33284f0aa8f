//! Text and marks in PNGs (orientation letters, the scale bar, the
//! legend): text rasterised with `ab_glyph` from the shipped font
//! (`assets/fonts/`, a subset of DejaVu Sans Bold under its Bitstream Vera
//! licence: ASCII, Latin-1 and Latin Extended-A, so that the names of
//! European label tables are written whole).

use super::{Picture, ScaleBar};
use crate::frame::Background;
use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};

const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-Bold-Latin.ttf");

fn font() -> FontRef<'static> {
    FontRef::try_from_slice(FONT).expect("the shipped font parses")
}

/// Coverage (0..1) of `text` at `px` pixels high, in a tight box: width,
/// height and the row-major values.
pub fn rasterise(text: &str, px: f32) -> (usize, usize, Vec<f32>) {
    let (w, h, cov, _) = rasterise_in_line(text, px);
    (w, h, cov)
}

/// As [`rasterise`], with where the tight box's top lies below the line's
/// top (the font's ascent above the baseline): names set in rows share
/// their baseline, whatever their letters reach (an `Ö` higher than a `B`).
fn rasterise_in_line(text: &str, px: f32) -> (usize, usize, Vec<f32>, i64) {
    let font = font();
    let scaled = font.as_scaled(PxScale::from(px));
    let mut x = 0.0f32;
    let mut glyphs = Vec::new();
    let mut prev = None;
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            x += scaled.kern(p, id);
        }
        glyphs.push(id.with_scale_and_position(px, point(x, scaled.ascent())));
        x += scaled.h_advance(id);
        prev = Some(id);
    }
    let outlined: Vec<_> = glyphs.into_iter().filter_map(|g| font.outline_glyph(g)).collect();
    if outlined.is_empty() {
        return (0, 0, Vec::new(), 0);
    }
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for g in &outlined {
        let b = g.px_bounds();
        (x0, y0, x1, y1) = (x0.min(b.min.x), y0.min(b.min.y), x1.max(b.max.x), y1.max(b.max.y));
    }
    let (w, h) = ((x1 - x0).ceil() as usize, (y1 - y0).ceil() as usize);
    let mut cov = vec![0.0f32; w * h];
    for g in &outlined {
        let b = g.px_bounds();
        let (ox, oy) = ((b.min.x - x0) as i64, (b.min.y - y0) as i64);
        g.draw(|gx, gy, c| {
            let (x, y) = (ox + gx as i64, oy + gy as i64);
            if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                let v = &mut cov[y as usize * w + x as usize];
                *v = (*v + c).min(1.0);
            }
        });
    }
    (w, h, cov, y0.floor() as i64)
}

/// Draws `text` with its top-left corner at `(x, y)`: `color` over the
/// picture, with a one-pixel halo of `halo` so it reads on any image.
fn draw_text(p: &mut Picture, text: &str, px: f32, x: i64, y: i64, color: [u8; 3], halo: [u8; 3]) {
    draw_coverage(p, rasterise(text, px), x, y, color, halo);
}

/// As [`draw_text`], with the line's top at `y`: texts drawn in rows
/// share their baselines.
fn draw_line(p: &mut Picture, text: &str, px: f32, x: i64, y: i64, color: [u8; 3], halo: [u8; 3]) {
    let (w, h, cov, top) = rasterise_in_line(text, px);
    draw_coverage(p, (w, h, cov), x, y + top, color, halo);
}

/// Draws a text's coverage (`w` x `h`) with its top-left corner at `(x, y)`.
fn draw_coverage(
    p: &mut Picture,
    (w, h, cov): (usize, usize, Vec<f32>),
    x: i64,
    y: i64,
    color: [u8; 3],
    halo: [u8; 3],
) {
    let (pw, ph) = (p.width as i64, p.height as i64);
    // The halo: the coverage dilated by one pixel.
    let at = |cx: i64, cy: i64| {
        if cx < 0 || cy < 0 || cx >= w as i64 || cy >= h as i64 {
            0.0
        } else {
            cov[cy as usize * w + cx as usize]
        }
    };
    for cy in -1..=h as i64 {
        for cx in -1..=w as i64 {
            let (tx, ty) = (x + cx, y + cy);
            if tx < 0 || ty < 0 || tx >= pw || ty >= ph {
                continue;
            }
            let mut ring = 0.0f32;
            for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1), (0, 0)] {
                ring = ring.max(at(cx + dx, cy + dy));
            }
            let ink = at(cx, cy);
            if ring <= 0.0 {
                continue;
            }
            let i = (ty * pw + tx) as usize * 4;
            let px = &mut p.rgba[i..i + 4];
            for k in 0..3 {
                let under = px[k] as f32 * (1.0 - ring) + halo[k] as f32 * ring;
                px[k] = (under * (1.0 - ink) + color[k] as f32 * ink).round() as u8;
            }
            px[3] = px[3].max((ring * 255.0).round() as u8);
        }
    }
}

/// Text height in pixels for a picture: a fourteenth of the shorter side,
/// from 10 to 64 pixels.
pub fn label_px(width: u32, height: u32) -> f32 {
    (width.min(height) as f32 / 14.0).clamp(10.0, 64.0)
}

/// Writes the orientation letters (top, bottom, left, right) at the middle
/// of each edge, white on dark backgrounds and black on light ones.
pub fn draw_edge_letters(p: &mut Picture, letters: &[String; 4], background: Background) {
    let px = label_px(p.width, p.height);
    let (color, halo) = if background.is_light() { ([0; 3], [255; 3]) } else { ([255; 3], [0; 3]) };
    let margin = (px * 0.3).round() as i64 + 1;
    let (pw, ph) = (p.width as i64, p.height as i64);
    for (i, text) in letters.iter().enumerate() {
        if text.is_empty() {
            continue;
        }
        let (w, h, _) = rasterise(text, px);
        let (w, h) = (w as i64, h as i64);
        let (x, y) = match i {
            0 => ((pw - w) / 2, margin),
            1 => ((pw - w) / 2, ph - h - margin),
            2 => (margin, (ph - h) / 2),
            _ => (pw - w - margin, (ph - h) / 2),
        };
        draw_text(p, text, px, x, y, color, halo);
    }
}

/// How the scale bar and the legend are written on a picture: ink and
/// halo by the background (as the orientation letters), text a little
/// smaller than those letters.
#[derive(Clone, Copy, Debug)]
pub struct Style {
    pub px: f32,
    pub ink: [u8; 3],
    pub halo: [u8; 3],
    pub margin: i64,
}

impl Style {
    pub fn on(background: Background, width: u32, height: u32) -> Self {
        let (ink, halo) = if background.is_light() { ([0; 3], [255; 3]) } else { ([255; 3], [0; 3]) };
        let px = (label_px(width, height) * 0.6).clamp(9.0, 40.0);
        Style { px, ink, halo, margin: (label_px(width, height) * 0.3).round() as i64 + 1 }
    }
}

/// Fills the rectangle `[x0, x1) x [y0, y1)` with `color`, in a one-pixel
/// frame of `halo` (clipped to the picture).
fn fill_rect(p: &mut Picture, [x0, y0, x1, y1]: [i64; 4], color: [u8; 3], halo: [u8; 3]) {
    let (pw, ph) = (p.width as i64, p.height as i64);
    for y in (y0 - 1).max(0)..(y1 + 1).min(ph) {
        for x in (x0 - 1).max(0)..(x1 + 1).min(pw) {
            let inside = (x0..x1).contains(&x) && (y0..y1).contains(&y);
            let i = (y * pw + x) as usize * 4;
            let c = if inside { color } else { halo };
            p.rgba[i..i + 4].copy_from_slice(&[c[0], c[1], c[2], 255]);
        }
    }
}

/// The scale bar at the picture's bottom-left corner: a bar `bar.pixels`
/// long, its length written above it.
pub fn draw_scale_bar(p: &mut Picture, bar: &ScaleBar, style: &Style) {
    let thick = (style.px / 5.0).round().max(2.0) as i64;
    let (x0, y1) = (style.margin, p.height as i64 - style.margin);
    fill_rect(p, [x0, y1 - thick, x0 + bar.pixels as i64, y1], style.ink, style.halo);
    let text = bar.text();
    let (_, h, _) = rasterise(&text, style.px);
    draw_text(p, &text, style.px, x0, y1 - thick - h as i64 - (style.px * 0.3).round() as i64, style.ink, style.halo);
}

/// Rows of a legend of `entries` (name, colour) at the picture's top-left
/// corner: a swatch of the colour, then the name. Rows end above `bottom`
/// (and clear of the scale bar's corner); what does not fit ends in a row
/// "+ N more".
pub fn draw_legend(p: &mut Picture, entries: &[(String, [u8; 3])], style: &Style, bottom: i64) {
    let row = (style.px * 1.35).round() as i64;
    let swatch = (style.px * 0.8).round() as i64;
    let bottom = bottom.min(p.height as i64 - 3 * row) - style.margin;
    let fit = ((bottom - style.margin) / row).max(0) as usize;
    let shown = if entries.len() > fit { fit.saturating_sub(1) } else { entries.len() };
    let x = style.margin;
    for (k, (name, color)) in entries.iter().take(shown).enumerate() {
        let y = style.margin + k as i64 * row;
        // Framed in grey, which shows on any background and any colour;
        // centred on the capitals (DejaVu's run from 0.2 to 0.93 of the
        // size below the line's top).
        let top = y + (style.px * 0.57).round() as i64 - swatch / 2;
        fill_rect(p, [x, top, x + swatch, top + swatch], *color, [128; 3]);
        draw_line(p, name, style.px, x + swatch + (style.px * 0.5).round() as i64, y, style.ink, style.halo);
    }
    if shown < entries.len() && fit > 0 {
        let more = format!("+ {} more", entries.len() - shown);
        draw_line(p, &more, style.px, x, style.margin + shown as i64 * row, style.ink, style.halo);
    }
}
