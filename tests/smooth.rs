//! Smooth surfaces: analytic balls in both modes, one-voxel plates, touching
//! objects, hiding, the iso-surface of a scan, exact skipping, and the GPU
//! against the CPU reference.

mod common;
use common::*;
use glam::Vec3;
use surfcast::cpu_render;
use surfcast::frame::Frame;
use surfcast::gpu::renderer::GpuRenderer;
use surfcast::labels::LabelVolume;
use surfcast::normals::NormalMethod;
use surfcast::scene::{LoadedInput, Scene};
use surfcast::surface::{Boundaries, Placement, SurfaceMode, SurfaceOptions};
use surfcast::trace::phong;
use surfcast::view::RenderParams;

fn mode(m: SurfaceMode) -> SurfaceOptions {
    SurfaceOptions { mode: m, ..Default::default() }
}

fn scene_in(lv: LabelVolume, m: SurfaceMode) -> Scene {
    let mut scene = scene_of(lv, NormalMethod::Object, None);
    scene.set_surface(mode(m));
    scene
}

/// A ball of radius `r_mm` at the centre of a volume with `margin` voxels
/// around it.
fn ball(r_mm: f32, spacing: [f32; 3]) -> (LabelVolume, Vec3) {
    let s = Vec3::from(spacing);
    let n = [0, 1, 2].map(|a| (2.0 * r_mm / spacing[a]).ceil() as usize + 8);
    let c_mm = Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32) * s * 0.5;
    (phantom(n, spacing, |x, y, z| ((Vec3::new(x, y, z) * s - c_mm).length() < r_mm) as u16), c_mm)
}

/// Mean |error| (grey levels) of the red channel against the analytic
/// sphere's Phong + depth shading, over the pixels within 0.9 R of its
/// centre on screen; and how many of those missed the ball.
fn ball_error(frame: &Frame, scene: &Scene, p: &RenderParams, c_mm: Vec3, r_mm: f32) -> (f64, usize) {
    let g = scene.geometry(p);
    let (mut sum, mut count, mut missing) = (0.0f64, 0usize, 0usize);
    for v in 0..g.height {
        for u in 0..g.width {
            let (tc, r2) = closest_approach(&g, u, v, c_mm);
            if r2 > (0.9 * r_mm).powi(2) {
                continue;
            }
            let px = (v * g.width + u) as usize;
            if frame.ids[px] != 1 {
                missing += 1;
            }
            let h = (r_mm * r_mm - r2).sqrt();
            let expected = 255.0 * phong(h / r_mm, (tc - h) * g.depth_scale, &p.shading).clamp(0.0, 1.0);
            sum += (frame.rgba[px * 4] as f32 - expected).abs() as f64;
            count += 1;
        }
    }
    (sum / count as f64, missing)
}

/// Renders the ball in both modes and checks smooth mode's mean error.
fn check_ball(r_mm: f32, spacing: [f32; 3], p: RenderParams, smooth_limit: f64) {
    let (lv, c_mm) = ball(r_mm, spacing);
    for m in [SurfaceMode::Voxel, SurfaceMode::Smooth] {
        let scene = scene_in(lv.clone(), m);
        for (who, frame) in both(&scene, &p) {
            let (mean, missing) = ball_error(&frame, &scene, &p, c_mm, r_mm);
            eprintln!("ball R {r_mm} mm, voxels {spacing:?}, {m}, {who}: mean |error| {mean:.2} grey levels");
            assert_eq!(missing, 0, "{who} {m}: pixels inside the ball missed it");
            if m == SurfaceMode::Smooth {
                assert!(mean <= smooth_limit, "{who}: smooth mean error {mean:.2} over {smooth_limit}");
            }
        }
    }
}

#[test]
fn ball_of_36_mm_in_1_mm_voxels() {
    check_ball(36.0, [1.0; 3], RenderParams { size: Some(256), ..Default::default() }, 1.5);
    let oblique = RenderParams { size: Some(256), tilt_deg: 35.0, spin_deg: -50.0, ..Default::default() };
    check_ball(36.0, [1.0; 3], oblique, 1.5);
}

#[test]
fn ball_of_36_mm_in_thick_slices() {
    let p = RenderParams { size: Some(256), tilt_deg: 90.0, spin_deg: 20.0, ..Default::default() };
    check_ball(36.0, [1.0, 1.0, 3.0], p, 4.5);
}

#[test]
fn ball_of_6_voxels() {
    check_ball(6.0, [1.0; 3], RenderParams { size: Some(256), tilt_deg: 20.0, ..Default::default() }, 4.5);
}

