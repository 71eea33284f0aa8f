//! The floor of a frame's cost, apart from the renderer's algorithm: one
//! dispatch of `shaders/floor.wgsl` over the whole image in the renderer's
//! 8 x 8 workgroups that writes every pixel of a colour storage texture,
//! and of an id one where the frames it stands beside write ids (the
//! renderer's formats), and traces nothing. What a frame costs
//! above it is the traversal's; `surfcast bench` reports it as `floor_ms`.

use super::renderer::target_texture;
use super::shader::{storage_entry, uniform_entry};
use super::GpuContext;
use crate::frame::Frame;
use anyhow::{anyhow, Result};

pub const FLOOR_SOURCE: &str = include_str!("../../shaders/floor.wgsl");
/// The renderer's workgroup side.
const WORKGROUP: u32 = 8;

/// The textures and bind group of one image size.
struct FloorTargets {
    width: u32,
    height: u32,
    color: wgpu::Texture,
    ids: wgpu::Texture,
    bind_group: wgpu::BindGroup,
}

pub struct FloorPass {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    uniforms: wgpu::Buffer,
    targets: Option<FloorTargets>,
}

impl FloorPass {
    /// The floor of frames writing ids or not (see `GpuRenderer::ids`).
    pub fn new(ctx: &GpuContext, ids: bool) -> Result<Self> {
        ctx.checked("creating the floor pass", || {
            let device = &ctx.device;
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("floor.wgsl"),
                source: wgpu::ShaderSource::Wgsl(FLOOR_SOURCE.into()),
            });
            let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("floor bind group layout"),
                entries: &[
                    uniform_entry(0),
                    storage_entry(1, wgpu::TextureFormat::Rgba8Unorm),
                    storage_entry(2, wgpu::TextureFormat::R32Uint),
                ],
            });
            let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("floor pipeline layout"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("surfcast floor"),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some("floor_pass"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[("IDS", ids as u32 as f64)],
                    ..Default::default()
                },
                cache: None,
            });
            let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("floor uniforms"),
                size: 16,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            Self { pipeline, layout, uniforms, targets: None }
        })
    }

    fn ensure_targets(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if self.targets.as_ref().is_some_and(|t| (t.width, t.height) == (width, height)) {
            return;
        }
        // The renderer's kind of target, so the textures are laid out alike.
        let color = target_texture(ctx, "floor color", width, height, wgpu::TextureFormat::Rgba8Unorm);
        let ids = target_texture(ctx, "floor ids", width, height, wgpu::TextureFormat::R32Uint);
        let view = |t: &wgpu::Texture| t.create_view(&Default::default());
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("floor bind group"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: self.uniforms.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&view(&color)) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::TextureView(&view(&ids)) },
            ],
        });
        self.targets = Some(FloorTargets { width, height, color, ids, bind_group });
    }

    /// Writes every pixel of a `width` x `height` image and waits for the
    /// GPU, as [`super::renderer::GpuRenderer::render`] does a frame
    /// (uniforms written, one pass, submit, wait).
    pub fn render(&mut self, ctx: &GpuContext, width: u32, height: u32) -> Result<()> {
        self.ensure_targets(ctx, width, height);
        ctx.queue.write_buffer(&self.uniforms, 0, bytemuck::cast_slice(&[width, height, 0u32, 0u32]));
        let t = self.targets.as_ref().expect("targets were just made");
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("surfcast floor"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &t.bind_group, &[]);
            pass.dispatch_workgroups(width.div_ceil(WORKGROUP), height.div_ceil(WORKGROUP), 1);
        }
        ctx.queue.submit([encoder.finish()]);
        ctx.wait()
    }

    /// Copies the last image back (for tests): colours, and the ids cut to
    /// 16 bits as the renderer's are.
    pub fn read_back(&self, ctx: &GpuContext) -> Result<Frame> {
        let t = self.targets.as_ref().ok_or_else(|| anyhow!("nothing has been rendered yet"))?;
        let padded_row = (t.width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let buffer = |label| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: padded_row as u64 * t.height as u64,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        let (color_buf, ids_buf) = (buffer("floor color readback"), buffer("floor ids readback"));
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        let extent = wgpu::Extent3d { width: t.width, height: t.height, depth_or_array_layers: 1 };
        for (tex, buf) in [(&t.color, &color_buf), (&t.ids, &ids_buf)] {
            encoder.copy_texture_to_buffer(
                tex.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(padded_row),
                        rows_per_image: Some(t.height),
                    },
                },
                extent,
            );
        }
        ctx.queue.submit([encoder.finish()]);
        for buf in [&color_buf, &ids_buf] {
            buf.slice(..).map_async(wgpu::MapMode::Read, |_| {});
        }
        ctx.wait()?;
        let mut frame = Frame::new(t.width, t.height);
        let row = t.width as usize * 4;
        let color = color_buf.get_mapped_range(..).map_err(|e| anyhow!("cannot map the colour read-back: {e}"))?;
        let ids = ids_buf.get_mapped_range(..).map_err(|e| anyhow!("cannot map the id read-back: {e}"))?;
        for y in 0..t.height as usize {
            let src = y * padded_row as usize;
            frame.rgba[y * row..(y + 1) * row].copy_from_slice(&color[src..src + row]);
            let id_row: &[u32] = bytemuck::cast_slice(&ids[src..src + row]);
            for (d, &s) in frame.ids[y * t.width as usize..(y + 1) * t.width as usize].iter_mut().zip(id_row) {
                *d = s as u16;
            }
        }
        Ok(frame)
    }
}
