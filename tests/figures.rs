//! Pictures for papers: rectangular images, framing on the visible objects,
//! backgrounds, named views and orientation letters, montages and
//! turntables, each held to single renders or to the geometry it promises.

mod common;
use common::{both, phantom, scene_of};
use std::path::{Path, PathBuf};
use std::process::Command;
use surfcast::figures::{apply_frame, edge_letters, enclosing_sphere, FrameMode, NamedView};
use surfcast::frame::{Background, Frame};
use surfcast::io::scn;
use surfcast::normals::NormalMethod;
use surfcast::view::RenderParams;
use surfcast::volume::{Dims, Samples, Volume};

fn surfcast(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_surfcast")).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into())
}

fn run_ok(args: &[&str]) {
    let (code, err) = surfcast(args);
    assert_eq!(code, 0, "surfcast {}: {err}", args.join(" "));
}

fn rgba(path: &Path) -> image::RgbaImage {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgba8()
}

/// Two boxes (labels 1 and 2) in a 24 x 20 x 16 volume of 1 x 1 x 1.5 mm.
fn two_boxes() -> surfcast::labels::LabelVolume {
    phantom([24, 20, 16], [1.0, 1.0, 1.5], |x, y, z| {
        if (4.0..11.0).contains(&x) && (3.0..17.0).contains(&y) && (3.0..13.0).contains(&z) {
            1
        } else if (13.0..20.0).contains(&x) && (5.0..15.0).contains(&y) && (2.0..10.0).contains(&z) {
            2
        } else {
            0
        }
    })
}

fn write_scn(dir: &Path, name: &str, lv: &surfcast::labels::LabelVolume) -> PathBuf {
    let d = lv.dims;
    let path = dir.join(name);
    let bytes: Vec<u8> = lv.to_vec().iter().map(|&l| l as u8).collect();
    scn::write(
        std::fs::File::create(&path).unwrap(),
        &Volume::new(Dims::new(d.nx, d.ny, d.nz), lv.spacing, Samples::U8(bytes)),
    )
    .unwrap();
    path
}

/// `frame`'s pixels `[u0, u0 + w) x [v0, v0 + h)`, as a frame.
fn crop(f: &Frame, u0: u32, v0: u32, w: u32, h: u32) -> Frame {
    let mut out = Frame::new(w, h);
    for v in 0..h {
        for u in 0..w {
            let (i, j) = (((v0 + v) * f.width + u0 + u) as usize, (v * w + u) as usize);
            out.ids[j] = f.ids[i];
            out.rgba[j * 4..j * 4 + 4].copy_from_slice(&f.rgba[i * 4..i * 4 + 4]);
        }
    }
    out
}

/// Pixels whose id or any channel differ by more than one level.
fn differing(a: &Frame, b: &Frame) -> usize {
    (0..a.ids.len())
        .filter(|&i| {
            a.ids[i] != b.ids[i] || (0..4).any(|c| (a.rgba[i * 4 + c] as i32 - b.rgba[i * 4 + c] as i32).abs() > 1)
        })
        .count()
}

#[test]
fn rectangular_images_are_the_square_render_widened() {
    let scene = scene_of(two_boxes(), NormalMethod::Object, None);
    for (tilt, spin) in [(0.0, 0.0), (90.0, 30.0), (-35.0, 120.0)] {
        let square = RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(64), ..Default::default() };
        let sq = both(&scene, &square);
        // Wider and taller: the shorter side is 64 again, so the pixel size
        // is the same, and 16 pixels more on each side keep the centres on
        // the same grid.
        for (w, h) in [(96, 64), (64, 96)] {
            let rect = RenderParams { size: Some(w), height: Some(h), ..square };
            for ((name, s), (_, r)) in sq.iter().zip(both(&scene, &rect)) {
                assert_eq!((r.width, r.height), (w, h), "{name}: image shape");
                let (du, dv) = ((w - 64) / 2, (h - 64) / 2);
                let middle = crop(&r, du, dv, 64, 64);
                let n = differing(s, &middle);
                assert!(
                    n <= 8,
                    "{name} tilt {tilt} spin {spin} {w}x{h}: {n} of 4096 pixels differ from the square render"
                );
                assert!(s.ids.iter().filter(|&&i| i != 0).count() > 300, "{name}: the objects are in view");
                // The widened margins see nothing the square one does not
                // (the boxes stay inside the square's view).
                let outside =
                    r.ids.iter().filter(|&&i| i != 0).count() - middle.ids.iter().filter(|&&i| i != 0).count();
                assert_eq!(outside, 0, "{name}: objects outside the square part");
            }
        }
    }
}

/// Extent in pixels of the non-background ids: (columns, rows, centre).
fn ids_extent(f: &Frame) -> (u32, u32, (f32, f32)) {
    let (mut u0, mut u1, mut v0, mut v1) = (u32::MAX, 0, u32::MAX, 0);
    for (i, &id) in f.ids.iter().enumerate() {
        if id != 0 {
            let (u, v) = (i as u32 % f.width, i as u32 / f.width);
            (u0, u1, v0, v1) = (u0.min(u), u1.max(u), v0.min(v), v1.max(v));
        }
    }
    (u1 - u0 + 1, v1 - v0 + 1, ((u0 + u1 + 1) as f32 / 2.0, (v0 + v1 + 1) as f32 / 2.0))
}