/// A one-voxel plate (z = 10) of 20 x 20 voxels in a 30^3 volume.
fn plate() -> LabelVolume {
    phantom([30, 30, 21], [1.0; 3], |x, y, z| {
        ((5.0..25.0).contains(&x) && (5.0..25.0).contains(&y) && z as i32 == 10) as u16
    })
}

#[test]
fn one_voxel_plate_has_no_holes_and_every_pixel_is_lit() {
    // Face on (tilt 0 looks along +z), then oblique: every pixel well inside
    // the plate's outline hits it, and none is darker than the face seen
    // head on, at the far end of the depth ramp, would be.
    for m in [SurfaceMode::Voxel, SurfaceMode::Smooth] {
        let scene = scene_in(plate(), m);
        for p in [
            RenderParams { size: Some(120), ..Default::default() },
            RenderParams { size: Some(120), tilt_deg: 40.0, spin_deg: 25.0, ..Default::default() },
        ] {
            let g = scene.geometry(&p);
            let face_cos = g.to_viewer.z.abs();
            let least = 255.0 * phong(face_cos, 1.0, &p.shading) - 2.0;
            for (who, frame) in both(&scene, &p) {
                let (mut inside, mut holes, mut dark) = (0, 0, 0);
                for v in 0..g.height {
                    for u in 0..g.width {
                        // Where the ray crosses the plate's middle plane.
                        let o = g.ray_origin(u, v);
                        let t = (10.5 - o.z) / g.dir.z;
                        let q = o + g.dir * t;
                        if !(6.0..24.0).contains(&q.x) || !(6.0..24.0).contains(&q.y) {
                            continue;
                        }
                        inside += 1;
                        let px = (v * g.width + u) as usize;
                        if frame.ids[px] != 1 {
                            holes += 1;
                        } else if (frame.rgba[px * 4] as f32) < least {
                            dark += 1;
                        }
                    }
                }
                eprintln!("plate {m} {who} tilt {}: {inside} px, {holes} holes, {dark} dark", p.tilt_deg);
                assert!(inside > 1000);
                assert_eq!(holes, 0, "{m} {who}: holes in a one-voxel plate");
                assert_eq!(dark, 0, "{m} {who}: pixels of the plate darker than its face");
            }
        }
    }
}

#[test]
fn one_voxel_vessels_keep_their_thickness_at_every_sampling_phase() {
    // A vessel one voxel across, along z, seen from the side at about 1.5
    // pixels a voxel: a smooth surface half a voxel across fell between the
    // pixel rows (at 64 pixels, none hit it). Image sides from 58 to 65 put
    // the rows at every phase to it. Along the middle of its length every
    // column hits it, and it covers nearly as many pixels as its voxels.
    let vessel = phantom([21, 21, 30], [1.0; 3], |x, y, z| (x == 10.5 && y == 10.5 && (3.0..27.0).contains(&z)) as u16);
    let [voxel, smooth] = [SurfaceMode::Voxel, SurfaceMode::Smooth].map(|m| scene_in(vessel.clone(), m));
    for side in 58..=65 {
        let p = RenderParams { size: Some(side), spin_deg: 90.0, ..Default::default() };
        let hits = |frame: &Frame| -> Vec<(u32, u32)> {
            (0..side * side).filter(|&i| frame.ids[i as usize] == 1).map(|i| (i % side, i / side)).collect()
        };
        let exact = hits(&cpu_render::render(&voxel, &p, true));
        let (u0, u1) = (exact.iter().map(|h| h.0).min().unwrap(), exact.iter().map(|h| h.0).max().unwrap());
        let (v0, v1) = (exact.iter().map(|h| h.1).min().unwrap(), exact.iter().map(|h| h.1).max().unwrap());
        assert!(u1 - u0 > 4 * (v1 - v0), "side {side}: the vessel should lie along the image's rows");
        let middle = (u0 + (u1 - u0) / 5)..=(u1 - (u1 - u0) / 5);
        for (who, frame) in both(&smooth, &p) {
            let got = hits(&frame);
            let empty: Vec<u32> = middle.clone().filter(|u| !got.iter().any(|h| h.0 == *u)).collect();
            eprintln!("vessel, side {side}, {who}: {} px against {} in voxel mode", got.len(), exact.len());
            assert!(empty.is_empty(), "side {side}, {who}: columns {empty:?} miss the vessel");
            assert!(got.len() * 10 >= exact.len() * 7, "side {side}, {who}: {} px against {}", got.len(), exact.len());
        }
    }
}

