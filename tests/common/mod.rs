//! Shared test helpers: synthetic phantoms, the real data folder, and a GPU
//! context that is required in CI and skipped (loudly) elsewhere.
#![allow(dead_code)]

use std::path::PathBuf;
use surfcast::frame::Frame;
use surfcast::gpu::renderer::GpuRenderer;
use surfcast::gpu::GpuContext;
use surfcast::labels::LabelVolume;
use surfcast::normals::NormalMethod;
use surfcast::scene::{LoadedInput, Scene};
use surfcast::view::RenderParams;
use surfcast::volume::Dims;

/// `../shared/data`, if present.
pub fn data_dir() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if d.join("cranium_labels.scn").exists() {
        Some(d)
    } else {
        eprintln!("SKIPPED: ../shared/data is not present; real-data checks did not run");
        None
    }
}

/// A GPU context on lavapipe or a real GPU. In CI (CI=true) a missing
/// adapter fails the test; elsewhere the test is skipped with a message.
pub fn gpu() -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(ctx) => Some(ctx),
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!("no GPU adapter in CI: {e:#}")
        }
        Err(e) => {
            eprintln!("SKIPPED: GPU part of this test ({e:#})");
            None
        }
    }
}

/// A label volume from a function of the voxel centre.
pub fn phantom(n: [usize; 3], spacing: [f32; 3], f: impl Fn(f32, f32, f32) -> u16) -> LabelVolume {
    let dims = Dims::new(n[0], n[1], n[2]);
    let mut labels = Vec::with_capacity(dims.len());
    for z in 0..n[2] {
        for y in 0..n[1] {
            for x in 0..n[0] {
                labels.push(f(x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5));
            }
        }
    }
    LabelVolume::new(dims, spacing, labels)
}

pub fn scene_of(lv: LabelVolume, method: NormalMethod, intensity: Option<Vec<f32>>) -> Scene {
    Scene::prepare(LoadedInput::from_labels(lv, intensity), method, false)
}

/// Reads `../shared/data/NAME` as a label scene, if present.
pub fn real_scene(name: &str, method: NormalMethod) -> Option<Scene> {
    let dir = data_dir()?;
    let opts = surfcast::scene::InputOptions {
        input: dir.join(name),
        normals: method,
        surface: surfcast::surface::SurfaceOptions::voxel(),
        ..Default::default()
    };
    Some(surfcast::scene::load_scene(&opts, |_, _| {}).expect("real data loads"))
}

/// Gzip-compresses bytes (fast level).
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// Border voxels of `scene` and how many lack a unit normal pointing out of
/// their object (towards a 6-neighbour of another label or outside).
pub fn count_inward_normals(scene: &Scene) -> (usize, usize) {
    use surfcast::normals::{decode_octahedral, is_border};
    let lv = &scene.labels;
    let d = lv.dims;
    let (mut border, mut bad) = (0, 0);
    for z in 0..d.nz {
        for y in 0..d.ny {
            for x in 0..d.nx {
                if !is_border(lv, [x, y, z]) {
                    continue;
                }
                border += 1;
                let n = decode_octahedral(scene.normals.encoded[d.index(x, y, z)]);
                let l = lv.get(x, y, z);
                let p = [x as i64, y as i64, z as i64];
                let out = (0..3).any(|a| {
                    [-1i64, 1].iter().any(|&s| {
                        let mut q = p;
                        q[a] += s;
                        let outside = q[a] < 0 || q[a] >= [d.nx, d.ny, d.nz][a] as i64;
                        (outside || lv.get(q[0] as usize, q[1] as usize, q[2] as usize) != l) && n[a] * s as f32 > 1e-3
                    })
                });
                if !out || (n.length() - 1.0).abs() > 1e-3 {
                    bad += 1;
                }
            }
        }
    }
    (border, bad)
}

/// The CPU reference's frame, and the GPU's when a GPU is there.
pub fn both(scene: &Scene, p: &RenderParams) -> Vec<(&'static str, Frame)> {
    let mut out = vec![("cpu", surfcast::cpu_render::render(scene, p, true))];
    if let Some(ctx) = gpu() {
        let mut r = GpuRenderer::new(&ctx, scene).unwrap();
        out.push(("gpu", r.render_frame(&ctx, scene, p, true).unwrap()));
    }
    out
}

