//! The scene on the GPU: the label texture (in bricks past the 3D texture
//! limit), the jump cubes of the 8 ray octants (a frame binds one octant's
//! plane), the object buffer, and the surface: the smooth field in pages
//! and their normals (see [`super::field_pages`]; the pool split
//! across up to [`FIELD_PARTS`] storage bindings), or the voxel normals;
//! and their upload from a scene that keeps its arrays or gives each up
//! once it is on the GPU. [`super::renderer`] binds them and draws.

use super::field_pages::{table_bytes, uniforms, NormalPages};
use super::upload::{upload_3d, write_buffer, Borrowed, Bricks, Discarding, Slabs};
use super::GpuContext;
use crate::labels::LabelVolume;
use crate::scene::{Refined, Scene};
use crate::surface::pages::FieldPages;
use crate::surface::SurfaceField;
use anyhow::{bail, Result};
use std::borrow::Cow;
use std::ops::Range;

/// Textures a scene lives in on the GPU.
pub(super) struct SceneTextures {
    /// Where voxels lie in the label and voxel normal textures.
    pub(super) bricks: Bricks,
    pub(super) label: wgpu::TextureView,
    /// The jump cubes of the 8 ray octants, `octant_stride` bytes apart.
    pub(super) jump_cubes: wgpu::Buffer,
    pub(super) octant_stride: u64,
    pub(super) objects: wgpu::Buffer,
    pub(super) surface: SurfaceTextures,
    /// `Scene::field_version` of the field in `surface`.
    pub(super) field_version: u64,
    /// Of the labels, jump cubes and objects (the surface counts its own).
    bytes: u64,
}

/// Bytes between the jump cubes of two ray octants in their buffer: room
/// for either grid's blocks (cells: one block more), at the adapter's
/// offset alignment. A frame binds one octant's window, so whole-body
/// volumes stay under the storage-buffer binding limit.
pub(super) fn octant_stride(ctx: &GpuContext, occ: &crate::occupancy::Occupancy) -> u64 {
    let align = ctx.device.limits().min_storage_buffer_offset_alignment.max(4) as u64;
    let blocks = occ.cell_block_dims().iter().product::<usize>().max(occ.plane_len());
    (blocks as u64).next_multiple_of(align)
}

/// The most storage buffers the smooth field is split into (the shader's
/// `field_words` to `field_words_3`).
pub const FIELD_PARTS: usize = 4;

/// How `bytes` of the field's pool split under a binding `limit`: the bytes of each
/// part (a power of two of words, which the shader's `field_word` divides
/// by with a shift) and how many parts.
pub(super) fn field_split(bytes: u64, limit: u64) -> (u64, usize) {
    let words = (limit / 4).max(1);
    let part = 4 * (1u64 << words.ilog2());
    if bytes <= part {
        return (bytes.next_multiple_of(4).max(4), 1);
    }
    (part, bytes.div_ceil(part) as usize)
}

/// Writes the jump cubes (`cubes`, planes of `plane` bytes), one kept
/// octant's plane at each stride.
pub(super) fn write_jump_cubes(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    cubes: &mut dyn Slabs,
    (len, plane): (usize, usize),
    stride: u64,
) {
    for slot in 0..len / plane.max(1) {
        let mut octant = Offset { inner: &mut *cubes, by: slot * plane };
        write_buffer(ctx, buffer, slot as u64 * stride, &mut octant, plane);
    }
}

/// Writes the jump cubes of `occ`, whose planes are made on demand (see
/// `Occupancy::planes_on_demand`): one at a time, each at its stride.
pub(super) fn write_planes_on_demand(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    occ: &crate::occupancy::Occupancy,
    stride: u64,
) {
    let mut plane = vec![0u8; occ.plane_len()];
    for slot in 0..occ.kept_octants().len() {
        occ.plane_into(slot, &mut plane);
        write_buffer(ctx, buffer, slot as u64 * stride, &mut slabs_of(&plane, 1), plane.len());
    }
}

