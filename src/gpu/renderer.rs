//! The GPU renderer: the scene's textures and buffers (made by
//! [`super::scene_textures`]) bound with the frame's uniforms (made by
//! [`super::uniforms`]), and one compute pass per frame
//! (`shaders/render/`) writing a colour and a label-id storage texture.
//! `render` reads them back; the viewer shows the colour texture directly.

use super::field_pages;
use super::scene_textures::{
    jump_cube_planes, normal_texture, octant_stride, slabs_of, write_jump_cubes, write_planes_on_demand, Ahead,
    LabelTexture, SceneTextures, SurfaceTextures, Upload,
};
use super::shader::{PipelineKey, Shader};
use super::uniforms::Uniforms;
use super::upload::{write_3d, Bricks};
use super::GpuContext;
use crate::frame::Frame;
use crate::labels::Codebook;
use crate::scene::Scene;
use crate::view::{RenderParams, ViewGeometry};
use anyhow::{bail, Result};

const WORKGROUP: u32 = 8;

/// How many image sizes keep their targets.
const MAX_TARGETS: usize = 2;

/// Output textures and read-back buffers for one image size.
struct Targets {
    /// Which targets these are: a new number whenever targets are made, so
    /// that the viewer knows when to point egui at a new texture.
    serial: u64,
    width: u32,
    height: u32,
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    ids: wgpu::Texture,
    bind_group: wgpu::BindGroup,
    color_readback: wgpu::Buffer,
    ids_readback: wgpu::Buffer,
    padded_row: u32,
    /// Opaque black colour rows and zero id rows, `padded_row` apart.
    background: wgpu::Buffer,
    zeros: wgpu::Buffer,
}

pub struct GpuRenderer {
    shader: Shader,
    uniforms: wgpu::Buffer,
    scene: SceneTextures,
    /// The targets of the last [`MAX_TARGETS`] image sizes, the last
    /// frame's first: the viewer's level of detail and `bench
    /// --also-size` switch sizes every frame without making new textures.
    targets: Vec<Targets>,
    /// The serial of the next targets made.
    next_serial: u64,
    /// Whether frames write the id image (see [`GpuRenderer::ids`]).
    ids: bool,
    /// The labels of the stored values the id image holds, fixed per
    /// volume (a scene may have released its values).
    codebook: Codebook,
}

/// The bind group entry of field part `k` (the first part past the last).
fn field_entry(binding: u32, parts: &[wgpu::Buffer], k: usize) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource: parts.get(k).unwrap_or(&parts[0]).as_entire_binding() }
}

/// A 2D target a compute pass writes and the frame is read back or shown
/// from (the floor pass makes its own alike).
pub(super) fn target_texture(
    ctx: &GpuContext,
    label: &str,
    width: u32,
    height: u32,
    format: wgpu::TextureFormat,
) -> wgpu::Texture {
    ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::STORAGE_BINDING
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_SRC
            | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    })
}

impl GpuRenderer {
    /// Uploads the scene. Fails with a clear message when the volume is
    /// larger than the adapter's 3D texture limit.
    pub fn new(ctx: &GpuContext, scene: &Scene) -> Result<Self> {
        Self::with_shader(ctx, Shader::new(ctx), scene, true)
    }

    /// [`GpuRenderer::new`] for frames that leave the id image out (see
    /// [`GpuRenderer::ids`]).
    pub fn without_ids(ctx: &GpuContext, scene: &Scene) -> Result<Self> {
        Self::with_shader(ctx, Shader::new(ctx), scene, false)
    }

    /// [`GpuRenderer::new`] with a shader made before (its pipelines kept),
    /// for frames writing the id image or not.
    pub fn with_shader(ctx: &GpuContext, shader: Shader, scene: &Scene, ids: bool) -> Result<Self> {
        Self::check_fits(ctx, scene)?;
        ctx.checked("creating the renderer", || Self::create(ctx, shader, Ahead::default(), Upload::Keep(scene), ids))?
    }

