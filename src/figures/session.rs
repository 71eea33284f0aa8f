//! One rendering session for many frames and many volumes: one GPU device
//! (and one renderer per volume, its output targets reused while the size
//! stays), or the CPU reference renderer when asked or when the GPU fails
//! and is not required. The first volume's pipeline, labels and smooth
//! surface can go to the GPU ahead, while the scene is made (`render`'s
//! whole-body path: see `commands::gpu_alongside`).

use crate::cpu_render;
use crate::frame::Frame;
use crate::gpu::scene_textures::{LabelTexture, SurfaceTextures};
use crate::gpu::{renderer::GpuRenderer, shader::Shader, upload::Bricks, GpuContext};
use crate::labels::LabelVolume;
use crate::scene::{Scene, Stopwatch};
use crate::surface::SurfaceField;
use crate::view::RenderParams;
use anyhow::Result;
use std::time::Duration;

pub struct Session {
    ctx: Option<GpuContext>,
    /// The renderer of the scene loaded last; `None` with a GPU when that
    /// scene renders on the CPU (the GPU failed on it).
    renderer: Option<GpuRenderer>,
    /// A renderer kept for its pipelines while a volume renders on the CPU.
    spare: Option<GpuRenderer>,
    /// A shader made ahead for the first volume (see [`Session::prepare`]).
    prepared: Option<Shader>,
    /// The labels of the next scene loaded releasing, uploaded ahead (see
    /// [`Session::upload_labels`]).
    labels: Option<LabelTexture>,
    /// Its smooth surface, uploaded ahead (see [`Session::upload_surface`]).
    surface: Option<(SurfaceTextures, [usize; 3])>,
    /// Why the CPU renders, not said yet (see [`Session::open_quietly`]).
    unsaid: Option<String>,
    require_gpu: bool,
    warn: bool,
    warned: bool,
    /// Whether GPU frames write the id image (see [`Session::set_ids`]).
    ids: bool,
    frame: Frame,
}

impl Session {
    /// Opens the GPU unless `cpu`; without one, falls back to the CPU
    /// (with a warning when `warn`) unless `require_gpu`.
    pub fn new(cpu: bool, require_gpu: bool, warn: bool) -> Result<Self> {
        let mut session = Self::open_quietly(cpu, require_gpu)?;
        session.warn_from_now(warn);
        Ok(session)
    }

    /// [`Session::new`], keeping the warning of a fall-back to the CPU
    /// until [`Session::warn_from_now`]: for opening the GPU while the
    /// input is read, before it is known to be good.
    pub fn open_quietly(cpu: bool, require_gpu: bool) -> Result<Self> {
        let (ctx, unsaid) = if cpu {
            (None, None)
        } else {
            match GpuContext::new() {
                Ok(ctx) => (Some(ctx), None),
                Err(e) if !require_gpu => (None, Some(format!("{e:#}"))),
                Err(e) => return Err(e),
            }
        };
        Ok(Self {
            ctx,
            renderer: None,
            spare: None,
            prepared: None,
            labels: None,
            surface: None,
            unsaid,
            require_gpu,
            warn: false,
            warned: false,
            ids: true,
            frame: Frame::new(0, 0),
        })
    }

    /// Warns of fall-backs to the CPU from now on when `warn`, starting
    /// with one on opening the GPU.
    pub fn warn_from_now(&mut self, warn: bool) {
        self.warn = warn;
        if let (true, Some(why)) = (warn, self.unsaid.take()) {
            eprintln!("surfcast: warning: {why}; falling back to the CPU renderer");
        }
    }

    /// Whether the GPU's frames write the id image, as they do unless told
    /// (see [`GpuRenderer::ids`]; the CPU's always do): set it before the
    /// first [`Session::prepare`] or load. Without, frames have ids of 0.
    pub fn set_ids(&mut self, ids: bool) {
        self.ids = ids;
    }

    /// Compiles ahead the pipeline that frames of the first volume loaded
    /// will need (see [`Shader::prepare`]): of `smooth` or voxel
    /// surfaces, compositing over `layers` layers (0: opaque), of `dims`
    /// voxels, with cuts or without.
    pub fn prepare(&mut self, smooth: bool, layers: usize, dims: [usize; 3], cut: bool) {
        let Some(ctx) = &self.ctx else { return };
        let bricked = Bricks::plan(dims, ctx.texture_3d_limit() as usize).is_some_and(|b| b.is_folded());
        let mut shader = Shader::new(ctx);
        shader.prepare(ctx, smooth, layers, bricked, cut, self.ids);
        self.prepared = Some(shader);
    }

    /// What renders: the GPU adapter, or the CPU.
    pub fn device(&self) -> String {
        match &self.ctx {
            Some(ctx) => ctx.adapter.clone(),
            None => "CPU reference renderer".into(),
        }
    }