/// The bytes of the jump cubes and of one octant's plane.
pub(super) fn jump_cube_planes(occ: &crate::occupancy::Occupancy) -> (usize, usize) {
    (occ.planes_len(), occ.plane_len())
}

/// The slabs of `inner` from `by` units on.
struct Offset<'a> {
    inner: &'a mut dyn Slabs,
    by: usize,
}

impl Slabs for Offset<'_> {
    fn slab(&self, r: Range<usize>) -> Cow<'_, [u8]> {
        self.inner.slab(r.start + self.by..r.end + self.by)
    }

    fn uploaded(&mut self, r: Range<usize>) {
        self.inner.uploaded(r.start + self.by..r.end + self.by);
    }
}

/// Borrowed bytes as slabs of `unit` bytes.
pub(super) fn slabs_of(bytes: &[u8], unit: usize) -> Borrowed<'_> {
    Borrowed { bytes, unit }
}

/// The scene an upload reads, and whether it drops each voxel array once
/// that is on the GPU.
pub(super) enum Upload<'a> {
    Keep(&'a Scene),
    Release(&'a mut Scene),
}

impl Upload<'_> {
    pub(super) fn scene(&self) -> &Scene {
        match self {
            Upload::Keep(s) => s,
            Upload::Release(s) => s,
        }
    }

    fn release(&mut self, part: fn(&mut Scene)) {
        if let Upload::Release(s) = self {
            part(s);
        }
    }

    /// One of the scene's arrays as slabs of `unit` bytes: when releasing,
    /// each slab's memory goes back to the system once on the GPU.
    fn slabs(&mut self, array: VoxelArray, unit: usize) -> Box<dyn Slabs + '_> {
        match self {
            Upload::Keep(s) => Box::new(slabs_of(array.bytes(s), unit)),
            Upload::Release(s) => Box::new(Discarding { bytes: array.bytes_mut(s), unit }),
        }
    }
}

/// The scene's arrays that go to the GPU as they are.
#[derive(Clone, Copy)]
enum VoxelArray {
    Normals,
    JumpCubes,
}

impl VoxelArray {
    fn bytes(self, scene: &Scene) -> &[u8] {
        match self {
            VoxelArray::Normals => bytemuck::cast_slice(&scene.normals.encoded),
            VoxelArray::JumpCubes => &scene.occupancy.forward,
        }
    }

    fn bytes_mut(self, scene: &mut Scene) -> &mut [u8] {
        match self {
            VoxelArray::Normals => bytemuck::cast_slice_mut(&mut scene.normals.encoded),
            VoxelArray::JumpCubes => &mut scene.occupancy.forward,
        }
    }
}

/// A scene's label texture, uploaded ahead of the rest (while `render`
/// makes the smooth field).
pub struct LabelTexture {
    texture: wgpu::Texture,
    bytes: u64,
    dims: [usize; 3],
}

impl LabelTexture {
    /// Uploads `labels`; `None` where the volume does not fit the 3D
    /// texture limit even in bricks (the renderer says so when made).
    pub fn upload(ctx: &GpuContext, labels: &LabelVolume) -> Option<Self> {
        let dims = labels.dims.as_array();
        let bricks = Bricks::plan(dims, ctx.texture_3d_limit() as usize)?;
        let texture = label_texture(ctx, &bricks, labels);
        Some(Self { texture, bytes: labels.labels.bytes().0.len() as u64, dims })
    }
}

/// What of a scene was uploaded ahead of the rest, if anything: its labels
/// and its smooth surface.
#[derive(Default)]
pub struct Ahead {
    pub labels: Option<LabelTexture>,
    pub surface: Option<SurfaceTextures>,
}

/// The label texture (one byte a label up to 255, else two, as the scene
/// holds them) and its bytes.
fn upload_labels(ctx: &GpuContext, source: &mut Upload, bricks: &Bricks) -> (wgpu::Texture, u64) {
    let len = source.scene().labels.labels.bytes().0.len() as u64;
    let texture = match source {
        Upload::Keep(s) => label_texture(ctx, bricks, &s.labels),
        Upload::Release(s) => {
            let (bytes, unit) = s.labels.labels.bytes_mut();
            let mut slabs = Discarding { bytes, unit: unit as usize * bricks.dims[0] * bricks.dims[1] };
            upload_3d(ctx, "label_texture", bricks, label_format(unit), unit, &mut slabs)
        }
    };
    (texture, len)
}

