//! Failures end in clear errors: no GPU adapter, volumes past the GPU's
//! limits, GPU validation errors and lost devices, unwritable outputs, and
//! every input the fuzzers found or were seeded with.

mod common;
use std::path::Path;
use std::process::Command;
use surfcast::gpu::renderer::GpuRenderer;
use surfcast::io::{read_volume_bytes, scn, Format};
use surfcast::labels::LabelVolume;
use surfcast::normals::NormalMethod;
use surfcast::volume::{Dims, ReadLimits, Samples, Volume};

fn write_scn(path: &Path, dims: Dims, labels: Vec<u8>) {
    scn::write(std::fs::File::create(path).unwrap(), &Volume::new(dims, [1.0; 3], Samples::U8(labels))).unwrap();
}

fn small_volume(dir: &Path) -> String {
    let d = Dims::new(8, 8, 8);
    let labels = (0..d.len()).map(|i| ((i % 8) > 2 && (i / 8) % 8 > 2 && i / 64 > 2) as u8).collect();
    let p = dir.join("small.scn");
    write_scn(&p, d, labels);
    p.display().to_string()
}

/// Runs the binary with no usable adapter: only the DX12 backend, which
/// does not exist on Linux.
fn without_gpu(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_surfcast")).args(args).env("WGPU_BACKEND", "dx12").output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn no_adapter_falls_back_to_the_cpu_or_says_what_to_install() {
    if cfg!(windows) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let input = small_volume(dir.path());
    let out = dir.path().join("o.png");
    let o = out.to_str().unwrap();
    let (code, err) = without_gpu(&["render", &input, "-o", o]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning") && err.contains("falling back to the CPU renderer"), "{err}");
    assert!(image::open(&out).is_ok());
    std::fs::remove_file(&out).unwrap();
    let (code, err) = without_gpu(&["render", &input, "-o", o, "--gpu"]);
    assert_ne!(code, 0);
    assert!(err.contains("no usable GPU adapter") && err.contains("mesa-vulkan-drivers"), "{err}");
    assert!(!out.exists(), "no output on failure");
    let (code, err) = without_gpu(&["bench", &input, "--frames", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("mesa-vulkan-drivers") && !err.contains("panicked"), "{err}");
    // The viewer explains what it needs (a display and a Vulkan driver).
    let out = Command::new(env!("CARGO_BIN_EXE_surfcast"))
        .args(["view", &input])
        .env("WGPU_BACKEND", "dx12")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("mesa-vulkan-drivers") && err.contains("xvfb-run") && !err.contains("panicked"), "{err}");
}

#[test]
fn a_volume_past_the_3d_texture_limit_even_in_bricks_is_a_clear_error_and_render_falls_back() {
    let Some(mut ctx) = common::gpu() else { return };
    let striped = |dims: Dims| -> Vec<u16> { (0..dims.len()).map(|i| (i % 3 == 0) as u16).collect() };
    let scene_of =
        |dims: Dims| common::scene_of(LabelVolume::new(dims, [1.0; 3], striped(dims)), NormalMethod::Object, None);
    // Under a test-only limit of 16: one long axis goes in bricks, two
    // cannot.
    ctx.limit_textures_3d(16);
    assert!(GpuRenderer::new(&ctx, &scene_of(Dims::new(17, 2, 2))).is_ok(), "one long axis fits in bricks");
    let err = match GpuRenderer::new(&ctx, &scene_of(Dims::new(17, 17, 2))) {
        Ok(_) => panic!("two sides over a 16 limit must not fit"),
        Err(e) => format!("{e:#}"),
    };
    assert!(err.contains("3D texture limit of 16") && err.contains("even in bricks") && !err.contains('\n'), "{err}");
    ctx.limit_textures_3d(u32::MAX);
    let limit = ctx.texture_3d_limit() as usize;
    // The command line at the device's own limit: a side past it renders on
    // the GPU, in bricks, as the CPU does.
    let dir = tempfile::tempdir().unwrap();
    let run = |p: &Path, extra: &[&str]| {
        let out = dir.path().join("long.png");
        let mut args = vec!["render", p.to_str().unwrap(), "--size", "64", "-o", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let r = Command::new(env!("CARGO_BIN_EXE_surfcast")).args(&args).output().unwrap();
        (r, image::open(&out).ok().map(|i| i.to_rgba8()))
    };
    let long = dir.path().join("long.scn");
    let dims = Dims::new(limit + 1, 2, 2);
    write_scn(&long, dims, striped(dims).iter().map(|&l| l as u8).collect());
    let (gpu, gpu_image) = run(&long, &["--gpu"]);
    assert!(gpu.status.success(), "{}", String::from_utf8_lossy(&gpu.stderr));
    let (_, cpu_image) = run(&long, &["--cpu"]);
    let (gpu_image, cpu_image) = (gpu_image.unwrap(), cpu_image.unwrap());
    let differ = gpu_image.pixels().zip(cpu_image.pixels()).filter(|(a, b)| a != b).count();
    assert!(differ * 100 <= gpu_image.len() / 4, "{differ} pixels differ between the bricked GPU and the CPU");
    // Two sides past it warn with the limit and render on the CPU (only
    // where that volume is small enough for a test).
    if limit > 4096 {
        eprintln!("skipping the fallback check: a {limit} x {limit} slice is too big for a test");
        return;
    }
    let wide = dir.path().join("wide.scn");
    let dims = Dims::new(limit + 1, limit + 1, 1);
    write_scn(&wide, dims, striped(dims).iter().map(|&l| l as u8).collect());
    let (r, image) = run(&wide, &[]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success() && image.is_some(), "{stderr}");
    assert!(stderr.contains(&format!("limit of {limit}")) && stderr.contains("CPU renderer"), "{stderr}");
    let (r, _) = run(&wide, &["--gpu"]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains(&format!("limit of {limit}")));
}

#[test]
fn gpu_validation_errors_and_a_lost_device_are_errors_not_panics() {
    let Some(ctx) = common::gpu() else { return };
    let r = ctx.checked("making a bad buffer", || {
        ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("invalid"),
            size: 16,
            // MAP_READ may only go with COPY_DST: a validation error.
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        })
    });
    let err = format!("{:#}", r.expect_err("the validation error is caught"));
    assert!(err.contains("GPU error while making a bad buffer"), "{err}");
    // Rendering on a destroyed device fails cleanly.
    let scene =
        common::scene_of(common::phantom([8, 8, 8], [1.0; 3], |x, _, _| (x > 3.0) as u16), NormalMethod::Object, None);
    let mut renderer = GpuRenderer::new(&ctx, &scene).unwrap();
    ctx.device.destroy();
    let p = surfcast::view::RenderParams { size: Some(16), ..Default::default() };
    let result =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| renderer.render_frame(&ctx, &scene, &p, true)));
    match result {
        Ok(Ok(_)) => panic!("rendering on a destroyed device cannot succeed"),
        Ok(Err(e)) => assert!(format!("{e:#}").contains("GPU"), "{e:#}"),
        Err(_) => panic!("rendering on a destroyed device panicked"),
    }
}

