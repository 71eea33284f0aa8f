//! The viewer, driven headless by egui_kittest on lavapipe (no X server):
//! sliders, visibility, picking and dragging act on the rendered image.

mod common;
use egui::accesskit::Role;
use egui::{Event, PointerButton, Pos2};
use egui_kittest::kittest::{NodeT, Queryable};
use egui_kittest::Harness;
use std::time::{Duration, Instant};
use surfcast::io::scn;
use surfcast::scene::InputOptions;
use surfcast::surface::{Placement, SurfaceMode, SurfaceOptions};
use surfcast::view::RenderParams;
use surfcast::viewer::{ViewerApp, ViewerState};
use surfcast::volume::{Dims, Samples, Volume};

/// Two boxes side by side along x: label 1 (x 4..12) and label 2 (x 14..20).
fn phantom_file(dir: &std::path::Path) -> std::path::PathBuf {
    let d = Dims::new(24, 24, 24);
    let mut labels = vec![0u8; d.len()];
    for z in 4..20 {
        for y in 4..20 {
            for x in 4..12 {
                labels[d.index(x, y, z)] = 1;
            }
            for x in 14..20 {
                labels[d.index(x, y, z)] = 2;
            }
        }
    }
    let path = dir.join("two.scn");
    scn::write(std::fs::File::create(&path).unwrap(), &Volume::new(d, [1.0; 3], Samples::U8(labels))).unwrap();
    path
}

/// A harness with the app loaded and the first frame rendered, or None
/// (skipped) without a GPU outside CI.
/// Moves the pointer to `start` and presses the primary button there.
fn press(h: &mut Harness<'static, ViewerApp>, start: egui::Pos2) {
    h.event(Event::PointerMoved(start));
    h.event(Event::PointerButton {
        pos: start,
        button: PointerButton::Primary,
        pressed: true,
        modifiers: Default::default(),
    });
    h.step();
}

/// Releases the primary button at `end`.
fn release(h: &mut Harness<'static, ViewerApp>, end: egui::Pos2) {
    h.event(Event::PointerButton {
        pos: end,
        button: PointerButton::Primary,
        pressed: false,
        modifiers: Default::default(),
    });
    h.step();
}

/// Presses the primary button at `start` and drags 10 points right, a
/// frame each.
fn press_and_drag(h: &mut Harness<'static, ViewerApp>, start: egui::Pos2) {
    press(h, start);
    h.event(Event::PointerMoved(start + egui::vec2(10.0, 0.0)));
    h.step();
}

fn ready_harness(dir: &std::path::Path) -> Option<Harness<'static, ViewerApp>> {
    ready_harness_with(InputOptions { input: phantom_file(dir), ..Default::default() })
}

fn ready_harness_with(input: InputOptions) -> Option<Harness<'static, ViewerApp>> {
    common::gpu()?;
    Some(ready_harness_of(ViewerState::new(input, RenderParams::default())))
}

/// A harness of `state`, loaded and its first frame rendered.
fn ready_harness_of(state: ViewerState) -> Harness<'static, ViewerApp> {
    let mut h = harness(state);
    step_until(&mut h, "viewer did not load", |app| app.is_ready() && app.image_rect.is_some());
    h.step();
    h
}

/// The viewer of `state` in a harness, not stepped yet.
fn harness(state: ViewerState) -> Harness<'static, ViewerApp> {
    Harness::builder()
        .with_size([1100.0, 700.0])
        .wgpu_setup(surfcast::viewer::wgpu_setup())
        .build_eframe(|_cc| ViewerApp::new(state))
}

/// Steps `h` until `done`, failing on a viewer error, or after 60 s with
/// `what` as the message.
fn step_until(h: &mut Harness<'static, ViewerApp>, what: &str, done: impl Fn(&ViewerApp) -> bool) {
    let start = Instant::now();
    while !done(h.state()) {
        assert!(h.state().error().is_none(), "viewer failed: {:?}", h.state().error());
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{what}: ready {}, image {:?}, status {:?}",
            h.state().is_ready(),
            h.state().image_rect,
            h.state().state.status
        );
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
}

fn click(h: &mut Harness<ViewerApp>, pos: Pos2) {
    h.event(Event::PointerMoved(pos));
    h.event(Event::PointerButton { pos, button: PointerButton::Primary, pressed: true, modifiers: Default::default() });
    h.step();
    h.event(Event::PointerButton {
        pos,
        button: PointerButton::Primary,
        pressed: false,
        modifiers: Default::default(),
    });
    h.step();
    h.step();
}

/// Screen position (points) of image pixel (u, v).
fn screen_pos(h: &Harness<ViewerApp>, u: u32, v: u32) -> Pos2 {
    let r = h.state().image_rect.unwrap();
    r.min + egui::vec2(u as f32 + 0.5, v as f32 + 0.5) / h.ctx.pixels_per_point()
}

fn pixel_with_label(f: &surfcast::frame::Frame, label: u16) -> (u32, u32) {
    // The pixel of that label nearest the centre of its region.
    let pts: Vec<(u32, u32)> =
        (0..f.ids.len()).filter(|&i| f.ids[i] == label).map(|i| (i as u32 % f.width, i as u32 / f.width)).collect();
    assert!(!pts.is_empty(), "label {label} not in the image");
    let (su, sv) = pts.iter().fold((0u64, 0u64), |a, p| (a.0 + p.0 as u64, a.1 + p.1 as u64));
    let c = ((su / pts.len() as u64) as u32, (sv / pts.len() as u64) as u32);
    *pts.iter().min_by_key(|p| (p.0 as i64 - c.0 as i64).pow(2) + (p.1 as i64 - c.1 as i64).pow(2)).unwrap()
}

#[test]
fn moving_the_tilt_slider_changes_the_rendered_image() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let before = h.state_mut().read_frame().unwrap();
    assert!(before.ids.contains(&1) && before.ids.contains(&2));
    // The image is on screen: the central panel is not all background.
    let shot = h.render().unwrap();
    let r = h.state().image_rect.unwrap();
    let lit = (r.min.x as u32..r.max.x as u32)
        .flat_map(|x| (r.min.y as u32..r.max.y as u32).map(move |y| (x, y)))
        .filter(|&(x, y)| shot.get_pixel(x, y).0[0] > 60)
        .count();
    assert!(lit > 500, "the rendered volume is drawn in the window ({lit} lit pixels)");
    let rail = h.get_by_role_and_label(Role::Slider, "tilt").rect();
    click(&mut h, egui::pos2(rail.min.x + 0.8 * rail.width(), rail.center().y));
    let tilt = h.state().state.params.tilt_deg;
    assert!(tilt > 60.0, "tilt slider moved to {tilt}");
    let after = h.state_mut().read_frame().unwrap();
    assert_ne!(before.ids, after.ids, "the image changed with the tilt");
}