#[test]
fn frame_objects_fits_a_small_ball_in_a_big_volume() {
    // A ball of radius 24 voxels far off the centre of a 160 x 120 x 100
    // volume, drawn at about a pixel a voxel (the sphere around voxels is
    // up to half a voxel larger than the ball).
    let c = [50.0f32, 65.0, 45.0];
    let lv = phantom([160, 120, 100], [1.0; 3], |x, y, z| {
        ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2) < 576.0) as u16
    });
    let scene = scene_of(lv, NormalMethod::Object, None);
    for (tilt, spin) in [(0.0, 0.0), (90.0, 0.0), (30.0, -60.0)] {
        let mut p =
            RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(100), height: Some(64), ..Default::default() };
        apply_frame(&scene, &mut p, FrameMode::Objects);
        let centre = p.centre.expect("objects frame sets a centre");
        for a in 0..3 {
            assert!((centre[a] - c[a]).abs() < 0.5, "centre {centre:?} is the ball's {c:?}");
        }
        for (name, f) in both(&scene, &p) {
            let (w, h, mid) = ids_extent(&f);
            // The disc spans the shorter side less the 5 % margin: 64 / 1.05.
            let want = 64.0 / 1.05;
            for (what, got) in [("width", w), ("height", h)] {
                assert!(
                    (got as f32 - want).abs() <= 2.0,
                    "{name} tilt {tilt} spin {spin}: disc {what} {got} px, want {want:.1} within 2"
                );
            }
            assert!((mid.0 - 50.0).abs() <= 1.0 && (mid.1 - 32.0).abs() <= 1.0, "{name}: disc centred at {mid:?}");
        }
    }
    // The volume frame draws the same ball much smaller.
    let p = RenderParams { size: Some(100), height: Some(64), ..Default::default() };
    let (w, _, _) = ids_extent(&both(&scene, &p)[0].1);
    assert!(w < 25, "volume frame: the ball is {w} px wide");
}

#[test]
fn enclosing_sphere_is_close_to_the_smallest() {
    // The corners of a 3 x 4 x 12 box: the smallest sphere has the box's
    // half diagonal as radius.
    let mut pts = Vec::new();
    for &x in &[0.0, 3.0] {
        for &y in &[0.0, 4.0] {
            for &z in &[0.0, 12.0] {
                pts.push(glam::DVec3::new(x, y, z));
            }
        }
    }
    // And points inside, which must not matter.
    pts.extend((0..50).map(|i| glam::DVec3::new(1.5, 2.0, i as f64 * 0.24)));
    let s = enclosing_sphere(&pts).unwrap();
    assert!((s.radius - 6.5).abs() < 0.07, "radius {}", s.radius);
    assert!(pts.iter().all(|p| p.distance(s.centre) <= s.radius + 1e-9), "every point is inside");
    // An L of points, whose smallest sphere is set by three of them.
    let l = [glam::DVec3::new(0.0, 0.0, 0.0), glam::DVec3::new(10.0, 0.0, 0.0), glam::DVec3::new(0.0, 10.0, 0.0)];
    let s = enclosing_sphere(&l).unwrap();
    assert!(s.radius < 50f64.sqrt() * 1.02, "radius {} for the optimum {}", s.radius, 50f64.sqrt());
}

#[test]
fn backgrounds_follow_the_coverage() {
    let scene = scene_of(two_boxes(), NormalMethod::Object, None);
    let p = RenderParams { tilt_deg: 40.0, spin_deg: 20.0, size: Some(48), ..Default::default() };
    for (name, f) in both(&scene, &p) {
        let none = f.on_background(Background::None);
        let white = f.on_background(Background::Color([255, 255, 255]));
        let teal = f.on_background(Background::Color([0, 128, 128]));
        let black = f.over_black();
        let hits = f.ids.iter().filter(|&&i| i != 0).count();
        assert!(hits > 100 && hits < f.ids.len(), "{name}: both objects and background in view");
        for (i, &id) in f.ids.iter().enumerate() {
            let px = |v: &Vec<u8>| [v[i * 4], v[i * 4 + 1], v[i * 4 + 2], v[i * 4 + 3]];
            if id == 0 {
                assert_eq!(px(&none), [0, 0, 0, 0], "{name}: transparent where nothing is hit");
                assert_eq!(px(&white), [255, 255, 255, 255], "{name}: the background colour");
                assert_eq!(px(&teal), [0, 128, 128, 255]);
            } else {
                // Opaque objects: alpha 255 and the same colour on any background.
                assert_eq!(px(&none)[3], 255, "{name}: opaque where an object is hit");
                assert_eq!(px(&none), px(&white));
                assert_eq!(px(&white), px(&black));
                assert_eq!(px(&teal), px(&black));
            }
        }
    }
    // A translucent pixel: alpha composites, and none un-premultiplies.
    let mut f = Frame::new(1, 1);
    f.rgba.copy_from_slice(&[50, 100, 0, 128]);
    assert_eq!(f.on_background(Background::Color([255, 255, 255])), vec![50 + 127, 100 + 127, 127, 255]);
    assert_eq!(f.on_background(Background::None), vec![100, 199, 0, 128]);
    assert_eq!("ffffff".parse::<Background>(), Ok(Background::Color([255; 3])));
    assert_eq!("none".parse::<Background>(), Ok(Background::None));
    assert!("fffff".parse::<Background>().is_err());
}

