//! The eframe application: a thin layer of widgets over [`ViewerState`] and
//! the scene. The volume is rendered by the same [`GpuRenderer`] as
//! `render`, on eframe's own wgpu device, into a storage texture that egui
//! draws directly (no read-back per frame). It renders only when something
//! changed, at most once a frame (a frame's input events coalesce into one
//! render), and while the view turns at the level of detail's resolution
//! (see [`super::state::lod_divisor`]), scaled up by egui. The work done
//! in the background (loading, refining a preview, normals) and taking its
//! results in are in [`work`], the side panels' widgets in [`panels`].

mod panels;
mod work;

use super::state::{ViewerState, ANTIALIAS};
use crate::cpu_render;
use crate::frame::Frame;
use crate::gpu::{renderer::GpuRenderer, scene_textures::SurfaceTextures, GpuContext};
use crate::normals::Normals;
use crate::scene::{Refined, Scene};
use crate::surface::{Placement, SurfaceOptions};
use crate::view::RenderParams;
use eframe::egui;
use std::time::{Duration, Instant};
pub use work::PREVIEW_VOXELS;
use work::{load_job, spawn, Loaded, Pending};

/// The loaded scene and its GPU side.
struct Ready {
    scene: Scene,
    /// The object table as loaded, before any edits.
    loaded_objects: crate::objects::ObjectTable,
    gpu: GpuContext,
    renderer: GpuRenderer,
    /// egui's texture, and the serial of the renderer's targets it shows.
    texture: Option<(egui::TextureId, u64)>,
    /// Normals of the other method, once computed, to switch back cheaply.
    other_normals: Option<Normals>,
    recomputing: Option<Pending<Normals>>,
    /// The surface mode's field or normals, made in the background while a
    /// preview is shown (the scene lent its voxels to it).
    /// Its upload fails only where the smooth field's pages do not fit
    /// the GPU (the voxels come back either way).
    refining: Option<Pending<(Refined, anyhow::Result<SurfaceTextures>)>>,
    /// Voxel normals, made in the background after a smooth first image,
    /// so that switching to voxel surfaces is quick.
    voxel_normals: Option<Pending<Normals>>,
    /// The parameters of the frame on screen (its level of detail's size).
    shown: Option<RenderParams>,
}

impl Ready {
    /// After the renderer took the scene's jump cubes: a whole-body
    /// volume's (`big` voxels or more; a byte a voxel) stay on the GPU
    /// alone, as picking traces exactly without them.
    fn uploaded(&mut self, big: usize) {
        if self.scene.dims().iter().product::<usize>() >= big {
            self.scene.jump_cubes_on_gpu();
        }
    }
}

enum Phase {
    Loading(Pending<Loaded>),
    Ready(Box<Ready>),
    Failed(String),
}

pub struct ViewerApp {
    pub state: ViewerState,
    initial: RenderParams,
    phase: Phase,
    /// Where the image was drawn last (points), for tests and picking.
    pub image_rect: Option<egui::Rect>,
    /// The egui frame of the last render: one render a frame at most.
    rendered_frame: Option<u64>,
    /// When the last `--frames` frame was rendered.
    spin_last: Option<Instant>,
    /// When loading started (the window opens at once).
    opened: Instant,
}

/// How often the window repaints while work goes on in the background.
const BUSY_REPAINT: Duration = Duration::from_millis(500);

/// Frames the `--frames` spin renders first in each round, not timed.
pub(crate) const SPIN_WARMUP: u32 = 5;

/// The keys that turn or zoom the view: held down, the view is turning.
const VIEW_KEYS: [egui::Key; 7] = [
    egui::Key::ArrowLeft,
    egui::Key::ArrowRight,
    egui::Key::ArrowUp,
    egui::Key::ArrowDown,
    egui::Key::Plus,
    egui::Key::Equals,
    egui::Key::Minus,
];

impl ViewerApp {
    /// Starts loading in the background; the window opens at once.
    pub fn new(state: ViewerState) -> Self {
        let job = load_job(state.input.clone(), state.normals, state.preview_voxels);
        Self {
            initial: state.params,
            phase: Phase::Loading(spawn(job)),
            state,
            image_rect: None,
            rendered_frame: None,
            spin_last: None,
            opened: Instant::now(),
        }
    }