/// The label texture of `labels`, laid out by `bricks`.
fn label_texture(ctx: &GpuContext, bricks: &Bricks, labels: &LabelVolume) -> wgpu::Texture {
    let (bytes, unit) = labels.labels.bytes();
    let slice = unit as usize * bricks.dims[0] * bricks.dims[1];
    upload_3d(ctx, "label_texture", bricks, label_format(unit), unit, &mut slabs_of(bytes, slice))
}

/// The texel format of labels of `unit` bytes.
fn label_format(unit: u32) -> wgpu::TextureFormat {
    if unit == 1 {
        R8
    } else {
        R16
    }
}

/// The normal texture, laid out by `bricks`, filled from `normals`.
pub(super) fn normal_texture(ctx: &GpuContext, bricks: &Bricks, normals: &mut dyn Slabs) -> wgpu::Texture {
    upload_3d(ctx, "normal_texture", bricks, NORMALS, 2, normals)
}

/// A one-texel normal texture, for a scene that has no normals yet.
fn normal_placeholder(ctx: &GpuContext) -> wgpu::Texture {
    let one = Bricks::plan([1; 3], 1).expect("one texel fits");
    normal_texture(ctx, &one, &mut slabs_of(&[0; 2], 2))
}

const NORMALS: wgpu::TextureFormat = wgpu::TextureFormat::Rg8Snorm;
const R8: wgpu::TextureFormat = wgpu::TextureFormat::R8Uint;
const R16: wgpu::TextureFormat = wgpu::TextureFormat::R16Uint;

