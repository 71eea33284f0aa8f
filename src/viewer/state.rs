//! The viewer's plain state and what user actions do to it, apart from any
//! widget code (as in egui's demo apps), so it is easy to reason about and
//! to test.

use crate::normals::NormalMethod;
use crate::objects::ObjectTable;
use crate::scene::InputOptions;
use crate::view::RenderParams;

/// Degrees of rotation per point of mouse drag.
pub const DEGREES_PER_POINT: f32 = 0.4;
/// Zoom factor per point of scroll.
const ZOOM_PER_POINT: f32 = 1.002;

/// Everything the viewer shows and edits, except the scene itself.
#[derive(Clone, Debug)]
pub struct ViewerState {
    /// What was loaded (for the equivalent command line).
    pub input: InputOptions,
    /// The view; `size` follows the central panel.
    pub params: RenderParams,
    /// Which normals are shown.
    pub normals: NormalMethod,
    /// An intensity scene is loaded, so scene normals are available.
    pub has_scene: bool,
    /// The object clicked last.
    pub selected: Option<u16>,
    /// Label and voxel under the cursor.
    pub hover: Option<(u16, [i32; 3])>,
    /// Something changed since the last render.
    pub dirty: bool,
    /// Wall-clock time of the last render (encode, GPU, wait).
    pub last_frame_ms: Option<f64>,
    /// Where "Save PNG" writes.
    pub save_path: String,
    /// A line for the status bar (last save, last error).
    pub status: String,
    /// The object table's filter: rows whose name or number holds it.
    pub filter: String,
    /// For `--frames N`: frames still to spin, and the times so far.
    pub spin_frames: u32,
    pub frame_times: Vec<f64>,
    /// Fit the view to the visible objects once the scene is loaded
    /// (`--frame objects`).
    pub fit_on_load: bool,
}

impl ViewerState {
    pub fn new(input: InputOptions, params: RenderParams) -> Self {
        let has_scene = input.scene.is_some() || input.threshold.is_some();
        Self {
            normals: input.normals,
            input,
            params,
            has_scene,
            selected: None,
            hover: None,
            dirty: true,
            last_frame_ms: None,
            save_path: "surfcast.png".into(),
            status: String::new(),
            filter: String::new(),
            spin_frames: 0,
            frame_times: Vec::new(),
            fit_on_load: false,
        }
    }

    /// One of the six named views (the view buttons); zoom and framing kept.
    pub fn set_view(&mut self, view: crate::figures::NamedView) {
        let (tilt, spin) = view.angles();
        self.params.tilt_deg = wrap_degrees(tilt);
        self.params.spin_deg = wrap_degrees(spin);
        self.dirty = true;
    }

    /// "Fit to visible": centre and scale on the visible objects' sphere
    /// (with the 5 % margin), at zoom 1; with nothing visible, the volume.
    pub fn fit_to_visible(&mut self, scene: &crate::scene::Scene) {
        crate::figures::apply_frame(scene, &mut self.params, crate::figures::FrameMode::Objects);
        self.params.zoom = 1.0;
        self.dirty = true;
    }

    /// A mouse drag by `(dx, dy)` points: right spins, up tilts.
    pub fn drag(&mut self, dx: f32, dy: f32) {
        if dx == 0.0 && dy == 0.0 {
            return;
        }
        self.params.spin_deg = wrap_degrees(self.params.spin_deg + dx * DEGREES_PER_POINT);
        self.params.tilt_deg = wrap_degrees(self.params.tilt_deg - dy * DEGREES_PER_POINT);
        self.dirty = true;
    }

    /// Scrolling by `dy` points zooms in (positive) or out.
    pub fn scroll(&mut self, dy: f32) {
        if dy == 0.0 {
            return;
        }
        self.params.zoom = (self.params.zoom * ZOOM_PER_POINT.powf(dy)).clamp(0.1, 20.0);
        self.dirty = true;
    }

    /// Back to the view the viewer opened with (size kept).
    pub fn reset_view(&mut self, initial: &RenderParams) {
        let size = self.params.size;
        self.params = RenderParams { size, ..*initial };
        self.dirty = true;
    }