#[test]
fn hiding_an_object_removes_its_label_from_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    h.get_by_role_and_label(Role::CheckBox, "label 2").click();
    h.step();
    h.step();
    let f = h.state_mut().read_frame().unwrap();
    assert!(!f.ids.contains(&2), "label 2 is hidden");
    assert!(f.ids.contains(&1), "label 1 is still shown");
    assert!(!h.state().objects().unwrap().is_visible(2));
    assert!(h.state().command_line().unwrap().contains("--hide 2"));
    h.get_by_label("show all").click();
    h.step();
    h.step();
    assert!(h.state_mut().read_frame().unwrap().ids.contains(&2));
}

#[test]
fn clicking_a_pixel_selects_its_object_and_shows_the_voxel() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    assert!(h.state().holds_jump_cubes(), "a small volume's picking jumps");
    let f = h.state_mut().read_frame().unwrap();
    for label in [2u16, 1] {
        let (u, v) = pixel_with_label(&f, label);
        let pos = screen_pos(&h, u, v);
        click(&mut h, pos);
        assert_eq!(h.state().state.selected, Some(label), "clicked pixel ({u}, {v})");
        assert_eq!(h.state().state.selection, std::collections::BTreeSet::from([label]), "the picked row is selected");
        let (hover_label, voxel) = h.state().state.hover.expect("a voxel under the cursor");
        assert_eq!(hover_label, label);
        let x_range = if label == 1 { 4..12 } else { 14..20 };
        assert!(x_range.contains(&voxel[0]) && voxel[2] == 4, "voxel {voxel:?} of label {label}: the near face z = 4");
    }
}

#[test]
fn the_cursor_line_names_the_object_under_it() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("names.txt");
    std::fs::write(&table, "2 50 200 50 1 1 1 \"Spleen\"\n").unwrap();
    let input = InputOptions { input: phantom_file(dir.path()), colors: Some(table), ..Default::default() };
    let Some(mut h) = ready_harness_with(input) else { return };
    let f = h.state_mut().read_frame().unwrap();
    for (label, shown) in [(2u16, "2 Spleen"), (1, "label 1")] {
        let (u, v) = pixel_with_label(&f, label);
        let pos = screen_pos(&h, u, v);
        click(&mut h, pos);
        let (_, voxel) = h.state().state.hover.expect("a voxel under the cursor");
        let line = format!("under cursor: {shown} at voxel ({}, {}, {})", voxel[0], voxel[1], voxel[2]);
        h.get_by_label(&line);
    }
}

#[test]
fn keys_turn_zoom_reset_hide_and_show() {
    use surfcast::viewer::state::{KEY_BIG_STEP_DEG, KEY_STEP_DEG, KEY_ZOOM};
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let before = h.state_mut().read_frame().unwrap();
    let p0 = h.state().state.params;
    h.key_press(egui::Key::ArrowRight);
    h.step();
    h.step();
    let p = h.state().state.params;
    assert!((p.spin_deg - (p0.spin_deg + KEY_STEP_DEG)).abs() < 1e-4, "{p:?}");
    assert!(h.state_mut().read_frame().unwrap().rgba != before.rgba, "the image did not turn");
    h.key_press_modifiers(egui::Modifiers::SHIFT, egui::Key::ArrowUp);
    h.key_press(egui::Key::Plus);
    h.step();
    let p = h.state().state.params;
    assert!((p.tilt_deg - (p0.tilt_deg + KEY_BIG_STEP_DEG)).abs() < 1e-4, "{p:?}");
    assert!((p.zoom - p0.zoom * KEY_ZOOM).abs() < 1e-4, "{p:?}");
    h.key_press(egui::Key::R);
    h.step();
    let p = h.state().state.params;
    assert_eq!((p.tilt_deg, p.spin_deg, p.zoom), (p0.tilt_deg, p0.spin_deg, p0.zoom));
    // H hides the selected object, S shows all again.
    let (u, v) = pixel_with_label(&before, 2);
    let pos = screen_pos(&h, u, v);
    click(&mut h, pos);
    h.key_press(egui::Key::H);
    h.step();
    h.step();
    assert!(!h.state_mut().read_frame().unwrap().ids.contains(&2), "label 2 still drawn after H");
    h.key_press(egui::Key::S);
    h.step();
    h.step();
    assert!(h.state_mut().read_frame().unwrap().ids.contains(&2), "label 2 not back after S");
}

#[test]
fn the_filter_narrows_the_object_table() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("names.txt");
    std::fs::write(&table, "1 200 50 50 1 1 1 \"Left liver\"\n2 50 200 50 1 1 1 \"Spleen\"\n").unwrap();
    let input = InputOptions { input: phantom_file(dir.path()), colors: Some(table), ..Default::default() };
    let Some(mut h) = ready_harness_with(input) else { return };
    assert!(h.query_by_role_and_label(Role::CheckBox, "Left liver").is_some());
    assert!(h.query_by_role_and_label(Role::CheckBox, "Spleen").is_some());
    h.state_mut().state.filter = "SPLE".into();
    h.step();
    h.step();
    assert!(h.query_by_role_and_label(Role::CheckBox, "Left liver").is_none(), "the filter kept Left liver");
    assert!(h.query_by_role_and_label(Role::CheckBox, "Spleen").is_some());
    // A number matches its label; words must all match.
    h.state_mut().state.filter = "1".into();
    h.step();
    assert!(h.query_by_role_and_label(Role::CheckBox, "Left liver").is_some());
    assert!(h.query_by_role_and_label(Role::CheckBox, "Spleen").is_none());
    h.state_mut().state.filter = "left spleen".into();
    h.step();
    assert!(h.query_by_role_and_label(Role::CheckBox, "Left liver").is_none());
    assert!(h.query_by_role_and_label(Role::CheckBox, "Spleen").is_none());
}

