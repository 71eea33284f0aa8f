//! DICOM RT dose grids against the same doses in NIfTI: the files of
//! tests/data/dicom-dose, written by pydicom (its make.py) with twins whose
//! doses and placement numpy computed there, independently of the reader.

mod common;
use common::{err_of, patched, surfcast};

use std::path::{Path, PathBuf};
use surfcast::io::{read_volume, read_volume_bytes, Format};
use surfcast::scene::{load_input, InputOptions, Isodose};
use surfcast::volume::{ReadLimits, Samples, Volume};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dicom-dose").join(name)
}

/// What make.py says of a twin: its voxels at 30 Gy or over, and its
/// largest dose.
fn expected(twin: &str) -> (usize, f64) {
    let text = std::fs::read_to_string(data("expected.txt")).unwrap();
    let line = text.lines().find(|l| l.starts_with(&format!("{twin} "))).expect("a line of the twin");
    let w: Vec<&str> = line.split_whitespace().collect();
    (w[1].parse().unwrap(), w[2].parse().unwrap())
}

fn doses(v: &Volume) -> &[f32] {
    match &v.samples {
        Samples::F32(s) => s,
        other => panic!("doses read as float32, not {}", other.type_name()),
    }
}

/// Each grid reads as its twin, voxel for voxel: the planes in order along
/// their normal (relative offsets up or down, or the planes' z), the pixels
/// times Dose Grid Scaling, 16 or 32 bits, the bits past Bits Stored
/// dropped (sign-extended where signed), axial or coronal, reoriented to
/// LPS+ as the twin is. The 30 Gy isodose encloses the sphere's volume.
#[test]
fn a_dose_grid_reads_as_its_nifti_twin() {
    let limits = ReadLimits::default();
    for (file, twin, planes) in [
        ("ball.dcm", "ball.nii.gz", "20 planes 3.000 mm apart"),
        ("ball16.dcm", "ball16.nii.gz", "20 planes 3.000 mm apart"),
        ("absolute.dcm", "ball.nii.gz", "20 planes 3.000 mm apart"),
        ("coronal.dcm", "coronal.nii.gz", "16 planes 2.500 mm apart"),
        ("error.dcm", "error.nii.gz", "12 planes 2.000 mm apart"),
    ] {
        let v = read_volume(&data(file), &limits).unwrap();
        let t = read_volume(&data(twin), &limits).unwrap();
        assert_eq!((v.dims, v.spacing), (t.dims, t.spacing), "{file}");
        let (got, want) = (doses(&v), doses(&t));
        let differ = got.iter().zip(want).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{file}: {differ} voxels differ from {twin}");
        let (at_30, most) = expected(twin);
        assert_eq!(got.iter().filter(|&&d| d >= 30.0).count(), at_30, "{file}");
        let largest = got.iter().fold(f32::MIN, |m, &d| m.max(d));
        assert!((largest as f64 - most).abs() < 1e-5, "{file}: largest dose {largest}, make.py's {most}");
        let source = v.meta.source.clone().unwrap_or_default();
        let kind = if file == "error.dcm" { "dose difference" } else { "physical dose" };
        let said = format!("DICOM RT dose grid \"Plan 1\", {kind} of the plan, in Gy, {planes}");
        assert_eq!(source, said, "{file}");
    }
    // 60 - 1.5 r Gy: 30 Gy or over within 20 mm, in voxels of 2.5 x 2 x 3 mm.
    let (at_30, _) = expected("ball.nii.gz");
    let sphere = 4.0 / 3.0 * std::f64::consts::PI * 20f64.powi(3) / (2.5 * 2.0 * 3.0);
    assert!((at_30 as f64 / sphere - 1.0).abs() < 0.03, "{at_30} voxels against the sphere's {sphere:.0}");
    // The signed grid has negative doses, which a reader not extending the
    // sign of its 14 bits (or keeping the 2 set past them) would not give.
    let e = read_volume(&data("error.dcm"), &limits).unwrap();
    assert!(doses(&e).iter().any(|&d| d < -4.9) && doses(&e).iter().any(|&d| d > 4.9));
    // The bytes read as the file does.
    let bytes = std::fs::read(data("ball.dcm")).unwrap();
    let v = read_volume_bytes(&bytes, Format::Dicom, &limits).unwrap();
    assert_eq!(v.samples, read_volume(&data("ball.nii.gz"), &limits).unwrap().samples);
}

