//! The viewer's background work: loading the scene (or a whole-body
//! volume's preview), refining a preview into the surface mode's field or
//! normals, and normals of another method. Each runs on a thread of its
//! own with its progress ([`Pending`]); the app polls it once a frame and
//! takes what it made into [`Ready`], so that the window stays live
//! meanwhile.

use super::{Phase, Ready, ViewerApp};
use crate::gpu::{renderer::GpuRenderer, GpuContext};
use crate::normals::NormalMethod;
use crate::progress::Counter;
use crate::scene::{InputOptions, Scene};
use crate::surface::SurfaceMode;
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;

/// Work on a background thread (loading, normals), with its progress.
pub(super) struct Pending<T> {
    rx: Receiver<anyhow::Result<T>>,
    pub(super) progress: Arc<Counter>,
}

pub(super) fn spawn<T: Send + 'static>(job: impl FnOnce(&Counter) -> anyhow::Result<T> + Send + 'static) -> Pending<T> {
    let (tx, rx) = channel();
    let progress = Arc::new(Counter::default());
    let p = progress.clone();
    std::thread::spawn(move || {
        let _ = tx.send(job(&p));
    });
    Pending { rx, progress }
}

/// The scene as loaded, with what its surface mode needs (the smooth field,
/// or voxel normals): all made in the background, so that the window stays
/// live with a progress bar while a whole-body volume loads.
pub(super) type Loaded = Scene;

pub(super) fn load_job(
    mut opts: InputOptions,
    method: NormalMethod,
    preview_voxels: usize,
) -> impl FnOnce(&Counter) -> anyhow::Result<Loaded> {
    opts.normals = method;
    move |progress| crate::scene::load_scene_or_preview(&opts, progress, preview_voxels)
}

/// From this many voxels (whole-body volumes) the viewer shows a preview
/// first (voxel surfaces lit by their faces, see `Scene::preview`), a
/// second or two after reading, and makes the smooth field (or voxel
/// normals) in the background: 2 to 4 s more on 2 cores.
pub const PREVIEW_VOXELS: usize = 32 << 20;

/// The largest volume whose voxel normals are made in the background after
/// a smooth first image.
const BACKGROUND_NORMALS_VOXELS: usize = 64 << 20;

