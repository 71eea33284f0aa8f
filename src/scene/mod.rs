//! A prepared scene: the label volume, its normals, the object table and the
//! occupancy structure, built once per volume and read by both renderers.
//! Loading follows the input options every front end shares; a big
//! volume's preview and its refinement are in `scene/preview.rs`.

use crate::io::colors::{read_color_table, LabelEntry};
use crate::io::read_volume_with_progress;
use crate::labels::{LabelData, LabelStats, LabelVolume};
use crate::normals::{self, NormalMethod, Normals};
use crate::objects::{LabelRef, ObjectTable};
use crate::occupancy::{Occupancy, ALL_OCTANTS, BLOCK_SHIFT};
use crate::progress::{stage, Progress, Silent};
use crate::surface::{self, SurfaceField, SurfaceMode, SurfaceOptions};
use crate::trace::TraceData;
use crate::view::{RenderParams, ViewGeometry};
use crate::volume::{ReadLimits, Volume};
use anyhow::{bail, Result};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

mod isodose;
mod preview;
pub use preview::{Refined, Refinement};

/// Input options shared by `render`, `view`, `bench` and `info`.
#[derive(Clone, Debug, Default)]
pub struct InputOptions {
    pub input: PathBuf,
    /// Intensity scene of the same size (for scene normals).
    pub scene: Option<PathBuf>,
    /// Make labels from the input's intensities.
    pub threshold: Option<Vec<f64>>,
    pub normals: NormalMethod,
    /// Labels to hide, and to show alone: numbers or names.
    pub hide: Vec<LabelRef>,
    pub show: Vec<LabelRef>,
    pub colors: Option<PathBuf>,
    /// Colours given label by label (numbers or names), applied after
    /// `colors`.
    pub color: Vec<(LabelRef, [u8; 3])>,
    /// Opacities given label by label (numbers or names), applied last.
    pub opacity: Vec<(LabelRef, f32)>,
    /// Treat voxels as unit cubes (as the original report does).
    pub ignore_spacing: bool,
    pub limits: ReadLimits,
    /// Nearest-neighbour upsampling factor (benchmarks).
    pub upsample: usize,
    /// Copies stacked along z after upsampling (benchmarks).
    pub tile_z: usize,
    /// Voxel or smooth surfaces.
    pub surface: SurfaceOptions,
    /// Isodose surfaces of a dose grid added as labels (`--dose`,
    /// `--isodose`).
    pub isodose: Option<Isodose>,
}

/// A dose grid, and the levels (Gy, increasing) whose isodose surfaces
/// are added to the labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Isodose {
    pub dose: PathBuf,
    pub levels: Vec<f64>,
}

/// The volumes as read: labels, the intensity scene if any, the colour table.
#[derive(Clone)]
pub struct LoadedInput {
    pub labels: LabelVolume,
    pub intensity: Option<Vec<f32>>,
    pub objects: ObjectTable,
    pub stats: Vec<LabelStats>,
    /// The thresholds that made the labels from `intensity`, if they did.
    pub thresholds: Option<Vec<f64>>,
    /// With `--place scene`: the intensities of `intensity` that separate
    /// the labels, which place their smooth surfaces.
    pub boundaries: Option<surface::Boundaries>,
    /// What the files call for, each line naming its file: the readers'
    /// warnings and [`ObjectTable::scan_like_note`]. They went to stderr
    /// already; the viewer shows them above the image too.
    pub warnings: Vec<String>,
}

impl LoadedInput {
    /// The layers its frames composite over in `mode` (0: every object
    /// opaque), as a scene of it makes them: what the GPU's pipeline is
    /// specialised for, known before the scene is made.
    pub fn composite_layers(&self, mode: SurfaceMode) -> usize {
        if !self.objects.any_translucent() {
            return 0;
        }
        match mode {
            SurfaceMode::Voxel => 1,
            SurfaceMode::Smooth => layer_plan(&self.objects).1,
        }
    }

    /// Wraps volumes made in memory (phantoms, tests), with default objects.
    pub fn from_labels(labels: LabelVolume, intensity: Option<Vec<f32>>) -> Self {
        let stats = labels.stats();
        let objects = ObjectTable::new(&stats);
        Self { labels, intensity, objects, stats, thresholds: None, boundaries: None, warnings: Vec::new() }
    }

    /// Labels made from `intensity` by `thresholds` (as `--threshold` does).
    pub fn from_thresholds(labels: LabelVolume, intensity: Vec<f32>, thresholds: Vec<f64>) -> Self {
        Self { thresholds: Some(thresholds), ..Self::from_labels(labels, Some(intensity)) }
    }
}