#[test]
fn touching_objects_leave_no_gap_along_their_boundary() {
    // Two half balls, labels 1 and 2, meeting in the plane x = 20.
    let s = Vec3::ONE;
    let c = Vec3::splat(20.0);
    let lv = phantom([40, 40, 40], [1.0; 3], |x, y, z| {
        let inside = (Vec3::new(x, y, z) * s - c).length() < 15.0;
        match (inside, x < 20.0) {
            (false, _) => 0,
            (true, true) => 1,
            (true, false) => 2,
        }
    });
    for p in [
        RenderParams { size: Some(160), ..Default::default() },
        RenderParams { size: Some(160), tilt_deg: 30.0, spin_deg: 60.0, ..Default::default() },
    ] {
        let scene = scene_in(lv.clone(), SurfaceMode::Smooth);
        let g = scene.geometry(&p);
        for (who, frame) in both(&scene, &p) {
            // Along every image row, between the first and last object
            // pixel, no background: the union has no seam.
            let mut gaps = 0;
            let mut both_labels = 0;
            for v in 0..g.height as usize {
                let row = &frame.ids[v * g.width as usize..(v + 1) * g.width as usize];
                let hit: Vec<usize> = (0..row.len()).filter(|&i| row[i] != 0).collect();
                if let (Some(&a), Some(&b)) = (hit.first(), hit.last()) {
                    gaps += row[a..=b].iter().filter(|&&l| l == 0).count();
                    if row.contains(&1) && row.contains(&2) {
                        both_labels += 1;
                    }
                }
            }
            eprintln!("touching {who} tilt {}: {gaps} gaps, {both_labels} rows with both", p.tilt_deg);
            assert!(both_labels > 20, "{who}: the two objects should both show");
            assert_eq!(gaps, 0, "{who}: background between touching objects");
        }
    }
}

#[test]
fn hiding_in_smooth_mode_reveals_what_is_behind_and_showing_restores() {
    // Label 1 (a slab at small z) in front of label 2 (a ball) seen from
    // below (tilt 0 looks along +z).
    let lv = phantom([40, 40, 40], [1.0; 3], |x, y, z| {
        if (4.0..8.0).contains(&z) {
            1
        } else if (Vec3::new(x, y, z) - Vec3::new(20.0, 20.0, 24.0)).length() < 10.0 {
            2
        } else {
            0
        }
    });
    let mut scene = scene_in(lv, SurfaceMode::Smooth);
    let p = RenderParams { size: Some(100), ..Default::default() };
    let before = cpu_render::render(&scene, &p, true);
    let centre = (50 * 100 + 50) as usize;
    assert_eq!(before.ids[centre], 1);
    scene.objects.hide(&[1]);
    scene.objects_changed();
    for (who, frame) in both(&scene, &p) {
        assert_eq!(frame.ids[centre], 2, "{who}: the ball behind shows");
        assert!(frame.ids.iter().all(|&l| l != 1), "{who}: nothing of the hidden slab");
        // And the ball is a proper ball: its disc, not a slab's shadow.
        let disc = frame.ids.iter().filter(|&&l| l == 2).count() as f32;
        let g = scene.geometry(&p);
        let px_mm = g.du.length();
        let expected = std::f32::consts::PI * (10.0 / px_mm).powi(2);
        assert!((disc / expected - 1.0).abs() < 0.1, "{who}: disc {disc} px, expected {expected}");
    }
    scene.objects.show_only(&[1, 2]);
    scene.objects_changed();
    let after = cpu_render::render(&scene, &p, true);
    assert_eq!(before.rgba, after.rgba, "showing again gives the first image back");
}

/// A scan whose intensity falls linearly with the distance from the
/// centre of 40^3 unit voxels, its iso-surface at 1000 the sphere of radius
/// 12.3 voxels about `c`; and the labels thresholding it there makes.
fn scan_ball() -> (Vec<f32>, LabelVolume, Vec3, f32) {
    let n = [40usize, 40, 40];
    let c = Vec3::splat(20.0);
    let r = 12.3f32;
    let intensity: Vec<f32> = (0..n[0] * n[1] * n[2])
        .map(|i| {
            let p = Vec3::new((i % 40) as f32, ((i / 40) % 40) as f32, (i / 1600) as f32) + Vec3::splat(0.5);
            1000.0 + 100.0 * (r - (p - c).length())
        })
        .collect();
    let labels =
        phantom(n, [1.0; 3], |x, y, z| (1000.0 + 100.0 * (r - (Vec3::new(x, y, z) - c).length()) >= 1000.0) as u16);
    (intensity, labels, c, r)
}

