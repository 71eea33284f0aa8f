//! A frame's uniforms: the view, the parameters and the scene as the
//! shader's `Uniforms` (`shaders/render/uniforms.wgsl`) hold them, field
//! for field, and the pixels the frame dispatches.

use super::scene_textures::{SceneTextures, SurfaceTextures};
use crate::occupancy::BLOCK_SHIFT;
use crate::scene::Scene;
use crate::view::{RenderParams, ViewGeometry, AMBIENT_LIGHT, DEPTH_MIN};
use bytemuck::{Pod, Zeroable};

/// The shader's `Uniforms`, field for field.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Debug)]
pub(super) struct Uniforms {
    origin: [f32; 4],
    du: [f32; 4],
    dv: [f32; 4],
    dir: [f32; 4],
    inv_dir: [f32; 4],
    to_viewer: [f32; 4],
    shading: [f32; 4],
    depth: [f32; 4],
    dims: [i32; 4],
    step: [i32; 4],
    box_lo: [i32; 4],
    box_hi: [i32; 4],
    image: [u32; 4],
    blocks: [u32; 4],
    region: [u32; 4],
    surface: [f32; 4],
    spacing_z: [f32; 4],
    composite: [u32; 4],
    cut_lo: [f32; 4],
    cut_hi: [f32; 4],
    planes: [[f32; 4]; crate::cuts::MAX_CLIPS],
    plane_normals: [[f32; 4]; crate::cuts::MAX_CLIPS],
    n_planes: [u32; 4],
    /// Words of the field's pool per binding (`u32::MAX` when one holds it
    /// all), a power of two, and its log2.
    field_parts: [u32; 4],
    /// The field's pages (see [`super::field_pages::uniforms`]).
    pages: [[u32; 4]; 2],
    /// Where voxels lie in the textures (see [`super::upload::Bricks::uniforms`]).
    bricks: [[i32; 4]; 2],
    /// The box the march runs in: `box_lo` to `box_hi`, in smooth mode
    /// cut to the inside of the field's face insets
    /// (`SurfaceField::box_within_shell`).
    march_box: [[f32; 4]; 2],
}

impl Uniforms {
    /// The uniforms of a frame of view `g` (from `scene.geometry(params)`)
    /// of `scene`, whose textures and buffers `textures` hold; `skip`:
    /// jumping empty space.
    pub(super) fn new(
        g: &ViewGeometry,
        params: &RenderParams,
        scene: &Scene,
        textures: &SceneTextures,
        skip: bool,
    ) -> Self {
        let v4 = |v: glam::Vec3| [v.x, v.y, v.z, 0.0];
        let i4 = |v: [i32; 3]| [v[0], v[1], v[2], 0];
        let s = &params.shading;
        // With nothing visible, an empty box makes every ray miss at once.
        let (lo, hi) = scene.occupancy.grid_box().unwrap_or(([1; 3], [0; 3]));
        let bd = scene.occupancy.grid_block_dims;
        let (smooth, outside) = match &scene.field {
            Some(f) => (1.0, f.outside),
            None => (0.0, 0.0),
        };
        let march_box = crate::surface::march_box(scene.field.as_ref(), lo, hi, g.dims.map(|n| n + 1));
        // The cuts in the grid's coordinates: cells are voxels shifted by
        // one half in smooth mode.
        let cuts = g.cuts.shifted(0.5 * smooth);
        let mut planes = [[0.0; 4]; crate::cuts::MAX_CLIPS];
        let mut plane_normals = [[0.0; 4]; crate::cuts::MAX_CLIPS];
        for (i, &(w, d, unit)) in cuts.planes[..cuts.n_planes].iter().enumerate() {
            planes[i] = [w.x, w.y, w.z, d];
            plane_normals[i] = v4(unit);
        }
        let voxels = (g.dims[0] * g.dims[1] * g.dims[2]) as u32;
        Self {
            origin: v4(g.origin),
            du: v4(g.du),
            dv: v4(g.dv),
            dir: v4(g.dir),
            inv_dir: v4(g.inv_dir),
            to_viewer: v4(g.to_viewer),
            shading: [s.ka, s.kd, s.ks, s.ns],
            depth: [g.depth_scale, DEPTH_MIN, s.depth as u32 as f32, AMBIENT_LIGHT],
            dims: i4(g.dims),
            step: [g.step[0], g.step[1], g.step[2], g.facing_axis as i32],
            box_lo: i4(lo),
            box_hi: i4(hi),
            image: [g.width, g.height, skip as u32, (g.dims[0] + g.dims[1] + g.dims[2]) as u32 + 8],
            blocks: [
                BLOCK_SHIFT,
                bd[0] as u32,
                bd[1] as u32,
                // This frame's octant is bound alone (see `octant_stride`).
                0,
            ],
            region: region(g, scene, skip),
            surface: [smooth, outside, g.spacing.x, g.spacing.y],
            spacing_z: [g.spacing.z, 0.0, 0.0, 0.0],
            composite: [0, 0, voxels, 0],
            cut_lo: v4(cuts.lo),
            cut_hi: v4(cuts.hi),
            planes,
            plane_normals,
            n_planes: [cuts.n_planes as u32, 0, 0, 0],
            field_parts: field_parts(&textures.surface),
            pages: textures.surface.pages,
            bricks: textures.bricks.uniforms(),
            march_box: march_box.map(|[x, y, z]| [x, y, z, 0.0]),
        }
    }

    /// The pixels the frame dispatches (see [`region`]).
    pub(super) fn region(&self) -> [u32; 4] {
        self.region
    }
}

/// Words of the field's pool per binding, a power of two, and its log2
/// (`u32::MAX` when one binding holds it all).
fn field_parts(surface: &SurfaceTextures) -> [u32; 4] {
    if surface.field.len() > 1 {
        let words = surface.field_part_words as u32;
        [words, words.ilog2(), 0, 0]
    } else {
        [u32::MAX, 0, 0, 0]
    }
}

/// The pixels to dispatch: with skipping, those whose rays can meet the
/// visible objects' box (the rest is background); else the whole image.
fn region(g: &ViewGeometry, scene: &Scene, skip: bool) -> [u32; 4] {
    if !skip {
        return [0, 0, g.width, g.height];
    }
    // Smooth surfaces reach up to half a voxel beyond the visible voxels.
    let margin = scene.field.is_some() as i32;
    scene
        .occupancy
        .visible_box
        .and_then(|(lo, hi)| g.screen_rect(lo.map(|v| v - margin), hi.map(|v| v + margin)))
        .unwrap_or([0; 4])
}
