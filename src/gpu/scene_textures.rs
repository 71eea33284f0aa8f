//! The scene on the GPU: the label and normal textures (in bricks past the
//! 3D texture limit), the jump cubes of the 8 ray octants (a frame binds
//! one octant's plane), the object buffer and the smooth field (split
//! across up to [`FIELD_PARTS`] storage bindings), and their upload from a
//! scene that keeps its arrays or gives each up once it is on the GPU.
//! [`super::renderer`] binds them and draws.

use super::upload::{upload_3d, write_buffer, Borrowed, Bricks, Discarding, Slabs};
use super::GpuContext;
use crate::scene::Scene;
use std::borrow::Cow;
use std::ops::Range;

/// Textures a scene lives in on the GPU.
pub(super) struct SceneTextures {
    /// Where voxels lie in the label and normal textures.
    pub(super) bricks: Bricks,
    pub(super) label: wgpu::TextureView,
    pub(super) normal_texture: wgpu::Texture,
    pub(super) normal: wgpu::TextureView,
    /// The jump cubes of the 8 ray octants, `octant_stride` bytes apart.
    pub(super) jump_cubes: wgpu::Buffer,
    pub(super) octant_stride: u64,
    pub(super) objects: wgpu::Buffer,
    /// The smooth surface's field, two 16-bit floats a word (one word in
    /// voxel mode), in up to [`FIELD_PARTS`] buffers of `field_part_words`
    /// words each (the last shorter), each under the storage-buffer binding
    /// limit: a whole-body volume's field is several times that limit.
    pub(super) field: Vec<wgpu::Buffer>,
    pub(super) field_part_words: u64,
    pub(super) bytes: u64,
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

/// The bytes of the scene's field as the GPU holds them (a word of zeros
/// in voxel mode).
pub(super) fn field_bytes(scene: &Scene) -> &[u8] {
    match &scene.field {
        Some(f) => bytemuck::cast_slice(&f.values),
        None => &[0; 4],
    }
}

/// How `bytes` of field split under a binding `limit`: the bytes of each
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

/// The bytes of the jump cubes and of one octant's plane.
pub(super) fn jump_cube_planes(occ: &crate::occupancy::Occupancy) -> (usize, usize) {
    (occ.forward.len(), occ.plane_len())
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
            Upload::Release(s) => {
                if array.held(s) {
                    Box::new(Discarding { bytes: array.bytes_mut(s), unit })
                } else {
                    Box::new(slabs_of(array.bytes(s), unit))
                }
            }
        }
    }
}

/// The scene's arrays that go to the GPU as they are.
#[derive(Clone, Copy)]
enum VoxelArray {
    Field,
    Normals,
    JumpCubes,
}

impl VoxelArray {
    /// Whether the scene holds the array itself (not a stand-in).
    fn held(self, scene: &Scene) -> bool {
        !matches!(self, VoxelArray::Field) || scene.field.is_some()
    }

    fn bytes(self, scene: &Scene) -> &[u8] {
        match self {
            VoxelArray::Field => field_bytes(scene),
            VoxelArray::Normals => bytemuck::cast_slice(scene.normals_in_use()),
            VoxelArray::JumpCubes => &scene.occupancy.forward,
        }
    }

    /// The array's bytes, which [`VoxelArray::held`] says are the scene's.
    fn bytes_mut(self, scene: &mut Scene) -> &mut [u8] {
        match (self, &mut scene.field) {
            (VoxelArray::Field, Some(f)) => bytemuck::cast_slice_mut(&mut f.values),
            (VoxelArray::Field, None) => &mut [],
            (VoxelArray::Normals, Some(f)) => bytemuck::cast_slice_mut(&mut f.normals),
            (VoxelArray::Normals, None) => bytemuck::cast_slice_mut(&mut scene.normals.encoded),
            (VoxelArray::JumpCubes, _) => &mut scene.occupancy.forward,
        }
    }
}

