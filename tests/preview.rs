//! The viewer's preview of a big volume (voxel surfaces lit by the faces
//! the rays enter, before any normals or field exist) and its refinement:
//! the face lighting against its analytic values on both renderers, and
//! the refined scene and image against those made without a preview.

mod common;
use common::*;
use surfcast::cpu_render;
use surfcast::gpu::renderer::GpuRenderer;
use surfcast::labels::LabelVolume;
use surfcast::normals::{NormalMethod, Normals};
use surfcast::progress::Silent;
use surfcast::scene::{LoadedInput, Scene};
use surfcast::surface::{SurfaceMode, SurfaceOptions};
use surfcast::trace::phong;
use surfcast::view::RenderParams;

/// A white box (label 1) and a ball (label 2) in anisotropic voxels.
fn box_and_ball() -> LabelVolume {
    phantom([40, 36, 30], [1.0, 1.0, 1.5], |x, y, z| {
        if (6.0..20.0).contains(&x) && (8.0..28.0).contains(&y) && (5.0..24.0).contains(&z) {
            1
        } else if (x - 29.0).powi(2) + (y - 18.0).powi(2) + (1.5 * (z - 15.0)).powi(2) < 49.0 {
            2
        } else {
            0
        }
    })
}

/// A scene with no normals yet, label 1 white.
fn unsurfaced(lv: LabelVolume, surface: SurfaceOptions) -> Scene {
    let spacing = lv.spacing;
    let mut scene =
        Scene::unsurfaced(LoadedInput::from_labels(lv, None), Normals::pending(NormalMethod::Object), spacing);
    scene.objects.objects[1].color = [255, 255, 255];
    scene.objects_changed();
    scene.surface = surface;
    scene
}

/// The scene as the viewer's load makes it for a big volume: a preview of
/// `surface`.
fn preview_of(lv: LabelVolume, surface: SurfaceOptions) -> Scene {
    let mut scene = unsurfaced(lv, surface);
    scene.preview();
    scene
}

/// The scene made at once in `surface`, as without a preview.
fn direct(lv: LabelVolume, surface: SurfaceOptions) -> Scene {
    let mut scene = unsurfaced(lv, SurfaceOptions::voxel());
    scene.set_surface(surface);
    scene
}

fn views() -> [RenderParams; 3] {
    let mut flat = RenderParams { size: Some(160), tilt_deg: 35.0, spin_deg: 25.0, ..Default::default() };
    flat.shading.depth = false;
    [
        flat,
        RenderParams { size: Some(160), tilt_deg: 90.0, spin_deg: 120.0, ..Default::default() },
        RenderParams { size: Some(160), tilt_deg: -20.0, spin_deg: 250.0, ..Default::default() },
    ]
}

#[test]
fn a_preview_lights_each_voxel_by_the_face_its_ray_enters() {
    let scene = preview_of(box_and_ball(), SurfaceOptions::default());
    assert!(scene.face_lit() && scene.field.is_none() && scene.normals.is_pending());
    let p = views()[0];
    let g = scene.geometry(&p);
    // Without depth shading a face of axis a has one shade.
    let shades: Vec<f32> =
        (0..3).map(|a| 255.0 * phong(g.to_viewer[a].abs(), 0.0, &p.shading).clamp(0.0, 1.0)).collect();
    for (who, frame) in both(&scene, &p) {
        let mut seen = [0usize; 3];
        let mut white = 0;
        for (i, &l) in frame.ids.iter().enumerate() {
            if l != 1 {
                continue;
            }
            white += 1;
            let red = frame.rgba[4 * i] as f32;
            let a = (0..3).min_by(|&a, &b| (shades[a] - red).abs().total_cmp(&(shades[b] - red).abs())).unwrap();
            assert!((shades[a] - red).abs() <= 1.0, "{who}: pixel {i} has {red}, no face's shade ({shades:?})");
            seen[a] += 1;
        }
        assert!(white > 2000, "{who}: the box covers {white} pixels");
        // Three faces of the box face the viewer.
        assert!(seen.iter().all(|&n| n > 100), "{who}: faces seen {seen:?}");
    }
}

#[test]
fn the_gpu_draws_a_preview_as_the_cpu_reference_does() {
    let Some(ctx) = gpu() else { return };
    let scene = preview_of(box_and_ball(), SurfaceOptions::default());
    let mut r = GpuRenderer::new(&ctx, &scene).unwrap();
    for p in views() {
        let cpu = cpu_render::render(&scene, &p, true);
        let gpu = r.render_frame(&ctx, &scene, &p, true).unwrap();
        let ids = gpu.ids.iter().zip(&cpu.ids).filter(|(a, b)| a != b).count();
        let colours = gpu.rgba.iter().zip(&cpu.rgba).filter(|(a, b)| a.abs_diff(**b) > 2).count();
        assert!(cpu.ids.iter().filter(|&&l| l != 0).count() > 3000);
        assert!(ids <= 3 && colours <= 12, "{ids} ids and {colours} colour bytes differ");
    }
}

