//! DICOM series against the same voxels in NIfTI: geometry, order,
//! rescaling, and the errors of series that are not one volume.

mod common;
use common::{err_of, patched};

use std::path::Path;
use surfcast::io::{nifti, read_volume, read_volume_bytes, Format};
use surfcast::volume::{ReadLimits, Samples, Volume};

/// A slice to write: the fields surfcast's reader reads.
#[derive(Clone, Debug)]
struct SliceSpec {
    series: String,
    rows: u16,
    columns: u16,
    pixel_spacing: [f64; 2],
    orientation: [f64; 6],
    position: [f64; 3],
    rescale: (f64, f64),
    /// 16-bit pixels, row by row.
    pixels: Vec<i16>,
    signed: bool,
    bits_stored: u16,
    /// Echo Numbers (a multi-echo MR's echo), where written.
    echo: Option<String>,
    /// Temporal Position Identifier (a dynamic series' time point), where
    /// written.
    time_point: Option<String>,
}

/// `s` as a DICOM file's bytes (CT Image Storage, explicit VR little
/// endian), written by dicom-rs: another implementation than the reader's.
fn write_slice(s: &SliceSpec) -> anyhow::Result<Vec<u8>> {
    use dicom_core::{DataElement, PrimitiveValue, VR};
    use dicom_dictionary_std::tags;
    use dicom_object::{FileMetaTableBuilder, InMemDicomObject};
    let ds = |v: &[f64]| v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join("\\");
    let echo =
        [&s.echo, &s.time_point].iter().filter_map(|v| v.as_deref()).map(|v| format!(".{v}")).collect::<String>();
    let sop_instance = format!("{}.{}{echo}", s.series, (s.position[2] * 1000.0).round() as i64 + 100000);
    let mut elements = vec![
        DataElement::new(tags::SOP_CLASS_UID, VR::UI, PrimitiveValue::from("1.2.840.10008.5.1.4.1.1.2")),
        DataElement::new(tags::SOP_INSTANCE_UID, VR::UI, PrimitiveValue::from(sop_instance.as_str())),
        DataElement::new(tags::MODALITY, VR::CS, PrimitiveValue::from("CT")),
        DataElement::new(tags::SERIES_INSTANCE_UID, VR::UI, PrimitiveValue::from(s.series.as_str())),
        DataElement::new(tags::SERIES_DESCRIPTION, VR::LO, PrimitiveValue::from("AX 2.5 mm")),
        DataElement::new(tags::IMAGE_POSITION_PATIENT, VR::DS, PrimitiveValue::from(ds(&s.position))),
        DataElement::new(tags::IMAGE_ORIENTATION_PATIENT, VR::DS, PrimitiveValue::from(ds(&s.orientation))),
        DataElement::new(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16)),
        DataElement::new(tags::PHOTOMETRIC_INTERPRETATION, VR::CS, PrimitiveValue::from("MONOCHROME2")),
        DataElement::new(tags::ROWS, VR::US, PrimitiveValue::from(s.rows)),
        DataElement::new(tags::COLUMNS, VR::US, PrimitiveValue::from(s.columns)),
        DataElement::new(tags::PIXEL_SPACING, VR::DS, PrimitiveValue::from(ds(&s.pixel_spacing))),
        DataElement::new(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(16u16)),
        DataElement::new(tags::BITS_STORED, VR::US, PrimitiveValue::from(s.bits_stored)),
        DataElement::new(tags::HIGH_BIT, VR::US, PrimitiveValue::from(s.bits_stored - 1)),
        DataElement::new(tags::PIXEL_REPRESENTATION, VR::US, PrimitiveValue::from(s.signed as u16)),
        DataElement::new(tags::RESCALE_INTERCEPT, VR::DS, PrimitiveValue::from(ds(&[s.rescale.1]))),
        DataElement::new(tags::RESCALE_SLOPE, VR::DS, PrimitiveValue::from(ds(&[s.rescale.0]))),
        DataElement::new(
            tags::PIXEL_DATA,
            VR::OW,
            PrimitiveValue::U16(s.pixels.iter().map(|&p| p as u16).collect::<Vec<u16>>().into()),
        ),
    ];
    if let Some(e) = &s.echo {
        elements.push(DataElement::new(tags::ECHO_NUMBERS, VR::IS, PrimitiveValue::from(e.as_str())));
    }
    if let Some(t) = &s.time_point {
        elements.push(DataElement::new(tags::TEMPORAL_POSITION_IDENTIFIER, VR::IS, PrimitiveValue::from(t.as_str())));
    }
    let file = InMemDicomObject::from_element_iter(elements).with_meta(
        FileMetaTableBuilder::new()
            .transfer_syntax("1.2.840.10008.1.2.1")
            .media_storage_sop_class_uid("1.2.840.10008.5.1.4.1.1.2")
            .media_storage_sop_instance_uid(sop_instance.as_str()),
    )?;
    let mut out = Vec::new();
    file.write_all(&mut out)?;
    Ok(out)
}

const COLUMNS: usize = 12;
const ROWS: usize = 10;
const SLICES: usize = 7;

/// Voxel (i, j, k)'s raw value: distinct everywhere, negative in places.
fn raw(i: usize, j: usize, k: usize) -> i16 {
    (i as i16 * 3 + j as i16 * 50 + k as i16 * 700) - 900
}