/// `vol`, read from `path`, upsampled and tiled as `opts` asks, within its
/// memory limit.
fn enlarged(vol: Volume, opts: &InputOptions, path: &Path) -> Result<Volume> {
    let (factor, copies) = (opts.upsample, opts.tile_z);
    vol.enlarged(factor, copies, &opts.limits)
        .map_err(|e| e.context(format!("{}: with --upsample {factor} --tile-z {copies}", path.display())))
}

/// Reads the input, the optional scene and colour table, and applies
/// thresholds and visibility options.
pub fn load_input(opts: &InputOptions) -> Result<LoadedInput> {
    load_input_with_progress(opts, &Silent)
}

/// [`load_input`], reporting the reading of each file to `progress`.
pub fn load_input_with_progress(opts: &InputOptions, progress: &dyn Progress) -> Result<LoadedInput> {
    let needs_scan = || {
        anyhow::anyhow!(
            "{}: --place scene needs the scan the labels came from: give --scene FILE",
            opts.input.display()
        )
    };
    // Before reading anything: a whole-body volume takes seconds to read.
    if opts.surface.place == surface::Placement::Scene && opts.scene.is_none() {
        return Err(needs_scan());
    }
    let vol = read_volume_with_progress(&opts.input, &opts.limits, progress)?;
    let mut vol = enlarged(vol, opts, &opts.input)?;
    let file_labels = std::mem::take(&mut vol.meta.label_table);
    let unit = vol.meta.unit.take();
    let (origin, frame) = (vol.meta.origin, vol.meta.frame_of_reference.take());
    if let (None, Some(unit)) = (&opts.threshold, &unit) {
        // Values with a unit (a dose grid's Gy) are never labels.
        let (lo, hi) = vol.samples.range();
        bail!(
            "{}: its values are in {unit} ({lo} to {hi:.1}), not labels: give the levels to draw with --threshold, e.g. --threshold {:.1},{:.1} (50 and 95 % of the largest)",
            opts.input.display(),
            0.5 * hi,
            0.95 * hi
        );
    }
    let named = |path: &Path, w: &String| format!("{}: {w}", path.display());
    let mut warnings: Vec<String> = vol.meta.warnings.iter().map(|w| named(&opts.input, w)).collect();
    let (labels, mut intensity) = match &opts.threshold {
        Some(t) => {
            let labels =
                LabelVolume::from_thresholds(&vol, t).map_err(|e| e.context(opts.input.display().to_string()))?;
            (labels, Some(vol.samples.to_f32()))
        }
        None => (LabelVolume::from_volume_owned(vol).map_err(|e| e.context(opts.input.display().to_string()))?, None),
    };
    // The smooth surface follows the scan only where the labels came from it.
    let mut thresholds = opts.threshold.clone();
    let mut isodose_labels = Vec::new();
    let labels = match &opts.isodose {
        None => labels,
        Some(iso) => {
            // Its labels are not the scan's bands: drawn from the label map.
            thresholds = None;
            let (labels, names, notes) = with_isodoses(labels, (origin, frame.as_deref()), iso, opts, progress)?;
            isodose_labels = names;
            warnings.extend(notes.iter().map(|w| named(&iso.dose, w)));
            labels
        }
    };
    if let Some(path) = &opts.scene {
        thresholds = None;
        let s = read_volume_with_progress(path, &opts.limits, progress)?;
        let s = enlarged(s, opts, path)?;
        warnings.extend(s.meta.warnings.iter().map(|w| named(path, w)));
        if s.dims != labels.dims {
            bail!(
                "{}: the scene is {} x {} x {} voxels but the label volume {} is {} x {} x {}",
                path.display(),
                s.dims.nx,
                s.dims.ny,
                s.dims.nz,
                opts.input.display(),
                labels.dims.nx,
                labels.dims.ny,
                labels.dims.nz
            );
        }
        intensity = Some(s.samples.to_f32());
    }
    if opts.normals == NormalMethod::Scene && intensity.is_none() {
        bail!("--normals scene needs an intensity volume: give --scene FILE or --threshold");
    }
    let boundaries = match (opts.surface.place, &opts.scene, &intensity) {
        (surface::Placement::Labels, ..) => None,
        // The isodoses' boundaries are the dose grid's, not the scan's.
        (surface::Placement::Scene, ..) if opts.isodose.is_some() => {
            bail!(
                "{}: --place scene does not go with --dose: the isodoses do not follow the scan",
                opts.input.display()
            )
        }
        (surface::Placement::Scene, Some(scene), Some(intensity)) => {
            let found = stage(progress, "boundaries in the scan", || surface::Boundaries::estimate(&labels, intensity));
            if let Some(note) = placement_note(&found, &opts.input, scene) {
                progress.warn(&note);
                warnings.push(note);
            }
            Some(found)
        }
        _ => return Err(needs_scan()),
    };
    let stats = labels.stats();
    let mut objects = ObjectTable::new(&stats);
    // Names and colours stored in the file (not for thresholded labels,
    // which number intensity bands, not the file's labels).
    match (&opts.threshold, &unit) {
        (None, _) => objects.apply_color_table(&file_labels),
        (Some(t), Some(unit)) => objects.apply_color_table(&threshold_names(t, unit)),
        (Some(_), None) => {}
    }
    objects.apply_color_table(&isodose_labels);
    if let Some(path) = &opts.colors {
        objects.apply_color_table(&read_color_table(path)?);
    }
    for (r, c) in &opts.color {
        let l = objects.resolve(r).map_err(|e| anyhow::anyhow!("{}: --color: {e}", opts.input.display()))?;
        objects.objects[l as usize].color = *c;
    }
    let resolve = |refs: &[LabelRef]| -> Result<Vec<u16>> {
        refs.iter().map(|r| objects.resolve(r).map_err(|e| anyhow::anyhow!("{}: {e}", opts.input.display()))).collect()
    };
    let (hide, show) = (resolve(&opts.hide)?, resolve(&opts.show)?);
    set_opacities(&mut objects, &opts.opacity, &opts.input)?;
    if !show.is_empty() {
        objects.show_only(&show);
    }
    objects.hide(&hide);
    // Both go to stderr; only what the file calls for stays in `warnings`
    // (the viewer's objects may be shown again).
    let scan_like = objects.scan_like_note();
    for note in scan_like.iter().chain(&objects.nothing_drawn_note()) {
        progress.warn(&format!("{}: {note}", opts.input.display()));
    }
    warnings.extend(scan_like.map(|n| named(&opts.input, &n)));
    Ok(LoadedInput { labels, intensity, objects, stats, thresholds, boundaries, warnings })
}

