//! What the subcommands do: `render`, `info`, `completions`, `man` and (in
//! [`crate::bench`]) `bench`. `render` prints one line on success, its
//! stage times with `-v`; long stages show progress bars on stderr when it
//! is a terminal ([`crate::progress_bars`]), not with `-q`.

use crate::cli::{Cli, CompletionsArgs, InfoArgs, ManArgs, RenderArgs, ShellName};
use crate::cpu_render;
use crate::figures::{picture_views, render_views, session::Session, views_of};
use crate::frame::Frame;
use crate::gpu::{renderer::GpuRenderer, GpuContext};
use crate::info::VolumeInfo;
use crate::io::read_volume_with_progress;
use crate::labels::LabelVolume;
use crate::occupancy::ALL_OCTANTS;
use crate::progress_bars::Bars;
use crate::scene::{
    load_input_with_progress, prepare_scene_alongside, Alongside, InputOptions, LoadedInput, Scene, Stopwatch,
};
use crate::surface::{SurfaceField, SurfaceMode};
use crate::view::RenderParams;
use crate::volume::ReadLimits;
use anyhow::Result;
use clap::CommandFactory;
use std::io::Write;
use std::time::Duration;

/// From this many voxels (whole-body volumes), `render` drops the scene's
/// voxel arrays once they are on the GPU, whose textures live in host
/// memory on software adapters: the peak is then about one copy, not two.
/// Smaller volumes keep them, so that a GPU failure at any point still
/// falls back to the CPU.
const RELEASE_VOXELS: usize = 32 << 20;

fn report(stage: &str, d: Duration) {
    eprintln!("{stage:>12}: {:8.1} ms", d.as_secs_f64() * 1e3);
}

/// Renders with the GPU, or the CPU reference when asked or when the GPU
/// path fails for any reason (no adapter, limits, driver errors) unless the
/// GPU is required.
pub fn render_frame(
    scene: &Scene,
    params: &RenderParams,
    cpu: bool,
    require_gpu: bool,
    warn: bool,
    mut report: impl FnMut(&str, Duration),
) -> Result<Frame> {
    let mut sw = Stopwatch::start();
    if !cpu {
        let mut gpu = || -> Result<Frame> {
            let ctx = GpuContext::new()?;
            let mut renderer = GpuRenderer::new(&ctx, scene)?;
            report("GPU set-up", sw.lap());
            renderer.render(&ctx, scene, params, true)?;
            report("render", sw.lap());
            let mut frame = Frame::new(0, 0);
            renderer.read_back(&ctx, &mut frame)?;
            report("read-back", sw.lap());
            Ok(frame)
        };
        match gpu() {
            Ok(frame) => return Ok(frame),
            Err(e) if !require_gpu => {
                if warn {
                    eprintln!("surfcast: warning: {e:#}; falling back to the CPU renderer");
                }
                sw.lap();
            }
            Err(e) => return Err(e),
        }
    }
    let frame = cpu_render::render(scene, params, true);
    report("render (CPU)", sw.lap());
    Ok(frame)
}

