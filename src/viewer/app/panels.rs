//! The viewer's two side panels, widgets over [`ViewerState`](crate::viewer::ViewerState):
//! the controls on the left (view, shading, cuts, the last frame's time,
//! what is under the cursor, Save PNG and its command line, the status
//! line) and the object table on the right. The central image, its picking
//! and the keys are in the parent module.

use super::{Phase, ViewerApp};
use crate::normals::NormalMethod;
use crate::surface::{Placement, SurfaceMode};
use crate::viewer::state::ANTIALIAS;
use eframe::egui;

impl ViewerApp {
    pub(super) fn controls(&mut self, ui: &mut egui::Ui) {
        let hover = self.hover_line();
        let editable = self.editable();
        let s = &mut self.state;
        let before = s.params;
        ui.heading("View");
        ui.add(egui::Slider::new(&mut s.params.tilt_deg, -180.0..=180.0).text("tilt").suffix("°"));
        ui.add(egui::Slider::new(&mut s.params.spin_deg, -180.0..=180.0).text("spin").suffix("°"));
        ui.add(egui::Slider::new(&mut s.params.zoom, 0.1..=20.0).logarithmic(true).text("zoom"));
        ui.horizontal_wrapped(|ui| {
            for v in crate::figures::NamedView::ALL {
                if ui.button(v.name()).on_hover_text(format!("look from the {v} side")).clicked() {
                    s.set_view(v);
                }
            }
        });
        let mut fit = false;
        ui.horizontal(|ui| {
            if ui.button("Reset view").clicked() {
                s.reset_view(&self.initial);
            }
            fit = ui.button("Fit to visible").on_hover_text("centre and scale on the visible objects").clicked();
            ui.collapsing("?", |ui| ui.label(crate::viewer::state::KEY_HELP));
        });
        if fit {
            if let Phase::Ready(r) = &self.phase {
                s.fit_to_visible(&r.scene);
            }
        }
        ui.separator();
        ui.heading("Shading");
        let mut surface = s.input.surface;
        ui.horizontal(|ui| {
            ui.add_enabled_ui(editable, |ui| {
                ui.label("surface");
                ui.radio_value(&mut surface.mode, SurfaceMode::Smooth, "smooth");
                ui.radio_value(&mut surface.mode, SurfaceMode::Voxel, "voxel");
            });
        });
        // A label map with its scan: smooth surfaces placed by either
        // (--place); thresholds already follow the scan.
        if s.input.scene.is_some() {
            ui.horizontal(|ui| {
                ui.add_enabled_ui(editable && surface.mode == SurfaceMode::Smooth, |ui| {
                    ui.label("placed by");
                    ui.radio_value(&mut surface.place, Placement::Labels, "labels");
                    ui.radio_value(&mut surface.place, Placement::Scene, "scan");
                });
            });
        }
        let mut method = s.normals;
        if s.has_scene {
            ui.add_enabled_ui(editable, |ui| {
                ui.horizontal(|ui| {
                    ui.label("normals");
                    ui.radio_value(&mut method, NormalMethod::Object, "object");
                    ui.radio_value(&mut method, NormalMethod::Scene, "scene");
                })
            });
        }
        let sh = &mut s.params.shading;
        ui.add(egui::Slider::new(&mut sh.ka, 0.0..=1.0).text("ka"));
        ui.add(egui::Slider::new(&mut sh.kd, 0.0..=1.0).text("kd"));
        ui.add(egui::Slider::new(&mut sh.ks, 0.0..=1.0).text("ks"));
        ui.add(egui::Slider::new(&mut sh.ns, 1.0..=50.0).text("ns"));
        ui.checkbox(&mut sh.depth, "depth shading");
        if let Some(c) = &mut s.cuts {
            ui.separator();
            ui.heading("Cuts");
            if cut_controls(ui, c) {
                s.dirty = true;
            }
        }
        if s.params != before {
            s.dirty = true;
        }
        ui.separator();
        match (s.last_frame_ms, s.shown_divisor) {
            (Some(ms), 1) => ui.label(format!("last frame: {ms:.1} ms")),
            (Some(ms), d) => ui.label(format!("last frame: {ms:.1} ms (1/{d} side while turning)")),
            (None, _) => ui.label("last frame: -"),
        };
        ui.label(hover);
        ui.separator();
        ui.horizontal(|ui| {
            let label = ui.label("PNG file");
            ui.text_edit_singleline(&mut self.state.save_path).labelled_by(label.id);
        });
        ui.horizontal_wrapped(|ui| {
            let m = &mut self.state.marks;
            ui.checkbox(&mut m.outlines, "Outlines");
            ui.checkbox(&mut m.orientation_labels, "Letters");
            ui.checkbox(&mut m.scale_bar, "Scale bar");
            ui.checkbox(&mut m.legend, "Legend");
            ui.checkbox(&mut self.state.antialias, "Anti-alias")
                .on_hover_text(format!("Save PNG traces {ANTIALIAS} x {ANTIALIAS} rays a pixel (--supersample)"));
        });
        // A preview's image is not what the command line draws.
        let save = ui.add_enabled(editable, egui::Button::new("Save PNG")).clicked();
        if let Phase::Ready(r) = &self.phase {
            let line = self.state.command_line(&r.scene.objects, &r.loaded_objects);
            ui.label("Equivalent command:");
            ui.add(egui::Label::new(egui::RichText::new(&line).monospace()).wrap());
            if ui.button("Copy command").clicked() {
                ui.ctx().copy_text(line);
            }
        }
        if !self.state.status.is_empty() {
            ui.separator();
            ui.label(&self.state.status);
        }
        if save {
            self.save_png();
        }
        if method != self.state.normals {
            self.switch_normals(method);
        }
        if surface != self.state.input.surface {
            self.switch_surface(surface);
        }
    }