/// The slices of a series with rows along `row`, columns along `col`
/// (unit LPS vectors), slices along their cross product, 0.7 x 0.9 mm
/// pixels (between columns, between rows) and 2.5 mm apart.
fn series(uid: &str, row: [f64; 3], col: [f64; 3], rescale: (f64, f64)) -> Vec<(usize, Vec<u8>)> {
    let n = [row[1] * col[2] - row[2] * col[1], row[2] * col[0] - row[0] * col[2], row[0] * col[1] - row[1] * col[0]];
    let origin = [-20.0, 15.0, 40.0];
    series_at(uid, row, col, rescale, |k| [0, 1, 2].map(|a| origin[a] + n[a] * 2.5 * k as f64))
}

/// As `series`, slice k's first pixel at `position(k)`.
fn series_at(
    uid: &str,
    row: [f64; 3],
    col: [f64; 3],
    rescale: (f64, f64),
    position: impl Fn(usize) -> [f64; 3],
) -> Vec<(usize, Vec<u8>)> {
    (0..SLICES)
        .map(|k| {
            let position = position(k);
            let pixels = (0..ROWS * COLUMNS).map(|p| raw(p % COLUMNS, p / COLUMNS, k)).collect();
            let spec = SliceSpec {
                series: uid.into(),
                rows: ROWS as u16,
                columns: COLUMNS as u16,
                pixel_spacing: [0.9, 0.7],
                orientation: [row[0], row[1], row[2], col[0], col[1], col[2]],
                position,
                rescale,
                pixels,
                signed: true,
                bits_stored: 16,
                echo: None,
                time_point: None,
            };
            (k, write_slice(&spec).unwrap())
        })
        .collect()
}

/// The same voxels as a NIfTI file: the LPS affine of `series`, in RAS.
fn nifti_twin(dir: &Path, row: [f64; 3], col: [f64; 3], rescale: (f64, f64)) -> Volume {
    let n = [row[1] * col[2] - row[2] * col[1], row[2] * col[0] - row[0] * col[2], row[0] * col[1] - row[1] * col[0]];
    let origin = [-20.0, 15.0, 40.0];
    let lps = [0, 1, 2].map(|a| [row[a] * 0.7, col[a] * 0.9, n[a] * 2.5, origin[a]]);
    let ras = [0, 1, 2].map(|a| lps[a].map(|v| if a < 2 { -v } else { v } as f32));
    let data: Vec<u8> = (0..COLUMNS * ROWS * SLICES)
        .flat_map(|p| raw(p % COLUMNS, p / COLUMNS % ROWS, p / (COLUMNS * ROWS)).to_le_bytes())
        .collect();
    let mut bytes = nifti::write_bytes([COLUMNS, ROWS, SLICES], ras, 4, &data);
    bytes[112..116].copy_from_slice(&(rescale.0 as f32).to_le_bytes());
    bytes[116..120].copy_from_slice(&(rescale.1 as f32).to_le_bytes());
    let path = dir.join("twin.nii");
    std::fs::write(&path, bytes).unwrap();
    read_volume(&path, &ReadLimits::default()).unwrap()
}

fn write_all(dir: &Path, files: &[(usize, Vec<u8>)], name: impl Fn(usize) -> String) {
    std::fs::create_dir_all(dir).unwrap();
    for (k, bytes) in files {
        std::fs::write(dir.join(name(*k)), bytes).unwrap();
    }
}

#[test]
fn a_series_reads_as_its_nifti_twin_in_any_orientation_and_file_order() {
    let tmp = tempfile::tempdir().unwrap();
    let axial = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    let sagittal = ([0.0, 1.0, 0.0], [0.0, 0.0, -1.0]);
    let coronal = ([1.0, 0.0, 0.0], [0.0, 0.0, -1.0]);
    for (case, (row, col)) in [axial, sagittal, coronal].into_iter().enumerate() {
        for rescale in [(1.0, 0.0), (1.0, -1024.0), (2.0, 5.0)] {
            let dir = tmp.path().join(format!("s{case}_{}_{}", rescale.0, rescale.1));
            // Names in reverse order of position, and without an extension.
            write_all(&dir, &series("1.2.3.4", row, col, rescale), |k| format!("IM{:04}", 100 - k));
            let twin = nifti_twin(tmp.path(), row, col, rescale);
            for input in [dir.clone(), dir.join("IM0097")] {
                let v = read_volume(&input, &ReadLimits::default()).unwrap();
                assert_eq!(v.dims, twin.dims, "case {case}, {rescale:?}");
                for a in 0..3 {
                    assert!((v.spacing[a] - twin.spacing[a]).abs() < 1e-5, "{:?} {:?}", v.spacing, twin.spacing);
                }
                assert_eq!(v.samples, twin.samples, "case {case}, {rescale:?}, from {}", input.display());
                if rescale == (1.0, 0.0) {
                    assert!(matches!(v.samples, Samples::I16(_)), "kept as stored");
                }
                assert!(v.meta.warnings.is_empty(), "{:?}", v.meta.warnings);
                let source = "DICOM series 1.2.3.4 \"AX 2.5 mm\", 7 slices, uncompressed";
                assert_eq!(v.meta.source.as_deref(), Some(source));
            }
        }
    }
}

