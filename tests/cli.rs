//! The command line end to end: the binary on small files the tests write.

mod common;
use common::ball_scan_value;
use std::path::Path;
use std::process::Command;
use surfcast::io::scn;
use surfcast::volume::{Dims, Samples, Volume};

fn surfcast(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_surfcast")).args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Two cubes (labels 1 and 2) in a 24^3 uint8 volume, and an intensity
/// version of it (100 and 200).
fn write_phantoms(dir: &Path) -> (String, String) {
    let d = Dims::new(24, 24, 24);
    let mut labels = vec![0u8; d.len()];
    for z in 0..24 {
        for y in 0..24 {
            for x in 0..24 {
                if (4..12).contains(&x) && (4..20).contains(&y) && (4..20).contains(&z) {
                    labels[d.index(x, y, z)] = 1;
                }
                if (14..20).contains(&x) && (4..20).contains(&y) && (4..20).contains(&z) {
                    labels[d.index(x, y, z)] = 2;
                }
            }
        }
    }
    let intensity: Vec<u16> = labels.iter().map(|&l| l as u16 * 100).collect();
    let lp = dir.join("labels.scn");
    let ip = dir.join("ct.scn");
    scn::write(std::fs::File::create(&lp).unwrap(), &Volume::new(d, [1.0, 1.0, 2.0], Samples::U8(labels))).unwrap();
    scn::write(std::fs::File::create(&ip).unwrap(), &Volume::new(d, [1.0, 1.0, 2.0], Samples::U16(intensity))).unwrap();
    (lp.display().to_string(), ip.display().to_string())
}

fn read_ids(path: &Path) -> (u32, u32, Vec<u16>) {
    let img = image::open(path).unwrap();
    assert_eq!(img.color(), image::ColorType::L16, "ids must be 16-bit greyscale");
    let g = img.to_luma16();
    (g.width(), g.height(), g.into_raw())
}

#[test]
fn render_writes_png_and_ids_with_negative_angles() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let out = dir.path().join("out.png");
    let ids = dir.path().join("ids.png");
    let (code, _, err) = surfcast(&[
        "render",
        &labels,
        "--tilt",
        "-30",
        "--spin",
        "-10",
        "--size",
        "96",
        "-o",
        out.to_str().unwrap(),
        "--ids",
        ids.to_str().unwrap(),
        "--cpu",
        "-v",
    ]);
    assert_eq!(code, 0, "{err}");
    // Smooth surfaces (the default) make a field instead of voxel normals.
    for stage in ["read", "smooth field", "render", "write"] {
        assert!(err.contains(stage), "stage {stage} missing from: {err}");
    }
    let img = image::open(&out).unwrap();
    assert_eq!((img.width(), img.height()), (96, 96));
    let (w, h, id_values) = read_ids(&ids);
    assert_eq!((w, h), (96, 96));
    assert!(id_values.contains(&1) && id_values.contains(&2));
    assert!(id_values.iter().all(|&i| i <= 2));
    // --hide removes the label from the id image.
    let (code, _, err) = surfcast(&[
        "render",
        &labels,
        "--spin",
        "-10",
        "--size",
        "64",
        "--hide",
        "2",
        "-o",
        out.to_str().unwrap(),
        "--ids",
        ids.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let (_, _, id_values) = read_ids(&ids);
    assert!(id_values.contains(&1) && !id_values.contains(&2));
    // No temporary files are left beside the outputs.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn default_size_follows_the_box_diagonal() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let out = dir.path().join("d.png");
    let (code, _, err) = surfcast(&["render", &labels, "-o", out.to_str().unwrap(), "--cpu"]);
    assert_eq!(code, 0, "{err}");
    // 24 x 24 x 48 mm box in 1 mm units: ceil(sqrt(24^2 + 24^2 + 48^2)) = 59.
    assert_eq!(image::open(&out).unwrap().width(), 59);
    let (code, _, err) = surfcast(&["render", &labels, "-o", out.to_str().unwrap(), "--cpu", "--ignore-spacing"]);
    assert_eq!(code, 0, "{err}");
    // Unit voxels: ceil(sqrt(3 * 24^2)) = 42.
    assert_eq!(image::open(&out).unwrap().width(), 42);
}

#[test]
fn threshold_scene_and_info() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, ct) = write_phantoms(dir.path());
    let ids_a = dir.path().join("a.png");
    let ids_b = dir.path().join("b.png");
    let out = dir.path().join("o.png");
    let o = out.to_str().unwrap();
    // Thresholds 50,150 on the intensity reproduce the label map.
    let (code, _, err) = surfcast(&[
        "render",
        &ct,
        "--threshold",
        "50,150",
        "--size",
        "64",
        "-o",
        o,
        "--ids",
        ids_a.to_str().unwrap(),
        "--normals",
        "scene",
        "--surface",
        "voxel",
    ]);
    assert_eq!(code, 0, "{err}");
    // In voxel mode (smooth surfaces of a scan follow its intensities).
    let (code, _, err) = surfcast(&[
        "render",
        "--surface",
        "voxel",
        &labels,
        "--scene",
        &ct,
        "--normals",
        "scene",
        "--size",
        "64",
        "-o",
        o,
        "--ids",
        ids_b.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(read_ids(&ids_a).2, read_ids(&ids_b).2);
    let (code, stdout, _) = surfcast(&["info", &labels]);
    assert_eq!(code, 0);
    assert!(stdout.contains("24 x 24 x 24"), "{stdout}");
    assert!(stdout.contains("1 x 1 x 2 mm"), "{stdout}");
    assert!(stdout.contains("uint8"), "{stdout}");
    assert!(stdout.contains(&format!("{:>6}  {} voxels", 1, 8 * 16 * 16)), "{stdout}");
    assert!(stdout.contains(&format!("{:>6}  {} voxels", 2, 6 * 16 * 16)), "{stdout}");
    // With a colour table, the names render's --show would take.
    let table = dir.path().join("names.txt");
    std::fs::write(&table, "2 50 200 50 1 1 1 \"Spleen\"\n").unwrap();
    let (code, stdout, err) = surfcast(&["info", &labels, "--colors", table.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains(&format!("{:>6} {:<6}  {} voxels", 1, "-", 8 * 16 * 16)), "{stdout}");
    assert!(stdout.contains(&format!("{:>6} Spleen  {} voxels", 2, 6 * 16 * 16)), "{stdout}");
    // Thresholds on the scan: the labels render would make, counted.
    let (code, stdout, err) = surfcast(&["info", &ct, "--threshold", "50,150"]);
    assert_eq!(code, 0, "{err}");
    let background = 24 * 24 * 24 - 14 * 16 * 16;
    assert!(stdout.contains(&format!("{:>6}  below 50  {background} voxels (not drawn)", 0)), "{stdout}");
    assert!(stdout.contains(&format!("{:>6}  50 to below 150  {} voxels", 1, 8 * 16 * 16)), "{stdout}");
    assert!(stdout.contains(&format!("{:>6}  150 and over  {} voxels", 2, 6 * 16 * 16)), "{stdout}");
    // Thresholds that make no labels: an error before anything is printed.
    let (code, stdout, err) = surfcast(&["info", &ct, "--threshold", "150,50"]);
    assert_ne!(code, 0);
    assert!(stdout.is_empty() && err.contains("thresholds must increase"), "{stdout} {err}");
}

fn assert_clean_error(args: &[&str], needles: &[&str]) {
    let (code, _, err) = surfcast(args);
    assert_ne!(code, 0, "{args:?} should fail");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {n:?} missing from {err:?}");
    }
    assert_eq!(err.trim().lines().filter(|l| l.contains("error")).count(), 1, "one error line: {err}");
}

#[test]
fn bad_input_gives_one_clear_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let o = dir.path().join("x.png");
    let o = o.to_str().unwrap();
    let bytes = std::fs::read(&labels).unwrap();
    let cut = dir.path().join("cut.scn");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert_clean_error(&["render", cut.to_str().unwrap(), "-o", o], &["cut.scn", "truncated"]);
    assert_clean_error(&["info", cut.to_str().unwrap()], &["cut.scn", "truncated"]);
    assert_clean_error(&["render", "/nonexistent/volume.scn", "-o", o], &["/nonexistent/volume.scn"]);
    assert_clean_error(&["render", &labels, "--show", "7", "-o", o], &["label 7 is not present"]);
    let (code, _, err) = surfcast(&["info", &labels, "--max-memory", "0"]);
    assert!(code != 0 && err.contains("--max-memory") && err.contains("not in 1.."), "{err}");
    assert_clean_error(&["render", &labels, "--normals", "scene", "-o", o], &["--scene"]);
    assert_clean_error(&["render", &labels, "-o", "/nonexistent-dir/out.png", "--cpu"], &["/nonexistent-dir/out.png"]);
    // A scene of another size.
    let small = dir.path().join("small.scn");
    scn::write(
        std::fs::File::create(&small).unwrap(),
        &Volume::new(Dims::new(4, 4, 4), [1.0; 3], Samples::U8(vec![0; 64])),
    )
    .unwrap();
    assert_clean_error(
        &["render", &labels, "--scene", small.to_str().unwrap(), "-o", o],
        &["small.scn", "4 x 4 x 4", "24 x 24 x 24"],
    );
    assert_clean_error(&["render", &labels, "--threshold", "5,abc", "-o", o], &["abc"]);
    assert_clean_error(&["render", &labels, "--threshold", "5,2", "-o", o], &["increase"]);
}

/// Numbers that make no picture (a NaN angle, a zero zoom, a negative
/// shading constant, an empty image) and sizes no machine can hold are
/// refused with one line naming the option, before anything is read or
/// allocated.
#[test]
fn numbers_that_make_no_picture_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let o = dir.path().join("x.png");
    let o = o.to_str().unwrap();
    for (option, value) in [
        ("--tilt", "nan"),
        ("--spin", "inf"),
        ("--zoom", "0"),
        ("--zoom", "-2"),
        ("--zoom", "nan"),
        ("--ka", "nan"),
        ("--ks", "-1"),
        ("--ns", "inf"),
    ] {
        let arg = format!("{option}={value}");
        assert_clean_error(&["render", &labels, &arg, "-o", o], &[option]);
        assert_clean_error(&["view", &labels, &arg], &[option]);
    }
    assert!(!Path::new(o).exists(), "nothing is written");
    for (option, value) in
        [("--size", "0"), ("--also-size", "0"), ("--frames", "0"), ("--cpu-frames", "0"), ("--upsample", "0")]
    {
        assert_clean_error(&["bench", &labels, option, value], &[option]);
    }
    assert_clean_error(&["view", &labels, "--frame-budget-ms", "0"], &["--frame-budget-ms"]);
    // 24^3 upsampled 64 times is 1536^3 voxels, 3.4 GiB of bytes: over a
    // limit of 1 GiB, and refused before it is allocated.
    assert_clean_error(
        &["bench", &labels, "--upsample", "64", "--max-memory", "1024"],
        &["labels.scn", "--upsample 64", "over the memory limit"],
    );
    assert_clean_error(&["bench", &labels, "--tile-z", "4000"], &["labels.scn", "--tile-z 4000", "out of range"]);
}