/// The least share of the faces between labels that their thresholds in
/// the scan must separate for `--place scene` to go without a warning: a
/// label map made by thresholding the scan has them all.
const PLACEMENT_AGREEMENT: f64 = 0.9;

/// The warning for `--place scene` where the labels of `input` do not
/// follow one intensity of `scene` at their boundaries (see
/// [`surface::Boundaries::agreement`]).
pub fn placement_note(found: &surface::Boundaries, input: &Path, scene: &Path) -> Option<String> {
    let (separated, faces) = found.agreement();
    if faces == 0 || separated as f64 >= PLACEMENT_AGREEMENT * faces as f64 {
        return None;
    }
    let note = format!(
        "{}: --place scene: only {:.1} % of the voxel faces between labels lie across one intensity of {}, so the labels were not made by thresholding it and their surfaces will follow its noise; leave --place scene out to smooth the labels instead",
        input.display(),
        100.0 * separated as f64 / faces as f64,
        scene.display()
    );
    Some(note)
}

/// The labels with `iso`'s isodoses added (see [`isodose`]); `origin`:
/// where the input's first voxel lies, and in which Frame of Reference, if
/// its file says.
fn with_isodoses(
    labels: LabelVolume,
    (origin, frame): (Option<[f64; 3]>, Option<&str>),
    iso: &Isodose,
    opts: &InputOptions,
    progress: &dyn Progress,
) -> Result<(LabelVolume, Vec<LabelEntry>, Vec<String>)> {
    let input = opts.input.display();
    let Some(origin) = origin else {
        bail!("{input}: --dose needs a label map whose file places it in the patient (a DICOM series, SEG or RT structure set, a NIfTI with an sform or qform, a NRRD with a space origin, a MetaImage with an Offset, or an MGH with goodRASFlag)");
    };
    if opts.upsample > 1 || opts.tile_z > 1 {
        bail!("{input}: --dose does not go with --upsample or --tile-z");
    }
    let dose = read_volume_with_progress(&iso.dose, &opts.limits, progress)?;
    let (labels, names, notes) = isodose::add_isodoses(&labels, (origin, frame), &dose, &iso.levels)
        .map_err(|e| e.context(iso.dose.display().to_string()))?;
    for note in &notes {
        progress.warn(&format!("{}: {note}", iso.dose.display()));
    }
    Ok((labels, names, notes))
}