#[test]
fn bits_past_bits_stored_are_dropped() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = |signed: bool, pixels: Vec<i16>| SliceSpec {
        series: "9.9".into(),
        rows: 1,
        columns: 4,
        pixel_spacing: [1.0, 1.0],
        orientation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        position: [0.0; 3],
        rescale: (1.0, 0.0),
        pixels,
        signed,
        bits_stored: 12,
        echo: None,
        time_point: None,
    };
    // An overlay bit above the 12 stored ones, and a 12-bit -1.
    let file = tmp.path().join("one.dcm");
    std::fs::write(&file, write_slice(&spec(false, vec![0x1005, 7, 0x0fff, 0])).unwrap()).unwrap();
    let v = read_volume(&file, &ReadLimits::default()).unwrap();
    assert_eq!(v.samples, Samples::U16(vec![5, 7, 0xfff, 0]));
    std::fs::write(&file, write_slice(&spec(true, vec![0x1005, 0x0fff, 0x0800, 3])).unwrap()).unwrap();
    let v = read_volume(&file, &ReadLimits::default()).unwrap();
    assert_eq!(v.samples, Samples::I16(vec![5, -1, -2048, 3]));
}

#[test]
fn series_that_are_not_one_volume_say_why_naming_the_files() {
    let tmp = tempfile::tempdir().unwrap();
    let (row, col) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    let files = series("1.2.3.4", row, col, (1.0, 0.0));
    let limits = ReadLimits::default();
    // A missing slice.
    let gap = tmp.path().join("gap");
    let without: Vec<_> = files.iter().filter(|(k, _)| *k != 3).cloned().collect();
    write_all(&gap, &without, |k| format!("s{k}.dcm"));
    let e = err_of(read_volume(&gap, &limits));
    assert!(e.contains("unevenly spaced") && e.contains("s2.dcm") && e.contains("s4.dcm"), "{e}");
    // The same slice twice, under two names.
    let twice = tmp.path().join("twice");
    write_all(&twice, &files, |k| format!("s{k}.dcm"));
    std::fs::write(twice.join("copy.dcm"), &files[2].1).unwrap();
    let e = err_of(read_volume(&twice, &limits));
    assert!(e.contains("lie at one position") && e.contains("copy.dcm") && e.contains("s2.dcm"), "{e}");
    // Two series in one folder: the folder is refused, listing them; one
    // file of either reads its own.
    let two = tmp.path().join("two");
    write_all(&two, &files, |k| format!("a{k}.dcm"));
    write_all(&two, &series("1.2.3.5", row, col, (1.0, 0.0))[..3], |k| format!("b{k}.dcm"));
    let e = err_of(read_volume(&two, &limits));
    assert!(e.contains("2 DICOM series") && e.contains("1.2.3.4 (7 slices") && e.contains("1.2.3.5 (3 slices"), "{e}");
    assert_eq!(read_volume(&two.join("b1.dcm"), &limits).unwrap().dims.nz, 3);
    assert_eq!(read_volume(&two.join("a1.dcm"), &limits).unwrap().dims.nz, 7);
    // Files that are not DICOM are passed over; a damaged one is named.
    let mixed = tmp.path().join("mixed");
    write_all(&mixed, &files, |k| format!("s{k}.dcm"));
    std::fs::write(mixed.join("notes.txt"), "not an image").unwrap();
    assert_eq!(read_volume(&mixed, &limits).unwrap().dims.nz, 7);
    std::fs::write(mixed.join("s3.dcm"), &files[3].1[..300]).unwrap();
    let e = err_of(read_volume(&mixed, &limits));
    assert!(e.contains("s3.dcm") && e.contains("bad DICOM file"), "{e}");
    // Compressed pixel data: what it is, and what to do.
    let mut jpeg = files[0].1.clone();
    let ts = b"1.2.840.10008.1.2.1\0";
    let at = jpeg.windows(ts.len()).position(|w| w == ts).expect("the transfer syntax in the meta group");
    // A longer UID: the element's 16-bit length before it follows.
    let jpeg_ls_uid = b"1.2.840.10008.1.2.4.80";
    jpeg[at - 2..at].copy_from_slice(&(jpeg_ls_uid.len() as u16).to_le_bytes());
    jpeg.splice(at..at + ts.len(), jpeg_ls_uid.iter().copied());
    let jpeg_ls = tmp.path().join("jpeg_ls.dcm");
    std::fs::write(&jpeg_ls, jpeg).unwrap();
    let e = err_of(read_volume(&jpeg_ls, &limits));
    assert!(e.contains("jpeg_ls.dcm") && e.contains("compressed pixel data (JPEG-LS") && e.contains("gdcmconv"), "{e}");
    // Over the memory limit: refused before the pixels are stacked.
    let e = err_of(read_volume(&gap.join("s0.dcm"), &ReadLimits { max_voxel_bytes: 1000 }));
    assert!(e.contains("memory limit"), "{e}");
}

/// Axial slice k of a series, 2.5 mm apart, of echo `echo` (and of a time
/// point, where given).
fn echo_slice(series: &str, k: usize, pixels: Vec<i16>, echo: &str, time_point: Option<&str>) -> SliceSpec {
    SliceSpec {
        series: series.into(),
        rows: ROWS as u16,
        columns: COLUMNS as u16,
        pixel_spacing: [0.9, 0.7],
        orientation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        position: [-20.0, 15.0, 40.0 + 2.5 * k as f64],
        rescale: (1.0, 0.0),
        pixels,
        signed: true,
        bits_stored: 16,
        echo: Some(echo.into()),
        time_point: time_point.map(String::from),
    }
}

