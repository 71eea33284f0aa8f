//! Opacity and cuts: compositing against the opaque renders it is made of,
//! translucent skin that keeps its opaque outer surface,
//! opacity 0 and 1, a crop's flat cap, clips against crops, exact skipping,
//! and the GPU against the CPU reference, in both surface modes.

mod common;
use common::*;
use surfcast::cpu_render;
use surfcast::cuts::Cuts;
use surfcast::frame::{compare, Frame};
use surfcast::labels::LabelVolume;
use surfcast::normals::NormalMethod;
use surfcast::scene::Scene;
use surfcast::surface::{SurfaceMode, SurfaceOptions};
use surfcast::trace::phong;
use surfcast::view::RenderParams;

const MODES: [SurfaceMode; 2] = [SurfaceMode::Voxel, SurfaceMode::Smooth];

fn scene_in(lv: LabelVolume, m: SurfaceMode) -> Scene {
    let mut scene = scene_of(lv, NormalMethod::Object, None);
    scene.set_surface(SurfaceOptions { mode: m, ..Default::default() });
    scene
}

/// Two balls of radius 10 on the z axis of a 40 x 40 x 72 volume: label 1
/// at z = 18 (in front, seen from below at tilt 0), label 2 at z = 52.
fn two_balls() -> LabelVolume {
    phantom([40, 40, 72], [1.0; 3], |x, y, z| {
        let r = |zc: f32| ((x - 20.0).powi(2) + (y - 20.0).powi(2) + (z - zc).powi(2)).sqrt();
        if r(18.0) < 10.0 {
            1
        } else if r(52.0) < 10.0 {
            2
        } else {
            0
        }
    })
}

fn set_opacity(scene: &mut Scene, label: u16, a: f32) {
    scene.objects.objects[label as usize].opacity = a;
    scene.objects_changed();
}

fn pixel(f: &Frame, u: u32, v: u32) -> [u8; 4] {
    let i = (v * f.width + u) as usize * 4;
    f.rgba[i..i + 4].try_into().unwrap()
}

#[test]
fn a_translucent_ball_adds_half_its_shade_over_the_ball_behind() {
    let p = RenderParams { size: Some(96), ..Default::default() };
    for m in MODES {
        let mut scene = scene_in(two_balls(), m);
        let opaque = both(&scene, &p);
        scene.objects.hide(&[1]);
        scene.objects_changed();
        let behind = both(&scene, &p);
        scene.objects.objects[1].visible = true;
        set_opacity(&mut scene, 1, 0.5);
        let half = both(&scene, &p);
        for ((who, front), ((_, back), (_, mixed))) in opaque.iter().zip(behind.iter().zip(&half)) {
            let c = p.size.unwrap() / 2;
            let (f, b, x) = (pixel(front, c, c), pixel(back, c, c), pixel(mixed, c, c));
            for ch in 0..3 {
                let expected = 0.5 * f[ch] as f32 + 0.5 * b[ch] as f32;
                assert!(
                    (x[ch] as f32 - expected).abs() <= 2.0,
                    "{m} {who}: channel {ch} is {} for 0.5 x {} + 0.5 x {}",
                    x[ch],
                    f[ch],
                    b[ch]
                );
            }
            assert!(f[0] > 0 && b[0] > 0 && f[0] != b[0], "{m} {who}: the balls' shades must differ to test anything");
            assert_eq!(x[3], 255, "{m} {who}: an opaque ball behind covers the pixel");
            let i = (c * mixed.width + c) as usize;
            assert_eq!(mixed.ids[i], 1, "{m} {who}: ids keep the first surface hit");
        }
        // Where only the translucent ball is, coverage is its opacity.
        let ball_1 = scene.labels.clone();
        let mut only_front = scene_in(ball_1, m);
        only_front.objects.hide(&[2]);
        set_opacity(&mut only_front, 1, 0.5);
        for (who, f) in both(&only_front, &p) {
            let c = p.size.unwrap() / 2;
            assert_eq!(pixel(&f, c, c)[3], 128, "{m} {who}: coverage of one surface of opacity 0.5");
        }
    }
}

