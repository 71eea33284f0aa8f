//! Whole-body volumes against the GPU's limits, reached with small volumes
//! through test-only lower limits: a smooth field whose pages' pool (with
//! its normals' pages apart, or after it) is over the storage-buffer
//! binding limit is split across bindings and renders the same, a volume
//! longer than the 3D texture limit renders the same in bricks, and what
//! cannot fit fails with a line naming the limit. A scene that gives its
//! arrays up once on the GPU (whole-body `render`), or went to the GPU
//! while it was made, renders the same.

mod common;
use common::*;
use surfcast::frame::compare;
use surfcast::gpu::field_pages::NormalPages;
use surfcast::gpu::renderer::GpuRenderer;
use surfcast::labels::LabelVolume;
use surfcast::normals::NormalMethod;
use surfcast::objects::LabelRef;
use surfcast::scene::{load_scene, InputOptions, Scene};
use surfcast::surface::{SurfaceMode, SurfaceOptions};
use surfcast::view::RenderParams;

/// The shipped head CT thresholded into skin and bone, smooth, the skin at
/// `skin_opacity` (translucent: two layers of field).
fn head(skin_opacity: f32) -> Scene {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let opts = InputOptions {
        input: root.join("assets/headsq_ct.scn"),
        threshold: Some(vec![500.0, 1150.0]),
        opacity: vec![(LabelRef::Number(1), skin_opacity)],
        surface: SurfaceOptions { mode: SurfaceMode::Smooth, ..Default::default() },
        ..Default::default()
    };
    load_scene(&opts, |_, _| {}).unwrap()
}

/// The bytes of the pools of the scene's smooth field and of its normals'
/// pages as the GPU holds them (see `surface::pages`, `gpu::field_pages`),
/// or of their one word each in voxel mode.
fn pool_bytes(scene: &Scene) -> (u64, u64) {
    let Some(field) = &scene.field else { return (4, 4) };
    let normals = NormalPages::build(field, scene.dims());
    (field.pages.pool.len() as u64 * 2, normals.pool.len() as u64 * 2)
}

/// A view of `size` pixels at (tilt, spin).
fn view((tilt, spin): (f32, f32), size: u32) -> RenderParams {
    RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(size), ..Default::default() }
}

/// The GPU frame `got` of `params` agrees with the CPU reference.
fn assert_like_cpu(scene: &Scene, params: &RenderParams, got: &surfcast::frame::Frame, case: &str) {
    let d = compare(&surfcast::cpu_render::render(scene, params, true), got);
    assert!(d.frac_over_3 <= 0.01, "{case}: GPU and CPU differ on {:.2} % of pixels", d.frac_over_3 * 100.0);
}

#[test]
fn a_smooth_field_over_the_binding_limit_is_split_and_renders_the_same() {
    let Some(mut ctx) = gpu() else { return };
    let mut layouts = Vec::new();
    for skin_opacity in [1.0, 0.4] {
        let scene = head(skin_opacity);
        let (field_bytes, normal_bytes) = pool_bytes(&scene);
        let views = [(90.0, 0.0), (90.0, 90.0), (60.0, -35.0)];
        let params = |v| view(v, 128);
        let mut whole = GpuRenderer::new(&ctx, &scene).unwrap();
        assert_eq!(whole.field_bindings(), 1);
        assert!(whole.normals_apart());
        let reference: Vec<_> =
            views.iter().map(|&v| whole.render_frame(&ctx, &scene, &params(v), true).unwrap()).collect();
        // Parts of a power of two of words (the shader finds a word's part
        // with a shift): the field alone in two parts, its normals apart
        // where they fit a binding; then the field and its normals after
        // it in three parts or four.
        for limit in [(field_bytes / 2).next_power_of_two(), ((field_bytes + normal_bytes) / 4).next_power_of_two()] {
            let limit = limit.max(4);
            ctx.limit_storage_bindings(limit);
            let mut split = GpuRenderer::new(&ctx, &scene).unwrap();
            let apart = normal_bytes <= limit;
            assert_eq!(split.normals_apart(), apart, "normals of {normal_bytes} bytes under {limit}");
            let pool = field_bytes + if apart { 0 } else { normal_bytes };
            let parts = split.field_bindings();
            assert_eq!(parts as u64, pool.div_ceil(limit), "opacity {skin_opacity}: parts of the limit each");
            assert!(parts >= 2, "opacity {skin_opacity}: the field must be split, not in {parts}");
            layouts.push(apart);
            for (&v, want) in views.iter().zip(&reference) {
                let got = split.render_frame(&ctx, &scene, &params(v), true).unwrap();
                assert_eq!(
                    &got, want,
                    "opacity {skin_opacity}, view {v:?}, limit {limit}: the split field changed the image"
                );
                assert_like_cpu(&scene, &params(v), &got, &format!("view {v:?}"));
            }
            ctx.limit_storage_bindings(u64::MAX);
        }
    }
    assert!(layouts.contains(&true) && layouts.contains(&false), "both layouts of the normals: {layouts:?}");
}