impl ViewerApp {
    pub(super) fn poll_loading(&mut self, frame: &eframe::Frame) {
        let Phase::Loading(p) = &self.phase else { return };
        let result = match p.rx.try_recv() {
            Ok(r) => r,
            Err(std::sync::mpsc::TryRecvError::Empty) => return,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => Err(anyhow::anyhow!("loading stopped unexpectedly")),
        };
        self.phase = match result.and_then(|mut scene| {
            // A crop past the volume is refused as `render` refuses it.
            let input = self.state.input.input.display().to_string();
            self.state.params.cuts.check(scene.dims(), scene.spacing).map_err(|e| e.context(input))?;
            let rs = frame.wgpu_render_state().ok_or_else(|| anyhow::anyhow!("eframe is not running on wgpu"))?;
            let mut gpu = GpuContext::from_device(
                rs.device.clone(),
                rs.queue.clone(),
                format!("{:?}", rs.adapter.get_info().name),
            );
            if let Some(bytes) = self.state.storage_binding_limit {
                gpu.limit_storage_bindings(bytes);
            }
            let renderer = match GpuRenderer::without_ids(&gpu, &scene) {
                // Smooth surfaces past the GPU's limits (a whole-body
                // volume's field): voxel surfaces, which fit, and a line
                // saying why.
                Err(e) if scene.field.is_some() => {
                    scene.set_surface(crate::surface::SurfaceOptions { mode: SurfaceMode::Voxel, ..scene.surface });
                    self.state.input.surface.mode = SurfaceMode::Voxel;
                    self.state.status = format!("showing voxel surfaces: {e:#}");
                    GpuRenderer::without_ids(&gpu, &scene)?
                }
                other => other?,
            };
            let loaded_objects = scene.objects.clone();
            // What the files call for (a scan opened without --threshold,
            // a reader's warning): above the image, where the user looks,
            // not only on the terminal.
            self.state.notice = scene.warnings.join("\n");
            // Smooth surfaces bring their own normals: the voxel ones
            // follow in the background, from a copy of the labels (not for
            // whole-body volumes, where that copy would cost too much: voxel
            // mode computes them when asked for).
            let small = scene.labels.labels.len() <= BACKGROUND_NORMALS_VOXELS;
            let voxel_normals = (small && scene.normals.is_pending()).then(|| {
                let (labels, intensity) = (scene.labels.clone(), scene.intensity.clone());
                let (method, spacing) = (scene.normals.method, scene.spacing);
                spawn(move |p| {
                    Ok(crate::normals::compute_with_progress(&labels, method, intensity.as_deref(), spacing, p))
                })
            });
            let mut ready = Ready {
                scene,
                loaded_objects,
                gpu,
                renderer,
                texture: None,
                other_normals: None,
                recomputing: None,
                refining: None,
                voxel_normals,
                shown: None,
            };
            ready.uploaded(self.state.preview_voxels);
            Ok(ready)
        }) {
            Ok(r) => {
                self.state.dirty = true;
                self.state.cuts = Some(crate::viewer::cut_controls::CutControls::new(
                    r.scene.dims(),
                    r.scene.spacing,
                    &self.state.params.cuts,
                ));
                if self.state.fit_on_load {
                    self.state.fit_to_visible(&r.scene);
                    self.initial.centre = self.state.params.centre;
                    self.initial.fit_mm = self.state.params.fit_mm;
                }
                Phase::Ready(Box::new(r))
            }
            Err(e) => {
                let message = format!("{e:#}");
                if self.state.spin_total > 0 {
                    // Unattended: close, and `view` exits with the message.
                    *self.state.spin_failure.lock().unwrap_or_else(|p| p.into_inner()) = Some(message.clone());
                } else {
                    eprintln!("surfcast: error: {message}");
                }
                Phase::Failed(message)
            }
        };
    }

    /// A file dropped on the window: loaded in place of the volume shown
    /// (see `ViewerState::open`), with a progress bar as at the start; while
    /// a volume still loads, the drop is refused with a line saying so.
    pub(super) fn open_dropped(&mut self, ctx: &egui::Context, frame: &eframe::Frame) {
        let Some(path) = ctx
            .input(|i| i.raw.dropped_files.iter().map(|f| f.path().to_path_buf()).find(|p| !p.as_os_str().is_empty()))
        else {
            return;
        };
        if matches!(self.phase, Phase::Loading(_)) {
            self.state.status = format!("still loading: drop {} again once the volume is shown", path.display());
            return;
        }
        if let (Phase::Ready(r), Some(rs)) = (&self.phase, frame.wgpu_render_state()) {
            if let Some((id, _)) = r.texture {
                rs.renderer.write().free_texture(&id);
            }
        }
        self.initial = self.state.open(path, &self.initial);
        self.image_rect = None;
        let job = load_job(self.state.input.clone(), self.state.normals, self.state.preview_voxels);
        self.phase = Phase::Loading(spawn(job));
    }

    pub(super) fn switch_normals(&mut self, method: NormalMethod) {
        let Phase::Ready(r) = &mut self.phase else { return };
        if method == r.scene.normals.method || r.recomputing.is_some() || r.refining.is_some() {
            return;
        }
        self.state.normals = method;
        if let Some(n) = r.other_normals.take() {
            r.other_normals = Some(std::mem::replace(&mut r.scene.normals, n));
            r.renderer.update_normals(&r.gpu, &r.scene);
            self.state.dirty = true;
            return;
        }
        let labels = r.scene.labels.clone();
        let intensity = r.scene.intensity.clone();
        let spacing = r.scene.spacing;
        r.recomputing = Some(spawn(move |p| {
            Ok(crate::normals::compute_with_progress(&labels, method, intensity.as_deref(), spacing, p))
        }));
    }

