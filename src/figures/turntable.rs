//! `surfcast turntable`: N frames of one turn in one GPU session, written
//! as a looping GIF or a directory of numbered PNGs. The frame rate it
//! prints counts rendering and read-back, not compositing or encoding.

use super::session::Session;
use super::{apply_frame, Picture};
use crate::cli::{TurnAxis, TurntableArgs};
use crate::frame::Background;
use crate::progress_bars::{self, Bars};
use crate::scene::load_scene_with_progress;
use crate::view::RenderParams;
use anyhow::{bail, Context, Result};
use indicatif::ProgressBar;
use std::path::Path;
use std::time::{Duration, Instant};

/// Where the frames go, from the output path's name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TurntableOutput {
    Gif,
    /// A directory of `frame_0000.png`, ...
    PngDirectory,
}

pub fn output_kind(path: &Path) -> Result<TurntableOutput> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("gif") => Ok(TurntableOutput::Gif),
        Some("webp") => bail!(
            "{}: animated WebP is not written (the image crate encodes still, lossless WebP only, and the animated encoders bind libwebp); write OUT.gif or a directory",
            path.display()
        ),
        Some("png") => bail!("{}: a turntable is many frames: write OUT.gif or a directory (OUT/)", path.display()),
        // A folder that exists takes the frames whatever its name; a new
        // one named like a video or an image file would surprise.
        Some(e) if !path.is_dir() => bail!(
            "{}: .{e} is not written: a turntable is OUT.gif, or numbered PNGs in a directory (a name without an extension)",
            path.display()
        ),
        _ => Ok(TurntableOutput::PngDirectory),
    }
}

/// The view of frame `k` of `n`: the axis turned by `k * 360 / n` degrees.
pub fn frame_params(base: &RenderParams, axis: TurnAxis, k: u32, n: u32) -> RenderParams {
    let step = 360.0 * k as f32 / n.max(1) as f32;
    match axis {
        TurnAxis::Spin => RenderParams { spin_deg: base.spin_deg + step, ..*base },
        TurnAxis::Tilt => RenderParams { tilt_deg: base.tilt_deg + step, ..*base },
    }
}

/// The name of frame `k` in a PNG directory.
pub fn frame_file_name(k: u32) -> String {
    format!("frame_{k:04}.png")
}

/// Frames of an earlier, longer turn in `dir` (numbered `frames` or more),
/// which would be left mixed in with this one's: their names, in order.
fn frames_past(dir: &Path, frames: u32) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut past: Vec<(u64, String)> = entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let k: u64 = name.strip_prefix("frame_")?.strip_suffix(".png")?.parse().ok()?;
            (k >= frames as u64).then_some((k, name))
        })
        .collect();
    past.sort();
    past.into_iter().map(|(_, n)| n).collect()
}

