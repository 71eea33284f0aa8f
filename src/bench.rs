//! `surfcast bench`: load, normals and upload times, then frame times over a
//! full turn at tilt 90 (the spin changes every frame, so nothing carries
//! over), for the GPU with and without read-back and for the CPU reference,
//! in both surface modes; beside the GPU frames, in turn, the floor (a
//! dispatch over the same pixels that writes them and traces nothing) and,
//! with `--also-size`, frames of a second image size. Then, for volumes
//! small enough to hold twice, the two modes' frames in alternating blocks
//! (`smooth_over_voxel_in_turn`). The frames are what `render` draws by
//! default: colour, no id image.

use crate::cli::BenchArgs;
use crate::cpu_render;
use crate::frame::Frame;
use crate::gpu::{floor::FloorPass, renderer::GpuRenderer, shader::Shader, GpuContext};
use crate::scene::{compute_normals, load_input, set_opacities, InputOptions, LoadedInput, Scene, Stopwatch};
use crate::surface::{SurfaceMode, SurfaceOptions};
use crate::view::RenderParams;
use anyhow::Result;
use std::time::Instant;

/// Median, minimum and maximum in milliseconds.
#[derive(Clone, Copy, Debug, Default)]
pub struct Summary {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

pub fn summarize(mut ms: Vec<f64>) -> Summary {
    if ms.is_empty() {
        return Summary::default();
    }
    ms.sort_by(|a, b| a.total_cmp(b));
    let n = ms.len();
    let median = if n % 2 == 1 { ms[n / 2] } else { 0.5 * (ms[n / 2 - 1] + ms[n / 2]) };
    Summary { median, min: ms[0], max: ms[n - 1] }
}

/// The `p`-th percentile (0 to 100) by nearest rank: the smallest value
/// that at least `p` % of the values are at or below; 0 for none.
pub fn percentile(ms: &[f64], p: f64) -> f64 {
    if ms.is_empty() {
        return 0.0;
    }
    let mut sorted = ms.to_vec();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let rank = (p / 100.0 * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Milliseconds `f` takes.
fn timed(f: impl FnOnce() -> Result<()>) -> Result<f64> {
    let start = Instant::now();
    f()?;
    Ok(start.elapsed().as_secs_f64() * 1e3)
}

fn frame_params(size: u32, i: u32, frames: u32) -> RenderParams {
    RenderParams {
        tilt_deg: 90.0,
        spin_deg: 360.0 * i as f32 / frames.max(1) as f32,
        size: Some(size),
        ..Default::default()
    }
}

fn time_frames(frames: u32, size: u32, mut f: impl FnMut(&RenderParams) -> Result<()>) -> Result<Summary> {
    let mut ms = Vec::with_capacity(frames as usize);
    for i in 0..frames {
        let p = frame_params(size, i, frames);
        let start = Instant::now();
        f(&p)?;
        ms.push(start.elapsed().as_secs_f64() * 1e3);
    }
    Ok(summarize(ms))
}

/// Frame times of one surface mode.
struct ModeTimes {
    mode: SurfaceMode,
    /// Time to make the mode's field and jump cubes and upload them.
    prepare_ms: f64,
    gpu: Summary,
    /// The floor, each frame right after a GPU frame.
    floor: Summary,
    floor_frames: Vec<f64>,
    gpu_rb: Summary,
    plain: Option<Summary>,
    cpu: Summary,
    /// With `--translucent` or `--with-crop`: GPU frames of the opaque,
    /// translucent and cropped scene, timed in turn.
    see_inside: Option<SeeInside>,
    /// With `--also-size`: frames of both sides, timed in turn.
    bigger: Option<Bigger>,
    /// With `--against-shader`: the built-in shader's frames and the
    /// other's, timed in turn.
    against: Option<Against>,
}

/// Frames of the built-in shader and of `--against-shader`'s, in turn,
/// and how many pixels of one view's images differ.
struct Against {
    built_in: Summary,
    other: Summary,
    /// The median over views of the other's frame over the built-in's
    /// (the blocks paired in the order they ran).
    ratio: f64,
    pixels_differ: usize,
}

/// Frames of `--size` and of `--also-size`, the same views in turn.
struct Bigger {
    side: u32,
    base: Summary,
    big: Summary,
}

/// Medians of frames timed in turn (frame by frame, or block by block),
/// so that the ratios compare like with like on a noisy machine.
struct SeeInside {
    opaque: Summary,
    translucent: Option<Summary>,
    cropped: Option<Summary>,
}

/// A second scene with its own renderer: the translucent one of
/// `--translucent`, or the other surface mode's.
struct OwnScene {
    scene: Scene,
    renderer: GpuRenderer,
}

impl OwnScene {
    /// A copy of the input read (`input`, so that its warnings are not
    /// printed again), in `mode`.
    fn of(ctx: &GpuContext, input: LoadedInput, opts: &InputOptions, mode: SurfaceMode) -> Result<Self> {
        let (normals, spacing) = compute_normals(&input, opts.normals, opts.ignore_spacing);
        let mut scene = Scene::unsurfaced(input, normals, spacing);
        scene.set_surface(SurfaceOptions { mode, ..opts.surface });
        let renderer = GpuRenderer::without_ids(ctx, &scene)?;
        Ok(Self { scene, renderer })
    }
}

/// Volumes of up to this many voxels are held twice, so that the two
/// surface modes are timed in turn, each in a scene of its own.
const IN_TURN_VOXELS: usize = 32 << 20;

/// Peak resident memory of this process in MiB (Linux: `VmHWM`), if known.
pub fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let started = Instant::now();
    let mut first_image_ms: Option<f64> = None;
    let mut opts = args.input.options();
    opts.upsample = args.upsample as usize;
    opts.tile_z = args.tile_z as usize;
    // A shader to time against is read before anything else is done.
    let against_source = match &args.against_shader {
        Some(dir) => Some((dir.as_path(), Shader::read_folder(dir)?)),
        None => None,
    };
    let mut sw = Stopwatch::start();
    let input = load_input(&opts)?;
    let read_ms = sw.lap().as_secs_f64() * 1e3;
    let dims = input.labels.dims;
    // A copy for the second scenes: the translucent one, and the other
    // mode's in turn.
    let in_turn = dims.len() <= IN_TURN_VOXELS;
    let mut spare = (in_turn || !args.translucent.is_empty()).then(|| input.clone());
    let (normals, spacing) = compute_normals(&input, opts.normals, opts.ignore_spacing);
    let normals_ms = sw.lap().as_secs_f64() * 1e3;
    let mut scene = Scene::with_normals(input, normals, spacing);
    let skip_ms = sw.lap().as_secs_f64() * 1e3;
    let ctx = GpuContext::new()?;
    let mut renderer = GpuRenderer::without_ids(&ctx, &scene)?;
    let mut floor = FloorPass::new(&ctx, renderer.ids())?;
    if let Some(side) = args.also_size {
        GpuRenderer::check_image_size(&ctx, side, side)?;
    }
    ctx.wait()?;
    let upload_ms = sw.lap().as_secs_f64() * 1e3;
    // Compiled once, before anything is timed; each mode's renderer gives
    // it back with its pipelines.
    let mut against = match against_source {
        Some((dir, source)) => Some(Shader::of_folder_source(&ctx, &source, dir)?),
        None => None,
    };
    eprintln!(
        "volume {} x {} x {}, {} normals, image {s} x {s}, {} frames, GPU {}",
        dims.nx,
        dims.ny,
        dims.nz,
        opts.normals,
        args.frames,
        ctx.adapter,
        s = args.size
    );
    // Both modes, the one asked for last so that its texture bytes are
    // reported.
    let other = match opts.surface.mode {
        SurfaceMode::Voxel => SurfaceMode::Smooth,
        SurfaceMode::Smooth => SurfaceMode::Voxel,
    };
    let mut translucent = if args.translucent.is_empty() {
        None
    } else {
        let mut copy = if in_turn { spare.clone() } else { spare.take() }.expect("a copy of the input");
        set_opacities(&mut copy.objects, &args.translucent, &opts.input)?;
        Some(OwnScene::of(&ctx, copy, &opts, other)?)
    };
    let mut times = Vec::new();
    let mut skipped = Vec::new();
    for mode in [other, opts.surface.mode] {
        let mut sw = Stopwatch::start();
        scene.set_surface(SurfaceOptions { mode, ..opts.surface });
        // A mode past the GPU's limits (the smooth field of a whole-body
        // volume) is reported, and the other still timed.
        if let Err(e) = renderer.update_objects(&ctx, &scene) {
            eprintln!("{mode}: not timed: {e:#}");
            skipped.push(mode);
            continue;
        }
        ctx.wait()?;
        let prepare_ms = sw.lap().as_secs_f64() * 1e3;
        if first_image_ms.is_none() {
            renderer.render(&ctx, &scene, &frame_params(args.size, 0, 36), true)?;
            first_image_ms = Some(started.elapsed().as_secs_f64() * 1e3);
        }
        if let Some(t) = &mut translucent {
            t.scene.set_surface(SurfaceOptions { mode, ..opts.surface });
            t.renderer.update_objects(&ctx, &t.scene)?;
        }
        let mut m = time_mode(args, &ctx, &mut renderer, &mut floor, &scene, mode, prepare_ms)?;
        if let Some(shader) = against.take() {
            let (times, shader) = time_against(args, &ctx, &mut renderer, &scene, shader)?;
            m.against = Some(times);
            against = Some(shader);
        }
        m.see_inside = time_see_inside(args, &ctx, &mut renderer, &scene, translucent.as_mut())?;
        times.push(m);
    }
    drop(translucent);
    // The modes in turn: the other mode in a scene of its own.
    let in_turn = match spare.filter(|_| skipped.is_empty() && in_turn) {
        Some(copy) => {
            let mut other = OwnScene::of(&ctx, copy, &opts, other)?;
            Some(time_modes_in_turn(args, &ctx, &mut renderer, &scene, &mut other)?)
        }
        None => None,
    };
    let texture_bytes = renderer.texture_bytes();
    let line = |name: &str, s: &Summary| {
        eprintln!("{name:>28}: median {:8.2} ms  (min {:.2}, max {:.2})", s.median, s.min, s.max)
    };
    eprintln!("{:>28}: {read_ms:8.1} ms", "read");
    eprintln!("{:>28}: {normals_ms:8.1} ms", "normals");
    eprintln!("{:>28}: {skip_ms:8.1} ms", "skip structure");
    eprintln!("{:>28}: {upload_ms:8.1} ms", "GPU set-up + upload");
    for t in &times {
        eprintln!("{:>28}: {:8.1} ms", format!("{} field + upload", t.mode), t.prepare_ms);
        line(&format!("{} GPU frame", t.mode), &t.gpu);
        line(&format!("{} floor, in turn", t.mode), &t.floor);
        eprintln!("{:>28}: {:8.2}", format!("{} GPU frame / floor", t.mode), t.gpu.median / t.floor.median);
        line(&format!("{} GPU frame + read-back", t.mode), &t.gpu_rb);
        if let Some(p) = &t.plain {
            line(&format!("{} GPU frame, no skipping", t.mode), p);
        }
        line(&format!("{} CPU frame ({} frames)", t.mode, args.cpu_frames), &t.cpu);
        if let Some(s) = &t.see_inside {
            line(&format!("{} opaque, in turn", t.mode), &s.opaque);
            if let Some(x) = &s.translucent {
                line(&format!("{} translucent, in turn", t.mode), x);
                eprintln!("{:>28}: {:8.2}", "translucent / opaque", x.median / s.opaque.median);
            }
            if let Some(x) = &s.cropped {
                line(&format!("{} cropped, in turn", t.mode), x);
                eprintln!("{:>28}: {:8.2}", "cropped / uncut", x.median / s.opaque.median);
            }
        }
        if let Some(b) = &t.bigger {
            line(&format!("{} {} px, in turn", t.mode, args.size), &b.base);
            line(&format!("{} {} px, in turn", t.mode, b.side), &b.big);
            eprintln!("{:>28}: {:8.2}", format!("{} / {}", b.side, args.size), b.big.median / b.base.median);
        }
        if let Some(a) = &t.against {
            line(&format!("{} built-in shader, in turn", t.mode), &a.built_in);
            line(&format!("{} --against-shader, in turn", t.mode), &a.other);
            eprintln!("{:>28}: {:8.3}", "against / built-in", a.other.median / a.built_in.median);
            eprintln!("{:>28}: {:8.3}", "against / built-in, by view", a.ratio);
            eprintln!("{:>28}: {}", "pixels that differ", a.pixels_differ);
        }
    }
    let of = |m: SurfaceMode| times.iter().find(|t| t.mode == m);
    let ratio = match (of(SurfaceMode::Voxel), of(SurfaceMode::Smooth)) {
        (Some(voxel), Some(smooth)) => Some(smooth.gpu.median / voxel.gpu.median),
        _ => None,
    };
    if let Some(ratio) = ratio {
        eprintln!("{:>28}: {ratio:8.2}", "smooth / voxel GPU frame");
    }
    if let Some(ratio) = in_turn {
        eprintln!("{:>28}: {ratio:8.2}", "smooth / voxel, in turn");
    }
    let first_image_ms = first_image_ms.unwrap_or(f64::NAN);
    let peak_rss_mb = peak_rss_mb().unwrap_or(f64::NAN);
    eprintln!("{:>28}: {first_image_ms:8.1} ms", "first image (from start)");
    eprintln!("{:>28}: {peak_rss_mb:8.1} MiB", "peak resident memory");
    // The floor of both modes' frames together.
    let floor_all = summarize(floor_frames(&times));
    eprintln!("{:>28}: median {:8.2} ms", "floor, both modes", floor_all.median);
    eprintln!("{:>28}: {texture_bytes} ({:.1} MiB)", "GPU texture bytes", texture_bytes as f64 / (1 << 20) as f64);
    if times.iter().any(|t| t.gpu.max > 5.0 * t.gpu.min) {
        eprintln!(
            "note: GPU frame times were erratic; a software driver (lavapipe) runs slower right after compiling the \
             shader, until it is in Mesa's shader cache, and on a busy machine: run the benchmark again"
        );
    }
    if args.json {
        let Some(main) = of(opts.surface.mode).or(times.first()) else {
            anyhow::bail!("no surface mode could be timed on this GPU");
        };
        let mut json = format!(
            "{{\"surface\":\"{}\",\"read_ms\":{read_ms:.3},\"normals_ms\":{normals_ms:.3},\"skip_structure_ms\":{skip_ms:.3},\"upload_ms\":{upload_ms:.3},\"gpu_frame_ms\":{:.3},\"gpu_frame_min_ms\":{:.3},\"gpu_frame_max_ms\":{:.3},\"gpu_frame_readback_ms\":{:.3},\"cpu_frame_ms\":{:.3},\"texture_bytes\":{texture_bytes}",
            main.mode, main.gpu.median, main.gpu.min, main.gpu.max, main.gpu_rb.median, main.cpu.median
        );
        for t in &times {
            json += &format!(
                ",\"{m}_prepare_ms\":{:.3},\"{m}_gpu_frame_ms\":{:.3},\"{m}_gpu_frame_readback_ms\":{:.3},\"{m}_cpu_frame_ms\":{:.3},\"{m}_floor_ms\":{:.3},\"{m}_over_floor\":{:.3}",
                t.prepare_ms,
                t.gpu.median,
                t.gpu_rb.median,
                t.cpu.median,
                t.floor.median,
                t.gpu.median / t.floor.median,
                m = t.mode
            );
            if let Some(b) = &t.bigger {
                json += &format!(
                    ",\"{m}_gpu_frame_{s}_in_turn_ms\":{:.3},\"{m}_gpu_frame_{big}_ms\":{:.3},\"{m}_{big}_over_{s}\":{:.3}",
                    b.base.median,
                    b.big.median,
                    b.big.median / b.base.median,
                    m = t.mode,
                    s = args.size,
                    big = b.side
                );
            }
            if let Some(p) = &t.plain {
                json += &format!(",\"{}_gpu_frame_no_skip_ms\":{:.3}", t.mode, p.median);
            }
            if let Some(a) = &t.against {
                json += &format!(
                    ",\"{m}_built_in_in_turn_ms\":{:.3},\"{m}_against_ms\":{:.3},\"{m}_against_over_built_in\":{:.3},\"{m}_against_over_built_in_by_view\":{:.3},\"{m}_against_pixels_differ\":{}",
                    a.built_in.median,
                    a.other.median,
                    a.other.median / a.built_in.median,
                    a.ratio,
                    a.pixels_differ,
                    m = t.mode
                );
            }
            if let Some(s) = &t.see_inside {
                let m = t.mode;
                json += &format!(",\"{m}_opaque_in_turn_ms\":{:.3}", s.opaque.median);
                if let Some(x) = &s.translucent {
                    json += &format!(
                        ",\"{m}_translucent_ms\":{:.3},\"{m}_translucent_over_opaque\":{:.3}",
                        x.median,
                        x.median / s.opaque.median
                    );
                }
                if let Some(x) = &s.cropped {
                    json += &format!(
                        ",\"{m}_cropped_ms\":{:.3},\"{m}_cropped_over_uncut\":{:.3}",
                        x.median,
                        x.median / s.opaque.median
                    );
                }
            }
        }
        let number = |v: f64| if v.is_finite() { format!("{v:.1}") } else { "null".into() };
        json += &format!(
            ",\"floor_ms\":{:.3},\"first_image_ms\":{},\"peak_rss_mb\":{}",
            floor_all.median,
            number(first_image_ms),
            number(peak_rss_mb)
        );
        if let Some(ratio) = ratio {
            json += &format!(",\"smooth_over_voxel\":{ratio:.3}");
        }
        if let Some(ratio) = in_turn {
            json += &format!(",\"smooth_over_voxel_in_turn\":{ratio:.3}");
        }
        for m in &skipped {
            json += &format!(",\"{m}_skipped\":true");
        }
        if let Some(side) = args.also_size {
            json += &format!(",\"also_size\":{side}");
        }
        json += &format!(
            ",\"size\":{},\"frames\":{},\"dims\":[{},{},{}]}}",
            args.size, args.frames, dims.nx, dims.ny, dims.nz
        );
        println!("{json}");
    }
    Ok(())
}

/// Warms up, then times the GPU frames (with and without read-back, and
/// without skipping if asked) and the CPU reference in the scene's mode.
fn time_mode(
    args: &BenchArgs,
    ctx: &GpuContext,
    renderer: &mut GpuRenderer,
    floor: &mut FloorPass,
    scene: &Scene,
    mode: SurfaceMode,
    prepare_ms: f64,
) -> Result<ModeTimes> {
    // Warm up for at least 3 s and until frame times settle: lavapipe runs
    // erratically slowly for a few seconds after the pipeline is made
    // (seen as 10x frame times), which would otherwise land in the figures.
    let warm_start = Instant::now();
    let (mut best, mut settled, mut i) = (f64::MAX, 0, 0);
    while (settled < 5 || warm_start.elapsed().as_secs_f64() < 3.0) && warm_start.elapsed().as_secs() < 12 {
        let start = Instant::now();
        renderer.render(ctx, scene, &frame_params(args.size, i, 36), true)?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        floor.render(ctx, args.size, args.size)?;
        best = best.min(ms);
        settled = if ms < 2.0 * best { settled + 1 } else { 0 };
        i += 1;
    }
    // The frames, each followed by the floor over the same pixels.
    let (mut gpu_ms, mut floor_ms) = (Vec::new(), Vec::new());
    for i in 0..args.frames {
        let p = frame_params(args.size, i, args.frames);
        gpu_ms.push(timed(|| renderer.render(ctx, scene, &p, true))?);
        floor_ms.push(timed(|| floor.render(ctx, args.size, args.size))?);
    }
    let (gpu, floor) = (summarize(gpu_ms), summarize(floor_ms.clone()));
    let mut frame = Frame::new(0, 0);
    let gpu_rb = time_frames(args.frames, args.size, |p| {
        renderer.render(ctx, scene, p, true)?;
        renderer.read_back(ctx, &mut frame)
    })?;
    let plain = if args.no_skip_too {
        Some(time_frames(args.frames, args.size, |p| renderer.render(ctx, scene, p, false))?)
    } else {
        None
    };
    let cpu = time_frames(args.cpu_frames, args.size, |p| {
        cpu_render::render_into(scene, p, true, &mut frame);
        Ok(())
    })?;
    let bigger = match args.also_size {
        Some(side) => Some(time_bigger(args, ctx, renderer, scene, side)?),
        None => None,
    };
    Ok(ModeTimes {
        mode,
        prepare_ms,
        gpu,
        floor,
        floor_frames: floor_ms,
        gpu_rb,
        plain,
        cpu,
        see_inside: None,
        bigger,
        against: None,
    })
}

/// The floor frames of every mode.
fn floor_frames(times: &[ModeTimes]) -> Vec<f64> {
    times.iter().flat_map(|t| t.floor_frames.iter().copied()).collect()
}

/// Frames of `--size` and of `side`, the same view in turn.
fn time_bigger(
    args: &BenchArgs,
    ctx: &GpuContext,
    renderer: &mut GpuRenderer,
    scene: &Scene,
    side: u32,
) -> Result<Bigger> {
    // The new size's targets, and the driver, warm up first.
    for i in 0..5 {
        renderer.render(ctx, scene, &frame_params(side, i, 36), true)?;
    }
    let (mut base, mut big) = (Vec::new(), Vec::new());
    for i in 0..args.frames {
        base.push(timed(|| renderer.render(ctx, scene, &frame_params(args.size, i, args.frames), true))?);
        big.push(timed(|| renderer.render(ctx, scene, &frame_params(side, i, args.frames), true))?);
    }
    Ok(Bigger { side, base: summarize(base), big: summarize(big) })
}

/// The built-in shader's frames and those of `shader` (with a renderer of
/// its own over the same scene) in blocks of a turn, 4 of each, in the
/// order A B B A A B B A; and the pixels where their images of the first
/// view differ. Gives `shader` back.
fn time_against(
    args: &BenchArgs,
    ctx: &GpuContext,
    renderer: &mut GpuRenderer,
    scene: &Scene,
    shader: Shader,
) -> Result<(Against, Shader)> {
    let mut other = GpuRenderer::with_shader(ctx, shader, scene, renderer.ids())?;
    warm_up(&mut |i| other.render(ctx, scene, &frame_params(args.size, i, 36), true))?;
    let (mut built_in, mut theirs) = (Vec::new(), Vec::new());
    // A B B A A B B A: neither goes first more often.
    for round in 0..8 {
        if (round + round / 2) % 2 == 0 {
            time_block(args, &mut built_in, &mut |p| renderer.render(ctx, scene, p, true))?;
        } else {
            time_block(args, &mut theirs, &mut |p| other.render(ctx, scene, p, true))?;
        }
    }
    let (mut a, mut b) = (Frame::new(0, 0), Frame::new(0, 0));
    let p = frame_params(args.size, 0, args.frames);
    renderer.render(ctx, scene, &p, true)?;
    renderer.read_back(ctx, &mut a)?;
    other.render(ctx, scene, &p, true)?;
    other.read_back(ctx, &mut b)?;
    let pixels_differ = a.rgba.chunks_exact(4).zip(b.rgba.chunks_exact(4)).filter(|(x, y)| x != y).count();
    let ratio = summarize(theirs.iter().zip(&built_in).map(|(b, a)| b / a).collect()).median;
    Ok((Against { built_in: summarize(built_in), other: summarize(theirs), ratio, pixels_differ }, other.into_shader()))
}

/// Runs `f` on views 0, 1, ... for 3 s: lavapipe runs a pipeline slowly for
/// a few seconds after making it.
fn warm_up(f: &mut dyn FnMut(u32) -> Result<()>) -> Result<()> {
    let warm = Instant::now();
    let mut i = 0;
    while warm.elapsed().as_secs_f64() < 3.0 {
        f(i)?;
        i += 1;
    }
    Ok(())
}

/// The frames of a turn, timed one by one into `out`.
fn time_block(args: &BenchArgs, out: &mut Vec<f64>, f: &mut dyn FnMut(&RenderParams) -> Result<()>) -> Result<()> {
    for i in 0..args.frames {
        let p = frame_params(args.size, i, args.frames);
        out.push(timed(|| f(&p))?);
    }
    Ok(())
}

/// The two surface modes in turn: the frames of `scene` (in its mode) and
/// of `other` (in the other mode, with its own renderer) in alternating
/// blocks of a turn, 2 of each, as each needs a pipeline of its own and
/// lavapipe slows down when two alternate frame by frame. Gives the
/// smooth frames' median over the voxel frames'.
fn time_modes_in_turn(
    args: &BenchArgs,
    ctx: &GpuContext,
    renderer: &mut GpuRenderer,
    scene: &Scene,
    other: &mut OwnScene,
) -> Result<f64> {
    warm_up(&mut |i| other.renderer.render(ctx, &other.scene, &frame_params(args.size, i, 36), true))?;
    let (mut this, mut that) = (Vec::new(), Vec::new());
    for _ in 0..2 {
        time_block(args, &mut this, &mut |p| renderer.render(ctx, scene, p, true))?;
        time_block(args, &mut that, &mut |p| other.renderer.render(ctx, &other.scene, p, true))?;
    }
    let (this, that) = (summarize(this).median, summarize(that).median);
    Ok(if scene.surface.mode == SurfaceMode::Smooth { this / that } else { that / this })
}

/// With `--translucent` or `--with-crop`: the opaque frame, the translucent
/// scene's and the cropped one's, in turn for every view of the turn.
fn time_see_inside(
    args: &BenchArgs,
    ctx: &GpuContext,
    renderer: &mut GpuRenderer,
    scene: &Scene,
    mut translucent: Option<&mut OwnScene>,
) -> Result<Option<SeeInside>> {
    if translucent.is_none() && args.with_crop.is_none() {
        return Ok(None);
    }
    let crop = args.with_crop.map(|crop| crate::cuts::Cuts { crop, ..Default::default() });
    // Warm the other pipelines up as time_mode did the opaque one's: the
    // translucent scene's, and the cut frames' (cuts are a pipeline
    // constant).
    if let Some(t) = translucent.as_deref_mut() {
        warm_up(&mut |i| t.renderer.render(ctx, &t.scene, &frame_params(args.size, i, 36), true))?;
    }
    if let Some(cuts) = crop {
        warm_up(&mut |i| renderer.render(ctx, scene, &RenderParams { cuts, ..frame_params(args.size, i, 36) }, true))?;
    }
    let (mut opaque, mut seen, mut cropped) = (Vec::new(), Vec::new(), Vec::new());
    // Each kind of frame has its own pipeline, and lavapipe slows down badly
    // when two pipelines alternate frame by frame: the cropped frames and
    // the translucent ones come as blocks, each between two blocks of
    // opaque ones.
    time_block(args, &mut opaque, &mut |p| renderer.render(ctx, scene, p, true))?;
    if let Some(cuts) = crop {
        time_block(args, &mut cropped, &mut |p| renderer.render(ctx, scene, &RenderParams { cuts, ..*p }, true))?;
        time_block(args, &mut opaque, &mut |p| renderer.render(ctx, scene, p, true))?;
    }
    if let Some(t) = translucent {
        time_block(args, &mut seen, &mut |p| t.renderer.render(ctx, &t.scene, p, true))?;
        time_block(args, &mut opaque, &mut |p| renderer.render(ctx, scene, p, true))?;
    }
    Ok(Some(SeeInside {
        opaque: summarize(opaque),
        translucent: (!seen.is_empty()).then(|| summarize(seen)),
        cropped: (!cropped.is_empty()).then(|| summarize(cropped)),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_go_by_nearest_rank() {
        let ms: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        assert_eq!(percentile(&ms, 95.0), 19.0);
        assert_eq!(percentile(&ms, 50.0), 10.0);
        assert_eq!(percentile(&ms, 100.0), 20.0);
        assert_eq!(percentile(&ms, 0.0), 1.0);
        assert_eq!(percentile(&[7.0], 95.0), 7.0);
        assert_eq!(percentile(&[], 95.0), 0.0);
        let s = summarize(vec![3.0, 1.0, 2.0, 10.0]);
        assert_eq!((s.median, s.min, s.max), (2.5, 1.0, 10.0));
    }
}