#[test]
fn an_opaque_ball_beside_a_translucent_one_is_drawn_as_when_all_are_opaque() {
    // Smooth mode reads the opaque objects' layer only where a ray is
    // inside a translucent layer, which holds them too: a ray that meets
    // the opaque ball from outside meets it there, as the opaque render does.
    let balls = phantom([72, 40, 40], [1.0; 3], |x, y, z| {
        let r = |xc: f32| ((x - xc).powi(2) + (y - 20.0).powi(2) + (z - 20.0).powi(2)).sqrt();
        if r(18.0) < 10.0 {
            1
        } else if r(52.0) < 10.0 {
            2
        } else {
            0
        }
    });
    let p = RenderParams { tilt_deg: 10.0, spin_deg: 20.0, size: Some(96), ..Default::default() };
    for m in MODES {
        let mut scene = scene_in(balls.clone(), m);
        let opaque = both(&scene, &p);
        set_opacity(&mut scene, 1, 0.5);
        let translucent = both(&scene, &p);
        for ((who, a), (_, b)) in opaque.iter().zip(&translucent) {
            let beside: Vec<usize> = (0..a.ids.len()).filter(|&i| a.ids[i] == 2).collect();
            assert!(beside.len() > 300, "{m} {who}: the opaque ball covers {} pixels", beside.len());
            for &i in &beside {
                assert_eq!(b.ids[i], 2, "{m} {who}: pixel {i} of the opaque ball");
                assert_eq!(
                    a.rgba[4 * i..4 * i + 4],
                    b.rgba[4 * i..4 * i + 4],
                    "{m} {who}: pixel {i} of the opaque ball"
                );
            }
            assert!(
                (0..a.ids.len()).any(|i| b.ids[i] == 1 && b.rgba[4 * i + 3] == 128),
                "{m} {who}: the translucent ball"
            );
        }
    }
}

/// A shell of skin (label 1) 1.5 voxels thick on a ball of bone (label 2).
fn skin_on_bone() -> LabelVolume {
    phantom([40, 40, 40], [1.0; 3], |x, y, z| {
        let r = ((x - 20.0).powi(2) + (y - 20.0).powi(2) + (z - 20.0).powi(2)).sqrt();
        if r < 11.0 {
            2
        } else if r < 12.5 {
            1
        } else {
            0
        }
    })
}

#[test]
fn translucent_skin_keeps_the_outer_surface_it_has_when_opaque() {
    // Smooth mode: the skin's layer holds the bone too, so thin skin on
    // bone is not filtered thinner when it turns translucent; the first
    // surface is where the opaque render has it.
    let p = RenderParams { tilt_deg: 20.0, spin_deg: 30.0, size: Some(128), ..Default::default() };
    let mut scene = scene_in(skin_on_bone(), SurfaceMode::Smooth);
    let g = scene.geometry(&p);
    let first_hits = |scene: &Scene| -> Vec<Option<(u16, f32)>> {
        (0..g.height)
            .flat_map(|v| (0..g.width).map(move |u| (u, v)))
            .map(|(u, v)| cpu_render::pick(scene, &g, u, v).map(|h| (h.label, h.t)))
            .collect()
    };
    let opaque = first_hits(&scene);
    set_opacity(&mut scene, 1, 0.4);
    let translucent = first_hits(&scene);
    let mut hits = 0;
    for (i, (a, b)) in opaque.iter().zip(&translucent).enumerate() {
        match (a, b) {
            (Some((la, ta)), Some((lb, tb))) => {
                hits += 1;
                assert_eq!(la, lb, "pixel {i}: the first surface's label");
                assert!((ta - tb).abs() < 1e-3, "pixel {i}: the first surface at {tb} mm, opaque at {ta} mm");
            }
            (None, None) => {}
            _ => panic!("pixel {i}: hit {a:?} when opaque, {b:?} when translucent"),
        }
    }
    assert!(hits > 1000, "the ball must cover the image's centre ({hits} hits)");
    // And the bone shows through the skin.
    for (who, f) in both(&scene, &p) {
        let c = p.size.unwrap() / 2;
        let i = (c * f.width + c) as usize;
        assert_eq!(f.ids[i], 1, "{who}: ids keep the skin, the first surface");
        assert_eq!(pixel(&f, c, c)[3], 255, "{who}: the opaque bone covers the pixel");
    }
}

