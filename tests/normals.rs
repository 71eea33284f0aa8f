//! The normal encoding and the normal fields of real data.

mod common;
use common::*;
use glam::Vec3;
use surfcast::normals::{decode_octahedral, encode_octahedral, NormalMethod};

#[test]
fn octahedral_encoding_errs_by_at_most_about_a_degree() {
    // A dense, deterministic spread of directions (a Fibonacci sphere).
    let n = 200_000;
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let mut worst = 0f32;
    let mut sum = 0f64;
    for i in 0..n {
        let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
        let r = (1.0 - z * z).sqrt();
        let phi = golden * i as f32;
        let v = Vec3::new(r * phi.cos(), r * phi.sin(), z);
        let back = decode_octahedral(encode_octahedral(v));
        let err = v.dot(back).clamp(-1.0, 1.0).acos().to_degrees();
        worst = worst.max(err);
        sum += err as f64;
    }
    eprintln!("octahedral 2 x 8 bits: mean {:.3} deg, worst {worst:.3} deg", sum / n as f64);
    assert!(worst <= 1.0, "worst error {worst} degrees");
    // The axes are exact.
    for a in [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z] {
        assert!(decode_octahedral(encode_octahedral(a)).dot(a) > 0.99999);
    }
}

/// Every border voxel of the real CT label map gets a unit normal that points
/// out of its object, for both methods.
#[test]
fn every_border_voxel_of_the_ct_points_out() {
    let Some(dir) = data_dir() else { return };
    for method in [NormalMethod::Object, NormalMethod::Scene] {
        let opts = surfcast::scene::InputOptions {
            input: dir.join("cranium_labels.scn"),
            scene: Some(dir.join("cranium_ct.scn")),
            normals: method,
            surface: surfcast::surface::SurfaceOptions::voxel(),
            ..Default::default()
        };
        let scene = surfcast::scene::load_scene(&opts, |_, _| {}).unwrap();
        let (border, bad) = count_inward_normals(&scene);
        eprintln!(
            "{method}: {border} border voxels, {bad} without an outward normal, paths {:?}",
            scene.normals.fallbacks
        );
        assert!(border > 100_000);
        assert_eq!(bad, 0, "{method}: {bad} border voxels lack an outward unit normal");
    }
}

/// Volumes one voxel thick along an axis (a single slice, a single row)
/// get outward normals and render in both surface modes.
#[test]
fn flat_volumes_get_normals_and_render() {
    for n in [[1usize, 9, 7], [9, 1, 7], [9, 7, 1], [1, 1, 5]] {
        let lv = phantom(n, [1.0; 3], |x, y, z| 1 + ((x + y + z) as u16) % 2);
        for method in [NormalMethod::Object, NormalMethod::Scene] {
            let intensity = Some(lv.to_vec().iter().map(|&l| l as f32 * 100.0).collect());
            let mut scene = scene_of(lv.clone(), method, intensity);
            let (border, bad) = count_inward_normals(&scene);
            assert!(border > 0);
            assert_eq!(bad, 0, "{n:?} {method}: {bad} of {border} border voxels lack an outward normal");
            for mode in [surfcast::surface::SurfaceMode::Voxel, surfcast::surface::SurfaceMode::Smooth] {
                scene.set_surface(surfcast::surface::SurfaceOptions { mode, ..Default::default() });
                let p = surfcast::view::RenderParams {
                    tilt_deg: 30.0,
                    spin_deg: 40.0,
                    size: Some(48),
                    ..Default::default()
                };
                let f = surfcast::cpu_render::render(&scene, &p, true);
                assert!(f.ids.iter().any(|&l| l != 0), "{n:?} {method} {mode}: nothing drawn");
            }
        }
    }
}
