//! Synthetic phantoms with known answers, rendered by the CPU reference and
//! the GPU renderer.

mod common;
use common::*;
use glam::Vec3;
use surfcast::cpu_render;
use surfcast::frame::Frame;
use surfcast::normals::{decode_octahedral, NormalMethod};
use surfcast::scene::Scene;
use surfcast::trace::phong;
use surfcast::view::{RenderParams, Shading};

/// Renders a ball of radius `r_mm` and compares every pixel well inside its
/// silhouette with the analytic Phong + depth shading of a true sphere.
fn check_ball(spacing: [f32; 3], params: RenderParams, method: NormalMethod) {
    let n = [150usize, 150, 150];
    let n = [n[0], n[1], (n[2] as f32 / spacing[2] * spacing[0]) as usize];
    let s = Vec3::from(spacing);
    let c_mm = Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32) * s * 0.5;
    let r_mm = 64.0 * spacing[0];
    let lv = phantom(n, spacing, |x, y, z| ((Vec3::new(x, y, z) * s - c_mm).length() < r_mm) as u16);
    let intensity = (method == NormalMethod::Scene).then(|| lv.to_vec().iter().map(|&l| l as f32 * 1000.0).collect());
    let scene = scene_of(lv, method, intensity);
    let g = scene.geometry(&params);
    for (who, frame) in both(&scene, &params) {
        let (mut sum, mut count, mut worst, mut over8) = (0.0f64, 0usize, 0.0f32, 0usize);
        let mut silhouette_miss = 0;
        let mut signed = 0.0f64;
        for v in 0..g.height {
            for u in 0..g.width {
                let (tc, r2) = closest_approach(&g, u, v, c_mm);
                let px = (v * g.width + u) as usize;
                let id = frame.ids[px];
                // Away from the silhouette, hit exactly where the sphere is.
                if r2 < (r_mm - 1.5 * spacing[2]).powi(2) && id != 1
                    || r2 > (r_mm + 1.5 * spacing[2]).powi(2) && id != 0
                {
                    silhouette_miss += 1;
                }
                if r2 > (0.85 * r_mm).powi(2) {
                    continue;
                }
                let h = (r_mm * r_mm - r2).sqrt();
                let t_hit = tc - h;
                let cos = h / r_mm;
                let expected = 255.0 * phong(cos, t_hit * g.depth_scale, &params.shading).clamp(0.0, 1.0);
                let got = frame.rgba[px * 4] as f32;
                let err = (got - expected).abs();
                signed += (got - expected) as f64;
                sum += err as f64;
                count += 1;
                worst = worst.max(err);
                if err > 8.0 {
                    over8 += 1;
                }
            }
        }
        let mean = sum / count as f64;
        eprintln!("{who} ball {spacing:?} {method}: {count} px, mean |err| {mean:.2}, worst {worst:.1}, over 8: {over8}, bias {:.2}, silhouette misses {silhouette_miss}", signed / count as f64);
        assert_eq!(silhouette_miss, 0, "{who}: hit/miss wrong away from the silhouette");
        // Voxel normals carry a few degrees of staircase noise, which the
        // sharp specular term turns into a few grey levels; a wrong formula,
        // depth ramp or normal shows as a bias or a large mean.
        let bias = signed / count as f64;
        assert!(bias.abs() < 1.0, "{who}: biased by {bias} grey levels");
        assert!(mean < 3.5, "{who}: mean error {mean}");
        assert!((over8 as f64) < 0.05 * count as f64, "{who}: {over8} of {count} pixels off by more than 8");
    }
}

#[test]
fn ball_matches_the_analytic_sphere() {
    check_ball([1.0; 3], RenderParams::default(), NormalMethod::Object);
    check_ball([1.0; 3], RenderParams { tilt_deg: 30.0, spin_deg: -50.0, ..Default::default() }, NormalMethod::Object);
}

#[test]
fn ball_with_scene_normals_matches_the_analytic_sphere() {
    check_ball([1.0; 3], RenderParams { tilt_deg: 60.0, spin_deg: 20.0, ..Default::default() }, NormalMethod::Scene);
}

