//! The NRRD, Slicer segmentation, FreeSurfer, MetaImage and NIfTI-2 readers
//! and the label names files carry: the tests write the same voxels with the
//! same voxel-to-world transform in every format and variant, and each must
//! read to what the NIfTI-1 reader makes of them (voxels, LPS+ order,
//! spacing). The real atlas re-saved in each format renders to the same ids.

// Per-axis loops over rows and columns index several arrays at once.
#![allow(clippy::needless_range_loop)]

mod common;
use common::{data_dir, gzip};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use surfcast::io::colors::{lut_kind, parse_lut, read_color_table, LutKind};
use surfcast::io::{label_xml, nifti, read_volume, read_volume_bytes, Format};
use surfcast::labels::LabelVolume;
use surfcast::normals::{NormalMethod, Normals};
use surfcast::scene::{load_input, InputOptions, Scene};
use surfcast::view::RenderParams;
use surfcast::volume::{ReadLimits, Volume};

type Affine = [[f64; 4]; 3];

fn limits() -> ReadLimits {
    ReadLimits::default()
}

fn err_of<T>(r: anyhow::Result<T>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => format!("{e:#}"),
    }
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// Element types, by their NIfTI code.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Ty {
    U8,
    I8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Ty {
    fn nifti(self) -> i16 {
        match self {
            Ty::U8 => 2,
            Ty::I8 => 256,
            Ty::I16 => 4,
            Ty::U16 => 512,
            Ty::I32 => 8,
            Ty::U32 => 768,
            Ty::F32 => 16,
            Ty::F64 => 64,
            Ty::I64 => 1024,
            Ty::U64 => 1280,
        }
    }
    fn nrrd(self) -> &'static str {
        match self {
            Ty::U8 => "uchar",
            Ty::I8 => "signed char",
            Ty::I16 => "short",
            Ty::U16 => "unsigned short",
            Ty::I32 => "int",
            Ty::U32 => "uint32",
            Ty::I64 => "int64",
            Ty::U64 => "unsigned long long int",
            Ty::F32 => "float",
            Ty::F64 => "double",
        }
    }
    fn met(self) -> &'static str {
        match self {
            Ty::U8 => "MET_UCHAR",
            Ty::I8 => "MET_CHAR",
            Ty::I16 => "MET_SHORT",
            Ty::U16 => "MET_USHORT",
            Ty::I32 => "MET_INT",
            Ty::U32 => "MET_UINT",
            Ty::F32 => "MET_FLOAT",
            Ty::F64 => "MET_DOUBLE",
            _ => panic!("not a MetaImage type of the issue"),
        }
    }
    fn mgh(self) -> i32 {
        match self {
            Ty::U8 => 0,
            Ty::I32 => 1,
            Ty::F32 => 3,
            Ty::I16 => 4,
            _ => panic!("not an MGH type"),
        }
    }
    fn encode(self, vals: &[u16], be: bool) -> Vec<u8> {
        macro_rules! e {
            ($t:ty) => {
                vals.iter()
                    .flat_map(|&v| if be { (v as $t).to_be_bytes().to_vec() } else { (v as $t).to_le_bytes().to_vec() })
                    .collect()
            };
        }
        match self {
            Ty::U8 => e!(u8),
            Ty::I8 => e!(i8),
            Ty::I16 => e!(i16),
            Ty::U16 => e!(u16),
            Ty::I32 => e!(i32),
            Ty::U32 => e!(u32),
            Ty::I64 => e!(i64),
            Ty::U64 => e!(u64),
            Ty::F32 => e!(f32),
            Ty::F64 => e!(f64),
        }
    }
}

/// Labels 0..=5 in file order, every voxel distinct enough that any wrong
/// permutation or flip shows.
fn labels(sides: [usize; 3]) -> Vec<u16> {
    let n = sides[0] * sides[1] * sides[2];
    (0..n).map(|i| ((i * 7 + i / 5 + i / 31) % 6) as u16).collect()
}

/// RAS identity with anisotropic voxels.
fn ras() -> Affine {
    [[0.5, 0.0, 0.0, 10.0], [0.0, 0.75, 0.0, -3.0], [0.0, 0.0, 2.0, 7.0]]
}
/// FreeSurfer's conformed orientation: i left, j inferior, k anterior.
fn lia() -> Affine {
    [[-1.0, 0.0, 0.0, 128.0], [0.0, 0.0, 1.25, -128.0], [0.0, -1.5, 0.0, 128.0]]
}
/// Oblique: rotated 20 degrees about z and 10 about x, anisotropic.
fn oblique() -> Affine {
    let (a, b) = (20f64.to_radians(), 10f64.to_radians());
    let rz = [[a.cos(), -a.sin(), 0.0], [a.sin(), a.cos(), 0.0], [0.0, 0.0, 1.0]];
    let rx = [[1.0, 0.0, 0.0], [0.0, b.cos(), -b.sin()], [0.0, b.sin(), b.cos()]];
    let s = [0.8, 1.1, 2.5];
    let mut m = [[0.0; 4]; 3];
    for r in 0..3 {
        for c in 0..3 {
            let rot: f64 = (0..3).map(|k| rz[r][k] * rx[k][c]).sum();
            m[r][c] = rot * s[c];
        }
    }
    m[0][3] = -5.0;
    m
}
/// A permuted stack: i superior, j left, k posterior.
fn permuted() -> Affine {
    [[0.0, -1.5, 0.0, 0.0], [0.0, 0.0, -2.5, 0.0], [1.0, 0.0, 0.0, 0.0]]
}

