//! Empty-space skipping must not change a single pixel: frames with and
//! without it are identical, on the CPU and on the GPU.

mod common;
use common::*;
use surfcast::cpu_render;
use surfcast::gpu::renderer::GpuRenderer;
use surfcast::normals::NormalMethod;
use surfcast::scene::Scene;
use surfcast::view::RenderParams;

fn angles() -> Vec<(f32, f32)> {
    vec![
        (0.0, 0.0),
        (90.0, 0.0),
        (90.0, 90.0),
        (45.0, 45.0),
        (33.3, -71.7),
        (-120.0, 17.0),
        (90.0, 45.0),
        (12.5, 180.0),
    ]
}

fn assert_identical(scene: &Scene, what: &str, size: u32) {
    let gpu = gpu().map(|ctx| {
        let r = GpuRenderer::new(&ctx, scene).unwrap();
        (ctx, r)
    });
    let mut gpu = gpu;
    for (tilt, spin) in angles() {
        let p = RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(size), ..Default::default() };
        let plain = cpu_render::render(scene, &p, false);
        let skip = cpu_render::render(scene, &p, true);
        assert!(plain.ids.iter().any(|&i| i != 0), "{what}: something is visible");
        assert_eq!(plain, skip, "{what}: CPU skipping changed the image at tilt {tilt} spin {spin}");
        if let Some((ctx, r)) = &mut gpu {
            let plain = r.render_frame(ctx, scene, &p, false).unwrap();
            let skip = r.render_frame(ctx, scene, &p, true).unwrap();
            let differ = plain.ids.iter().zip(&skip.ids).filter(|(a, b)| a != b).count();
            assert_eq!(differ, 0, "{what}: GPU skipping changed {differ} ids at tilt {tilt} spin {spin}");
            assert!(plain.rgba == skip.rgba, "{what}: GPU skipping changed colours at tilt {tilt} spin {spin}");
        }
    }
}

/// A deterministic pseudo-random sparse volume: isolated voxels and small
/// clusters are where a wrong jump would show.
fn speckle(n: [usize; 3], density: u32) -> surfcast::labels::LabelVolume {
    phantom(n, [1.0; 3], |x, y, z| {
        // A hash of the voxel position, as a stateless random source.
        let mut h = (x as u32).wrapping_mul(73_856_093)
            ^ (y as u32).wrapping_mul(19_349_663)
            ^ (z as u32).wrapping_mul(83_492_791);
        h ^= h >> 13;
        h = h.wrapping_mul(0x5bd1_e995);
        h ^= h >> 15;
        if h % 1000 < density {
            (1 + (h >> 10) % 5) as u16
        } else {
            0
        }
    })
}

#[test]
fn a_scene_keeping_its_views_octants_renders_every_view_as_before() {
    // `render` keeps only the jump cubes of the views it draws. Those views
    // use them; any other is traced without skipping, as exactly.
    for smooth in [false, true] {
        let make = || {
            let mut scene = scene_of(speckle([48, 40, 36], 3), NormalMethod::Object, None);
            if smooth {
                scene.set_surface(surfcast::surface::SurfaceOptions::default());
            }
            scene
        };
        let full = make();
        let mut kept = make();
        let views: Vec<RenderParams> = angles()
            .into_iter()
            .map(|(tilt, spin)| RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(96), ..Default::default() })
            .collect();
        kept.keep_octants_of(&views[..2]);
        let octants = kept.occupancy.octants;
        assert!(octants.count_ones() <= 2 && octants != 0, "smooth {smooth}: octants {octants:08b}");
        assert_eq!(kept.occupancy.forward.len(), octants.count_ones() as usize * kept.occupancy.plane_len());
        // Built for those octants alone, as `render` builds a whole-body
        // scene.
        let mut built = make();
        built.occupancy.octants = octants;
        // (New visibility, then the old again, so that the cubes are built.)
        built.objects.hide(&[1]);
        built.objects_changed();
        built.objects.objects[1].visible = true;
        built.objects_changed();
        assert!(built.occupancy.forward == kept.occupancy.forward, "smooth {smooth}: the kept planes, built");
        let gpu = gpu();
        for p in &views {
            let reference = cpu_render::render(&full, p, true);
            assert_eq!(cpu_render::render(&kept, p, true), reference, "smooth {smooth}: CPU, {p:?}");
            if let Some(ctx) = &gpu {
                let expected = GpuRenderer::new(ctx, &full).unwrap().render_frame(ctx, &full, p, true).unwrap();
                let frame = GpuRenderer::new(ctx, &kept).unwrap().render_frame(ctx, &kept, p, true).unwrap();
                assert!(frame == expected, "smooth {smooth}: GPU, tilt {} spin {}", p.tilt_deg, p.spin_deg);
            }
        }
    }
}