pub fn run(args: &TurntableArgs) -> Result<()> {
    let kind = output_kind(&args.output)?;
    if kind == TurntableOutput::Gif {
        crate::io::png::check_folder(&args.output)?;
    }
    if kind == TurntableOutput::PngDirectory {
        let past = frames_past(&args.output, args.frames);
        if let (Some(first), Some(last)) = (past.first(), past.last()) {
            bail!(
                "{}: holds {} frames of a longer turn ({first} to {last}), which this one's {} would be mixed \
                 with: remove them, or write to another directory",
                args.output.display(),
                past.len(),
                args.frames
            );
        }
    }
    let opts = args.input.options();
    let mut base = args.view.params()?;
    args.picture.check_size(&base)?;
    // Bars on a terminal, as render shows them: the reading and the
    // field's stages, then the frames.
    let scene = load_scene_with_progress(&opts, |_, _| {}, &Bars::new(!args.quiet))?;
    base.cuts.check(scene.dims(), scene.spacing).with_context(|| opts.input.display().to_string())?;
    apply_frame(&scene, &mut base, args.view.frame);
    let mut session = Session::new(args.device.cpu, args.device.gpu, !args.quiet)?;
    // Pictures only: no id image, unless the outlines are drawn from it.
    session.set_ids(args.picture.outlines);
    session.load(&scene)?;
    let background = args.picture.background;
    let mut sink = match kind {
        TurntableOutput::Gif => Sink::Gif(GifSink::create(&args.output, args.delay, background)?),
        TurntableOutput::PngDirectory => {
            std::fs::create_dir_all(&args.output)
                .with_context(|| format!("{}: cannot make the directory", args.output.display()))?;
            Sink::Pngs(args.output.clone())
        }
    };
    // One scale and one set of objects for every frame.
    let marks = args.picture.marks();
    // The legend of the objects drawn: a turn shows each object at some
    // angles only, and the frames go out as they are rendered.
    let overlay = marks.overlay(&scene, &base, None);
    let (mut rendering, mut encoding) = (Duration::ZERO, Duration::ZERO);
    let mut size = (0, 0);
    let bar = if args.quiet { ProgressBar::hidden() } else { progress_bars::bar(args.frames as u64, "frames") };
    for k in 0..args.frames {
        let p = frame_params(&base, args.axis, k, args.frames);
        let start = Instant::now();
        let mut frame = super::render_view(&mut session, &scene, &p, args.picture.supersample, |_, _| {})?;
        rendering += start.elapsed();
        let start = Instant::now();
        if p.normalize {
            frame.normalize();
        }
        let mut picture = marks.view_picture(&mut frame, &p, background);
        overlay.draw(&mut picture, background);
        size = (picture.width, picture.height);
        match &mut sink {
            Sink::Gif(g) => g.add(&picture)?,
            Sink::Pngs(dir) => picture.write_png(&dir.join(frame_file_name(k)))?,
        }
        encoding += start.elapsed();
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Sink::Gif(g) = sink {
        let start = Instant::now();
        g.finish()?;
        encoding += start.elapsed();
    }
    if !args.quiet {
        eprintln!(
            "rendered {} frames of {} x {} in {:.2} s: {:.1} frames/s on {} (encoding, {:.2} s, not counted); wrote {}",
            args.frames,
            size.0,
            size.1,
            rendering.as_secs_f64(),
            args.frames as f64 / rendering.as_secs_f64().max(1e-9),
            session.device(),
            encoding.as_secs_f64(),
            args.output.display()
        );
    }
    Ok(())
}

enum Sink {
    Gif(GifSink),
    Pngs(std::path::PathBuf),
}

/// A looping GIF (repeat forever), encoded in memory and written to a
/// temporary file renamed into place when finished.
pub struct GifSink {
    path: std::path::PathBuf,
    bytes: SharedBytes,
    encoder: image::codecs::gif::GifEncoder<SharedBytes>,
    delay: image::Delay,
    background: Background,
}

/// A byte buffer the encoder writes and [`GifSink::finish`] takes back.
#[derive(Clone, Default)]
struct SharedBytes(std::rc::Rc<std::cell::RefCell<Vec<u8>>>);

impl std::io::Write for SharedBytes {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl GifSink {
    pub fn create(path: &Path, delay_ms: u32, background: Background) -> Result<Self> {
        use image::codecs::gif::{GifEncoder, Repeat};
        let bytes = SharedBytes::default();
        // Speed 10 of 30: NeuQuant's palette is fine for shaded surfaces.
        let mut encoder = GifEncoder::new_with_speed(bytes.clone(), 10);
        encoder.set_repeat(Repeat::Infinite)?;
        let delay = image::Delay::from_numer_denom_ms(delay_ms.max(10), 1);
        Ok(Self { path: path.to_path_buf(), bytes, encoder, delay, background })
    }

    pub fn add(&mut self, p: &Picture) -> Result<()> {
        let mut rgba = p.rgba.clone();
        if self.background == Background::None {
            // GIF transparency is one bit: pixels half covered or more count.
            rgba.chunks_exact_mut(4).for_each(|px| px[3] = if px[3] >= 128 { 255 } else { 0 });
        }
        let img = image::RgbaImage::from_raw(p.width, p.height, rgba).context("image buffer size mismatch")?;
        self.encoder
            .encode_frame(image::Frame::from_parts(img, 0, 0, self.delay))
            .with_context(|| self.path.display().to_string())
    }

    /// Ends the GIF (the encoder writes its trailer when dropped) and
    /// writes the file.
    pub fn finish(self) -> Result<()> {
        let Self { path, bytes, encoder, .. } = self;
        drop(encoder);
        let bytes = std::mem::take(&mut *bytes.0.borrow_mut());
        crate::io::png::atomic_write(&path, |w| {
            use std::io::Write;
            w.write_all(&bytes).context("cannot write")
        })
    }
}
