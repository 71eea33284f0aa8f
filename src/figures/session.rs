//! One rendering session for many frames and many volumes: one GPU device
//! (and one renderer per volume, its output targets reused while the size
//! stays), or the CPU reference renderer when asked or when the GPU fails
//! and is not required.

use crate::cpu_render;
use crate::frame::Frame;
use crate::gpu::{renderer::GpuRenderer, GpuContext};
use crate::scene::{Scene, Stopwatch};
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
    require_gpu: bool,
    warn: bool,
    warned: bool,
    frame: Frame,
}

impl Session {
    /// Opens the GPU unless `cpu`; without one, falls back to the CPU
    /// (with a warning when `warn`) unless `require_gpu`.
    pub fn new(cpu: bool, require_gpu: bool, warn: bool) -> Result<Self> {
        let ctx = if cpu {
            None
        } else {
            match GpuContext::new() {
                Ok(ctx) => Some(ctx),
                Err(e) if !require_gpu => {
                    if warn {
                        eprintln!("surfcast: warning: {e:#}; falling back to the CPU renderer");
                    }
                    None
                }
                Err(e) => return Err(e),
            }
        };
        Ok(Self { ctx, renderer: None, spare: None, require_gpu, warn, warned: false, frame: Frame::new(0, 0) })
    }

    /// What renders: the GPU adapter, or the CPU.
    pub fn device(&self) -> String {
        match &self.ctx {
            Some(ctx) => ctx.adapter.clone(),
            None => "CPU reference renderer".into(),
        }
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
            None => GpuRenderer::new(ctx, scene),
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
        self.spare = self.renderer.take().or(self.spare.take());
        match GpuRenderer::new_releasing(ctx, scene) {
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