/// The echoes of a multi-echo MR share one series (as many scanners write
/// them): each is a volume of its own, listed apart in the folder, and a
/// file of one reads that echo, as 3D Slicer and dcm2niix split them.
#[test]
fn the_echoes_of_one_series_are_volumes_of_their_own() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("mr");
    std::fs::create_dir_all(&dir).unwrap();
    let limits = ReadLimits::default();
    // Echo 2 is echo 1 halved, at the same positions.
    for (echo, divide) in [("1", 1), ("2", 2)] {
        for k in 0..SLICES {
            let pixels = (0..ROWS * COLUMNS).map(|p| raw(p % COLUMNS, p / COLUMNS, k) / divide).collect();
            let spec = echo_slice("1.2.3.7", k, pixels, echo, None);
            std::fs::write(dir.join(format!("e{echo}_{k}.dcm")), write_slice(&spec).unwrap()).unwrap();
        }
    }
    let e = err_of(read_volume(&dir, &limits));
    assert!(
        e.contains("2 DICOM series")
            && e.contains("1.2.3.7 echo 1 (7 slices")
            && e.contains("1.2.3.7 echo 2 (7 slices"),
        "{e}"
    );
    let first = read_volume(&dir.join("e1_3.dcm"), &limits).unwrap();
    let second = read_volume(&dir.join("e2_0.dcm"), &limits).unwrap();
    assert_eq!((first.dims.nz, second.dims.nz), (SLICES, SLICES));
    let halved: Vec<f32> = first.samples.to_f32().iter().map(|&v| (v as i16 / 2) as f32).collect();
    assert_eq!(second.samples.to_f32(), halved, "echo 2's file reads echo 2");
    let source = second.meta.source.clone().unwrap_or_default();
    assert!(source.ends_with(", echo 2, one of 2 in the series (echo 1; echo 2)"), "{source}");
    // One echo alone in its folder is a plain series.
    let one = tmp.path().join("one");
    std::fs::create_dir_all(&one).unwrap();
    for k in 0..SLICES {
        let spec = echo_slice("1.2.3.8", k, vec![k as i16; ROWS * COLUMNS], "1", None);
        std::fs::write(one.join(format!("s{k}.dcm")), write_slice(&spec).unwrap()).unwrap();
    }
    for path in [one.clone(), one.join("s2.dcm")] {
        let v = read_volume(&path, &limits).unwrap();
        let source = v.meta.source.unwrap_or_default();
        assert!(v.dims.nz == SLICES && !source.contains("echo"), "{}: {source}", path.display());
    }
    // The time points of a dynamic series (DCE), of one echo: each time
    // point its own volume, sorted by number (10 after 9).
    let dynamic = tmp.path().join("dynamic");
    std::fs::create_dir_all(&dynamic).unwrap();
    for t in [1, 9, 10] {
        for k in 0..SLICES {
            let pixels = vec![(t * 100 + k) as i16; ROWS * COLUMNS];
            let spec = echo_slice("1.2.3.9", k, pixels, "1", Some(&t.to_string()));
            std::fs::write(dynamic.join(format!("t{t}_{k}.dcm")), write_slice(&spec).unwrap()).unwrap();
        }
    }
    let e = err_of(read_volume(&dynamic, &limits));
    assert!(e.contains("3 DICOM series") && e.contains("1.2.3.9 echo 1, time point 10 (7 slices"), "{e}");
    let v = read_volume(&dynamic.join("t10_4.dcm"), &limits).unwrap();
    assert_eq!(v.samples.to_f32()[0], 1000.0, "time point 10, slice 0");
    let source = v.meta.source.unwrap_or_default();
    let list = "(echo 1, time point 1; echo 1, time point 9; echo 1, time point 10)";
    assert!(source.ends_with(&format!(", echo 1, time point 10, one of 3 in the series {list}")), "{source}");
}

#[test]
fn a_gantry_tilt_is_read_unsheared_with_a_warning() {
    let tmp = tempfile::tempdir().unwrap();
    let (row, col) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    // Each slice 0.5 mm further along y: a tilt of atan(0.5 / 2.5).
    let files = series_at("7.7", row, col, (1.0, 0.0), |k| [-20.0, 15.0 + 0.5 * k as f64, 40.0 + 2.5 * k as f64]);
    let dir = tmp.path().join("tilt");
    write_all(&dir, &files, |k| format!("s{k}.dcm"));
    let v = read_volume(&dir, &ReadLimits::default()).unwrap();
    assert_eq!(v.dims.nz, SLICES);
    assert!((v.spacing[2] - 2.5).abs() < 1e-4, "the spacing along the normal: {:?}", v.spacing);
    assert_eq!(v.meta.warnings.len(), 1);
    assert!(v.meta.warnings[0].contains("gantry tilt of 11.3 degrees"), "{:?}", v.meta.warnings);
}

fn surfcast(args: &[&str]) -> (i32, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_surfcast")).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into())
}