impl SceneTextures {
    /// Uploads the scene (but what was uploaded `ahead`), in the order
    /// that holds least at once when the source is released as it goes:
    /// labels first, then the surface and the jump cubes. Fails when the
    /// smooth field's pages do not fit the adapter.
    pub(super) fn upload(ctx: &GpuContext, source: &mut Upload, ahead: Ahead) -> Result<Self> {
        let dims = source.scene().dims();
        let bricks = Bricks::plan(dims, ctx.texture_3d_limit() as usize).expect("check_fits came first");
        let (label_tex, label_bytes) = match ahead.labels {
            Some(t) if t.dims == dims => (t.texture, t.bytes),
            _ => upload_labels(ctx, source, &bricks),
        };
        source.release(Scene::release_labels);
        let surface = match ahead.surface {
            Some(surface) if surface.smooth && source.scene().field.is_some() => {
                source.release(Scene::release_field);
                source.release(Scene::release_normals);
                surface
            }
            _ => SurfaceTextures::of_scene(ctx, source, &bricks)?,
        };
        let octant_stride = octant_stride(ctx, &source.scene().occupancy);
        // The kept octants' planes (all 8 unless the scene renders known
        // views only).
        let planes = source.scene().occupancy.octants.count_ones().max(1) as u64;
        let jump_cubes = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("jump_cubes"),
            size: planes * octant_stride,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let occ = &source.scene().occupancy;
        if occ.planes_pending() {
            write_planes_on_demand(ctx, &jump_cubes, occ, octant_stride);
        } else {
            let cubes = jump_cube_planes(occ);
            write_jump_cubes(ctx, &jump_cubes, &mut *source.slabs(VoxelArray::JumpCubes, 1), cubes, octant_stride);
        }
        let scene = source.scene();
        let packed = scene.packed_objects();
        let objects = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("objects"),
            size: (packed.len().max(1) * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        ctx.queue.write_buffer(&objects, 0, bytemuck::cast_slice(packed));
        let field_version = scene.field_version();
        source.release(Scene::release_jump_cubes);
        Ok(Self {
            bricks,
            label: label_tex.create_view(&Default::default()),
            bytes: label_bytes + jump_cubes.size() + objects.size(),
            jump_cubes,
            octant_stride,
            objects,
            surface,
            field_version,
        })
    }

    /// The bytes the scene takes on the GPU.
    pub(super) fn bytes(&self) -> u64 {
        self.bytes + self.surface.bytes()
    }
}

/// The surface a scene's frames read: the smooth field's and its normals'
/// pages and the page table, or (voxel mode, one word of field and table)
/// the voxel normals. Uploaded with the scene, or apart from the renderer (on
/// the viewer's refinement thread) for
/// [`super::renderer::GpuRenderer::take_surface`].
pub struct SurfaceTextures {
    /// The pool of the field's pages (then its normals', where they are
    /// not apart) in up to [`FIELD_PARTS`] buffers of `field_part_words`
    /// words each (the last shorter), each under the storage-buffer
    /// binding limit.
    pub(super) field: Vec<wgpu::Buffer>,
    pub(super) field_part_words: u64,
    /// The pool of the normals' pages, where it is apart (else one word).
    pub(super) normals: wgpu::Buffer,
    pub(super) normals_apart: bool,
    pub(super) page_table: wgpu::Buffer,
    /// The shader's `u.pages` and `u.table_at`.
    pub(super) pages: [[u32; 4]; 2],
    /// The voxel normals (laid out by the scene's bricks), or a one-texel
    /// placeholder (smooth mode, a preview).
    pub(super) normal_texture: wgpu::Texture,
    pub(super) normal: wgpu::TextureView,
    /// Whether this is a smooth field's.
    pub(super) smooth: bool,
}

impl SurfaceTextures {
    /// The scene's surface, dropping the arrays it came from when the
    /// source is released.
    fn of_scene(ctx: &GpuContext, source: &mut Upload, bricks: &Bricks) -> Result<Self> {
        let dims = source.scene().dims();
        let surface = if let Some(field) = &source.scene().field {
            let surface = Self::of_field(ctx, field, dims)?;
            source.release(Scene::release_field);
            source.release(Scene::release_normals);
            surface
        } else if source.scene().normals.encoded.is_empty() {
            // A preview (no normals yet).
            Self::voxel(ctx, None)
        } else {
            let slabs = &mut *source.slabs(VoxelArray::Normals, 2 * dims[0] * dims[1]);
            Self::voxel(ctx, Some(normal_texture(ctx, bricks, slabs)))
        };
        source.release(Scene::release_normals);
        Ok(surface)
    }

    /// The surface of `field` (of a `dims` volume): its pages and its
    /// normals'; fails where they do not fit the adapter.
    pub fn of_field(ctx: &GpuContext, field: &SurfaceField, dims: [usize; 3]) -> Result<Self> {
        let normals = Self::normal_pages(ctx, field, dims);
        check_field_fits(ctx, field, &normals, dims)?;
        Ok(Self::smooth(ctx, &field.pages, normals))
    }

    /// The pages of `field`'s normals as the GPU takes them: in a buffer
    /// of their own, or after the field's pool where they do not fit one.
    fn normal_pages(ctx: &GpuContext, field: &SurfaceField, dims: [usize; 3]) -> NormalPages {
        let normals = NormalPages::build(field, dims);
        if normals.pool.len() as u64 * 2 > ctx.storage_binding_limit() {
            return normals.after(field.pages.pool.len());
        }
        normals
    }

    /// [`SurfaceTextures::of_field`] for a refinement's field, whose
    /// normals go from the CPU once in pages, before the GPU's copies are
    /// made (see [`Refined::normals_on_gpu`]): a whole-body viewer's peak
    /// then holds them once.
    pub fn of_refined_field(ctx: &GpuContext, done: &mut Refined, dims: [usize; 3]) -> Result<Option<Self>> {
        let (Some(field), _) = done.surface_arrays() else { return Ok(None) };
        let normals = Self::normal_pages(ctx, field, dims);
        check_field_fits(ctx, field, &normals, dims)?;
        done.normals_on_gpu();
        let (Some(field), _) = done.surface_arrays() else { unreachable!("the field is still there") };
        Ok(Some(ctx.checked("uploading the surfaces", || Self::smooth(ctx, &field.pages, normals))?))
    }