/// `render`: one line on success (`-q` none), the stage times with `-v`.
/// One view, or with `--views` a montage of several.
pub fn render(args: &RenderArgs) -> Result<()> {
    let total = Stopwatch::start();
    let opts = args.input.options();
    let verbose = args.verbose;
    let report = |stage: &str, d: Duration| {
        if verbose {
            report(stage, d)
        }
    };
    let picture_opts = crate::cli::picture_options(&args.view, &args.picture, &args.montage)?;
    crate::io::png::check_targets(&args.output, args.ids.as_deref())?;
    let whole_body = |scene: &Scene| scene.dims().iter().product::<usize>() >= RELEASE_VOXELS;
    // A whole-body scene keeps the jump cubes of its views' ray octants
    // only.
    let octants = |scene: &Scene| {
        if whole_body(scene) {
            scene.octants_of(&views_of(&picture_opts.params, &picture_opts))
        } else {
            ALL_OCTANTS
        }
    };
    let bars = Bars::new(!args.quiet);
    let mut sw = Stopwatch::start();
    // The GPU opens while the input is read, and works while the scene is
    // made (see `gpu_alongside`).
    let cut = !picture_opts.params.cuts.is_empty();
    let (scene, session) = std::thread::scope(|s| {
        let opening = s.spawn(|| Session::open_quietly(args.device.cpu, args.device.gpu));
        // A crop past the volume is refused once its size is known, before
        // the surfaces are made.
        let checked = load_input_with_progress(&opts, &bars).and_then(|input| {
            let (d, mm) = (input.labels.dims, crate::scene::scene_spacing(&input, opts.ignore_spacing));
            let cut = picture_opts.params.cuts.check([d.nx, d.ny, d.nz], mm);
            cut.map(|_| input).map_err(|e| e.context(opts.input.display().to_string()))
        });
        let input = match checked {
            Ok(input) => input,
            Err(e) => return (Err(e), None),
        };
        report("read", sw.lap());
        if let (true, Some(found)) = (verbose, &input.boundaries) {
            eprintln!("surfcast: {}: --place scene: {}", opts.input.display(), found.summary());
        }
        // The id image is made for --ids, and for the outlines and the
        // legend drawn from it.
        let ids = args.ids.is_some() || picture_opts.marks.need_ids();
        let alongside = gpu_alongside(opening, &input, &opts, cut, ids, !args.quiet);
        let prepared = prepare_scene_alongside(input, &opts, report, &bars, octants, sw, alongside);
        match prepared {
            Ok((scene, session)) => (Ok(scene), Some(session)),
            Err(e) => (Err(e), None),
        }
    });
    let mut scene = scene?;
    let mut session = session.expect("the scene was made")?;
    let views = picture_views(&scene, &picture_opts);
    let mut sw = Stopwatch::start();
    if whole_body(&scene) {
        session.load_releasing(&mut scene)?;
    } else {
        session.load(&scene)?;
    }
    if session.is_gpu() {
        report("GPU set-up", sw.lap());
    }
    let (picture, frame) = render_views(&mut session, &scene, &picture_opts, &views, report)?;
    let mut sw = Stopwatch::start();
    picture.write_png(&args.output)?;
    if let Some(ids) = &args.ids {
        frame.write_ids(ids)?;
    }
    report("write", sw.lap());
    let mut total = total;
    let seconds = total.lap();
    report("total", seconds);
    if !args.quiet {
        eprintln!(
            "wrote {} ({} x {}) in {:.2} s",
            args.output.display(),
            picture.width,
            picture.height,
            seconds.as_secs_f64()
        );
    }
    Ok(())
}

/// What `render` does on the GPU while the scene is made: the GPU, opened
/// while the input was read (`opening`), compiles the frame's pipeline
/// (with cuts or without, `cut`, writing the id image or not, `ids`) and
/// takes a whole-body volume's labels
/// while its smooth field is made, then the field's pages while the jump
/// cubes are made: each a tenth of a second or two that would otherwise
/// wait. A fall-back to the CPU is told (`warn`) only now that the input is
/// known to be good.
fn gpu_alongside<'a>(
    opening: std::thread::ScopedJoinHandle<'a, Result<Session>>,
    input: &LoadedInput,
    opts: &InputOptions,
    cut: bool,
    ids: bool,
    warn: bool,
) -> Alongside<'a, Result<Session>> {
    let smooth = opts.surface.mode == SurfaceMode::Smooth;
    let (layers, dims) = (input.composite_layers(opts.surface.mode), input.labels.dims.as_array());
    let big = dims.iter().product::<usize>() >= RELEASE_VOXELS;
    Alongside {
        during_field: Box::new(move |labels: &LabelVolume| {
            let mut session = opening.join().expect("opening the GPU does not panic")?;
            session.warn_from_now(warn);
            session.set_ids(ids);
            session.prepare(smooth, layers, dims, cut);
            if big {
                session.upload_labels(labels);
            }
            Ok(session)
        }),
        after_field: Box::new(move |session: &mut Result<Session>, field: &SurfaceField| {
            if let (true, Ok(session)) = (big, session) {
                session.upload_surface(field, dims);
            }
        }),
    }
}