fn col(a: &Affine, c: usize) -> [f64; 3] {
    [a[0][c], a[1][c], a[2][c]]
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The reference: the same voxels and transform, as NIfTI-1 float32 (the
/// writer's sform is float32, so the tests' matrices are exact in it).
fn reference(sides: [usize; 3], vals: &[u16], a: &Affine) -> Volume {
    let aff = a.map(|r| r.map(|v| v as f32));
    let bytes = nifti::write_bytes(sides, aff, 16, &Ty::F32.encode(vals, false));
    read_volume_bytes(&bytes, Format::Nifti { gzip: false }, &limits()).unwrap()
}

fn assert_same(got: &Volume, want: &Volume, what: &str) {
    assert_eq!(got.dims, want.dims, "{what}: dimensions");
    for a in 0..3 {
        assert!(
            (got.spacing[a] - want.spacing[a]).abs() < 1e-4,
            "{what}: spacing {:?} vs {:?}",
            got.spacing,
            want.spacing
        );
    }
    let g = got.samples.to_f32();
    let w = want.samples.to_f32();
    let bad = g.iter().zip(&w).filter(|(a, b)| a != b).count();
    assert_eq!(bad, 0, "{what}: {bad} voxels differ from the NIfTI reading");
}

/// Where a reader places the first voxel (LPS+ order) in the patient, as
/// the NIfTI reading does from the same transform (what `--dose` places a
/// dose grid by).
fn assert_placed_as(got: &Volume, want: &Volume, what: &str) {
    let (Some(g), Some(w)) = (got.meta.origin, want.meta.origin) else {
        panic!("{what}: origin {:?}, the NIfTI reading's {:?}", got.meta.origin, want.meta.origin);
    };
    assert!((0..3).all(|i| (g[i] - w[i]).abs() < 1e-3), "{what}: origin {g:?}, the NIfTI reading's {w:?}");
}

// ---- writers, from the formats' documentation ----

fn nrrd_header(sides: [usize; 3], ty: Ty, a: &Affine, space_lps: bool, enc: &str, be: bool) -> String {
    let mut h = format!(
        "NRRD0004\n# Complete NRRD file format specification at:\n# http://teem.sourceforge.net/nrrd/format.html\ntype: {}\ndimension: 3\n",
        ty.nrrd()
    );
    let space = if space_lps { "left-posterior-superior" } else { "right-anterior-superior" };
    h += &format!("space: {space}\nsizes: {} {} {}\n", sides[0], sides[1], sides[2]);
    let s = if space_lps { [-1.0, -1.0, 1.0] } else { [1.0; 3] };
    let dirs: Vec<String> =
        (0..3).map(|c| format!("({},{},{})", a[0][c] * s[0], a[1][c] * s[1], a[2][c] * s[2])).collect();
    h += &format!("space directions: {}\nkinds: domain domain domain\n", dirs.join(" "));
    h += &format!("endian: {}\nencoding: {enc}\n", if be { "big" } else { "little" });
    h += &format!("space origin: ({},{},{})\n", a[0][3] * s[0], a[1][3] * s[1], a[2][3]);
    h
}

fn nrrd_bytes(sides: [usize; 3], vals: &[u16], ty: Ty, a: &Affine, space_lps: bool, gz: bool, be: bool) -> Vec<u8> {
    let mut out = nrrd_header(sides, ty, a, space_lps, if gz { "gzip" } else { "raw" }, be).into_bytes();
    out.push(b'\n');
    let data = ty.encode(vals, be);
    out.extend(if gz { gzip(&data) } else { data });
    out
}

fn mgh_bytes(sides: [usize; 3], vals: &[u16], ty: Ty, a: &Affine) -> Vec<u8> {
    let mut h = Vec::new();
    for v in [1, sides[0] as i32, sides[1] as i32, sides[2] as i32, 1, ty.mgh(), 0] {
        h.extend(v.to_be_bytes());
    }
    h.extend(1i16.to_be_bytes());
    let size = [0, 1, 2].map(|c| norm(col(a, c)));
    for s in size {
        h.extend((s as f32).to_be_bytes());
    }
    for c in 0..3 {
        for r in 0..3 {
            h.extend(((a[r][c] / size[c]) as f32).to_be_bytes());
        }
    }
    // c_ras: the world position of the centre voxel.
    for r in 0..3 {
        let c: f64 = a[r][3] + (0..3).map(|k| a[r][k] * sides[k] as f64 / 2.0).sum::<f64>();
        h.extend((c as f32).to_be_bytes());
    }
    h.resize(284, 0);
    h.extend(ty.encode(vals, true));
    // The optional tail FreeSurfer writes (TR, flip angle, TE, TI, FoV).
    h.extend([0u8; 20]);
    h
}

/// MetaImage header; `data` is `LOCAL` or a file name.
fn mha_header(sides: [usize; 3], ty: Ty, a: &Affine, compressed: bool, msb: bool, data: &str) -> String {
    let size = [0, 1, 2].map(|c| norm(col(a, c)));
    // TransformMatrix: the LPS direction of axis 0, then 1, then 2.
    let mut tm = Vec::new();
    for c in 0..3 {
        let d = col(a, c);
        tm.extend([-d[0] / size[c], -d[1] / size[c], d[2] / size[c]]);
    }
    let tm: Vec<String> = tm.iter().map(|v| v.to_string()).collect();
    format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = {}\nCompressedData = {}\nTransformMatrix = {}\nOffset = {} {} {}\nCenterOfRotation = 0 0 0\nAnatomicalOrientation = RAI\nElementSpacing = {} {} {}\nDimSize = {} {} {}\nElementType = {}\nElementDataFile = {data}\n",
        if msb { "True" } else { "False" },
        if compressed { "True" } else { "False" },
        tm.join(" "),
        -a[0][3],
        -a[1][3],
        a[2][3],
        size[0],
        size[1],
        size[2],
        sides[0],
        sides[1],
        sides[2],
        ty.met()
    )
}

fn mha_bytes(sides: [usize; 3], vals: &[u16], ty: Ty, a: &Affine, compressed: bool, msb: bool) -> Vec<u8> {
    let mut out = mha_header(sides, ty, a, compressed, msb, "LOCAL").into_bytes();
    let data = ty.encode(vals, msb);
    out.extend(if compressed { zlib(&data) } else { data });
    out
}

/// NIfTI-2, sform only; `ext` is the content of one header extension.
fn nifti2_bytes(sides: [usize; 3], vals: &[u16], ty: Ty, a: &Affine, be: bool, ext: Option<(i32, &[u8])>) -> Vec<u8> {
    let mut h = vec![0u8; 540];
    let put = |h: &mut Vec<u8>, at: usize, b: Vec<u8>| h[at..at + b.len()].copy_from_slice(&b);
    macro_rules! b {
        ($v:expr) => {
            if be {
                $v.to_be_bytes().to_vec()
            } else {
                $v.to_le_bytes().to_vec()
            }
        };
    }
    put(&mut h, 0, b!(540i32));
    put(&mut h, 4, b"n+2\0\r\n\x1a\n".to_vec());
    put(&mut h, 12, b!(ty.nifti()));
    let dim = [3i64, sides[0] as i64, sides[1] as i64, sides[2] as i64, 1, 1, 1, 1];
    for (i, d) in dim.iter().enumerate() {
        put(&mut h, 16 + 8 * i, b!(*d));
    }
    for i in 0..8 {
        let p = if (1..4).contains(&i) { norm(col(a, i - 1)) } else { 1.0 };
        put(&mut h, 104 + 8 * i, b!(p));
    }
    put(&mut h, 176, b!(1.0f64));
    put(&mut h, 348, b!(1i32));
    for r in 0..3 {
        for c in 0..4 {
            put(&mut h, 400 + 32 * r + 8 * c, b!(a[r][c]));
        }
    }
    let mut extension = Vec::new();
    if let Some((code, data)) = ext {
        let size = (8 + data.len()).div_ceil(16) * 16;
        extension.extend(b!(size as i32));
        extension.extend(b!(code));
        extension.extend(data);
        extension.resize(size, 0);
        put(&mut h, 504, b!(nifti::INTENT_LABEL));
    }
    put(&mut h, 168, b!(544 + extension.len() as i64));
    h.extend([ext.is_some() as u8, 0, 0, 0]);
    h.extend(extension);
    h.extend(ty.encode(vals, be));
    h
}

// ---- round trips ----

fn orientations() -> Vec<(&'static str, Affine)> {
    vec![("RAS", ras()), ("LIA", lia()), ("oblique", oblique()), ("permuted", permuted())]
}

#[test]
fn nrrd_round_trips_every_type_both_endians_raw_and_gzip() {
    let sides = [5, 6, 7];
    let vals = labels(sides);
    for (oname, a) in orientations() {
        let want = reference(sides, &vals, &a);
        for ty in [Ty::U8, Ty::I8, Ty::I16, Ty::U16, Ty::I32, Ty::U32, Ty::I64, Ty::U64, Ty::F32, Ty::F64] {
            for (gz, be, lps) in [(false, false, true), (true, true, false), (false, true, false), (true, false, true)]
            {
                let bytes = nrrd_bytes(sides, &vals, ty, &a, lps, gz, be);
                let got = read_volume_bytes(&bytes, Format::Nrrd, &limits()).unwrap();
                let what = format!("NRRD {oname} {ty:?} gzip {gz} big-endian {be} LPS space {lps}");
                assert_same(&got, &want, &what);
                assert_placed_as(&got, &want, &what);
            }
        }
    }
}

#[test]
fn nrrd_detached_and_without_space() {
    let dir = tempfile::tempdir().unwrap();
    let sides = [4, 5, 6];
    let vals = labels(sides);
    let a = lia();
    let want = reference(sides, &vals, &a);
    for (gz, name) in [(false, "vol.raw"), (true, "vol.raw.gz")] {
        let mut h = nrrd_header(sides, Ty::I16, &a, false, if gz { "gzip" } else { "raw" }, true);
        h += &format!("data file: {name}\n");
        let p = dir.path().join(format!("vol{gz}.nhdr"));
        std::fs::write(&p, h).unwrap();
        let data = Ty::I16.encode(&vals, true);
        std::fs::write(dir.path().join(name), if gz { gzip(&data) } else { data }).unwrap();
        assert_same(&read_volume(&p, &limits()).unwrap(), &want, &format!("detached, gzip {gz}"));
    }
    // A missing data file is one clear error naming it.
    let p = dir.path().join("lost.nhdr");
    std::fs::write(&p, nrrd_header(sides, Ty::U8, &a, false, "raw", false) + "data file: nowhere.raw\n").unwrap();
    let e = err_of(read_volume(&p, &limits()));
    assert!(e.contains("lost.nhdr") && e.contains("nowhere.raw") && e.contains("detached"), "{e}");
    // Without space fields the axes are LPS, with `spacings`.
    let mut b = b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 5 6\nspacings: 0.5 1 2\nencoding: raw\n\n".to_vec();
    b.extend(Ty::U8.encode(&vals, false));
    let got = read_volume_bytes(&b, Format::Nrrd, &limits()).unwrap();
    let lps = [[-0.5, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0]];
    assert_same(&got, &reference(sides, &vals, &lps), "no space");
    assert_eq!(got.samples.to_f32(), vals.iter().map(|&v| v as f32).collect::<Vec<_>>(), "LPS axes stay as stored");
    // CRLF line ends, and data at the end of the file (byte skip -1).
    let mut b = b"NRRD0004\r\ntype: uchar\r\ndimension: 3\r\nsizes: 4 5 6\r\nspacings: 0.5 1 2\r\nencoding: raw\r\nbyte skip: -1\r\n\r\nJUNK".to_vec();
    b.extend(Ty::U8.encode(&vals, false));
    assert_same(&read_volume_bytes(&b, Format::Nrrd, &limits()).unwrap(), &reference(sides, &vals, &lps), "CRLF");
}

#[test]
fn mgh_and_mgz_round_trip() {
    let sides = [6, 5, 4];
    let vals = labels(sides);
    for (oname, a) in orientations() {
        let want = reference(sides, &vals, &a);
        for ty in [Ty::U8, Ty::I32, Ty::F32, Ty::I16] {
            let bytes = mgh_bytes(sides, &vals, ty, &a);
            let got = read_volume_bytes(&bytes, Format::Mgh { gzip: false }, &limits()).unwrap();
            assert_same(&got, &want, &format!("MGH {oname} {ty:?}"));
            assert_placed_as(&got, &want, &format!("MGH {oname} {ty:?}"));
            let got = read_volume_bytes(&gzip(&bytes), Format::Mgh { gzip: true }, &limits()).unwrap();
            assert_same(&got, &want, &format!("MGZ {oname} {ty:?}"));
        }
    }
    // Float volumes of integers are label maps.
    let got = read_volume_bytes(&mgh_bytes(sides, &vals, Ty::F32, &lia()), Format::Mgh { gzip: false }, &limits());
    let lv = LabelVolume::from_volume(&got.unwrap()).unwrap();
    assert_eq!(lv.max_label, 5);
    // Without goodRASFlag FreeSurfer's default is LIA at 1 mm.
    let mut b = mgh_bytes(sides, &vals, Ty::U8, &lia());
    b[28..30].copy_from_slice(&0i16.to_be_bytes());
    let unit_lia = [[-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0]];
    let got = read_volume_bytes(&b, Format::Mgh { gzip: false }, &limits()).unwrap();
    assert_same(&got, &reference(sides, &vals, &unit_lia), "MGH without goodRASFlag");
    assert_eq!(got.meta.origin, None, "MGH without goodRASFlag is not placed in the patient");
}

#[test]
fn metaimage_round_trips_mha_and_mhd() {
    let dir = tempfile::tempdir().unwrap();
    let sides = [5, 4, 6];
    let vals = labels(sides);
    for (oname, a) in orientations() {
        let want = reference(sides, &vals, &a);
        for ty in [Ty::U8, Ty::I8, Ty::U16, Ty::I16, Ty::U32, Ty::I32, Ty::F32, Ty::F64] {
            for (compressed, msb) in [(false, false), (true, true), (false, true), (true, false)] {
                let got =
                    read_volume_bytes(&mha_bytes(sides, &vals, ty, &a, compressed, msb), Format::MetaImage, &limits())
                        .unwrap();
                let what = format!("MHA {oname} {ty:?} compressed {compressed} MSB {msb}");
                assert_same(&got, &want, &what);
                assert_placed_as(&got, &want, &what);
            }
        }
        // .mhd with the data beside it.
        let p = dir.path().join(format!("{oname}.mhd"));
        std::fs::write(&p, mha_header(sides, Ty::I16, &a, true, false, &format!("{oname}.zraw"))).unwrap();
        std::fs::write(dir.path().join(format!("{oname}.zraw")), zlib(&Ty::I16.encode(&vals, false))).unwrap();
        assert_same(&read_volume(&p, &limits()).unwrap(), &want, &format!("MHD {oname}"));
    }
    // Without a TransformMatrix, AnatomicalOrientation as ITK writes it:
    // "LAS" means x runs from left to right, y anterior to posterior, z
    // superior to inferior.
    let mut b = format!(
        "ObjectType = Image\nNDims = 3\nDimSize = {} {} {}\nElementSpacing = 1 2 3\nAnatomicalOrientation = LAS\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
        sides[0], sides[1], sides[2]
    )
    .into_bytes();
    b.extend(Ty::U8.encode(&vals, false));
    let las = [[1.0, 0.0, 0.0, 0.0], [0.0, -2.0, 0.0, 0.0], [0.0, 0.0, -3.0, 0.0]];
    let got = read_volume_bytes(&b, Format::MetaImage, &limits()).unwrap();
    assert_same(&got, &reference(sides, &vals, &las), "LAS");
    assert_eq!(got.meta.origin, None, "a MetaImage without an Offset is not placed in the patient");
    // A missing data file is one clear error naming it.
    let p = dir.path().join("lost.mhd");
    std::fs::write(&p, mha_header(sides, Ty::U8, &ras(), false, false, "gone.raw")).unwrap();
    let e = err_of(read_volume(&p, &limits()));
    assert!(e.contains("lost.mhd") && e.contains("gone.raw"), "{e}");
}

#[test]
fn nifti2_round_trips_both_endians() {
    let sides = [4, 6, 5];
    let vals = labels(sides);
    // The reference's own origin, worked out by hand: RAS+ voxels keep
    // their order along z and turn along x and y, so LPS+ voxel 0 is file
    // voxel (3, 5, 0), at RAS (10 + 3 * 0.5, -3 + 5 * 0.75, 7).
    let o = reference(sides, &vals, &ras()).meta.origin.unwrap();
    assert!((o[0] + 11.5).abs() < 1e-6 && (o[1] + 0.75).abs() < 1e-6 && (o[2] - 7.0).abs() < 1e-6, "{o:?}");
    for (oname, a) in orientations() {
        let want = reference(sides, &vals, &a);
        for ty in [Ty::U8, Ty::I8, Ty::I16, Ty::U16, Ty::I32, Ty::U32, Ty::I64, Ty::U64, Ty::F32, Ty::F64] {
            for be in [false, true] {
                let bytes = nifti2_bytes(sides, &vals, ty, &a, be, None);
                let got = read_volume_bytes(&bytes, Format::Nifti { gzip: false }, &limits()).unwrap();
                assert_same(&got, &want, &format!("NIfTI-2 {oname} {ty:?} big-endian {be}"));
                assert_placed_as(&got, &want, &format!("NIfTI-2 {oname} {ty:?} big-endian {be}"));
                let got = read_volume_bytes(&gzip(&bytes), Format::Nifti { gzip: true }, &limits()).unwrap();
                assert_same(&got, &want, &format!("NIfTI-2 gz {oname} {ty:?} big-endian {be}"));
            }
        }
    }
    // The same validation as NIfTI-1.
    let good = nifti2_bytes(sides, &vals, Ty::U8, &ras(), false, None);
    let e = |b: &[u8]| err_of(read_volume_bytes(b, Format::Nifti { gzip: false }, &limits()));
    assert!(e(&good[..300]).contains("540-byte"));
    assert!(e(&good[..good.len() - 1]).contains("truncated"));
    let mut b = good.clone();
    b[4] = b'x';
    assert!(e(&b).contains("NIfTI-2") && e(&b).contains("magic"));
    // Two volumes said (dim[5]), one there.
    let mut b = good.clone();
    b[16..24].copy_from_slice(&5i64.to_le_bytes());
    b[56..64].copy_from_slice(&2i64.to_le_bytes());
    assert!(e(&b).contains("truncated") && e(&b).contains("x 2 volumes"), "{}", e(&b));
    let mut b = good.clone();
    b[24..32].copy_from_slice(&(1i64 << 40).to_le_bytes());
    assert!(e(&b).contains("out of range"));
    let mut b = good.clone();
    b[12..14].copy_from_slice(&32i16.to_le_bytes());
    assert!(e(&b).contains("unsupported NIfTI datatype code 32 (complex64)"), "{}", e(&b));
    b[12..14].copy_from_slice(&999i16.to_le_bytes());
    assert!(e(&b).contains("unsupported NIfTI datatype code 999; supported: uint8"), "{}", e(&b));
    let mut b = good.clone();
    b[168..176].copy_from_slice(&(-8i64).to_le_bytes());
    assert!(e(&b).contains("vox_offset"));
}

// ---- Slicer segmentations ----

/// Two layers over a 6 x 5 x 4 grid, the layer axis first (as Slicer
/// writes): layer 0 holds segments of value 1 and 2, layer 1 a segment of
/// value 1 that overlaps layer 0's value 2 in `overlap` voxels.
fn two_layer_seg(a: &Affine, overlap: bool) -> (Vec<u8>, Vec<u16>) {
    let sides = [6usize, 5, 4];
    let n = 6 * 5 * 4;
    let mut l0 = vec![0u16; n];
    let mut l1 = vec![0u16; n];
    for i in 0..n {
        let x = i % 6;
        if x < 2 {
            l0[i] = 1;
        } else if x < 4 {
            l0[i] = 2;
        } else if (i / 6) % 5 < 3 {
            l1[i] = 1;
        }
    }
    if overlap {
        l1[2] = 1; // on a voxel of layer 0's value 2
        l1[3] = 1;
    }
    // Expected merge: (0,1) -> 1, (0,2) -> 2, (1,1) -> 3; layer 0 wins.
    let merged: Vec<u16> = (0..n)
        .map(|i| {
            if l0[i] != 0 {
                l0[i]
            } else if l1[i] != 0 {
                3
            } else {
                0
            }
        })
        .collect();
    let mut data = Vec::new();
    for i in 0..n {
        data.push(l0[i] as u8);
        data.push(l1[i] as u8);
    }
    let s = [-1.0, -1.0, 1.0];
    let dirs: Vec<String> =
        (0..3).map(|c| format!("({},{},{})", a[0][c] * s[0], a[1][c] * s[1], a[2][c] * s[2])).collect();
    let mut h = format!(
        "NRRD0004\ntype: unsigned char\ndimension: 4\nspace: left-posterior-superior\nsizes: 2 {} {} {}\nspace directions: none {}\nkinds: list domain domain domain\nencoding: gzip\nspace origin: (0,0,0)\n",
        sides[0], sides[1], sides[2], dirs.join(" ")
    );
    for (k, (id, name, color, value, layer)) in [
        ("Segment_1", "liver", "0.866667 0.509804 0.396078", 1, 0),
        ("Segment_2", "spleen", "0.2 0.4 0.6", 2, 0),
        ("Segment_3", "tumour", "0 1 0", 1, 1),
    ]
    .iter()
    .enumerate()
    {
        h += &format!("Segment{k}_ID:={id}\nSegment{k}_Name:={name}\nSegment{k}_Color:={color}\nSegment{k}_LabelValue:={value}\nSegment{k}_Layer:={layer}\nSegment{k}_Extent:=0 5 0 4 0 3\n");
    }
    h += "Segmentation_MasterRepresentation:=Binary labelmap\n\n";
    let mut out = h.into_bytes();
    out.extend(gzip(&data));
    (out, merged)
}

#[test]
fn slicer_segmentation_layers_merge_with_names_and_colours() {
    let dir = tempfile::tempdir().unwrap();
    for (oname, a) in orientations() {
        for overlap in [false, true] {
            let (bytes, merged) = two_layer_seg(&a, overlap);
            let got = read_volume_bytes(&bytes, Format::Nrrd, &limits()).unwrap();
            assert_same(&got, &reference([6, 5, 4], &merged, &a), &format!("seg {oname} overlap {overlap}"));
            assert!(got.meta.label_map);
            assert_eq!(got.meta.warnings.len(), overlap as usize, "{:?}", got.meta.warnings);
            if overlap {
                assert!(got.meta.warnings[0].contains("overlap in 2 voxels"), "{:?}", got.meta.warnings);
            }
            let t = &got.meta.label_table;
            assert_eq!(t.len(), 3);
            assert_eq!((t[0].label, t[0].name.as_deref(), t[0].color), (1, Some("liver"), Some([221, 130, 101])));
            assert_eq!((t[1].label, t[1].name.as_deref(), t[1].color), (2, Some("spleen"), Some([51, 102, 153])));
            assert_eq!((t[2].label, t[2].name.as_deref(), t[2].color), (3, Some("tumour"), Some([0, 255, 0])));
        }
    }
    // Through the loader: the object table carries the names; --colors
    // overrides them.
    let (bytes, _) = two_layer_seg(&ras(), true);
    let p = dir.path().join("s.seg.nrrd");
    std::fs::write(&p, &bytes).unwrap();
    let input = load_input(&InputOptions { input: p.clone(), ..Default::default() }).unwrap();
    let o = |l: u16| input.objects.get(l).unwrap().clone();
    assert_eq!((o(1).name.as_str(), o(1).color), ("liver", [221, 130, 101]));
    assert_eq!((o(3).name.as_str(), o(3).color), ("tumour", [0, 255, 0]));
    let table = dir.path().join("t.txt");
    std::fs::write(&table, "3 1 2 3 1 1 1 \"lesion\"\n").unwrap();
    let input = load_input(&InputOptions { input: p.clone(), colors: Some(table), ..Default::default() }).unwrap();
    let o = |l: u16| input.objects.get(l).unwrap().clone();
    assert_eq!((o(3).name.as_str(), o(3).color), ("lesion", [1, 2, 3]));
    assert_eq!(o(1).name, "liver");
    // The binary: the warning once on stderr, and `info` with names.
    let out = Command::new(env!("CARGO_BIN_EXE_surfcast")).args(["info", p.to_str().unwrap()]).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stderr}");
    assert_eq!(stderr.matches("overlap").count(), 1, "{stderr}");
    assert!(stderr.contains("s.seg.nrrd"), "{stderr}");
    let liver = 2 * 5 * 4;
    assert!(stdout.contains(&format!("     1 liver   {liver} voxels")), "{stdout}");
    assert!(stdout.contains("     3 tumour  "), "{stdout}");
    assert!(stdout.contains("label map"), "{stdout}");
}

