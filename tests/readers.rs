//! Volume and colour-table readers: small files written by the tests, the
//! real files of ../shared/data, and malformed input.

mod common;
use common::{data_dir, gzip};
use surfcast::io::colors::{parse_itksnap, parse_mricron_lut, read_color_table};
use surfcast::io::nifti;
use surfcast::io::{read_volume, read_volume_bytes, scn, Format};
use surfcast::labels::LabelVolume;
use surfcast::volume::{Dims, ReadLimits, Samples, Volume};

fn limits() -> ReadLimits {
    ReadLimits::default()
}

fn scn_bytes(vol: &Volume) -> Vec<u8> {
    let mut out = Vec::new();
    scn::write(&mut out, vol).unwrap();
    out
}

fn err_of<T>(r: anyhow::Result<T>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn scn_round_trips_8_16_32_bits_plain_and_gzip() {
    let dims = Dims::new(3, 4, 5);
    let n = dims.len();
    // First voxels 0x0a and 0x20: the reader must take exactly one '\n'
    // after the bits line.
    let u8s: Vec<u8> = (0..n).map(|i| [0x0a, 0x20, 7, 200][i % 4]).collect();
    let u16s: Vec<u16> = (0..n).map(|i| (i * 977 % 65536) as u16 | 0x0a).collect();
    let i32s: Vec<i32> = (0..n).map(|i| i as i32 * 100_003 - 3_000_000).collect();
    for samples in [Samples::U8(u8s), Samples::U16(u16s), Samples::I32(i32s)] {
        let vol = Volume::new(dims, [0.5, 0.75, 1.5], samples);
        let bytes = scn_bytes(&vol);
        for (format, data) in [(Format::Scn { gzip: false }, bytes.clone()), (Format::Scn { gzip: true }, gzip(&bytes))]
        {
            let back = read_volume_bytes(&data, format, &limits()).unwrap();
            assert_eq!(back.dims, dims);
            assert_eq!(back.spacing, [0.5, 0.75, 1.5]);
            assert_eq!(back.samples, vol.samples, "{format:?}");
        }
    }
}

#[test]
fn scn_from_disk_names_the_file_in_errors() {
    let dir = tempfile::tempdir().unwrap();
    let vol = Volume::new(Dims::new(4, 4, 4), [1.0; 3], Samples::U8(vec![1; 64]));
    let bytes = scn_bytes(&vol);
    let good = dir.path().join("good.scn");
    std::fs::write(&good, &bytes).unwrap();
    assert_eq!(read_volume(&good, &limits()).unwrap().samples, vol.samples);
    let gz = dir.path().join("good.scn.gz");
    std::fs::write(&gz, gzip(&bytes)).unwrap();
    assert_eq!(read_volume(&gz, &limits()).unwrap().samples, vol.samples);
    let cut = dir.path().join("cut.scn");
    std::fs::write(&cut, &bytes[..bytes.len() - 5]).unwrap();
    let e = err_of(read_volume(&cut, &limits()));
    assert!(e.contains("cut.scn") && e.contains("truncated"), "{e}");
    let e = err_of(read_volume(&dir.path().join("missing.scn"), &limits()));
    assert!(e.contains("missing.scn") && e.contains("cannot open"), "{e}");
    let e = err_of(read_volume(&dir.path().join("volume.raw"), &limits()));
    assert!(e.contains("volume.raw") && e.contains("unknown volume format"), "{e}");
}

#[test]
fn malformed_scn_headers_are_errors() {
    let body = vec![0u8; 64];
    let case = |header: &str| {
        let mut b = header.as_bytes().to_vec();
        b.extend_from_slice(&body);
        err_of(read_volume_bytes(&b, Format::Scn { gzip: false }, &limits()))
    };
    assert!(case("SNC\n4 4 4\n1 1 1\n8\n").contains("not an SCN file"));
    assert!(case("SCN\n4 4\n1 1 1\n8\n").contains("three numbers"));
    assert!(case("SCN\n4 -4 4\n1 1 1\n8\n").contains("out of range"));
    assert!(case("SCN\n4 0 4\n1 1 1\n8\n").contains("out of range"));
    assert!(case("SCN\n4 4 4\n1 0 1\n8\n").contains("finite positive"));
    assert!(case("SCN\n4 4 4\n1 NaN 1\n8\n").contains("finite positive"));
    assert!(case("SCN\n4 4 4\n1 1 1\n12\n").contains("unsupported SCN bits 12"));
    assert!(case("SCN\n4 4 4\n1 1 1\n16\n").contains("truncated"));
    assert!(case("SCN\n4 4 2\n1 1 1\n8\n").contains("more voxel data"));
    assert!(case("SCN\n4 4 4\n1 1 1").contains("truncated in the header"));
    // Absurd sizes fail on the header, before any allocation.
    assert!(case("SCN\n65536 65536 65536\n1 1 1\n32\n").contains("memory limit"));
    assert!(case("SCN\n99999999999 1 1\n1 1 1\n8\n").contains("out of range"));
    // A compressed stream whose header lies about its size.
    let lie = gzip(b"SCN\n4000 4000 50\n1 1 1\n8\n\x01\x02\x03");
    let e = err_of(read_volume_bytes(&lie, Format::Scn { gzip: true }, &limits()));
    assert!(e.contains("truncated"), "{e}");
    // Not gzip at all.
    let e = err_of(read_volume_bytes(b"SCN\n1 1 1\n1 1 1\n8\n\x00", Format::Scn { gzip: true }, &limits()));
    assert!(!e.is_empty());
}

#[test]
fn memory_limit_is_settable() {
    let vol = Volume::new(Dims::new(64, 64, 64), [1.0; 3], Samples::U16(vec![1; 64 * 64 * 64]));
    let bytes = scn_bytes(&vol);
    let small = ReadLimits { max_voxel_bytes: 100_000 };
    assert!(err_of(read_volume_bytes(&bytes, Format::Scn { gzip: false }, &small)).contains("memory limit"));
    assert!(read_volume_bytes(&bytes, Format::Scn { gzip: false }, &limits()).is_ok());
}

/// A 4 x 5 x 6 uint8 volume with one marked voxel, written with `affine`.
/// A file's bytes, not its name, say whether it is gzipped: a gzipped
/// NIfTI, SCN or MGH named without .gz, and a plain one named with it,
/// read as the same volume, with a warning.
#[test]
fn compression_follows_the_bytes_not_the_name() {
    let dir = tempfile::tempdir().unwrap();
    let nii = marked_nifti([[-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]], [1, 2, 3]);
    let vol = Volume::new(Dims::new(4, 4, 4), [1.0; 3], Samples::U8((0..64).collect()));
    let scn = scn_bytes(&vol);
    for (plain, gz, bytes) in [("a.nii", "a.nii.gz", &nii), ("b.scn", "b.scn.gz", &scn)] {
        std::fs::write(dir.path().join(plain), bytes).unwrap();
        let want = read_volume(&dir.path().join(plain), &limits()).unwrap();
        assert!(want.meta.warnings.is_empty(), "{:?}", want.meta.warnings);
        for (name, data, what) in [(plain, gzip(bytes), "gzip-compressed"), (gz, bytes.to_vec(), "not compressed")] {
            let path = dir.path().join(format!("renamed-{name}"));
            std::fs::write(&path, data).unwrap();
            let got = read_volume(&path, &limits()).unwrap();
            assert_eq!((got.dims, &got.samples, got.spacing), (want.dims, &want.samples, want.spacing), "{name}");
            assert!(got.meta.warnings.iter().any(|w| w.contains(what)), "{name}: {:?}", got.meta.warnings);
        }
    }
}

fn marked_nifti(affine: [[f32; 4]; 3], marker: [usize; 3]) -> Vec<u8> {
    let d = [4usize, 5, 6];
    let mut data = vec![0u8; 120];
    data[marker[0] + d[0] * (marker[1] + d[1] * marker[2])] = 9;
    nifti::write_bytes(d, affine, 2, &data)
}

fn marker_of(vol: &Volume) -> [usize; 3] {
    let Samples::U8(v) = &vol.samples else { panic!("uint8 expected") };
    let i = v.iter().position(|&x| x == 9).unwrap();
    let d = vol.dims;
    [i % d.nx, (i / d.nx) % d.ny, i / (d.nx * d.ny)]
}

#[test]
fn nifti_is_reoriented_to_lps() {
    let marker = [1, 2, 3];
    // RAS identity: i goes right, j anterior; LPS wants both reversed.
    let v = read_volume_bytes(
        &marked_nifti([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]], marker),
        Format::Nifti { gzip: false },
        &limits(),
    )
    .unwrap();
    assert_eq!(v.dims, Dims::new(4, 5, 6));
    assert_eq!(marker_of(&v), [4 - 1 - 1, 5 - 1 - 2, 3]);
    // Already LPS (x flipped, y flipped in RAS terms), anisotropic.
    let v = read_volume_bytes(
        &marked_nifti([[-0.5, 0.0, 0.0, 0.0], [0.0, -2.0, 0.0, 0.0], [0.0, 0.0, 3.0, 0.0]], marker),
        Format::Nifti { gzip: true }.into_plain(),
        &limits(),
    )
    .unwrap();
    assert_eq!(marker_of(&v), marker);
    assert_eq!(v.spacing, [0.5, 2.0, 3.0]);
    // Permuted: i is superior, j is left, k is posterior (a sagittal-ish stack).
    let aff = [[0.0, -1.5, 0.0, 0.0], [0.0, 0.0, -2.5, 0.0], [1.0, 0.0, 0.0, 0.0]];
    let v = read_volume_bytes(&gzip(&marked_nifti(aff, marker)), Format::Nifti { gzip: true }, &limits()).unwrap();
    assert_eq!(v.dims, Dims::new(5, 6, 4));
    assert_eq!(v.spacing, [1.5, 2.5, 1.0]);
    assert_eq!(marker_of(&v), [2, 3, 1]);
}