    /// Uploads `labels` ahead, for the next scene loaded by
    /// [`Session::load_releasing`] (while `render` makes its surface).
    pub fn upload_labels(&mut self, labels: &LabelVolume) {
        if let Some(ctx) = &self.ctx {
            // A failure here is met again, and said, when the renderer is
            // made.
            self.labels = ctx.checked("uploading the labels", || LabelTexture::upload(ctx, labels)).ok().flatten();
        }
    }

    /// Uploads the smooth surface of `field` (of a `dims` volume) ahead,
    /// for the next scene loaded by [`Session::load_releasing`], which
    /// must be the field's (while `render` makes its jump cubes).
    pub fn upload_surface(&mut self, field: &SurfaceField, dims: [usize; 3]) {
        if let Some(ctx) = &self.ctx {
            // As for the labels: a failure is met again when the renderer
            // is made.
            let made = ctx.checked("uploading the surface", || SurfaceTextures::of_field(ctx, field, dims));
            self.surface = made.ok().and_then(|s| s.ok()).map(|s| (s, dims));
        }
    }

    /// Whether the next scene's labels, and its surface, are on the GPU
    /// already (see [`Session::upload_labels`]).
    pub fn uploaded_ahead(&self) -> (bool, bool) {
        (self.labels.is_some(), self.surface.is_some())
    }

    /// Whether the scene loaded last renders on the GPU.
    pub fn is_gpu(&self) -> bool {
        self.renderer.is_some()
    }

    fn fall_back(&mut self, e: anyhow::Error, scene: &Scene) -> Result<()> {
        // A scene whose voxels went to the GPU alone has nothing left for
        // the CPU to draw.
        if self.require_gpu || scene.voxels_released() {
            return Err(e);
        }
        if self.warn && !self.warned {
            eprintln!("surfcast: warning: {e:#}; falling back to the CPU renderer");
            self.warned = true;
        }
        self.spare = self.renderer.take().or(self.spare.take());
        Ok(())
    }

    /// Uploads a scene: the frames [`Session::render`] draws from now on are
    /// of it. Call it again for every new scene (and after its objects
    /// change).
    pub fn load(&mut self, scene: &Scene) -> Result<()> {
        let Some(ctx) = &self.ctx else { return Ok(()) };
        // Keep the shader and pipelines of the last volume: only the
        // textures change.
        let result = match self.renderer.take().or_else(|| self.spare.take()) {
            Some(mut r) => match r.replace_scene(ctx, scene) {
                Ok(()) => Ok(r),
                Err(e) => {
                    self.spare = Some(r);
                    Err(e)
                }
            },
            None => {
                let shader = self.prepared.take().unwrap_or_else(|| Shader::new(ctx));
                GpuRenderer::with_shader(ctx, shader, scene, self.ids)
            }
        };
        match result {
            Ok(r) => self.renderer = Some(r),
            Err(e) => self.fall_back(e, scene)?,
        }
        Ok(())
    }

    /// [`Session::load`] for a scene that renders here only: once on the
    /// GPU, its voxel arrays are dropped (see
    /// [`GpuRenderer::new_releasing`]), so that a whole-body volume is not
    /// held twice. Its frames can then no longer fall back to the CPU.
    pub fn load_releasing(&mut self, scene: &mut Scene) -> Result<()> {
        let Some(ctx) = &self.ctx else { return Ok(()) };
        // The shader made ahead, or the last volume's (its pipelines kept).
        let last = self.renderer.take().or(self.spare.take());
        let shader = match self.prepared.take() {
            Some(shader) => shader,
            None => last.map_or_else(|| Shader::new(ctx), GpuRenderer::into_shader),
        };
        let surface = self.surface.take().filter(|(_, dims)| *dims == scene.dims()).map(|(s, _)| s);
        match GpuRenderer::releasing_with(ctx, shader, self.labels.take(), surface, scene, self.ids) {
            Ok(r) => self.renderer = Some(r),
            Err(e) => self.fall_back(e, scene)?,
        }
        Ok(())
    }

    /// Renders one frame of the scene loaded last, which must be `scene`.
    /// `report` gets the stage times.
    pub fn render(
        &mut self,
        scene: &Scene,
        params: &RenderParams,
        mut report: impl FnMut(&str, Duration),
    ) -> Result<Frame> {
        let mut sw = Stopwatch::start();
        if let (Some(ctx), Some(r)) = (&self.ctx, &mut self.renderer) {
            let result = r.render(ctx, scene, params, true).and_then(|_| {
                report("render", sw.lap());
                r.read_back(ctx, &mut self.frame)
            });
            match result {
                Ok(()) => {
                    report("read-back", sw.lap());
                    return Ok(self.frame.clone());
                }
                Err(e) => self.fall_back(e, scene)?,
            }
        }
        cpu_render::render_into(scene, params, true, &mut self.frame);
        report("render (CPU)", sw.lap());
        Ok(self.frame.clone())
    }
}