#[test]
fn anisotropic_ball_is_round_and_shaded_right() {
    // 1 x 1 x 2 mm voxels: the ball must still be round on screen.
    check_ball([1.0, 1.0, 2.0], RenderParams { tilt_deg: 90.0, ..Default::default() }, NormalMethod::Object);
    check_ball(
        [1.0, 1.0, 2.0],
        RenderParams { tilt_deg: 45.0, spin_deg: 30.0, ..Default::default() },
        NormalMethod::Object,
    );
}

#[test]
fn nearer_object_wins_and_hiding_reveals_the_one_behind() {
    // Looking along +z (tilt 0): label 1 at small z is in front of label 2.
    let lv = phantom([40, 40, 40], [1.0; 3], |x, y, z| {
        let inside = (10.0..30.0).contains(&x) && (10.0..30.0).contains(&y);
        match (inside, z) {
            (true, z) if (5.0..12.0).contains(&z) => 1,
            (true, z) if (20.0..35.0).contains(&z) => 2,
            _ => 0,
        }
    });
    let mut scene = scene_of(lv, NormalMethod::Object, None);
    let p = RenderParams::default();
    let g = scene.geometry(&p);
    let centre = |f: &Frame| f.ids[(g.height / 2 * g.width + g.width / 2) as usize];
    for (who, f) in both(&scene, &p) {
        assert_eq!(centre(&f), 1, "{who}: the near object must be in front");
        assert!(!f.ids.contains(&2), "{who}: the far object is fully hidden behind the near one");
    }
    scene.objects.hide(&[1]);
    scene.objects_changed();
    for (who, f) in both(&scene, &p) {
        assert_eq!(centre(&f), 2, "{who}: hiding 1 reveals 2");
        assert!(!f.ids.contains(&1), "{who}: a hidden object must not be drawn");
    }
    // And the near object is brighter (depth shading).
    scene.objects.set_all_visible(true);
    scene.objects_changed();
    let near = cpu_render::render(&scene, &p, true);
    scene.objects.hide(&[1]);
    scene.objects_changed();
    let far = cpu_render::render(&scene, &p, true);
    let px = ((g.height / 2 * g.width + g.width / 2) * 4) as usize;
    assert!(
        near.rgba[px] > far.rgba[px],
        "depth shading: near {} should be brighter than far {}",
        near.rgba[px],
        far.rgba[px]
    );
}

/// Checks every border voxel has a unit normal pointing out of its object.
fn assert_normals_point_out(scene: &Scene) {
    let (border, bad) = count_inward_normals(scene);
    assert!(border > 0);
    assert_eq!(bad, 0, "{bad} of {border} border voxels lack an outward unit normal");
}

#[test]
fn one_voxel_plate_has_no_holes() {
    // A diagonal plate x + y = 60, one voxel thick: a unit-step DDA jumps the
    // sum by 2 and misses it; the exact traversal must not.
    let lv = phantom([64, 64, 32], [1.0; 3], |x, y, z| {
        ((x.floor() + y.floor()) as i32 == 60 && (4.0..28.0).contains(&z)) as u16
    });
    let scene = scene_of(lv, NormalMethod::Object, None);
    assert_normals_point_out(&scene);
    for (tilt, spin) in [(90.0, -45.0), (90.0, -40.0), (80.0, -50.0), (90.0, 135.0)] {
        let p = RenderParams { tilt_deg: tilt, spin_deg: spin, ..Default::default() };
        let g = scene.geometry(&p);
        for (who, f) in both(&scene, &p) {
            let mut holes = 0;
            let mut crossing = 0;
            let mut dark = 0;
            for v in 0..g.height {
                for u in 0..g.width {
                    // Does this ray cross the plate's slab well inside its extent?
                    let o = g.ray_origin(u, v);
                    let d = g.dir;
                    let s = d.x + d.y;
                    let t = (61.0 - 0.5 - o.x - o.y) / s;
                    let q = o + d * t;
                    if (6.0..26.0).contains(&q.z) && (2.0..58.0).contains(&q.x) {
                        // Rims (within the gradient radius of an edge) may face sideways.
                        let rim = !((9.0..23.0).contains(&q.z) && (6.0..54.0).contains(&q.x));
                        crossing += 1;
                        let px = (v * g.width + u) as usize;
                        if f.ids[px] != 1 {
                            holes += 1;
                        } else if !rim && f.rgba[px * 4] < 100 {
                            // A one-voxel plate is lit from either side.
                            dark += 1;
                        }
                    }
                }
            }
            assert!(crossing > 500);
            assert_eq!(holes, 0, "{who} at tilt {tilt} spin {spin}: {holes} of {crossing} rays went through the plate");
            assert_eq!(dark, 0, "{who}: {dark} plate pixels are unlit");
        }
    }
}

