//! The viewer's plain state and what user actions do to it, apart from any
//! widget code (as in egui's demo apps), so it is easy to reason about and
//! to test.

use crate::normals::NormalMethod;
use crate::objects::{LabelRef, Object, ObjectTable};
use crate::scene::InputOptions;
use crate::view::RenderParams;
use std::collections::BTreeSet;

/// Degrees of rotation per point of mouse drag.
pub const DEGREES_PER_POINT: f32 = 0.4;
/// Zoom factor per point of scroll.
const ZOOM_PER_POINT: f32 = 1.002;
/// The time a frame may take while the view turns (`--frame-budget-ms`).
pub const DEFAULT_FRAME_BUDGET_MS: f64 = crate::cli::DEFAULT_FRAME_BUDGET_MS;
/// The most the level of detail divides the image side by.
pub const MAX_LOD_DIVISOR: u32 = 4;
/// Rays a pixel along each side of an anti-aliased "Save PNG".
pub const ANTIALIAS: u32 = 3;

/// The level of detail while the view turns (as VTK's desired update
/// rate): the number the image side is divided by (1, 2 or 4) so that a
/// frame fits in `budget_ms`, from the time the last full-resolution frame
/// took. A frame's time goes roughly with its pixels, so a side of 1/d
/// takes 1/d² of it; the smallest such d that fits, at most
/// [`MAX_LOD_DIVISOR`]. Full resolution while no full frame was timed.
pub fn lod_divisor(last_full_ms: Option<f64>, budget_ms: f64) -> u32 {
    let Some(ms) = last_full_ms else { return 1 };
    let mut d = 1;
    while d < MAX_LOD_DIVISOR && ms / (d * d) as f64 > budget_ms {
        d *= 2;
    }
    d
}