/// How pixel `(u, v)`'s ray passes the point `c_mm`: the distance along the
/// ray to its closest approach, and the squared distance there (both mm).
pub fn closest_approach(g: &surfcast::view::ViewGeometry, u: u32, v: u32, c_mm: glam::Vec3) -> (f32, f32) {
    let o_mm = g.ray_origin(u, v) * g.spacing;
    let d_mm = (g.dir * g.spacing).normalize();
    let w = c_mm - o_mm;
    let tc = w.dot(d_mm);
    (tc, w.length_squared() - tc * tc)
}

/// The error's message, with its causes (the test expected an error).
pub fn err_of<T>(r: anyhow::Result<T>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => format!("{e:#}"),
    }
}

/// Runs the surfcast binary: its exit code, stdout and stderr.
pub fn surfcast(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_surfcast")).args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Renders `input` on the CPU at 64 x 64 with `args` into `dir`, as
/// NAME.png and its id image NAME-ids.png: that id image.
pub fn render_ids(
    input: &str,
    args: &[&str],
    dir: &std::path::Path,
    name: &str,
) -> image::ImageBuffer<image::Luma<u16>, Vec<u16>> {
    let (png, ids) = (dir.join(format!("{name}.png")), dir.join(format!("{name}-ids.png")));
    let (png, ids) = (png.display().to_string(), ids.display().to_string());
    let mut all = vec!["render", input, "--size", "64", "--cpu", "-q", "-o", &png, "--ids", &ids];
    all.extend_from_slice(args);
    let (code, _, err) = surfcast(&all);
    assert_eq!(code, 0, "{err}");
    image::open(&ids).unwrap().to_luma16()
}

/// Replaces the first `from` in `bytes` with `to`, of the same length (a
/// file damaged in one field).
pub fn patched(bytes: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    assert_eq!(from.len(), to.len());
    let at = bytes.windows(from.len()).position(|w| w == from).expect("the bytes to patch");
    let mut out = bytes.to_vec();
    out[at..at + to.len()].copy_from_slice(to);
    out
}

/// The distance of voxel `v`'s centre from the centre of a 32^3 volume.
pub fn ball_r(v: [usize; 3]) -> f32 {
    let p = v.map(|c| c as f32 + 0.5 - 16.0);
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

/// The intensity of [`write_scan_and_its_mask`]'s scan at voxel `v`.
pub fn ball_scan_value(v: [usize; 3]) -> f32 {
    1000.0 + 90.0 * (9.3 - ball_r(v))
}

/// A scan whose intensity falls with the distance from the centre of a
/// 32^3 volume (16 bits, as a CT's; [`ball_scan_value`] rounded), and the
/// labels `mask` makes of each voxel index and intensity (8 bits, as a mask
/// tool writes them; thresholding at 1000, a ball): their paths.
pub fn write_scan_and_its_mask(
    dir: &std::path::Path,
    mask: impl Fn(usize, u16) -> u8,
) -> (std::path::PathBuf, std::path::PathBuf) {
    use surfcast::io::scn;
    use surfcast::volume::{Samples, Volume};
    let d = Dims::new(32, 32, 32);
    let intensity: Vec<u16> =
        (0..d.len()).map(|i| ball_scan_value([i % 32, (i / 32) % 32, i / 1024]).round().max(0.0) as u16).collect();
    let labels: Vec<u8> = intensity.iter().enumerate().map(|(i, &v)| mask(i, v)).collect();
    let (lp, ip) = (dir.join("mask.scn"), dir.join("scan.scn"));
    scn::write(std::fs::File::create(&lp).unwrap(), &Volume::new(d, [1.0; 3], Samples::U8(labels))).unwrap();
    scn::write(std::fs::File::create(&ip).unwrap(), &Volume::new(d, [1.0; 3], Samples::U16(intensity))).unwrap();
    (lp, ip)
}