/// The names of the labels `thresholds` make in a volume whose values
/// have a unit: each by the value it starts at, `30 Gy` (an isodose).
fn threshold_names(thresholds: &[f64], unit: &str) -> Vec<LabelEntry> {
    let entry = |(k, t): (usize, &f64)| LabelEntry {
        label: k as u32 + 1,
        name: Some(format!("{t} {unit}")),
        color: None,
        visible: true,
        opacity: None,
    };
    thresholds.iter().enumerate().map(entry).collect()
}

/// The objects' `--opacity` options (errors name the `input` file).
pub fn set_opacities(objects: &mut ObjectTable, opacity: &[(LabelRef, f32)], input: &Path) -> Result<()> {
    for (r, a) in opacity {
        let l = objects.resolve(r).map_err(|e| anyhow::anyhow!("{}: --opacity: {e}", input.display()))?;
        objects.objects[l as usize].opacity = *a;
    }
    Ok(())
}

/// The normals of a loaded input, and the voxel size they were computed in.
pub fn compute_normals(input: &LoadedInput, method: NormalMethod, ignore_spacing: bool) -> (Normals, [f32; 3]) {
    let spacing = scene_spacing(input, ignore_spacing);
    (normals::compute(&input.labels, method, input.intensity.as_deref(), spacing), spacing)
}

/// The voxel size a scene works in: ones when spacing is ignored.
pub fn scene_spacing(input: &LoadedInput, ignore_spacing: bool) -> [f32; 3] {
    if ignore_spacing {
        [1.0; 3]
    } else {
        input.labels.spacing
    }
}

/// Everything the renderers read, fixed per volume except the object table.
pub struct Scene {
    pub labels: LabelVolume,
    /// Voxel size the scene works in (ones when spacing is ignored).
    pub spacing: [f32; 3],
    pub intensity: Option<Vec<f32>>,
    pub normals: Normals,
    pub objects: ObjectTable,
    pub stats: Vec<LabelStats>,
    pub occupancy: Occupancy,
    /// The surface mode and, in smooth mode, the field of its surface.
    pub surface: SurfaceOptions,
    pub field: Option<SurfaceField>,
    /// The thresholds that made the labels from `intensity`, if they did.
    pub thresholds: Option<Vec<f64>>,
    /// [`LoadedInput::boundaries`].
    pub boundaries: Option<surface::Boundaries>,
    /// [`LoadedInput::warnings`].
    pub warnings: Vec<String>,
    /// `objects.packed(&labels.codebook)`, kept in step by [`Scene::objects_changed`].
    packed_objects: Vec<u32>,
    /// The layer of each label in `field` (see `surface::layer_plan`).
    field_layers: Vec<u8>,
    /// Whether voxel arrays were dropped once on the GPU (see
    /// [`Scene::release_labels`]): then only the GPU can draw the scene.
    voxels_released: bool,
    /// Voxel surfaces lit by the face each ray enters, with no normals or
    /// field made yet (see [`Scene::preview`]).
    face_lit: bool,
    /// A new number whenever `field` is made anew (see
    /// [`Scene::field_version`]).
    field_version: u64,
}

/// How a scene's scan places its smooth surfaces, if it does.
#[derive(Clone, Copy)]
enum ScanPlaces<'a> {
    /// The labels are its thresholds.
    Thresholds(&'a [f64]),
    /// The labels' boundaries lie at these intensities (`--place scene`).
    Boundaries(&'a surface::Boundaries),
}

/// The scan and how it places the smooth surfaces of `surface`, if it
/// does: the labels' thresholds, else the boundaries `--place scene` found
/// (kept from loading whatever the placement, so that a later `surface`
/// may ask for them).
fn scan_places<'a>(
    intensity: Option<&'a [f32]>,
    thresholds: Option<&'a [f64]>,
    boundaries: Option<&'a surface::Boundaries>,
    surface: SurfaceOptions,
) -> Option<(&'a [f32], ScanPlaces<'a>)> {
    match (intensity?, thresholds, boundaries, surface.place) {
        (i, Some(t), ..) => Some((i, ScanPlaces::Thresholds(t))),
        (i, None, Some(b), surface::Placement::Scene) => Some((i, ScanPlaces::Boundaries(b))),
        _ => None,
    }
}