    /// A smooth field's pages and its normals'. Normals in a buffer of
    /// their own go first, and their CPU copy then (on lavapipe the GPU's
    /// lives in host memory beside it).
    pub(super) fn smooth(ctx: &GpuContext, pages: &FieldPages, mut normals: NormalPages) -> Self {
        let apart = normals.apart();
        let normal_buffer = match apart {
            true => words_buffer(ctx, "normal_pages", &[bytemuck::cast_slice(&normals.pool)]),
            false => words_buffer(ctx, "normal_pages", &[&[0; 4]]),
        };
        if apart {
            normals.pool = Vec::new();
        }
        let field_pool: &[u8] = bytemuck::cast_slice(&pages.pool);
        let pool = [field_pool, bytemuck::cast_slice(&normals.pool)];
        let len = pool.iter().map(|p| p.len()).sum();
        let (field, field_part_words) = field_buffers(ctx, &mut Chained { parts: pool }, len);
        let normal_texture = normal_placeholder(ctx);
        let parts = [bytemuck::cast_slice(&pages.table), bytemuck::cast_slice(&normals.entries)];
        let page_table = words_buffer(ctx, "page_table", &parts);
        let normal = normal_texture.create_view(&Default::default());
        Self {
            field,
            field_part_words,
            normals: normal_buffer,
            normals_apart: apart,
            page_table,
            pages: uniforms(pages),
            normal_texture,
            normal,
            smooth: true,
        }
    }

    /// Voxel surfaces lit by `normals` (`None`: a preview, lit by faces).
    pub(super) fn voxel(ctx: &GpuContext, normals: Option<wgpu::Texture>) -> Self {
        let normal_texture = normals.unwrap_or_else(|| normal_placeholder(ctx));
        let word = |label| words_buffer(ctx, label, &[&[0; 4]]);
        Self {
            field: vec![word("field")],
            field_part_words: 1,
            normals: word("normal_pages"),
            normals_apart: true,
            page_table: word("page_table"),
            pages: [[0; 4]; 2],
            normal: normal_texture.create_view(&Default::default()),
            normal_texture,
            smooth: false,
        }
    }

    /// A scene's field (smooth mode) or voxel normals (none: a preview's
    /// placeholder), for a volume of `dims`; the voxel normals laid out in
    /// bricks under the texture limit.
    pub(super) fn upload(
        ctx: &GpuContext,
        dims: [usize; 3],
        field: Option<&SurfaceField>,
        normals: &[[i8; 2]],
    ) -> Result<Self> {
        if let Some(field) = field {
            return Self::of_field(ctx, field, dims);
        }
        if normals.is_empty() {
            return Ok(Self::voxel(ctx, None));
        }
        let bricks = Bricks::plan(dims, ctx.texture_3d_limit() as usize).expect("the volume is on the GPU already");
        let slice = 2 * dims[0] * dims[1];
        Ok(Self::voxel(ctx, Some(normal_texture(ctx, &bricks, &mut slabs_of(bytemuck::cast_slice(normals), slice)))))
    }

    /// Whether the normal texture is a preview's placeholder (for a
    /// volume laid out by `bricks`).
    pub(super) fn is_placeholder(&self, bricks: &Bricks) -> bool {
        !self.smooth && self.normal_texture.size() != bricks.extent()
    }