#[test]
fn a_single_layer_segmentation_keeps_its_label_values() {
    let sides = [4, 5, 6];
    let vals = labels(sides);
    let mut b = nrrd_header(sides, Ty::U8, &ras(), true, "raw", false).into_bytes();
    b.extend(
        b"Segment0_ID:=a\nSegment0_Name:=kidney\nSegment0_Color:=1 0 0\nSegment0_LabelValue:=4\nSegment0_Layer:=0\n\n",
    );
    b.extend(Ty::U8.encode(&vals, false));
    let v = read_volume_bytes(&b, Format::Nrrd, &limits()).unwrap();
    assert_same(&v, &reference(sides, &vals, &ras()), "one layer");
    assert_eq!(v.meta.label_table.len(), 1);
    assert_eq!((v.meta.label_table[0].label, v.meta.label_table[0].name.as_deref()), (4, Some("kidney")));
}

// ---- label tables in NIfTI extensions, colour tables ----

const CIFTI: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<CIFTI Version="2">
 <Matrix>
  <MatrixIndicesMap AppliesToMatrixDimension="0" IndicesMapToDataType="CIFTI_INDEX_TYPE_LABELS">
   <NamedMap>
    <MapName>organs</MapName>
    <LabelTable>
     <Label Key="0" Red="0" Green="0" Blue="0" Alpha="0">???</Label>
     <Label Key="1" Red="1" Green="0" Blue="0" Alpha="1">liver</Label>
     <Label Key="3" Red="0" Green="0.501961" Blue="1" Alpha="1">left &amp; right kidney</Label>
     <Label Key="4" Red="0.2" Green="0.2" Blue="0.2" Alpha="0">hidden vessel</Label>
    </LabelTable>
   </NamedMap>
  </MatrixIndicesMap>
 </Matrix>
