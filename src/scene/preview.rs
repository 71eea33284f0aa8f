//! The preview of a big volume and its refinement: a scene drawn at once
//! as voxel surfaces lit by the faces the rays enter, while what its
//! surface mode needs (the smooth field, or voxel normals) is made on
//! another thread from the voxels the scene lends it.

use super::{scan_places, smooth_field, Scene};
use crate::labels::{LabelData, LabelVolume};
use crate::normals::{self, NormalMethod, Normals};
use crate::progress::{stage, Progress};
use crate::surface::{Boundaries, SurfaceField, SurfaceMode, SurfaceOptions};

/// What refining a preview to a surface mode computes (the smooth field,
/// or voxel normals), with the voxel arrays it reads taken out of the
/// scene, so that it runs on another thread while the preview is drawn
/// (see [`Scene::refinement`]).
pub struct Refinement {
    labels: LabelVolume,
    intensity: Option<Vec<f32>>,
    thresholds: Option<Vec<f64>>,
    boundaries: Option<Boundaries>,
    spacing: [f32; 3],
    surface: SurfaceOptions,
    method: NormalMethod,
    layer_of: Vec<u8>,
    layers: usize,
}

/// A finished [`Refinement`], for [`Scene::refined`].
pub struct Refined {
    labels: LabelData,
    intensity: Option<Vec<f32>>,
    surface: SurfaceOptions,
    field: Option<SurfaceField>,
    field_layers: Vec<u8>,
    normals: Option<Normals>,
    /// Whether the smooth field's normals went to the GPU alone.
    normals_on_gpu: bool,
}

impl Refined {
    /// The smooth field (smooth mode), else the voxel normals the
    /// renderers read.
    pub fn surface_arrays(&self) -> (Option<&SurfaceField>, &[[i8; 2]]) {
        match (&self.field, &self.normals) {
            (Some(f), _) => (Some(f), &[]),
            (None, Some(n)) => (None, &n.encoded),
            (None, None) => (None, &[]),
        }
    }

    /// The smooth field's normals are on the GPU alone: the CPU copy goes
    /// (the GPU holds them in pages: see `gpu::field_pages`). The scene
    /// then draws on the GPU only; picking, which needs no normals, still
    /// traces on the CPU.
    pub fn normals_on_gpu(&mut self) {
        if let Some(f) = &mut self.field {
            f.normals = Default::default();
            self.normals_on_gpu = true;
        }
    }
}

impl Refinement {
    /// The surface mode it refines to.
    pub fn surface(&self) -> SurfaceOptions {
        self.surface
    }

    /// The same work refining to another surface mode.
    pub fn to(self, surface: SurfaceOptions) -> Self {
        Self { surface, ..self }
    }

    /// The layers of the smooth field it makes (in smooth mode).
    pub fn layers(&self) -> usize {
        self.layers
    }

    /// Computes the field or the normals, reporting to `progress`.
    pub fn run(self, progress: &dyn Progress) -> Refined {
        let Refinement { labels, intensity, thresholds, boundaries, spacing, surface, method, layer_of, layers } = self;
        let (field, normals) = match surface.mode {
            SurfaceMode::Smooth => {
                let field = stage(progress, "smooth field", || {
                    let scan = scan_places(intensity.as_deref(), thresholds.as_deref(), boundaries.as_ref(), surface);
                    smooth_field(&labels, scan, &layer_of, layers, spacing, surface)
                });
                (Some(field), None)
            }
            SurfaceMode::Voxel => {
                (None, Some(normals::compute_with_progress(&labels, method, intensity.as_deref(), spacing, progress)))
            }
        };
        Refined {
            labels: labels.labels,
            intensity,
            surface,
            field,
            field_layers: layer_of,
            normals,
            normals_on_gpu: false,
        }
    }
}

impl Scene {
    /// Voxel surfaces lit by the face each ray enters, with only the jump
    /// cubes made: a first image of a whole-body volume within a second or
    /// two of reading it, while [`Scene::refinement`] makes what the
    /// surface mode asked for. The renderers draw it as they draw voxel
    /// surfaces, with each hit's normal the entry face's.
    pub fn preview(&mut self) {
        self.surface = SurfaceOptions { mode: SurfaceMode::Voxel, ..self.surface };
        self.face_lit = true;
        self.field = None;
        self.rebuild_surface();
    }

    /// Whether the scene is a [`Scene::preview`].
    pub fn face_lit(&self) -> bool {
        self.face_lit
    }

    /// The work that turns this preview into `surface`, taking the labels
    /// and intensities with it (the scene keeps its size, objects and
    /// visible box, and draws the preview on the GPU meanwhile; nothing may
    /// change its objects or read its voxels until [`Scene::refined`]).
    pub fn refinement(&mut self, surface: SurfaceOptions) -> Refinement {
        let (layer_of, layers) = self.layer_plan();
        // The preview's jump cubes are on the GPU; [`Scene::refined`]
        // makes the new mode's (a byte a voxel for the 8 ray octants of a
        // whole-body volume, not held while the field is made).
        self.occupancy.forward = Vec::new();
        if surface.mode == SurfaceMode::Smooth {
            // Voxel mode's label lists, made again if it is asked for.
            self.occupancy.release_label_lists();
        }
        let lv = &mut self.labels;
        let labels = LabelVolume {
            dims: lv.dims,
            spacing: lv.spacing,
            labels: std::mem::take(&mut lv.labels),
            max_label: lv.max_label,
            codebook: lv.codebook.clone(),
        };
        Refinement {
            labels,
            intensity: self.intensity.take(),
            thresholds: self.thresholds.clone(),
            boundaries: self.boundaries.clone(),
            spacing: self.spacing,
            surface,
            method: self.normals.method,
            layer_of,
            layers,
        }
    }

    /// Takes a finished refinement: the voxel arrays back, the field or
    /// normals, and the jump cubes of the new mode.
    pub fn refined(&mut self, r: Refined) {
        self.labels.labels = r.labels;
        self.intensity = r.intensity;
        self.surface = r.surface;
        self.field = r.field;
        self.field_layers = r.field_layers;
        self.field_version += 1;
        if let Some(n) = r.normals {
            self.normals = n;
        }
        self.voxels_released |= r.normals_on_gpu;
        self.face_lit = false;
        self.rebuild_jump_cubes();
    }
}