#[test]
fn transparent_png_has_the_ids_as_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_scn(dir.path(), "boxes.scn", &two_boxes());
    let (png, ids) = (dir.path().join("t.png"), dir.path().join("ids.png"));
    run_ok(&[
        "render",
        input.to_str().unwrap(),
        "--tilt",
        "30",
        "--width",
        "40",
        "--height",
        "30",
        "--background",
        "none",
        "-o",
        png.to_str().unwrap(),
        "--ids",
        ids.to_str().unwrap(),
        "-q",
    ]);
    let img = image::open(&png).unwrap();
    assert_eq!(img.color(), image::ColorType::Rgba8, "an RGBA PNG");
    let img = img.to_rgba8();
    let id = image::open(&ids).unwrap().to_luma16();
    assert_eq!((img.width(), img.height()), (40, 30));
    assert_eq!((id.width(), id.height()), (40, 30));
    let mut hits = 0;
    for (p, i) in img.pixels().zip(id.pixels()) {
        assert_eq!(p.0[3], if i.0[0] == 0 { 0 } else { 255 }, "alpha follows the ids");
        hits += (i.0[0] != 0) as usize;
    }
    assert!(hits > 50);
}

/// A body (label 1, a box) with a marker on three of its sides: label 2 on
/// the patient's left (+x in LPS+), 3 anterior (-y), 4 superior (+z).
fn marked_body() -> surfcast::labels::LabelVolume {
    phantom([40, 40, 40], [1.0; 3], |x, y, z| {
        let body = |v: f32| (12.0..28.0).contains(&v);
        let mid = |v: f32| (17.0..23.0).contains(&v);
        if body(x) && body(y) && body(z) {
            1
        } else if (28.0..33.0).contains(&x) && mid(y) && mid(z) {
            2
        } else if (7.0..12.0).contains(&y) && mid(x) && mid(z) {
            3
        } else if (28.0..33.0).contains(&z) && mid(x) && mid(y) {
            4
        } else {
            0
        }
    })
}

#[test]
fn named_views_look_from_their_side_and_the_letters_agree() {
    let scene = scene_of(marked_body(), NormalMethod::Object, None);
    // Marker label, the view from its side, the opposite view, its letter.
    let markers = [
        (2u16, NamedView::Left, NamedView::Right, 'L'),
        (3, NamedView::Anterior, NamedView::Posterior, 'A'),
        (4, NamedView::Superior, NamedView::Inferior, 'S'),
    ];
    let size = 64u32;
    let c = size as f32 / 2.0;
    for view in NamedView::ALL {
        let p = view.apply(&RenderParams { size: Some(size), ..Default::default() });
        let letters = edge_letters(&p);
        for (name, f) in both(&scene, &p) {
            for &(label, from, opposite, letter) in &markers {
                let px: Vec<(f32, f32)> = (0..f.ids.len())
                    .filter(|&i| f.ids[i] == label)
                    .map(|i| ((i as u32 % size) as f32 + 0.5, (i as u32 / size) as f32 + 0.5))
                    .collect();
                let n = px.len() as f32;
                if view == opposite {
                    assert_eq!(px.len(), 0, "{name} {view}: marker {letter} is behind the body");
                    continue;
                }
                assert!(px.len() > 10, "{name} {view}: marker {letter} in view ({} px)", px.len());
                let (mu, mv) =
                    (px.iter().map(|p| p.0).sum::<f32>() / n - c, px.iter().map(|p| p.1).sum::<f32>() / n - c);
                if view == from {
                    assert!(mu.abs() < 2.0 && mv.abs() < 2.0, "{name} {view}: marker {letter} faces the viewer");
                    continue;
                }
                // Seen from the side: at the edge its letter names.
                let edge = if mu.abs() > mv.abs() {
                    if mu < 0.0 {
                        2
                    } else {
                        3
                    }
                } else if mv < 0.0 {
                    0
                } else {
                    1
                };
                assert!(mu.abs().max(mv.abs()) > 8.0, "{name} {view}: marker {letter} off centre");
                assert_eq!(
                    letters[edge].chars().next(),
                    Some(letter),
                    "{name} {view}: marker {letter} is at the edge lettered {:?} ({letters:?})",
                    letters[edge]
                );
            }
        }
    }
    // The contract: anterior is tilt 90 spin 0, the side view with the face
    // on the left is tilt 90 spin 90 (the left view).
    assert_eq!(NamedView::Anterior.angles(), (90.0, 0.0));
    assert_eq!(NamedView::Left.angles(), (90.0, 90.0));
    assert_eq!(
        edge_letters(&NamedView::Anterior.apply(&RenderParams::default())),
        ["S", "I", "R", "L"].map(String::from)
    );
}

