//! Two-file NIfTI (`.hdr` + `.img`) and Analyze 7.5 against the same data
//! as single-file NIfTI: the files of tests/data/nifti-pair, written by
//! nibabel (its make.py), and damaged copies of them.

mod common;
use common::{err_of, surfcast};

use std::path::{Path, PathBuf};
use surfcast::io::{read_volume, read_volume_bytes, Format};
use surfcast::volume::{ReadLimits, Volume};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nifti-pair").join(name)
}

fn limits() -> ReadLimits {
    ReadLimits::default()
}

fn read(path: &Path) -> Volume {
    read_volume(path, &limits()).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()))
}

const SIDES: [usize; 3] = [14, 12, 9];

/// make.py's labels at LPS voxel (x, y, z): its RAS voxel (i, j, k) is
/// (13 - x, 11 - y, z). A ball at the patient's left, front and top; a bar
/// along the right side; a plate at the bottom.
fn expected_label(x: usize, y: usize, z: usize) -> f32 {
    let (i, j, k) = (13 - x as i64, 11 - y as i64, z as i64);
    let d2 = ((i - 3) * 2).pow(2) + (j - 8).pow(2) + ((k - 6) * 3).pow(2);
    if (11..).contains(&i) && (2..=9).contains(&j) && (2..=6).contains(&k) {
        2.0
    } else if k == 0 && (2..=11).contains(&i) && j >= 1 {
        3.0
    } else if d2 <= 25 {
        1.0
    } else {
        0.0
    }
}

fn assert_same(got: &Volume, want: &Volume, what: &str) {
    assert_eq!(got.dims, want.dims, "{what}: dims");
    assert_eq!(got.spacing, want.spacing, "{what}: spacing");
    let (g, w) = (got.samples.to_f32(), want.samples.to_f32());
    let differ = g.iter().zip(&w).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 0, "{what}: {differ} voxels differ from the single-file NIfTI");
}

#[test]
fn pairs_and_analyze_files_read_as_their_nifti_twins() {
    let twin = read(&data("labels.nii.gz"));
    // The twin is what make.py says, in LPS order: the ball at high x
    // (the patient's left), low y (anterior), high z.
    assert_eq!([twin.dims.nx, twin.dims.ny, twin.dims.nz], SIDES);
    assert_eq!(twin.spacing, [2.0, 1.0, 3.0]);
    let want: Vec<f32> = (0..SIDES[2])
        .flat_map(|z| (0..SIDES[1]).flat_map(move |y| (0..SIDES[0]).map(move |x| expected_label(x, y, z))))
        .collect();
    assert_eq!(twin.samples.to_f32(), want, "labels.nii.gz against make.py's formula");
    for o in 1..=3 {
        assert!(want.contains(&(o as f32)), "object {o} is in the volume");
    }
    for (file, partner, source) in [
        ("pair1.hdr", "pair1.img", "NIfTI-1 pair"),
        ("pair2.hdr.gz", "pair2.img.gz", "NIfTI-2 pair"),
        ("pair_be.hdr", "pair_be.img", "NIfTI-1 pair"),
        ("analyze.hdr", "analyze.img", "Analyze 7.5 pair, x stored from right to left"),
    ] {
        // Either file of the pair names it.
        for given in [file, partner] {
            let v = read(&data(given));
            assert_same(&v, &twin, given);
            let said = v.meta.source.clone().unwrap_or_default();
            assert!(said.starts_with(source), "{given}: read as {said:?}");
            assert!(v.meta.warnings.is_empty(), "{given}: {:?}", v.meta.warnings);
        }
    }
}