    /// Loaded, at full quality, with nothing computing.
    pub fn is_ready(&self) -> bool {
        matches!(self.phase, Phase::Ready(ref r) if r.recomputing.is_none() && r.refining.is_none() && !r.scene.face_lit())
    }

    /// Whether the CPU holds the scene's jump cubes too (not for a
    /// whole-body volume: see `Scene::jump_cubes_on_gpu`).
    pub fn holds_jump_cubes(&self) -> bool {
        matches!(self.phase, Phase::Ready(ref r)
            if !r.scene.occupancy.forward.is_empty() || r.scene.occupancy.planes_pending())
    }

    /// Whether the image is a preview that is being refined.
    pub fn is_preview(&self) -> bool {
        matches!(self.phase, Phase::Ready(ref r) if r.scene.face_lit())
    }

    /// Whether the scene's objects and surface may change now (not while
    /// a refinement holds its voxels).
    fn editable(&self) -> bool {
        matches!(self.phase, Phase::Ready(ref r) if r.refining.is_none())
    }

    pub fn error(&self) -> Option<&str> {
        match &self.phase {
            Phase::Failed(e) => Some(e),
            _ => None,
        }
    }

    /// The object table, once loaded.
    pub fn objects(&self) -> Option<&crate::objects::ObjectTable> {
        match &self.phase {
            Phase::Ready(r) => Some(&r.scene.objects),
            _ => None,
        }
    }

    /// The `surfcast render ...` line for the current view, once loaded.
    pub fn command_line(&self) -> Option<String> {
        match &self.phase {
            Phase::Ready(r) => Some(self.state.command_line(&r.scene.objects, &r.loaded_objects)),
            _ => None,
        }
    }

    /// Sets an object's colour, as its colour picker does (for the whole
    /// selection when the object is selected).
    pub fn set_color(&mut self, label: u16, color: [u8; 3]) {
        if let Phase::Ready(r) = &mut self.phase {
            let targets = self.state.edit_targets(label);
            super::state::apply_edit(&mut r.scene.objects, &targets, super::state::RowEdit::Color(color));
        }
        self.objects_changed();
    }

    /// Sets an object's opacity, as its slider does (for the whole
    /// selection when the object is selected).
    pub fn set_opacity(&mut self, label: u16, opacity: f32) {
        if let Phase::Ready(r) = &mut self.phase {
            let targets = self.state.edit_targets(label);
            super::state::apply_edit(&mut r.scene.objects, &targets, super::state::RowEdit::Opacity(opacity));
        }
        self.objects_changed();
    }

    /// The object table's rows as shown (filtered, sorted), once loaded.
    pub fn table_rows(&self) -> Option<Vec<u16>> {
        match &self.phase {
            Phase::Ready(r) => Some(self.state.table_rows(&r.scene.objects)),
            _ => None,
        }
    }

    /// Reads back what is on screen now, with its ids (for tests and "Save
    /// PNG"). The frames shown leave the id image out (it costs a voxel
    /// frame 4 to 8 %), so this one is drawn again with it: the same
    /// colours, as `render` with and without `--ids` draws.
    pub fn read_frame(&mut self) -> anyhow::Result<Frame> {
        self.read_supersampled(1)
    }

    /// [`ViewerApp::read_frame`] with `k` x `k` rays a pixel averaged (as
    /// `render --supersample`, which the command line then carries).
    fn read_supersampled(&mut self, k: u32) -> anyhow::Result<Frame> {
        let Phase::Ready(r) = &mut self.phase else { anyhow::bail!("the scene is not loaded yet") };
        let Some(params) = r.shown else { anyhow::bail!("nothing has been rendered yet") };
        let big = crate::figures::supersampled(&r.scene, &params, k)?;
        let shown_with_ids = r.renderer.ids();
        r.renderer.set_ids(true);
        let frame = r.renderer.render_frame(&r.gpu, &r.scene, &big, true);
        r.renderer.set_ids(shown_with_ids);
        if k > 1 {
            // The next frame shown renders at its own size again.
            self.state.dirty = true;
        }
        frame.map(|f| if k > 1 { f.downsampled(k) } else { f })
    }