/// A file without an sform, its pixdim set: (sform_code, qform_code) 0 or
/// the qform's identity rotation.
fn nifti_by_pixdim(pixdim: [f32; 3], qform: bool, marker: [usize; 3]) -> Vec<u8> {
    let mut b = marked_nifti([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]], marker);
    b[252..254].copy_from_slice(&(qform as i16).to_le_bytes());
    b[254..256].copy_from_slice(&0i16.to_le_bytes());
    for (i, p) in pixdim.iter().enumerate() {
        b[80 + 4 * i..84 + 4 * i].copy_from_slice(&p.to_le_bytes());
    }
    b
}

#[test]
fn nifti_voxel_sizes_read_as_niftilib_reads_them() {
    let marker = [1, 2, 3];
    let fmt = Format::Nifti { gzip: false };
    // No transform: pixdim alone, in RAS. A zero size is 1 mm, said once;
    // a negative one flips its axis (x towards the left, as LPS has it).
    let v = read_volume_bytes(&nifti_by_pixdim([-1.0, 0.0, 2.5], false, marker), fmt, &limits()).unwrap();
    assert_eq!(v.spacing, [1.0, 1.0, 2.5]);
    assert_eq!(marker_of(&v), [1, 5 - 1 - 2, 3]);
    assert_eq!(v.meta.warnings, ["pixdim[2] is 0: read as 1 mm"]);
    let v = read_volume_bytes(&nifti_by_pixdim([1.0, 1.0, f32::NAN], false, marker), fmt, &limits()).unwrap();
    assert_eq!(v.spacing, [1.0; 3]);
    assert_eq!(marker_of(&v), [4 - 1 - 1, 5 - 1 - 2, 3]);
    assert_eq!(v.meta.warnings, ["pixdim[3] is NaN: read as 1 mm"]);
    // With a qform, a negative size is its magnitude: no flip.
    let v = read_volume_bytes(&nifti_by_pixdim([-2.0, 1.0, 1.5], true, marker), fmt, &limits()).unwrap();
    assert_eq!(v.spacing, [2.0, 1.0, 1.5]);
    assert_eq!(marker_of(&v), [4 - 1 - 1, 5 - 1 - 2, 3]);
    assert_eq!(v.meta.warnings, ["pixdim[1] is -2: read as 2 mm"]);
    // Well-formed sizes say nothing.
    let v = read_volume_bytes(&nifti_by_pixdim([0.5, 1.0, 1.5], true, marker), fmt, &limits()).unwrap();
    assert_eq!(v.spacing, [0.5, 1.0, 1.5]);
    assert!(v.meta.warnings.is_empty());
}