#[test]
fn slab_touching_a_face_is_lit_on_that_face() {
    // Slab z in [0, 8), full x-y extent; looking along +z we see its face z = 0.
    let lv = phantom([48, 48, 48], [1.0; 3], |_, _, z| (z < 8.0) as u16);
    let scene = scene_of(lv, NormalMethod::Object, None);
    assert_normals_point_out(&scene);
    let d = scene.labels.dims;
    for (x, y) in [(5, 40), (20, 30), (42, 8)] {
        let n = decode_octahedral(scene.normals.encoded[d.index(x, y, 0)]);
        assert!(n.z < -0.99, "face normal at ({x}, {y}, 0) is {n:?}, expected -z");
    }
    let p = RenderParams::default();
    let g = scene.geometry(&p);
    for (who, f) in both(&scene, &p) {
        let mut face_pixels = 0;
        for v in 0..g.height {
            for u in 0..g.width {
                let o = g.ray_origin(u, v);
                let t = -o.z / g.dir.z;
                let q = o + g.dir * t;
                if (4.0..44.0).contains(&q.x) && (4.0..44.0).contains(&q.y) {
                    face_pixels += 1;
                    let px = (v * g.width + u) as usize;
                    assert_eq!(f.ids[px], 1, "{who}: ray at ({u}, {v}) missed the face");
                    let expected = 255.0 * phong(1.0, t * g.depth_scale, &Shading::default());
                    assert!(
                        (f.rgba[px * 4] as f32 - expected).abs() <= 3.0,
                        "{who}: face pixel {} vs {expected}",
                        f.rgba[px * 4]
                    );
                }
            }
        }
        assert!(face_pixels > 1000);
    }
}

#[test]
fn default_size_is_the_diagonal_and_size_keeps_everything_in_view() {
    let lv = phantom([30, 40, 50], [1.0; 3], |_, _, _| 1);
    let scene = scene_of(lv, NormalMethod::Object, None);
    let g = scene.geometry(&RenderParams::default());
    assert_eq!(g.width, ((30f64 * 30.0 + 40.0 * 40.0 + 50.0 * 50.0).sqrt()).ceil() as u32);
    // A full box seen from any angle at any size: no hit touches the image edge.
    for size in [64, 200] {
        for (tilt, spin) in [(0.0, 0.0), (35.0, 60.0), (90.0, 90.0), (-120.0, 10.0)] {
            let p = RenderParams { tilt_deg: tilt, spin_deg: spin, size: Some(size), ..Default::default() };
            let f = cpu_render::render(&scene, &p, true);
            assert_eq!(f.width, size);
            let edge_hits =
                (0..size).filter(|&i| f.ids[i as usize] != 0 || f.ids[((size - 1) * size + i) as usize] != 0).count();
            assert_eq!(edge_hits, 0, "volume clipped at size {size}, tilt {tilt}, spin {spin}");
            assert!(f.ids.iter().filter(|&&i| i == 1).count() as f64 > 0.1 * (size * size) as f64);
        }
    }
    // Anisotropic voxels: the diagonal is measured in the smallest side.
    let lv = phantom([20, 20, 10], [0.5, 0.5, 1.0], |_, _, _| 1);
    let scene = scene_of(lv, NormalMethod::Object, None);
    assert_eq!(
        scene.geometry(&RenderParams::default()).width,
        ((20f64 * 20.0 + 20.0 * 20.0 + 20.0 * 20.0).sqrt()).ceil() as u32
    );
}