#[test]
fn named_views_equal_their_tilt_and_spin_renders() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_scn(dir.path(), "body.scn", &marked_body());
    let input = input.to_str().unwrap();
    let out = |n: &str| dir.path().join(n).display().to_string();
    for (view, tilt, spin) in [("left", 90.0, 90.0), ("superior", 0.0, 180.0), ("posterior", 90.0, 180.0)] {
        let (a, b) = (out(&format!("{view}.png")), out(&format!("{view}-angles.png")));
        run_ok(&["render", input, "--view", view, "--size", "48", "-o", &a, "-q"]);
        // With offsets: --tilt and --spin turn on from the named view.
        let (c, d) = (out(&format!("{view}-off.png")), out(&format!("{view}-off-angles.png")));
        run_ok(&["render", input, "--view", view, "--tilt", "10", "--spin", "-20", "--size", "48", "-o", &c, "-q"]);
        let (t, s) = (tilt.to_string(), spin.to_string());
        run_ok(&["render", input, "--tilt", &t, "--spin", &s, "--size", "48", "-o", &b, "-q"]);
        let (t, s) = ((tilt + 10.0).to_string(), (spin - 20.0).to_string());
        run_ok(&["render", input, "--tilt", &t, "--spin", &s, "--size", "48", "-o", &d, "-q"]);
        assert_eq!(rgba(Path::new(&a)), rgba(Path::new(&b)), "--view {view}");
        assert_eq!(rgba(Path::new(&c)), rgba(Path::new(&d)), "--view {view} with offsets");
        assert_ne!(rgba(Path::new(&a)), rgba(Path::new(&c)), "the offsets turn the view");
    }
}

#[test]
fn orientation_labels_write_letters_at_the_edges_only() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_scn(dir.path(), "body.scn", &marked_body());
    let input = input.to_str().unwrap();
    let (plain, labelled) = (dir.path().join("plain.png"), dir.path().join("labelled.png"));
    let common = ["--view", "anterior", "--size", "160", "--frame", "objects", "--background", "ffffff", "-q"];
    run_ok(&[&["render", input, "-o", plain.to_str().unwrap()][..], &common].concat());
    run_ok(&[&["render", input, "-o", labelled.to_str().unwrap(), "--orientation-labels"][..], &common].concat());
    let (a, b) = (rgba(&plain), rgba(&labelled));
    let changed: Vec<(u32, u32)> =
        a.enumerate_pixels().filter(|(x, y, p)| b.get_pixel(*x, *y) != *p).map(|(x, y, _)| (x, y)).collect();
    assert!(changed.len() > 60, "letters were drawn ({} pixels)", changed.len());
    // Each edge's middle has ink, dark on the white background; the
    // centre does not change.
    for (name, x0, x1, y0, y1) in
        [("top", 60, 100, 0, 30), ("bottom", 60, 100, 130, 160), ("left", 0, 30, 60, 100), ("right", 130, 160, 60, 100)]
    {
        let dark =
            (x0..x1).flat_map(|x| (y0..y1).map(move |y| (x, y))).filter(|&(x, y)| b.get_pixel(x, y).0[0] < 128).count();
        assert!(dark > 10, "{name} edge has a dark letter ({dark} px)");
    }
    assert!(
        changed.iter().all(|&(x, y)| !(40..120).contains(&x) || !(40..120).contains(&y)),
        "the middle is untouched"
    );
}