trait Plain {
    fn into_plain(self) -> Format;
}
impl Plain for Format {
    fn into_plain(self) -> Format {
        match self {
            Format::Nifti { .. } => Format::Nifti { gzip: false },
            Format::Scn { .. } => Format::Scn { gzip: false },
            other => other,
        }
    }
}

#[test]
fn nifti_data_types_and_scaling() {
    let id = [[-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]];
    let vals: Vec<f32> = (0..8).map(|i| i as f32).collect();
    let f32_bytes: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let v =
        read_volume_bytes(&nifti::write_bytes([2, 2, 2], id, 16, &f32_bytes), Format::Nifti { gzip: false }, &limits())
            .unwrap();
    assert_eq!(v.samples, Samples::F32(vals.clone()));
    // Integer-valued floats are labels; fractional ones are not.
    assert_eq!(LabelVolume::from_volume(&v).unwrap().to_vec(), (0..8).collect::<Vec<u16>>());
    let frac: Vec<u8> = vals.iter().flat_map(|v| (v + 0.5).to_le_bytes()).collect();
    let v = read_volume_bytes(&nifti::write_bytes([2, 2, 2], id, 16, &frac), Format::Nifti { gzip: false }, &limits())
        .unwrap();
    assert!(err_of(LabelVolume::from_volume(&v)).contains("not an integer"));
    // int16 with negative values and uint16.
    let i16s: Vec<u8> = (0..8i16).flat_map(|v| (v - 4).to_le_bytes()).collect();
    let v = read_volume_bytes(&nifti::write_bytes([2, 2, 2], id, 4, &i16s), Format::Nifti { gzip: false }, &limits())
        .unwrap();
    assert_eq!(v.samples, Samples::I16((0..8).map(|v| v - 4).collect()));
    // scl_slope and scl_inter apply.
    let mut b = nifti::write_bytes([2, 2, 2], id, 2, &[0, 1, 2, 3, 4, 5, 6, 7]);
    b[112..116].copy_from_slice(&2.0f32.to_le_bytes());
    b[116..120].copy_from_slice(&10.0f32.to_le_bytes());
    let v = read_volume_bytes(&b, Format::Nifti { gzip: false }, &limits()).unwrap();
    assert_eq!(v.samples, Samples::F32((0..8).map(|x| x as f32 * 2.0 + 10.0).collect()));
    // Big-endian files read the same.
    let mut be = nifti::write_bytes([2, 2, 2], id, 512, &(0..8u16).flat_map(|v| v.to_be_bytes()).collect::<Vec<u8>>());
    be[0..4].copy_from_slice(&348i32.to_be_bytes());
    for at in (40..56).step_by(2).chain([70, 72, 254]) {
        be.swap(at, at + 1);
    }
    for at in (76..112).step_by(4).chain((280..328).step_by(4)) {
        be[at..at + 4].reverse();
    }
    let v = read_volume_bytes(&be, Format::Nifti { gzip: false }, &limits()).unwrap();
    assert_eq!(v.samples, Samples::U16((0..8).collect()));
}

