//! Whole-body volumes against the GPU's limits, reached with small volumes
//! through a test-only lower storage-buffer binding limit: a smooth field
//! over the limit is split across bindings and renders the same, and what
//! cannot fit fails with a line naming the limit.

mod common;
use common::*;
use surfcast::frame::compare;
use surfcast::gpu::renderer::GpuRenderer;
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

#[test]
fn a_smooth_field_over_the_binding_limit_is_split_and_renders_the_same() {
    let Some(mut ctx) = gpu() else { return };
    for skin_opacity in [1.0, 0.4] {
        let scene = head(skin_opacity);
        let field_bytes = scene.field.as_ref().unwrap().values.len() as u64 * 2;
        let views = [(90.0, 0.0), (90.0, 90.0), (60.0, -35.0)];
        let params =
            |(tilt, spin)| RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(128), ..Default::default() };
        let mut whole = GpuRenderer::new(&ctx, &scene).unwrap();
        assert_eq!(whole.field_bindings(), 1);
        let reference: Vec<_> =
            views.iter().map(|&v| whole.render_frame(&ctx, &scene, &params(v), true).unwrap()).collect();
        // Three parts, the last shorter, with an odd number of words each.
        ctx.limit_storage_bindings(field_bytes / 3 + 6);
        let mut split = GpuRenderer::new(&ctx, &scene).unwrap();
        assert_eq!(split.field_bindings(), 3, "opacity {skin_opacity}: the field must take three bindings");
        for (&v, want) in views.iter().zip(&reference) {
            let got = split.render_frame(&ctx, &scene, &params(v), true).unwrap();
            assert_eq!(&got, want, "opacity {skin_opacity}, view {v:?}: the split field changed the image");
            let cpu = surfcast::cpu_render::render(&scene, &params(v), true);
            let d = compare(&cpu, &got);
            assert!(
                d.frac_over_3 <= 0.01,
                "view {v:?}: GPU and CPU differ on {:.2} % of pixels",
                d.frac_over_3 * 100.0
            );
        }
        ctx.limit_storage_bindings(u64::MAX);
    }
}

#[test]
fn a_field_past_every_binding_fails_with_one_clear_line() {
    let Some(mut ctx) = gpu() else { return };
    let scene = head(1.0);
    let field_bytes = scene.field.as_ref().unwrap().values.len() as u64 * 2;
    ctx.limit_storage_bindings(field_bytes / 5);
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
