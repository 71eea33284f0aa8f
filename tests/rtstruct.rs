//! DICOM RT structure sets against the same label maps in NIfTI: the files
//! of tests/data/dicom-rtstruct, written by pydicom (its make.py) on two
//! small CT series, one axial and one coronal, with twins rasterised there
//! by numpy, independently of the reader.

mod common;
use common::{err_of, patched, render_ids, surfcast};

use std::path::{Path, PathBuf};
use surfcast::io::dicom::{read_structure_set_bytes, GridPlane};
use surfcast::io::{read_volume, read_volume_bytes, Format};
use surfcast::volume::{ReadLimits, Samples, Volume};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dicom-rtstruct").join(name)
}

/// What make.py says of a fixture: `key value` lines.
fn expected(case: &str, key: &str) -> Vec<u64> {
    let text = std::fs::read_to_string(data(case).join("expected.txt")).unwrap();
    text.lines()
        .filter_map(|l| l.strip_prefix(key).map(|rest| rest.split_whitespace().map(|w| w.parse().unwrap()).collect()))
        .next()
        .unwrap_or_else(|| panic!("{case}/expected.txt has no {key}"))
}

fn labels(v: &Volume) -> Vec<u8> {
    match &v.samples {
        Samples::U8(s) => s.clone(),
        other => panic!("a structure set of labels under 256 reads as bytes, not {}", other.type_name()),
    }
}

/// The axial fixture's CT grid, as make.py lays it out.
fn axial_grid() -> Vec<GridPlane> {
    GridPlane::axial_stack((40, 36, 24), [0.8, 0.9], 1.5, [-17.3, -13.9, -20.0])
}

/// Each structure set reads as its twin: the CT's grid (its dims and voxel
/// size, reoriented to LPS+ as the CT is), each structure's voxels, the
/// smaller structure over the larger where they overlap, the names and
/// colours; the warnings count what overlaps and what is passed over. The
/// ball's voxels make the sphere's volume, and the ring has its hole.
#[test]
fn a_structure_set_reads_as_its_nifti_twin_with_names_and_colours() {
    let limits = ReadLimits::default();
    for case in ["axial", "coronal"] {
        let twin = read_volume(&data(case).join("labels.nii.gz"), &limits).unwrap();
        let ct = read_volume(&data(case).join("ct000.dcm"), &limits).unwrap();
        let rs = read_volume(&data(case).join("rs.dcm"), &limits).unwrap();
        assert_eq!(rs.dims, ct.dims, "{case}: on the CT's grid");
        assert_eq!(rs.spacing, ct.spacing, "{case}");
        assert_eq!(rs.dims, twin.dims, "{case}");
        assert_eq!(rs.spacing, twin.spacing, "{case}");
        let (got, want) = (labels(&rs), labels(&twin));
        let differ = got.iter().zip(&want).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{case}: {differ} voxels differ from the twin");
        let warnings = rs.meta.warnings.join("\n");
        let overlaps = expected(case, "overlaps")[0];
        assert!(warnings.contains(&format!("structures overlap in {overlaps} voxels; the smaller")), "{warnings}");
        let polygons = expected(case, "polygons")[0];
        let source = rs.meta.source.clone().unwrap();
        assert!(source.contains("RT structure set") && source.contains(&format!("{polygons} polygons")), "{source}");
        let table = &rs.meta.label_table;
        let body = table.iter().find(|e| e.label == 1).unwrap();
        assert_eq!((body.name.as_deref(), body.color), (Some("BODY"), Some([255, 200, 160])));
        assert_eq!(table.iter().find(|e| e.label == 2).unwrap().name.as_deref(), Some("Ball"));
        assert!(rs.meta.label_map);
        // A ball of 8 mm (axial) or 5.5 mm (coronal): its voxels hold the
        // sphere's volume, within 3 %.
        let radius: f64 = if case == "axial" { 8.0 } else { 5.5 };
        let voxel = rs.spacing.iter().map(|&s| s as f64).product::<f64>();
        let ball = got.iter().filter(|&&l| l == 2).count() as f64 * voxel;
        let sphere = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        assert!((ball / sphere - 1.0).abs() < 0.03, "{case}: the ball holds {ball:.0} mm3, the sphere {sphere:.0}");
    }
    let rs = read_volume(&data("axial/rs.dcm"), &limits).unwrap();
    let warnings = rs.meta.warnings.join("\n");
    assert!(warnings.contains("1 point or open contour (enclosing nothing)"), "{warnings}");
    assert!(warnings.contains("1 polygon off the series' slices"), "{warnings}");
    assert!(warnings.contains("no voxel drawn of Empty (9)"), "{warnings}");
    let ring = rs.meta.label_table.iter().find(|e| e.label == 7).unwrap();
    assert_eq!((ring.name.as_deref(), ring.color), (Some("Ring"), Some([90, 140, 230])));
    // The ring (an outer and an inner polygon a slice) is an annulus: at its
    // centre, on its slices, the body shows. Its centre is 7.3 mm to the
    // right of the slice's centre and 3.1 mm behind it (make.py), in LPS+
    // voxels from the right, anterior, inferior corner.
    let got = labels(&rs);
    let (nx, ny) = (rs.dims.nx, rs.dims.ny);
    let at = |x: f64, y: f64, k: usize| {
        let i = (x / rs.spacing[0] as f64).round() as usize;
        let j = (y / rs.spacing[1] as f64).round() as usize;
        got[i + nx * (j + ny * k)]
    };
    let (cx, cy) = (19.5 * 0.9 - 7.3, 17.5 * 0.8 + 3.1);
    for k in 3..10 {
        assert_eq!(at(cx, cy, k), 1, "the ring's hole on slice {k}");
        assert_eq!(at(cx + 4.2, cy, k), 7, "the ring itself on slice {k}");
    }
    // The bytes, on the same grid given, read as the file does.
    let bytes = std::fs::read(data("axial/rs.dcm")).unwrap();
    let v = read_structure_set_bytes(&bytes, axial_grid(), &limits).unwrap();
    assert_eq!(v.samples, rs.samples);
}