    /// The bytes it takes on the GPU.
    pub(super) fn bytes(&self) -> u64 {
        let e = self.normal_texture.size();
        let normals = 2 * e.width as u64 * e.height as u64 * e.depth_or_array_layers as u64;
        self.field.iter().map(|b| b.size()).sum::<u64>() + self.normals.size() + self.page_table.size() + normals
    }
}

/// Fails with a line naming the limit when the pool of `field`'s pages (and
/// its `normals`', where they follow) or its page table does not fit the
/// adapter.
fn check_field_fits(ctx: &GpuContext, field: &SurfaceField, normals: &NormalPages, dims: [usize; 3]) -> Result<()> {
    let binding = ctx.storage_binding_limit();
    let [x, y, z] = dims;
    let after = if normals.apart() { 0 } else { normals.pool.len() };
    let pool = (field.pages.pool.len() + after) as u64 * 2;
    let table = table_bytes(dims, field.layers);
    if field_split(pool, binding).1 > FIELD_PARTS || table > binding {
        bail!(
            "the smooth surface of a {x} x {y} x {z} volume needs {} of pages and {} of page table, over this GPU's {FIELD_PARTS} storage buffers of {} ({}); use --surface voxel or --cpu",
            size(pool),
            size(table),
            size(binding),
            ctx.adapter
        );
    }
    Ok(())
}

/// Byte arrays one after the other, as slabs of one byte.
struct Chained<'a> {
    parts: [&'a [u8]; 2],
}

impl Slabs for Chained<'_> {
    fn slab(&self, r: Range<usize>) -> Cow<'_, [u8]> {
        let [a, b] = self.parts;
        if r.end <= a.len() {
            Cow::Borrowed(&a[r])
        } else if r.start >= a.len() {
            Cow::Borrowed(&b[r.start - a.len()..r.end - a.len()])
        } else {
            Cow::Owned([&a[r.start..], &b[..r.end - a.len()]].concat())
        }
    }
}

/// `bytes` in MiB, or KiB below one.
fn size(bytes: u64) -> String {
    if bytes >= 1 << 20 {
        format!("{} MiB", bytes >> 20)
    } else {
        format!("{} KiB", bytes.div_ceil(1 << 10))
    }
}

/// A storage buffer holding `parts` one after the other (each a multiple
/// of 4 bytes).
fn words_buffer(ctx: &GpuContext, label: &str, parts: &[&[u8]]) -> wgpu::Buffer {
    let len: usize = parts.iter().map(|p| p.len()).sum();
    let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: len.max(4) as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut at = 0;
    for bytes in parts {
        write_buffer(ctx, &buffer, at as u64, &mut slabs_of(bytes, 1), bytes.len());
        at += bytes.len();
    }
    buffer
}

/// `len` bytes of field from `field` in buffers under the binding limit
/// (see [`field_split`]), and the words each holds.
fn field_buffers(ctx: &GpuContext, field: &mut dyn Slabs, len: usize) -> (Vec<wgpu::Buffer>, u64) {
    let (part_bytes, _) = field_split(len as u64, ctx.storage_binding_limit());
    let buffers = (0..len.max(1))
        .step_by(part_bytes as usize)
        .map(|start| {
            let part = (len - start.min(len)).min(part_bytes as usize);
            let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("field"),
                size: part.next_multiple_of(4).max(4) as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            write_buffer(ctx, &buffer, 0, &mut Offset { inner: &mut *field, by: start }, part);
            buffer
        })
        .collect();
    (buffers, part_bytes / 4)
}

#[cfg(test)]
mod tests {
    use super::field_split;

    #[test]
    fn field_parts_are_powers_of_two_of_words_under_the_limit_and_cover_the_field() {
        for (bytes, limit) in
            [(10u64, 1u64 << 27), (1 << 27, 1 << 27), ((1 << 27) + 4, 1 << 27), (1000, 100), (999, 160)]
        {
            let (part, parts) = field_split(bytes, limit);
            let words = part / 4;
            assert!(words.is_power_of_two() || parts == 1, "{bytes} under {limit}: {words} words a part");
            assert!(part <= limit.max(4) || parts == 1, "{bytes} under {limit}: parts of {part}");
            assert!(part * parts as u64 >= bytes && part * (parts as u64 - 1) < bytes, "{bytes}: {parts} of {part}");
        }
        // 128 MiB on lavapipe: 2^25 words, the whole binding.
        assert_eq!(field_split(472 << 20, 1 << 27), (1 << 27, 4));
        // A limit that is no power of two: the power of two below it.
        assert_eq!(field_split(1000, 100).0, 64);
    }
}