#[test]
fn per_label_colours_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let out = dir.path().join("c.png");
    let ids = dir.path().join("c_ids.png");
    let (code, _, err) = surfcast(&[
        "render",
        &labels,
        "--size",
        "64",
        "--cpu",
        "--color",
        "1=ff0000",
        "--color",
        "2=#00ff00",
        "-o",
        out.to_str().unwrap(),
        "--ids",
        ids.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let img = image::open(&out).unwrap().to_rgba8();
    let (_, _, id_values) = read_ids(&ids);
    for (p, &id) in img.pixels().zip(&id_values) {
        match id {
            1 => assert!(p[0] > 0 && p[1] == 0 && p[2] == 0, "label 1 is pure red: {p:?}"),
            2 => assert!(p[1] > 0 && p[0] == 0 && p[2] == 0, "label 2 is pure green: {p:?}"),
            _ => {}
        }
    }
    assert_clean_error(&["render", &labels, "--color", "1=red", "-o", out.to_str().unwrap()], &["L=RRGGBB"]);
    assert_clean_error(
        &["render", &labels, "--color", "9=ff0000", "-o", out.to_str().unwrap()],
        &["label 9 is not present"],
    );
}

#[test]
fn render_says_one_line_by_default_nothing_with_q_and_the_stages_with_v() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let out = dir.path().join("o.png");
    let o = out.to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["render", labels.as_str(), "--size", "48", "--cpu", "-o", o];
        args.extend_from_slice(extra);
        let (code, stdout, err) = surfcast(&args);
        assert_eq!(code, 0, "{err}");
        assert!(stdout.is_empty(), "render printed on stdout: {stdout}");
        err
    };
    let default = run(&[]);
    let lines: Vec<&str> = default.lines().collect();
    assert_eq!(lines.len(), 1, "{default}");
    assert!(lines[0].starts_with(&format!("wrote {o} (48 x 48) in ")) && lines[0].ends_with(" s"), "{default}");
    assert_eq!(run(&["-q"]), "");
    let verbose = run(&["-v"]);
    for stage in ["read", "smooth field", "render (CPU)", "write", "total", "wrote"] {
        assert!(verbose.contains(stage), "stage {stage} missing from: {verbose}");
    }
    let (code, _, err) = surfcast(&["render", &labels, "-q", "-v", "-o", o]);
    assert_ne!(code, 0, "-q and -v together should be refused: {err}");
}