pub fn info(args: &InfoArgs) -> Result<()> {
    let limits = ReadLimits { max_voxel_bytes: args.max_memory.saturating_mul(1 << 20) };
    let mut vol = read_volume_with_progress(&args.input, &limits, &Bars::new(true))?;
    // A table's names come before the file's, as render applies them.
    if let Some(path) = &args.colors {
        let named = crate::io::colors::read_color_table(path)?.into_iter().filter(|e| e.name.is_some());
        vol.meta.label_table.splice(0..0, named);
    }
    // The labels of --threshold, made (and the thresholds checked) before
    // anything is printed.
    let thresholded = match &args.threshold {
        Some(t) => {
            Some(LabelVolume::from_thresholds(&vol, &t.0).map_err(|e| e.context(args.input.display().to_string()))?)
        }
        None => None,
    };
    let thresholds = args.threshold.as_ref().zip(thresholded.as_ref()).map(|(t, lv)| (&t.0[..], lv));
    // The scan, of the same size, read before anything is printed too.
    let scan = match &args.scene {
        Some(path) => {
            let s = read_volume_with_progress(path, &limits, &Bars::new(true))?;
            if s.dims != vol.dims {
                let [a, b] = [s.dims, vol.dims].map(|d| format!("{} x {} x {}", d.nx, d.ny, d.nz));
                anyhow::bail!(
                    "{}: the scene is {a} voxels but the label volume {} is {b}",
                    path.display(),
                    args.input.display()
                );
            }
            Some((path.display().to_string(), s.samples.to_f32()))
        }
        None => None,
    };
    let scan = scan.as_ref().map(|(name, values)| (name.as_str(), &values[..]));
    let info = VolumeInfo::of(&args.input.display().to_string(), vol, thresholds, args.colors.is_some(), scan);
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", info.json())?;
    } else {
        write!(out, "{}", info.text())?;
    }
    Ok(())
}

/// `completions SHELL`: the completion script on stdout.
pub fn completions(args: &CompletionsArgs) -> Result<()> {
    use clap_complete::Shell;
    let shell = match args.shell {
        ShellName::Bash => Shell::Bash,
        ShellName::Zsh => Shell::Zsh,
        ShellName::Fish => Shell::Fish,
        ShellName::Elvish => Shell::Elvish,
        ShellName::Powershell => Shell::PowerShell,
    };
    let mut cmd = Cli::command();
    let mut out = std::io::stdout().lock();
    clap_complete::generate(shell, &mut cmd, "surfcast", &mut out);
    out.flush()?;
    Ok(())
}

/// `man [SUBCOMMAND]`: the roff man page on stdout.
pub fn man(args: &ManArgs) -> Result<()> {
    let mut cmd = Cli::command();
    cmd.build();
    let page = match &args.subcommand {
        None => cmd,
        Some(name) => match cmd.find_subcommand(name).filter(|_| name != "help") {
            Some(sub) => sub.clone(),
            None => {
                let names: Vec<&str> = cmd.get_subcommands().map(|c| c.get_name()).filter(|&n| n != "help").collect();
                anyhow::bail!("no subcommand {name:?} (one of {})", names.join(", "))
            }
        },
    };
    let mut out = std::io::stdout().lock();
    clap_mangen::Man::new(page).source(format!("surfcast {}", env!("CARGO_PKG_VERSION"))).render(&mut out)?;
    out.flush()?;
    Ok(())
}