    /// What is under the cursor: `89 Temporal_Mid_L at voxel (x, y, z)`
    /// where the label has a name, `label 89 at ...` where it has none.
    fn hover_line(&self) -> String {
        let Some((label, v)) = self.state.hover else { return "under cursor: background".into() };
        let name = match &self.phase {
            Phase::Ready(r) => r.scene.objects.get(label).map(|o| o.name.clone()),
            _ => None,
        };
        let what = match name {
            Some(n) if n != format!("label {label}") => format!("{label} {n}"),
            _ => format!("label {label}"),
        };
        format!("under cursor: {what} at voxel ({}, {}, {})", v[0], v[1], v[2])
    }

    /// The object table: sort headers, the filter, and a row per object
    /// (colour, visibility, opacity, and a cell that selects). Edits on a
    /// selected row apply to the whole selection (`ViewerState::edit_targets`).
    pub(super) fn object_table(&mut self, ui: &mut egui::Ui) {
        use crate::viewer::state::{apply_edit, row_caption, row_volume, RowEdit, SortKey};
        let Phase::Ready(r) = &mut self.phase else { return };
        let s = &mut self.state;
        ui.heading("Objects");
        if r.refining.is_some() {
            ui.label("(while the surfaces are made)");
            ui.disable();
        }
        let mut changed = false;
        ui.horizontal(|ui| {
            if ui.button("show all").clicked() {
                r.scene.objects.set_all_visible(true);
                changed = true;
            }
            if ui.button("hide all").clicked() {
                r.scene.objects.set_all_visible(false);
                changed = true;
            }
            let any = !s.selection.is_empty();
            if ui.add_enabled(any, egui::Button::new("show only selected")).clicked() {
                let only: Vec<u16> = s.selection.iter().copied().collect();
                r.scene.objects.show_only(&only);
                changed = true;
            }
        });
        ui.horizontal(|ui| {
            let label = ui.label("filter");
            ui.text_edit_singleline(&mut s.filter).labelled_by(label.id);
        });
        ui.horizontal(|ui| {
            ui.label("sort by");
            for key in SortKey::ALL {
                let arrow = match (s.sort == key, s.sort_descending) {
                    (false, _) => "",
                    (true, false) => " ^",
                    (true, true) => " v",
                };
                if ui.selectable_label(s.sort == key, format!("{}{arrow}", key.title())).clicked() {
                    s.sort_by(key);
                }
            }
        });
        if s.selection.len() > 1 {
            ui.label(format!("{} selected: edits apply to all", s.selection.len()));
        }
        let rows = s.table_rows(&r.scene.objects);
        let voxel_ml = crate::info::voxel_ml(r.scene.labels.spacing);
        let (range, toggle) = ui.input(|i| (i.modifiers.shift, i.modifiers.command || i.modifiers.ctrl));
        let scroll_to = s.scroll_to.take();
        let mut edit: Option<(u16, RowEdit)> = None;
        let mut clicked: Option<u16> = None;
        egui::ScrollArea::vertical().show(ui, |ui| {
            egui::Grid::new("objects").striped(true).num_columns(4).show(ui, |ui| {
                ui.spacing_mut().slider_width = 60.0;
                for &l in &rows {
                    let o = &mut r.scene.objects.objects[l as usize];
                    if ui.color_edit_button_srgb(&mut o.color).changed() {
                        edit = Some((l, RowEdit::Color(o.color)));
                    }
                    if ui.checkbox(&mut o.visible, o.name.clone()).changed() {
                        edit = Some((l, RowEdit::Visible(o.visible)));
                    }
                    let slider = egui::Slider::new(&mut o.opacity, 0.0..=1.0).fixed_decimals(2);
                    let slider = ui.add(slider).accessible_name(format!("opacity of {}", o.name));
                    if slider.on_hover_text("opacity").changed() {
                        edit = Some((l, RowEdit::Opacity(o.opacity)));
                    }
                    let selected = s.selection.contains(&l);
                    let cell = ui.selectable_label(selected, row_caption(o)).on_hover_text(row_volume(o, voxel_ml));
                    if cell.clicked() {
                        clicked = Some(l);
                    }
                    if scroll_to == Some(l) {
                        cell.scroll_to_me(Some(egui::Align::Center));
                    }
                    ui.end_row();
                }
            });
        });
        if let Some(l) = clicked {
            s.click_row(l, &rows, range, toggle);
        }
        if let Some((l, e)) = edit {
            apply_edit(&mut r.scene.objects, &s.edit_targets(l), e);
            changed = true;
        }
        if changed {
            self.objects_changed();
        }
    }
}