    /// After the preview's first image: the surface mode's field (or
    /// normals) in the background; smooth surfaces past the GPU's limits
    /// become voxel ones, with a line saying why (as on loading).
    pub(super) fn start_refinement(&mut self) {
        let Phase::Ready(r) = &mut self.phase else { return };
        if !r.scene.face_lit() || r.refining.is_some() || self.state.renders == 0 || self.state.hold_refinement {
            return;
        }
        let mut refinement = r.scene.refinement(self.state.input.surface);
        if refinement.surface().mode == SurfaceMode::Smooth {
            if let Err(e) = GpuRenderer::check_page_table(&r.gpu, r.scene.dims(), refinement.layers()) {
                self.state.input.surface.mode = SurfaceMode::Voxel;
                self.state.status = format!("showing voxel surfaces: {e:#}");
                refinement = refinement.to(self.state.input.surface);
            }
        }
        let (gpu, dims) = (r.gpu.clone(), r.scene.dims());
        r.refining = Some(spawn(move |p| {
            let mut done = refinement.run(p);
            let textures = GpuRenderer::upload_refined(&gpu, dims, &mut done);
            Ok((done, textures))
        }));
    }

    /// A finished refinement replaces the preview, with any object edits
    /// made meanwhile.
    pub(super) fn poll_refinement(&mut self) {
        let Phase::Ready(r) = &mut self.phase else { return };
        let Some(p) = &r.refining else { return };
        let result = match p.rx.try_recv() {
            Ok(r) => r,
            Err(std::sync::mpsc::TryRecvError::Empty) => return,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => Err(anyhow::anyhow!("refining stopped unexpectedly")),
        };
        r.refining = None;
        match result {
            Ok((done, Err(e))) => {
                // Pages past the GPU's limits: voxel surfaces, which fit,
                // and a line saying why (as on loading).
                r.scene.refined(done);
                self.state.input.surface.mode = SurfaceMode::Voxel;
                self.state.status = format!("showing voxel surfaces: {e:#}");
                r.scene.set_surface(self.state.input.surface);
                r.scene.objects_changed();
                if let Err(e) = r.renderer.update_objects(&r.gpu, &r.scene) {
                    self.state.status = format!("{e:#}");
                }
                r.uploaded(self.state.preview_voxels);
                self.state.dirty = true;
            }
            Ok((done, Ok(textures))) => {
                r.scene.refined(done);
                let edited = r.scene.objects.packed(&r.scene.labels.codebook) != r.scene.packed_objects();
                let result = r.renderer.take_surface(&r.gpu, &r.scene, textures).and_then(|_| {
                    if !edited {
                        return Ok(());
                    }
                    // Edits made meanwhile (by keys or the API: the table
                    // is disabled).
                    r.scene.objects_changed();
                    r.renderer.update_objects(&r.gpu, &r.scene)
                });
                if let Err(e) = result {
                    self.state.status = format!("{e:#}");
                }
                r.uploaded(self.state.preview_voxels);
                self.state.dirty = true;
                if self.state.spin_frames > 0 {
                    eprintln!("viewer: refined image {:.2} s after opening", self.opened.elapsed().as_secs_f64());
                }
            }
            // The scene lent its voxels to the lost work.
            Err(e) => self.phase = Phase::Failed(format!("{e:#}")),
        }
    }

    pub(super) fn poll_recompute(&mut self) {
        let Phase::Ready(r) = &mut self.phase else { return };
        if let Some(Ok(result)) = r.voxel_normals.as_ref().map(|p| p.rx.try_recv()) {
            r.voxel_normals = None;
            // Unless voxel mode or another method asked for them first.
            match result {
                Ok(n) if r.scene.normals.is_pending() && r.scene.normals.method == n.method => r.scene.normals = n,
                Ok(_) => {}
                Err(e) => self.state.status = format!("{e:#}"),
            }
        }
        let Some(p) = &r.recomputing else { return };
        let Ok(result) = p.rx.try_recv() else { return };
        r.recomputing = None;
        match result {
            Ok(n) => {
                r.other_normals = Some(std::mem::replace(&mut r.scene.normals, n));
                r.renderer.update_normals(&r.gpu, &r.scene);
                self.state.dirty = true;
            }
            Err(e) => self.state.status = format!("{e:#}"),
        }
    }
}