    /// Whether frames write the id image, each pixel's label (`render
    /// --ids`, picking in tests): frames only looked at leave it out, as
    /// its store costs a software implementation 4-8 % of a voxel frame.
    /// Without it, [`GpuRenderer::read_back`] gives ids of 0.
    pub fn ids(&self) -> bool {
        self.ids
    }

    /// Whether later frames write the id image: the viewer draws without it
    /// and draws a frame again with it when one is read back.
    pub fn set_ids(&mut self, ids: bool) {
        self.ids = ids;
    }

    /// [`GpuRenderer::new`], dropping each of the scene's voxel arrays once
    /// it is on the GPU (see [`Scene::release_labels`]), so that a
    /// whole-body volume is not held twice at the peak.
    pub fn new_releasing(ctx: &GpuContext, scene: &mut Scene) -> Result<Self> {
        Self::releasing_with(ctx, Shader::new(ctx), None, None, scene, true)
    }

    /// [`GpuRenderer::new_releasing`] with a shader made before, and the
    /// scene's labels and surface where uploaded before, for frames
    /// writing the id image or not.
    pub fn releasing_with(
        ctx: &GpuContext,
        shader: Shader,
        labels: Option<LabelTexture>,
        surface: Option<SurfaceTextures>,
        scene: &mut Scene,
        ids: bool,
    ) -> Result<Self> {
        Self::check_fits(ctx, scene)?;
        let ahead = Ahead { labels, surface };
        ctx.checked("creating the renderer", || Self::create(ctx, shader, ahead, Upload::Release(scene), ids))?
    }

    /// Gives up the scene, keeping the shader and its pipelines.
    pub fn into_shader(self) -> Shader {
        self.shader
    }

    /// Takes another scene (another volume), keeping the shader and its
    /// pipelines: what `batch` does between volumes. Fails like
    /// [`GpuRenderer::new`] when the volume does not fit the adapter.
    pub fn replace_scene(&mut self, ctx: &GpuContext, scene: &Scene) -> Result<()> {
        Self::check_fits(ctx, scene)?;
        // The bind group names the old textures: new targets with the new.
        self.targets.clear();
        ctx.checked("uploading the volume", || -> Result<()> {
            self.scene = SceneTextures::upload(ctx, &mut Upload::Keep(scene), Ahead::default())?;
            self.shader.pipeline(ctx, PipelineKey::of(scene, &self.scene, false, self.ids));
            Ok(())
        })?
    }

    /// Fails when the volume cannot fit the adapter's 3D texture limit even
    /// in bricks (see [`Bricks::plan`]), or its skip structure or smooth
    /// field the storage buffer bindings.
    fn check_fits(ctx: &GpuContext, scene: &Scene) -> Result<()> {
        let limit = ctx.texture_3d_limit() as usize;
        let dims = scene.dims();
        if Bricks::plan(dims, limit).is_none() {
            bail!(
                "the volume is {} x {} x {} voxels, larger than this GPU's 3D texture limit of {limit} per side can hold even in bricks ({}); use --cpu",
                dims[0], dims[1], dims[2], ctx.adapter
            );
        }
        let stride = octant_stride(ctx, &scene.occupancy);
        if stride > ctx.storage_binding_limit() {
            bail!(
                "the skip structure of a {} x {} x {} volume needs {} MiB per ray octant, over this GPU's storage buffer limit of {} MiB ({}); use --cpu",
                dims[0],
                dims[1],
                dims[2],
                stride >> 20,
                ctx.storage_binding_limit() >> 20,
                ctx.adapter
            );
        }
        Self::check_field_fits(ctx, scene)
    }

    /// Fails when the page table of the scene's smooth field cannot fit a
    /// storage buffer binding on this adapter (its pool and its normals'
    /// are checked as they go up: see `SurfaceTextures::of_field`).
    fn check_field_fits(ctx: &GpuContext, scene: &Scene) -> Result<()> {
        match &scene.field {
            Some(f) => Self::check_page_table(ctx, scene.dims(), f.layers),
            None => Ok(()),
        }
    }