/// The side rendered for a panel of `side` pixels at divisor `d`.
pub fn lod_side(side: u32, d: u32) -> u32 {
    (side / d.max(1)).max(16)
}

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
    /// The object clicked last (in the image or the table): the anchor of
    /// shift-click ranges.
    pub selected: Option<u16>,
    /// The selected rows of the object table; edits on a selected row apply
    /// to all of them.
    pub selection: BTreeSet<u16>,
    /// The object table's order.
    pub sort: SortKey,
    pub sort_descending: bool,
    /// A row the object table should scroll to (an object picked in the
    /// image); taken when the table is drawn.
    pub scroll_to: Option<u16>,
    /// Label and voxel under the cursor.
    pub hover: Option<(u16, [i32; 3])>,
    /// Something changed since the last render.
    pub dirty: bool,
    /// Wall-clock time of the last render (encode, GPU, wait).
    pub last_frame_ms: Option<f64>,
    /// The level of detail is on (`--lod on`, the default).
    pub lod: bool,
    /// The time a frame may take while the view turns.
    pub frame_budget_ms: f64,
    /// The view is being turned this frame: a drag (of the image, a slider
    /// or a panel's edge), a view key held down, or the `--frames` spin
    /// with the level of detail. Set by the app at the start of a frame.
    pub interacting: bool,
    /// Time of the last render at full resolution.
    pub full_frame_ms: Option<f64>,
    /// The divisor of the image on screen (1: full resolution).
    pub shown_divisor: u32,
    /// Renders so far (one a frame at most: input events coalesce).
    pub renders: u64,
    /// Where "Save PNG" writes.
    pub save_path: String,
    /// What "Save PNG" writes over the image: orientation letters, a
    /// scale bar, a legend (as `render` does).
    pub marks: crate::figures::Marks,
    /// Whether "Save PNG" anti-aliases, with [`ANTIALIAS`] x [`ANTIALIAS`]
    /// rays a pixel (`--supersample`).
    pub antialias: bool,
    /// A line for the status bar (last save, last error).
    pub status: String,
    /// What the file itself calls for (a scan opened as labels), shown
    /// above the image; empty when nothing.
    pub notice: String,
    /// The object table's filter: rows whose name or number holds it.
    pub filter: String,
    /// For `--frames N`: frames still to spin, and the render times and
    /// the times from one rendered frame to the next so far.
    pub spin_frames: u32,
    pub frame_times: Vec<f64>,
    pub frame_intervals: Vec<f64>,
    /// N, and whether this round of the spin is the one with the level of
    /// detail (the first is at full resolution).
    pub spin_total: u32,
    pub spin_lod: bool,
    /// For `--frames N`, which runs unattended: where a failed load's
    /// message goes, for `view` to exit with it once the window closes.
    pub spin_failure: std::sync::Arc<std::sync::Mutex<Option<String>>>,
    /// The crop box and cut plane, once the volume's size is known.
    pub cuts: Option<super::cut_controls::CutControls>,
    /// From this many voxels the first image is a preview, refined in
    /// the background (tests lower it).
    pub preview_voxels: usize,
    /// Keeps a preview from being refined (tests look at it first).
    pub hold_refinement: bool,
    /// Keeps the GPU's storage bindings under this many bytes (tests reach
    /// the limits of whole-body volumes with small ones).
    pub storage_binding_limit: Option<u64>,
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
            selection: BTreeSet::new(),
            sort: SortKey::Label,
            sort_descending: false,
            scroll_to: None,
            hover: None,
            dirty: true,
            last_frame_ms: None,
            lod: true,
            frame_budget_ms: DEFAULT_FRAME_BUDGET_MS,
            interacting: false,
            full_frame_ms: None,
            shown_divisor: 1,
            renders: 0,
            spin_lod: false,
            spin_total: 0,
            spin_failure: Default::default(),
            frame_intervals: Vec::new(),
            save_path: "surfcast.png".into(),
            marks: Default::default(),
            antialias: false,
            status: String::new(),
            notice: String::new(),
            filter: String::new(),
            spin_frames: 0,
            frame_times: Vec::new(),
            fit_on_load: false,
            preview_voxels: super::app::PREVIEW_VOXELS,
            hold_refinement: false,
            storage_binding_limit: None,
            cuts: None,
        }
    }

    /// The divisor of the next render: the level of detail's while the
    /// view turns, else full resolution.
    pub fn render_divisor(&self) -> u32 {
        if self.lod && self.interacting {
            lod_divisor(self.full_frame_ms, self.frame_budget_ms)
        } else {
            1
        }
    }

    /// After the turning stopped (the mouse released), the reduced image
    /// on screen is rendered again once at full resolution.
    pub fn settle(&mut self) {
        if !self.interacting && self.shown_divisor != 1 {
            self.dirty = true;
        }
    }

    /// Records a render at `divisor` that took `ms`.
    pub fn rendered(&mut self, divisor: u32, ms: f64) {
        self.dirty = false;
        self.renders += 1;
        self.shown_divisor = divisor;
        self.last_frame_ms = Some(ms);
        if divisor == 1 {
            self.full_frame_ms = Some(ms);
        }
    }

    /// Brings the render parameters' cuts in line with the cut controls
    /// (the facing plane follows the view).
    pub fn sync_cuts(&mut self) {
        if let Some(c) = &self.cuts {
            self.params.cuts = c.cuts(self.params.tilt_deg, self.params.spin_deg);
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

    /// Opens `path` in place of the input (a file dropped on the window),
    /// as `surfcast view PATH` with this session's options would, less
    /// those about the old file's contents: its intensity scene and dose
    /// grid, the labels hidden, shown, coloured and made translucent, the
    /// colour table, the cuts, and the table's selection and filter.
    /// Returns the view to reset to: `initial`'s angles and zoom, uncut
    /// (the image size kept).
    pub fn open(&mut self, path: std::path::PathBuf, initial: &RenderParams) -> RenderParams {
        let input = &mut self.input;
        input.input = path;
        input.scene = None;
        // Nothing to place the next file's surfaces by.
        input.surface.place = crate::surface::Placement::Labels;
        input.isodose = None;
        input.hide.clear();
        input.show.clear();
        input.colors = None;
        input.color.clear();
        input.opacity.clear();
        self.has_scene = input.threshold.is_some();
        if !self.has_scene {
            input.normals = NormalMethod::Object;
            self.normals = NormalMethod::Object;
        }
        let initial = RenderParams { cuts: crate::cuts::Cuts::default(), ..*initial };
        self.reset_view(&initial);
        self.status = format!("opening {}", self.input.input.display());
        self.notice.clear();
        self.filter.clear();
        self.selection.clear();
        (self.selected, self.scroll_to, self.hover, self.cuts) = (None, None, None, None);
        (self.last_frame_ms, self.full_frame_ms, self.shown_divisor) = (None, None, 1);
        initial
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
        // Edited colours replace what the command line said for that label
        // (by number or by name).
        let label_of = |r: &LabelRef| objects.resolve(r).ok();
        for (o, before) in objects.present().zip(loaded.present()) {
            if o.color != before.color {
                input.color.retain(|(r, _)| label_of(r) != Some(o.label));
                input.color.push((LabelRef::Number(o.label), o.color));
            }
        }
        input.color.sort_by_key(|(r, _)| label_of(r));
        input.opacity =
            objects.present().filter(|o| o.opacity != 1.0).map(|o| (LabelRef::Number(o.label), o.opacity)).collect();
        input.normals = self.normals;
        input.hide.clear();
        input.show.clear();
        let supersample = if self.antialias { ANTIALIAS } else { 1 };
        crate::cli::render_command_line(&input, &self.params, (&self.marks, supersample), &hidden, &self.save_path)
    }
}

/// What the object table can be sorted by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SortKey {
    #[default]
    Label,
    Name,
    Voxels,
}