#[test]
fn opacity_zero_is_hidden_and_opacity_one_is_the_default() {
    let p = RenderParams { tilt_deg: 30.0, spin_deg: 40.0, size: Some(80), ..Default::default() };
    for m in MODES {
        let mut scene = scene_in(two_balls(), m);
        let default = cpu_render::render(&scene, &p, true);
        set_opacity(&mut scene, 1, 0.0);
        let zero = both(&scene, &p);
        set_opacity(&mut scene, 1, 0.4);
        let translucent = cpu_render::render(&scene, &p, true);
        assert_ne!(translucent, default, "{m}: opacity 0.4 must change the image");
        set_opacity(&mut scene, 1, 1.0);
        for (who, f) in both(&scene, &p) {
            assert_eq!(f, default, "{m} {who}: opacity 1 everywhere must be the default image");
        }
        set_opacity(&mut scene, 1, 1.0);
        scene.objects.hide(&[1]);
        scene.objects_changed();
        for ((who, z), (_, hidden)) in zero.iter().zip(both(&scene, &p)) {
            assert_eq!(*z, hidden, "{m} {who}: opacity 0 must draw like --hide");
        }
    }
}

#[test]
fn a_crop_through_a_ball_centre_gives_a_flat_disc_of_its_radius() {
    let r = 12.0f32;
    let lv = phantom([40, 40, 40], [1.0; 3], |x, y, z| {
        (((x - 20.0).powi(2) + (y - 20.0).powi(2) + (z - 20.0).powi(2)).sqrt() < r) as u16
    });
    let mut cuts = Cuts::default();
    cuts.crop[2][0] = Some(20);
    // Tilt 0 looks along +z from below, along the cut's normal; the image
    // is the volume's diagonal in pixels of 1 mm.
    let p = RenderParams { cuts, ..Default::default() };
    for m in MODES {
        let scene = scene_in(lv.clone(), m);
        let g = scene.geometry(&p);
        // The cap is at z = 20, a diagonal's half (the viewing plane's
        // distance to the centre) from the viewing plane.
        let t = 0.5 * g.width as f32;
        let expected = (255.0 * phong(1.0, t * g.depth_scale, &p.shading)).round() as i32;
        for (who, f) in both(&scene, &p) {
            let (mut disc, mut inner) = (0usize, 0usize);
            for v in 0..g.height {
                for u in 0..g.width {
                    let c = g.ray_origin(u, v);
                    let d = ((c.x - 20.0).powi(2) + (c.y - 20.0).powi(2)).sqrt();
                    let i = (v * g.width + u) as usize;
                    disc += (f.ids[i] == 1) as usize;
                    if d < r - 1.5 {
                        inner += 1;
                        assert_eq!(f.ids[i], 1, "{m} {who}: pixel {u},{v} inside the cap");
                        let px = pixel(&f, u, v);
                        assert!(
                            (px[0] as i32 - expected).abs() <= 1 && px[0] == px[1] && px[1] == px[2],
                            "{m} {who}: cap pixel {u},{v} is {px:?}, expected a flat {expected}"
                        );
                    }
                }
            }
            let area = std::f32::consts::PI * r * r;
            assert!(inner > 300, "{m} {who}: the disc must hold pixels");
            assert!(
                (disc as f32 - area).abs() < 0.06 * area,
                "{m} {who}: the cap covers {disc} pixels, a disc of radius {r} {area:.0}"
            );
        }
    }
}

#[test]
fn an_axis_clip_equals_the_matching_crop_and_oblique_clips_match_on_the_gpu() {
    let mut crop = Cuts::default();
    crop.crop[2][0] = Some(30);
    // -z <= D keeps z >= -D mm from the centre (z = 36 voxels): z >= 30.
    let mut clip = Cuts::default();
    clip.add_clip([0.0, 0.0, -2.0, 12.0]).unwrap();
    let mut oblique = Cuts::default();
    oblique.add_clip([1.0, 0.5, -1.0, 3.0]).unwrap();
    oblique.add_clip([-1.0, 0.2, 0.3, 9.0]).unwrap();
    for m in MODES {
        let mut scene = scene_in(two_balls(), m);
        set_opacity(&mut scene, 2, 0.6);
        for (tilt, spin) in [(0.0, 0.0), (30.0, 40.0), (100.0, -70.0)] {
            let p = |cuts| RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(72), cuts, ..Default::default() };
            let by_crop = both(&scene, &p(crop));
            let by_clip = both(&scene, &p(clip));
            assert!(by_crop[0].1.ids.contains(&2), "{m}: the cut must leave something");
            for ((who, a), (_, b)) in by_crop.iter().zip(&by_clip) {
                assert_eq!(a, b, "{m} {who} at tilt {tilt} spin {spin}: clip and crop differ");
            }
            let frames = both(&scene, &p(oblique));
            if let [(_, cpu), (_, gpu)] = frames.as_slice() {
                let d = compare(cpu, gpu);
                assert!(
                    d.frac_over_3 <= 0.01 && d.ids_differ <= cpu.ids.len() / 100,
                    "{m} at tilt {tilt} spin {spin}: GPU and CPU differ on {:.2} % of pixels",
                    d.frac_over_3 * 100.0
                );
            }
        }
    }
}