</CIFTI>"#;

#[test]
fn nifti_label_tables_name_the_labels() {
    let t = label_xml::parse(CIFTI).unwrap();
    assert_eq!(t.len(), 4);
    assert_eq!((t[1].label, t[1].name.as_deref(), t[1].color), (1, Some("liver"), Some([255, 0, 0])));
    assert_eq!((t[2].name.as_deref(), t[2].color), (Some("left & right kidney"), Some([0, 128, 255])));
    assert!(!t[3].visible, "alpha 0 starts hidden");
    let caret = "<CaretExtension><LabelTable><Label Key=\"2\" Red=\"0\" Green=\"1\" Blue=\"0\" Alpha=\"1\"><![CDATA[bone]]></Label></LabelTable></CaretExtension>\0\0";
    assert_eq!(label_xml::parse(caret).unwrap()[0].name.as_deref(), Some("bone"));
    for (bad, what) in [
        ("<LabelTable><Label Key=\"x\">a</Label></LabelTable>", "Key"),
        ("<LabelTable><Label Key=\"1\" Red=\"2\">a</Label></LabelTable>", "0..1"),
        ("<LabelTable><Label Key=\"70000\">a</Label></LabelTable>", "65535"),
        ("<LabelTable><Label Key=\"1\">a</Label><Label Key=\"1\">b</Label></LabelTable>", "twice"),
        ("<LabelTable><Label Key=\"1\">a</Label>", "malformed"),
        ("<CIFTI/>", "no LabelTable"),
        ("<!DOCTYPE x [<!ENTITY a \"aaaa\">]><LabelTable/>", "malformed"),
    ] {
        let e = err_of(label_xml::parse(bad));
        assert!(e.contains(what), "{bad}: {e}");
    }
    // In a NIfTI-2 file (CIFTI extension code 32), and NIfTI-1 (Caret, 30).
    let sides = [4, 5, 6];
    let vals = labels(sides);
    let v = read_volume_bytes(
        &nifti2_bytes(sides, &vals, Ty::I16, &lia(), true, Some((32, CIFTI.as_bytes()))),
        Format::Nifti { gzip: false },
        &limits(),
    )
    .unwrap();
    assert_same(&v, &reference(sides, &vals, &lia()), "NIfTI-2 with an extension");
    assert!(v.meta.label_map, "NIFTI_INTENT_LABEL marks a label map");
    assert_eq!(v.meta.label_table, t);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("organs.nii.gz");
    std::fs::write(&p, gzip(&nifti1_with_extension(sides, &vals, 30, CIFTI.as_bytes()))).unwrap();
    let v = read_volume(&p, &limits()).unwrap();
    assert_eq!(v.meta.label_table, t);
    assert_same(&v, &reference(sides, &vals, &ras()), "NIfTI-1 with an extension");
    let input = load_input(&InputOptions { input: p.clone(), ..Default::default() }).unwrap();
    assert_eq!(input.objects.get(3).unwrap().name, "left & right kidney");
    assert_eq!(input.objects.get(3).unwrap().color, [0, 128, 255]);
    assert!(!input.objects.get(4).unwrap().visible);
    assert_eq!(input.objects.get(2).unwrap().name, "label 2", "labels the table lacks keep their default");
    // A broken table is a warning, not a failure.
    let broken = nifti1_with_extension(sides, &vals, 32, b"<LabelTable><Label Key=\"1\">x</Lab");
    let v = read_volume_bytes(&broken, Format::Nifti { gzip: false }, &limits()).unwrap();
    assert!(v.meta.label_table.is_empty() && v.meta.warnings[0].contains("label table"), "{:?}", v.meta.warnings);
}