    /// Sets the image side; true when it changed.
    pub fn set_size(&mut self, side: u32) -> bool {
        let side = Some(side.max(16));
        let changed = self.params.size != side;
        if changed {
            self.params.size = side;
            self.dirty = true;
        }
        changed
    }

    /// The `surfcast render ...` line that writes what "Save PNG" writes;
    /// `loaded` is the object table as loaded, to tell edited colours.
    pub fn command_line(&self, objects: &ObjectTable, loaded: &ObjectTable) -> String {
        let hidden: Vec<u16> = objects.present().filter(|o| !o.visible).map(|o| o.label).collect();
        let mut input = self.input.clone();
        for (o, before) in objects.present().zip(loaded.present()) {
            if o.color != before.color {
                input.color.retain(|(l, _)| *l != o.label);
                input.color.push((o.label, o.color));
            }
        }
        input.color.sort();
        input.opacity = objects
            .present()
            .filter(|o| o.opacity != 1.0)
            .map(|o| (crate::objects::LabelRef::Number(o.label), o.opacity))
            .collect();
        input.normals = self.normals;
        input.hide.clear();
        input.show.clear();
        crate::cli::render_command_line(&input, &self.params, &hidden, &self.save_path)
    }
}

/// Whether the object table shows `o` under `filter`: the filter's words
/// all appear in its name (any case) or one is its number.
pub fn matches_filter(o: &crate::objects::Object, filter: &str) -> bool {
    let name = o.name.to_lowercase();
    filter.split_whitespace().all(|w| name.contains(&w.to_lowercase()) || w == o.label.to_string())
}

/// The viewer's keys, apart from how egui names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewerKey {
    Left,
    Right,
    Up,
    Down,
    ZoomIn,
    ZoomOut,
    Reset,
    HideSelected,
    ShowAll,
    Save,
}

/// What a key asks of the objects or files, beyond the view.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyAction {
    HideSelected,
    ShowAll,
    Save,
}

/// Degrees an arrow key turns the view; with shift, the larger step.
pub const KEY_STEP_DEG: f32 = 5.0;
pub const KEY_BIG_STEP_DEG: f32 = 30.0;
/// Zoom factor of `+` and `-`.
pub const KEY_ZOOM: f32 = 1.25;

/// The keys, for the viewer's "?" list.
pub const KEY_HELP: &str = "←/→ spin, ↑/↓ tilt (shift: 30° steps)\n+/- zoom, R reset view\nH hide the selected object, S show all\nCtrl-S save the PNG";

impl ViewerState {
    /// A key press: view keys change the view here; the others come back
    /// as what the app should do.
    pub fn press(&mut self, key: ViewerKey, big: bool, initial: &RenderParams) -> Option<KeyAction> {
        let step = if big { KEY_BIG_STEP_DEG } else { KEY_STEP_DEG };
        let p = &mut self.params;
        match key {
            ViewerKey::Left => p.spin_deg = wrap_degrees(p.spin_deg - step),
            ViewerKey::Right => p.spin_deg = wrap_degrees(p.spin_deg + step),
            ViewerKey::Up => p.tilt_deg = wrap_degrees(p.tilt_deg + step),
            ViewerKey::Down => p.tilt_deg = wrap_degrees(p.tilt_deg - step),
            ViewerKey::ZoomIn => p.zoom = (p.zoom * KEY_ZOOM).clamp(0.1, 20.0),
            ViewerKey::ZoomOut => p.zoom = (p.zoom / KEY_ZOOM).clamp(0.1, 20.0),
            ViewerKey::Reset => self.reset_view(initial),
            ViewerKey::HideSelected => return Some(KeyAction::HideSelected),
            ViewerKey::ShowAll => return Some(KeyAction::ShowAll),
            ViewerKey::Save => return Some(KeyAction::Save),
        }
        self.dirty = true;
        None
    }
}

/// An angle in degrees brought into [-180, 180).
pub fn wrap_degrees(a: f32) -> f32 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}