impl SortKey {
    pub const ALL: [SortKey; 3] = [SortKey::Label, SortKey::Name, SortKey::Voxels];

    pub fn title(self) -> &'static str {
        match self {
            SortKey::Label => "label",
            SortKey::Name => "name",
            SortKey::Voxels => "voxels",
        }
    }
}

/// A change made on one row of the object table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RowEdit {
    Visible(bool),
    Color([u8; 3]),
    Opacity(f32),
}

impl ViewerState {
    /// The object table's rows, as labels: the objects present that match
    /// the filter, in the chosen order (ties by label).
    pub fn table_rows(&self, objects: &ObjectTable) -> Vec<u16> {
        let mut rows: Vec<&Object> = objects.present().filter(|o| matches_filter(o, &self.filter)).collect();
        match self.sort {
            SortKey::Label => rows.sort_by_key(|o| o.label),
            SortKey::Name => rows.sort_by_cached_key(|o| (o.name.to_lowercase(), o.label)),
            SortKey::Voxels => rows.sort_by_key(|o| (o.voxels, o.label)),
        }
        if self.sort_descending {
            rows.reverse();
        }
        rows.into_iter().map(|o| o.label).collect()
    }

    /// A click on a sort header: the same key again turns the order round;
    /// a new key starts ascending (voxels: largest first).
    pub fn sort_by(&mut self, key: SortKey) {
        if self.sort == key {
            self.sort_descending = !self.sort_descending;
        } else {
            self.sort = key;
            self.sort_descending = key == SortKey::Voxels;
        }
    }

    /// A click on row `label` of the table whose rows are `rows` (as
    /// shown: filtered and sorted). A plain click selects the row alone;
    /// `toggle` (ctrl/cmd) adds or removes it; `range` (shift) selects the
    /// rows from the last clicked one to it, added to the selection with
    /// `toggle` too.
    pub fn click_row(&mut self, label: u16, rows: &[u16], range: bool, toggle: bool) {
        match (range, self.selected) {
            (true, Some(anchor)) => {
                if !toggle {
                    self.selection.clear();
                }
                self.selection.extend(row_range(rows, anchor, label));
                // The anchor stays, so the range can be changed.
                return;
            }
            _ if toggle => {
                if !self.selection.remove(&label) {
                    self.selection.insert(label);
                }
            }
            _ => {
                self.selection.clear();
                self.selection.insert(label);
            }
        }
        self.selected = Some(label);
    }

    /// A click in the image on `label` (None: the background): selects
    /// that object alone and asks the table to scroll to it.
    pub fn pick(&mut self, label: Option<u16>) {
        self.selected = label;
        self.selection.clear();
        self.selection.extend(label);
        self.scroll_to = label;
    }

    /// The labels an edit on row `label` applies to: the selection when the
    /// row is selected, else the row alone.
    pub fn edit_targets(&self, label: u16) -> Vec<u16> {
        if self.selection.contains(&label) {
            self.selection.iter().copied().collect()
        } else {
            vec![label]
        }
    }
}

/// The rows from `from` to `to` in the order shown, both included (either
/// way round); `to` alone when `from` is not shown (filtered out).
pub fn row_range(rows: &[u16], from: u16, to: u16) -> Vec<u16> {
    match (rows.iter().position(|&l| l == from), rows.iter().position(|&l| l == to)) {
        (Some(a), Some(b)) => rows[a.min(b)..=a.max(b)].to_vec(),
        (_, Some(_)) => vec![to],
        _ => Vec::new(),
    }
}

/// Applies `edit` to the objects `targets` (present ones only).
pub fn apply_edit(objects: &mut ObjectTable, targets: &[u16], edit: RowEdit) {
    for &l in targets {
        let Some(o) = objects.objects.get_mut(l as usize) else { continue };
        if l == 0 || o.voxels == 0 {
            continue;
        }
        match edit {
            RowEdit::Visible(v) => o.visible = v,
            RowEdit::Color(c) => o.color = c,
            RowEdit::Opacity(a) => o.opacity = a.clamp(0.0, 1.0),
        }
    }
}

