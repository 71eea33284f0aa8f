//! Every shader parses and validates with naga, the render shader as the
//! parts of `shaders/render/` together; the floor pass writes every pixel.

mod common;

fn validate(name: &str, src: &str) {
    let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
}

fn shaders_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders")
}

#[test]
fn every_shader_validates() {
    // The render shader is its parts together; every other file is one.
    validate("shaders/render/", surfcast::gpu::shader::SHADER_SOURCE);
    let mut n = 0;
    for entry in std::fs::read_dir(shaders_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "wgsl") {
            continue;
        }
        validate(&path.display().to_string(), &std::fs::read_to_string(&path).unwrap());
        n += 1;
    }
    assert!(n >= 1, "floor.wgsl not found in {}", shaders_dir().display());
}

#[test]
fn the_renderer_uses_every_part_of_the_shader_on_disk_in_order() {
    let dir = shaders_dir().join("render");
    let parts = surfcast::gpu::shader::SHADER_PARTS;
    let on_disk: String =
        parts.iter().map(|p| std::fs::read_to_string(dir.join(format!("{p}.wgsl"))).unwrap()).collect();
    assert_eq!(surfcast::gpu::shader::SHADER_SOURCE, on_disk);
    // No file of the directory is left out.
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path().file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut listed: Vec<String> = parts.iter().map(|p| p.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed, "the files of {} and SHADER_PARTS", dir.display());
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