#[test]
fn a_field_past_every_binding_fails_with_one_clear_line() {
    let Some(mut ctx) = gpu() else { return };
    let scene = head(1.0);
    let (field_bytes, normal_bytes) = pool_bytes(&scene);
    ctx.limit_storage_bindings(field_bytes.min(normal_bytes) / 5);
    let Err(e) = GpuRenderer::new(&ctx, &scene) else { panic!("a field over 4 bindings must be refused") };
    let msg = format!("{e:#}");
    assert!(msg.contains("storage buffers of") && msg.contains("--surface voxel"), "unclear: {msg}");
    assert!(!msg.contains('\n'), "one line: {msg}");
}

#[test]
fn a_skip_structure_over_the_binding_limit_fails_with_one_clear_line() {
    let Some(mut ctx) = gpu() else { return };
    let scene = head(1.0);
    let octant_blocks = scene.occupancy.forward.len() as u64 / 8;
    ctx.limit_storage_bindings(octant_blocks / 2);
    let Err(e) = GpuRenderer::new(&ctx, &scene) else { panic!("jump cubes over the limit must be refused") };
    let msg = format!("{e:#}");
    assert!(msg.contains("skip structure") && msg.contains("per ray octant"), "unclear: {msg}");
}

/// A long thin volume, `long` voxels along `axis`, 30 and 14 across: a rod
/// along it (label 1), balls on the bricks' seams (2), a one-voxel plate
/// across it on a seam (3) touching a block (4), and the rod's ends at the
/// volume's faces, anisotropic voxels.
fn long_volume(axis: usize, long: usize) -> LabelVolume {
    let mut n = [30, 14, 30];
    n[axis] = long;
    // Across the long axis: 30 voxels (a), then 14 (b, always y).
    let across = [if axis == 2 { 0 } else { 2 }, 1];
    phantom(n, [1.0, 1.0, 1.5], |x, y, z| {
        let p = [x, y, z];
        let (a, b, t) = (p[across[0]], p[across[1]], p[axis]);
        let rod = (a - 10.0).powi(2) + (b - 7.0).powi(2) < 12.0;
        let ball =
            [50.0, 100.0, 163.0].iter().any(|&c| (a - 21.0).powi(2) + (b - 7.0).powi(2) + (t - c).powi(2) < 30.0);
        if rod {
            1
        } else if ball {
            2
        } else if (t - 149.5).abs() < 0.6 && a > 15.0 {
            3
        } else if (150.0..160.0).contains(&t) && a > 24.0 {
            4
        } else {
            0
        }
    })
}

#[test]
fn a_volume_longer_than_the_texture_limit_renders_in_bricks_as_whole() {
    let Some(mut ctx) = gpu() else { return };
    let views = [(90.0, 0.0), (90.0, 90.0), (60.0, -35.0), (20.0, 130.0)];
    for axis in [2, 0] {
        for mode in [SurfaceMode::Voxel, SurfaceMode::Smooth] {
            for rod_opacity in [1.0, 0.4] {
                let mut scene = scene_of(long_volume(axis, 200), NormalMethod::Object, None);
                scene.set_surface(SurfaceOptions { mode, ..Default::default() });
                scene.objects.objects[1].opacity = rod_opacity;
                scene.objects_changed();
                let case = format!("axis {axis}, {mode:?}, rod opacity {rod_opacity}");
                let params = |v| view(v, 128);
                ctx.limit_textures_3d(u32::MAX);
                let mut whole = GpuRenderer::new(&ctx, &scene).unwrap();
                // 200 under 64: four bricks of 50, side by side along y.
                ctx.limit_textures_3d(64);
                let mut bricked = GpuRenderer::new(&ctx, &scene).unwrap();
                assert_eq!(
                    bricked.texture_dims(),
                    {
                        let mut d = [30, 56, 30];
                        d[axis] = 50;
                        d
                    },
                    "{case}"
                );
                for &v in &views {
                    let want = whole.render_frame(&ctx, &scene, &params(v), true).unwrap();
                    let got = bricked.render_frame(&ctx, &scene, &params(v), true).unwrap();
                    assert!(want.rgba.iter().any(|&c| c > 0), "{case}, view {v:?}: nothing drawn");
                    assert_eq!(got, want, "{case}, view {v:?}: bricks changed the image");
                    assert_like_cpu(&scene, &params(v), &got, &format!("{case}, view {v:?}"));
                }
            }
        }
    }
}