/// The cut controls: the plane with its position and flip, and the crop
/// box's six bounds; true when something changed.
fn cut_controls(ui: &mut egui::Ui, c: &mut crate::viewer::cut_controls::CutControls) -> bool {
    use crate::viewer::cut_controls::CutPlane;
    let before = c.clone();
    egui::ComboBox::from_label("cut plane").selected_text(c.plane.name()).show_ui(ui, |ui| {
        for p in CutPlane::ALL {
            ui.selectable_value(&mut c.plane, p, p.name());
        }
    });
    if c.plane != CutPlane::Off {
        let reach = c.reach_mm;
        ui.add(egui::Slider::new(&mut c.offset_mm, -reach..=reach).text("position").suffix(" mm"));
        ui.checkbox(&mut c.flip, "flip");
    }
    let mut dragging = false;
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let n = c.dims[a];
        let [lo, hi] = &mut c.crop[a];
        ui.horizontal(|ui| {
            let r0 = ui.add(egui::Slider::new(lo, 0..=n - 1).text(format!("{name} from")));
            let r1 = ui.add(egui::Slider::new(hi, 1..=n).text("to"));
            dragging |= r0.dragged() || r1.dragged();
        });
        // Each axis keeps at least one voxel.
        if *lo >= *hi {
            if *hi == before.crop[a][1] {
                *hi = (*lo + 1).min(n);
                *lo = *hi - 1;
            } else {
                *lo = (*hi - 1).max(0);
            }
        }
    }
    if ui.button("Clear cuts").clicked() {
        c.clear();
    }
    let changed = *c != before;
    c.dragging = dragging;
    changed || c.dragging != before.dragging
}
