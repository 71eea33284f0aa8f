//! DICOM SEG against the same label map in NIfTI: the files of
//! tests/data/dicom-seg, written by highdicom (its make.py) as segmentations
//! of the 7-slice CT in tests/data/dicom-compressed/raw_16.

mod common;
use common::{err_of, patched, render_ids, surfcast};

use std::path::{Path, PathBuf};
use surfcast::io::{read_volume, read_volume_bytes, Format};
use surfcast::volume::{ReadLimits, Samples, Volume};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

const COLUMNS: usize = 12;
const ROWS: usize = 10;

/// make.py's segments at column i, row j, slice k of the CT: the lowest
/// segment number where they overlap ("bone" and "skin" at (8, 4, 1..=2)).
fn expected(i: usize, j: usize, k: usize) -> u8 {
    let (x, y) = (i as i64 - 5, j as i64 - 4);
    if [0, 1, 2, 4, 5].contains(&k) && x * x + y * y <= 9 {
        1
    } else if [1, 2].contains(&k) && i >= 8 {
        2
    } else if k == 5 && j == 0 && i < 3 {
        3
    } else {
        0
    }
}

fn labels(v: &Volume) -> Vec<u8> {
    match &v.samples {
        Samples::U8(s) => s.clone(),
        other => panic!("a SEG of 3 segments reads as bytes, not {}", other.type_name()),
    }
}

/// Each SEG reads as the NIfTI twin: its dims, voxel size and labels over
/// the slices its frames span (0 to 5: slice 6 holds no segment, and the
/// empty slice 3 between is filled in), the segments' names and colours,
/// and a warning where segments overlap.
#[test]
fn a_seg_reads_as_its_nifti_twin_with_names_and_colours() {
    let limits = ReadLimits::default();
    let twin = read_volume(&data("dicom-seg/expected.nii.gz"), &limits).unwrap();
    assert_eq!([twin.dims.nx, twin.dims.ny, twin.dims.nz], [COLUMNS, ROWS, 6]);
    // The twin is the formula: the CT's axial slices are LPS+ already.
    let formula: Vec<u8> =
        (0..6 * ROWS * COLUMNS).map(|n| expected(n % COLUMNS, n / COLUMNS % ROWS, n / (COLUMNS * ROWS))).collect();
    assert_eq!(labels(&twin), formula);
    for name in ["binary.dcm", "fractional.dcm", "labelmap.dcm"] {
        let v = read_volume(&data("dicom-seg").join(name), &limits).unwrap();
        assert_eq!(v.dims, twin.dims, "{name}");
        assert_eq!(v.spacing, twin.spacing, "{name}");
        let mut want = formula.clone();
        if name == "fractional.dcm" {
            // The lesion's voxel at probability 0.6 is inside, the one at
            // 0.3 outside.
            want[10 + COLUMNS * (9 + ROWS * 5)] = 3;
        }
        assert_eq!(labels(&v), want, "{name}");
        assert!(v.meta.label_map, "{name}");
        let table: Vec<_> = v.meta.label_table.iter().map(|e| (e.label, e.name.as_deref(), e.color)).collect();
        assert_eq!(
            table,
            [
                (1, Some("bone"), Some([241, 214, 145])),
                (2, Some("skin"), Some([177, 122, 101])),
                (3, Some("lesion"), Some([0, 151, 206]))
            ],
            "{name}"
        );
        let overlap = v.meta.warnings.iter().any(|w| w.contains("segments overlap in 2 voxels"));
        assert_eq!(overlap, name != "labelmap.dcm", "{name}: {:?}", v.meta.warnings);
        let source = v.meta.source.clone().unwrap_or_default();
        assert!(source.starts_with("DICOM SEG ") && source.contains("3 segments"), "{source}");
    }
}

