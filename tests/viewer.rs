//! The viewer, driven headless by egui_kittest on lavapipe (no X server):
//! sliders, visibility, picking and dragging act on the rendered image.

mod common;
use egui::accesskit::Role;
use egui::{Event, PointerButton, Pos2};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use std::time::{Duration, Instant};
use surfcast::io::scn;
use surfcast::scene::InputOptions;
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
fn ready_harness(dir: &std::path::Path) -> Option<Harness<'static, ViewerApp>> {
    ready_harness_with(InputOptions { input: phantom_file(dir), ..Default::default() })
}

fn ready_harness_with(input: InputOptions) -> Option<Harness<'static, ViewerApp>> {
    common::gpu()?;
    let state = ViewerState::new(input, RenderParams::default());
    let mut h = Harness::builder()
        .with_size([1100.0, 700.0])
        .wgpu_setup(surfcast::viewer::wgpu_setup())
        .build_eframe(|_cc| ViewerApp::new(state));
    let start = Instant::now();
    while !(h.state().is_ready() && h.state().image_rect.is_some()) {
        assert!(h.state().error().is_none(), "viewer failed: {:?}", h.state().error());
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "viewer did not load: ready {}, image {:?}, status {:?}",
            h.state().is_ready(),
            h.state().image_rect,
            h.state().state.status
        );
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    h.step();
    Some(h)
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
    let before = h.state().read_frame().unwrap();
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
    let after = h.state().read_frame().unwrap();
    assert_ne!(before.ids, after.ids, "the image changed with the tilt");
}

#[test]
fn hiding_an_object_removes_its_label_from_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    h.get_by_role_and_label(Role::CheckBox, "label 2").click();
    h.step();
    h.step();
    let f = h.state().read_frame().unwrap();
    assert!(!f.ids.contains(&2), "label 2 is hidden");
    assert!(f.ids.contains(&1), "label 1 is still shown");
    assert!(!h.state().objects().unwrap().is_visible(2));
    assert!(h.state().command_line().unwrap().contains("--hide 2"));
    h.get_by_label("show all").click();
    h.step();
    h.step();
    assert!(h.state().read_frame().unwrap().ids.contains(&2));
}

#[test]
fn clicking_a_pixel_selects_its_object_and_shows_the_voxel() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let f = h.state().read_frame().unwrap();
    for label in [2u16, 1] {
        let (u, v) = pixel_with_label(&f, label);
        let pos = screen_pos(&h, u, v);
        click(&mut h, pos);
        assert_eq!(h.state().state.selected, Some(label), "clicked pixel ({u}, {v})");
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
    let f = h.state().read_frame().unwrap();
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
    let before = h.state().read_frame().unwrap();
    let p0 = h.state().state.params;
    h.key_press(egui::Key::ArrowRight);
    h.step();
    h.step();
    let p = h.state().state.params;
    assert!((p.spin_deg - (p0.spin_deg + KEY_STEP_DEG)).abs() < 1e-4, "{p:?}");
    assert!(h.state().read_frame().unwrap().rgba != before.rgba, "the image did not turn");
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
    assert!(!h.state().read_frame().unwrap().ids.contains(&2), "label 2 still drawn after H");
    h.key_press(egui::Key::S);
    h.step();
    h.step();
    assert!(h.state().read_frame().unwrap().ids.contains(&2), "label 2 not back after S");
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
    let before = h.state().read_frame().unwrap();
    let start = h.state().image_rect.unwrap().center();
    h.event(Event::PointerMoved(start));
    h.event(Event::PointerButton {
        pos: start,
        button: PointerButton::Primary,
        pressed: true,
        modifiers: Default::default(),
    });
    h.step();
    for i in 1..=10 {
        h.event(Event::PointerMoved(start + egui::vec2(5.0 * i as f32, -3.0 * i as f32)));
        h.step();
    }
    let end = start + egui::vec2(50.0, -30.0);
    h.event(Event::PointerButton {
        pos: end,
        button: PointerButton::Primary,
        pressed: false,
        modifiers: Default::default(),
    });
    h.step();
    h.step();
    let p = h.state().state.params;
    assert!(p.spin_deg > 10.0, "dragging right spins (spin {})", p.spin_deg);
    assert!(p.tilt_deg > 5.0, "dragging up tilts (tilt {})", p.tilt_deg);
    assert_ne!(before.ids, h.state().read_frame().unwrap().ids, "the image turned");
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
    let saved = dir.path().join("saved.png");
    h.state_mut().state.save_path = saved.display().to_string();
    h.step();
    h.get_by_label("Save PNG").click();
    h.step();
    h.step();
    assert!(h.state().state.status.starts_with("saved"), "{}", h.state().state.status);
    let line = h.state().command_line().unwrap();
    assert!(line.contains("--hide 1") && line.contains("--size") && line.contains("--color 2=0ac81e"), "{line}");
    // Run the command line it shows, writing elsewhere.
    let a = image::open(&saved).unwrap().to_rgba8();
    let b = run_shown_command(&line, dir.path());
    assert_eq!(a.dimensions(), b.dimensions());
    assert!(a == b, "the viewer's PNG and the command line's PNG differ");
}

#[test]
fn the_surface_toggle_switches_modes_and_save_png_follows() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = ready_harness(dir.path()) else { return };
    let smooth = h.state().read_frame().unwrap();
    h.get_by_role_and_label(Role::RadioButton, "voxel").click();
    h.step();
    h.step();
    assert_eq!(h.state().state.input.surface.mode, surfcast::surface::SurfaceMode::Voxel);
    let voxel = h.state().read_frame().unwrap();
    assert!(voxel.rgba != smooth.rgba, "voxel surfaces look the same as smooth ones");
    let saved = dir.path().join("voxel.png");
    h.state_mut().state.save_path = saved.display().to_string();
    h.step();
    h.get_by_label("Save PNG").click();
    h.step();
    let line = h.state().command_line().unwrap();
    assert!(line.contains("--surface voxel"), "{line}");
    assert!(image::open(&saved).unwrap().to_rgba8() == run_shown_command(&line, dir.path()));
    // And back to smooth: the first image again.
    h.get_by_role_and_label(Role::RadioButton, "smooth").click();
    h.step();
    h.step();
    assert!(h.state().read_frame().unwrap().rgba == smooth.rgba, "smooth again is not the first image");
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