#[test]
fn a_drag_rotates() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let before = h.state_mut().read_frame().unwrap();
    let start = h.state().image_rect.unwrap().center();
    press(&mut h, start);
    for i in 1..=10 {
        h.event(Event::PointerMoved(start + egui::vec2(5.0 * i as f32, -3.0 * i as f32)));
        h.step();
    }
    let end = start + egui::vec2(50.0, -30.0);
    release(&mut h, end);
    h.step();
    let p = h.state().state.params;
    assert!(p.spin_deg > 10.0, "dragging right spins (spin {})", p.spin_deg);
    assert!(p.tilt_deg > 5.0, "dragging up tilts (tilt {})", p.tilt_deg);
    assert_ne!(before.ids, h.state_mut().read_frame().unwrap().ids, "the image turned");
}

/// Runs the `surfcast render ...` line the viewer shows, writing into
/// `dir`, and reads the image it wrote.
fn run_shown_command(line: &str, dir: &std::path::Path) -> image::RgbaImage {
    let again = dir.join("again.png");
    let mut args: Vec<String> = line.split_whitespace().skip(1).map(String::from).collect();
    let o = args.iter().position(|a| a == "-o").unwrap();
    args[o + 1] = again.display().to_string();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_surfcast")).args(&args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    image::open(&again).unwrap().to_rgba8()
}

/// Names the PNG file `path` and clicks "Save PNG": saved.
fn save_png_as(h: &mut Harness<'static, ViewerApp>, path: &std::path::Path) {
    h.state_mut().state.save_path = path.display().to_string();
    h.step();
    h.get_by_label("Save PNG").click();
    h.step();
    h.step();
    assert!(h.state().state.status.starts_with("saved"), "{}", h.state().state.status);
}

#[test]
fn save_png_writes_what_the_equivalent_render_command_writes() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    // Change the view and hide an object, then save.
    h.get_by_role_and_label(Role::CheckBox, "label 1").click();
    h.step();
    let rail = h.get_by_role_and_label(Role::Slider, "spin").rect();
    click(&mut h, egui::pos2(rail.min.x + 0.3 * rail.width(), rail.center().y));
    h.state_mut().set_color(2, [10, 200, 30]);
    h.step();
    // A name that is not a PNG's is refused, and nothing written.
    let jpg = dir.path().join("saved.jpg");
    h.state_mut().state.save_path = jpg.display().to_string();
    h.step();
    h.get_by_label("Save PNG").click();
    h.step();
    let status = h.state().state.status.clone();
    assert!(status.contains("saved.jpg") && status.contains(".png"), "{status}");
    assert!(!jpg.exists());
    let saved = dir.path().join("saved.png");
    save_png_as(&mut h, &saved);
    let line = h.state().command_line().unwrap();
    assert!(line.contains("--hide 1") && line.contains("--size") && line.contains("--color 2=0ac81e"), "{line}");
    // Run the command line it shows, writing elsewhere.
    let a = image::open(&saved).unwrap().to_rgba8();
    let b = run_shown_command(&line, dir.path());
    assert_eq!(a.dimensions(), b.dimensions());
    assert!(a == b, "the viewer's PNG and the command line's PNG differ");
}

#[test]
fn placing_by_the_scan_redraws_and_save_png_writes_what_its_command_writes() {
    let dir = tempfile::tempdir().unwrap();
    let (mask, scan) = common::write_scan_and_its_mask(dir.path(), |_, v| (v >= 1000) as u8);
    let input = InputOptions { input: mask, scene: Some(scan), ..Default::default() };
    let Some(mut h) = ready_harness_with(input) else { return };
    let before = h.state_mut().read_frame().unwrap();
    assert!(!h.state().command_line().unwrap().contains("--place"));
    // "placed by: scan" makes the field from the scan, found on the spot.
    h.get_by_role_and_label(Role::RadioButton, "scan").click();
    h.step();
    h.step();
    assert_eq!(h.state().state.input.surface.place, Placement::Scene);
    let line = h.state().command_line().unwrap();
    assert!(line.contains("--scene") && line.contains("--place scene"), "{line}");
    let after = h.state_mut().read_frame().unwrap();
    assert!(after.rgba != before.rgba, "the surface placed by the scan is drawn");
    assert!(
        h.state().state.status.is_empty() || !h.state().state.status.contains("--place"),
        "{}",
        h.state().state.status
    );
    let saved = dir.path().join("saved.png");
    save_png_as(&mut h, &saved);
    let line = h.state().command_line().unwrap();
    let a = image::open(&saved).unwrap().to_rgba8();
    let b = run_shown_command(&line, dir.path());
    assert!(a == b, "the viewer's PNG and the command line's PNG differ");
    // Voxel surfaces have no placement to choose.
    h.get_by_role_and_label(Role::RadioButton, "voxel").click();
    h.step();
    assert!(h.get_by_role_and_label(Role::RadioButton, "labels").accesskit_node().is_disabled());
    // A file dropped on the window has no scan: it opens placed by its
    // labels (--place scene alone would refuse it).
    drop_file(&mut h, &phantom_file(dir.path()));
    step_until(&mut h, "the dropped file did not load", |app| app.is_ready() && app.image_rect.is_some());
    assert!(h.state().error().is_none());
    let line = h.state().command_line().unwrap();
    assert!(line.contains("two.scn") && !line.contains("--place") && !line.contains("--scene"), "{line}");
}

#[test]
fn anti_aliased_save_png_writes_what_its_supersampled_command_writes() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let rail = h.get_by_role_and_label(Role::Slider, "spin").rect();
    click(&mut h, egui::pos2(rail.min.x + 0.3 * rail.width(), rail.center().y));
    let (plain, smooth) = (dir.path().join("plain.png"), dir.path().join("antialiased.png"));
    save_png_as(&mut h, &plain);
    h.get_by_role_and_label(Role::CheckBox, "Anti-alias").click();
    h.step();
    save_png_as(&mut h, &smooth);
    let line = h.state().command_line().unwrap();
    assert!(line.contains(" --supersample 3 -o "), "{line}");
    let (a, b) = (image::open(&plain).unwrap().to_rgba8(), image::open(&smooth).unwrap().to_rgba8());
    assert_eq!(a.dimensions(), b.dimensions());
    assert!(a != b, "anti-aliasing changed nothing");
    assert!(b == run_shown_command(&line, dir.path()), "the viewer's PNG and the command line's PNG differ");
    // The image shown renders at its own size again.
    h.step();
    let f = h.state_mut().read_frame().unwrap();
    assert_eq!((f.width, f.height), a.dimensions());
}