/// The label texture (one byte a label up to 255, else two, as the scene
/// holds them) and its bytes.
fn upload_labels(ctx: &GpuContext, source: &mut Upload, bricks: &Bricks) -> (wgpu::Texture, u64) {
    let slice = bricks.dims[0] * bricks.dims[1];
    let (len, unit) = {
        let (bytes, unit) = source.scene().labels.labels.bytes();
        (bytes.len() as u64, unit)
    };
    let format = if unit == 1 { R8 } else { R16 };
    let texture = match source {
        Upload::Keep(s) => {
            let (bytes, unit) = s.labels.labels.bytes();
            upload_3d(ctx, "label_texture", bricks, format, unit, &mut slabs_of(bytes, unit as usize * slice))
        }
        Upload::Release(s) => {
            let (bytes, unit) = s.labels.labels.bytes_mut();
            let mut slabs = Discarding { bytes, unit: unit as usize * slice };
            upload_3d(ctx, "label_texture", bricks, format, unit, &mut slabs)
        }
    };
    (texture, len)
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
    /// Uploads the scene, in the order that holds least at once when the
    /// source is released as it goes: labels first (the CPU's two bytes a
    /// voxel become one), then the field, the normals and the jump cubes.
    pub(super) fn upload(ctx: &GpuContext, source: &mut Upload) -> Self {
        let dims = source.scene().dims();
        let bricks = Bricks::plan(dims, ctx.texture_3d_limit() as usize).expect("check_fits came first");
        let (label_tex, label_bytes) = upload_labels(ctx, source, &bricks);
        source.release(Scene::release_labels);
        let (field, field_part_words) = Self::upload_field(ctx, source);
        source.release(Scene::release_field);
        let normal_bytes = VoxelArray::Normals.bytes(source.scene()).len() as u64;
        let normal_tex = if normal_bytes == 0 {
            // A preview (no normals yet): the smallest texture, never read.
            normal_placeholder(ctx)
        } else {
            normal_texture(ctx, &bricks, &mut *source.slabs(VoxelArray::Normals, 2 * dims[0] * dims[1]))
        };
        source.release(Scene::release_normals);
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
        let cubes = jump_cube_planes(&source.scene().occupancy);
        write_jump_cubes(ctx, &jump_cubes, &mut *source.slabs(VoxelArray::JumpCubes, 1), cubes, octant_stride);
        let scene = source.scene();
        let packed = scene.packed_objects();
        let objects = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("objects"),
            size: (packed.len().max(1) * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        ctx.queue.write_buffer(&objects, 0, bytemuck::cast_slice(packed));
        source.release(Scene::release_jump_cubes);
        let field_size: u64 = field.iter().map(|b| b.size()).sum();
        let bytes = label_bytes + normal_bytes + jump_cubes.size() + field_size;
        let view = |t: &wgpu::Texture| t.create_view(&Default::default());
        Self {
            bricks,
            label: view(&label_tex),
            normal: view(&normal_tex),
            normal_texture: normal_tex,
            jump_cubes,
            octant_stride,
            objects,
            field,
            field_part_words,
            bytes,
        }
    }

    /// Takes a new normal texture (bind groups made before name the old).
    pub(super) fn set_normals(&mut self, texture: wgpu::Texture) {
        let old = self.normal_texture.size();
        let bytes = |e: wgpu::Extent3d| 2 * e.width as u64 * e.height as u64 * e.depth_or_array_layers as u64;
        self.bytes = self.bytes - bytes(old) + bytes(texture.size());
        self.normal = texture.create_view(&Default::default());
        self.normal_texture = texture;
    }

    /// Takes new field buffers of `part_words` words each (bind groups made
    /// before name the old).
    pub(super) fn set_field(&mut self, field: Vec<wgpu::Buffer>, part_words: u64) {
        let size = |f: &[wgpu::Buffer]| f.iter().map(|b| b.size()).sum::<u64>();
        self.bytes = self.bytes - size(&self.field) + size(&field);
        (self.field, self.field_part_words) = (field, part_words);
    }

    /// The field buffers of the scene's smooth surface (one word when there
    /// is none), and the words each holds (see [`field_split`]).
    pub(super) fn upload_field(ctx: &GpuContext, source: &mut Upload) -> (Vec<wgpu::Buffer>, u64) {
        let len = field_bytes(source.scene()).len();
        field_buffers(ctx, &mut *source.slabs(VoxelArray::Field, 1), len)
    }
}

/// A refined scene's smooth field and normals, uploaded apart from the
/// renderer's scene (on the viewer's refinement thread) for
/// [`super::renderer::GpuRenderer::take_surface`].
pub struct SurfaceTextures {
    pub(super) field: Vec<wgpu::Buffer>,
    pub(super) field_part_words: u64,
    pub(super) normal_texture: wgpu::Texture,
}

impl SurfaceTextures {
    /// Uploads `field` (the bytes of a smooth field, or a word of zeros in
    /// voxel mode) and `normals` for a volume of `dims`, giving the
    /// normals' memory back slab by slab when `release`.
    pub(super) fn upload(ctx: &GpuContext, dims: [usize; 3], field: &[u8], normals: &mut [u8], release: bool) -> Self {
        let bricks = Bricks::plan(dims, ctx.texture_3d_limit() as usize).expect("the volume is on the GPU already");
        let (field, field_part_words) = field_buffers(ctx, &mut slabs_of(field, 1), field.len());
        let unit = 2 * dims[0] * dims[1];
        let normal_texture = if release {
            normal_texture(ctx, &bricks, &mut Discarding { bytes: normals, unit })
        } else {
            normal_texture(ctx, &bricks, &mut slabs_of(normals, unit))
        };
        Self { field, field_part_words, normal_texture }
    }
}

/// `len` bytes of field from `field` in buffers under the binding limit
/// (see [`field_split`]), and the words each holds.
fn field_buffers(ctx: &GpuContext, field: &mut dyn Slabs, len: usize) -> (Vec<wgpu::Buffer>, u64) {
    let (part_bytes, _) = field_split(len as u64, ctx.storage_binding_limit());
    let buffers = (0..len)
        .step_by(part_bytes as usize)
        .map(|start| {
            let part = (len - start).min(part_bytes as usize);
            let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("field"),
                size: part.next_multiple_of(4) as u64,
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