#[test]
fn an_spm_analyze_scan_is_scaled_as_spm_scales_it() {
    let v = read(&data("spm.img"));
    assert_same(&v, &read(&data("scan.nii.gz")), "spm.img");
    // make.py's stored values, times 0.5, less 1024, radiologically stored.
    let [nx, ny, _] = SIDES;
    let got = v.samples.to_f32();
    for (n, &value) in got.iter().enumerate() {
        let (x, y, z) = (n % nx, (n / nx) % ny, n / (nx * ny));
        let stored = 2048 + 40 * (13 - x as i64) - 30 * (11 - y as i64) + 100 * z as i64;
        assert_eq!(value, stored as f32 * 0.5 - 1024.0, "voxel ({x}, {y}, {z})");
    }
    assert!(v.meta.source.unwrap().ends_with("SPM scale 0.5 and offset -1024"));
}

/// A copy of make.py's files under other names and with damage, in a
/// temporary folder.
fn copy(dir: &Path, from: &str, to: &str) -> PathBuf {
    let p = dir.join(to);
    std::fs::copy(data(from), &p).unwrap();
    p
}

#[test]
fn damaged_or_incomplete_pairs_are_one_line_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let twin = read(&data("labels.nii.gz"));
    let hdr = std::fs::read(data("pair1.hdr")).unwrap();
    let img = std::fs::read(data("pair1.img")).unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let fails = |p: &Path, needle: &str| {
        let e = err_of(read_volume(p, &limits()));
        assert!(e.contains(&p.display().to_string()) && e.contains(needle), "{}: {e}", p.display());
    };

    // The partner is found in either case; a missing one is named.
    let upper = copy(d, "pair1.hdr", "UPPER.HDR");
    let img_lower = copy(d, "pair1.img", "UPPER.img");
    assert_same(&read(&upper), &twin, "UPPER.HDR with UPPER.img");
    std::fs::rename(img_lower, d.join("UPPER.IMG")).unwrap();
    assert_same(&read(&d.join("UPPER.HDR")), &twin, "UPPER.HDR with UPPER.IMG");
    let lone = write("lone.hdr", &hdr);
    fails(&lone, "no lone.img (or lone.img.gz) beside it");
    let lone_img = write("lone_img.img", &img);
    fails(&lone_img, "the header file of this .hdr/.img pair is missing");

    // A short image file, plain or gzipped; a short header, named as the
    // header when the image was given.
    write("short.hdr", &hdr);
    let short = write("short.img", &img[..img.len() - 1]);
    fails(
        &short,
        "the image file short.img is truncated: the header says 14 x 12 x 9 voxels (1512 bytes from offset 0)",
    );
    write("short_gz.hdr", &hdr);
    let short_gz = write("short_gz.img.gz", &common::gzip(&img[..100]));
    fails(&short_gz, "image file short_gz.img.gz: file is truncated");
    write("cut.hdr", &hdr[..200]);
    let cut = write("cut.img", &img);
    fails(&cut, "header file");
    fails(&cut, "shorter than the 348-byte NIfTI header");

    // A single file's header named .hdr, and a pair's header named .nii.
    let mut single = hdr.clone();
    single[344..348].copy_from_slice(b"n+1\0");
    write("single.img", &img);
    fails(&write("single.hdr", &single), "magic n+1");
    let mut as_nii = hdr.clone();
    as_nii.extend(&img);
    fails(&write("pair.nii", &as_nii), "the header of a two-file NIfTI (magic ni1)");

    // A header that lies about its size gets no allocation of that size.
    let mut huge = hdr.clone();
    for (at, side) in [(42, 30000i16), (44, 30000), (46, 30000)] {
        huge[at..at + 2].copy_from_slice(&side.to_le_bytes());
    }
    write("huge.img", &img);
    fails(&write("huge.hdr", &huge), "30000");

    // A name that is not there is said to be so.
    fails(&d.join("typo.img"), "cannot open");

    // The command line says it in one line, with a non-zero exit.
    let (code, _, err) = surfcast(&["info", lone.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("lone.hdr") && err.contains("lone.img"), "{err}");
}