/// NIfTI-1 (RAS transform of [`ras`]) with one extension.
fn nifti1_with_extension(sides: [usize; 3], vals: &[u16], code: i32, data: &[u8]) -> Vec<u8> {
    let plain = nifti::write_bytes(sides, ras().map(|r| r.map(|v| v as f32)), 4, &Ty::I16.encode(vals, false));
    let size = (8 + data.len()).div_ceil(16) * 16;
    let mut ext = Vec::new();
    ext.extend((size as i32).to_le_bytes());
    ext.extend(code.to_le_bytes());
    ext.extend(data);
    ext.resize(size, 0);
    let mut out = plain[..348].to_vec();
    out[68..70].copy_from_slice(&(nifti::INTENT_LABEL as i16).to_le_bytes());
    out[108..112].copy_from_slice(&((352 + size) as f32).to_le_bytes());
    out.extend([1, 0, 0, 0]);
    out.extend(ext);
    out.extend(&plain[352..]);
    out
}

const FREESURFER_LUT: &str = "#$Id: FreeSurferColorLUT.txt,v 1.70 2011/01/01 $\n\
#No. Label Name:                            R   G   B   A\n\
\n\
0   Unknown                                 0   0   0   0\n\
2   Left-Cerebral-White-Matter              245 245 245 0\n\
3   Left-Cerebral-Cortex                    205 62  78  0\n\
5   Left-Lateral-Ventricle                  120 18  134 255\n";