#[test]
fn montage_tiles_equal_single_renders() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_scn(dir.path(), "body.scn", &marked_body());
    let input = input.to_str().unwrap();
    let m = dir.path().join("m.png");
    let m_ids = dir.path().join("m_ids.png");
    let views = ["anterior", "left", "superior"];
    let size = ["--width", "40", "--height", "32", "--frame", "objects", "--background", "336699"];
    let grid = ["--views", "anterior,left,superior", "--grid", "2x2", "--ids", m_ids.to_str().unwrap()];
    run_ok(&[&["render", input, "-o", m.to_str().unwrap(), "-q"][..], &grid, &size].concat());
    let montage = rgba(&m);
    assert_eq!((montage.width(), montage.height()), (80, 64));
    // The id image lies under the montage, tile for tile.
    let ids = image::open(&m_ids).unwrap().to_luma16();
    assert_eq!(ids.dimensions(), (80, 64));
    for (k, view) in views.iter().enumerate() {
        let single = dir.path().join(format!("{view}.png"));
        let single_ids = dir.path().join(format!("{view}_ids.png"));
        let one = [single.to_str().unwrap(), "--ids", single_ids.to_str().unwrap()];
        run_ok(&[&["render", input, "--view", view, "-q", "-o"][..], &one, &size].concat());
        let s = rgba(&single);
        let (x0, y0) = ((k as u32 % 2) * 40, (k as u32 / 2) * 32);
        let tile = image::imageops::crop_imm(&montage, x0, y0, 40, 32).to_image();
        assert_eq!(tile, s, "tile {k} ({view}) is the single render");
        let tile_ids = image::imageops::crop_imm(&ids, x0, y0, 40, 32).to_image();
        let s_ids = image::open(&single_ids).unwrap().to_luma16();
        assert!(s_ids.pixels().any(|p| p.0[0] != 0), "{view} shows an object");
        assert_eq!(tile_ids, s_ids, "tile {k} ({view})'s ids are the single render's");
    }
    // The fourth cell is background, in both images.
    let empty = image::imageops::crop_imm(&montage, 40, 32, 40, 32).to_image();
    assert!(empty.pixels().all(|p| p.0 == [0x33, 0x66, 0x99, 255]));
    assert!(image::imageops::crop_imm(&ids, 40, 32, 40, 32).to_image().pixels().all(|p| p.0[0] == 0));
    // One row by default.
    let row = dir.path().join("row.png");
    run_ok(&["render", input, "--views", "left,right", "--size", "24", "-o", row.to_str().unwrap(), "-q"]);
    let row = rgba(&row);
    assert_eq!((row.width(), row.height()), (48, 24));
}

#[test]
fn turntable_frames_are_the_renders_at_each_spin() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_scn(dir.path(), "body.scn", &marked_body());
    let input = input.to_str().unwrap();
    let frames_dir = dir.path().join("frames");
    let gif = dir.path().join("turn.gif");
    let common = ["--tilt", "90", "--spin", "10", "--size", "40", "--frames", "6"];
    let (code, err) = surfcast(&[&["turntable", input, "-o", frames_dir.to_str().unwrap()][..], &common].concat());
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("frames/s"), "prints the frame rate: {err}");
    let (code, err) = surfcast(&[&["turntable", input, "-o", gif.to_str().unwrap()][..], &common].concat());
    assert_eq!(code, 0, "{err}");
    let mut names: Vec<String> =
        std::fs::read_dir(&frames_dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
    names.sort();
    assert_eq!(names, (0..6).map(|k| format!("frame_{k:04}.png")).collect::<Vec<_>>());
    // A shorter turn into the same directory would leave frames 4 and 5 of
    // this one among its own: refused, naming them, and nothing written.
    let before = std::fs::read(frames_dir.join("frame_0000.png")).unwrap();
    let shorter = ["--tilt", "0", "--size", "40", "--frames", "4"];
    let (code, err) = surfcast(&[&["turntable", input, "-o", frames_dir.to_str().unwrap()][..], &shorter].concat());
    assert!(code != 0 && err.contains("holds 2 frames") && err.contains("frame_0004.png to frame_0005.png"), "{err}");
    assert_eq!(std::fs::read(frames_dir.join("frame_0000.png")).unwrap(), before, "nothing was overwritten");
    // The GIF loops forever: the NETSCAPE2.0 extension with loop count 0.
    let bytes = std::fs::read(&gif).unwrap();
    let at = bytes.windows(11).position(|w| w == b"NETSCAPE2.0").expect("a looping GIF");
    assert_eq!(&bytes[at + 11..at + 15], &[3, 1, 0, 0], "loop count 0: forever");
    use image::AnimationDecoder;
    let decoded: Vec<image::RgbaImage> = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(&bytes))
        .unwrap()
        .into_frames()
        .map(|f| f.unwrap().into_buffer())
        .collect();
    assert_eq!(decoded.len(), 6, "frame count");
    for k in 0..6u32 {
        let single = dir.path().join(format!("spin{k}.png"));
        let spin = (10.0 + k as f32 * 60.0).to_string();
        run_ok(&[
            "render",
            input,
            "--tilt",
            "90",
            "--spin",
            &spin,
            "--size",
            "40",
            "-o",
            single.to_str().unwrap(),
            "-q",
        ]);
        let s = rgba(&single);
        assert_eq!(
            rgba(&frames_dir.join(format!("frame_{k:04}.png"))),
            s,
            "PNG frame {k} is the render at spin {spin}"
        );
        // GIF frames lose colours to the palette: close, not equal.
        let g = &decoded[k as usize];
        let diff: u64 = g
            .pixels()
            .zip(s.pixels())
            .map(|(a, b)| (0..3).map(|c| (a.0[c] as i64 - b.0[c] as i64).unsigned_abs()).sum::<u64>())
            .sum();
        let mean = diff as f64 / (3 * 40 * 40) as f64;
        assert!(mean < 4.0, "GIF frame {k}: mean difference {mean:.2} from the render");
    }
    // Frames differ from each other (the view turns).
    assert_ne!(rgba(&frames_dir.join("frame_0000.png")), rgba(&frames_dir.join("frame_0001.png")));
    let (code, err) = surfcast(&["turntable", input, "-o", dir.path().join("t.webp").to_str().unwrap()]);
    assert!(code != 0 && err.contains("WebP"), "{err}");
}