    /// Renders when something changed: once a frame at most, never in a
    /// pass egui will throw away, at the level of detail's divisor.
    fn render_if_dirty(&mut self, ctx: &egui::Context, frame: &eframe::Frame) {
        let Phase::Ready(r) = &mut self.phase else { return };
        if !self.state.dirty {
            return;
        }
        let Some(rs) = frame.wgpu_render_state() else { return };
        let frame_nr = ctx.cumulative_frame_nr();
        if ctx.will_discard() || self.rendered_frame == Some(frame_nr) {
            ctx.request_repaint();
            return;
        }
        let start = Instant::now();
        let side = self.state.params.size.unwrap_or(0);
        if let Err(e) = GpuRenderer::check_image_size(&r.gpu, side, self.state.params.height.unwrap_or(side)) {
            self.state.status = format!("{e:#}");
            self.state.dirty = false;
            return;
        }
        self.state.sync_cuts();
        let divisor = self.state.render_divisor();
        let params = RenderParams {
            size: self.state.params.size.map(|s| super::state::lod_side(s, divisor)),
            ..self.state.params
        };
        let g = r.scene.geometry(&params);
        let result = r.gpu.checked("rendering", || {
            let mut encoder = r.gpu.device.create_command_encoder(&Default::default());
            r.renderer.encode(&r.gpu, &mut encoder, &r.scene, &g, &params, true);
            r.gpu.queue.submit([encoder.finish()]);
        });
        let result = result.and_then(|_| r.gpu.wait());
        self.rendered_frame = Some(frame_nr);
        if let Err(e) = result {
            self.state.dirty = false;
            self.state.status = format!("{e:#}");
            return;
        }
        r.shown = Some(params);
        let ms = start.elapsed().as_secs_f64() * 1e3;
        self.state.rendered(divisor, ms);
        if self.state.spin_frames > 0 {
            self.state.frame_times.push(ms);
            if let Some(last) = self.spin_last {
                self.state.frame_intervals.push(start.duration_since(last).as_secs_f64() * 1e3);
            }
            self.spin_last = Some(start);
        }
        let (view, serial) = r.renderer.color_target().expect("rendered");
        let mut egui_renderer = rs.renderer.write();
        match r.texture {
            Some((_, s)) if s == serial => {}
            Some((id, _)) => {
                egui_renderer.update_egui_texture_from_wgpu_texture(&rs.device, view, wgpu::FilterMode::Nearest, id);
                r.texture = Some((id, serial));
            }
            None => {
                let id = egui_renderer.register_native_texture(&rs.device, view, wgpu::FilterMode::Nearest);
                r.texture = Some((id, serial));
            }
        }
    }

    fn objects_changed(&mut self) {
        if let Phase::Ready(r) = &mut self.phase {
            if r.refining.is_some() {
                // Applied once the refinement gives the voxels back.
                return;
            }
            r.scene.objects_changed();
            if let Err(e) = r.renderer.update_objects(&r.gpu, &r.scene) {
                self.state.status = format!("{e:#}");
            }
            r.uploaded(self.state.preview_voxels);
            self.state.dirty = true;
        }
    }

    fn save_png(&mut self) {
        let path = std::path::PathBuf::from(&self.state.save_path);
        let k = if self.state.antialias { ANTIALIAS } else { 1 };
        let result = crate::io::png::check_target(&path).and_then(|_| self.read_supersampled(k)).and_then(|mut f| {
            if self.state.params.normalize {
                f.normalize();
            }
            let Phase::Ready(r) = &self.phase else { anyhow::bail!("the scene is not loaded yet") };
            let Some(params) = r.shown else { anyhow::bail!("nothing has been rendered yet") };
            // As `render` writes it, on its default background.
            let (marks, background) = (self.state.marks, crate::frame::Background::BLACK);
            let mut picture = marks.view_picture(&mut f, &params, background);
            marks.draw(&mut picture, &r.scene, &params, background, &f.ids);
            picture.write_png(&path)
        });
        self.state.status = match result {
            Ok(()) => format!("saved {}", path.display()),
            Err(e) => format!("{e:#}"),
        };
    }