    /// Fails when the page table of a smooth field of `layers` layers for
    /// a `dims` volume needs more than one storage buffer binding on this
    /// adapter.
    pub fn check_page_table(ctx: &GpuContext, dims: [usize; 3], layers: usize) -> Result<()> {
        let limit = ctx.storage_binding_limit();
        let bytes = field_pages::table_bytes(dims, layers);
        if bytes > limit {
            bail!(
                "the smooth surface of a {} x {} x {} volume needs a page table of {} MiB, over this GPU's storage buffer limit of {} MiB ({}); use --surface voxel or --cpu",
                dims[0],
                dims[1],
                dims[2],
                bytes >> 20,
                limit >> 20,
                ctx.adapter
            );
        }
        Ok(())
    }

    fn create(ctx: &GpuContext, shader: Shader, ahead: Ahead, mut source: Upload, ids: bool) -> Result<Self> {
        let device = &ctx.device;
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("uniforms"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let textures = SceneTextures::upload(ctx, &mut source, ahead)?;
        let scene = source.scene();
        let codebook = scene.labels.codebook.clone();
        let mut renderer =
            Self { shader, uniforms, scene: textures, targets: Vec::new(), next_serial: 0, ids, codebook };
        renderer.shader.pipeline(ctx, PipelineKey::of(scene, &renderer.scene, false, ids));
        Ok(renderer)
    }

    /// How many storage buffers hold the smooth field's pool (see
    /// [`super::scene_textures::FIELD_PARTS`]).
    pub fn field_bindings(&self) -> usize {
        self.scene.surface.field.len()
    }

    /// Whether the smooth normals have a storage buffer of their own (see
    /// `field_pages`), rather than following the field's pool.
    pub fn normals_apart(&self) -> bool {
        self.scene.surface.normals_apart
    }

    /// The size of the label and normal textures: the volume's, or its
    /// bricks' side by side (see [`Bricks`]).
    pub fn texture_dims(&self) -> [usize; 3] {
        self.scene.bricks.texture_dims
    }

    /// Bytes of GPU textures holding the scene.
    pub fn texture_bytes(&self) -> u64 {
        self.scene.bytes()
    }

    /// Re-uploads colours, visibility, occupancy and the smooth field after
    /// the object table or the surface mode changed (call
    /// [`Scene::objects_changed`] or [`Scene::set_surface`] first).
    pub fn update_objects(&mut self, ctx: &GpuContext, scene: &Scene) -> Result<()> {
        Self::check_field_fits(ctx, scene)?;
        self.write_objects(ctx, scene)?;
        let s = &self.scene;
        let surface = match &scene.field {
            // A new field (the visible objects or the layers changed).
            Some(f) if s.field_version != scene.field_version() || !s.surface.smooth => {
                Some(SurfaceTextures::upload(ctx, scene.dims(), Some(f), &[])?)
            }
            Some(_) => None,
            // Back to the voxel normals, or the normals at last after a
            // preview.
            None if s.surface.smooth || s.surface.is_placeholder(&s.bricks) && !scene.face_lit() => {
                Some(SurfaceTextures::upload(ctx, scene.dims(), None, &scene.normals.encoded)?)
            }
            None => None,
        };
        if let Some(surface) = surface {
            self.set_surface(scene, surface);
        }
        Ok(())
    }

    /// Takes `surface` for `scene`: new bind groups.
    fn set_surface(&mut self, scene: &Scene, surface: SurfaceTextures) {
        self.scene.surface = surface;
        self.scene.field_version = scene.field_version();
        // The bind groups name the old field and normals.
        self.targets.clear();
    }

    /// Uploads a refinement's smooth field and normals apart from any
    /// renderer (on the refinement's thread, while the renderer draws the
    /// preview). A smooth field's normals are given up once in pages (see
    /// `Refined::normals_on_gpu`): on lavapipe the GPU's copy lives in host
    /// memory too.
    pub fn upload_refined(
        ctx: &GpuContext,
        dims: [usize; 3],
        done: &mut crate::scene::Refined,
    ) -> Result<SurfaceTextures> {
        if let Some(smooth) = SurfaceTextures::of_refined_field(ctx, done, dims)? {
            return Ok(smooth);
        }
        let (_, normals) = done.surface_arrays();
        ctx.checked("uploading the surfaces", || SurfaceTextures::upload(ctx, dims, None, normals))?
    }

    /// Takes the field and normals [`GpuRenderer::upload_refined`] made for
    /// `scene` (refined: see `Scene::refined`), and its objects and jump
    /// cubes.
    pub fn take_surface(&mut self, ctx: &GpuContext, scene: &Scene, surface: SurfaceTextures) -> Result<()> {
        self.write_objects(ctx, scene)?;
        self.set_surface(scene, surface);
        Ok(())
    }

    /// Writes the objects and the jump cubes.
    fn write_objects(&mut self, ctx: &GpuContext, scene: &Scene) -> Result<()> {
        ctx.queue.write_buffer(&self.scene.objects, 0, bytemuck::cast_slice(scene.packed_objects()));
        let planes = jump_cube_planes(&scene.occupancy);
        anyhow::ensure!(
            (planes.0 as u64).div_ceil(planes.1.max(1) as u64) * self.scene.octant_stride
                <= self.scene.jump_cubes.size(),
            "the skip structure holds more ray octants than were uploaded"
        );
        let occ = &scene.occupancy;
        if occ.planes_pending() {
            write_planes_on_demand(ctx, &self.scene.jump_cubes, occ, self.scene.octant_stride);
        } else {
            let cubes = &occ.forward;
            write_jump_cubes(ctx, &self.scene.jump_cubes, &mut slabs_of(cubes, 1), planes, self.scene.octant_stride);
        }
        Ok(())
    }

    /// Re-uploads the voxel normals after they were recomputed (same
    /// volume), or made at last (a preview has a placeholder texture). The
    /// smooth field's normals do not depend on the method.
    pub fn update_normals(&mut self, ctx: &GpuContext, scene: &Scene) {
        let s = &mut self.scene;
        if scene.field.is_some() || s.surface.smooth {
            return;
        }
        let bytes: &[u8] = bytemuck::cast_slice(&scene.normals.encoded);
        let slice = 2 * scene.dims()[0] * scene.dims()[1];
        if !s.surface.is_placeholder(&s.bricks) {
            write_3d(ctx, &s.surface.normal_texture, &s.bricks, 2, &mut slabs_of(bytes, slice));
        } else if !bytes.is_empty() {
            let texture = normal_texture(ctx, &s.bricks, &mut slabs_of(bytes, slice));
            self.set_surface(scene, SurfaceTextures::voxel(ctx, Some(texture)));
        }
    }

    fn ensure_targets(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if let Some(i) = self.targets.iter().position(|t| (t.width, t.height) == (width, height)) {
            // The last frame's targets go first.
            self.targets[..=i].rotate_right(1);
            return;
        }
        let device = &ctx.device;
        let color = target_texture(ctx, "out_color", width, height, wgpu::TextureFormat::Rgba8Unorm);
        let ids = target_texture(ctx, "out_ids", width, height, wgpu::TextureFormat::R32Uint);
        // The shader writes the gamma-encoded values a PNG holds, which is
        // also what egui expects to sample, so the viewer shows this view.
        let color_view = color.create_view(&Default::default());
        let ids_view = ids.create_view(&Default::default());
        let s = &self.scene;
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("surfcast bind group"),
            layout: &self.shader.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: self.uniforms.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&s.label) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::TextureView(&s.surface.normal) },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &s.jump_cubes,
                        offset: 0,
                        size: std::num::NonZeroU64::new(s.octant_stride),
                    }),
                },
                wgpu::BindGroupEntry { binding: 4, resource: s.objects.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 5, resource: wgpu::BindingResource::TextureView(&color_view) },
                wgpu::BindGroupEntry { binding: 6, resource: wgpu::BindingResource::TextureView(&ids_view) },
                // Bindings past the field's parts repeat its first.
                field_entry(7, &s.surface.field, 0),
                field_entry(8, &s.surface.field, 1),
                field_entry(9, &s.surface.field, 2),
                field_entry(10, &s.surface.field, 3),
                wgpu::BindGroupEntry { binding: 11, resource: s.surface.page_table.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 12, resource: s.surface.normals.as_entire_binding() },
            ],
        });
        let padded_row = (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = |label| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: padded_row as u64 * height as u64,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        // Background to copy in where the dispatch does not reach: nothing
        // (black, coverage 0), and label 0.
        let black = vec![0u8; padded_row as usize * height as usize];
        let background = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("background"),
            size: black.len() as u64,
            usage: wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        ctx.queue.write_buffer(&background, 0, &black);
        let zeros = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("zero ids"),
            size: black.len() as u64,
            usage: wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        self.targets.truncate(MAX_TARGETS - 1);
        self.targets.insert(
            0,
            Targets {
                serial: self.next_serial,
                width,
                height,
                background,
                zeros,
                color_readback: readback("color readback"),
                ids_readback: readback("ids readback"),
                color,
                color_view: color_view.clone(),
                ids,
                bind_group,
                padded_row,
            },
        );
        self.next_serial += 1;
    }

    /// Encodes one frame of geometry `g` (from `scene.geometry(params)`)
    /// into `encoder`; the caller submits. The output textures are (re)made
    /// when the size changes.
    pub fn encode(
        &mut self,
        ctx: &GpuContext,
        encoder: &mut wgpu::CommandEncoder,
        scene: &Scene,
        g: &ViewGeometry,
        params: &RenderParams,
        skip: bool,
    ) {
        self.ensure_targets(ctx, g.width, g.height);
        let key = PipelineKey::of(scene, &self.scene, !params.cuts.is_empty(), self.ids);
        // A view whose ray octant's jump cubes were not kept (a scene made
        // for other views) is traced without skipping, as exactly.
        let slot = scene.occupancy.plane_slot(crate::occupancy::octant(g.step));
        let skip = skip && slot.is_some();
        let u = Uniforms::new(g, params, scene, &self.scene, skip);
        ctx.queue.write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&u));
        let t = self.targets.first().expect("targets were just made");
        let r = u.region();
        if r != [0, 0, g.width, g.height] {
            let extent = wgpu::Extent3d { width: g.width, height: g.height, depth_or_array_layers: 1 };
            let layout =
                wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(t.padded_row), rows_per_image: None };
            let ids = self.ids.then_some((&t.zeros, &t.ids));
            for (buffer, texture) in [(&t.background, &t.color)].into_iter().chain(ids) {
                encoder.copy_buffer_to_texture(
                    wgpu::TexelCopyBufferInfo { buffer, layout },
                    texture.as_image_copy(),
                    extent,
                );
            }
        }
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("surfcast render"),
            timestamp_writes: None,
        });
        pass.set_pipeline(self.shader.pipeline(ctx, key));
        let offset = slot.unwrap_or(0) as u64 * self.scene.octant_stride;
        pass.set_bind_group(0, &t.bind_group, &[offset as u32]);
        let (w, h) = (r[2] - r[0], r[3] - r[1]);
        if w > 0 && h > 0 {
            pass.dispatch_workgroups(w.div_ceil(WORKGROUP), h.div_ceil(WORKGROUP), 1);
        }
    }

    /// Fails when the image is empty or larger than the device's 2D texture
    /// limit.
    pub fn check_image_size(ctx: &GpuContext, width: u32, height: u32) -> Result<()> {
        if width == 0 || height == 0 {
            bail!("an image of {width} x {height} pixels has no pixels to render");
        }
        let limit = ctx.device.limits().max_texture_dimension_2d;
        if width.max(height) > limit {
            bail!(
                "an image of {width} x {height} pixels is larger than this GPU's 2D texture limit of {limit} ({})",
                ctx.adapter
            );
        }
        Ok(())
    }

    /// Renders a frame and waits for the GPU, without reading it back.
    pub fn render(&mut self, ctx: &GpuContext, scene: &Scene, params: &RenderParams, skip: bool) -> Result<()> {
        let g = scene.geometry(params);
        Self::check_image_size(ctx, g.width, g.height)?;
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        self.encode(ctx, &mut encoder, scene, &g, params, skip);
        ctx.queue.submit([encoder.finish()]);
        ctx.wait()
    }

    /// The colour output of the last frame (the viewer draws it).
    pub fn color_view(&self) -> Option<&wgpu::TextureView> {
        self.targets.first().map(|t| &t.color_view)
    }

    /// The colour output of the last frame with its targets' serial, which
    /// changes whenever the view is another texture (a new size, or targets
    /// made again after [`Self::update_objects`]).
    pub fn color_target(&self) -> Option<(&wgpu::TextureView, u64)> {
        self.targets.first().map(|t| (&t.color_view, t.serial))
    }

    /// Copies the last frame back into `frame` (resized if needed).
    pub fn read_back(&self, ctx: &GpuContext, frame: &mut Frame) -> Result<()> {
        let Some(t) = self.targets.first() else { bail!("nothing has been rendered yet") };
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        let extent = wgpu::Extent3d { width: t.width, height: t.height, depth_or_array_layers: 1 };
        // Frames without ids leave their texture as made: zeros.
        let copies = [(&t.color, &t.color_readback)].into_iter().chain(self.ids.then_some((&t.ids, &t.ids_readback)));
        for (tex, buf) in copies.clone() {
            encoder.copy_texture_to_buffer(
                tex.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(t.padded_row),
                        rows_per_image: Some(t.height),
                    },
                },
                extent,
            );
        }
        ctx.queue.submit([encoder.finish()]);
        for (_, buf) in copies {
            buf.slice(..).map_async(wgpu::MapMode::Read, |_| {});
        }
        ctx.wait()?;
        if (frame.width, frame.height) != (t.width, t.height) {
            *frame = Frame::new(t.width, t.height);
        }
        let row = t.width as usize * 4;
        {
            let color = t
                .color_readback
                .get_mapped_range(..)
                .map_err(|e| anyhow::anyhow!("cannot map the colour read-back: {e}"))?;
            for y in 0..t.height as usize {
                let src = y * t.padded_row as usize;
                frame.rgba[y * row..(y + 1) * row].copy_from_slice(&color[src..src + row]);
            }
        }
        t.color_readback.unmap();
        if !self.ids {
            frame.ids.fill(0);
            return Ok(());
        }
        {
            let ids =
                t.ids_readback.get_mapped_range(..).map_err(|e| anyhow::anyhow!("cannot map the id read-back: {e}"))?;
            for y in 0..t.height as usize {
                let src = y * t.padded_row as usize;
                let id_row: &[u32] = bytemuck::cast_slice(&ids[src..src + row]);
                for (d, &s) in frame.ids[y * t.width as usize..(y + 1) * t.width as usize].iter_mut().zip(id_row) {
                    *d = self.codebook.label(s as u16);
                }
            }
        }
        t.ids_readback.unmap();
        Ok(())
    }

    /// Renders and reads back a new frame.
    pub fn render_frame(
        &mut self,
        ctx: &GpuContext,
        scene: &Scene,
        params: &RenderParams,
        skip: bool,
    ) -> Result<Frame> {
        self.render(ctx, scene, params, skip)?;
        let mut frame = Frame::new(0, 0);
        self.read_back(ctx, &mut frame)?;
        Ok(frame)
    }
}
