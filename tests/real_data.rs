//! The real CT and atlas: GPU against the CPU reference, and the three
//! orientations of SPEC.md. Skipped (with a message) without ../shared/data.

mod common;
use common::*;
use surfcast::cpu_render;
use surfcast::frame::compare;
use surfcast::gpu::renderer::GpuRenderer;
use surfcast::normals::NormalMethod;
use surfcast::scene::{load_scene, InputOptions};
use surfcast::surface::{Placement, SurfaceMode, SurfaceOptions};
use surfcast::view::RenderParams;

fn views() -> Vec<RenderParams> {
    [(90.0, 0.0), (90.0, 90.0), (0.0, 0.0), (30.0, -135.0), (-60.0, 200.0)]
        .into_iter()
        .map(|(tilt_deg, spin_deg)| RenderParams { tilt_deg, spin_deg, size: Some(512), ..Default::default() })
        .collect()
}

/// In both surface modes (the scene's mode is restored after).
fn gpu_matches_cpu(scene: &mut surfcast::scene::Scene, what: &str) {
    let Some(ctx) = gpu() else { return };
    let mut r = GpuRenderer::new(&ctx, scene).unwrap();
    let first = scene.surface;
    for mode in [SurfaceMode::Voxel, SurfaceMode::Smooth] {
        scene.set_surface(SurfaceOptions { mode, ..first });
        r.update_objects(&ctx, scene).unwrap();
        gpu_matches_cpu_in_mode(&ctx, &mut r, scene, &format!("{what} {mode}"));
    }
    scene.set_surface(first);
}

fn gpu_matches_cpu_in_mode(
    ctx: &surfcast::gpu::GpuContext,
    r: &mut GpuRenderer,
    scene: &surfcast::scene::Scene,
    what: &str,
) {
    for p in views() {
        let cpu = cpu_render::render(scene, &p, true);
        let gpu = r.render_frame(ctx, scene, &p, true).unwrap();
        let d = compare(&gpu, &cpu);
        eprintln!(
            "{what} tilt {} spin {}: mean |diff| {:.4}, over 3: {:.4} %, ids differ {}",
            p.tilt_deg,
            p.spin_deg,
            d.mean_abs,
            d.frac_over_3 * 100.0,
            d.ids_differ
        );
        assert!(d.mean_abs <= 1.0, "{what}: mean difference {}", d.mean_abs);
        assert!(d.frac_over_3 <= 0.01, "{what}: {} % of pixels differ by more than 3", d.frac_over_3 * 100.0);
        assert!(gpu.ids.iter().filter(|&&i| i != 0).count() > 20_000, "{what}: the head is in view");
    }
}

#[test]
fn gpu_matches_cpu_on_the_ct_label_map_object_normals() {
    let Some(mut scene) = real_scene("cranium_labels.scn", NormalMethod::Object) else { return };
    gpu_matches_cpu(&mut scene, "cranium object");
}

#[test]
fn gpu_matches_cpu_on_the_ct_with_scene_normals() {
    let Some(dir) = data_dir() else { return };
    let opts = InputOptions {
        input: dir.join("cranium_labels.scn"),
        scene: Some(dir.join("cranium_ct.scn")),
        normals: NormalMethod::Scene,
        ..Default::default()
    };
    let mut scene = load_scene(&opts, |_, _| {}).unwrap();
    gpu_matches_cpu(&mut scene, "cranium scene");
}

#[test]
fn gpu_matches_cpu_on_the_thresholded_ct() {
    // Smooth mode follows the scan's iso-surface at 1250 (bone).
    let Some(dir) = data_dir() else { return };
    let opts = InputOptions { input: dir.join("cranium_ct.scn"), threshold: Some(vec![1250.0]), ..Default::default() };
    let mut scene = load_scene(&opts, |_, _| {}).unwrap();
    assert!(scene.thresholds.is_some() && scene.field.is_some());
    gpu_matches_cpu(&mut scene, "cranium thresholded");
}

#[test]
fn the_ct_label_map_placed_by_its_scan_draws_what_thresholding_the_scan_draws() {
    // The labels are the CT's thresholds 882 and 1250 (its README): with
    // `--place scene` their smooth surfaces are the CT's iso-surfaces, as
    // `--threshold` draws them, with the bone alone and with every object.
    let Some(dir) = data_dir() else { return };
    let placed = InputOptions {
        input: dir.join("cranium_labels.scn"),
        scene: Some(dir.join("cranium_ct.scn")),
        surface: SurfaceOptions { place: Placement::Scene, ..Default::default() },
        ..Default::default()
    };
    let thresholded =
        InputOptions { input: dir.join("cranium_ct.scn"), threshold: Some(vec![882.0, 1250.0]), ..Default::default() };
    let filtered = InputOptions { surface: SurfaceOptions::default(), ..placed.clone() };
    let mut scenes = [&placed, &thresholded, &filtered].map(|o| load_scene(o, |_, _| {}).unwrap());
    assert_eq!(scenes[0].labels.to_vec(), scenes[1].labels.to_vec(), "the labels are the CT's thresholds");
    let found = scenes[0].boundaries.clone().expect("--place scene finds the boundaries");
    assert_eq!(found.agreement().0, found.agreement().1, "{}", found.summary());
    for shown in [None, Some(2u16)] {
        for scene in scenes.iter_mut() {
            if let Some(l) = shown {
                scene.objects.show_only(&[l]);
                scene.objects_changed();
            }
        }
        for p in views().into_iter().take(2).map(|p| RenderParams { size: Some(256), ..p }) {
            let [a, b, c] = [0, 1, 2].map(|k| cpu_render::render(&scenes[k], &p, true));
            let (same, apart) = (compare(&a, &b), compare(&c, &b));
            let what = format!("{shown:?} tilt {} spin {}", p.tilt_deg, p.spin_deg);
            eprintln!(
                "{what}: placed against thresholded {:.3} (ids {}), filtered against thresholded {:.3} (ids {})",
                same.mean_abs, same.ids_differ, apart.mean_abs, apart.ids_differ
            );
            // The thresholds found are the CT's to within a step of 1 HU.
            assert!(same.mean_abs <= 0.05 && same.ids_differ <= 30, "{what}: placed {same:?}");
            assert!(
                apart.mean_abs > 3.0 * same.mean_abs,
                "{what}: the filtered labels draw as near: the test shows nothing"
            );
        }
    }
    // And the GPU draws it as the CPU does.
    let Some(ctx) = gpu() else { return };
    let mut r = GpuRenderer::new(&ctx, &scenes[0]).unwrap();
    gpu_matches_cpu_in_mode(&ctx, &mut r, &scenes[0], "cranium bone placed by the CT");
}