    /// The crop box's outline on the image (while a crop bound is dragged).
    fn crop_outline(&self, ui: &egui::Ui, rect: egui::Rect, g: &crate::view::ViewGeometry) {
        let Some(c) = self.state.cuts.as_ref().filter(|c| c.dragging) else { return };
        let corner = |i: usize| {
            let p = glam::Vec3::new(
                c.crop[0][i & 1] as f32,
                c.crop[1][(i >> 1) & 1] as f32,
                c.crop[2][(i >> 2) & 1] as f32,
            );
            let [x, y] = g.project(p);
            rect.min + egui::vec2(x / g.width as f32 * rect.width(), y / g.height as f32 * rect.height())
        };
        let stroke = egui::Stroke::new(1.5, egui::Color32::YELLOW);
        for i in 0..8usize {
            for bit in [1, 2, 4] {
                if i & bit == 0 {
                    ui.painter().line_segment([corner(i), corner(i | bit)], stroke);
                }
            }
        }
    }

    /// The keyboard (see `state::KEY_HELP`), unless a text field has it.
    fn keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        use super::state::{KeyAction, ViewerKey as K};
        let pressed: Vec<(K, bool)> = ctx.input(|i| {
            let map = [
                (egui::Key::ArrowLeft, K::Left),
                (egui::Key::ArrowRight, K::Right),
                (egui::Key::ArrowUp, K::Up),
                (egui::Key::ArrowDown, K::Down),
                (egui::Key::Plus, K::ZoomIn),
                (egui::Key::Equals, K::ZoomIn),
                (egui::Key::Minus, K::ZoomOut),
                (egui::Key::R, K::Reset),
                (egui::Key::H, K::HideSelected),
            ];
            let mut keys: Vec<(K, bool)> =
                map.iter().filter(|(k, _)| i.key_pressed(*k)).map(|&(_, v)| (v, i.modifiers.shift)).collect();
            if i.key_pressed(egui::Key::S) {
                keys.push((if i.modifiers.command { K::Save } else { K::ShowAll }, false));
            }
            keys
        });
        for (key, big) in pressed {
            match self.state.press(key, big, &self.initial) {
                Some(KeyAction::HideSelected) => {
                    if let Phase::Ready(r) = &mut self.phase {
                        let selection: Vec<u16> = self.state.selection.iter().copied().collect();
                        r.scene.objects.hide(&selection);
                        self.objects_changed();
                    }
                }
                Some(KeyAction::ShowAll) => {
                    if let Phase::Ready(r) = &mut self.phase {
                        r.scene.objects.set_all_visible(true);
                        self.objects_changed();
                    }
                }
                Some(KeyAction::Save) if self.editable() => self.save_png(),
                Some(KeyAction::Save) => {}
                None => {}
            }
        }
    }

    /// Smooth or voxel surfaces, placed by the labels or the scan: the
    /// scene rebuilds its field and jump cubes, the renderer takes them.
    fn switch_surface(&mut self, surface: SurfaceOptions) {
        if !self.editable() {
            return;
        }
        self.state.input.surface = surface;
        if let Phase::Ready(r) = &mut self.phase {
            if r.scene.surface == self.state.input.surface {
                return;
            }
            r.scene.set_surface(self.state.input.surface);
            // Placed by a scan the labels do not follow: say so.
            let input = &self.state.input;
            if let (Placement::Scene, Some(found), Some(scan)) = (surface.place, &r.scene.boundaries, &input.scene) {
                if let Some(note) = crate::scene::placement_note(found, &input.input, scan) {
                    self.state.status = note;
                }
            }
            if let Err(e) = r.renderer.update_objects(&r.gpu, &r.scene) {
                self.state.status = format!("{e:#}");
            }
            r.uploaded(self.state.preview_voxels);
        }
        self.state.dirty = true;
    }

    fn image(&mut self, ui: &mut egui::Ui, frame: &eframe::Frame) {
        let ppp = ui.ctx().pixels_per_point();
        let avail = ui.available_size();
        let side = ((avail.x.min(avail.y) * ppp).floor() as u32).max(16);
        if self.state.set_size(side) {
            // The side panels, drawn first, show the size (the equivalent
            // command) on the next pass.
            ui.ctx().request_repaint();
        }
        if !matches!(self.phase, Phase::Ready(_)) {
            return;
        }
        let size = egui::vec2(side as f32 / ppp, side as f32 / ppp);
        // The image's own rect, centred in the panel (which the response
        // covers: drags anywhere in it turn the view).
        let (rect, response) =
            ui.centered_and_justified(|ui| ui.allocate_exact_size(size, egui::Sense::click_and_drag())).inner;
        // On whole pixels, so that each shows one pixel of the frame.
        let rect = egui::Rect::from_min_size((rect.min.to_vec2() * ppp).round().to_pos2() / ppp, rect.size());
        // This frame's input first, so that this frame's render shows it;
        // egui sums a frame's pointer moves into one delta, so however many
        // events came, they make one render.
        if response.dragged() {
            let d = response.drag_delta();
            self.state.drag(d.x, d.y);
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            self.state.scroll(scroll);
        }
        self.state.settle();
        self.render_if_dirty(ui.ctx(), frame);
        let Phase::Ready(r) = &self.phase else { return };
        let Some((id, _)) = r.texture else { return };
        // The frame's background has coverage 0: black under it. A reduced
        // image (the level of detail) is scaled up to the same rect.
        ui.painter().rect_filled(rect, 0.0, egui::Color32::BLACK);
        let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
        ui.painter().image(id, rect, uv, egui::Color32::WHITE);
        paint_orientation_letters(ui.painter(), rect, &self.state.params);
        self.image_rect = Some(rect);
        let g = r.scene.geometry(&self.state.params);
        self.crop_outline(ui, rect, &g);
        let pixel_of = |pos: egui::Pos2| {
            let p = (pos - rect.min) * ppp;
            (p.x >= 0.0 && p.y >= 0.0 && p.x < g.width as f32 && p.y < g.height as f32)
                .then_some((p.x as u32, p.y as u32))
        };
        // Picking traces the CPU's voxels, lent to a refinement meanwhile.
        let lent = r.refining.is_some();
        let pick = |pos: Option<egui::Pos2>| {
            pos.filter(|_| !lent)
                .and_then(pixel_of)
                .and_then(|(u, v)| cpu_render::pick(&r.scene, &g, u, v))
                .map(|h| (h.label, h.voxel))
        };
        if response.hovered() {
            self.state.hover = pick(response.hover_pos());
        }
        if response.clicked() {
            self.state.pick(pick(response.interact_pointer_pos()).map(|(l, _)| l));
            // The table, drawn before the image, scrolls to the row next frame.
            ui.ctx().request_repaint();
        }
    }

    /// Whether the view is turning this frame: something dragged (the
    /// image, a slider, a panel's edge), a view key held, or the `--frames`
    /// round with the level of detail.
    fn turning(&self, ctx: &egui::Context) -> bool {
        let keys = !ctx.egui_wants_keyboard_input() && ctx.input(|i| VIEW_KEYS.iter().any(|&k| i.key_down(k)));
        ctx.dragged_id().is_some() || keys || (self.state.spin_frames > 0 && self.state.spin_lod)
    }

    /// `--frames N`: after a frame was rendered, the next step of the spin,
    /// and at the end of a round its line on stdout. The first round is at
    /// full resolution; then, with the level of detail on, a second round
    /// with it.
    fn spin_step(&mut self, ctx: &egui::Context) {
        self.state.spin_frames -= 1;
        if self.state.spin_frames == 0 {
            let skip = (SPIN_WARMUP as usize).min(self.state.frame_times.len());
            let times = &self.state.frame_times[skip..];
            let intervals = &self.state.frame_intervals[skip.min(self.state.frame_intervals.len())..];
            let s = crate::bench::summarize(times.to_vec());
            let full = self.state.params.size.unwrap_or(0);
            let d = self.state.shown_divisor;
            let what = if self.state.spin_lod {
                format!(
                    "level of detail (budget {} ms, 1/{d} side, {} px)",
                    self.state.frame_budget_ms,
                    super::state::lod_side(full, d)
                )
            } else {
                "full resolution".to_string()
            };
            println!(
                "viewer frames, {what}: {} at {full} px, render median {:.2} ms, p95 {:.2} ms (min {:.2}, max {:.2}); \
                 frame to frame median {:.2} ms, p95 {:.2} ms",
                times.len(),
                s.median,
                crate::bench::percentile(times, 95.0),
                s.min,
                s.max,
                crate::bench::summarize(intervals.to_vec()).median,
                crate::bench::percentile(intervals, 95.0),
            );
            if self.state.spin_lod || !self.state.lod {
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                return;
            }
            self.state.spin_lod = true;
            self.state.spin_frames = self.state.spin_total + SPIN_WARMUP;
            self.state.frame_times.clear();
            self.state.frame_intervals.clear();
            self.spin_last = None;
        }
        self.state.params.spin_deg = super::state::wrap_degrees(self.state.params.spin_deg + 10.0);
        self.state.dirty = true;
        ctx.request_repaint();
    }
}