/// `render` draws a series' folder as it draws the NIfTI twin, and a folder
/// of two series is one error line naming the folder, with a non-zero exit.
#[test]
fn render_draws_a_series_as_its_twin_and_refuses_a_mixed_folder_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let (row, col) = ([0.0, 1.0, 0.0], [0.0, 0.0, -1.0]);
    let dir = tmp.path().join("ct");
    write_all(&dir, &series("1.2.3.4", row, col, (1.0, -1024.0)), |k| format!("IM{k}"));
    nifti_twin(tmp.path(), row, col, (1.0, -1024.0));
    let out = |name: &str| tmp.path().join(name).display().to_string();
    let twin = tmp.path().join("twin.nii").display().to_string();
    for (input, png) in [(dir.display().to_string(), "series.png"), (twin, "twin.png")] {
        let (code, err) = surfcast(&[
            "render",
            &input,
            "--threshold",
            "-500,2000",
            "--view",
            "left",
            "--size",
            "96",
            "-q",
            "-o",
            &out(png),
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let [a, b] = ["series.png", "twin.png"].map(|n| std::fs::read(tmp.path().join(n)).unwrap());
    assert!(a == b, "the series and its NIfTI twin draw different pictures");
    let img = image::load_from_memory(&a).unwrap().to_rgba8();
    assert!(img.pixels().any(|p| p[0] > 0), "something is drawn");
    write_all(&dir, &series("1.2.3.9", row, col, (1.0, 0.0))[..2], |k| format!("other{k}"));
    let (code, err) = surfcast(&["render", &dir.display().to_string(), "--threshold", "0", "-o", &out("x.png")]);
    assert_ne!(code, 0);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(&dir.display().to_string()) && err.contains("2 DICOM series"), "{err}");
    assert!(!tmp.path().join("x.png").exists());
}

/// Sequences are passed over, nested, whether explicit or, under VR UN
/// (a private sequence whose VR a converter did not know), implicit.
#[test]
fn sequences_are_passed_over_explicit_or_implicit_under_un() {
    let tmp = tempfile::tempdir().unwrap();
    let files = series("1.2.3.4", [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], (1.0, 0.0));
    let plain = &files[0].1;
    let at = plain.windows(4).position(|w| w == [0x08, 0x00, 0x16, 0x00]).expect("SOP Class UID");
    let item = |inner: &[u8]| {
        [&[0xfe, 0xff, 0x00, 0xe0, 0xff, 0xff, 0xff, 0xff][..], inner, &[0xfe, 0xff, 0x0d, 0xe0, 0, 0, 0, 0]].concat()
    };
    let sequence_end = [0xfe, 0xff, 0xdd, 0xe0, 0, 0, 0, 0];
    // Under UN: an item of undefined length holding an implicit element.
    let implicit_element = [&[0x09, 0x00, 0x11, 0x10, 4, 0, 0, 0][..], b"ABCD"].concat();
    // An element of undefined length (tag, explicit VR) holding `items`.
    let sequence = |tag: [u8; 4], vr: &[u8], items: &[u8]| {
        [&tag[..], vr, &[0, 0, 0xff, 0xff, 0xff, 0xff], items, &sequence_end].concat()
    };
    let un = sequence([0x09, 0x00, 0x10, 0x10], b"UN", &item(&implicit_element));
    // An explicit SQ, an item holding an explicit element and a nested SQ.
    let explicit_element = [&[0x08, 0x00, 0x50, 0x11][..], b"UI", &[4, 0], b"1.2\0"].concat();
    let nested = sequence([0x08, 0x00, 0x40, 0x11], b"SQ", &item(&explicit_element));
    let sq = sequence([0x08, 0x00, 0x40, 0x11], b"SQ", &item(&[explicit_element.clone(), nested].concat()));
    let with = [&plain[..at], &un, &sq, &plain[at..]].concat();
    let file = tmp.path().join("seq.dcm");
    std::fs::write(&file, &with).unwrap();
    let v = read_volume(&file, &ReadLimits::default()).unwrap();
    std::fs::write(&file, plain).unwrap();
    assert_eq!(v.samples, read_volume(&file, &ReadLimits::default()).unwrap().samples);
    // A sequence that never ends is an error, not a loop or a panic.
    let cut = [&plain[..at], &un[..un.len() - 8]].concat();
    std::fs::write(&file, cut).unwrap();
    let e = err_of(read_volume(&file, &ReadLimits::default()));
    assert!(e.contains("seq.dcm") && e.contains("bad DICOM file"), "{e}");
}

/// The compressed series of tests/data/dicom-compressed (made by its
/// make.py with GDCM and pydicom, and checked there by pylibjpeg): 7 axial
/// slices of 12 x 10, 16-bit signed (intercept -1024) or 8-bit unsigned;
/// the 16-bit JPEG 2000 codestreams are signed.
fn compressed(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dicom-compressed").join(name)
}

#[test]
fn compressed_series_read_as_their_uncompressed_twins() {
    let limits = ReadLimits::default();
    for bits in [16, 8] {
        let twin = read_volume(&compressed(&format!("raw_{bits}")), &limits).unwrap();
        // The twin holds make.py's formula, rescaled, at 0.7 x 0.9 x 2.5 mm.
        assert_eq!([twin.dims.nx, twin.dims.ny, twin.dims.nz], [COLUMNS, ROWS, SLICES]);
        assert_eq!(twin.spacing.map(|s| (s * 10.0).round() as i32), [7, 9, 25]);
        for (i, j, k) in [(0, 0, 0), (11, 0, 0), (0, 9, 0), (5, 4, 6), (11, 9, 6)] {
            let want = match bits {
                16 => (i * 3 + j * 50 + k * 700) as f64 - 900.0 - 1024.0,
                _ => ((i * 7 + j * 19 + k * 31) % 256) as f64,
            };
            assert_eq!(twin.samples.get_f32(twin.dims.index(i, j, k)) as f64, want, "raw_{bits} at {i},{j},{k}");
        }
        for (syntax, coding) in [
            ("jpeg_sv1", "JPEG lossless"),
            ("jpeg_p14", "JPEG lossless"),
            ("rle", "RLE lossless"),
            ("j2k", "JPEG 2000 lossless"),
            ("j2k_91", "JPEG 2000"),
        ] {
            let dir = compressed(&format!("{syntax}_{bits}"));
            for input in [dir.clone(), dir.join("slice3.dcm")] {
                let v = read_volume(&input, &limits).unwrap();
                assert_eq!(v.dims, twin.dims, "{}", input.display());
                assert_eq!(v.spacing, twin.spacing, "{}", input.display());
                assert_eq!(v.samples, twin.samples, "{}", input.display());
                let source = v.meta.source.unwrap_or_default();
                assert!(source.ends_with(&format!(", 7 slices, {coding}")), "{source}");
            }
        }
    }
}

#[test]
fn a_lossy_jpeg_2000_series_reads_as_openjpeg_decodes_it() {
    // The irreversible wavelet, in tiles: within rounding of OpenJPEG's
    // decode (make.py), and not the original (it is lossy).
    let limits = ReadLimits::default();
    let v = read_volume(&compressed("j2k_lossy_16"), &limits).unwrap();
    let openjpeg = read_volume(&compressed("j2k_lossy_16_openjpeg"), &limits).unwrap();
    let original = read_volume(&compressed("raw_16"), &limits).unwrap();
    assert_eq!((v.dims, v.spacing), (openjpeg.dims, openjpeg.spacing));
    let (got, want, raw) = (v.samples.to_f32(), openjpeg.samples.to_f32(), original.samples.to_f32());
    let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst <= 1.0, "{worst} from OpenJPEG's decode");
    let error = got.iter().zip(&raw).map(|(a, b)| (a - b).abs()).sum::<f32>() / got.len() as f32;
    assert!(error > 0.5, "lossy: a mean error of {error} against the original");
    assert!(v.meta.source.unwrap().ends_with("7 slices, JPEG 2000"));
}