#[test]
fn failed_writes_leave_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.png");
    // A buffer that does not match the size fails before anything is kept.
    assert!(surfcast::io::png::write_rgba(&target, 10, 10, &[0; 12]).is_err());
    // A directory in the way: clear error naming it, directory untouched.
    let blocked = dir.path().join("blocked.png");
    std::fs::create_dir(&blocked).unwrap();
    let err = format!("{:#}", surfcast::io::png::write_rgba(&blocked, 1, 1, &[0, 0, 0, 255]).unwrap_err());
    assert!(err.contains("blocked.png"), "{err}");
    assert!(blocked.is_dir());
    // An existing image is replaced whole, never truncated in place.
    surfcast::io::png::write_rgba(&target, 2, 1, &[255; 8]).unwrap();
    surfcast::io::png::write_rgba(&target, 1, 1, &[9, 9, 9, 255]).unwrap();
    assert_eq!(image::open(&target).unwrap().to_rgba8().into_raw(), vec![9, 9, 9, 255]);
    let names: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "temporary files left: {names:?}");
}

/// Every committed fuzz input (seeds, a minimised corpus and anything the
/// fuzzers flagged) goes through the readers without a panic.
#[test]
fn fuzz_regression_inputs_do_not_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-cases");
    let limits = ReadLimits { max_voxel_bytes: 16 << 20 };
    let mut n = 0;
    for (dir, formats) in [
        ("scn", vec![Format::Scn { gzip: false }]),
        ("scn_gz", vec![Format::Scn { gzip: true }]),
        ("nifti", vec![Format::Nifti { gzip: false }]),
        ("nifti_gz", vec![Format::Nifti { gzip: true }]),
        ("nifti_pair", vec![Format::NiftiPair]),
        ("colors", vec![]),
        ("nrrd", vec![Format::Nrrd]),
        ("metaimage", vec![Format::MetaImage]),
        ("mgz", vec![Format::Mgh { gzip: true }]),
        ("label_xml", vec![]),
        ("dicom", vec![Format::Dicom]),
        ("rtstruct", vec![]),
        ("dose", vec![Format::Dicom]),
        ("batch_list", vec![]),
    ] {
        let Ok(entries) = std::fs::read_dir(root.join(dir)) else { continue };
        for e in entries {
            let bytes = std::fs::read(e.unwrap().path()).unwrap();
            for &f in &formats {
                // The gz targets' first byte picks the mode (see fuzz/).
                let (input, f) = match (f, bytes.split_first()) {
                    (Format::Mgh { .. }, Some((&m, rest))) => match m % 3 {
                        0 => (rest.to_vec(), Format::Mgh { gzip: false }),
                        1 => (common::gzip(rest), f),
                        _ => (rest.to_vec(), f),
                    },
                    (Format::Scn { gzip: true } | Format::Nifti { gzip: true }, Some((&m, rest))) if m & 1 == 1 => {
                        (common::gzip(rest), f)
                    }
                    (Format::Scn { gzip: true } | Format::Nifti { gzip: true }, Some((_, rest))) => (rest.to_vec(), f),
                    _ => (bytes.clone(), f),
                };
                if let Ok(v) = read_volume_bytes(&input, f, &limits) {
                    assert_eq!(v.dims.len(), v.samples.len());
                    if let Ok(lv) = LabelVolume::from_volume(&v) {
                        let _ = lv.stats();
                    }
                }
            }
            let text = String::from_utf8_lossy(&bytes);
            if dir == "colors" {
                use surfcast::io::colors;
                let _ = colors::parse_itksnap(&text);
                let _ = colors::parse_mricron_lut(&bytes, &colors::parse_names(&text));
                let _ = colors::lut_kind("table.txt", &text);
                let _ = colors::parse_lut(&text, colors::LutKind::FreeSurfer);
                let _ = colors::parse_lut(&text, colors::LutKind::Slicer);
            }
            if dir == "batch_list" {
                let _ = surfcast::figures::batch_list::parse_list(&text);
            }
            if dir == "label_xml" {
                let _ = surfcast::io::label_xml::parse(&text);
            }
            if dir == "rtstruct" {
                // On the fuzz target's grid (fuzz/fuzz_targets/rtstruct.rs).
                use surfcast::io::dicom::{read_structure_set_bytes, GridPlane};
                let grid = GridPlane::axial_stack((40, 36, 24), [0.8, 0.9], 1.5, [-17.3, -13.9, -20.0]);
                if let Ok(v) = read_structure_set_bytes(&bytes, grid, &limits) {
                    assert_eq!(v.dims.len(), v.samples.len());
                }
            }
            n += 1;
        }
    }
    assert!(n >= 10, "the fuzz regression inputs are missing ({n})");
    for dir in ["nrrd", "metaimage", "mgz", "label_xml", "dicom", "nifti_pair", "rtstruct", "dose"] {
        let files = std::fs::read_dir(root.join(dir)).map(|d| d.count()).unwrap_or(0);
        assert!(files >= 5, "tests/fuzz-cases/{dir} is missing or nearly empty ({files} files)");
    }
}