#[test]
fn skipping_stays_exact_with_cuts_and_opacity() {
    let mut cuts = Cuts { crop: [[Some(3), Some(37)], [None, Some(31)], [Some(10), None]], ..Default::default() };
    cuts.add_clip([0.3, -1.0, 0.4, 2.5]).unwrap();
    for m in MODES {
        let mut scene = scene_in(two_balls(), m);
        set_opacity(&mut scene, 1, 0.35);
        for (tilt, spin) in [(0.0, 0.0), (25.0, 60.0), (120.0, 200.0), (90.0, 90.0)] {
            let p = RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(64), cuts, ..Default::default() };
            let skip = cpu_render::render(&scene, &p, true);
            let plain = cpu_render::render(&scene, &p, false);
            assert_eq!(skip, plain, "{m} at tilt {tilt} spin {spin}: skipping changed the image");
            assert!(skip.ids.contains(&1), "{m} at tilt {tilt} spin {spin}: the translucent ball must show");
        }
    }
}

#[test]
fn gpu_matches_cpu_with_opacity_and_cuts_on_the_ct() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut cuts = Cuts::default();
    cuts.add_clip([1.0, 0.0, 0.0, 0.0]).unwrap();
    cuts.add_clip([0.2, -0.5, 1.0, 10.0]).unwrap();
    for m in MODES {
        let opts = surfcast::scene::InputOptions {
            input: root.join("assets/headsq_ct.scn"),
            threshold: Some(vec![500.0, 1150.0]),
            opacity: vec![(surfcast::objects::LabelRef::Number(1), 0.3)],
            surface: SurfaceOptions { mode: m, ..Default::default() },
            ..Default::default()
        };
        let scene = surfcast::scene::load_scene(&opts, |_, _| {}).unwrap();
        for (tilt, spin) in [(90.0, 0.0), (90.0, 90.0), (60.0, -35.0)] {
            let p = RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(160), cuts, ..Default::default() };
            let frames = both(&scene, &p);
            let cpu = &frames[0].1;
            assert!(cpu.rgba.chunks_exact(4).any(|px| px[3] > 0 && px[3] < 255), "{m}: translucent pixels expected");
            if let [(_, cpu), (_, gpu)] = frames.as_slice() {
                let d = compare(cpu, gpu);
                eprintln!(
                    "headsq {m} tilt {tilt} spin {spin}: {:.3} % differ, mean {:.3}",
                    d.frac_over_3 * 100.0,
                    d.mean_abs
                );
                assert!(d.frac_over_3 <= 0.01, "{m}: GPU and CPU differ on {:.2} % of pixels", d.frac_over_3 * 100.0);
            }
        }
    }
}

#[test]
fn the_cap_of_a_mid_plane_clip_shows_the_cut_objects() {
    // A clip at the centre plane x <= 0 through both balls, seen from +x
    // (tilt 90, spin 90 looks at the left side): caps of both labels.
    let mut cuts = Cuts::default();
    cuts.add_clip([1.0, 0.0, 0.0, 0.0]).unwrap();
    for m in MODES {
        let scene = scene_in(two_balls(), m);
        for spin in [90.0, -90.0] {
            let p = RenderParams { tilt_deg: 90.0, spin_deg: spin, size: Some(90), cuts, ..Default::default() };
            let g = scene.geometry(&p);
            for (who, f) in both(&scene, &p) {
                for label in [1u16, 2] {
                    assert!(f.ids.contains(&label), "{m} {who} spin {spin}: label {label} missing");
                }
                // Seen from the cut side, the caps face the viewer: flat,
                // each one shade away from its rim.
                if g.to_viewer.x > 0.5 {
                    for label in [1u16, 2] {
                        let mut shades = std::collections::BTreeSet::new();
                        for v in 1..g.height - 1 {
                            for u in 1..g.width - 1 {
                                let at = |du: i32, dv: i32| {
                                    f.ids[((v as i32 + dv) as u32 * g.width + (u as i32 + du) as u32) as usize]
                                };
                                if [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)].iter().all(|&(a, b)| at(a, b) == label) {
                                    shades.insert(pixel(&f, u, v));
                                }
                            }
                        }
                        assert_eq!(shades.len(), 1, "{m} {who}: the cap of label {label} has shades {shades:?}");
                    }
                }
            }
        }
    }
}