/// Where the pictures go is checked before any work: a PNG under another
/// extension, a folder, a missing folder, or the id image on the picture
/// are refused in one line, and nothing is written.
#[test]
fn outputs_are_checked_before_anything_is_rendered() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let at = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    fn render<'a>(labels: &'a str, args: &[&'a str]) -> Vec<&'a str> {
        [&["render", labels, "--cpu", "--size", "32"][..], args].concat()
    }
    let jpg = at("x.jpg");
    assert_clean_error(&render(&labels, &["-o", &jpg]), &["x.jpg", "name the file .png"]);
    let folder = dir.path().to_str().unwrap();
    assert_clean_error(&render(&labels, &["-o", folder]), &[folder, "is a folder"]);
    assert_clean_error(&render(&labels, &["-o", &at("none/x.png")]), &["none/x.png", "does not exist"]);
    let same = at("same.png");
    assert_clean_error(&render(&labels, &["-o", &same, "--ids", &same]), &["same.png", "one file"]);
    let tif = at("ids.tif");
    assert_clean_error(&render(&labels, &["-o", &at("a.png"), "--ids", &tif]), &["ids.tif", ".png"]);
    let mp4 = at("turn.mp4");
    assert_clean_error(&["turntable", &labels, "--cpu", "--frames", "2", "-o", &mp4], &["turn.mp4", "OUT.gif"]);
    // Not the temporary file's name: the GIF's, and the folder it lacks.
    let lost = at("none/turn.gif");
    let (code, out, err) = surfcast(&["turntable", &labels, "--cpu", "--frames", "2", "-o", &lost]);
    assert!(code != 0 && err.contains("none/turn.gif: the folder") && !err.contains(".surfcast-"), "{err}");
    assert!(!out.contains("rendered"), "rendered before the folder was checked: {out}");
    // A crop past the volume, in every command that renders.
    let past = ["--crop", "30:,:,:"];
    let gif = at("t.gif");
    assert_clean_error(
        &[&["turntable", &labels, "--cpu", "--frames", "2", "-o", &gif][..], &past].concat(),
        &["X 30:24"],
    );
    assert_clean_error(&render(&labels, &[&["-o", &at("c.png")][..], &past].concat()), &["X 30:24"]);
    let list = at("list.txt");
    std::fs::write(&list, format!("{labels}\tout.jpg\n")).unwrap();
    assert_clean_error(&["batch", &list, "--cpu", "--out-dir", &at("out")], &["line 1", "out.jpg", ".png"]);
    std::fs::write(&list, format!("{labels}\n")).unwrap();
    let (code, _, err) = surfcast(&[&["batch", &list, "--cpu", "--out-dir", &at("cut")][..], &past].concat());
    assert!(code != 0 && err.contains("FAILED") && err.contains("X 30:24 leaves nothing"), "{err}");
    for name in ["x.jpg", "same.png", "a.png", "ids.tif", "turn.mp4", "out", "t.gif", "c.png", "cut/labels.png"] {
        assert!(!dir.path().join(name).exists(), "{name} was written");
    }
    // Any case of .png is a PNG.
    let (code, _, err) = surfcast(&render(&labels, &["-o", &at("upper.PNG")]));
    assert_eq!(code, 0, "{err}");
    assert!(image::open(at("upper.PNG")).is_ok());
}

/// The options' words take any case, as the named views do; a word that
/// is none of them is refused with the words it may be.
#[test]
fn option_words_take_any_case() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, ct) = write_phantoms(dir.path());
    let out = dir.path().join("o.png");
    let o = out.to_str().unwrap();
    let words = ["--surface", "Voxel", "--frame", "OBJECTS", "--view", "Anterior", "--normals", "Scene"];
    let (code, _, err) =
        surfcast(&[&["render", &ct, "--threshold", "50,150", "--cpu", "--size", "32", "-o", o][..], &words].concat());
    assert_eq!(code, 0, "{err}");
    assert_clean_error(&["render", &labels, "--surface", "smoth", "-o", o], &["smoth", "smooth or voxel"]);
}

/// A scan rendered without --threshold (every intensity its own label)
/// and a picture with nothing drawn are warned of, in one line each, and
/// still rendered; a plain label map gets no warning.
#[test]
fn a_scan_read_as_labels_and_an_empty_picture_are_warned_of() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, ct) = write_phantoms(dir.path());
    let d = Dims::new(24, 24, 24);
    let scan = dir.path().join("scan.scn");
    let values: Vec<u16> = (0..d.len()).map(|i| (i * 7 % 1500) as u16).collect();
    scn::write(std::fs::File::create(&scan).unwrap(), &Volume::new(d, [1.0; 3], Samples::U16(values))).unwrap();
    let o = dir.path().join("o.png");
    let o = o.to_str().unwrap();
    let warnings = |args: &[&str]| {
        let mut all = vec!["render", "--size", "32", "--cpu", "-o", o];
        all.extend_from_slice(args);
        let (code, _, err) = surfcast(&all);
        assert_eq!(code, 0, "{args:?}: {err}");
        assert!(Path::new(o).exists(), "{args:?} still renders");
        std::fs::remove_file(o).unwrap();
        err.lines().filter(|l| l.contains("warning")).map(String::from).collect::<Vec<_>>()
    };
    let scan = scan.to_str().unwrap();
    let w = warnings(&[scan]);
    assert!(
        w.len() == 1 && w[0].contains("scan.scn") && w[0].contains("1499 labels") && w[0].contains("--threshold"),
        "{w:?}"
    );
    assert_eq!(warnings(&[scan, "--threshold", "500,1000"]), Vec::<String>::new());
    assert_eq!(warnings(&[&labels]), Vec::<String>::new());
    assert_eq!(warnings(&[&ct, "--threshold", "150"]), Vec::<String>::new());
    for hidden in [&["--hide", "1,2"][..], &["--opacity", "1=0", "--hide", "2"], &["--threshold", "5000"]] {
        let mut args = vec![if hidden[0] == "--threshold" { ct.as_str() } else { labels.as_str() }];
        args.extend_from_slice(hidden);
        let w = warnings(&args);
        assert!(w.len() == 1 && w[0].contains("no object is drawn"), "{hidden:?}: {w:?}");
    }
}