#[test]
fn an_analyze_orient_field_is_reported_and_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let mut hdr = std::fs::read(data("analyze.hdr")).unwrap();
    hdr[252] = 1; // coronal
    std::fs::write(dir.path().join("coronal.hdr"), &hdr).unwrap();
    let img = copy(dir.path(), "analyze.img", "coronal.img");
    let v = read(&img);
    assert_same(&v, &read(&data("labels.nii.gz")), "coronal.img");
    assert_eq!(v.meta.warnings.len(), 1, "{:?}", v.meta.warnings);
    assert!(v.meta.warnings[0].contains("orient is 1, coronal: ignored"), "{:?}", v.meta.warnings);
    let (code, _, err) = surfcast(&["info", img.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(err.contains("warning") && err.contains("coronal.img") && err.contains("coronal: ignored"), "{err}");
}

#[test]
fn a_pair_in_memory_is_its_header_then_its_image() {
    // As the fuzz target reads it: the fixed header, then the image file.
    for (hdr, img) in [("pair1.hdr", "pair1.img"), ("pair_be.hdr", "pair_be.img"), ("analyze.hdr", "analyze.img")] {
        let mut bytes = std::fs::read(data(hdr)).unwrap();
        bytes.extend(std::fs::read(data(img)).unwrap());
        let v = read_volume_bytes(&bytes, Format::NiftiPair, &limits()).unwrap();
        assert_same(&v, &read(&data(hdr)), hdr);
        let e = err_of(read_volume_bytes(&bytes[..bytes.len() - 1], Format::NiftiPair, &limits()));
        assert!(e.contains("truncated"), "{e}");
    }
}

#[test]
fn a_dicom_file_named_img_is_read_as_dicom() {
    let dir = tempfile::tempdir().unwrap();
    let slices = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dicom-compressed/raw_16");
    let first = std::fs::read_dir(&slices).unwrap().map(|e| e.unwrap().path()).min().unwrap();
    let named = dir.path().join("IM0001.img");
    std::fs::copy(first, &named).unwrap();
    assert_eq!(Format::from_path(&named).unwrap(), Format::Dicom);
    assert_eq!(Format::from_path(Path::new("missing.img")).unwrap(), Format::NiftiPair);
    let v = read(&named);
    assert!(v.meta.source.unwrap().starts_with("DICOM series"));
}

#[test]
fn a_pair_header_extension_names_the_labels() {
    // pair1.hdr with the intent of a label map and a Caret extension
    // (code 30) after it, in the header file; the image file is unchanged.
    let dir = tempfile::tempdir().unwrap();
    let mut hdr = std::fs::read(data("pair1.hdr")).unwrap();
    hdr[68..70].copy_from_slice(&1002i16.to_le_bytes());
    let xml =
        b"<CaretExtension><LabelTable><Label Key=\"1\" Red=\"1\" Green=\"0.5\" Blue=\"0\" Alpha=\"1\">ball</Label>\
<Label Key=\"3\" Red=\"0\" Green=\"0\" Blue=\"1\" Alpha=\"0\">plate</Label></LabelTable></CaretExtension>";
    let size = (8 + xml.len()).div_ceil(16) * 16;
    hdr.extend([1, 0, 0, 0]);
    hdr.extend((size as i32).to_le_bytes());
    hdr.extend(30i32.to_le_bytes());
    hdr.extend(xml);
    hdr.resize(352 + size, 0);
    std::fs::write(dir.path().join("named.hdr"), &hdr).unwrap();
    let img = copy(dir.path(), "pair1.img", "named.img");
    let v = read(&img);
    assert_same(&v, &read(&data("labels.nii.gz")), "named.img");
    assert!(v.meta.label_map, "NIFTI_INTENT_LABEL marks a label map");
    let table: Vec<_> = v.meta.label_table.iter().map(|e| (e.label, e.name.clone(), e.color, e.visible)).collect();
    assert_eq!(
        table,
        [
            (1, Some("ball".to_string()), Some([255, 128, 0]), true),
            (3, Some("plate".to_string()), Some([0, 0, 255]), false)
        ]
    );
}