/// The smooth field of `surface` over the labels' layers `layer_of`: the
/// scan's iso-surfaces where the labels are its thresholds or `--place
/// scene` asks, else the filtered masks'.
fn smooth_field(
    lv: &LabelVolume,
    scan: Option<(&[f32], ScanPlaces)>,
    layer_of: &[u8],
    layers: usize,
    spacing: [f32; 3],
    surface: SurfaceOptions,
) -> SurfaceField {
    let smooth_mm = surface.smooth_mm;
    match scan {
        Some((intensity, ScanPlaces::Thresholds(t))) => surface::layered_field(lv, layer_of, layers, |m| {
            surface::intensity_field(lv, intensity, t, m, spacing, smooth_mm)
        }),
        Some((intensity, ScanPlaces::Boundaries(b))) => surface::layered_field(lv, layer_of, layers, |m| {
            surface::placed_field(lv, intensity, b, m, spacing, smooth_mm)
        }),
        None => surface::layered_field(lv, layer_of, layers, |m| surface::label_field(lv, m, spacing, smooth_mm)),
    }
}

impl Scene {
    /// Computes normals and the occupancy structure.
    pub fn prepare(input: LoadedInput, method: NormalMethod, ignore_spacing: bool) -> Scene {
        let (normals, spacing) = compute_normals(&input, method, ignore_spacing);
        Self::with_normals(input, normals, spacing)
    }

    /// Assembles a scene from normals computed elsewhere (the viewer's
    /// background thread), with voxel surfaces: [`Scene::set_surface`]
    /// chooses.
    pub fn with_normals(input: LoadedInput, normals: Normals, spacing: [f32; 3]) -> Scene {
        let mut scene = Self::unsurfaced(input, normals, spacing);
        scene.rebuild_surface();
        scene
    }

    /// [`Scene::with_normals`] with the jump cubes not made yet:
    /// [`Scene::set_surface`] makes them once, for the mode it is given.
    pub fn unsurfaced(input: LoadedInput, normals: Normals, spacing: [f32; 3]) -> Scene {
        let occupancy = Occupancy::build(&input.labels, &input.stats);
        let packed_objects = input.objects.packed(&input.labels.codebook);
        Scene {
            labels: input.labels,
            spacing,
            intensity: input.intensity,
            normals,
            objects: input.objects,
            stats: input.stats,
            occupancy,
            surface: SurfaceOptions::voxel(),
            field: None,
            thresholds: input.thresholds,
            boundaries: input.boundaries,
            warnings: input.warnings,
            packed_objects,
            field_layers: Vec::new(),
            voxels_released: false,
            face_lit: false,
            field_version: 0,
        }
    }

    /// Switches the surface mode (or the smoothing, or the placement):
    /// rebuilds the field and the jump cubes when they change. A scene
    /// loaded with a scan but without `--place scene` finds its boundaries
    /// when first placed by the scan.
    pub fn set_surface(&mut self, surface: SurfaceOptions) {
        let built = !self.occupancy.forward.is_empty();
        let made = surface.mode == SurfaceMode::Voxel && !self.face_lit || self.field.is_some();
        if built && surface == self.surface && made {
            return;
        }
        if let (surface::Placement::Scene, None, None, Some(intensity)) =
            (surface.place, &self.boundaries, &self.thresholds, &self.intensity)
        {
            self.boundaries = Some(surface::Boundaries::estimate(&self.labels, intensity));
        }
        self.surface = surface;
        self.face_lit = false;
        if surface.mode == SurfaceMode::Voxel && self.normals.is_pending() {
            let method = self.normals.method;
            self.normals = normals::compute(&self.labels, method, self.intensity.as_deref(), self.spacing);
        }
        self.rebuild_surface();
    }

    /// The field (smooth mode) and the jump cubes for the current mode and
    /// visibility.
    fn rebuild_surface(&mut self) {
        self.rebuild_field();
        self.rebuild_jump_cubes();
    }

    /// The jump cubes for the current field (or voxel mode) and visibility.
    fn rebuild_jump_cubes(&mut self) {
        let visible = self.objects.visibility();
        match &self.field {
            Some(field) => cell_jump_cubes(&mut self.occupancy, field, self.labels.dims.as_array(), &visible),
            None if self.objects.any_translucent() => self.occupancy.update_through_objects(&self.labels, &visible),
            None => self.occupancy.update(&self.labels, &visible),
        }
    }

    /// The layers of the smooth field for the current objects: per label
    /// its layer, and how many there are (see `surface::layer_plan`).
    fn layer_plan(&self) -> (Vec<u8>, usize) {
        layer_plan(&self.objects)
    }