#[test]
fn damaged_compressed_pixels_are_named_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let limits = ReadLimits::default();
    let file = |name: &str| std::fs::read(compressed(name).join("slice2.dcm")).unwrap();
    let bad = tmp.path().join("bad.dcm");
    let error_of = |bytes: &[u8]| {
        std::fs::write(&bad, bytes).unwrap();
        err_of(read_volume(&bad, &limits))
    };
    // The pixel data's tail gone: inside a fragment, or after it.
    for name in ["jpeg_sv1_16", "rle_16", "rle_8"] {
        let bytes = file(name);
        for cut in [12, 30, 60] {
            let e = error_of(&bytes[..bytes.len() - cut]);
            assert!(
                e.contains("bad.dcm") && e.contains("bad DICOM file: it ends inside an element"),
                "{name} - {cut}: {e}"
            );
        }
    }
    // A JPEG whose frame is not the slice's size, and one that is not
    // lossless: found from its frame header, before anything is decoded.
    let jpeg = file("jpeg_sv1_16");
    let sof = jpeg.windows(2).position(|w| w == [0xff, 0xc3]).expect("a lossless frame header");
    let mut wide = jpeg.clone();
    wide[sof + 7..sof + 9].copy_from_slice(&60000u16.to_be_bytes());
    let e = error_of(&wide);
    assert!(e.contains("a frame of 60000 x 10 pixels") && e.contains("the slice is 12 x 10"), "{e}");
    let mut lossy = jpeg.clone();
    lossy[sof + 1] = 0xc1;
    assert!(error_of(&lossy).contains("not lossless"));
    // An RLE header with segments for another sample size.
    let rle = file("rle_16");
    let header = rle.windows(8).position(|w| w == [2, 0, 0, 0, 64, 0, 0, 0]).expect("the RLE header");
    let mut three = rle.clone();
    three[header] = 3;
    let e = error_of(&three);
    assert!(e.contains("3 segments, where 16-bit greyscale has 2"), "{e}");
    // A segment past the frame's end, and one that decodes short.
    let mut past = rle.clone();
    past[header + 8..header + 12].copy_from_slice(&5000u32.to_le_bytes());
    let e = error_of(&past);
    assert!(e.contains("bad RLE pixels: segment 0 at bytes 64 to 5000 of"), "{e}");
    let mut short = rle.clone();
    short[header + 8..header + 12].copy_from_slice(&70u32.to_le_bytes());
    let e = error_of(&short);
    assert!(e.contains("bad RLE pixels: segment 0 decodes to") && e.contains("120 expected"), "{e}");
    // JPEG 2000: a codestream whose SIZ marker gives another size, more
    // components or thousands of tiles is refused before it is decoded; a
    // damaged one is an error of the decoder's, never a panic.
    let j2k = file("j2k_16");
    let siz = j2k.windows(4).position(|w| w == [0xff, 0x4f, 0xff, 0x51]).expect("a JPEG 2000 codestream");
    let mut wide = j2k.clone();
    wide[siz + 8..siz + 12].copy_from_slice(&60000u32.to_be_bytes());
    let e = error_of(&wide);
    assert!(e.contains("bad JPEG 2000 pixels: a frame of 60000 x 10 pixels") && e.contains("slice is 12 x 10"), "{e}");
    let mut many = j2k.clone();
    many[siz + 8..siz + 16].copy_from_slice(&[0, 0, 0x10, 0, 0, 0, 0x10, 0]);
    many[siz + 16..siz + 24].copy_from_slice(&[0, 0, 0x0f, 0xf4, 0, 0, 0x0f, 0xf6]);
    many[siz + 24..siz + 32].copy_from_slice(&[0, 0, 0, 1, 0, 0, 0, 1]);
    let e = error_of(&many);
    assert!(e.contains("bad JPEG 2000 pixels: 16777216 tiles (at most 4096"), "{e}");
    let mut signed8 = j2k.clone();
    signed8[siz + 42] = 0x90; // 17 bits, signed
    assert!(error_of(&signed8).contains("17-bit samples in 16 bits allocated"));
    let end = j2k.windows(2).rposition(|w| w == [0xff, 0xd9]).expect("the end of the codestream");
    for at in (siz + 45..end).step_by(3) {
        let mut flipped = j2k.clone();
        flipped[at] ^= 0x5a;
        let _ = read_volume_bytes(&flipped, Format::Dicom, &limits);
    }
    // A codestream wrapped in a JP2 file (which DICOM says not to send) is
    // found in its box and read; a JP2 file without one is an error.
    let item = siz - 8;
    assert_eq!(j2k[item..item + 4], [0xfe, 0xff, 0x00, 0xe0], "the fragment's item");
    let len = u32::from_le_bytes(j2k[item + 4..item + 8].try_into().unwrap()) as usize;
    let codestream = &j2k[siz..siz + len];
    let jp2 = |boxes: &[(&[u8; 4], &[u8])]| {
        let mut out = vec![0, 0, 0, 12, b'j', b'P', b' ', b' ', 0x0d, 0x0a, 0x87, 0x0a];
        for (kind, data) in boxes {
            out.extend(((8 + data.len()) as u32).to_be_bytes());
            out.extend(*kind);
            out.extend(*data);
        }
        if out.len() % 2 == 1 {
            out.push(0);
        }
        let mut file = j2k[..item + 4].to_vec();
        file.extend((out.len() as u32).to_le_bytes());
        file.extend(out);
        file.extend(&j2k[siz + len..]);
        file
    };
    let wrapped = jp2(&[(b"ftyp", &b"jp2 \0\0\0\0jp2 "[..]), (b"jp2c", codestream)]);
    std::fs::write(&bad, &wrapped).unwrap();
    let v = read_volume(&bad, &limits).unwrap();
    // (The file alone in its folder: one slice, the series' third.)
    let twin = read_volume(&compressed("raw_16"), &limits).unwrap().samples.to_f32();
    let plane = COLUMNS * ROWS;
    assert_eq!(v.samples.to_f32(), twin[2 * plane..3 * plane], "the JP2-wrapped slice");
    let e = error_of(&jp2(&[(b"ftyp", &b"jp2 \0\0\0\0jp2 "[..]), (b"xml ", codestream)]));
    assert!(e.contains("bad JPEG 2000 pixels: a JP2 file without its codestream"), "{e}");
    // A slice over the memory limit is refused before it is decoded.
    std::fs::write(&bad, &jpeg).unwrap();
    let e = err_of(read_volume(&bad, &ReadLimits { max_voxel_bytes: 200 }));
    assert!(e.contains("memory limit"), "{e}");
}