#[test]
fn objects_cut_by_the_volume_faces_are_closed_alike_with_skipping() {
    // A block filling the low corner of the volume, cut by its low faces
    // (whose cells have corners outside), with a translucent ball inside.
    let lv = phantom([40, 36, 32], [1.0; 3], |x, y, z| {
        if ((x - 8.0).powi(2) + (y - 8.0).powi(2) + (z - 8.0).powi(2)).sqrt() < 5.0 {
            2
        } else {
            (x < 20.0 && y < 22.0 && z < 18.0) as u16
        }
    });
    for m in MODES {
        let mut scene = scene_in(lv.clone(), m);
        for opacity in [1.0, 0.4] {
            set_opacity(&mut scene, 1, opacity);
            for (tilt, spin) in [(0.0, 0.0), (90.0, 0.0), (90.0, 90.0), (-35.0, 50.0), (150.0, -120.0)] {
                let p = RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(64), ..Default::default() };
                let plain = cpu_render::render(&scene, &p, false);
                for (who, f) in both(&scene, &p) {
                    let d = compare(&f, &plain);
                    assert!(
                        d.frac_over_3 <= 0.005,
                        "{m} {who} opacity {opacity} at tilt {tilt} spin {spin}: {:.2} % differ from the plain traversal",
                        d.frac_over_3 * 100.0
                    );
                }
                assert_eq!(cpu_render::render(&scene, &p, true), plain, "{m}: skipping changed the image");
            }
        }
    }
}

#[test]
fn four_translucent_balls_in_a_row_add_up_by_the_over_rule() {
    // More translucent objects than smooth mode has layers for: the last
    // two share one, and, apart, each still counts.
    let centres = [10.0f32, 26.0, 42.0, 58.0];
    let lv = phantom([24, 24, 70], [1.0; 3], |x, y, z| {
        let r = |zc: f32| ((x - 12.0).powi(2) + (y - 12.0).powi(2) + (z - zc).powi(2)).sqrt();
        centres.iter().position(|&zc| r(zc) < 6.0).map_or(0, |k| k as u16 + 1)
    });
    let p = RenderParams { size: Some(60), ..Default::default() };
    let c = p.size.unwrap() / 2;
    for m in MODES {
        let mut scene = scene_in(lv.clone(), m);
        // Each ball's own shade at the centre pixel, alone and opaque.
        let mut alone = Vec::new();
        for k in 1..=4u16 {
            scene.objects.show_only(&[k]);
            scene.objects_changed();
            alone.push(both(&scene, &p).into_iter().map(|(_, f)| pixel(&f, c, c)).collect::<Vec<_>>());
        }
        scene.objects.set_all_visible(true);
        for k in 1..=4u16 {
            scene.objects.objects[k as usize].opacity = 0.5;
        }
        scene.objects_changed();
        for (i, (who, f)) in both(&scene, &p).into_iter().enumerate() {
            let got = pixel(&f, c, c);
            for ch in 0..3 {
                let expected: f32 = (0..4).map(|k| 0.5f32.powi(k as i32 + 1) * alone[k][i][ch] as f32).sum();
                assert!(
                    (got[ch] as f32 - expected).abs() <= 2.0,
                    "{m} {who}: channel {ch} is {}, the over rule gives {expected:.1}",
                    got[ch]
                );
            }
            assert_eq!(got[3], (255.0f32 * (1.0 - 0.5f32.powi(4))).round() as u8, "{m} {who}: coverage");
        }
    }
}