    /// The smooth field for the current objects (none in voxel mode).
    fn rebuild_field(&mut self) {
        let (field, layer_of) = self.field_for(self.surface);
        self.take_field(field, layer_of);
    }

    /// The smooth field of `surface` for the current objects (none in
    /// voxel mode), and each label's layer: made from the scene, which it
    /// only reads.
    fn field_for(&self, surface: SurfaceOptions) -> (Option<SurfaceField>, Vec<u8>) {
        let (layer_of, layers) = self.layer_plan();
        let field = match surface.mode {
            SurfaceMode::Voxel => None,
            SurfaceMode::Smooth => Some(smooth_field(
                &self.labels,
                scan_places(self.intensity.as_deref(), self.thresholds.as_deref(), self.boundaries.as_ref(), surface),
                &layer_of,
                layers,
                self.spacing,
                surface,
            )),
        };
        (field, layer_of)
    }

    fn take_field(&mut self, field: Option<SurfaceField>, layer_of: Vec<u8>) {
        self.field = field;
        self.field_layers = layer_of;
        self.field_version += 1;
    }

    /// [`Scene::set_surface`] to a smooth `surface` on a scene just made,
    /// with work of the caller's on other threads meanwhile (see
    /// [`Alongside`]): its result.
    fn first_surface<R: Send>(
        &mut self,
        surface: SurfaceOptions,
        during_field: DuringField<'_, R>,
        after_field: AfterField<'_, R>,
    ) -> R {
        debug_assert_eq!(surface.mode, SurfaceMode::Smooth);
        self.surface = surface;
        self.face_lit = false;
        let this = &*self;
        let (mut done, (field, layer_of)) = std::thread::scope(|s| {
            let done = s.spawn(move || during_field(&this.labels));
            let made = this.field_for(surface);
            (done.join().unwrap_or_else(|e| std::panic::resume_unwind(e)), made)
        });
        self.take_field(field, layer_of);
        let visible = self.objects.visibility();
        let Scene { field, occupancy, labels, .. } = self;
        let field = field.as_ref().expect("a smooth field was just made");
        std::thread::scope(|s| {
            let after = s.spawn(|| after_field(&mut done, field));
            cell_jump_cubes(occupancy, field, labels.dims.as_array(), &visible);
            after.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
        });
        done
    }

    /// Which field the scene holds: a renderer uploads the field again only
    /// when this changed (a colour edit keeps the field).
    pub fn field_version(&self) -> u64 {
        self.field_version
    }

    /// Call after changing `objects` (colours, opacity or visibility):
    /// the jump cubes and field follow what is drawn, and the field's
    /// layers which objects are translucent.
    pub fn objects_changed(&mut self) {
        let packed = self.objects.packed(&self.labels.codebook);
        let visibility_changed =
            packed.iter().zip(&self.packed_objects).step_by(2).any(|(a, b)| (a ^ b) & (1 << 24) != 0);
        self.packed_objects = packed;
        let layers_changed = match self.field {
            Some(_) => self.layer_plan().0 != self.field_layers,
            // Compositing jumps through objects (see `Occupancy`).
            None => self.objects.any_translucent() != self.occupancy.through_objects,
        };
        if visibility_changed || layers_changed {
            self.rebuild_surface();
        }
    }

    /// Drops the labels, the intensities and the blocks' label lists (the
    /// GPU holds the labels): `render` of a whole-body volume, whose
    /// textures live in host memory on lavapipe beside these. The scene
    /// then renders on the GPU only and its objects and surface mode must
    /// not change.
    pub fn release_labels(&mut self) {
        self.labels.labels = LabelData::default();
        self.intensity = None;
        self.occupancy.release_label_lists();
        self.voxels_released = true;
    }

    /// The ray octants of these views, one bit each: the jump cubes that a
    /// scene rendering no others needs (a whole-body volume's 8 planes are
    /// a byte a voxel). Other views still render exactly, without
    /// skipping.
    pub fn octants_of(&self, views: &[RenderParams]) -> u8 {
        views.iter().fold(0u8, |bits, p| bits | 1 << crate::occupancy::octant(self.geometry(p).step))
    }

    /// Keeps the jump cubes of these views' ray octants only (see
    /// [`Scene::octants_of`]).
    pub fn keep_octants_of(&mut self, views: &[RenderParams]) {
        self.occupancy.keep_octants(self.octants_of(views));
    }