#[test]
fn freesurfer_and_slicer_colour_tables() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("FreeSurferColorLUT.txt");
    std::fs::write(&p, FREESURFER_LUT).unwrap();
    let t = read_color_table(&p).unwrap();
    assert_eq!(t.len(), 4);
    assert_eq!((t[1].label, t[1].name.as_deref(), t[1].color), (2, Some("Left-Cerebral-White-Matter"), Some([245; 3])));
    assert!(t[1].visible, "FreeSurfer's A is transparency: 0 is opaque");
    assert!(!t[3].visible, "A = 255 is fully transparent");
    // Slicer: A is opacity.
    let slicer = "# Color table file /tmp/organs.ctbl\n# 3 values\n0 Background 0 0 0 0\n1 liver 221 130 101 255\n2 clear 1 2 3 0\n";
    let s = dir.path().join("organs.ctbl");
    std::fs::write(&s, slicer).unwrap();
    let t = read_color_table(&s).unwrap();
    assert_eq!((t[1].name.as_deref(), t[1].color, t[1].visible), (Some("liver"), Some([221, 130, 101]), true));
    assert!(!t[2].visible);
    // The same lines in a .txt: told apart by the comment, else by A.
    let st = dir.path().join("organs.txt");
    std::fs::write(&st, slicer).unwrap();
    assert_eq!(read_color_table(&st).unwrap(), t);
    assert_eq!(lut_kind("x.txt", "1 a 1 2 3 255\n2 b 1 2 3 255\n"), Some(LutKind::Slicer));
    assert_eq!(lut_kind("x.txt", "1 a 1 2 3 0\n2 b 1 2 3 0\n"), Some(LutKind::FreeSurfer));
    assert_eq!(lut_kind("x.txt", "1 255 0 0 1 1 1 \"Skin\"\n"), None, "ITK-SNAP");
    assert!(err_of(parse_lut("1 a 300 0 0 0\n", LutKind::Slicer)).contains("line 1"));
    assert!(err_of(parse_lut("1 a 3\n", LutKind::FreeSurfer)).contains("index name R G B A"));
    // Names of a FreeSurfer table come through for an .mgz.
    let sides = [4, 5, 6];
    let vals: Vec<u16> = labels(sides).iter().map(|&v| [0, 2, 3, 5, 2, 3][v as usize]).collect();
    let m = dir.path().join("aseg.mgz");
    std::fs::write(&m, gzip(&mgh_bytes(sides, &vals, Ty::I32, &lia()))).unwrap();
    let input = load_input(&InputOptions { input: m, colors: Some(p), ..Default::default() }).unwrap();
    assert_eq!(input.objects.get(3).unwrap().name, "Left-Cerebral-Cortex");
    assert_eq!(input.objects.get(3).unwrap().color, [205, 62, 78]);
    assert!(!input.objects.get(5).unwrap().visible);
}

// ---- malformed headers ----