#[test]
fn a_scene_released_to_the_gpu_renders_the_same_and_holds_no_voxels() {
    let Some(mut ctx) = gpu() else { return };
    let views = [(90.0, 0.0), (60.0, -35.0)];
    let params = |v| view(v, 96);
    // The head CT; then the long volume in bricks with its field split, so
    // that slabs are given back brick by brick and part by part.
    for (bricked, mode, opacity) in [
        (false, SurfaceMode::Voxel, 1.0),
        (false, SurfaceMode::Smooth, 0.4),
        (true, SurfaceMode::Smooth, 1.0),
        (true, SurfaceMode::Voxel, 0.4),
    ] {
        let case = format!("bricked {bricked}, {mode:?}, opacity {opacity}");
        let mut scene = if bricked { scene_of(long_volume(2, 200), NormalMethod::Object, None) } else { head(1.0) };
        scene.set_surface(SurfaceOptions { mode, ..Default::default() });
        scene.objects.objects[1].opacity = opacity;
        scene.objects_changed();
        if bricked {
            ctx.limit_textures_3d(64);
            let (field_bytes, _) = pool_bytes(&scene);
            // Over the jump cubes' octant plane (with its alignment).
            let octant = scene.occupancy.cell_block_dims().iter().product::<usize>() as u64 + 512;
            ctx.limit_storage_bindings((field_bytes / 2).next_power_of_two().max(octant));
        }
        let mut kept = GpuRenderer::new(&ctx, &scene).unwrap();
        let want: Vec<_> = views.iter().map(|&v| kept.render_frame(&ctx, &scene, &params(v), true).unwrap()).collect();
        assert!(!scene.voxels_released());
        let mut released = GpuRenderer::new_releasing(&ctx, &mut scene).unwrap();
        assert!(scene.voxels_released(), "{case}");
        let no_normals = scene.normals.encoded.is_empty() && scene.field.as_ref().is_none_or(|f| f.normals.is_empty());
        assert!(scene.labels.labels.is_empty() && no_normals, "{case}: voxels kept");
        assert!(
            scene.occupancy.forward.is_empty() && scene.field.as_ref().is_none_or(|f| f.pages.is_empty()),
            "{case}"
        );
        assert_eq!(scene.field.is_some(), mode == SurfaceMode::Smooth, "{case}: the field's shape stays");
        if bricked {
            assert_eq!(released.texture_dims(), [30, 56, 50], "{case}: in bricks");
            let parts = released.field_bindings();
            match mode {
                SurfaceMode::Smooth => assert!((2..=4).contains(&parts), "{case}: the field in {parts} parts"),
                SurfaceMode::Voxel => assert_eq!(parts, 1, "{case}: one word of field"),
            }
        }
        for (&v, want) in views.iter().zip(&want) {
            let got = released.render_frame(&ctx, &scene, &params(v), true).unwrap();
            assert!(want.rgba.iter().any(|&c| c > 0), "{case}, view {v:?}: nothing drawn");
            assert!(&got == want, "{case}, view {v:?}: the released scene renders differently");
        }
        ctx.limit_textures_3d(u32::MAX);
        ctx.limit_storage_bindings(u64::MAX);
    }
}

/// `render`'s whole-body path: the labels go to the GPU while the smooth
/// field is made, and the field's pages while the jump cubes are made; the
/// scene then renders as one uploaded whole, opaque and translucent.
#[test]
fn a_scene_uploaded_while_it_was_made_renders_as_one_uploaded_after() {
    use surfcast::figures::session::Session;
    use surfcast::progress::Silent;
    use surfcast::scene::{load_input_with_progress, prepare_scene_alongside, Alongside, Stopwatch};
    use surfcast::surface::SurfaceField;
    let Some(ctx) = gpu() else { return };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for skin_opacity in [1.0, 0.4] {
        let opts = InputOptions {
            input: root.join("assets/headsq_ct.scn"),
            threshold: Some(vec![500.0, 1150.0]),
            opacity: vec![(LabelRef::Number(1), skin_opacity)],
            ..Default::default()
        };
        let scene = head(skin_opacity);
        let views = [(90.0, 0.0), (60.0, -35.0)];
        let params = |v| view(v, 96);
        let mut kept = GpuRenderer::new(&ctx, &scene).unwrap();
        let want: Vec<_> = views.iter().map(|&v| kept.render_frame(&ctx, &scene, &params(v), true).unwrap()).collect();
        let input = load_input_with_progress(&opts, &Silent).unwrap();
        let dims = input.labels.dims.as_array();
        let alongside = Alongside {
            during_field: Box::new(|labels: &LabelVolume| {
                let mut session = Session::open_quietly(false, true).unwrap();
                session.upload_labels(labels);
                session
            }),
            after_field: Box::new(move |session: &mut Session, field: &SurfaceField| {
                session.upload_surface(field, dims)
            }),
        };
        let (mut made, mut session) =
            prepare_scene_alongside(input, &opts, |_, _| {}, &Silent, |_| 0xff, Stopwatch::start(), alongside).unwrap();
        assert_eq!(session.uploaded_ahead(), (true, true));
        session.load_releasing(&mut made).unwrap();
        assert_eq!(session.uploaded_ahead(), (false, false), "taken by the renderer");
        assert!(made.voxels_released() && made.labels.labels.is_empty());
        for (&v, want) in views.iter().zip(&want) {
            let got = session.render(&made, &params(v), |_, _| {}).unwrap();
            assert!(want.rgba.iter().any(|&c| c > 0), "opacity {skin_opacity}, view {v:?}: nothing drawn");
            assert!(&got == want, "opacity {skin_opacity}, view {v:?}: renders differently");
        }
    }
}