#[test]
fn malformed_nifti_is_an_error() {
    let id = [[-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]];
    let good = nifti::write_bytes([4, 4, 4], id, 2, &[1u8; 64]);
    let fmt = Format::Nifti { gzip: false };
    let e = |b: &[u8]| err_of(read_volume_bytes(b, fmt, &limits()));
    assert!(e(&good[..200]).contains("348-byte"));
    assert!(e(&good[..good.len() - 1]).contains("truncated"));
    let mut b = good.clone();
    b[0] = 0;
    assert!(e(&b).contains("sizeof_hdr"));
    let mut b = good.clone();
    b[70..72].copy_from_slice(&128i16.to_le_bytes());
    let msg = e(&b);
    assert!(
        msg.contains("unsupported NIfTI datatype code 128 (RGB24, a colour image)") && msg.contains("float32"),
        "{msg}"
    );
    let mut b = good.clone();
    b[344..348].copy_from_slice(b"ni1\0");
    assert!(e(&b).contains("two-file NIfTI (magic ni1)") && e(&b).contains(".img file beside it"));
    // Three volumes said, one there.
    let mut b = good.clone();
    b[40..42].copy_from_slice(&4i16.to_le_bytes());
    b[48..50].copy_from_slice(&3i16.to_le_bytes());
    assert!(e(&b).contains("truncated") && e(&b).contains("4 x 4 x 4 voxels x 3 volumes"), "{}", e(&b));
    let mut b = good.clone();
    b[42..44].copy_from_slice(&(-5i16).to_le_bytes());
    assert!(e(&b).contains("out of range"));
    let mut b = good.clone();
    b[280..284].copy_from_slice(&0f32.to_le_bytes());
    b[296..300].copy_from_slice(&0f32.to_le_bytes());
    b[312..316].copy_from_slice(&0f32.to_le_bytes());
    assert!(e(&b).contains("zero length"));
    let mut b = good.clone();
    b[108..112].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(e(&b).contains("vox_offset"));
    let mut b = good.clone();
    b[42..44].copy_from_slice(&i16::MAX.to_le_bytes());
    b[44..46].copy_from_slice(&i16::MAX.to_le_bytes());
    b[46..48].copy_from_slice(&i16::MAX.to_le_bytes());
    assert!(e(&b).contains("memory limit"));
}