/// The worst depth error (voxels) of the scene's smooth hits against the
/// sphere of radius `r` about `c`, over the rays within 0.9 r of its
/// centre, and how many rays that is.
fn sphere_depth_error(scene: &Scene, c: Vec3, r: f32) -> (f32, usize) {
    let p = RenderParams { size: Some(128), tilt_deg: 25.0, spin_deg: 40.0, ..Default::default() };
    let g = scene.geometry(&p);
    let data = scene.trace_data();
    let (mut worst, mut count) = (0.0f32, 0);
    for v in 0..g.height {
        for u in 0..g.width {
            let o = g.ray_origin(u, v);
            let d = g.dir.normalize();
            let w = c - o;
            let tc = w.dot(d);
            let r2 = w.length_squared() - tc * tc;
            if r2 > (0.9 * r).powi(2) {
                continue;
            }
            let hit = surfcast::trace::trace(&g, o, &data, true).expect("rays through the sphere hit it");
            // t is in mm along the ray; voxels are 1 mm.
            let expected = tc - (r * r - r2).sqrt();
            worst = worst.max((hit.t - expected).abs());
            count += 1;
        }
    }
    (worst, count)
}

#[test]
fn iso_surface_of_a_scan_lies_on_the_analytic_sphere() {
    let (intensity, labels, c, r) = scan_ball();
    let input = LoadedInput::from_thresholds(labels, intensity, vec![1000.0]);
    let mut scene = Scene::prepare(input, NormalMethod::Object, false);
    scene.set_surface(mode(SurfaceMode::Smooth));
    let (worst, count) = sphere_depth_error(&scene, c, r);
    eprintln!("iso-surface: {count} rays, worst depth error {worst:.4} voxel");
    assert!(count > 1000);
    assert!(worst < 0.1, "hit depth off the sphere by {worst} voxel");
}

#[test]
fn a_label_map_placed_by_its_scan_lies_on_the_analytic_sphere() {
    // The labels alone, and the scan they were made from (`--scene`): with
    // `--place scene` the surface is the scan's iso-surface, as with
    // `--threshold`; the filtered labels' is not.
    let (intensity, labels, c, r) = scan_ball();
    let boundaries = Boundaries::estimate(&labels, &intensity);
    assert_eq!(boundaries.pairs.len(), 1);
    assert_eq!(boundaries.agreement().0, boundaries.agreement().1);
    let input = LoadedInput { boundaries: Some(boundaries), ..LoadedInput::from_labels(labels, Some(intensity)) };
    let mut scene = Scene::prepare(input, NormalMethod::Object, false);
    scene.set_surface(SurfaceOptions { place: Placement::Scene, ..mode(SurfaceMode::Smooth) });
    let (worst, count) = sphere_depth_error(&scene, c, r);
    eprintln!("placed by the scan: {count} rays, worst depth error {worst:.4} voxel");
    assert!(count > 1000);
    assert!(worst < 0.1, "hit depth off the sphere by {worst} voxel");
    scene.set_surface(mode(SurfaceMode::Smooth));
    let (filtered, _) = sphere_depth_error(&scene, c, r);
    eprintln!("the filtered labels: worst depth error {filtered:.4} voxel");
    assert!(filtered > 2.0 * worst, "the filtered labels' surface is as near ({filtered}): the test shows nothing");
}

#[test]
fn smooth_skipping_is_exact() {
    // Speckle of small objects: skipping must not miss a surface that
    // reaches beyond its voxels, pixel for pixel against the plain march.
    let lv = phantom([48, 40, 36], [1.0, 1.0, 1.5], |x, y, z| {
        let i = (x as u32) + 48 * (y as u32 + 40 * z as u32);
        let h = i.wrapping_mul(2654435761).rotate_left(13).wrapping_mul(1664525);
        if h >> 24 < 12 {
            1 + (h >> 8) as u16 % 3
        } else {
            0
        }
    });
    let scene = scene_in(lv, SurfaceMode::Smooth);
    for p in [
        RenderParams { size: Some(200), ..Default::default() },
        RenderParams { size: Some(200), tilt_deg: 33.0, spin_deg: 71.0, ..Default::default() },
        RenderParams { size: Some(200), tilt_deg: 90.0, spin_deg: 180.0, ..Default::default() },
    ] {
        let a = cpu_render::render(&scene, &p, true);
        let b = cpu_render::render(&scene, &p, false);
        let hits = a.ids.iter().filter(|&&l| l != 0).count();
        let voxels = scene.labels.to_vec().iter().filter(|&&l| l != 0).count();
        assert!(hits > 500, "{hits} pixels hit, {voxels} voxels");
        assert_eq!(a.ids, b.ids, "skipping changed what is hit");
        assert_eq!(a.rgba, b.rgba, "skipping changed the image");
        if let Some(ctx) = gpu() {
            let mut r = GpuRenderer::new(&ctx, &scene).unwrap();
            let g = r.render_frame(&ctx, &scene, &p, true).unwrap();
            let differ = g.ids.iter().zip(&a.ids).filter(|(x, y)| x != y).count();
            assert!(differ <= 2, "{differ} ids differ between GPU and CPU");
        }
    }
}