#[test]
fn malformed_headers_are_one_line_errors() {
    let nrrd = |h: &str| {
        let mut b = h.as_bytes().to_vec();
        b.extend([1u8; 64]);
        err_of(read_volume_bytes(&b, Format::Nrrd, &limits()))
    };
    let base = "NRRD0004\ntype: uchar\nencoding: raw\n";
    assert!(nrrd("NRRX0004\n").contains("not a NRRD file"));
    assert!(nrrd(&format!("{base}dimension: 5\nsizes: 2 2 2 2 2\n\n")).contains("5D NRRD volumes are not supported"));
    assert!(nrrd(&format!("{base}dimension: 2\nsizes: 8 8\n\n")).contains("only 3D"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 4 4\n\n")).contains("2 sizes"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 4 4 8\n\n")).contains("truncated"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 4 0 4\n\n")).contains("out of range"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 65536 65536 65536\n\n")).contains("memory limit"));
    assert!(
        nrrd("NRRD0004\ntype: quad\nencoding: raw\ndimension: 3\nsizes: 2 2 2\n\n").contains("unsupported NRRD type")
    );
    assert!(nrrd("NRRD0004\ntype: short\nencoding: raw\ndimension: 3\nsizes: 2 2 2\n\n").contains("endian"));
    assert!(nrrd("NRRD0004\ntype: uchar\nencoding: bzip2\ndimension: 3\nsizes: 2 2 2\n\n").contains("encoding"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 2 2 2\nspace: right-posterior-inferior\n\n")).contains("space"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 2 2 2\nspace directions: (1,0,0) (0,1,0)\n\n"))
        .contains("2 space directions"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 2 2 2\nspace directions: (1,0,0) (0,0,0) (0,0,1)\n\n"))
        .contains("zero length"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 2 2 2\nspace directions: (1,0,0) (0,1,0) (0,0,1\n\n"))
        .contains("space directions"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 2 2 2\ndata file: x.raw\n\n")).contains("detached"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 2 2 2\ndata file: LIST\n\n")).contains("several files"));
    assert!(nrrd(&format!("{base}dimension: 4\nsizes: 2 2 2 2\nkinds: list list domain domain\n\n"))
        .contains("exactly one"));
    assert!(nrrd(&format!("{base}dimension: 3\nsizes: 2 2 2\nsizes: 2 2 2\n\n")).contains("twice"));
    // A gzip stream whose header lies about its size.
    let mut b = b"NRRD0004\ntype: uchar\nencoding: gzip\ndimension: 3\nsizes: 4000 4000 50\n\n".to_vec();
    b.extend(gzip(&[1, 2, 3]));
    assert!(err_of(read_volume_bytes(&b, Format::Nrrd, &limits())).contains("truncated"));
    // A layered file of intensities.
    let mut b = b"NRRD0004\ntype: float\nendian: little\nencoding: raw\ndimension: 4\nsizes: 2 1 1 2\nkinds: domain domain domain list\n\n".to_vec();
    for v in [0.5f32, 1.0, 2.0, 3.0] {
        b.extend(v.to_le_bytes());
    }
    assert!(err_of(read_volume_bytes(&b, Format::Nrrd, &limits())).contains("must hold labels"));

    let mha = |h: &str| {
        let mut b = h.as_bytes().to_vec();
        b.extend([1u8; 64]);
        err_of(read_volume_bytes(&b, Format::MetaImage, &limits()))
    };
    let t = "ElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    assert!(mha(&format!("NDims = 5\nDimSize = 2 2 2 2 2\n{t}")).contains("5D MetaImage volumes are not supported"));
    assert!(mha(&format!("NDims = 4\nDimSize = 2 2 2 3\n{t}")).contains("only 3D"));
    assert!(mha(&format!("NDims = 3\nDimSize = 4 4 8\n{t}")).contains("truncated"));
    assert!(mha(&format!("NDims = 3\nDimSize = 4 4\n{t}")).contains("DimSize"));
    assert!(mha(&format!("NDims = 3\nDimSize = 65536 65536 65536\n{t}")).contains("memory limit"));
    assert!(
        mha("NDims = 3\nDimSize = 2 2 2\nElementType = MET_STRING\nElementDataFile = LOCAL\n").contains("ElementType")
    );
    assert!(mha(&format!("NDims = 3\nDimSize = 2 2 2\nElementSpacing = 1 0 1\n{t}")).contains("finite positive"));
    assert!(mha(&format!("NDims = 3\nDimSize = 2 2 2\nTransformMatrix = 1 0 0 0 1 0\n{t}")).contains("TransformMatrix"));
    assert!(
        mha(&format!("NDims = 3\nDimSize = 2 2 2\nTransformMatrix = 1 0 0 1 0 0 0 0 0\n{t}")).contains("zero length")
    );
    let e = err_of(read_volume_bytes(
        b"NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n",
        Format::MetaImage,
        &limits(),
    ));
    assert!(e.contains("ElementDataFile"), "{e}");
    assert!(
        mha("NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = x.raw\n").contains("from memory")
    );
    assert!(
        mha("NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = LIST\n").contains("several files")
    );
    assert!(mha(&format!("NDims = 3\nDimSize = 2 2 2\nCompressedData = True\n{t}")).contains("voxel data"));
    assert!(mha("PNG image\r\n").contains("not a MetaImage file"));

    let good = mgh_bytes([4, 4, 4], &[1; 64], Ty::U8, &lia());
    let mgh = |b: &[u8]| err_of(read_volume_bytes(b, Format::Mgh { gzip: false }, &limits()));
    assert!(mgh(&good[..100]).contains("284-byte"));
    assert!(mgh(&good[..284 + 63]).contains("truncated"));
    let mut b = good.clone();
    b[0..4].copy_from_slice(&2i32.to_be_bytes());
    assert!(mgh(&b).contains("not an MGH file"));
    // Three frames said, one there; then there, the first is read.
    let mut b = good.clone();
    b[16..20].copy_from_slice(&3i32.to_be_bytes());
    assert!(mgh(&b).contains("truncated") && mgh(&b).contains("4 x 4 x 4 voxels x 3 frames"), "{}", mgh(&b));
    b.extend([9u8; 128]);
    let v = read_volume_bytes(&b, Format::Mgh { gzip: false }, &limits()).unwrap();
    let one = read_volume_bytes(&good, Format::Mgh { gzip: false }, &limits()).unwrap();
    assert_eq!((v.dims, &v.samples), (one.dims, &one.samples), "the first frame, as alone");
    assert!(v.meta.warnings.iter().any(|w| w.contains("3 frames: the first is drawn")), "{:?}", v.meta.warnings);
    let mut b = good.clone();
    b[20..24].copy_from_slice(&6i32.to_be_bytes());
    assert!(mgh(&b).contains("unsupported MGH data type 6"));
    let mut b = good.clone();
    b[4..8].copy_from_slice(&(-4i32).to_be_bytes());
    assert!(mgh(&b).contains("out of range"));
    let mut b = good.clone();
    b[34..38].copy_from_slice(&f32::NAN.to_be_bytes());
    assert!(mgh(&b).contains("voxel size"));
    let mut b = good.clone();
    for at in [4, 8, 12] {
        b[at..at + 4].copy_from_slice(&60000i32.to_be_bytes());
    }
    assert!(mgh(&b).contains("memory limit"));
    let lie = gzip(&good[..300]);
    assert!(err_of(read_volume_bytes(&lie, Format::Mgh { gzip: true }, &limits())).contains("truncated"));
}