#[test]
fn color_tables() {
    let text = "# ITK-SNAP Label Description File\n    0     0    0    0        0  0  0    \"Clear Label\"\n    1   255    0    0        1  1  1    \"Skin\"\n    2   10  20  30  1 0 1 \"Bone, cortical\"\n";
    let t = parse_itksnap(text).unwrap();
    assert_eq!(t.len(), 3);
    assert_eq!(t[1].name.as_deref(), Some("Skin"));
    assert_eq!(t[2].color, Some([10, 20, 30]));
    assert!(!t[2].visible);
    assert!(err_of(parse_itksnap("1 2 3\n")).contains("line 1"));
    assert!(err_of(parse_itksnap("1 300 0 0 1 1 1 \"x\"\n")).contains("outside 0..255"));
    assert!(err_of(parse_itksnap("1 1 1 1 1 1 1 \"unterminated\n")).contains("unterminated"));
    assert!(err_of(parse_mricron_lut(&[0; 700], &[])).contains("768"));
    let mut lut = vec![0u8; 768];
    lut[5] = 11;
    lut[256 + 5] = 22;
    lut[512 + 5] = 33;
    let t = parse_mricron_lut(&lut, &[(5, "Five".into())]).unwrap();
    assert_eq!(t[4].label, 5);
    assert_eq!(t[4].color, Some([11, 22, 33]));
    assert_eq!(t[5].color, None, "black entries keep the default colour");
    assert_eq!(t[4].name.as_deref(), Some("Five"));
}

#[test]
fn real_files_read_as_documented() {
    let Some(dir) = data_dir() else { return };
    let c = read_volume(&dir.join("cranium_labels.scn"), &limits()).unwrap();
    assert_eq!(c.dims, Dims::new(256, 256, 108));
    assert!((c.spacing[0] - 0.957).abs() < 1e-3 && c.spacing[2] == 1.5);
    assert_eq!(c.samples.type_name(), "uint8");
    assert_eq!(c.samples.range(), (0.0, 2.0));
    let ct = read_volume(&dir.join("cranium_ct.scn"), &limits()).unwrap();
    assert_eq!(ct.dims, c.dims);
    assert_eq!(ct.samples.type_name(), "uint16");
    assert_eq!(ct.samples.range(), (0.0, 4010.0));
    let h = read_volume(&dir.join("headsq_ct.scn"), &limits()).unwrap();
    assert_eq!(h.dims, Dims::new(64, 64, 93));
    assert_eq!(h.spacing, [3.2, 3.2, 1.5]);
    assert_eq!(h.samples.range(), (0.0, 3926.0));
    // The label map is the CT thresholded at the documented HU values.
    let lv = LabelVolume::from_thresholds(&ct, &[1024.0 - 142.0, 1024.0 + 227.0]).unwrap();
    let labels = LabelVolume::from_volume(&c).unwrap();
    let agree = lv.to_vec().iter().zip(&labels.to_vec()).filter(|(a, b)| a == b).count();
    assert!(agree as f64 > 0.99 * lv.labels.len() as f64, "thresholds reproduce the label map ({agree})");
}