/// A SEG in its scan's folder: given, it is read; one of the scan's files
/// given reads the scan; the folder lists both; a folder of the SEG alone
/// reads it. `render` draws it as it draws the twin, in the SEG's colours,
/// and `info` names its segments.
#[test]
fn a_seg_beside_its_scan_is_read_when_given_and_listed_in_its_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let limits = ReadLimits::default();
    let folder = tmp.path().join("study");
    std::fs::create_dir(&folder).unwrap();
    for k in 0..7 {
        let name = format!("slice{k}.dcm");
        std::fs::copy(data("dicom-compressed/raw_16").join(&name), folder.join(name)).unwrap();
    }
    std::fs::copy(data("dicom-seg/binary.dcm"), folder.join("seg.dcm")).unwrap();
    let seg = read_volume(&folder.join("seg.dcm"), &limits).unwrap();
    assert_eq!(seg.dims.nz, 6);
    let ct = read_volume(&folder.join("slice3.dcm"), &limits).unwrap();
    assert_eq!(ct.dims.nz, 7);
    let e = err_of(read_volume(&folder, &limits));
    assert!(e.contains("holds 2 DICOM series") && e.contains("(a DICOM SEG, ") && e.contains("seg.dcm)"), "{e}");
    let alone = tmp.path().join("alone");
    std::fs::create_dir(&alone).unwrap();
    std::fs::copy(data("dicom-seg/binary.dcm"), alone.join("seg.dcm")).unwrap();
    assert_eq!(read_volume(&alone, &limits).unwrap().samples, seg.samples);

    let seg_file = folder.join("seg.dcm").display().to_string();
    let twin = data("dicom-seg/expected.nii.gz").display().to_string();
    let a = render_ids(&seg_file, &["--surface", "voxel"], tmp.path(), "seg");
    let b = render_ids(&twin, &["--surface", "voxel"], tmp.path(), "twin");
    assert!(a == b, "the SEG and its twin draw different objects");
    for label in [1u16, 2, 3] {
        assert!(a.pixels().any(|p| p[0] == label), "segment {label} is drawn");
    }
    // Where bone is drawn, it has the SEG's colour, shaded.
    let rgb = image::open(tmp.path().join("seg.png")).unwrap().to_rgb8();
    let bone: Vec<_> = rgb.pixels().zip(a.pixels()).filter(|(_, id)| id[0] == 1).map(|(c, _)| c.0).collect();
    assert!(
        bone.iter().all(|c| c[0] >= c[1] && c[1] >= c[2]) && bone.iter().any(|c| c[0] > c[2] + 40),
        "bone is drawn in the SEG's colour (241, 214, 145)"
    );
    let (code, stdout, err) = surfcast(&["info", &seg_file]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("DICOM SEG") && stdout.contains("bone") && stdout.contains("lesion"), "{stdout}");
    assert!(err.contains("seg.dcm") && err.contains("segments overlap in 2 voxels"), "{err}");
}

/// A damaged SEG is one error naming what is wrong, never a panic: cut
/// anywhere, a frame of a segment not described, a frame count that
/// disagrees with the frames, an image larger than its pixel data, a
/// segmentation type not known; the memory limit holds.
#[test]
fn damaged_segs_are_named_errors() {
    let limits = ReadLimits::default();
    let seg = std::fs::read(data("dicom-seg/binary.dcm")).unwrap();
    let read = |b: &[u8]| err_of(read_volume_bytes(b, Format::Dicom, &limits));
    for cut in (0..seg.len()).step_by(7) {
        let _ = read(&seg[..cut]);
    }
    // (0062,000B) US 1 -> 9: Referenced Segment Number.
    let e =
        read(&patched(&seg, &[0x62, 0, 0x0b, 0, b'U', b'S', 2, 0, 1, 0], &[0x62, 0, 0x0b, 0, b'U', b'S', 2, 0, 9, 0]));
    assert!(e.contains("segment 9, which the Segment Sequence does not describe"), "{e}");
    // (0028,0008) IS "8 " -> "9 ": Number of Frames.
    let e = read(&patched(
        &seg,
        &[0x28, 0, 0x08, 0, b'I', b'S', 2, 0, b'8', b' '],
        &[0x28, 0, 0x08, 0, b'I', b'S', 2, 0, b'9', b' '],
    ));
    assert!(e.contains("9 frames, but 8 per-frame functional groups"), "{e}");
    // (0028,0010) US 10 -> 60000: Rows.
    let e = read(&patched(
        &seg,
        &[0x28, 0, 0x10, 0, b'U', b'S', 2, 0, 10, 0],
        &[0x28, 0, 0x10, 0, b'U', b'S', 2, 0, 0x60, 0xea],
    ));
    assert!(e.contains("Pixel Data holds") && e.contains("12 x 60000"), "{e}");
    let e = read(&patched(&seg, b"BINARY", b"BINORY"));
    assert!(e.contains("Segmentation Type \"BINORY\""), "{e}");
    let tiny = ReadLimits { max_voxel_bytes: 600 };
    let e = err_of(read_volume_bytes(&seg, Format::Dicom, &tiny));
    assert!(e.contains("memory limit") || e.contains("MiB"), "{e}");
    // A file on disk names itself.
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("cut.dcm");
    std::fs::write(&file, &seg[..seg.len() - 40]).unwrap();
    let e = err_of(read_volume(&file, &limits));
    assert!(e.contains("cut.dcm"), "{e}");
}