    /// Drops the CPU's copy of the jump cubes, which the GPU holds (the
    /// viewer of a whole-body volume, a byte a voxel): the CPU reference
    /// still draws and picks exactly, without jumps. From now on the
    /// changes of the visible objects make them one plane at a time as
    /// they are uploaded (see `Occupancy::planes_on_demand`).
    pub fn jump_cubes_on_gpu(&mut self) {
        self.occupancy.forward = Vec::new();
        self.occupancy.planes_uploaded();
        self.occupancy.planes_on_demand = true;
    }

    /// Drops the jump cubes once on the GPU (as [`Scene::release_labels`]);
    /// the visible box stays.
    pub fn release_jump_cubes(&mut self) {
        self.occupancy.forward = Vec::new();
        self.voxels_released = true;
    }

    /// Drops the normals, voxel and smooth, once on the GPU (as
    /// [`Scene::release_labels`]).
    pub fn release_normals(&mut self) {
        self.normals.encoded = Vec::new();
        if let Some(f) = &mut self.field {
            f.normals = Default::default();
        }
        self.voxels_released = true;
    }

    /// Drops the smooth field's values once on the GPU (as
    /// [`Scene::release_labels`]); its layers and outside value stay.
    pub fn release_field(&mut self) {
        if let Some(f) = &mut self.field {
            f.pages = Default::default();
        }
        self.voxels_released = true;
    }

    /// Whether any voxel array was dropped: the CPU renderer cannot draw
    /// the scene any more.
    pub fn voxels_released(&self) -> bool {
        self.voxels_released
    }

    pub fn packed_objects(&self) -> &[u32] {
        &self.packed_objects
    }

    pub fn dims(&self) -> [usize; 3] {
        self.labels.dims.as_array()
    }

    pub fn geometry(&self, params: &RenderParams) -> ViewGeometry {
        ViewGeometry::new(self.dims(), self.spacing, params)
    }

    pub fn trace_data(&self) -> TraceData<'_> {
        TraceData {
            labels: &self.labels.labels,
            normals: &self.normals.encoded,
            occupancy: &self.occupancy,
            objects: &self.packed_objects,
            field: self.field.as_ref(),
            face_lit: self.face_lit,
            dims: self.dims().map(|d| d as i32),
        }
    }
}

/// Wall-clock time of one stage, for the stage report on stderr.
pub struct Stopwatch(Instant);

impl Stopwatch {
    pub fn start() -> Self {
        Self(Instant::now())
    }
    pub fn lap(&mut self) -> Duration {
        let now = Instant::now();
        let d = now - self.0;
        self.0 = now;
        d
    }
}

/// Loads and prepares a scene, reporting each stage's time to `report`.
pub fn load_scene(opts: &InputOptions, report: impl FnMut(&str, Duration)) -> Result<Scene> {
    load_scene_with_progress(opts, report, &Silent)
}

/// [`load_scene`], reporting progress within the stages to `progress`:
/// "reading" (bytes), "normals" (slices), "skip structure" and "smooth
/// field" (steps unknown). Each stage ends before its time is reported.
pub fn load_scene_with_progress(
    opts: &InputOptions,
    report: impl FnMut(&str, Duration),
    progress: &dyn Progress,
) -> Result<Scene> {
    load_scene_keeping(opts, report, progress, |_| ALL_OCTANTS)
}

/// [`load_scene_with_progress`] for the viewer: a volume of at least
/// `preview_voxels` voxels comes as a [`Scene::preview`] of the surface
/// mode asked for, for [`Scene::refinement`] to refine.
pub fn load_scene_or_preview(opts: &InputOptions, progress: &dyn Progress, preview_voxels: usize) -> Result<Scene> {
    let input = load_input_with_progress(opts, progress)?;
    if input.labels.labels.len() < preview_voxels {
        return prepare_scene(input, opts, |_, _| {}, progress, |_| ALL_OCTANTS, Stopwatch::start());
    }
    let spacing = scene_spacing(&input, opts.ignore_spacing);
    let mut scene = Scene::unsurfaced(input, Normals::pending(opts.normals), spacing);
    scene.surface = opts.surface;
    stage(progress, "skip structure", || scene.preview());
    Ok(scene)
}