#[test]
fn refining_a_preview_gives_the_scene_and_images_made_without_one() {
    for mode in [SurfaceMode::Smooth, SurfaceMode::Voxel] {
        let surface = SurfaceOptions { mode, ..Default::default() };
        let mut refined = preview_of(box_and_ball(), surface);
        let preview_frames: Vec<_> = views().iter().map(|p| cpu_render::render(&refined, p, true)).collect();
        let work = refined.refinement(surface);
        assert!(refined.labels.labels.is_empty(), "the refinement takes the labels");
        refined.refined(work.run(&Silent));
        let made = direct(box_and_ball(), surface);
        assert!(!refined.face_lit());
        assert_eq!(refined.labels.labels, made.labels.labels);
        assert_eq!(refined.surface, made.surface);
        match (&refined.field, &made.field) {
            (Some(a), Some(b)) => {
                assert!(a.pages == b.pages);
                assert_eq!(a.normals, b.normals);
            }
            (None, None) => assert_eq!(refined.normals.encoded, made.normals.encoded),
            _ => panic!("{mode}: one scene has a field and the other not"),
        }
        assert_eq!(refined.occupancy.forward, made.occupancy.forward, "{mode}: jump cubes");
        for (p, preview) in views().iter().zip(&preview_frames) {
            let a = cpu_render::render(&refined, p, true);
            assert!(a == cpu_render::render(&made, p, true), "{mode}: the refined CPU image differs");
            assert!(a.rgba != preview.rgba, "{mode}: the refined image is still the preview");
        }
    }
}

#[test]
fn a_refinement_uploaded_apart_replaces_the_preview_on_the_gpu() {
    let Some(ctx) = gpu() else { return };
    for mode in [SurfaceMode::Smooth, SurfaceMode::Voxel] {
        let surface = SurfaceOptions { mode, ..Default::default() };
        let mut refined = preview_of(box_and_ball(), surface);
        let mut renderer = GpuRenderer::new(&ctx, &refined).unwrap();
        // The renderer has drawn the preview (its bind groups name the
        // placeholders) before it takes the refined surfaces.
        for p in views() {
            renderer.render_frame(&ctx, &refined, &p, true).unwrap();
        }
        let mut done = refined.refinement(surface).run(&Silent);
        let textures = GpuRenderer::upload_refined(&ctx, refined.dims(), &mut done).unwrap();
        refined.refined(done);
        renderer.take_surface(&ctx, &refined, textures).unwrap();
        let mut made = direct(box_and_ball(), surface);
        let mut fresh = GpuRenderer::new(&ctx, &made).unwrap();
        // A smooth field's normals are on the GPU alone; voxel ones stay.
        let smooth = mode == SurfaceMode::Smooth;
        let normals_held = match &refined.field {
            Some(f) => !f.normals.is_empty(),
            None => !refined.normals.encoded.is_empty(),
        };
        assert_eq!(normals_held, !smooth, "{mode}");
        assert_eq!(refined.voxels_released(), smooth, "{mode}");
        for p in views() {
            let a = renderer.render_frame(&ctx, &refined, &p, true).unwrap();
            assert!(a == fresh.render_frame(&ctx, &made, &p, true).unwrap(), "{mode}: the GPU images differ");
            // Picking still finds what the image shows.
            let g = refined.geometry(&p);
            for (u, v) in [(80, 80), (60, 90), (100, 70), (40, 40)] {
                let (x, y) = (cpu_render::pick(&refined, &g, u, v), cpu_render::pick(&made, &g, u, v));
                assert_eq!(x.map(|h| (h.label, h.voxel)), y.map(|h| (h.label, h.voxel)), "{mode}: pick at ({u}, {v})");
            }
        }
        // A colour edit after it (the normals are not uploaded again).
        for scene in [&mut refined, &mut made] {
            scene.objects.objects[2].color = [10, 200, 30];
            scene.objects_changed();
        }
        renderer.update_objects(&ctx, &refined).unwrap();
        fresh.update_objects(&ctx, &made).unwrap();
        let p = views()[1];
        let a = renderer.render_frame(&ctx, &refined, &p, true).unwrap();
        assert!(a == fresh.render_frame(&ctx, &made, &p, true).unwrap(), "{mode}: after a colour edit");
        assert!(a.ids.contains(&2));
    }
}