/// The outlines, the letters, the scale bar and the legend that "Save PNG"
/// writes are those of the command line it shows.
#[test]
fn save_png_writes_the_marks_the_command_line_names() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let (plain, marked) = (dir.path().join("plain.png"), dir.path().join("marked.png"));
    save_png_as(&mut h, &plain);
    for name in ["Outlines", "Letters", "Scale bar", "Legend"] {
        h.get_by_role_and_label(Role::CheckBox, name).click();
        h.step();
    }
    save_png_as(&mut h, &marked);
    let line = h.state().command_line().unwrap();
    assert!(line.contains(" --outlines --orientation-labels --scale-bar --legend -o "), "{line}");
    let (a, b) = (image::open(&plain).unwrap().to_rgba8(), image::open(&marked).unwrap().to_rgba8());
    let changed = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(changed > 100, "the marks are drawn ({changed} pixels)");
    assert!(b == run_shown_command(&line, dir.path()), "the viewer's PNG and the command line's PNG differ");
}

#[test]
fn the_surface_toggle_switches_modes_and_save_png_follows() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let smooth = h.state_mut().read_frame().unwrap();
    h.get_by_role_and_label(Role::RadioButton, "voxel").click();
    h.step();
    h.step();
    assert_eq!(h.state().state.input.surface.mode, surfcast::surface::SurfaceMode::Voxel);
    let voxel = h.state_mut().read_frame().unwrap();
    assert!(voxel.rgba != smooth.rgba, "voxel surfaces look the same as smooth ones");
    let saved = dir.path().join("voxel.png");
    save_png_as(&mut h, &saved);
    let line = h.state().command_line().unwrap();
    assert!(line.contains("--surface voxel"), "{line}");
    assert!(image::open(&saved).unwrap().to_rgba8() == run_shown_command(&line, dir.path()));
    // And back to smooth: the first image again.
    h.get_by_role_and_label(Role::RadioButton, "smooth").click();
    h.step();
    h.step();
    assert!(h.state_mut().read_frame().unwrap().rgba == smooth.rgba, "smooth again is not the first image");
}

#[test]
fn viewer_state_turns_and_zooms_as_the_mouse_says() {
    use surfcast::viewer::state::{wrap_degrees, DEGREES_PER_POINT};
    let mut s = ViewerState::new(InputOptions::default(), RenderParams { tilt_deg: 170.0, ..Default::default() });
    s.dirty = false;
    s.drag(10.0, 0.0);
    assert!((s.params.spin_deg - 10.0 * DEGREES_PER_POINT).abs() < 1e-5 && s.dirty);
    s.drag(0.0, -50.0); // up
    assert!((s.params.tilt_deg - wrap_degrees(170.0 + 50.0 * DEGREES_PER_POINT)).abs() < 1e-4);
    assert!((-180.0..180.0).contains(&s.params.tilt_deg), "angles wrap into [-180, 180)");
    assert_eq!(wrap_degrees(190.0), -170.0);
    assert_eq!(wrap_degrees(-181.0), 179.0);
    let z = s.params.zoom;
    s.scroll(100.0);
    assert!(s.params.zoom > z, "scrolling up zooms in");
    s.scroll(-1e6);
    assert!(s.params.zoom >= 0.1, "zoom is bounded");
    s.set_size(300);
    s.reset_view(&RenderParams::default());
    assert_eq!(s.params, RenderParams { size: Some(300), ..Default::default() });
}

/// Five slabs along x, labels 1..=5, named out of alphabetical order.
fn five_objects(dir: &std::path::Path) -> InputOptions {
    let d = Dims::new(24, 24, 24);
    let mut labels = vec![0u8; d.len()];
    for z in 4..20 {
        for y in 4..20 {
            for x in 2..22 {
                if (x - 2) % 4 < 3 {
                    labels[d.index(x, y, z)] = ((x - 2) / 4 + 1) as u8;
                }
            }
        }
    }
    let path = dir.join("five.scn");
    scn::write(std::fs::File::create(&path).unwrap(), &Volume::new(d, [1.0; 3], Samples::U8(labels))).unwrap();
    let table = dir.join("five.txt");
    let names = ["delta", "Alpha", "echo", "charlie", "bravo"];
    let lines: String =
        names.iter().enumerate().map(|(i, n)| format!("{} 200 200 200 1 1 1 \"{n}\"\n", i + 1)).collect();
    std::fs::write(&table, lines).unwrap();
    InputOptions { input: path, colors: Some(table), ..Default::default() }
}

/// Clicks the middle of `rect` with `modifiers` held from the frame before
/// the press to the frame after the release, as a user holding shift does.
fn click_with(h: &mut Harness<ViewerApp>, rect: egui::Rect, modifiers: egui::Modifiers) {
    let pos = rect.center();
    h.event(Event::ModifiersChanged(modifiers));
    h.event(Event::PointerMoved(pos));
    h.step();
    h.event(Event::PointerButton { pos, button: PointerButton::Primary, pressed: true, modifiers });
    h.step();
    h.event(Event::PointerButton { pos, button: PointerButton::Primary, pressed: false, modifiers });
    h.step();
    h.event(Event::ModifiersChanged(egui::Modifiers::default()));
    h.step();
    h.step();
}

/// Clicks row `label`'s selecting cell with `modifiers`.
fn click_row(h: &mut Harness<ViewerApp>, label: u16, modifiers: egui::Modifiers) {
    let rect = row_cell(h, label);
    click_with(h, rect, modifiers);
}

/// The rect of row `label`'s selecting cell.
fn row_cell(h: &Harness<ViewerApp>, label: u16) -> egui::Rect {
    let o = h.state().objects().unwrap().get(label).unwrap().clone();
    h.get_by_label(&surfcast::viewer::state::row_caption(&o)).rect()
}

fn opacities(h: &Harness<ViewerApp>) -> Vec<f32> {
    h.state().objects().unwrap().objects.iter().skip(1).map(|o| o.opacity).collect()
}