#[test]
fn another_series_in_a_refused_syntax_is_passed_over_or_listed() {
    let tmp = tempfile::tempdir().unwrap();
    let limits = ReadLimits::default();
    let folder = tmp.path().join("mixed");
    std::fs::create_dir(&folder).unwrap();
    for k in 0..SLICES {
        let name = format!("slice{k}.dcm");
        std::fs::copy(compressed("jpeg_sv1_16").join(&name), folder.join(name)).unwrap();
    }
    // A slice of the 8-bit series, said to be JPEG-LS (22 characters where
    // RLE's UID and its padding take 20).
    let mut other = std::fs::read(compressed("rle_8").join("slice0.dcm")).unwrap();
    let rle = b"1.2.840.10008.1.2.5\0";
    let at = other.windows(rle.len()).position(|w| w == rle).expect("the transfer syntax");
    let jpeg_ls = b"1.2.840.10008.1.2.4.80";
    other[at - 2..at].copy_from_slice(&(jpeg_ls.len() as u16).to_le_bytes());
    other.splice(at..at + rle.len(), jpeg_ls.iter().copied());
    std::fs::write(folder.join("scout.dcm"), other).unwrap();
    let twin = read_volume(&compressed("raw_16"), &limits).unwrap();
    let v = read_volume(&folder.join("slice4.dcm"), &limits).unwrap();
    assert_eq!((v.dims, v.samples), (twin.dims, twin.samples));
    // The folder alone does not say which: both series are listed, the
    // refused one with its syntax.
    let e = err_of(read_volume(&folder, &limits));
    assert!(e.contains("holds 2 DICOM series") && e.contains("(7 slices, e.g. "), "{e}");
    assert!(e.contains("(1 slice, e.g. ") && e.contains("scout.dcm; not read: compressed pixel data (JPEG-LS)"), "{e}");
    // A folder of that series alone: its error.
    let alone = tmp.path().join("alone");
    std::fs::create_dir(&alone).unwrap();
    std::fs::copy(folder.join("scout.dcm"), alone.join("scout.dcm")).unwrap();
    let e = err_of(read_volume(&alone, &limits));
    assert!(e.contains("scout.dcm") && e.contains("JPEG-LS") && e.contains("is not supported: convert"), "{e}");
}