/// Thresholds in Gy draw isodose surfaces, named by their doses: `info
/// --threshold` counts the voxels at each dose, and `render` draws the
/// same pictures (ids and shades, in both surface modes) as from the twin,
/// with its labels faded and hidden by those names.
#[test]
fn thresholds_in_gy_draw_the_isodose_surfaces_of_the_twin() {
    let ball = data("ball.dcm").display().to_string();
    let (code, out, err) = surfcast(&["info", &ball, "--threshold", "30,50"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("read as:     DICOM RT dose grid \"Plan 1\", physical dose of the plan, in Gy"), "{out}");
    let at_30 = expected("ball.nii.gz").0;
    let twin = read_volume(&data("ball.nii.gz"), &ReadLimits::default()).unwrap();
    let at_50 = doses(&twin).iter().filter(|&&d| d >= 50.0).count();
    assert!(at_50 > 0 && at_50 < at_30);
    assert!(out.contains(&format!("30 to below 50 Gy  {} voxels", at_30 - at_50)), "{out}");
    assert!(out.contains(&format!("50 Gy and over  {at_50} voxels")), "{out}");
    assert!(out.contains("value range: 0 .. 57.87") && out.contains(" Gy\n"), "{out}");
    // Without thresholds: what to give.
    let (code, _, err) = surfcast(&["render", &ball, "-o", "/dev/null"]);
    assert_eq!(code, 1);
    assert!(err.contains("values are in Gy (0 to 57.9), not labels") && err.contains("--threshold 28.9,55.0"), "{err}");
    let tmp = tempfile::tempdir().unwrap();
    let twin_path = data("ball.nii.gz").display().to_string();
    // The 30 Gy surface faded over the 50 Gy one; then the 50 Gy alone,
    // the 30 Gy hidden by its name (the twin, without a unit, has none).
    for surface in ["smooth", "voxel"] {
        for (case, shown, dose_args, twin_args) in [
            ("faded", 1, ["--opacity", "30 Gy=0.4"], ["--opacity", "1=0.4"]),
            ("inner", 2, ["--hide", "30 Gy"], ["--hide", "1"]),
        ] {
            let args = ["--threshold", "30,50", "--surface", surface, "--view", "anterior"];
            let name = format!("{case}-{surface}");
            let with = |more: [&'static str; 2]| [&args[..], &more[..]].concat();
            let ids = common::render_ids(&ball, &with(dose_args), tmp.path(), &format!("dose-{name}"));
            let twin_ids = common::render_ids(&twin_path, &with(twin_args), tmp.path(), &format!("twin-{name}"));
            assert_eq!(ids, twin_ids, "{name}: ids");
            assert!(ids.pixels().any(|p| p.0[0] == shown), "{name}: isodose {shown} drawn");
            let png = |of: &str| image::open(tmp.path().join(format!("{of}-{name}.png"))).unwrap().to_rgb8();
            assert_eq!(png("dose"), png("twin"), "{name}: shades");
        }
    }
}

/// `info` says where a file places its first voxel, and in which Frame of
/// Reference, as make.py placed the grids: what `--dose` goes by.
#[test]
fn info_gives_where_the_grids_lie_in_the_patient() {
    let origin = |path: PathBuf| {
        let (code, out, err) = surfcast(&["info", &path.display().to_string()]);
        assert_eq!(code, 0, "{err}");
        out.lines().find(|l| l.starts_with("origin:")).map(String::from)
    };
    let line = |o: &str| Some(format!("origin:      ({o}) mm LPS, the first voxel's centre"));
    // The place, without the Frame of Reference.
    let place = |path: PathBuf| origin(path).map(|l| l.split(", frame of reference").next().unwrap().to_string());
    // Axial from (-35, -28, -20); the same grid stored top down; coronal
    // from (-24, -20, 30), its columns going down 19 rows of 2 mm, its
    // planes along +y.
    assert_eq!(place(data("ball.dcm")), line("-35.00, -28.00, -20.00"));
    assert_eq!(place(data("ball16.dcm")), line("-35.00, -28.00, -20.00"));
    assert_eq!(place(data("coronal.dcm")), line("-24.00, -20.00, -8.00"));
    // The NIfTI twin, placed by its sform, names no Frame of Reference.
    assert_eq!(origin(data("ball.nii.gz")), place(data("ball.dcm")));
    // The plan's dose grid and its CT name one Frame of Reference.
    let (ct, rd) = (origin(data("study/ct00.dcm")).unwrap(), origin(data("study/RD.dcm")).unwrap());
    assert!(ct.starts_with("origin:      (-26.00, -25.00, -10.00) mm LPS"), "{ct}");
    let frame = |l: &str| l.split(", frame of reference ").nth(1).map(String::from);
    assert!(frame(&ct).is_some() && frame(&ct) == frame(&rd), "{ct}\n{rd}");
    // A file that places nothing says nothing.
    let tmp = tempfile::tempdir().unwrap();
    let scn = tmp.path().join("plain.scn");
    let vol = Volume::new(surfcast::volume::Dims::new(2, 2, 2), [1.0; 3], Samples::U8(vec![0, 1, 0, 1, 0, 1, 0, 1]));
    surfcast::io::scn::write(std::fs::File::create(&scn).unwrap(), &vol).unwrap();
    assert_eq!(origin(scn), None);
}

/// A dose grid beside its CT is listed by the folder given, read when its
/// file is given (the CT too, by one of its files), and read from a folder
/// that holds it alone.
#[test]
fn a_dose_grid_in_its_study_folder() {
    let limits = ReadLimits::default();
    let study = data("study");
    let e = err_of(read_volume(&study, &limits));
    assert!(e.contains("holds 2 DICOM series") && e.contains("(an RT dose grid, ") && e.contains("RD.dcm)"), "{e}");
    assert!(e.contains("(20 slices, e.g. "), "{e}");
    let twin = read_volume(&data("ball.nii.gz"), &limits).unwrap();
    assert_eq!(read_volume(&study.join("RD.dcm"), &limits).unwrap().samples, twin.samples);
    assert_eq!(read_volume(&study.join("ct02.dcm"), &limits).unwrap().dims.nz, 20);
    let tmp = tempfile::tempdir().unwrap();
    std::fs::copy(study.join("RD.dcm"), tmp.path().join("RD.dcm")).unwrap();
    assert_eq!(read_volume(tmp.path(), &limits).unwrap().samples, twin.samples);
}

/// Damaged and unusable grids: one line each, naming what is wrong; cut
/// anywhere, never a panic.
#[test]
fn damaged_dose_grids_say_what_is_wrong() {
    let limits = ReadLimits::default();
    let e = err_of(read_volume(&data("uneven.dcm"), &limits));
    assert!(e.contains("uneven.dcm") && e.contains("unevenly spaced") && e.contains("between frames 7 and 8"), "{e}");
    let e = err_of(read_volume(&data("no_scaling.dcm"), &limits));
    assert!(e.contains("no_scaling.dcm") && e.contains("no Dose Grid Scaling"), "{e}");
    let small = ReadLimits { max_voxel_bytes: 40_000 };
    let e = err_of(read_volume(&data("ball.dcm"), &small));
    assert!(e.contains("30 x 26 x 20 voxels") && e.contains("memory limit"), "{e}");
    let bytes = std::fs::read(data("ball.dcm")).unwrap();
    // An offset short; a scaling of 0; 8 bits a pixel.
    let short = patched(&bytes, b"0\\3\\6\\9", b"0\\3  \\9");
    let e = err_of(read_volume_bytes(&short, Format::Dicom, &limits));
    assert!(e.contains("Grid Frame Offset Vector gives 19 offsets for 20 frames"), "{e}");
    let e = err_of(read_volume_bytes(&patched(&bytes, b"2.5E-05", b"0.0E-05"), Format::Dicom, &limits));
    assert!(e.contains("bad Dose Grid Scaling: 0"), "{e}");
    // Bits Allocated (0028,0100), US: its value follows the tag, VR and
    // length.
    let mut eight = bytes.clone();
    let at = bytes.windows(6).position(|w| w == [0x28, 0, 0, 1, b'U', b'S']).expect("Bits Allocated");
    eight[at + 8] = 8;
    let e = err_of(read_volume_bytes(&eight, Format::Dicom, &limits));
    assert!(e.contains("8 bits allocated") && e.contains("16 or 32"), "{e}");
    for cut in (0..bytes.len()).step_by(997).chain([bytes.len() - 1]) {
        let r = read_volume_bytes(&bytes[..cut], Format::Dicom, &limits);
        assert!(r.is_err(), "cut at {cut} of {}", bytes.len());
    }
}

/// The study's planning CT, as make.py writes it: voxel (x, y, z)'s centre
/// in LPS mm.
fn planning_ct_point(v: [usize; 3]) -> [f64; 3] {
    [-26.0 + 1.5 * v[0] as f64, -25.0 + 1.5 * v[1] as f64, -10.0 + 2.0 * v[2] as f64]
}

/// `--dose RD.dcm --isodose 30,45` on the thresholded planning CT adds the
/// isodoses as labels 3 and 4, named and coloured by dose, placed by where
/// the grids lie: each voxel's label is the one the dose's formula (60 -
/// 1.5 r Gy) gives it, within half a millimetre of the isodose spheres (r
/// = 20 and 10 mm), over the body (larger) and under the bone rod
/// (smaller, so drawn whole through them).
#[test]
fn isodoses_of_a_dose_grid_are_added_to_the_labels_of_its_ct() {
    let study = data("study");
    let opts = |levels: Vec<f64>| InputOptions {
        input: study.join("ct00.dcm"),
        threshold: Some(vec![-500.0, 500.0]),
        isodose: Some(Isodose { dose: study.join("RD.dcm"), levels }),
        ..Default::default()
    };
    let plain = load_input(&InputOptions { isodose: None, ..opts(vec![30.0]) }).unwrap();
    let with = load_input(&opts(vec![30.0, 45.0])).unwrap();
    let d = with.labels.dims;
    assert_eq!((d.nx, d.ny, d.nz), (40, 32, 20));
    let names: Vec<&str> = with.objects.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(&names[3..], ["30 Gy", "45 Gy"]);
    let (low, high) = (with.objects.objects[3].color, with.objects.objects[4].color);
    assert!(low[2] > low[0] && high[0] > high[2], "low doses blue, high red: {low:?} {high:?}");
    let (mut checked, mut rod) = (0, 0);
    for z in 0..d.nz {
        for y in 0..d.ny {
            for x in 0..d.nx {
                let p = planning_ct_point([x, y, z]);
                let r = ((p[0] - 4.0).powi(2) + (p[1] + 3.0).powi(2) + (p[2] - 10.0).powi(2)).sqrt();
                let (was, got) = (plain.labels.get(x, y, z), with.labels.get(x, y, z));
                let want = match r {
                    _ if was == 2 => 2,
                    r if r < 9.5 => 4,
                    r if r > 10.5 && r < 19.5 => 3,
                    r if r > 20.5 => was,
                    _ => continue,
                };
                assert_eq!(got, want, "voxel ({x}, {y}, {z}), r = {r:.2} mm, was {was}");
                checked += 1;
                rod += (was == 2 && r < 9.5) as usize;
            }
        }
    }
    assert!(checked > 20_000 && rod > 20, "{checked} voxels checked, {rod} of the rod inside 45 Gy");
    // Drawn: the 30 Gy shell hidden by name shows the 45 Gy one and the
    // rod; the command line names both options.
    let ct = study.join("ct00.dcm").display().to_string();
    let rd = study.join("RD.dcm").display().to_string();
    let tmp = tempfile::tempdir().unwrap();
    let args =
        ["--threshold", "-500,500", "--dose", &rd, "--isodose", "30,45", "--hide", "1,30 Gy", "--view", "anterior"];
    let ids = common::render_ids(&ct, &args, tmp.path(), "isodose");
    // The isodoses do not follow the scan: --place scene says so.
    let out = tmp.path().join("placed.png").display().to_string();
    let placed = [&["render", &ct][..], &args, &["--scene", &ct, "--place", "scene", "-o", &out]].concat();
    let (code, _, err) = common::surfcast(&placed);
    assert_ne!(code, 0);
    assert!(err.contains("--place scene does not go with --dose"), "{err}");
    let seen = |l: u16| ids.pixels().filter(|p| p.0[0] == l).count();
    assert!(
        seen(4) > 50 && seen(2) > 10 && seen(3) == 0 && seen(1) == 0,
        "{} {} {} {}",
        seen(1),
        seen(2),
        seen(3),
        seen(4)
    );
    let line = surfcast::cli::render_command_line(
        &opts(vec![30.0, 45.0]),
        &Default::default(),
        (&Default::default(), 1),
        &[],
        "o.png",
    );
    assert!(line.contains(&format!(" --dose {rd} --isodose 30,45")), "{line}");
    // The same label map as NIfTI, placed by its sform (as dcm2niix writes
    // a CT and TotalSegmentator its segmentations): the same isodoses.
    let ras = [[-1.5, 0.0, 0.0, 26.0], [0.0, -1.5, 0.0, 25.0], [0.0, 0.0, 2.0, -10.0]];
    let bytes: Vec<u8> = plain.labels.to_vec().iter().map(|&l| l as u8).collect();
    let nifti = surfcast::io::nifti::write_bytes([d.nx, d.ny, d.nz], ras, 2, &bytes);
    let nifti_path = tmp.path().join("labels.nii");
    std::fs::write(&nifti_path, nifti).unwrap();
    let from_nifti =
        load_input(&InputOptions { input: nifti_path, threshold: None, ..opts(vec![30.0, 45.0]) }).unwrap();
    assert_eq!(from_nifti.labels.to_vec(), with.labels.to_vec(), "a NIfTI label map in the CT's place");
    // A part of it as NRRD, placed by its space origin (as 3D Slicer writes
    // a segmentation, cropped to its extent), as MetaImage by its Offset
    // and as MGH by its centre: the same part.
    let (lo, n) = ([5, 4, 2], [30usize, 26, 16]);
    let spacing = [1.5, 1.5, 2.0];
    let first = [0, 1, 2].map(|a| [-26.0, -25.0, -10.0][a] + spacing[a] * lo[a] as f64);
    let mut voxels = Vec::new();
    for z in 0..n[2] {
        for y in 0..n[1] {
            voxels.extend((0..n[0]).map(|x| plain.labels.get(x + lo[0], y + lo[1], z + lo[2]) as u8));
        }
    }
    let nrrd = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nspace: left-posterior-superior\nsizes: {} {} {}\n\
         space directions: (1.5,0,0) (0,1.5,0) (0,0,2)\nkinds: domain domain domain\nencoding: raw\n\
         space origin: ({},{},{})\n\n",
        n[0], n[1], n[2], first[0], first[1], first[2]
    );
    let mha = format!(
        "ObjectType = Image\nNDims = 3\nTransformMatrix = 1 0 0 0 1 0 0 0 1\nOffset = {} {} {}\n\
         ElementSpacing = 1.5 1.5 2\nDimSize = {} {} {}\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
        first[0], first[1], first[2], n[0], n[1], n[2]
    );
    // MGH: the LPS+ axes in RAS (-x, -y, z), and c_ras the RAS position of
    // voxel n / 2.
    let mut mgh = Vec::new();
    for v in [1, n[0] as i32, n[1] as i32, n[2] as i32, 1, 0, 0] {
        mgh.extend(v.to_be_bytes());
    }
    mgh.extend(1i16.to_be_bytes());
    let mdc = [-1.0f32, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0];
    let centre = [0, 1, 2].map(|a| first[a] + spacing[a] * (n[a] / 2) as f64);
    let c_ras = [-centre[0], -centre[1], centre[2]];
    for v in spacing.iter().chain(&mdc.map(f64::from)).chain(&c_ras) {
        mgh.extend((*v as f32).to_be_bytes());
    }
    mgh.resize(284, 0);
    for (name, header) in [("part.nrrd", nrrd.into_bytes()), ("part.mha", mha.into_bytes()), ("part.mgh", mgh)] {
        let path = tmp.path().join(name);
        std::fs::write(&path, [header, voxels.clone()].concat()).unwrap();
        let part = load_input(&InputOptions { input: path, threshold: None, ..opts(vec![30.0, 45.0]) }).unwrap();
        let mut differ = 0;
        for z in 0..n[2] {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    differ += (part.labels.get(x, y, z) != with.labels.get(x + lo[0], y + lo[1], z + lo[2])) as usize;
                }
            }
        }
        assert_eq!(differ, 0, "a part of the label map as {name}, placed in the patient");
    }
    // And the dose as NIfTI (the dose grid's twin, placed by its sform, in
    // no unit): the same isodoses, named by their levels alone.
    let twin_dose = Some(Isodose { dose: data("ball.nii.gz"), levels: vec![30.0, 45.0] });
    let by_twin = load_input(&InputOptions { isodose: twin_dose, ..opts(vec![]) }).unwrap();
    assert_eq!(by_twin.labels.to_vec(), with.labels.to_vec(), "the dose grid's NIfTI twin");
    assert_eq!(by_twin.objects.objects[3].name, "30");
    // On a structure set (its largest label drawn is 7; Empty, 9, has no
    // voxel): after it, as label 8.
    let rtstruct = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dicom-rtstruct");
    let on_rs = load_input(&InputOptions {
        input: rtstruct.join("axial/rs.dcm"),
        isodose: Some(Isodose { dose: rtstruct.join("dose.dcm"), levels: vec![30.0] }),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(on_rs.objects.objects.len(), 9);
    assert_eq!(on_rs.objects.objects[8].name, "30 Gy");
    assert!(on_rs.objects.objects[8].voxels > 100, "{}", on_rs.objects.objects[8].voxels);
}

/// What --dose refuses, one line each: a label map or a dose grid whose
/// files do not place them, a dose grid of another Frame of Reference, a
/// level no voxel reaches, one option alone.
#[test]
fn isodoses_need_both_grids_placed() {
    let study = data("study");
    let ct = study.join("ct00.dcm").display().to_string();
    let rd = study.join("RD.dcm").display().to_string();
    // The dose grid's Frame of Reference UID (0020,0052), its last digit
    // changed.
    let mut other = std::fs::read(&rd).unwrap();
    let at = other.windows(6).position(|w| w == [0x20, 0, 0x52, 0, b'U', b'I']).expect("a Frame of Reference");
    let len = u16::from_le_bytes([other[at + 6], other[at + 7]]) as usize;
    let last = (at + 8..at + 8 + len).rev().find(|&i| other[i].is_ascii_digit()).unwrap();
    other[last] = if other[last] == b'1' { b'2' } else { b'1' };
    let tmp = tempfile::tempdir().unwrap();
    let other_rd = tmp.path().join("RD.dcm");
    std::fs::write(&other_rd, &other).unwrap();
    let other_rd = other_rd.display().to_string();
    // An IFT .scn file says nothing of where it lies.
    let labels = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/headsq_ct.scn").display().to_string();
    for (args, said) in [
        (
            vec![labels.as_str(), "--threshold", "30", "--dose", &rd, "--isodose", "30"],
            "--dose needs a label map whose file places it",
        ),
        (
            vec![ct.as_str(), "--threshold", "-500", "--dose", &labels, "--isodose", "30"],
            "headsq_ct.scn: its place in the patient is not known",
        ),
        (
            vec![ct.as_str(), "--threshold", "-500", "--dose", &rd, "--isodose", "80"],
            "no voxel of the label map gets 80 Gy or more (its largest dose there is 5",
        ),
        (vec![ct.as_str(), "--threshold", "-500", "--dose", &other_rd, "--isodose", "30"], "is not the label map's ("),
        (vec![ct.as_str(), "--threshold", "-500", "--dose", &rd], "--isodose"),
    ] {
        let mut all = vec!["render", "-o", "/dev/null"];
        all.extend(args.iter().copied());
        let (code, _, err) = surfcast(&all);
        assert_ne!(code, 0, "{all:?}");
        assert!(err.contains(said), "{all:?}: {err}");
    }
}