#[test]
fn one_opacity_change_applies_to_the_whole_selection() {
    use egui::Modifiers;
    use std::collections::BTreeSet;
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness_with(five_objects(dir.path())) else { return };
    assert_eq!(h.state().table_rows().unwrap(), vec![1, 2, 3, 4, 5]);
    let before = h.state_mut().read_frame().unwrap();
    for l in 1..=5u16 {
        assert!(before.ids.contains(&l), "label {l} drawn at first");
    }
    // Click 2, shift-click 4: rows 2..=4; ctrl-click 3 takes it out again.
    click_row(&mut h, 2, Modifiers::default());
    assert_eq!(h.state().state.selection, BTreeSet::from([2]));
    click_row(&mut h, 4, Modifiers::SHIFT);
    assert_eq!(h.state().state.selection, BTreeSet::from([2, 3, 4]), "shift-click selects the range");
    click_row(&mut h, 3, Modifiers::CTRL);
    assert_eq!(h.state().state.selection, BTreeSet::from([2, 4]), "ctrl-click toggles");
    // One change on the slider of a selected row (Alpha is label 2).
    h.get_by_role_and_label(Role::Slider, "opacity of Alpha").set_value_accesskit(0.0);
    h.step();
    h.step();
    assert_eq!(opacities(&h), vec![1.0, 0.0, 1.0, 0.0, 1.0]);
    // Opacity 0 draws like hidden: the scene and the GPU took the change.
    let f = h.state_mut().read_frame().unwrap();
    assert!(!f.ids.contains(&2) && !f.ids.contains(&4), "labels 2 and 4 still drawn at opacity 0");
    assert!(f.ids.contains(&1) && f.ids.contains(&3) && f.ids.contains(&5));
    h.get_by_role_and_label(Role::Slider, "opacity of charlie").set_value_accesskit(0.5);
    h.step();
    h.step();
    assert_eq!(opacities(&h), vec![1.0, 0.5, 1.0, 0.5, 1.0]);
    let line = h.state().command_line().unwrap();
    assert!(line.contains("--opacity 2=0.5 --opacity 4=0.5") && !line.contains("--opacity 3"), "{line}");
    // A row outside the selection changes alone.
    h.get_by_role_and_label(Role::Slider, "opacity of echo").set_value_accesskit(0.25);
    h.step();
    assert_eq!(opacities(&h), vec![1.0, 0.5, 0.25, 0.5, 1.0]);
    // So does visibility: unticking a selected row hides the selection.
    h.get_by_role_and_label(Role::CheckBox, "charlie").click();
    h.step();
    h.step();
    let visible: Vec<bool> = h.state().objects().unwrap().objects.iter().skip(1).map(|o| o.visible).collect();
    assert_eq!(visible, vec![true, false, true, false, true]);
}

#[test]
fn show_only_selected_leaves_exactly_the_selection_visible() {
    use egui::Modifiers;
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness_with(five_objects(dir.path())) else { return };
    click_row(&mut h, 1, Modifiers::default());
    click_row(&mut h, 5, Modifiers::CTRL);
    click_row(&mut h, 3, Modifiers::CTRL);
    h.get_by_label("show only selected").click();
    h.step();
    h.step();
    let visible: Vec<u16> = h.state().objects().unwrap().present().filter(|o| o.visible).map(|o| o.label).collect();
    assert_eq!(visible, vec![1, 3, 5]);
    let mut drawn = h.state_mut().read_frame().unwrap().ids;
    drawn.sort();
    drawn.dedup();
    assert_eq!(drawn, vec![0, 1, 3, 5]);
}

#[test]
fn sorting_by_name_orders_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness_with(five_objects(dir.path())) else { return };
    // The table's rows top to bottom, by their visibility boxes.
    let shown = |h: &Harness<ViewerApp>| -> Vec<String> {
        let names = ["delta", "Alpha", "echo", "charlie", "bravo"];
        let mut rows: Vec<(f32, String)> = names
            .iter()
            .map(|n| (h.get_by_role_and_label(Role::CheckBox, n).rect().center().y, n.to_string()))
            .collect();
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        rows.into_iter().map(|r| r.1).collect()
    };
    assert_eq!(shown(&h), ["delta", "Alpha", "echo", "charlie", "bravo"], "by label at first");
    h.get_by_label("name").click();
    h.step();
    h.step();
    assert_eq!(shown(&h), ["Alpha", "bravo", "charlie", "delta", "echo"]);
    assert_eq!(h.state().table_rows().unwrap(), vec![2, 5, 4, 1, 3]);
    // Clicked again, the other way round; voxels then label as ties.
    h.get_by_label("name ^").click();
    h.step();
    h.step();
    assert_eq!(shown(&h), ["echo", "delta", "charlie", "bravo", "Alpha"]);
}

#[test]
fn picking_an_object_scrolls_the_table_to_its_row() {
    // 80 labels: 1..=79 single voxels along an edge, 80 a box in the middle,
    // so row 80 starts far below the window.
    let dir = tempfile::tempdir().unwrap();
    let d = Dims::new(24, 24, 24);
    let mut labels = vec![0u16; d.len()];
    for l in 1..80usize {
        labels[d.index(l % 24, 0, 23 - l / 24)] = l as u16;
    }
    for z in 6..18 {
        for y in 6..18 {
            for x in 6..18 {
                labels[d.index(x, y, z)] = 80;
            }
        }
    }
    let path = dir.path().join("many.scn");
    scn::write(std::fs::File::create(&path).unwrap(), &Volume::new(d, [1.0; 3], Samples::U16(labels))).unwrap();
    let Some(mut h) = ready_harness_with(InputOptions { input: path, ..Default::default() }) else { return };
    let height = 700.0;
    assert!(row_cell(&h, 80).min.y > height, "row 80 starts out of sight: {:?}", row_cell(&h, 80));
    let f = h.state_mut().read_frame().unwrap();
    let (u, v) = pixel_with_label(&f, 80);
    let pos = screen_pos(&h, u, v);
    click(&mut h, pos);
    // The scroll is animated (a fraction of a second).
    for _ in 0..40 {
        h.step();
    }
    assert_eq!(h.state().state.selection, std::collections::BTreeSet::from([80]));
    let r = row_cell(&h, 80);
    assert!(r.min.y >= 0.0 && r.max.y <= height, "row 80 scrolled into sight: {r:?}");
}

