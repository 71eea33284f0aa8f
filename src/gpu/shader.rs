//! The render shader on one device: its module (`shaders/render/`), the
//! bind group layout (declared once, for every frame's bindings), and its
//! pipelines, one per `PipelineKey`, compiled when first asked for. A
//! session can compile the pipeline its frames will need ahead, while the
//! volume is read (`Shader::prepare`): on a software implementation a
//! compile takes a tenth of a second.

use super::scene_textures::SceneTextures;
use super::GpuContext;
use crate::scene::Scene;

/// The render shader from its files in `shaders/render/`, named once, in
/// the order they make the module.
macro_rules! shader_parts {
    ($($part:literal),+) => {
        /// The render shader's files, in order: each holds one part of the
        /// algorithm, mirroring a part of `trace` (the first says how).
        pub const SHADER_PARTS: &[&str] = &[$($part),+];
        /// The render shader: the files of [`SHADER_PARTS`], in order.
        pub const SHADER_SOURCE: &str =
            concat!($(include_str!(concat!("../../shaders/render/", $part, ".wgsl"))),+);
    };
}

shader_parts!("uniforms", "ray", "scene", "field", "cell_hit", "march", "shade", "main");

/// Pipelines: opaque and compositing over 1 to `MAX_LAYERS` layers, per
/// mode, with the field whole or split, the volume whole or in bricks,
/// with cuts or without, lit by normals or (a preview) by faces, the
/// smooth normals apart or after the field, writing ids or not.
const PIPELINES: usize = 128 * (crate::surface::MAX_LAYERS + 1);

/// What a pipeline is specialised for: the surface mode, whether it
/// composites, over how many layers of the smooth field (0: opaque),
/// whether the field is split across bindings, whether the textures hold
/// the volume in bricks, whether the frame has cuts (a software
/// implementation runs the cuts' code on every pixel otherwise too),
/// whether the smooth normals have a buffer of their own, and whether the
/// frame writes the id image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct PipelineKey {
    smooth: bool,
    layers: usize,
    split_field: bool,
    bricked: bool,
    cut: bool,
    face_lit: bool,
    normals_apart: bool,
    ids: bool,
}

impl PipelineKey {
    /// The key for `scene` as `textures` hold it, and frames with or
    /// without cuts, writing ids or not.
    pub(super) fn of(scene: &Scene, textures: &SceneTextures, cut: bool, ids: bool) -> Self {
        let layers = match &scene.field {
            _ if !scene.objects.any_translucent() => 0,
            Some(f) => f.layers,
            None => 1,
        };
        Self {
            smooth: scene.field.is_some(),
            layers,
            split_field: textures.surface.field.len() > 1,
            bricked: textures.bricks.is_folded(),
            cut,
            face_lit: scene.face_lit(),
            normals_apart: textures.surface.normals_apart,
            ids,
        }
    }

    /// Where its pipeline is kept.
    fn index(self) -> usize {
        let per_mode = 2 * (crate::surface::MAX_LAYERS + 1);
        self.smooth as usize
            + 2 * self.layers
            + per_mode
                * (self.split_field as usize
                    + 2 * self.bricked as usize
                    + 4 * self.cut as usize
                    + 8 * self.face_lit as usize
                    + 16 * !self.normals_apart as usize
                    + 32 * !self.ids as usize)
    }
}

/// The shader's module, layouts and pipelines (see the module doc).
pub struct Shader {
    module: wgpu::ShaderModule,
    pub(super) layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    /// One pipeline per [`PipelineKey`], made when first used: the shader's
    /// `SMOOTH_SURFACE` constant leaves each only its probe, `COMPOSITE`
    /// keeps the work of going on past translucent surfaces out of the
    /// opaque pipelines, and `LAYERS` unrolls the loop over the field's
    /// layers.
    pipelines: [Option<wgpu::ComputePipeline>; PIPELINES],
}

impl Shader {
    pub fn new(ctx: &GpuContext) -> Self {
        Self::of_source(ctx, SHADER_SOURCE)
    }

    /// The source made of the files of [`SHADER_PARTS`] in `dir` rather
    /// than the built-in ones (`bench --against-shader`: a changed shader
    /// timed beside the built-in one in one process).
    pub fn read_folder(dir: &std::path::Path) -> anyhow::Result<String> {
        let mut source = String::new();
        for part in SHADER_PARTS {
            let path = dir.join(format!("{part}.wgsl"));
            let text = std::fs::read_to_string(&path)
                .map_err(|e| anyhow::anyhow!("{}: cannot read this part of the shader: {e}", path.display()))?;
            source += &text;
        }
        Ok(source)
    }