/// The multi-frame files of tests/data/dicom-enhanced (made by its make.py
/// with highdicom: Legacy Converted Enhanced CT Images of the raw series,
/// frames in reverse order, rescale in the shared functional groups), each
/// in a folder of its own: `raw_16`, `jpeg_8`, `rle_16`, `jpeg_split_16`...
fn enhanced(variant: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dicom-enhanced").join(variant).join("mf.dcm")
}

#[test]
fn a_multi_frame_image_reads_as_the_series_it_was_made_from() {
    let limits = ReadLimits::default();
    // Uncompressed; JPEG lossless a fragment a frame (no offset table),
    // RLE (with one), and JPEG frames in two fragments without and with an
    // offset table.
    let variants = [
        ("raw_16", "uncompressed"),
        ("raw_8", "uncompressed"),
        ("jpeg_16", "JPEG lossless"),
        ("jpeg_8", "JPEG lossless"),
        ("rle_16", "RLE lossless"),
        ("rle_8", "RLE lossless"),
        ("j2k_16", "JPEG 2000 lossless"),
        ("j2k_8", "JPEG 2000 lossless"),
        ("jpeg_split_16", "JPEG lossless"),
        ("jpeg_bot_16", "JPEG lossless"),
    ];
    for (variant, coding) in variants {
        let bits = &variant[variant.len() - 2..].trim_start_matches('_');
        let twin = read_volume(&compressed(&format!("raw_{bits}")), &limits).unwrap();
        let v = read_volume(&enhanced(variant), &limits).unwrap();
        assert_eq!((v.dims, v.spacing), (twin.dims, twin.spacing), "{variant}");
        assert_eq!(v.samples, twin.samples, "{variant}");
        let source = v.meta.source.unwrap_or_default();
        assert!(source.contains(&format!("7 slices, {coding}, multi-frame")), "{variant}: {source}");
    }
    // Damaged: two frames at one place (frame 1 moved onto frame 2's),
    // more frames said than there are, a memory limit; each error names the
    // file and, where one is to blame, the frames.
    let tmp = tempfile::tempdir().unwrap();
    let good = std::fs::read(enhanced("raw_16")).unwrap();
    let file = tmp.path().join("mf.dcm");
    let read = |bytes: &[u8], limits: &ReadLimits| {
        std::fs::write(&file, bytes).unwrap();
        err_of(read_volume(&file, limits))
    };
    let e = read(&patched(&good, b"-5.0\\-7.0\\25.0", b"-5.0\\-7.0\\22.5"), &limits);
    assert!(e.contains("mf.dcm: mf.dcm frame 1 and mf.dcm frame 2 lie at one position"), "{e}");
    let e = read(&patched(&good, b"(\x00\x08\x00IS\x02\x007 ", b"(\x00\x08\x00IS\x02\x009 "), &limits);
    assert!(e.contains("mf.dcm") && e.contains("9 frames, but 7 per-frame functional groups"), "{e}");
    let e = read(&patched(&good, b"(\x00\x10\x00US\x02\x00\x0a\x00", b"(\x00\x10\x00US\x02\x00\x0b\x00"), &limits);
    assert!(e.contains("mf.dcm") && e.contains("Pixel Data holds") && e.contains("12 x 11 pixels"), "{e}");
    let e = read(&good, &ReadLimits { max_voxel_bytes: 1000 });
    assert!(e.contains("mf.dcm") && e.contains("memory limit"), "{e}");
    for cut in (0..good.len()).step_by(5) {
        assert!(read_volume_bytes(&good[..cut], Format::Dicom, &limits).is_err());
    }
    // An offset table that does not fit the fragments: its first offset
    // moved off the first fragment, or the table cut short.
    let bot = std::fs::read(enhanced("jpeg_bot_16")).unwrap();
    // Pixel Data (7FE0,0010) OB of undefined length, then the table's item.
    let pixel_data = [0xe0, 0x7f, 0x10, 0x00, b'O', b'B', 0, 0, 0xff, 0xff, 0xff, 0xff];
    let table_at = bot.windows(12).position(|w| w == pixel_data).expect("the Pixel Data") + 12 + 8;
    assert_eq!(bot[table_at - 4..table_at], [28, 0, 0, 0], "an offset table of 7 frames");
    let mut moved = bot.clone();
    moved[table_at] = 2;
    let e = err_of(read_volume_bytes(&moved, Format::Dicom, &limits));
    assert!(e.contains("frame 1's offset 2 starts no fragment"), "{e}");
    let mut short = bot.clone();
    short[table_at - 4] = 24;
    let e = err_of(read_volume_bytes(&short, Format::Dicom, &limits));
    assert!(e.contains("bad"), "{e}");
    // A JPEG frame split so that a fragment starting a frame is damaged:
    // the frames cannot be told apart, an error.
    let split = std::fs::read(enhanced("jpeg_split_16")).unwrap();
    let soi = split
        .windows(10)
        .position(|w| w[..8] == [0xfe, 0xff, 0x00, 0xe0, w[4], w[5], w[6], w[7]] && w[8..] == [0xff, 0xd8]);
    let mut damaged = split.clone();
    let first_soi = soi.expect("a fragment starting a JPEG frame") + 8;
    damaged[first_soi + 1] = 0x00;
    let e = err_of(read_volume_bytes(&damaged, Format::Dicom, &limits));
    assert!(e.contains("do not split into 7 frames"), "{e}");
}