#[test]
fn after_a_slow_frame_turning_renders_smaller_and_stopping_renders_full_once() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let side = h.state().state.params.size.unwrap();
    assert_eq!(h.state_mut().read_frame().unwrap().width, side, "full resolution at rest");
    // The last full frame took 100 ms, over the 33 ms budget: a quarter of
    // the pixels (half the side) fits.
    h.state_mut().state.full_frame_ms = Some(100.0);
    let start = h.state().image_rect.unwrap().center();
    press_and_drag(&mut h, start);
    let f = h.state_mut().read_frame().unwrap();
    assert_eq!((f.width, f.height), (side / 2, side / 2), "dragging after a slow frame: half the side");
    assert!(f.ids.contains(&1) && f.ids.contains(&2), "the reduced image shows the objects");
    assert_eq!(h.state().state.shown_divisor, 2);
    // Five pointer moves in one frame make one render, of their sum (the
    // harness runs a frame per queued event: these go into one frame's input).
    let (renders, spin) = (h.state().state.renders, h.state().state.params.spin_deg);
    for i in 1..=5 {
        h.input_mut().events.push(Event::PointerMoved(start + egui::vec2(10.0 + 4.0 * i as f32, 0.0)));
    }
    h.step();
    assert_eq!(h.state().state.renders, renders + 1, "one render for a frame's five moves");
    let turned = h.state().state.params.spin_deg - spin;
    let expected = 20.0 * surfcast::viewer::state::DEGREES_PER_POINT;
    assert!((turned - expected).abs() < 1e-3, "turned {turned}°, expected {expected}°");
    // Held still: nothing new to render.
    h.step();
    assert_eq!(h.state().state.renders, renders + 1);
    assert_eq!(h.state_mut().read_frame().unwrap().width, side / 2, "still held: still reduced");
    let end = start + egui::vec2(30.0, 0.0);
    release(&mut h, end);
    h.step();
    h.step();
    assert_eq!(h.state_mut().read_frame().unwrap().width, side, "released: full resolution");
    assert_eq!(h.state().state.renders, renders + 2, "full resolution once");
    assert_eq!(h.state().state.shown_divisor, 1);
    // A view key held down turns the view at the reduced size too.
    h.state_mut().state.full_frame_ms = Some(1000.0);
    h.key_down(egui::Key::ArrowRight);
    h.step();
    assert_eq!(h.state_mut().read_frame().unwrap().width, side / 4, "key held after a 1 s frame: a quarter side");
    h.key_up(egui::Key::ArrowRight);
    h.step();
    h.step();
    assert_eq!(h.state_mut().read_frame().unwrap().width, side, "key released: full resolution");
    // With the level of detail off, a drag renders at full resolution.
    h.state_mut().state.lod = false;
    h.state_mut().state.full_frame_ms = Some(1000.0);
    press_and_drag(&mut h, start);
    assert_eq!(h.state_mut().read_frame().unwrap().width, side, "--lod off");
}

#[test]
fn the_window_shows_the_new_image_after_the_surface_switch() {
    // The switch makes the renderer's targets again at the same size: the
    // window must show the new texture, not keep the old one.
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let r = h.state().image_rect.unwrap();
    let crop = |shot: &image::RgbaImage| -> Vec<u8> {
        let (x, y) = (r.min.x as u32, r.min.y as u32);
        image::imageops::crop_imm(shot, x, y, r.width() as u32, r.height() as u32).to_image().into_raw()
    };
    let smooth = crop(&h.render().unwrap());
    h.get_by_role_and_label(Role::RadioButton, "voxel").click();
    h.step();
    h.step();
    let voxel = crop(&h.render().unwrap());
    assert!(smooth != voxel, "the window still shows the smooth surfaces");
}

#[test]
fn the_window_shows_the_frame_read_back() {
    // The frames shown leave the id image out; `read_frame` draws the frame
    // again with it: the window must show those colours, pixel for pixel.
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let r = h.state().image_rect.unwrap();
    let shot = h.render().unwrap();
    let f = h.state_mut().read_frame().unwrap();
    // Pixel (u, v) at `screen_pos`, one point a pixel.
    assert_eq!(h.ctx.pixels_per_point(), 1.0);
    assert!(r.width() as u32 >= f.width && r.height() as u32 >= f.height);
    let (x0, y0) = (r.min.x as u32, r.min.y as u32);
    let mut worst = 0;
    let mut lit = 0;
    // Inside the orientation letters along the edges.
    let (mu, mv) = (f.width / 8, f.height / 8);
    for v in mv..f.height - mv {
        for u in mu..f.width - mu {
            let want = &f.rgba[4 * (v * f.width + u) as usize..][..3];
            let got = &shot.get_pixel(x0 + u, y0 + v).0[..3];
            worst = worst.max(want.iter().zip(got).map(|(&a, &b)| a.abs_diff(b)).max().unwrap());
            lit += (want[0] > 60) as usize;
        }
    }
    assert!(lit > 500, "the frame shows the volume ({lit} lit pixels)");
    assert!(worst <= 1, "the window differs from the frame read back by up to {worst} levels");
}

#[test]
fn a_big_volume_shows_a_preview_first_then_the_image_it_would_show_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut reference) = ready_harness(dir.path()) else { return };
    let want = reference.state_mut().read_frame().unwrap();
    drop(reference);
    // The same volume, as if it were whole-body sized.
    let input = InputOptions { input: dir.path().join("two.scn"), ..Default::default() };
    let mut state = ViewerState::new(input.clone(), RenderParams::default());
    state.preview_voxels = 0;
    state.hold_refinement = true;
    let mut h = harness(state);
    step_until(&mut h, "no preview came", |app| app.image_rect.is_some());
    h.step();
    assert!(h.state().is_preview() && !h.state().is_ready());
    // The preview is the CPU reference's face-lit voxel image.
    let preview = h.state_mut().read_frame().unwrap();
    let scene = surfcast::scene::load_scene_or_preview(&input, &surfcast::progress::Silent, 0).unwrap();
    assert!(scene.face_lit());
    let params = RenderParams { size: Some(preview.width), ..h.state().state.params };
    let cpu = surfcast::cpu_render::render(&scene, &params, true);
    assert_eq!((cpu.width, cpu.height), (preview.width, preview.height));
    let ids = cpu.ids.iter().zip(&preview.ids).filter(|(a, b)| a != b).count();
    let colours = cpu.rgba.iter().zip(&preview.rgba).filter(|(a, b)| a.abs_diff(**b) > 2).count();
    assert!(cpu.ids.iter().filter(|&&l| l != 0).count() > 1000);
    assert!(ids <= 3 && colours <= 12, "{ids} ids and {colours} colour bytes differ from the CPU's preview");
    // Refined in the background, it becomes the image shown without one.
    h.state_mut().state.hold_refinement = false;
    step_until(&mut h, "the preview was not refined", |app| app.is_ready());
    h.step();
    h.step();
    let after = h.state_mut().read_frame().unwrap();
    assert!(after.rgba != preview.rgba, "still the preview");
    assert!(after == want, "the refined image differs from the one shown without a preview");
    // Its jump cubes are on the GPU alone; picking, traced without them,
    // still finds the object each pixel shows.
    assert!(!h.state().holds_jump_cubes(), "a whole-body volume's jump cubes stay on the GPU");
    for label in [2u16, 1] {
        let (u, v) = pixel_with_label(&after, label);
        let pos = screen_pos(&h, u, v);
        click(&mut h, pos);
        assert_eq!(h.state().state.selected, Some(label), "clicked pixel ({u}, {v})");
    }
    // An edit makes its jump cubes a plane at a time as they go to the
    // GPU: the image is the one a fresh viewer shows with the edit.
    h.get_by_role_and_label(Role::CheckBox, "label 2").click();
    h.step();
    h.step();
    let hidden = h.state_mut().read_frame().unwrap();
    assert!(!h.state().holds_jump_cubes(), "the edit's jump cubes stay on the GPU");
    let Some(mut fresh) = ready_harness(dir.path()) else { return };
    fresh.get_by_role_and_label(Role::CheckBox, "label 2").click();
    fresh.step();
    fresh.step();
    let want = fresh.state_mut().read_frame().unwrap();
    assert!(!hidden.ids.contains(&2) && hidden.ids.contains(&1));
    assert!(hidden == want, "the edited image differs from a fresh viewer's");
}