/// The text of a row's selectable cell: the label and its voxel count.
pub fn row_caption(o: &Object) -> String {
    format!("{}: {} voxels", o.label, o.voxels)
}

/// What hovering a row's cell says: the object's volume (`voxel_ml` a
/// voxel), as `info` gives it.
pub fn row_volume(o: &Object, voxel_ml: f64) -> String {
    format!("{}: {}", o.name, crate::info::millilitres(o.voxels as f64 * voxel_ml))
}

/// Whether the object table shows `o` under `filter`: the filter's words
/// all appear in its name (any case) or one is its number.
pub fn matches_filter(o: &Object, filter: &str) -> bool {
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
pub const KEY_HELP: &str = "←/→ spin, ↑/↓ tilt (shift: 30° steps)\n+/- zoom, R reset view\nH hide the selected objects, S show all\nCtrl-S save the PNG";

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::labels::LabelStats;

    fn table(names: &[&str], voxels: &[u64]) -> ObjectTable {
        let stat = |count| LabelStats { count, min: [0; 3], max: [0; 3] };
        let stats: Vec<LabelStats> = std::iter::once(stat(1)).chain(voxels.iter().map(|&v| stat(v))).collect();
        let mut t = ObjectTable::new(&stats);
        for (i, n) in names.iter().enumerate() {
            t.objects[i + 1].name = n.to_string();
        }
        t
    }

    #[test]
    fn a_row_gives_its_objects_voxels_and_volume() {
        let t = table(&["liver", "vessel"], &[2048, 404]);
        // 1 x 1 x 2 mm voxels: 2 mm^3, 0.002 mL each.
        let ml = crate::info::voxel_ml([1.0, 1.0, 2.0]);
        assert_eq!(row_caption(&t.objects[1]), "1: 2048 voxels");
        assert_eq!(row_volume(&t.objects[1], ml), "liver: 4.1 mL");
        assert_eq!(row_volume(&t.objects[2], ml), "vessel: 0.808 mL");
    }

    #[test]
    fn the_level_of_detail_divides_the_side_until_the_frame_fits() {
        let b = DEFAULT_FRAME_BUDGET_MS;
        assert_eq!(lod_divisor(None, b), 1, "no full frame timed yet");
        assert_eq!(lod_divisor(Some(20.0), b), 1);
        assert_eq!(lod_divisor(Some(b), b), 1, "exactly on budget");
        assert_eq!(lod_divisor(Some(34.0), b), 2);
        assert_eq!(lod_divisor(Some(4.0 * b), b), 2, "a quarter of the pixels fits");
        assert_eq!(lod_divisor(Some(4.0 * b + 1.0), b), 4);
        assert_eq!(lod_divisor(Some(1000.0), b), MAX_LOD_DIVISOR, "never below a quarter side");
        assert_eq!(lod_divisor(Some(10.0), 5.0), 2, "the budget counts");
        assert_eq!(lod_divisor(Some(f64::NAN), b), 1);
        assert_eq!((lod_side(624, 2), lod_side(624, 4), lod_side(40, 4), lod_side(624, 1)), (312, 156, 16, 624));
    }

    #[test]
    fn turning_renders_reduced_and_stopping_renders_full_once() {
        let mut s = ViewerState::new(InputOptions::default(), RenderParams::default());
        s.rendered(1, 100.0);
        assert_eq!(s.render_divisor(), 1, "not turning");
        s.interacting = true;
        s.drag(5.0, 0.0);
        assert_eq!(s.render_divisor(), 2, "100 ms over a 33 ms budget: half the side");
        s.rendered(2, 26.0);
        assert_eq!(s.full_frame_ms, Some(100.0), "reduced frames do not change the full frame's time");
        s.settle();
        assert!(!s.dirty, "still turning: nothing to redo");
        s.interacting = false;
        s.settle();
        assert!(s.dirty && s.render_divisor() == 1, "released: render at full resolution");
        s.rendered(1, 90.0);
        s.settle();
        assert!(!s.dirty, "once");
        s.lod = false;
        s.interacting = true;
        assert_eq!(s.render_divisor(), 1, "--lod off");
    }

    #[test]
    fn a_range_runs_in_the_order_shown_either_way_round() {
        let rows = [5, 3, 9, 1, 7];
        assert_eq!(row_range(&rows, 3, 1), vec![3, 9, 1]);
        assert_eq!(row_range(&rows, 1, 3), vec![3, 9, 1]);
        assert_eq!(row_range(&rows, 7, 7), vec![7]);
        // The anchor filtered out: the clicked row alone.
        assert_eq!(row_range(&rows, 4, 9), vec![9]);
        assert_eq!(row_range(&rows, 3, 4), Vec::<u16>::new());
    }

    #[test]
    fn clicks_select_ranges_and_toggle_rows() {
        let mut s = ViewerState::new(InputOptions::default(), RenderParams::default());
        let rows = [4, 2, 6, 1, 3];
        s.click_row(2, &rows, false, false);
        assert_eq!(s.selection, BTreeSet::from([2]));
        s.click_row(1, &rows, true, false);
        assert_eq!(s.selection, BTreeSet::from([2, 6, 1]), "shift: the rows shown from 2 to 1");
        // The anchor stays: a second shift-click replaces the range.
        s.click_row(4, &rows, true, false);
        assert_eq!(s.selection, BTreeSet::from([4, 2]));
        s.click_row(3, &rows, false, true);
        assert_eq!(s.selection, BTreeSet::from([4, 2, 3]), "ctrl adds");
        s.click_row(4, &rows, false, true);
        assert_eq!(s.selection, BTreeSet::from([2, 3]), "ctrl removes");
        // Ctrl-shift adds a range from the last clicked row (4).
        s.click_row(6, &rows, true, true);
        assert_eq!(s.selection, BTreeSet::from([4, 2, 6, 3]));
        s.click_row(6, &rows, false, false);
        assert_eq!(s.selection, BTreeSet::from([6]));
        s.pick(Some(1));
        assert_eq!((s.selection.clone(), s.selected, s.scroll_to), (BTreeSet::from([1]), Some(1), Some(1)));
        s.pick(None);
        assert!(s.selection.is_empty() && s.selected.is_none());
    }

    #[test]
    fn edits_on_a_selected_row_apply_to_the_selection() {
        let mut t = table(&["a", "b", "c", "d"], &[10, 20, 0, 40]);
        let mut s = ViewerState::new(InputOptions::default(), RenderParams::default());
        s.selection = BTreeSet::from([1, 3, 4]);
        apply_edit(&mut t, &s.edit_targets(4), RowEdit::Opacity(0.25));
        let opacity: Vec<f32> = t.objects.iter().map(|o| o.opacity).collect();
        // Label 3 is absent: untouched.
        assert_eq!(opacity, vec![1.0, 0.25, 1.0, 1.0, 0.25]);
        // An unselected row alone.
        apply_edit(&mut t, &s.edit_targets(2), RowEdit::Visible(false));
        assert!(!t.objects[2].visible && t.objects[1].visible && t.objects[4].visible);
    }

    #[test]
    fn rows_sort_by_label_name_or_voxels_after_the_filter() {
        let t = table(&["delta", "Alpha", "charlie", "bravo"], &[30, 10, 40, 20]);
        let mut s = ViewerState::new(InputOptions::default(), RenderParams::default());
        assert_eq!(s.table_rows(&t), vec![1, 2, 3, 4]);
        s.sort_by(SortKey::Name);
        assert_eq!(s.table_rows(&t), vec![2, 4, 3, 1], "names in any case");
        s.sort_by(SortKey::Name);
        assert_eq!(s.table_rows(&t), vec![1, 3, 4, 2], "again: the other way");
        s.sort_by(SortKey::Voxels);
        assert_eq!(s.table_rows(&t), vec![3, 1, 4, 2], "voxels: largest first");
        s.filter = "a".into();
        assert_eq!(s.table_rows(&t), vec![3, 1, 4, 2]);
        s.filter = "ar".into();
        assert_eq!(s.table_rows(&t), vec![3]);
    }

    #[test]
    fn command_line_colours_replace_named_ones() {
        let loaded = table(&["Liver", "Spleen"], &[10, 20]);
        let mut now = loaded.clone();
        now.objects[2].color = [1, 2, 3];
        let input = InputOptions {
            color: vec![(LabelRef::Name("Spleen".into()), [9, 9, 9]), (LabelRef::Name("Liver".into()), [8, 8, 8])],
            ..Default::default()
        };
        let s = ViewerState::new(input, RenderParams::default());
        let line = s.command_line(&now, &loaded);
        assert!(line.contains("--color Liver=080808 --color 2=010203"), "{line}");
        assert!(!line.contains("Spleen"), "{line}");
    }
}