#[test]
fn parsers_of_the_figure_options() {
    assert_eq!("Left".parse::<NamedView>(), Ok(NamedView::Left));
    assert!("lateral".parse::<NamedView>().is_err());
    assert_eq!("3x2".parse::<surfcast::figures::Grid>(), Ok(surfcast::figures::Grid { cols: 3, rows: 2 }));
    assert!("3x0".parse::<surfcast::figures::Grid>().is_err());
    assert_eq!("objects".parse::<FrameMode>(), Ok(FrameMode::Objects));
    // Too many views for the grid is an error, not a cropped montage.
    let dir = tempfile::tempdir().unwrap();
    let input = write_scn(dir.path(), "b.scn", &two_boxes());
    let (code, err) = surfcast(&[
        "render",
        input.to_str().unwrap(),
        "--views",
        "left,right,anterior",
        "--grid",
        "1x2",
        "-o",
        dir.path().join("x.png").to_str().unwrap(),
    ]);
    assert!(code != 0 && err.contains("do not fit"), "{err}");
}

#[test]
fn viewer_view_buttons_and_fit_to_visible() {
    use surfcast::viewer::ViewerState;
    let scene = scene_of(marked_body(), NormalMethod::Object, None);
    let mut s = ViewerState::new(surfcast::scene::InputOptions::default(), RenderParams::default());
    s.dirty = false;
    s.set_view(NamedView::Left);
    assert_eq!((s.params.tilt_deg, s.params.spin_deg), (90.0, 90.0));
    assert!(s.dirty);
    s.set_view(NamedView::Posterior);
    // Wrapped into [-180, 180).
    assert_eq!((s.params.tilt_deg, s.params.spin_deg), (90.0, -180.0));
    s.params.zoom = 3.0;
    s.fit_to_visible(&scene);
    let mut want = RenderParams::default();
    apply_frame(&scene, &mut want, FrameMode::Objects);
    assert_eq!((s.params.centre, s.params.fit_mm, s.params.zoom), (want.centre, want.fit_mm, 1.0));
    let line = s.command_line(&scene.objects, &scene.objects);
    assert!(line.contains("--frame objects") && line.contains("--tilt 90 --spin -180"), "{line}");
}

/// Two balls of 8 mm radius, 80 mm apart along x (labels 1 and 2), in a
/// volume of 0.8 x 1 x 2 mm voxels.
fn two_balls_apart() -> surfcast::labels::LabelVolume {
    let s = [0.8, 1.0, 2.0];
    phantom([150, 40, 20], s, |x, y, z| {
        let (x, y, z) = (x * s[0], y * s[1], z * s[2]);
        let r = |cx: f32| ((x - cx).powi(2) + (y - 20.0).powi(2) + (z - 20.0).powi(2)).sqrt();
        if r(20.0) < 8.0 {
            1
        } else if r(100.0) < 8.0 {
            2
        } else {
            0
        }
    })
}

/// The mean pixel position of label `l` in an id image.
fn centroid(ids: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>, l: u16) -> (f32, f32) {
    let at: Vec<(f32, f32)> = ids
        .enumerate_pixels()
        .filter(|(_, _, p)| p.0[0] == l)
        .map(|(x, y, _)| (x as f32 + 0.5, y as f32 + 0.5))
        .collect();
    assert!(!at.is_empty(), "label {l} is seen");
    let n = at.len() as f32;
    (at.iter().map(|p| p.0).sum::<f32>() / n, at.iter().map(|p| p.1).sum::<f32>() / n)
}

/// Runs of `color` along the rows of `img` in `[x0, x1) x [y0, y1)`: the
/// longest.
fn longest_run(img: &image::RgbaImage, color: [u8; 3], [x0, y0, x1, y1]: [u32; 4]) -> u32 {
    let mut best = 0;
    for y in y0..y1 {
        let mut run = 0;
        for x in x0..x1 {
            run = if img.get_pixel(x, y).0[..3] == color { run + 1 } else { 0 };
            best = best.max(run);
        }
    }
    best
}

