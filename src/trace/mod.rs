//! The per-pixel algorithm on the CPU, step for step what the shader
//! (`shaders/render/`) does: box intersection, the cuts' interval (see
//! `cuts`), exact voxel traversal (Amanatides and Woo) from surface to
//! surface, optionally skipping empty blocks, Phong with a headlight and
//! depth shading of each, composited front to back by opacity
//! ([`render_ray`]). One march ([`March`]) serves both surface modes: it
//! walks voxels and probes each for a visible label other than the one it
//! comes from (voxel mode), or walks the trilinear cells between voxel
//! centres and probes each for a zero crossing into a layer of the field
//! (smooth mode, see `surface`). Where the ray enters through a cut face
//! inside an object, the hit is a cap, lit with the plane's normal.
//!
//! Skipping is exact: the traversal processes plane crossings in the order
//! (t, axis), and a jump over an empty block lands in precisely the voxel the
//! plain traversal would reach at the block's exit crossing, because both use
//! the same crossing times `(k - o) * inv_dir`.
//!
//! The parts, each mirrored by a file of the shader: the ray's geometry in
//! the grid (`ray`, `ray.wgsl`), the march (`march`, `march.wgsl`), the
//! smooth probe's crossing and hit (`smooth`, `march.wgsl` and
//! `cell_hit.wgsl`), and shading (`shade`, `shade.wgsl`); here, what the
//! march reads and reports (`scene.wgsl`) and the compositing of a pixel
//! (`main.wgsl`).

mod march;
mod ray;
mod shade;
mod smooth;

pub use march::March;
pub use shade::{phong, shade, shade_linear};

use crate::labels::LabelData;
use crate::occupancy::Occupancy;
use crate::surface::SurfaceField;
use crate::view::{Shading, ViewGeometry};
use glam::Vec3;

/// What a ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The stored value hit (the label, or its code: see `labels::Codebook`).
    pub label: u16,
    pub voxel: [i32; 3],
    /// Distance (mm) from the viewing plane to the hit: where the ray
    /// enters the voxel, or meets the smooth surface.
    pub t: f32,
    /// Voxel surfaces: the axis of the face the ray entered the voxel by.
    pub axis: usize,
    /// Smooth surfaces and caps: the outward unit normal (mm space) at the
    /// hit.
    pub normal: Option<Vec3>,
    /// On a cut face (lit with the plane's normal).
    pub cap: bool,
    /// Smooth surfaces: the layer of the field crossed.
    pub layer: Option<usize>,
}

/// The per-volume data the traversal reads.
pub struct TraceData<'a> {
    pub labels: &'a LabelData,
    pub normals: &'a [[i8; 2]],
    pub occupancy: &'a Occupancy,
    /// Packed object words, two per stored value (see `ObjectTable::packed`), as
    /// in the GPU buffer.
    pub objects: &'a [u32],
    /// The smooth surface's field: present in smooth mode.
    pub field: Option<&'a SurfaceField>,
    /// Voxel surfaces lit by their entry faces, with no normals yet (a
    /// preview: see `Scene::preview`); the shader's `FACE_LIT`.
    pub face_lit: bool,
    pub dims: [i32; 3],
}

impl TraceData<'_> {
    #[inline]
    pub(super) fn visible(&self, label: u16) -> bool {
        self.objects.get(2 * label as usize).is_some_and(|w| w & (1 << 24) != 0)
    }

    /// The opacity of `label`'s object.
    #[inline]
    pub fn opacity(&self, label: u16) -> f32 {
        f32::from_bits(self.objects[2 * label as usize + 1])
    }

    #[inline]
    pub(super) fn index(&self, v: [i32; 3]) -> usize {
        let n = self.dims;
        v[0] as usize + n[0] as usize * (v[1] as usize + n[1] as usize * v[2] as usize)
    }

    /// The stored label of voxel `v` (its code in a coded map, as the GPU
    /// texture holds it and `objects` is indexed), 0 outside the volume.
    #[inline]
    pub(super) fn label_at(&self, v: [i32; 3]) -> u16 {
        if (0..3).any(|a| v[a] < 0 || v[a] >= self.dims[a]) {
            return 0;
        }
        self.labels.stored(self.index(v))
    }
}

/// Compositing stops once this much is covered (the rest shows nothing).
pub const OPAQUE_ENOUGH: f32 = 0.99;

/// What a pixel shows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pixel {
    /// The surfaces' colour composited front to back over black.
    pub rgb: [u8; 3],
    /// Coverage: 0 where nothing is hit, 255 behind an opaque surface.
    pub alpha: u8,
    /// The stored value of the first surface, whatever its opacity.
    pub label: u16,
}

/// The pixel of the ray from `origin`: every surface it crosses, front to
/// back, each adding its shaded colour by the "over" rule, until an
/// opaque one or until [`OPAQUE_ENOUGH`] is covered.
pub fn render_ray(g: &ViewGeometry, origin: Vec3, data: &TraceData, skip: bool, shading: &Shading) -> Pixel {
    let Some(mut march) = March::start(g, origin, data, skip) else {
        return Pixel::default();
    };
    let (mut color, mut alpha, mut label) = (Vec3::ZERO, 0.0f32, 0u16);
    while let Some(hit) = march.next_surface() {
        if label == 0 {
            label = hit.label;
        }
        let opacity = data.opacity(hit.label);
        color += (1.0 - alpha) * opacity * shade_linear(g, &hit, data, shading);
        alpha += (1.0 - alpha) * opacity;
        if opacity >= 1.0 || alpha >= OPAQUE_ENOUGH {
            break;
        }
        march.pass(&hit);
    }
    let c = color * 255.0;
    Pixel {
        rgb: [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8],
        alpha: (alpha * 255.0).round() as u8,
        label,
    }
}

/// Traces one ray from `origin` (voxel coordinates) to the first visible
/// surface of the scene's mode. With `skip`, empty blocks and space
/// outside the visible objects' box are jumped over.
pub fn trace(g: &ViewGeometry, origin: Vec3, data: &TraceData, skip: bool) -> Option<Hit> {
    March::start(g, origin, data, skip)?.next_surface()
}
