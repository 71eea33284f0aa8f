//! Every WGSL file parses and validates with naga; the floor pass writes
//! every pixel.

mod common;

#[test]
fn every_wgsl_file_validates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "wgsl") {
            continue;
        }
        let src = std::fs::read_to_string(&path).unwrap();
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
        n += 1;
    }
    assert!(n >= 2, "render.wgsl and floor.wgsl not both found in {}", dir.display());
}

#[test]
fn the_renderer_uses_the_shader_on_disk() {
    let on_disk =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/render.wgsl")).unwrap();
    assert_eq!(surfcast::gpu::shader::SHADER_SOURCE, on_disk);
}

#[test]
fn the_floor_uses_the_shader_on_disk() {
    let on_disk =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/floor.wgsl")).unwrap();
    assert_eq!(surfcast::gpu::floor::FLOOR_SOURCE, on_disk);
}

#[test]
fn the_floor_writes_every_pixel_of_both_textures() {
    let Some(ctx) = common::gpu() else { return };
    // As frames with ids and without (the id texture then stays zero).
    for ids in [true, false] {
        let mut floor = surfcast::gpu::floor::FloorPass::new(&ctx, ids).unwrap();
        // Sides that are not multiples of the 8 x 8 workgroups, and a second
        // size after the first.
        for (w, h) in [(37u32, 29u32), (64, 8)] {
            floor.render(&ctx, w, h).unwrap();
            let f = floor.read_back(&ctx).unwrap();
            assert_eq!((f.width, f.height), (w, h));
            for y in 0..h {
                for x in 0..w {
                    let i = (y * w + x) as usize;
                    assert_eq!(&f.rgba[4 * i..4 * i + 4], &[x as u8, y as u8, 0, 255], "colour of pixel ({x}, {y})");
                    let id = if ids { (x + y * w) as u16 } else { 0 };
                    assert_eq!(f.ids[i], id, "id of pixel ({x}, {y}), ids {ids}");
                }
            }
        }
    }
}