#[test]
fn the_scale_bar_is_a_round_length_at_the_picture_s_scale() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_scn(dir.path(), "balls.scn", &two_balls_apart());
    let input = input.to_str().unwrap();
    for (size, zoom) in [(400, "1"), (300, "2.5")] {
        let (png, ids) = (dir.path().join(format!("bar{size}.png")), dir.path().join(format!("ids{size}.png")));
        let (size_s, png_s, ids_s) = (size.to_string(), png.to_str().unwrap(), ids.to_str().unwrap());
        let args = ["render", input, "--view", "anterior", "--size", &size_s, "--zoom", zoom, "--ids", ids_s];
        run_ok(&[&args[..], &["--scale-bar", "-q", "-o", png_s]].concat());
        // The picture's scale, from the balls' centres 80 mm apart (the
        // view's right is the patient's left, +x).
        let id_image = image::open(&ids).unwrap().to_luma16();
        let scale = if zoom == "1" {
            let ((x1, y1), (x2, y2)) = (centroid(&id_image, 1), centroid(&id_image, 2));
            assert!((y1 - y2).abs() < 0.5 && x2 > x1, "{x1},{y1} {x2},{y2}");
            (x2 - x1) / 80.0
        } else {
            // Zoomed in, the balls are off the picture: 2.5 times the scale
            // of the same view at that size unzoomed.
            let (plain, plain_png) = (dir.path().join("plain_ids.png"), dir.path().join("plain.png"));
            let (plain_s, plain_png_s) = (plain.to_str().unwrap(), plain_png.to_str().unwrap());
            run_ok(&[
                "render",
                input,
                "--view",
                "anterior",
                "--size",
                &size_s,
                "--ids",
                plain_s,
                "-q",
                "-o",
                plain_png_s,
            ]);
            let p = image::open(&plain).unwrap().to_luma16();
            2.5 * (centroid(&p, 2).0 - centroid(&p, 1).0) / 80.0
        };
        let img = rgba(&png);
        let bar = longest_run(&img, [255; 3], [0, size * 85 / 100, size / 2, size]);
        let mm = bar as f32 / scale;
        // A round length: 1, 2 or 5 times a power of ten, within 2 %.
        let decade = 10f32.powf(mm.log10().floor());
        let round = [1.0, 2.0, 5.0, 10.0].iter().any(|m| (mm / (m * decade) - 1.0).abs() < 0.02);
        assert!(round, "size {size} zoom {zoom}: a bar of {bar} px at {scale} px/mm is {mm} mm");
        assert!(bar * 10 >= size && bar * 4 <= size, "{bar} px: a tenth to a quarter of {size}");
        // The picture is the render but for the bar's corner.
        let plain = dir.path().join("nobar.png");
        run_ok(&[&args[..], &["-q", "-o", plain.to_str().unwrap()]].concat());
        let a = rgba(&plain);
        let changed = a.enumerate_pixels().filter(|(x, y, p)| img.get_pixel(*x, *y) != *p);
        assert!(changed.clone().count() > bar as usize, "the bar and its length are written");
        assert!(
            changed.clone().all(|(x, y, _)| x < size / 2 && y > size * 3 / 4),
            "only the bottom-left corner changes"
        );
    }
    // The rule itself: 0.3 mm pixels, 512 wide: at most 38.4 mm, so 20 mm.
    let bar = surfcast::figures::ScaleBar::fit(0.3, 512, "mm").unwrap();
    assert_eq!((bar.length, bar.pixels, bar.text().as_str()), (20.0, 67, "20 mm"));
    let bar = surfcast::figures::ScaleBar::fit(0.004, 512, "mm").unwrap();
    assert_eq!((bar.length, bar.text().as_str()), (0.5, "0.5 mm"));
    assert_eq!(surfcast::figures::ScaleBar::fit(0.3, 20, "mm"), None, "under 8 pixels: no bar");
}

#[test]
fn the_legend_lists_the_objects_seen_in_their_colours() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_scn(dir.path(), "balls.scn", &two_balls_apart());
    let input = input.to_str().unwrap();
    let (red, green) = ([255, 0, 0], [0, 255, 0]);
    // The swatches of each colour in the top-left corner: their pixels
    // and mean row.
    let swatches = |extra: &[&str], name: &str| {
        let png = dir.path().join(name);
        let base = ["render", input, "--size", "240", "--color", "1=ff0000", "--color", "2=00ff00"];
        let view: &[&str] = if extra.iter().any(|a| a.starts_with("--view")) { &[] } else { &["--view", "superior"] };
        run_ok(&[&base[..], view, extra, &["--legend", "-q", "-o", png.to_str().unwrap()]].concat());
        let img = rgba(&png);
        let of = |c: [u8; 3]| {
            let px: Vec<u32> = img
                .enumerate_pixels()
                .filter(|(x, y, p)| *x < 60 && *y < 80 && p.0[..3] == c)
                .map(|(_, y, _)| y)
                .collect();
            (px.len(), px.iter().sum::<u32>() as f32 / px.len().max(1) as f32)
        };
        (of(red), of(green))
    };
    let ((n1, y1), (n2, y2)) = swatches(&[], "both.png");
    assert!(n1 > 20 && n2 > 20, "both swatches: {n1} and {n2} px");
    assert_eq!(n1, n2, "swatches of one size");
    assert!(y1 < y2, "label 1 above label 2");
    for (extra, what) in [
        (&["--hide", "2"][..], "hidden"),
        (&["--opacity", "2=0"][..], "at opacity 0"),
        (&["--crop", ":75,:,:"][..], "cropped away"),
        (&["--clip", "1,0,0,-10"][..], "clipped away"),
    ] {
        let ((n1, _), (n2, _)) = swatches(extra, "one.png");
        assert!(n1 > 20 && n2 == 0, "label 2 {what} is not listed: {n1} and {n2} px");
    }
    // A cut through a ball keeps it listed.
    let ((n1, _), (n2, _)) = swatches(&["--crop", ":130,:,:"], "cut.png");
    assert!(n1 > 20 && n2 > 20, "a ball cut through stays listed");
    // The balls are alike and on one line along x: from either side, the
    // nearer hides the other, which is not listed; translucent, it lets
    // the other show through, and both are.
    let ((n1, _), (n2, _)) = swatches(&["--view", "left"], "left.png");
    assert!(n1 == 0 && n2 > 20, "from the left, ball 1 is hidden behind ball 2: {n1} and {n2} px");
    let ((n1, _), (n2, _)) = swatches(&["--view", "right"], "right.png");
    assert!(n1 > 20 && n2 == 0, "from the right, ball 2 is hidden behind ball 1: {n1} and {n2} px");
    let ((n1, _), (n2, _)) = swatches(&["--view", "left", "--opacity", "2=0.5"], "through.png");
    assert!(n1 > 20 && n2 > 20, "ball 1 is seen through ball 2: {n1} and {n2} px");
    // A montage lists what any of its views shows.
    let ((n1, _), (n2, _)) = swatches(&["--views", "left,right"], "both_sides.png");
    assert!(n1 > 20 && n2 > 20, "each ball is seen from one side: {n1} and {n2} px");
}