#[test]
fn labels_past_255_are_coded_or_kept_in_two_bytes_and_drawn_alike() {
    // The same three objects numbered within a byte and past it: the
    // first map is kept a byte a label, the second coded in a byte (few
    // labels), the third the same labels in two bytes; all draw the same
    // image on either renderer, in either mode, with one object hidden or
    // none, and give the same ids once renumbered.
    let objects = |x: f32, y: f32, z: f32, big: bool| -> u16 {
        let k = if (x - 12.0).powi(2) + (y - 14.0).powi(2) + (z - 12.0).powi(2) < 49.0 {
            1
        } else if (10.0..30.0).contains(&x) && (22.0..26.0).contains(&y) && (4.0..20.0).contains(&z) {
            2
        } else if (x - 24.0).powi(2) + (y - 10.0).powi(2) + (z - 14.0).powi(2) < 25.0 {
            3
        } else {
            0
        };
        match (k, big) {
            (0, _) => 0,
            (k, false) => k,
            (k, true) => [0, 300, 4000, 65535][k as usize],
        }
    };
    let small = phantom([36, 32, 26], [1.0, 1.0, 1.5], |x, y, z| objects(x, y, z, false));
    let big = phantom([36, 32, 26], [1.0, 1.0, 1.5], |x, y, z| objects(x, y, z, true));
    assert!(matches!(small.labels, surfcast::labels::LabelData::U8(_)));
    // Four labels past 255: coded in a byte a voxel.
    assert!(matches!(big.labels, surfcast::labels::LabelData::U8(_)));
    assert_eq!(big.codebook.coded(), Some(&[0, 300, 4000, 65535][..]));
    assert_eq!(big.max_label, 65535);
    let as_small = |l: u16| match l {
        300 => 1,
        4000 => 2,
        65535 => 3,
        l => l,
    };
    assert_eq!(big.to_vec().into_iter().map(as_small).collect::<Vec<_>>(), small.to_vec());
    let stats = big.stats();
    assert_eq!(stats.len(), 65536);
    assert_eq!((stats[300].count, stats[4000].count, stats[65535].count), {
        let s = small.stats();
        (s[1].count, s[2].count, s[3].count)
    });
    let wide = surfcast::labels::LabelVolume {
        labels: surfcast::labels::LabelData::U16(big.to_vec()),
        codebook: Default::default(),
        ..big.clone()
    };
    for surface in [surfcast::surface::SurfaceMode::Voxel, surfcast::surface::SurfaceMode::Smooth] {
        let opts = surfcast::surface::SurfaceOptions { mode: surface, ..Default::default() };
        for (form, big) in [("coded", &big), ("two bytes", &wide)] {
            for hidden in [None, Some((2, 4000))] {
                let mut a = scene_of(small.clone(), NormalMethod::Object, None);
                let mut b = scene_of(big.clone(), NormalMethod::Object, None);
                // The same colours, so that the images compare.
                for (s, l) in [(1, 300), (2, 4000), (3, 65535)] {
                    b.objects.objects[l].color = a.objects.objects[s].color;
                }
                if let Some((s, l)) = hidden {
                    a.objects.hide(&[s]);
                    b.objects.hide(&[l]);
                    a.objects_changed();
                }
                b.objects_changed();
                a.set_surface(opts);
                b.set_surface(opts);
                let p = RenderParams { size: Some(120), tilt_deg: 40.0, spin_deg: 30.0, ..Default::default() };
                let (fa, fb) = (both(&a, &p), both(&b, &p));
                let what = format!("{form}, {surface}, hidden {hidden:?}");
                for ((who, x), (_, y)) in fa.iter().zip(&fb) {
                    assert!(y.ids.iter().filter(|&&l| l == 65535).count() > 100, "{who} {what}: label 65535 drawn");
                    assert_eq!(y.ids.contains(&4000), hidden.is_none(), "{who} {what}: label 4000 drawn or hidden");
                    assert_eq!(x.ids, y.ids.iter().map(|&l| as_small(l)).collect::<Vec<_>>(), "{who} {what}: ids");
                    assert!(x.rgba == y.rgba, "{who} {what}: the images differ");
                }
                // Picking names the label, not its code.
                let g = b.geometry(&p);
                let centre = |f: &surfcast::frame::Frame| f.ids[(g.height / 2 * g.width + g.width / 2) as usize];
                let picked = surfcast::cpu_render::pick(&b, &g, g.width / 2, g.height / 2).map(|h| h.label);
                assert_eq!(picked.unwrap_or(0), centre(&fb[0].1), "{what}: picked");
            }
        }
    }
}