    /// The shader of `source` (from [`Shader::read_folder`], found in
    /// `dir`), compiled as the built-in one is.
    pub fn of_folder_source(ctx: &GpuContext, source: &str, dir: &std::path::Path) -> anyhow::Result<Self> {
        ctx.checked(&format!("compiling the shader in {}", dir.display()), || Self::of_source(ctx, source))
    }

    fn of_source(ctx: &GpuContext, source: &str) -> Self {
        let device = &ctx.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("shaders/render"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        use wgpu::TextureSampleType as S;
        use wgpu::TextureViewDimension as D;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("surfcast bind group layout"),
            entries: &[
                uniform_entry(0),
                texture_entry(1, S::Uint, D::D3),
                texture_entry(2, S::Float { filterable: false }, D::D3),
                windowed_storage_buffer_entry(3),
                storage_buffer_entry(4),
                storage_entry(5, wgpu::TextureFormat::Rgba8Unorm),
                storage_entry(6, wgpu::TextureFormat::R32Uint),
                storage_buffer_entry(7),
                storage_buffer_entry(8),
                storage_buffer_entry(9),
                storage_buffer_entry(10),
                storage_buffer_entry(11),
                storage_buffer_entry(12),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("surfcast pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        Self { module, layout, pipeline_layout, pipelines: std::array::from_fn(|_| None) }
    }

    /// Compiles ahead the pipeline of frames of `smooth` or voxel
    /// surfaces, over `layers` layers when compositing (0: opaque), of a
    /// volume in bricks or whole, with cuts or without, writing ids or not
    /// (the field whole: a split one is rare and compiles when first
    /// drawn).
    pub fn prepare(&mut self, ctx: &GpuContext, smooth: bool, layers: usize, bricked: bool, cut: bool, ids: bool) {
        let key =
            PipelineKey { smooth, layers, split_field: false, bricked, cut, face_lit: false, normals_apart: true, ids };
        self.pipeline(ctx, key);
    }

    /// The pipeline of `key` (see [`PipelineKey`]), made when first asked
    /// for: the shader's constants leave it only its mode's probe and, when
    /// compositing, its number of layers, so that their loop unrolls; only
    /// a split field pays for finding its binding.
    pub(super) fn pipeline(&mut self, ctx: &GpuContext, key: PipelineKey) -> &wgpu::ComputePipeline {
        // Made once a key: the frame's own path only looks it up.
        self.pipelines[key.index()].get_or_insert_with(|| {
            let name = format!(
                "surfcast render ({}{}{}{}{}{}{}{})",
                if key.smooth { "smooth" } else { "voxel" },
                if key.layers > 0 { format!(", compositing {} layers", key.layers) } else { String::new() },
                if key.split_field { ", field split" } else { "" },
                if key.bricked { ", bricks" } else { "" },
                if key.cut { ", cut" } else { "" },
                if key.face_lit { ", face lit" } else { "" },
                if key.normals_apart { "" } else { ", normals after the field" },
                if key.ids { "" } else { ", no ids" }
            );
            ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&name),
                layout: Some(&self.pipeline_layout),
                module: &self.module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[
                        ("SMOOTH_SURFACE", key.smooth as u32 as f64),
                        ("COMPOSITE", (key.layers > 0) as u32 as f64),
                        ("LAYERS", key.layers.max(1) as f64),
                        ("FIELD_SPLIT", key.split_field as u32 as f64),
                        ("BRICKS", key.bricked as u32 as f64),
                        ("CUTS", key.cut as u32 as f64),
                        ("FACE_LIT", key.face_lit as u32 as f64),
                        ("NORMALS_APART", key.normals_apart as u32 as f64),
                        ("IDS", key.ids as u32 as f64),
                    ],
                    ..Default::default()
                },
                cache: None,
            })
        })
    }
}

fn texture_entry(
    binding: u32,
    sample_type: wgpu::TextureSampleType,
    dim: wgpu::TextureViewDimension,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Texture { sample_type, view_dimension: dim, multisampled: false },
        count: None,
    }
}

fn storage_buffer_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A read-only storage buffer bound one window at a time, at an offset
/// given per dispatch (the jump cubes: one ray octant's plane a frame).
fn windowed_storage_buffer_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    let mut e = storage_buffer_entry(binding);
    if let wgpu::BindingType::Buffer { has_dynamic_offset, .. } = &mut e.ty {
        *has_dynamic_offset = true;
    }
    e
}

/// A uniform buffer binding of the compute stage.
pub(super) fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A write-only 2D storage texture binding of the compute stage.
pub(super) fn storage_entry(binding: u32, format: wgpu::TextureFormat) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::StorageTexture {
            access: wgpu::StorageTextureAccess::WriteOnly,
            format,
            view_dimension: wgpu::TextureViewDimension::D2,
        },
        count: None,
    }
}