#[test]
fn outlines_darken_the_silhouettes_and_the_line_between_objects() {
    let dir = tempfile::tempdir().unwrap();
    // Two boxes that touch at x = 12, label 2 in front of label 1 at places.
    let lv = phantom([24, 20, 16], [1.0, 1.0, 1.5], |x, y, z| {
        if (4.0..12.0).contains(&x) && (3.0..17.0).contains(&y) && (3.0..13.0).contains(&z) {
            1
        } else if (12.0..20.0).contains(&x) && (5.0..15.0).contains(&y) && (2.0..10.0).contains(&z) {
            2
        } else {
            0
        }
    });
    let input = write_scn(dir.path(), "touching.scn", &lv);
    let input = input.to_str().unwrap();
    let out = |n: &str| dir.path().join(n).display().to_string();
    let view = ["--tilt", "30", "--spin", "20", "--size", "120"];
    run_ok(&[&["render", input, "-q", "-o", &out("plain.png"), "--ids", &out("plain_ids.png")][..], &view].concat());
    run_ok(
        &[&["render", input, "-q", "--outlines", "-o", &out("lined.png"), "--ids", &out("lined_ids.png")][..], &view]
            .concat(),
    );
    let ids = image::open(out("plain_ids.png")).unwrap().to_luma16();
    assert_eq!(ids, image::open(out("lined_ids.png")).unwrap().to_luma16(), "the id image is the render's");
    let (plain, lined) = (rgba(Path::new(&out("plain.png"))), rgba(Path::new(&out("lined.png"))));
    let (w, h) = ids.dimensions();
    let id = |x: i64, y: i64| {
        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
            u16::MAX
        } else {
            ids.get_pixel(x as u32, y as u32).0[0]
        }
    };
    let (mut silhouette, mut between) = (0, 0);
    for (x, y, p) in plain.enumerate_pixels() {
        let (xi, yi) = (x as i64, y as i64);
        let me = id(xi, yi);
        let lower: Vec<u16> = [(1, 0), (-1, 0), (0, 1), (0, -1)]
            .iter()
            .map(|(dx, dy)| id(xi + dx, yi + dy))
            .filter(|&n| n < me)
            .collect();
        let q = lined.get_pixel(x, y);
        if me != 0 && !lower.is_empty() {
            // A fifth of the colour over black, the coverage kept.
            assert!((0..3).all(|c| q.0[c] == p.0[c] / 5), "({x}, {y}) outlined: {p:?} -> {q:?}");
            silhouette += lower.contains(&0) as usize;
            between += lower.iter().any(|&n| n != 0) as usize;
        } else {
            assert_eq!(p, q, "({x}, {y}) is no outline and keeps its colour");
        }
    }
    assert!(silhouette > 100 && between > 10, "{silhouette} silhouette pixels, {between} between the boxes");
}

#[test]
fn the_shipped_font_writes_european_names_whole() {
    use surfcast::figures::text::rasterise;
    // Each letter beyond ASCII has a glyph of its own: a name with it is
    // wider than the name without it, and unlike the plain letter.
    for (name, without, plain) in [
        ("Ösophagus", "sophagus", "Osophagus"),
        ("Hippocampe gauche é", "Hippocampe gauche ", "Hippocampe gauche e"),
        ("Łokieć", "okie", "Lokiec"),
        ("Straße", "Strae", "Strasse"),
    ] {
        let (w, _, cov) = rasterise(name, 24.0);
        assert!(w > rasterise(without, 24.0).0 + 4, "{name:?}: {w} px wide");
        assert_ne!(cov, rasterise(plain, 24.0).2, "{name:?} is drawn as {plain:?}");
    }
}