#[test]
fn gpu_matches_cpu_on_the_atlas() {
    let Some(mut scene) = real_scene("aal.nii.gz", NormalMethod::Object) else { return };
    gpu_matches_cpu(&mut scene, "aal");
}

/// Least-squares slope of `b` against `a`.
fn slope(pairs: &[(f64, f64)]) -> f64 {
    let n = pairs.len() as f64;
    let (ma, mb) = (pairs.iter().map(|p| p.0).sum::<f64>() / n, pairs.iter().map(|p| p.1).sum::<f64>() / n);
    let cov: f64 = pairs.iter().map(|p| (p.0 - ma) * (p.1 - mb)).sum();
    let var: f64 = pairs.iter().map(|p| (p.0 - ma).powi(2)).sum();
    cov / var
}

#[test]
fn the_three_orientations_of_the_spec() {
    let Some(scene) = real_scene("cranium_labels.scn", NormalMethod::Object) else { return };
    // (tilt, spin, ray axis and sign, voxel axis along image columns with
    // its sign, voxel axis along image rows with its sign)
    let cases = [
        // From below, the face (anterior, small y) at the top.
        (0.0, 0.0, (2, 1), (0, 1.0), (1, 1.0)),
        // From the front, the top of the head (large z) up.
        (90.0, 0.0, (1, 1), (0, 1.0), (2, -1.0)),
        // From the side, the face (small y) on the left, the head up.
        (90.0, 90.0, (0, -1), (1, 1.0), (2, -1.0)),
    ];
    for (tilt, spin, (ray_axis, ray_sign), (col_axis, col_sign), (row_axis, row_sign)) in cases {
        let p = RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(256), ..Default::default() };
        let g = scene.geometry(&p);
        for a in 0..3 {
            if a == ray_axis {
                assert_eq!(g.step[a], ray_sign, "tilt {tilt} spin {spin}: ray along axis {a}");
            } else {
                assert_eq!(g.step[a], 0, "tilt {tilt} spin {spin}: the ray must not move along axis {a}");
            }
        }
        let mut cols = Vec::new();
        let mut rows = Vec::new();
        for v in (0..g.height).step_by(4) {
            for u in (0..g.width).step_by(4) {
                if let Some(h) = cpu_render::pick(&scene, &g, u, v) {
                    cols.push((u as f64, h.voxel[col_axis] as f64));
                    rows.push((v as f64, h.voxel[row_axis] as f64));
                }
            }
        }
        assert!(cols.len() > 500, "the head is in view");
        let (sc, sr) = (slope(&cols), slope(&rows));
        let s = &scene.spacing;
        // At the natural size a pixel is the smallest voxel side (1 voxel in
        // x and y, 0.957/1.5 voxels in z); at 256 pixels it is larger.
        let scale = surfcast::view::default_size(scene.dims(), *s) as f64 / 256.0;
        let expect = |axis: usize| scale * s[0].min(s[2]) as f64 / s[axis] as f64;
        assert!(
            (sc - col_sign * expect(col_axis)).abs() < 0.02,
            "tilt {tilt} spin {spin}: columns move axis {col_axis} by {sc} voxels a pixel"
        );
        assert!(
            (sr - row_sign * expect(row_axis)).abs() < 0.02,
            "tilt {tilt} spin {spin}: rows move axis {row_axis} by {sr} voxels a pixel"
        );
    }
    // Anatomy, not just axes: in the front view the nose is the nearest
    // point and lies in the middle columns, in the lower half of the head.
    let p = RenderParams { tilt_deg: 90.0, spin_deg: 0.0, size: Some(256), ..Default::default() };
    let g = scene.geometry(&p);
    let mut nearest = (f32::MAX, 0u32, 0u32);
    let mut rows_with_head = Vec::new();
    for v in 0..g.height {
        for u in 0..g.width {
            if let Some(h) = cpu_render::pick(&scene, &g, u, v) {
                rows_with_head.push(v);
                if h.t < nearest.0 && h.label == 1 {
                    nearest = (h.t, u, v);
                }
            }
        }
    }
    let (top, bottom) = (*rows_with_head.iter().min().unwrap(), *rows_with_head.iter().max().unwrap());
    let (_, nu, nv) = nearest;
    assert!((nu as f64 - g.width as f64 / 2.0).abs() < 0.1 * g.width as f64, "nose column {nu}");
    assert!(nv > (top + bottom) / 2, "the nose (row {nv}) is below the middle of the head ({top}..{bottom}): head up");
}