#[test]
fn a_refined_field_past_the_gpus_bindings_shows_voxel_surfaces_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    if common::gpu().is_none() {
        return;
    }
    // A preview whose smooth field's pages need more than 4 bindings of
    // 4 KiB, though its page table and jump cubes fit one.
    let input = InputOptions { input: phantom_file(dir.path()), ..Default::default() };
    let mut state = ViewerState::new(input.clone(), RenderParams::default());
    state.preview_voxels = 0;
    state.storage_binding_limit = Some(4096);
    let mut h = ready_harness_of(state);
    h.step();
    let status = h.state().state.status.clone();
    assert!(status.starts_with("showing voxel surfaces:") && status.contains("storage buffers of"), "{status}");
    assert_eq!(h.state().state.input.surface.mode, SurfaceMode::Voxel);
    // What voxel mode draws.
    let got = h.state_mut().read_frame().unwrap();
    let voxel = InputOptions { surface: SurfaceOptions { mode: SurfaceMode::Voxel, ..Default::default() }, ..input };
    let scene = surfcast::scene::load_scene(&voxel, |_, _| {}).unwrap();
    let params = RenderParams { size: Some(got.width), ..h.state().state.params };
    let cpu = surfcast::cpu_render::render(&scene, &params, true);
    let d = surfcast::frame::compare(&cpu, &got);
    assert!(got.ids.contains(&1) && got.ids.contains(&2), "both objects drawn");
    assert!(
        d.frac_over_3 <= 0.01,
        "the voxel surfaces differ from the CPU's on {:.2} % of pixels",
        d.frac_over_3 * 100.0
    );
}

#[test]
fn a_map_numbered_past_255_is_drawn_picked_and_hidden_by_its_labels() {
    // The two boxes of `phantom_file` numbered 300 and 40000 in a 16-bit
    // file: held a byte a voxel by their codes, shown and edited by their
    // labels, before and after a whole-body viewer's refinement.
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let small_input = InputOptions { input: phantom_file(dir.path()), ..Default::default() };
    let small_scene = surfcast::scene::load_scene(&small_input, |_, _| {}).unwrap();
    let small = surfcast::io::read_volume(&small_input.input, &Default::default()).unwrap();
    let Samples::U8(bytes) = &small.samples else { panic!("an 8-bit phantom") };
    let as_big = |l: u16| [0, 300, 40000][l as usize];
    let wide: Vec<u16> = bytes.iter().map(|&b| as_big(b as u16)).collect();
    let path = dir.path().join("wide.scn");
    let volume = Volume::new(small.dims, small.spacing, Samples::U16(wide));
    scn::write(std::fs::File::create(&path).unwrap(), &volume).unwrap();
    for preview_voxels in [usize::MAX, 0] {
        let input = InputOptions { input: path.clone(), ..Default::default() };
        let mut state = ViewerState::new(input, RenderParams::default());
        state.preview_voxels = preview_voxels;
        let mut h = ready_harness_of(state);
        step_until(&mut h, "the preview was not refined", |app| app.is_ready() && !app.is_preview());
        h.step();
        h.step();
        let f = h.state_mut().read_frame().unwrap();
        let what = format!("preview from {preview_voxels} voxels");
        // The ids the CPU reference gives the 8-bit map, renumbered.
        let params = RenderParams { size: Some(f.width), ..h.state().state.params };
        let want = surfcast::cpu_render::render(&small_scene, &params, true);
        assert_eq!((want.width, want.height), (f.width, f.height));
        let differ = want.ids.iter().zip(&f.ids).filter(|(&a, &b)| as_big(a) != b).count();
        assert!(f.ids.contains(&300) && f.ids.contains(&40000), "{what}: both drawn");
        assert!(differ <= 3, "{what}: {differ} ids differ from the 8-bit map's");
        for label in [40000u16, 300] {
            let (u, v) = pixel_with_label(&f, label);
            let pos = screen_pos(&h, u, v);
            click(&mut h, pos);
            assert_eq!(h.state().state.selected, Some(label), "{what}: clicked pixel ({u}, {v})");
            assert_eq!(h.state().state.hover.map(|(l, _)| l), Some(label), "{what}: hover");
        }
        h.get_by_role_and_label(Role::CheckBox, "label 40000").click();
        h.step();
        h.step();
        let hidden = h.state_mut().read_frame().unwrap();
        assert!(!hidden.ids.contains(&40000) && hidden.ids.contains(&300), "{what}: label 40000 hidden");
        assert!(h.state().command_line().unwrap().contains("--hide 40000"), "{what}");
    }
}