#[test]
fn skipping_is_exact_on_sparse_random_voxels() {
    let scene = scene_of(speckle([70, 53, 41], 2), NormalMethod::Object, None);
    assert_identical(&scene, "speckle", 160);
}

#[test]
fn skipping_is_exact_with_hidden_objects() {
    let mut scene = scene_of(speckle([64, 64, 64], 3), NormalMethod::Object, None);
    scene.objects.hide(&[1, 3]);
    scene.objects_changed();
    assert_identical(&scene, "speckle, 1 and 3 hidden", 128);
}

#[test]
fn skipping_is_exact_on_the_real_ct_and_atlas() {
    if let Some(mut scene) = real_scene("cranium_labels.scn", NormalMethod::Object) {
        assert_identical(&scene, "cranium", 256);
        scene.objects.show_only(&[2]);
        scene.objects_changed();
        assert_identical(&scene, "cranium bone", 256);
        // Smooth, with the skin cut by the low z face: rays along that face
        // skip the shell that its closing surface leaves (see
        // `SurfaceField::with_face_insets`).
        scene.objects.show_only(&[1, 2]);
        scene.objects_changed();
        scene.set_surface(surfcast::surface::SurfaceOptions::default());
        let insets = scene.field.as_ref().expect("a smooth field").face_insets;
        assert!(insets[0][2] < 0.9, "the skin is cut by the low z face: insets {insets:?}");
        assert_identical(&scene, "cranium smooth", 256);
    }
    if let Some(mut scene) = real_scene("aal.nii.gz", NormalMethod::Object) {
        scene.objects.hide(&(1..=40).collect::<Vec<u16>>());
        scene.objects_changed();
        assert_identical(&scene, "aal, 1..40 hidden", 256);
        // And the smooth surfaces, which reach beyond their voxels.
        scene.set_surface(surfcast::surface::SurfaceOptions::default());
        assert_identical(&scene, "aal smooth, 1..40 hidden", 256);
    }
}

#[test]
fn smooth_skipping_is_exact_with_hidden_objects() {
    let mut scene = scene_of(speckle([64, 64, 64], 3), NormalMethod::Object, None);
    scene.set_surface(surfcast::surface::SurfaceOptions::default());
    scene.objects.hide(&[1, 3]);
    scene.objects_changed();
    assert_identical(&scene, "smooth speckle, 1 and 3 hidden", 128);
}

#[test]
fn nothing_visible_renders_background() {
    let mut scene = scene_of(speckle([32, 32, 32], 5), NormalMethod::Object, None);
    scene.objects.set_all_visible(false);
    scene.objects_changed();
    let p = RenderParams { tilt_deg: 20.0, spin_deg: 30.0, size: Some(64), ..Default::default() };
    assert!(cpu_render::render(&scene, &p, true).ids.iter().all(|&i| i == 0));
    if let Some(ctx) = gpu() {
        let mut r = GpuRenderer::new(&ctx, &scene).unwrap();
        assert!(r.render_frame(&ctx, &scene, &p, true).unwrap().ids.iter().all(|&i| i == 0));
    }
}
