//! The CPU reference renderer: the algorithm of `trace`, one rayon task per
//! image row, on all cores.

use crate::frame::Frame;
use crate::scene::Scene;
use crate::trace::{render_ray, trace};
use crate::view::{RenderParams, ViewGeometry};
use rayon::prelude::*;

/// Renders `scene` into `frame` (resized if needed). `skip` turns empty-space
/// skipping on; the image is the same either way.
pub fn render_into(scene: &Scene, params: &RenderParams, skip: bool, frame: &mut Frame) {
    let g = scene.geometry(params);
    if (frame.width, frame.height) != (g.width, g.height) {
        *frame = Frame::new(g.width, g.height);
    }
    let data = scene.trace_data();
    let codebook = &scene.labels.codebook;
    let w = g.width as usize;
    frame.rgba.par_chunks_mut(w * 4).zip(frame.ids.par_chunks_mut(w)).enumerate().for_each(|(v, (rgba, ids))| {
        for u in 0..w {
            let p = render_ray(&g, g.ray_origin(u as u32, v as u32), &data, skip, &params.shading);
            rgba[u * 4..u * 4 + 4].copy_from_slice(&[p.rgb[0], p.rgb[1], p.rgb[2], p.alpha]);
            ids[u] = codebook.label(p.label);
        }
    });
}

/// Renders a new frame.
pub fn render(scene: &Scene, params: &RenderParams, skip: bool) -> Frame {
    let mut frame = Frame::new(0, 0);
    render_into(scene, params, skip, &mut frame);
    frame
}

/// What pixel `(u, v)` sees: the hit (of its label, not its stored value),
/// for picking in the viewer.
pub fn pick(scene: &Scene, g: &ViewGeometry, u: u32, v: u32) -> Option<crate::trace::Hit> {
    let mut hit = trace(g, g.ray_origin(u, v), &scene.trace_data(), true)?;
    hit.label = scene.labels.codebook.label(hit.label);
    Some(hit)
}