#[test]
fn a_float_nifti_is_accepted_as_a_scene() {
    let dir = tempfile::tempdir().unwrap();
    let d = Dims::new(12, 12, 12);
    let labels: Vec<u8> = (0..d.len()).map(|i| (i % 12 > 3 && (i / 12) % 12 > 3 && i / 144 > 3) as u8).collect();
    let lp = dir.path().join("labels.scn");
    write_scn(&lp, d, labels.clone());
    // The same object as a float32 intensity volume, stored LPS (no flips).
    let data: Vec<u8> = labels.iter().flat_map(|&l| (l as f32 * 100.5).to_le_bytes()).collect();
    let lps = [[-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]];
    let sp = dir.path().join("scene.nii");
    std::fs::write(&sp, surfcast::io::nifti::write_bytes([12, 12, 12], lps, 16, &data)).unwrap();
    let out = dir.path().join("o.png");
    let r = Command::new(env!("CARGO_BIN_EXE_surfcast"))
        .args(["render", lp.to_str().unwrap(), "--scene", sp.to_str().unwrap(), "--normals", "scene", "--cpu"])
        .args(["-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    // As a label volume it is refused: its values are not integers.
    let r = Command::new(env!("CARGO_BIN_EXE_surfcast"))
        .args(["render", sp.to_str().unwrap(), "--cpu", "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success() && err.contains("scene.nii") && err.contains("not an integer"), "{err}");
}