/// The series a structure set is drawn on is found in its folder: by its
/// UID, else by its Frame of Reference; without either there, one line
/// says what is missing. The folder given lists the structure set beside
/// the CT (and a dose grid); a CT file given reads the CT.
#[test]
fn a_structure_set_finds_its_series_in_its_folder() {
    let limits = ReadLimits::default();
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("study");
    std::fs::create_dir(&folder).unwrap();
    for e in std::fs::read_dir(data("axial")).unwrap() {
        let p = e.unwrap().path();
        if p.file_name().unwrap().to_string_lossy().starts_with("ct") {
            std::fs::copy(&p, folder.join(p.file_name().unwrap())).unwrap();
        }
    }
    let rs_bytes = std::fs::read(data("axial/rs.dcm")).unwrap();
    std::fs::write(folder.join("rs.dcm"), &rs_bytes).unwrap();
    // A plan beside them (no image): passed over.
    let mut plan = std::fs::read(data("axial/rs.dcm")).unwrap();
    for _ in 0..2 {
        // The file meta's SOP class, then the data set's.
        plan = patched(&plan, b"1.2.840.10008.5.1.4.1.1.481.3", b"1.2.840.10008.5.1.4.1.1.481.5");
    }
    std::fs::write(folder.join("plan.dcm"), &plan).unwrap();
    let rs = read_volume(&folder.join("rs.dcm"), &limits).unwrap();
    let twin = read_volume(&data("axial/labels.nii.gz"), &limits).unwrap();
    assert_eq!(rs.samples, twin.samples);
    let ct = read_volume(&folder.join("ct005.dcm"), &limits).unwrap();
    assert_eq!(ct.dims.nz, 24);
    let e = err_of(read_volume(&folder, &limits));
    assert!(e.contains("holds 2 DICOM series") && e.contains("(an RT structure set, ") && e.contains("rs.dcm)"), "{e}");
    // A dose grid beside them is listed; given, it reads (its doses:
    // tests/dicom_dose.rs), and the other two as before.
    std::fs::copy(data("dose.dcm"), folder.join("dose.dcm")).unwrap();
    let e = err_of(read_volume(&folder, &limits));
    assert!(e.contains("holds 3 DICOM series") && e.contains("(an RT dose grid, ") && e.contains("dose.dcm)"), "{e}");
    assert_eq!(read_volume(&folder.join("ct005.dcm"), &limits).unwrap().dims.nz, 24);
    assert_eq!(read_volume(&folder.join("rs.dcm"), &limits).unwrap().samples, twin.samples);
    let dose = read_volume(&folder.join("dose.dcm"), &limits).unwrap();
    assert_eq!((dose.dims.nx, dose.dims.ny, dose.dims.nz), (14, 12, 10));
    std::fs::remove_file(folder.join("dose.dcm")).unwrap();

    // Another series UID in the structure set: the CT of its Frame of
    // Reference is used.
    let ct_uid = read_volume(&folder.join("ct000.dcm"), &limits).unwrap().meta.source.unwrap();
    let ct_uid = ct_uid.split_whitespace().nth(2).unwrap().to_string();
    let other_uid: String = ct_uid.chars().rev().map(|c| if c == '.' { '.' } else { '7' }).collect();
    let by_frame = patched(&rs_bytes, ct_uid.as_bytes(), other_uid.as_bytes());
    std::fs::write(folder.join("rs.dcm"), &by_frame).unwrap();
    assert_eq!(read_volume(&folder.join("rs.dcm"), &limits).unwrap().samples, twin.samples);
    // Neither there: one line.
    let ct0 = std::fs::read(folder.join("ct000.dcm")).unwrap();
    let frame = ct0.windows(4).position(|w| w == [0x20, 0, 0x52, 0]).unwrap();
    let len = u16::from_le_bytes([ct0[frame + 6], ct0[frame + 7]]) as usize;
    let frame_uid = String::from_utf8_lossy(&ct0[frame + 8..frame + 8 + len]).trim_matches('\0').to_string();
    let other_frame: String = frame_uid.chars().map(|c| if c == '.' { '.' } else { '3' }).collect();
    std::fs::write(folder.join("rs.dcm"), patched(&by_frame, frame_uid.as_bytes(), other_frame.as_bytes())).unwrap();
    let e = err_of(read_volume(&folder.join("rs.dcm"), &limits));
    assert!(e.contains("rs.dcm") && e.contains(&format!("references series {other_uid}, which is not in")), "{e}");
    // Alone in its folder.
    let alone = tmp.path().join("alone");
    std::fs::create_dir(&alone).unwrap();
    std::fs::write(alone.join("rs.dcm"), &rs_bytes).unwrap();
    let e = err_of(read_volume(&alone.join("rs.dcm"), &limits));
    assert!(e.contains("which is not in"), "{e}");
    let e = err_of(read_volume(&alone, &limits));
    assert!(e.contains("an RT structure set is drawn on the grid of the series it references"), "{e}");
}