#[test]
fn info_into_a_reader_that_stops_early_ends_quietly() {
    // A label map with 6000 labels, so that info prints more than a pipe
    // holds (64 KiB) and must meet the closed end.
    let dir = tempfile::tempdir().unwrap();
    let d = Dims::new(40, 40, 40);
    let labels: Vec<u16> = (0..d.len()).map(|i| (i % 6000) as u16).collect();
    let p = dir.path().join("many.scn");
    scn::write(std::fs::File::create(&p).unwrap(), &Volume::new(d, [1.0; 3], Samples::U16(labels))).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_surfcast"))
        .args(["info", p.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Read one line, then close the pipe, as `| head -1` does.
    let mut stdout = child.stdout.take().unwrap();
    let mut first = [0u8; 16];
    std::io::Read::read_exact(&mut stdout, &mut first).unwrap();
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "info panicked on a closed pipe: {err}");
    use std::os::unix::process::ExitStatusExt;
    let quiet = out.status.code() == Some(0) || out.status.signal() == Some(13);
    assert!(quiet, "info ended with {:?}", out.status);
}

#[test]
fn show_and_hide_take_names_and_suggest_the_nearest() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    // An ITK-SNAP label description naming the two cubes.
    let table = dir.path().join("names.txt");
    std::fs::write(&table, "1 200 50 50 1 1 1 \"Liver\"\n2 50 200 50 1 1 1 \"Spleen tip\"\n").unwrap();
    let ids = dir.path().join("ids.png");
    let out = dir.path().join("o.png");
    let render = |extra: &[&str]| {
        let mut args = vec!["render", labels.as_str(), "--colors", table.to_str().unwrap(), "--size", "48", "--cpu"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["-o", out.to_str().unwrap(), "--ids", ids.to_str().unwrap()]);
        surfcast(&args)
    };
    let labels_drawn = || {
        let mut v = read_ids(&ids).2;
        v.sort();
        v.dedup();
        v
    };
    let (code, _, err) = render(&["--show", "Spleen tip"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(labels_drawn(), vec![0, 2]);
    // Numbers and names mix; case does not matter when the name is unique.
    let (code, _, err) = render(&["--hide", "liver"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(labels_drawn(), vec![0, 2]);
    let (code, _, err) = render(&["--show", "1,Spleen tip"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(labels_drawn(), vec![0, 1, 2]);
    let (code, _, err) = render(&["--show", "Livr"]);
    assert_ne!(code, 0);
    assert!(err.contains("no label is named \"Livr\"") && err.contains("nearest: Liver"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    let (code, _, err) = render(&["--hide", "7"]);
    assert_ne!(code, 0);
    assert!(err.contains("label 7 is not present"), "{err}");
    let (code, _, err) = render(&["--show", "0"]);
    assert_ne!(code, 0);
    assert!(err.contains("label 0 is the background"), "{err}");
}

#[test]
fn color_takes_names_and_suggests_the_nearest() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let table = dir.path().join("names.txt");
    std::fs::write(&table, "1 200 50 50 1 1 1 \"Liver\"\n2 50 200 50 1 1 1 \"Spleen tip\"\n").unwrap();
    let out = dir.path().join("c.png");
    let ids = dir.path().join("c_ids.png");
    let render = |extra: &[&str]| {
        let mut args = vec!["render", labels.as_str(), "--colors", table.to_str().unwrap(), "--size", "64", "--cpu"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["-o", out.to_str().unwrap(), "--ids", ids.to_str().unwrap()]);
        surfcast(&args)
    };
    // A name, a name in another case (unique), and a number mix.
    let (code, _, err) = render(&["--color", "Liver=0000ff", "--color", "spleen tip=ff0000"]);
    assert_eq!(code, 0, "{err}");
    let img = image::open(&out).unwrap().to_rgba8();
    let (_, _, id_values) = read_ids(&ids);
    let mut seen = [false; 3];
    for (p, &id) in img.pixels().zip(&id_values) {
        match id {
            1 => assert!(p[2] > 0 && p[0] == 0 && p[1] == 0, "Liver is pure blue: {p:?}"),
            2 => assert!(p[0] > 0 && p[1] == 0 && p[2] == 0, "Spleen tip is pure red: {p:?}"),
            _ => {}
        }
        seen[id.min(2) as usize] = true;
    }
    assert!(seen[1] && seen[2], "both objects drawn");
    let (code, _, err) = render(&["--color", "Spleen_tipp=ff0000"]);
    assert_ne!(code, 0);
    assert!(err.contains("--color") && err.contains("no label is named \"Spleen_tipp\""), "{err}");
    assert!(err.contains("nearest: Spleen tip"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn completions_and_man_pages() {
    let (code, out, err) = surfcast(&["completions", "bash"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("render") && out.contains("--opacity") && out.contains("--color"), "{out}");
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let (code, out, err) = surfcast(&["completions", shell]);
        assert_eq!(code, 0, "{shell}: {err}");
        assert!(out.contains("opacity") && out.contains("render"), "{shell}: {out}");
    }
    let (code, _, err) = surfcast(&["completions", "tcsh"]);
    assert_ne!(code, 0, "{err}");
    // roff: requests start with a dot; the title line names the page.
    let (code, page, err) = surfcast(&["man"]);
    assert_eq!(code, 0, "{err}");
    assert!(page.starts_with('.'), "{page}");
    assert!(page.lines().any(|l| l.starts_with(".TH surfcast 1")), "{page}");
    assert!(page.contains("render") && page.contains("completions"), "{page}");
    let (code, page, err) = surfcast(&["man", "render"]);
    assert_eq!(code, 0, "{err}");
    assert!(page.lines().any(|l| l.starts_with(".TH surfcast\\-render 1") || l.starts_with(".TH surfcast-render 1")));
    assert!(page.contains("opacity"), "{page}");
    let (code, _, err) = surfcast(&["man", "nope"]);
    assert_ne!(code, 0);
    assert!(err.contains("no subcommand \"nope\"") && err.contains("render"), "{err}");
}

#[test]
fn no_progress_bars_when_stderr_is_not_a_terminal() {
    // With no delay every stage would show its bar on a terminal; into a
    // pipe, stderr must stay the one line, for render and info alike.
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let out = dir.path().join("o.png");
    for extra in [&["--surface", "voxel"][..], &["--smooth", "2"]] {
        let mut args = vec!["render", labels.as_str(), "--size", "32", "--cpu", "-o", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = Command::new(env!("CARGO_BIN_EXE_surfcast"))
            .args(&args)
            .env("SURFCAST_PROGRESS_DELAY_MS", "0")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(o.stdout.is_empty());
        assert!(!err.contains('\x1b') && !err.contains('\r'), "terminal codes in a pipe: {err:?}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    let o = Command::new(env!("CARGO_BIN_EXE_surfcast"))
        .args(["info", &labels])
        .env("SURFCAST_PROGRESS_DELAY_MS", "0")
        .output()
        .unwrap();
    assert!(o.status.success() && o.stderr.is_empty(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_whole_body_sized_render_gives_its_voxels_to_the_gpu_and_draws_as_the_cpu() {
    // Past 32 M voxels `render` drops the scene's arrays once on the GPU;
    // framing the objects reads the labels before that.
    let dir = tempfile::tempdir().unwrap();
    let d = Dims::new(512, 256, 256);
    let mut labels = vec![0u8; d.len()];
    for z in 0..d.nz {
        for y in 0..d.ny {
            for x in 0..d.nx {
                let r2 = |cx: f32, c: f32| (x as f32 - cx).powi(2) + (y as f32 - c).powi(2) + (z as f32 - c).powi(2);
                labels[d.index(x, y, z)] = if r2(300.0, 128.0) < 900.0 {
                    1
                } else if r2(380.0, 128.0) < 400.0 {
                    2
                } else {
                    0
                };
            }
        }
    }
    let p = dir.path().join("big.scn");
    scn::write(std::fs::File::create(&p).unwrap(), &Volume::new(d, [1.0; 3], Samples::U8(labels))).unwrap();
    let render = |device: &str, name: &str| {
        let out = dir.path().join(format!("{name}.png"));
        let ids = dir.path().join(format!("{name}_ids.png"));
        let (o, s) = (out.to_str().unwrap(), ids.to_str().unwrap());
        let args = [
            "render",
            p.to_str().unwrap(),
            device,
            "--surface",
            "voxel",
            "--frame",
            "objects",
            "--size",
            "96",
            "-o",
            o,
            "--ids",
            s,
        ];
        let (code, _, err) = surfcast(&args);
        assert_eq!(code, 0, "{device}: {err}");
        (image::open(&out).unwrap().to_rgba8(), read_ids(&ids).2)
    };
    let (gpu, gpu_ids) = render("--gpu", "gpu");
    let (cpu, cpu_ids) = render("--cpu", "cpu");
    // Framed on the objects: they cover about a fifth of the picture (a
    // hundredth when the whole box is framed).
    let covered = gpu_ids.iter().filter(|&&l| l != 0).count() as f64 / gpu_ids.len() as f64;
    assert!(covered > 0.1, "the objects are not framed: {covered:.3} of the picture");
    let differ = gpu
        .pixels()
        .zip(cpu.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0.iter()).any(|(x, y)| x.abs_diff(*y) > 3))
        .count();
    assert!(differ * 100 <= gpu_ids.len(), "{differ} pixels differ between the GPU and the CPU");
    assert_eq!(gpu_ids, cpu_ids, "the ids differ");
}

/// `info` gives each label's volume in mL and the `--crop` of its box,
/// from the phantom's own boxes; that crop keeps the whole object (the
/// same id image from an oblique view) and one voxel less does not.
#[test]
fn info_gives_each_label_its_volume_and_the_crop_of_its_box() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let (code, out, err) = surfcast(&["info", &labels]);
    assert_eq!(code, 0, "{err}");
    // Label 1: x 4..12, y 4..20, z 4..20; label 2: x 14..20; 2 mm^3 voxels.
    let row = |l: u32| out.lines().find(|r| r.trim_start().starts_with(&format!("{l} "))).unwrap().to_string();
    let words = |l: u32| row(l).split_whitespace().map(String::from).collect::<Vec<_>>();
    assert_eq!(words(1), ["1", &(8 * 16 * 16).to_string(), "voxels", "4.1", "mL", "--crop", "4:12,4:20,4:20"]);
    assert_eq!(words(2), ["2", &(6 * 16 * 16).to_string(), "voxels", "3.1", "mL", "--crop", "14:20,4:20,4:20"]);
    assert_eq!(words(0), ["0", &(24 * 24 * 24 - 14 * 256).to_string(), "voxels"], "the background: voxels alone");
    // --json: the same facts, one object.
    let (code, json, err) = surfcast(&["info", &labels, "--json"]);
    assert_eq!((code, json.lines().count()), (0, 1), "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["dimensions"], serde_json::json!([24, 24, 24]));
    let spacing: Vec<f64> = v["voxel_size_mm"].as_array().unwrap().iter().map(|s| s.as_f64().unwrap()).collect();
    assert_eq!(spacing, [1.0, 1.0, 2.0]);
    let rows = v["labels"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    let one = &rows[1];
    assert_eq!((one["label"].as_u64(), one["voxels"].as_u64()), (Some(1), Some(2048)));
    assert!((one["volume_ml"].as_f64().unwrap() - 4.096).abs() < 1e-9, "{one}");
    assert_eq!((&one["box_min"], &one["box_max"]), (&serde_json::json!([4, 4, 4]), &serde_json::json!([11, 19, 19])));
    assert_eq!(one["crop"], "4:12,4:20,4:20");
    assert_eq!(rows[2]["crop"], "14:20,4:20,4:20");
    assert!(v["origin_mm_lps"].is_null() && v["label_map"].is_boolean(), "{v}");
    let ids_with = |crop: &[&str], name: &str| {
        let (png, ids) = (dir.path().join(format!("{name}.png")), dir.path().join(format!("{name}_ids.png")));
        let view = ["--show", "1", "--tilt", "30", "--spin", "40", "--size", "96", "--surface", "voxel", "-q"];
        let out = ["-o", png.to_str().unwrap(), "--ids", ids.to_str().unwrap()];
        let (code, _, err) = surfcast(&[&["render", &labels][..], &view, crop, &out].concat());
        assert_eq!(code, 0, "{err}");
        read_ids(&ids).2
    };
    let whole = ids_with(&[], "whole");
    assert!(whole.iter().filter(|&&l| l == 1).count() > 500, "label 1 is seen");
    assert_eq!(ids_with(&["--crop", "4:12,4:20,4:20"], "boxed"), whole, "the box's crop keeps the whole object");
    assert_ne!(ids_with(&["--crop", "5:12,4:20,4:20"], "less"), whole, "a voxel less cuts it");
    // The labels --threshold would make, in JSON as in the text.
    let (_, ct) = write_phantoms(dir.path());
    let (code, text, err) = surfcast(&["info", &ct, "--threshold", "50,150"]);
    assert_eq!(code, 0, "{err}");
    let (_, json, _) = surfcast(&["info", &ct, "--threshold", "50,150", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let rows = v["thresholds"].as_array().unwrap();
    let expected =
        [(None, Some(50.0), 24 * 24 * 24 - 14 * 256), (Some(50.0), Some(150.0), 2048), (Some(150.0), None, 1536)];
    for (k, (row, (from, below, voxels))) in rows.iter().zip(expected).enumerate() {
        assert_eq!((row["label"].as_u64(), row["from"].as_f64(), row["below"].as_f64()), (Some(k as u64), from, below));
        assert_eq!(row["voxels"].as_u64(), Some(voxels as u64), "{row}");
        assert!(text.contains(&format!("  {voxels} voxels")), "{text}");
    }
}

/// A picture is written through a link (the file it names replaced, the
/// link kept) and into a pipe in place (a FIFO stays one, and gets the
/// PNG): a temporary file renamed onto either would replace it, and as
/// root `-o /dev/null` would replace `/dev/null`.
#[cfg(unix)]
#[test]
fn pictures_are_written_through_links_and_into_pipes() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let at = |name: &str| dir.path().join(name);
    let render = |out: &Path| {
        let (code, _, err) = surfcast(&["render", &labels, "--cpu", "--size", "32", "-q", "-o", out.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
    };
    render(&at("plain.png"));
    let plain = std::fs::read(at("plain.png")).unwrap();
    assert!(plain.starts_with(b"\x89PNG"), "a PNG");
    std::fs::write(at("real.png"), b"old").unwrap();
    std::os::unix::fs::symlink(at("real.png"), at("link.png")).unwrap();
    render(&at("link.png"));
    assert!(at("link.png").is_symlink(), "the link is kept");
    assert_eq!(std::fs::read(at("real.png")).unwrap(), plain, "the file it names has the picture");
    let fifo = at("pipe.png");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("skipping the pipe: mkfifo is not available");
        return;
    }
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(fifo).unwrap())
    };
    render(&fifo);
    // Before waiting on the reader, which a replaced pipe leaves waiting.
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(), "the pipe is still a pipe");
    assert_eq!(reader.join().unwrap(), plain, "the pipe carries the picture");
    let strays: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(".surfcast-"))
        .collect();
    assert!(strays.is_empty(), "no temporary file left: {strays:?}");
}

/// A turntable counts its frames on a terminal (a bar, as batch's), and
/// prints its one line alone into a pipe.
#[test]
fn turntable_counts_its_frames_on_a_terminal_only() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let gif = dir.path().join("turn.gif");
    let args = ["turntable", &labels, "--cpu", "--size", "32", "--frames", "6", "-o", gif.to_str().unwrap()];
    let o = Command::new(env!("CARGO_BIN_EXE_surfcast")).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains('\x1b') && !err.contains('\r') && err.lines().count() == 1, "{err:?}");
    // A terminal, from util-linux's `script`, where there is one.
    let line = [env!("CARGO_BIN_EXE_surfcast")].iter().chain(&args).map(|a| format!("'{a}'")).collect::<Vec<_>>();
    let on_terminal = Command::new("script")
        .args(["-q", "-e", "-c", &line.join(" "), "/dev/null"])
        .env("TERM", "xterm")
        .env("SURFCAST_PROGRESS_DELAY_MS", "0")
        .output();
    let Ok(o) = on_terminal else {
        eprintln!("skipping the terminal: util-linux's script is not installed");
        return;
    };
    let shown = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{shown}");
    assert!(shown.contains("frames [") && shown.contains("6/6"), "no frame count on a terminal: {shown:?}");
}

/// [`common::write_scan_and_its_mask`], its paths as strings.
fn write_scan_and_its_mask(dir: &Path, mask: impl Fn(usize, u16) -> u8) -> (String, String) {
    let (lp, ip) = common::write_scan_and_its_mask(dir, mask);
    (lp.display().to_string(), ip.display().to_string())
}

/// Renders on the CPU at 64 x 64: the ids, the RGB image and stderr.
fn ids_of(args: &[&str], dir: &Path, name: &str) -> (Vec<u16>, Vec<u8>, String) {
    let ids = dir.join(format!("{name}-ids.png")).display().to_string();
    let png = dir.join(format!("{name}.png")).display().to_string();
    let mut all = vec!["render", "--size", "64", "--tilt", "20", "--spin", "35", "--cpu", "-o", &png, "--ids", &ids];
    all.extend_from_slice(args);
    let (code, _, err) = surfcast(&all);
    assert_eq!(code, 0, "{err}");
    (read_ids(Path::new(&ids)).2, image::open(&png).unwrap().to_rgb8().into_raw(), err)
}

#[test]
fn place_scene_draws_a_mask_where_thresholding_its_scan_draws_it() {
    let dir = tempfile::tempdir().unwrap();
    let (mask, scan) = write_scan_and_its_mask(dir.path(), |_, v| (v >= 1000) as u8);
    let (placed, placed_rgb, err) = ids_of(&[&mask, "--scene", &scan, "--place", "scene", "-v"], dir.path(), "placed");
    // -v says what was found; a mask made by a threshold gives no warning.
    assert!(!err.contains("warning"), "{err}");
    let found = err.lines().find(|l| l.contains("--place scene:")).unwrap_or_else(|| panic!("{err}"));
    assert!(found.contains("mask.scn") && found.contains("1 boundary") && found.contains("100.00 %"), "{found}");
    assert!(placed.iter().filter(|&&l| l == 1).count() > 250, "the ball is drawn");
    // The threshold found lies between the intensities of the voxels on
    // either side of the mask's faces (any there separates them all)...
    let t: f32 = found.rsplit("0|1 at ").next().unwrap().trim().parse().unwrap_or_else(|_| panic!("{found}"));
    let (mut above, mut below) = (f32::MIN, f32::MAX);
    let d = 32usize;
    let value = |x: usize, y: usize, z: usize| ball_scan_value([x, y, z]);
    for z in 0..d {
        for y in 0..d {
            for x in 0..d - 1 {
                for (a, b) in [
                    (value(x, y, z), value(x + 1, y, z)),
                    (value(y, x, z), value(y, x + 1, z)),
                    (value(y, z, x), value(y, z, x + 1)),
                ] {
                    let (a, b) = (a.round(), b.round());
                    if (a >= 1000.0) != (b >= 1000.0) {
                        above = above.max(a.min(b));
                        below = below.min(a.max(b));
                    }
                }
            }
        }
    }
    assert!(above < t && t <= below, "{t} not in ({above}, {below}]");
    // ...and the surface is the scan's iso-surface there: the picture of
    // --threshold at it, shading and depth, and not the filtered mask's.
    let (thresholded, thresholded_rgb, _) = ids_of(&[&scan, "--threshold", &t.to_string()], dir.path(), "thresholded");
    let (_, filtered_rgb, _) = ids_of(&[&mask, "--scene", &scan], dir.path(), "filtered");
    let mean_diff =
        |a: &[u8], b: &[u8]| a.iter().zip(b).map(|(&p, &q)| (p as f64 - q as f64).abs()).sum::<f64>() / a.len() as f64;
    let (near, far) = (mean_diff(&placed_rgb, &thresholded_rgb), mean_diff(&filtered_rgb, &thresholded_rgb));
    let ids_differ = placed.iter().zip(&thresholded).filter(|(p, q)| p != q).count();
    eprintln!("unlike --threshold {t}'s: placed {near:.3}, filtered {far:.3} grey levels; {ids_differ} ids");
    assert!(near < 0.02 && far > 0.1 && ids_differ == 0, "placed {near}, filtered {far}, {ids_differ} ids");
    // --place scene needs the scan, on the command line (the viewer opens
    // no window for it); batch's lines name theirs (tests/batch.rs).
    for command in ["render", "view", "turntable"] {
        let (code, _, err) = surfcast(&[command, &mask, "--place", "scene"]);
        assert_ne!(code, 0);
        assert!(err.contains("required arguments") && err.contains("--scene <FILE>"), "{command}: {err}");
    }
}

#[test]
fn place_scene_warns_once_where_the_labels_do_not_follow_the_scan() {
    // A mask drawn by hand: every third voxel of the ball's box.
    let dir = tempfile::tempdir().unwrap();
    let (mask, scan) = write_scan_and_its_mask(dir.path(), |i, _| {
        let p = [i % 32, (i / 32) % 32, i / 1024];
        (p.iter().all(|c| (8..24).contains(c)) && i % 3 == 0) as u8
    });
    let (ids, _, err) = ids_of(&[&mask, "--scene", &scan, "--place", "scene"], dir.path(), "hand");
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains("warning")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(warnings[0].contains("mask.scn") && warnings[0].contains("scan.scn"), "{}", warnings[0]);
    assert!(warnings[0].contains("leave --place scene out"), "{}", warnings[0]);
    // Still drawn, every labelled voxel kept.
    assert!(ids.iter().filter(|&&l| l == 1).count() > 300);
}

#[test]
fn the_equivalent_command_line_carries_place_scene() {
    // What the viewer shows for a scene placed by its scan reads back as
    // the same options.
    use clap::Parser;
    use surfcast::surface::{Placement, SurfaceOptions};
    for place in [Placement::Scene, Placement::Labels] {
        let opts = surfcast::scene::InputOptions {
            input: "mask.scn".into(),
            scene: Some("scan.scn".into()),
            surface: SurfaceOptions { place, ..Default::default() },
            ..Default::default()
        };
        let line =
            surfcast::cli::render_command_line(&opts, &Default::default(), (&Default::default(), 1), &[], "o.png");
        assert_eq!(line.contains("--place scene"), place == Placement::Scene, "{line}");
        let cli = surfcast::cli::Cli::try_parse_from(line.split_whitespace()).unwrap();
        let surfcast::cli::Command::Render(args) = cli.command else { panic!("{line}") };
        assert_eq!(args.input.options().surface, opts.surface, "{line}");
    }
}

#[test]
fn info_with_a_scene_lists_the_intensities_that_separate_the_labels() {
    let dir = tempfile::tempdir().unwrap();
    let (mask, scan) = write_scan_and_its_mask(dir.path(), |_, v| (v >= 1000) as u8);
    // The mask's faces by hand: voxel pairs one in, one out.
    let inside = |v: [usize; 3]| ball_scan_value(v).round() >= 1000.0;
    let mut faces = 0;
    for z in 0..32 {
        for y in 0..32 {
            for x in 0..31 {
                for (a, b) in [([x, y, z], [x + 1, y, z]), ([y, x, z], [y, x + 1, z]), ([y, z, x], [y, z, x + 1])] {
                    faces += (inside(a) != inside(b)) as usize;
                }
            }
        }
    }
    let (code, out, err) = surfcast(&["info", &mask, "--scene", &scan]);
    assert_eq!(code, 0, "{err}");
    let head = out.lines().find(|l| l.starts_with("boundaries:")).unwrap_or_else(|| panic!("{out}"));
    assert!(head.contains("1 in") && head.contains("scan.scn") && head.contains("100.00 %"), "{head}");
    let row = out.lines().find(|l| l.trim_start().starts_with("0|1")).unwrap_or_else(|| panic!("{out}"));
    assert!(row.ends_with(&format!("{faces} of {faces} faces")), "{row} (by hand {faces})");
    let (code, json, err) = surfcast(&["info", &mask, "--scene", &scan, "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(json.contains(&format!("\"faces\":{faces},\"separated\":{faces}")), "{json}");
    assert!(json.contains("\"boundaries\":[{\"labels\":[0,1],\"threshold\":"), "{json}");
    // A scan of another size: one line naming it; none with --threshold.
    let other = dir.path().join("small.scn");
    scn::write(
        std::fs::File::create(&other).unwrap(),
        &Volume::new(Dims::new(4, 4, 4), [1.0; 3], Samples::U8(vec![0; 64])),
    )
    .unwrap();
    let (code, _, err) = surfcast(&["info", &mask, "--scene", other.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.trim().lines().count() == 1 && err.contains("small.scn") && err.contains("32 x 32 x 32"), "{err}");
    let (code, _, _) = surfcast(&["info", &scan, "--threshold", "1000", "--scene", &scan]);
    assert_ne!(code, 0);
}

#[test]
fn supersample_averages_k_by_k_rays_a_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let (ball, _) = write_scan_and_its_mask(dir.path(), |_, v| (v >= 1000) as u8);
    let render = |size: &str, k: &str, name: &str| {
        let (png, ids) = (dir.path().join(format!("{name}.png")), dir.path().join(format!("{name}-ids.png")));
        let (code, _, err) = surfcast(&[
            "render",
            &ball,
            "--size",
            size,
            "--supersample",
            k,
            "--background",
            "none",
            "--tilt",
            "20",
            "--cpu",
            "-q",
            "-o",
            png.to_str().unwrap(),
            "--ids",
            ids.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        (image::open(&png).unwrap().to_rgba8(), read_ids(&ids).2)
    };
    let (small, small_ids) = render("40", "3", "small");
    let (big, big_ids) = render("120", "1", "big");
    assert_eq!(small.dimensions(), (40, 40));
    // Each pixel: the mean coverage of its 3 x 3 rays, the label most hit.
    let (mut between, mut checked) = (0, 0);
    for y in 0..40u32 {
        for x in 0..40u32 {
            let rays: Vec<(u32, u32)> = (0..9).map(|k| (3 * x + k % 3, 3 * y + k / 3)).collect();
            let alpha: u32 = rays.iter().map(|&(u, v)| big.get_pixel(u, v).0[3] as u32).sum();
            assert_eq!(small.get_pixel(x, y).0[3] as u32, (alpha + 4) / 9, "coverage at {x} {y}");
            let hits = rays.iter().filter(|&&(u, v)| big_ids[(v * 120 + u) as usize] == 1).count();
            assert_eq!(small_ids[(y * 40 + x) as usize] == 1, hits >= 5, "label at {x} {y}: {hits} of 9 rays hit");
            between += (alpha > 0 && alpha < 9 * 255) as usize;
            checked += 1;
        }
    }
    // The silhouette is anti-aliased: pixels part covered, as one ray a
    // pixel never gives on opaque objects.
    assert!(between > 30, "{between} of {checked} pixels part covered");
    assert!(big.pixels().all(|p| p.0[3] == 0 || p.0[3] == 255));
    // Past the largest render: one line, before anything is written.
    let out = dir.path().join("x.png");
    let out = out.to_str().unwrap();
    let (code, _, err) = surfcast(&["render", &ball, "--size", "5000", "--supersample", "4", "-o", out]);
    assert_ne!(code, 0);
    assert!(err.trim().lines().count() == 1, "{err}");
    assert!(err.contains("--supersample 4") && err.contains("20000 x 20000"), "{err}");
    // Checked before the volume is read: a file that is not there is not
    // looked for.
    for command in ["render", "turntable"] {
        let gif = dir.path().join("x.gif").display().to_string();
        let output = if command == "render" { out } else { &gif };
        let (code, _, err) =
            surfcast(&[command, "no-such.nii.gz", "--size", "5000", "--supersample", "4", "-o", output]);
        assert_ne!(code, 0);
        assert!(err.contains("20000 x 20000") && !err.contains("no-such"), "{command}: {err}");
    }
    let (code, _, _) = surfcast(&["render", &ball, "--supersample", "5", "-o", out]);
    assert_ne!(code, 0);
    assert!(!Path::new(out).exists());
}

/// Copies the render shader's files into `dir`, `edit` applied to each
/// (name, text).
fn shader_copy(dir: &Path, edit: impl Fn(&str, String) -> String) {
    std::fs::create_dir_all(dir).unwrap();
    for part in surfcast::gpu::shader::SHADER_PARTS {
        let from = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/render").join(format!("{part}.wgsl"));
        let text = std::fs::read_to_string(from).unwrap();
        std::fs::write(dir.join(format!("{part}.wgsl")), edit(part, text)).unwrap();
    }
}

#[test]
fn bench_times_a_shader_folder_beside_the_built_in_one_and_compares_their_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = write_phantoms(dir.path());
    let same = dir.path().join("same");
    shader_copy(&same, |_, text| text);
    // Every hit lit as if by ambient light alone.
    let dim = dir.path().join("dim");
    shader_copy(&dim, |part, text| {
        if part != "shade" {
            return text;
        }
        let lit = "let light = phong(cos_theta, hit.t * u.depth.x);";
        assert!(text.contains(lit), "shade.wgsl computes its light in one line");
        text.replace(lit, "let light = 0.1 + 0.0 * phong(cos_theta, hit.t * u.depth.x);")
    });
    let bench = |folder: &Path| {
        let (code, json, err) = surfcast(&[
            "bench",
            &labels,
            "--size",
            "32",
            "--frames",
            "2",
            "--cpu-frames",
            "1",
            "--against-shader",
            folder.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        for mode in ["voxel", "smooth"] {
            assert!(v[format!("{mode}_against_ms")].as_f64().unwrap() > 0.0, "{json}");
            assert!(v[format!("{mode}_against_over_built_in_by_view")].as_f64().unwrap() > 0.0, "{json}");
            assert!(err.contains(&format!("{mode} --against-shader, in turn")), "{err}");
        }
        (v["voxel_against_pixels_differ"].as_u64().unwrap(), v["smooth_against_pixels_differ"].as_u64().unwrap())
    };
    assert_eq!(bench(&same), (0, 0), "the same shader draws the same pictures");
    let (voxel, smooth) = bench(&dim);
    // The two cubes cover a good part of the 32 x 32 picture.
    assert!(voxel > 100 && smooth > 100, "the dimmed shader's pictures differ: {voxel}, {smooth}");

    // A folder without the shader's files, or with a part that does not
    // compile, is refused before anything is timed.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert_clean_error(
        &["bench", &labels, "--against-shader", empty.to_str().unwrap()],
        &["uniforms.wgsl", "cannot read this part of the shader"],
    );
    let broken = dir.path().join("broken");
    shader_copy(&broken, |part, text| if part == "main" { text + "fn broken( {\n" } else { text });
    let (code, _, err) = surfcast(&["bench", &labels, "--against-shader", broken.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(!err.contains("panicked"), "{err}");
    let first = err.lines().next().unwrap_or_default();
    assert!(first.contains("compiling the shader in") && first.contains("broken"), "{err}");
    assert!(!err.contains("GPU frame"), "nothing was timed: {err}");
}