/// Nested objects: a translucent ball holding an opaque ball, a cavity of
/// background and a translucent cube that touches the opaque ball.
fn nested_objects() -> LabelVolume {
    phantom([48, 48, 48], [1.0; 3], |x, y, z| {
        let r = |c: [f32; 3]| ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2)).sqrt();
        if r([24.0, 24.0, 30.0]) < 6.0 {
            2
        } else if r([16.0, 30.0, 18.0]) < 4.5 {
            0
        } else if (27.0..35.0).contains(&x) && (14.0..22.0).contains(&y) && (16.0..25.0).contains(&z) {
            3
        } else if r([24.0, 24.0, 24.0]) < 20.0 {
            1
        } else {
            0
        }
    })
}

#[test]
fn jumps_through_translucent_insides_stay_exact() {
    let mut scene = scene_in(nested_objects(), SurfaceMode::Voxel);
    assert!(!scene.occupancy.through_objects, "opaque objects: jumps stop at objects");
    set_opacity(&mut scene, 1, 0.4);
    set_opacity(&mut scene, 3, 0.5);
    assert!(scene.occupancy.through_objects, "compositing: jumps pass the insides of objects");
    for (tilt, spin) in [(0.0, 0.0), (33.0, 71.0), (118.0, 205.0), (90.0, 90.0), (180.0, 0.0)] {
        let p = RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(72), ..Default::default() };
        let skip = cpu_render::render(&scene, &p, true);
        let plain = cpu_render::render(&scene, &p, false);
        assert_eq!(skip, plain, "tilt {tilt} spin {spin}: jumping through objects changed the image");
        assert!(skip.ids.contains(&1), "tilt {tilt} spin {spin}: the translucent ball must show");
        if let [(_, cpu), (_, gpu)] = both(&scene, &p).as_slice() {
            let d = compare(cpu, gpu);
            assert!(
                d.frac_over_3 <= 0.01,
                "tilt {tilt} spin {spin}: GPU and CPU differ on {:.2} % of pixels",
                d.frac_over_3 * 100.0
            );
        }
    }
    // The opaque ball inside shows through.
    let p = RenderParams { size: Some(72), ..Default::default() };
    let with_inner = cpu_render::render(&scene, &p, true);
    scene.objects.objects[2].visible = false;
    scene.objects_changed();
    assert_ne!(cpu_render::render(&scene, &p, true).rgba, with_inner.rgba, "the inner ball must show through");
    scene.objects.objects[2].visible = true;
    scene.objects_changed();
    // Back to opaque: the jump cubes stop at objects again.
    set_opacity(&mut scene, 1, 1.0);
    set_opacity(&mut scene, 3, 1.0);
    assert!(!scene.occupancy.through_objects);
}

/// Frames that leave the id image out (`render` without `--ids`, `bench`)
/// draw the same colours as those that write it, opaque or compositing,
/// cut or not, and read back ids of 0; those that write it give the CPU's.
#[test]
fn frames_without_ids_draw_the_same_colours() {
    let Some(ctx) = gpu() else { return };
    use surfcast::gpu::renderer::GpuRenderer;
    let mut cut = Cuts::default();
    cut.crop[0] = [Some(14), None];
    for m in MODES {
        let mut scene = scene_in(two_balls(), m);
        for opacity in [1.0, 0.5] {
            set_opacity(&mut scene, 1, opacity);
            let mut with = GpuRenderer::new(&ctx, &scene).unwrap();
            let mut without = GpuRenderer::without_ids(&ctx, &scene).unwrap();
            assert!(with.ids() && !without.ids());
            for cuts in [Cuts::default(), cut] {
                let p = RenderParams { size: Some(80), tilt_deg: 30.0, cuts, ..Default::default() };
                let a = with.render_frame(&ctx, &scene, &p, true).unwrap();
                let b = without.render_frame(&ctx, &scene, &p, true).unwrap();
                let what = format!("{m}, opacity {opacity}, cut {}", !cuts.is_empty());
                assert_eq!(a.rgba, b.rgba, "{what}: the colours differ without ids");
                assert!(b.ids.iter().all(|&l| l == 0), "{what}: ids read back without being written");
                assert!(a.ids.contains(&1) && a.ids.contains(&2), "{what}: the ids must show both balls");
                let d = compare(&a, &cpu_render::render(&scene, &p, true));
                assert!(d.ids_differ <= 8, "{what}: {} GPU ids differ from the CPU's", d.ids_differ);
            }
        }
    }
}