#[test]
fn the_command_line_names_the_file_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_surfcast")).args(args).output().unwrap();
        (out.status.success(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let p = dir.path().join("five.nrrd");
    std::fs::write(&p, "NRRD0004\ntype: uchar\nencoding: raw\ndimension: 5\nsizes: 2 2 2 2 2\n\n").unwrap();
    let lost = dir.path().join("lost.nhdr");
    std::fs::write(&lost, "NRRD0004\ntype: uchar\nencoding: raw\ndimension: 3\nsizes: 2 2 2\ndata file: lost.raw\n")
        .unwrap();
    let mhd = dir.path().join("lost.mhd");
    std::fs::write(&mhd, "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = lost.raw\n").unwrap();
    let o = dir.path().join("o.png");
    for (f, needle) in [(&p, "5D NRRD"), (&lost, "detached data file"), (&mhd, "data file")] {
        for cmd in
            [vec!["info", f.to_str().unwrap()], vec!["render", f.to_str().unwrap(), "--cpu", "-o", o.to_str().unwrap()]]
        {
            let (ok, err) = run(&cmd);
            assert!(!ok && !err.contains("panicked"), "{err}");
            assert!(err.contains(f.to_str().unwrap()) && err.contains(needle), "{err}");
            assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        }
    }
}

// ---- the real atlas in every format ----

/// The voxels of `aal.nii.gz` as stored (file order), its type and sform.
fn aal_raw(dir: &Path) -> Option<(nifti::Header, Vec<u8>)> {
    let bytes = std::fs::read(dir.join("aal.nii.gz")).ok()?;
    let mut raw = Vec::new();
    std::io::Read::read_to_end(&mut flate2::read::MultiGzDecoder::new(&bytes[..]), &mut raw).unwrap();
    let h = nifti::parse_header(raw[..348].try_into().unwrap(), &limits()).unwrap();
    let data = raw[h.vox_offset as usize..].to_vec();
    Some((h, data))
}

fn ids_of(path: &Path) -> (LabelVolume, Vec<u16>) {
    let input = load_input(&InputOptions { input: path.to_path_buf(), ..Default::default() }).unwrap();
    let labels = input.labels.clone();
    let n = labels.labels.len();
    // The ids do not depend on the normals; skip their cost.
    let normals = Normals { encoded: vec![[0, 0]; n], method: NormalMethod::Object, fallbacks: [0; 4] };
    let spacing = input.labels.spacing;
    let scene = Scene::with_normals(input, normals, spacing);
    let mut ids = Vec::new();
    for (tilt_deg, spin_deg) in [(90.0, 0.0), (30.0, -135.0)] {
        let p = RenderParams { tilt_deg, spin_deg, size: Some(160), ..Default::default() };
        ids.extend(surfcast::cpu_render::render(&scene, &p, true).ids);
    }
    (labels, ids)
}

#[test]
fn the_real_atlas_resaved_in_every_format_renders_the_same_ids() {
    let Some(data) = data_dir() else { return };
    let Some((h, raw)) = aal_raw(&data) else {
        eprintln!("SKIPPED: ../shared/data/aal.nii.gz is not present");
        return;
    };
    let (want_labels, want_ids) = ids_of(&data.join("aal.nii.gz"));
    let hits = want_ids.iter().filter(|&&i| i != 0).count();
    assert!(hits > 5_000, "the atlas is in view ({hits} pixels)");
    let sides = h.sides.map(|s| s as usize);
    // The stored values as labels (the atlas is integer-valued).
    let n = sides[0] * sides[1] * sides[2];
    let vals: Vec<u16> = match h.datatype {
        2 => raw[..n].iter().map(|&v| v as u16).collect(),
        4 | 512 => raw[..2 * n].chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect(),
        16 => raw[..4 * n].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap()) as u16).collect(),
        other => panic!("aal.nii.gz has datatype {other}; extend the test"),
    };
    let a = h.affine;
    let small = if vals.iter().all(|&v| v <= 255) { Ty::U8 } else { Ty::I16 };
    let dir = tempfile::tempdir().unwrap();
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![
        (dir.path().join("aal.nrrd"), nrrd_bytes(sides, &vals, small, &a, false, false, false)),
        (dir.path().join("aal_gz.nrrd"), nrrd_bytes(sides, &vals, Ty::I16, &a, true, true, true)),
        (dir.path().join("aal.mgz"), gzip(&mgh_bytes(sides, &vals, Ty::I16, &a))),
        (dir.path().join("aal.mgh"), mgh_bytes(sides, &vals, Ty::F32, &a)),
        (dir.path().join("aal.mha"), mha_bytes(sides, &vals, small, &a, true, false)),
        (dir.path().join("aal2.nii"), nifti2_bytes(sides, &vals, Ty::U16, &a, true, None)),
    ];
    // A one-layer segmentation, and a detached header.
    let mut seg = nrrd_header(sides, small, &a, true, "gzip", false).into_bytes();
    seg.extend(b"Segment0_ID:=Segment_1\nSegment0_Name:=Precentral_L\nSegment0_Color:=1 0 0\nSegment0_LabelValue:=1\nSegment0_Layer:=0\n\n");
    seg.extend(gzip(&small.encode(&vals, false)));
    files.push((dir.path().join("aal.seg.nrrd"), seg));
    let nhdr = nrrd_header(sides, Ty::U16, &a, false, "raw", true) + "data file: aal.raw\n";
    files.push((dir.path().join("aal.nhdr"), nhdr.into_bytes()));
    files.push((dir.path().join("aal.raw"), Ty::U16.encode(&vals, true)));
    files.push((dir.path().join("aal.mhd"), mha_header(sides, Ty::I16, &a, false, true, "aal_mhd.raw").into_bytes()));
    files.push((dir.path().join("aal_mhd.raw"), Ty::I16.encode(&vals, true)));
    // A two-file NIfTI-1: the header (and its empty extender), the image.
    let mut pair = nifti::write_bytes(sides, a.map(|r| r.map(|v| v as f32)), 512, &Ty::U16.encode(&vals, false));
    pair[108..112].copy_from_slice(&0f32.to_le_bytes());
    pair[344..348].copy_from_slice(b"ni1\0");
    files.push((dir.path().join("aal.img"), pair.split_off(352)));
    files.push((dir.path().join("aal.hdr"), pair));
    for (p, b) in &files {
        std::fs::write(p, b).unwrap();
    }
    for (p, _) in files.iter().filter(|(p, _)| !p.to_string_lossy().ends_with(".raw")) {
        let (labels, ids) = ids_of(p);
        assert_eq!(labels.dims, want_labels.dims, "{}", p.display());
        assert_eq!(labels.spacing, want_labels.spacing, "{}", p.display());
        assert!(labels.labels == want_labels.labels, "{}: labels differ from the NIfTI", p.display());
        let differ = ids.iter().zip(&want_ids).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{}: {differ} id pixels differ from the NIfTI", p.display());
        eprintln!("{}: same labels and ids as aal.nii.gz", p.file_name().unwrap().to_string_lossy());
    }
}

#[test]
fn formats_are_chosen_by_extension() {
    for (name, f) in [
        ("a.nrrd", Format::Nrrd),
        ("a.seg.nrrd", Format::Nrrd),
        ("A.NHDR", Format::Nrrd),
        ("a.mgz", Format::Mgh { gzip: true }),
        ("a.mgh.gz", Format::Mgh { gzip: true }),
        ("a.mgh", Format::Mgh { gzip: false }),
        ("a.mha", Format::MetaImage),
        ("a.mhd", Format::MetaImage),
        ("a.nii", Format::Nifti { gzip: false }),
        ("a.hdr", Format::NiftiPair),
        ("A.IMG", Format::NiftiPair),
        ("a.img.gz", Format::NiftiPair),
        ("IM0001.DCM", Format::Dicom),
    ] {
        assert_eq!(Format::from_path(Path::new(name)).unwrap(), f, "{name}");
    }
    let e = err_of(Format::from_path(Path::new("a.xyz")));
    assert!(
        e.contains(".nrrd")
            && e.contains(".mgz")
            && e.contains(".mha")
            && e.contains(".hdr/.img")
            && e.contains("DICOM folder"),
        "{e}"
    );
}

#[test]
fn a_layer_axis_last_without_segment_keys_still_merges() {
    // Two 3 x 2 x 2 layers stacked along the 4th axis (no kinds, no space):
    // layer 0 holds value 5, layer 1 values 1 and 5.
    let l0: Vec<u8> = (0..12).map(|i| if i < 4 { 5 } else { 0 }).collect();
    let l1: Vec<u8> = (0..12).map(|i| [0, 0, 0, 0, 1, 1, 5, 5, 0, 0, 0, 1][i]).collect();
    let mut b = b"NRRD0005\ntype: uint8\ndimension: 4\nsizes: 3 2 2 2\nencoding: raw\n\n".to_vec();
    b.extend(&l0);
    b.extend(&l1);
    let v = read_volume_bytes(&b, Format::Nrrd, &limits()).unwrap();
    // (0,5) -> 1, (1,1) -> 2, (1,5) -> 3.
    let want: Vec<f32> = vec![1., 1., 1., 1., 2., 2., 3., 3., 0., 0., 0., 2.];
    assert_eq!(v.samples.to_f32(), want);
    assert!(v.meta.warnings.is_empty() && v.meta.label_map);
}