#[test]
fn objects_touching_the_volume_faces_are_closed() {
    // A box filling the volume: seen from any side, every pixel of the
    // volume's projection (but the outer half voxel) hits it.
    let lv = phantom([20, 20, 20], [1.0; 3], |_, _, _| 1);
    let scene = scene_in(lv, SurfaceMode::Smooth);
    let p = RenderParams { size: Some(80), tilt_deg: 90.0, ..Default::default() };
    let g = scene.geometry(&p);
    let frame = cpu_render::render(&scene, &p, true);
    let mut inside = 0;
    for v in 0..g.height {
        for u in 0..g.width {
            let o = g.ray_origin(u, v);
            let t = (10.0 - o.y) / g.dir.y;
            let q = o + g.dir * t;
            if (1.0..19.0).contains(&q.x) && (1.0..19.0).contains(&q.z) {
                inside += 1;
                assert_eq!(frame.ids[(v * g.width + u) as usize], 1, "a hole at pixel ({u}, {v})");
            }
        }
    }
    assert!(inside > 1000);
}

#[test]
fn a_gpu_renderer_follows_object_edits_as_a_fresh_one_draws_them() {
    let Some(ctx) = gpu() else { return };
    // A ball (1) in front of a slab (2), and a rod (3) touching the ball.
    let lv = phantom([44, 40, 36], [1.0, 1.0, 1.5], |x, y, z| {
        let ball = (Vec3::new(x, y, z * 1.5) - Vec3::new(20.0, 20.0, 20.0)).length() < 9.0;
        if ball {
            1
        } else if (24.0..28.0).contains(&z) {
            2
        } else if (y - 20.0).abs() < 2.0 && (z * 1.5 - 20.0).abs() < 2.0 {
            3
        } else {
            0
        }
    });
    let mut scene = scene_in(lv, SurfaceMode::Smooth);
    let views = [RenderParams { size: Some(96), ..Default::default() }, {
        RenderParams { size: Some(96), tilt_deg: 40.0, spin_deg: 70.0, ..Default::default() }
    }];
    let mut kept = GpuRenderer::new(&ctx, &scene).unwrap();
    type Edit = fn(&mut Scene);
    let edits: [(&str, Edit, bool); 5] = [
        ("a colour", |s| s.objects.objects[1].color = [30, 200, 90], false),
        ("hiding the ball", |s| s.objects.objects[1].visible = false, true),
        ("showing it again", |s| s.objects.objects[1].visible = true, true),
        ("the slab translucent", |s| s.objects.objects[2].opacity = 0.5, true),
        ("another colour", |s| s.objects.objects[3].color = [250, 20, 20], false),
    ];
    for (what, edit, field_anew) in edits {
        let version = scene.field_version();
        edit(&mut scene);
        scene.objects_changed();
        assert_eq!(scene.field_version() != version, field_anew, "{what}: whether the field is made anew");
        kept.update_objects(&ctx, &scene).unwrap();
        let mut fresh = GpuRenderer::new(&ctx, &scene).unwrap();
        for p in &views {
            let got = kept.render_frame(&ctx, &scene, p, true).unwrap();
            let want = fresh.render_frame(&ctx, &scene, p, true).unwrap();
            assert!(want.rgba.iter().any(|&c| c > 0), "{what}: nothing drawn");
            assert!(got == want, "{what}, tilt {}: the edited renderer draws otherwise", p.tilt_deg);
            let cpu = cpu_render::render(&scene, p, true);
            let d = surfcast::frame::compare(&cpu, &got);
            assert!(d.frac_over_3 <= 0.01, "{what}: GPU and CPU differ on {:.2} % of pixels", d.frac_over_3 * 100.0);
        }
    }
}