/// [`load_scene_with_progress`] that builds the jump cubes of the ray
/// octants `octants` gives for the volume only (a scene that renders known
/// views: see [`Scene::octants_of`]).
pub fn load_scene_keeping(
    opts: &InputOptions,
    mut report: impl FnMut(&str, Duration),
    progress: &dyn Progress,
    octants: impl FnOnce(&Scene) -> u8,
) -> Result<Scene> {
    let mut sw = Stopwatch::start();
    let input = load_input_with_progress(opts, progress)?;
    report("read", sw.lap());
    prepare_scene(input, opts, report, progress, octants, sw)
}

/// The scene of a loaded input (read `sw` ago): normals in voxel mode, the
/// smooth field in smooth mode, and the jump cubes (of the ray octants
/// `octants` gives).
pub fn prepare_scene(
    input: LoadedInput,
    opts: &InputOptions,
    report: impl FnMut(&str, Duration),
    progress: &dyn Progress,
    octants: impl FnOnce(&Scene) -> u8,
    sw: Stopwatch,
) -> Result<Scene> {
    prepare_scene_alongside(input, opts, report, progress, octants, sw, Alongside::nothing()).map(|(scene, ())| scene)
}

/// Work to do on other threads while a scene's first surface is made
/// (`render` uploads to the GPU meanwhile): `during_field` on the labels
/// while the smooth field is made (in voxel mode, the voxel normals), and
/// then `after_field` on its result and the field, while the jump cubes
/// are made (not in voxel mode).
pub struct Alongside<'a, R> {
    pub during_field: DuringField<'a, R>,
    pub after_field: AfterField<'a, R>,
}

/// [`Alongside::during_field`].
pub type DuringField<'a, R> = Box<dyn FnOnce(&LabelVolume) -> R + Send + 'a>;
/// [`Alongside::after_field`].
pub type AfterField<'a, R> = Box<dyn FnOnce(&mut R, &SurfaceField) + Send + 'a>;

impl Alongside<'_, ()> {
    /// Nothing alongside.
    pub fn nothing() -> Self {
        Alongside { during_field: Box::new(|_| ()), after_field: Box::new(|_, _| ()) }
    }
}

/// The layers of the smooth field for `objects` (see
/// `surface::layer_plan`).
fn layer_plan(objects: &ObjectTable) -> (Vec<u8>, usize) {
    let opacity: Vec<f32> = objects.objects.iter().map(|o| o.opacity).collect();
    surface::layer_plan(&objects.visibility(), &opacity)
}

/// The jump cubes over blocks of cells of `field` (see
/// `Occupancy::update_cells`), for a volume of `dims` and the `visible`
/// objects.
fn cell_jump_cubes(occupancy: &mut Occupancy, field: &SurfaceField, dims: [usize; 3], visible: &[bool]) {
    let holds = field.marked_blocks(dims, BLOCK_SHIFT, occupancy.cell_block_dims());
    occupancy.update_cells(visible, holds);
}

/// [`prepare_scene`], with work of the caller's on other threads while the
/// surface is made (see [`Alongside`]): the scene and the work's result.
pub fn prepare_scene_alongside<R: Send>(
    input: LoadedInput,
    opts: &InputOptions,
    mut report: impl FnMut(&str, Duration),
    progress: &dyn Progress,
    octants: impl FnOnce(&Scene) -> u8,
    mut sw: Stopwatch,
    alongside: Alongside<'_, R>,
) -> Result<(Scene, R)> {
    let Alongside { during_field, after_field } = alongside;
    let spacing = scene_spacing(&input, opts.ignore_spacing);
    match opts.surface.mode {
        SurfaceMode::Voxel => {
            // The caller's work runs while the voxel normals are made.
            let (normals, done) = std::thread::scope(|s| {
                let labels = &input.labels;
                let done = s.spawn(move || during_field(labels));
                let intensity = input.intensity.as_deref();
                let normals = normals::compute_with_progress(labels, opts.normals, intensity, spacing, progress);
                (normals, done.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            });
            report("normals", sw.lap());
            let mut scene = Scene::unsurfaced(input, normals, spacing);
            scene.occupancy.octants = octants(&scene);
            stage(progress, "skip structure", || scene.set_surface(opts.surface));
            report("skip struct", sw.lap());
            Ok((scene, done))
        }
        SurfaceMode::Smooth => {
            // Smooth surfaces bring their own normals: the voxel ones wait
            // until voxel mode is asked for.
            let mut scene = Scene::unsurfaced(input, Normals::pending(opts.normals), spacing);
            scene.occupancy.octants = octants(&scene);
            let done = stage(progress, "smooth field", || scene.first_surface(opts.surface, during_field, after_field));
            report("smooth field", sw.lap());
            Ok((scene, done))
        }
    }
}