#[test]
fn real_atlas_is_oriented_left_posterior_superior() {
    let Some(dir) = data_dir() else { return };
    let v = read_volume(&dir.join("aal.nii.gz"), &limits()).unwrap();
    assert_eq!(v.dims, Dims::new(181, 217, 181));
    assert_eq!(v.spacing, [1.0, 1.0, 1.0]);
    let lv = LabelVolume::from_volume(&v).unwrap();
    let stats = lv.stats();
    assert_eq!(stats.iter().skip(1).filter(|s| s.count > 0).count(), 116);
    let t = read_color_table(&dir.join("aal.nii.lut")).unwrap();
    let name = |l: u32| t.iter().find(|e| e.label == l).and_then(|e| e.name.clone()).unwrap();
    assert_eq!(name(1), "Precentral_L");
    assert_eq!(name(2), "Precentral_R");
    let centroid = |label: u16| {
        let d = lv.dims;
        let mut sum = [0f64; 3];
        let mut n = 0f64;
        for z in 0..d.nz {
            for y in 0..d.ny {
                for x in 0..d.nx {
                    if lv.get(x, y, z) == label {
                        sum[0] += x as f64;
                        sum[1] += y as f64;
                        sum[2] += z as f64;
                        n += 1.0;
                    }
                }
            }
        }
        sum.map(|s| s / n)
    };
    // LPS: x grows towards the left, y towards the back, z upwards.
    let (pre_l, pre_r) = (centroid(1), centroid(2));
    assert!(pre_l[0] > pre_r[0] + 40.0, "left precentral must have larger x: {pre_l:?} vs {pre_r:?}");
    let frontal = centroid(3); // Frontal_Sup_L
    let occipital = centroid(49); // Occipital_Sup_L
    assert_eq!(name(49), "Occipital_Sup_L");
    assert!(occipital[1] > frontal[1] + 40.0, "occipital lies posterior (larger y)");
    let cerebellum = centroid(91); // Cerebelum_Crus1_L
    assert!(name(91).starts_with("Cerebelum"));
    assert!(frontal[2] > cerebellum[2] + 30.0, "frontal lies superior (larger z)");
}

/// A 4D NIfTI (time points, diffusion directions): its first volume is
/// read, as the 3D file of that volume alone reads, with a warning that
/// says how many there are; volumes past the first are never allocated
/// (a gzipped file saying 2^31 of them reads as well).
#[test]
fn a_4d_nifti_reads_its_first_volume() {
    let id = [[-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0]];
    let first: Vec<u8> = (0..60u8).map(|v| v % 3).collect();
    let second = vec![7u8; 60];
    let alone = nifti::write_bytes([3, 4, 5], id, 2, &first);
    let mut four = nifti::write_bytes([3, 4, 5], id, 2, &[first.clone(), second].concat());
    four[40..42].copy_from_slice(&4i16.to_le_bytes());
    four[48..50].copy_from_slice(&2i16.to_le_bytes());
    let fmt = Format::Nifti { gzip: false };
    let (v, v3) =
        (read_volume_bytes(&four, fmt, &limits()).unwrap(), read_volume_bytes(&alone, fmt, &limits()).unwrap());
    assert_eq!((v.dims, v.spacing, &v.samples), (v3.dims, v3.spacing, &v3.samples), "the first volume, as alone");
    assert!(
        v.meta.warnings.iter().any(|w| w.contains("2 volumes (dim[4] = 2): the first is drawn")),
        "{:?}",
        v.meta.warnings
    );
    assert!(v3.meta.warnings.is_empty());
    // Gzipped (no length to check): the first volume is all that is read.
    let mut huge = four.clone();
    huge[48..50].copy_from_slice(&i16::MAX.to_le_bytes());
    huge[50..52].copy_from_slice(&i16::MAX.to_le_bytes());
    huge[40..42].copy_from_slice(&5i16.to_le_bytes());
    let gz = read_volume_bytes(&gzip(&huge), Format::Nifti { gzip: true }, &limits()).unwrap();
    assert_eq!(gz.samples, v3.samples);
    assert!(
        gz.meta.warnings.iter().any(|w| w.contains(&format!("{} volumes", 32767u64 * 32767))),
        "{:?}",
        gz.meta.warnings
    );
    // Uncompressed, the file must hold them all.
    assert!(err_of(read_volume_bytes(&huge, fmt, &limits())).contains("truncated"));
}