/// The patient directions (A/P, L/R, S/I) at the middle of the image's
/// edges, as in the PNGs of `--orientation-labels`.
fn paint_orientation_letters(painter: &egui::Painter, rect: egui::Rect, params: &RenderParams) {
    let [top, bottom, left, right] = crate::figures::edge_letters(params);
    let font = egui::FontId::proportional(15.0);
    let m = 6.0;
    let spots = [
        (top, egui::pos2(rect.center().x, rect.min.y + m), egui::Align2::CENTER_TOP),
        (bottom, egui::pos2(rect.center().x, rect.max.y - m), egui::Align2::CENTER_BOTTOM),
        (left, egui::pos2(rect.min.x + m, rect.center().y), egui::Align2::LEFT_CENTER),
        (right, egui::pos2(rect.max.x - m, rect.center().y), egui::Align2::RIGHT_CENTER),
    ];
    for (text, pos, align) in spots {
        painter.text(pos + egui::vec2(1.0, 1.0), align, &text, font.clone(), egui::Color32::BLACK);
        painter.text(pos, align, &text, font.clone(), egui::Color32::from_gray(230));
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        self.open_dropped(ui.ctx(), frame);
        self.poll_loading(frame);
        if matches!(self.phase, Phase::Failed(_)) && self.state.spin_total > 0 {
            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
        }
        self.poll_refinement();
        self.poll_recompute();
        let busy = match &self.phase {
            Phase::Loading(p) => Some(&p.progress),
            Phase::Ready(r) => match (&r.refining, &r.recomputing) {
                (Some(p), _) => Some(&p.progress),
                (None, Some(p)) => Some(&p.progress),
                (None, None) => None,
            },
            Phase::Failed(_) => None,
        }
        .map(|p| (p.what(), (p.counts().1 > 0).then(|| p.fraction())));
        self.keys(ui.ctx());
        self.state.interacting = self.turning(ui.ctx());
        let renders = self.state.renders;
        egui::Panel::left("controls").resizable(true).default_size(280.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui));
        });
        egui::Panel::right("objects").resizable(true).default_size(360.0).show(ui, |ui| self.object_table(ui));
        egui::CentralPanel::default().show(ui, |ui| {
            if let Some((what, fraction)) = busy {
                let what = if what.is_empty() { "loading".to_string() } else { what };
                // A stage of unknown length (the smooth field) says so, with
                // no percentage that would stay at 0 (and no animation,
                // which would repaint all the time).
                let text = match fraction {
                    Some(f) => format!("{what}… {:.0} %", f * 100.0),
                    None if self.is_preview() => format!("{what}… (showing a preview)"),
                    None => format!("{what}…"),
                };
                ui.add(egui::ProgressBar::new(fraction.unwrap_or(0.0)).text(text));
                // Twice a second: on a software adapter every repaint of the
                // window takes the cores the loading needs (at ten a second
                // a whole-body volume's first image came 3 to 4 s later).
                ui.ctx().request_repaint_after(BUSY_REPAINT);
            }
            if ui.ctx().input(|i| !i.raw.hovered_files.is_empty()) {
                ui.strong(format!("drop the file to open it in place of {}", self.state.input.input.display()));
            }
            if let Phase::Failed(e) = &self.phase {
                ui.colored_label(egui::Color32::LIGHT_RED, e);
                ui.label("Drop another volume file on the window to open it.");
                return;
            }
            if !self.state.notice.is_empty() {
                ui.colored_label(egui::Color32::from_rgb(240, 200, 80), &self.state.notice);
            }
            self.image(ui, frame);
        });
        // Once the preview is on screen, its refinement may take the cores.
        self.start_refinement();
        // --frames N: say when the first image came (from the window's
        // opening), spin one step a frame, then report and close.
        if self.state.spin_frames > 0 && renders == 0 && self.state.renders > 0 {
            eprintln!("viewer: first image {:.2} s after opening", self.opened.elapsed().as_secs_f64());
        }
        // The spin times full-quality frames only.
        if self.state.spin_frames > 0 && self.state.renders > renders && self.is_ready() {
            self.spin_step(ui.ctx());
        }
    }
}