/// A scan opened without --threshold (every intensity its own label) is
/// named as such in the window, where the user looks, and so is a reader's
/// warning; a plain label map gets no note.
#[test]
fn a_scan_opened_as_labels_and_a_readers_warning_show_above_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let Some(h) = ready_harness(dir.path()) else { return };
    assert_eq!(h.state().state.notice, "", "a label map gets no note");
    let d = Dims::new(16, 16, 16);
    let values: Vec<u16> = (0..d.len()).map(|i| (i % 1201) as u16).collect();
    let path = dir.path().join("scan.scn");
    scn::write(std::fs::File::create(&path).unwrap(), &Volume::new(d, [1.0; 3], Samples::U16(values))).unwrap();
    let Some(h) = ready_harness_with(InputOptions { input: path, ..Default::default() }) else { return };
    let notice = h.state().state.notice.clone();
    assert!(notice.contains("scan.scn: 1200 labels") && notice.contains("--threshold"), "{notice}");
    assert!(h.query_by_label_contains("an intensity scan?").is_some(), "the note is on screen");
    // A reader's warning is shown there too: a gzipped map not named .gz.
    let bytes = std::fs::read(phantom_file(dir.path())).unwrap();
    let zipped = dir.path().join("zipped.scn");
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &bytes).unwrap();
    std::fs::write(&zipped, gz.finish().unwrap()).unwrap();
    let Some(h) = ready_harness_with(InputOptions { input: zipped, ..Default::default() }) else { return };
    let notice = h.state().state.notice.clone();
    assert!(notice.contains("zipped.scn: the file is gzip-compressed"), "{notice}");
    assert!(h.query_by_label_contains("gzip-compressed").is_some(), "the warning is on screen");
}

/// A crop past the volume fails the load with render's message; with
/// `--frames N` (unattended) the message is kept for `view` to exit with.
#[test]
fn a_crop_past_the_volume_fails_the_load_and_an_unattended_run_keeps_why() {
    let dir = tempfile::tempdir().unwrap();
    if common::gpu().is_none() {
        return;
    }
    for unattended in [false, true] {
        let mut params = RenderParams::default();
        params.cuts.crop[0] = [Some(30), None];
        let input = InputOptions { input: phantom_file(dir.path()), ..Default::default() };
        let mut state = ViewerState::new(input, params);
        if unattended {
            state.spin_frames = 3;
            state.spin_total = 3;
        }
        let failure = state.spin_failure.clone();
        let mut h = harness(state);
        let start = Instant::now();
        while h.state().error().is_none() {
            assert!(start.elapsed() < Duration::from_secs(60), "the load did not fail");
            h.step();
            std::thread::sleep(Duration::from_millis(20));
        }
        let error = h.state().error().unwrap().to_string();
        assert!(error.contains("two.scn") && error.contains("X 30:24 leaves nothing of 0:24"), "{error}");
        let kept = failure.lock().unwrap().clone();
        assert_eq!(kept.as_deref(), unattended.then_some(error.as_str()), "unattended {unattended}");
    }
}

/// A file dropped on the window, as winit hands it over.
#[derive(Debug)]
struct Dropped(std::path::PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &std::path::Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

fn drop_file(h: &mut Harness<'static, ViewerApp>, path: &std::path::Path) {
    h.input_mut().dropped_files.push(std::sync::Arc::new(Dropped(path.to_path_buf())));
    h.step();
}

/// Dropping a volume file on the window opens it in place of the one shown,
/// without what named the old file's contents (hidden labels, cuts, the
/// filter); a bad file's error says which and why, and the next drop opens.
#[test]
fn a_dropped_file_opens_in_place_and_a_bad_one_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let input = InputOptions {
        input: phantom_file(dir.path()),
        hide: vec![surfcast::objects::LabelRef::Number(2)],
        ..Default::default()
    };
    let mut params = RenderParams { tilt_deg: 20.0, ..Default::default() };
    params.cuts.crop[2] = [Some(6), None];
    let Some(_) = common::gpu() else { return };
    let mut h = ready_harness_of(ViewerState::new(input, params));
    h.state_mut().state.filter = "label 1".into();
    // A ball of label 7, 16^3.
    let d = Dims::new(16, 16, 16);
    let ball: Vec<u8> = (0..d.len())
        .map(|i| {
            let [x, y, z] = [i % 16, i / 16 % 16, i / 256].map(|c| c as f32 - 7.5);
            if x * x + y * y + z * z < 25.0 {
                7
            } else {
                0
            }
        })
        .collect();
    let ball_path = dir.path().join("ball.scn");
    scn::write(std::fs::File::create(&ball_path).unwrap(), &Volume::new(d, [1.0; 3], Samples::U8(ball))).unwrap();
    // Carried over the window, the file is announced.
    h.input_mut().hovered_files.push(egui::HoveredFile { path: Some(ball_path.clone()), ..Default::default() });
    h.step();
    assert!(h.query_by_label_contains("drop the file to open it in place of").is_some());
    h.input_mut().hovered_files.clear();
    drop_file(&mut h, &ball_path);
    step_until(&mut h, "the dropped file did not load", |app| app.is_ready() && app.image_rect.is_some());
    h.step();
    let labels: Vec<u16> = h.state().objects().unwrap().present().map(|o| o.label).collect();
    assert_eq!(labels, [7], "the table holds the dropped file's labels");
    let f = h.state_mut().read_frame().unwrap();
    assert!(f.ids.contains(&7), "the dropped file is drawn");
    let line = h.state().command_line().unwrap();
    assert!(line.contains("ball.scn") && !line.contains("two.scn"), "{line}");
    assert!(!line.contains("--hide") && !line.contains("--crop"), "the old file's options are gone: {line}");
    assert!(line.contains("--tilt 20"), "the view's angles stay: {line}");
    assert_eq!(h.state().state.filter, "");
    // A truncated file: its name and what is wrong, in the window.
    let bad = dir.path().join("cut.nii");
    std::fs::write(&bad, &std::fs::read(&ball_path).unwrap()[..40]).unwrap();
    drop_file(&mut h, &bad);
    let start = Instant::now();
    while h.state().error().is_none() {
        assert!(start.elapsed() < Duration::from_secs(60), "the bad file did not fail");
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    let error = h.state().error().unwrap().to_string();
    assert!(error.contains("cut.nii") && error.contains("348-byte"), "{error}");
    assert!(h.query_by_label_contains("Drop another volume file").is_some(), "the window says what to do");
    // And the next drop opens.
    drop_file(&mut h, &phantom_file(dir.path()));
    step_until(&mut h, "the file dropped after the error did not load", |app| {
        app.is_ready() && app.image_rect.is_some()
    });
    h.step();
    let f = h.state_mut().read_frame().unwrap();
    assert!(f.ids.contains(&1) && f.ids.contains(&2), "both boxes, none hidden");
}