/// `render` draws a structure set as it draws the twin, a structure hidden
/// by its name; `info` names the structures.
#[test]
fn render_draws_a_structure_set_as_its_twin() {
    let tmp = tempfile::tempdir().unwrap();
    let rs = data("axial/rs.dcm").display().to_string();
    let twin = data("axial/labels.nii.gz").display().to_string();
    let a = render_ids(&rs, &["--hide", "BODY", "--tilt", "30"], tmp.path(), "rs");
    let b = render_ids(&twin, &["--hide", "1", "--tilt", "30"], tmp.path(), "twin");
    assert!(a == b, "the structure set and its twin draw different objects");
    for label in [2u16, 7] {
        assert!(a.pixels().any(|p| p[0] == label), "structure {label} is drawn");
    }
    assert!(!a.pixels().any(|p| p[0] == 1), "BODY is hidden by its name");
    let (code, stdout, err) = surfcast(&["info", &rs]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("RT structure set") && stdout.contains("Ball") && stdout.contains("Ring"), "{stdout}");
    assert!(err.contains("rs.dcm") && err.contains("structures overlap in"), "{err}");
}

/// ROI Numbers that are no labels (70000 here) are renumbered in order,
/// with a warning; what encloses nothing or lies off the slices is said.
#[test]
fn structures_numbered_past_the_labels_are_renumbered() {
    let seed = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/rtstruct/odd.dcm");
    let v = read_structure_set_bytes(&std::fs::read(seed).unwrap(), axial_grid(), &ReadLimits::default()).unwrap();
    let names: Vec<(u32, Option<&str>)> = v.meta.label_table.iter().map(|e| (e.label, e.name.as_deref())).collect();
    assert_eq!(names, [(1, Some("C")), (2, Some("D"))]);
    let got = labels(&v);
    assert!(got.iter().all(|&l| l == 0 || l == 2) && got.contains(&2), "D's triangle alone is drawn");
    let warnings = v.meta.warnings.join("\n");
    for w in [
        "the structures are labelled 1..N in their order",
        "2 point or open contours",
        "1 polygon off the series' slices",
        "no voxel drawn of C (1)",
    ] {
        assert!(warnings.contains(w), "{w}: {warnings}");
    }
}

/// A damaged structure set is one error naming what is wrong, never a
/// panic: cut anywhere, a contour of a structure not described, bytes
/// given without their series; the memory limit holds.
#[test]
fn damaged_structure_sets_are_named_errors() {
    let limits = ReadLimits::default();
    let rs = std::fs::read(data("axial/rs.dcm")).unwrap();
    for cut in (0..rs.len()).step_by(97) {
        let _ = read_structure_set_bytes(&rs[..cut], axial_grid(), &limits);
    }
    let e = err_of(read_volume_bytes(&rs, Format::Dicom, &limits));
    assert!(e.contains("give its file in that series' folder"), "{e}");
    // (3006,0084) IS "7 " -> "8 ": the Ring's contours' Referenced ROI
    // Number (explicit VR: tag, "IS", length 2).
    let e = err_of(read_structure_set_bytes(
        &patched(
            &rs,
            &[0x06, 0x30, 0x84, 0, b'I', b'S', 2, 0, b'7', b' '],
            &[0x06, 0x30, 0x84, 0, b'I', b'S', 2, 0, b'8', b' '],
        ),
        axial_grid(),
        &limits,
    ));
    assert!(e.contains("references ROI Number 8, which the Structure Set ROI Sequence does not describe"), "{e}");
    let e = err_of(read_structure_set_bytes(&rs, axial_grid(), &ReadLimits { max_voxel_bytes: 1000 }));
    assert!(e.contains("MiB") || e.contains("memory limit"), "{e}");
    let e = err_of(read_structure_set_bytes(&rs, Vec::new(), &limits));
    assert!(e.contains("no slice"), "{e}");
    // A file on disk names itself.
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("cut.dcm");
    std::fs::write(&file, &rs[..rs.len() - 40]).unwrap();
    let e = err_of(read_volume(&file, &limits));
    assert!(e.contains("cut.dcm"), "{e}");
}
