//! The command line: `render`, `info`, `bench` and `view`, sharing one set of
//! input options and one set of view options that map onto
//! [`InputOptions`] and [`RenderParams`]; `completions` and `man` describe
//! it to shells and to `man`.

use crate::objects::LabelRef;
use crate::scene::InputOptions;
use crate::surface::{SurfaceMode, SurfaceOptions, DEFAULT_SMOOTH_MM};
use crate::view::{RenderParams, Shading};
use crate::volume::ReadLimits;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "surfcast", version, about = "Fast surface rendering of labelled 3D volumes")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a view to PNG.
    Render(RenderArgs),
    /// Print dimensions, voxel size, type, value range and labels.
    Info(InfoArgs),
    /// Measure load, normals, upload and frame times.
    Bench(BenchArgs),
    /// Open the interactive viewer.
    View(ViewerArgs),
    /// Print a shell completion script on stdout.
    Completions(CompletionsArgs),
    /// Print the man page (roff) on stdout: surfcast's, or a subcommand's.
    Man(ManArgs),
}

/// `surfcast completions SHELL`.
#[derive(Args, Debug)]
#[command(
    after_help = "Install, e.g.:\n  surfcast completions bash > ~/.local/share/bash-completion/completions/surfcast\n  \
surfcast completions zsh > ~/.zfunc/_surfcast\n  \
surfcast completions fish > ~/.config/fish/completions/surfcast.fish"
)]
pub struct CompletionsArgs {
    /// The shell.
    pub shell: ShellName,
}

/// The shells `completions` writes for.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShellName {
    Bash,
    Zsh,
    Fish,
    Elvish,
    Powershell,
}

/// `surfcast man [SUBCOMMAND]`.
#[derive(Args, Debug)]
#[command(after_help = "Install, e.g.:\n  surfcast man > ~/.local/share/man/man1/surfcast.1\n  \
surfcast man render > ~/.local/share/man/man1/surfcast-render.1")]
pub struct ManArgs {
    /// A subcommand (render, info, bench, view, ...): its own page, surfcast-SUBCOMMAND(1).
    pub subcommand: Option<String>,
}

/// Options that say what to load.
#[derive(Args, Debug, Clone)]
pub struct InputArgs {
    /// Label volume (.scn, .nii, .nrrd, .seg.nrrd, .nhdr, .mgz, .mgh, .mha, .mhd; .gz where the format allows), or an intensity volume with --threshold.
    pub input: PathBuf,
    /// Intensity scene of the same size, for --normals scene.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Make labels from the input's intensities: label k for values in [Tk, Tk+1).
    #[arg(long, value_name = "T1[,T2,...]", value_parser = parse_thresholds, allow_negative_numbers = true)]
    pub threshold: Option<List<f64>>,
    /// Normal estimation: object (distance transform) or scene (intensity gradient).
    #[arg(long, default_value = "object", value_name = "object|scene")]
    pub normals: crate::normals::NormalMethod,
    /// Hide these labels (numbers or names).
    #[arg(long, value_name = "L,...", value_parser = parse_labels)]
    pub hide: Option<List<LabelRef>>,
    /// Show only these labels (numbers or names).
    #[arg(long, value_name = "L,...", value_parser = parse_labels)]
    pub show: Option<List<LabelRef>>,
    /// Names and colours: ITK-SNAP label description, or MRIcron .lut (names from the .txt beside it).
    #[arg(long, value_name = "FILE")]
    pub colors: Option<PathBuf>,
    /// Colour of one label (number or name), as L=RRGGBB (hex); may be repeated.
    #[arg(long = "color", value_name = "L=RRGGBB", value_parser = parse_color)]
    pub color: Vec<(LabelRef, [u8; 3])>,
    /// Opacity of one label (number or name) from 0 to 1, as L=A; may be repeated.
    #[arg(long = "opacity", value_name = "L=A", value_parser = parse_opacity)]
    pub opacity: Vec<(LabelRef, f32)>,
    /// Treat voxels as unit cubes, as the original report does.
    #[arg(long)]
    pub ignore_spacing: bool,
    /// Largest volume a reader accepts, in MiB of voxel data.
    #[arg(long, value_name = "MIB", default_value_t = crate::volume::DEFAULT_MAX_VOXEL_BYTES >> 20)]
    pub max_memory: u64,
    /// Surfaces: smooth (sub-voxel, from the filtered label map or the thresholded scan) or voxel (exact voxel faces).
    #[arg(long, default_value = "smooth", value_name = "smooth|voxel")]
    pub surface: SurfaceMode,
    /// Smoothing of label maps: the Gaussian's width in mm (at least 0.75 voxel along each axis).
    #[arg(long, value_name = "MM", default_value_t = DEFAULT_SMOOTH_MM, value_parser = parse_smooth)]
    pub smooth: f32,
}

fn parse_smooth(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && (0.0..=50.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?} is not a width in mm between 0 and 50")),
    }
}

/// A comma-separated list given as one argument (`--hide 1,2`).
#[derive(Clone, Debug, PartialEq)]
pub struct List<T>(pub Vec<T>);

fn parse_thresholds(s: &str) -> Result<List<f64>, String> {
    crate::labels::parse_thresholds(s).map(List).map_err(|e| e.to_string())
}

fn parse_color(s: &str) -> Result<(LabelRef, [u8; 3]), String> {
    crate::objects::parse_color_assignment(s).map_err(|e| e.to_string())
}

fn parse_opacity(s: &str) -> Result<(LabelRef, f32), String> {
    crate::objects::parse_opacity_assignment(s).map_err(|e| e.to_string())
}

fn parse_labels(s: &str) -> Result<List<LabelRef>, String> {
    crate::objects::parse_label_list(s).map(List).map_err(|e| e.to_string())
}

impl InputArgs {
    pub fn options(&self) -> InputOptions {
        InputOptions {
            input: self.input.clone(),
            scene: self.scene.clone(),
            threshold: self.threshold.clone().map(|l| l.0),
            normals: self.normals,
            hide: self.hide.clone().map(|l| l.0).unwrap_or_default(),
            show: self.show.clone().map(|l| l.0).unwrap_or_default(),
            colors: self.colors.clone(),
            color: self.color.clone(),
            opacity: self.opacity.clone(),
            ignore_spacing: self.ignore_spacing,
            limits: ReadLimits { max_voxel_bytes: self.max_memory.saturating_mul(1 << 20) },
            upsample: 1,
            surface: SurfaceOptions { mode: self.surface, smooth_mm: self.smooth },
        }
    }
}

/// Options that say how to look at it.
#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Rotation about x, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub tilt: f32,
    /// Rotation about y, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub spin: f32,
    /// Image side in pixels (default: the volume's diagonal in voxels).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub size: Option<u32>,
    /// Magnification (1 = the whole volume fits).
    #[arg(long, default_value_t = 1.0)]
    pub zoom: f32,
    /// Ambient coefficient.
    #[arg(long, default_value_t = Shading::default().ka)]
    pub ka: f32,
    /// Diffuse coefficient.
    #[arg(long, default_value_t = Shading::default().kd)]
    pub kd: f32,
    /// Specular coefficient.
    #[arg(long, default_value_t = Shading::default().ks)]
    pub ks: f32,
    /// Specular exponent.
    #[arg(long, default_value_t = Shading::default().ns)]
    pub ns: f32,
    /// Turn depth shading off.
    #[arg(long)]
    pub no_depth: bool,
    /// Stretch the image to the full 0..255 range.
    #[arg(long)]
    pub normalize: bool,
    /// Keep the voxels X0 <= x < X1 (and so on), in the LPS voxel order `info` reports; any bound may be left out (`:,:,54:`). Cut faces are capped.
    #[arg(long, value_name = "X0:X1,Y0:Y1,Z0:Z1", value_parser = parse_crop, allow_hyphen_values = true)]
    pub crop: Option<[[Option<i32>; 2]; 3]>,
    /// Keep the points p with n . p <= D (p in mm on the LPS axes from the volume's centre); up to 6. Cut faces are capped.
    #[arg(long, value_name = "NX,NY,NZ,D", value_parser = parse_clip, allow_hyphen_values = true)]
    pub clip: Vec<[f32; 4]>,
}

fn parse_crop(s: &str) -> Result<[[Option<i32>; 2]; 3], String> {
    crate::cuts::parse_crop(s).map_err(|e| e.to_string())
}

fn parse_clip(s: &str) -> Result<[f32; 4], String> {
    crate::cuts::parse_clip(s).map_err(|e| e.to_string())
}

impl ViewArgs {
    pub fn params(&self) -> anyhow::Result<RenderParams> {
        let mut cuts = crate::cuts::Cuts { crop: self.crop.unwrap_or_default(), ..Default::default() };
        for &plane in &self.clip {
            cuts.add_clip(plane)?;
        }
        Ok(RenderParams {
            tilt_deg: self.tilt,
            spin_deg: self.spin,
            size: self.size,
            zoom: self.zoom,
            shading: Shading { ka: self.ka, kd: self.kd, ks: self.ks, ns: self.ns, depth: !self.no_depth },
            normalize: self.normalize,
            cuts,
        })
    }
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Output PNG.
    #[arg(short, long, default_value = "render.png")]
    pub output: PathBuf,
    /// Also write a 16-bit PNG of the label under each pixel.
    #[arg(long, value_name = "IDS.png")]
    pub ids: Option<PathBuf>,
    /// Use the CPU reference renderer.
    #[arg(long, conflicts_with = "gpu")]
    pub cpu: bool,
    /// Require the GPU (no fallback to the CPU renderer).
    #[arg(long)]
    pub gpu: bool,
    /// Print nothing on success (errors still go to stderr).
    #[arg(short, long, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Print the time of each stage on stderr.
    #[arg(short, long)]
    pub verbose: bool,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Volume file.
    pub input: PathBuf,
    /// Largest volume a reader accepts, in MiB of voxel data.
    #[arg(long, value_name = "MIB", default_value_t = crate::volume::DEFAULT_MAX_VOXEL_BYTES >> 20)]
    pub max_memory: u64,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Image side.
    #[arg(long, default_value_t = 512)]
    pub size: u32,
    /// Frames to render (the spin turns 360/frames degrees a frame).
    #[arg(long, default_value_t = 36)]
    pub frames: u32,
    /// Frames for the CPU renderer (it is slower).
    #[arg(long, default_value_t = 6)]
    pub cpu_frames: u32,
    /// Upsample the volume by this factor on every axis first.
    #[arg(long, default_value_t = 1)]
    pub upsample: usize,
    /// Also time the plain traversal, without empty-space skipping.
    #[arg(long)]
    pub no_skip_too: bool,
    /// Also time frames with these opacities (L=A, repeatable), frame by frame beside the opaque ones.
    #[arg(long, value_name = "L=A", value_parser = parse_opacity)]
    pub translucent: Vec<(LabelRef, f32)>,
    /// Also time frames with this crop (as render's --crop), frame by frame beside the uncut ones.
    #[arg(long = "with-crop", value_name = "X0:X1,Y0:Y1,Z0:Z1", value_parser = parse_crop, allow_hyphen_values = true)]
    pub with_crop: Option<[[Option<i32>; 2]; 3]>,
    /// Also time frames of this side (e.g. 1024), frame by frame beside the --size ones, with the same views.
    #[arg(long, value_name = "SIDE")]
    pub also_size: Option<u32>,
    /// Print one JSON object on one line.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct ViewerArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Spin through N frames, print the median and 95th percentile frame times (at full resolution, then with the level of detail), and close.
    #[arg(long, default_value_t = 0)]
    pub frames: u32,
    /// While the view turns, render at a half or a quarter side when the last full frame took longer than --frame-budget-ms.
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub lod: OnOff,
    /// The time a frame may take while the view turns, for the level of detail.
    #[arg(long, value_name = "MS", default_value_t = DEFAULT_FRAME_BUDGET_MS)]
    pub frame_budget_ms: f64,
}

/// The viewer's default `--frame-budget-ms`.
pub const DEFAULT_FRAME_BUDGET_MS: f64 = 33.0;

/// A switch.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnOff {
    On,
    Off,
}

/// The `surfcast render ...` command line that reproduces a view.
pub fn render_command_line(opts: &InputOptions, params: &RenderParams, hidden: &[u16], output: &str) -> String {
    let q = |p: &std::path::Path| shell_quote(&p.display().to_string());
    let mut s = format!("surfcast render {}", q(&opts.input));
    if let Some(scene) = &opts.scene {
        s += &format!(" --scene {}", q(scene));
    }
    if let Some(t) = &opts.threshold {
        s += &format!(" --threshold {}", t.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(","));
    }
    if opts.normals != crate::normals::NormalMethod::Object {
        s += &format!(" --normals {}", opts.normals);
    }
    if let Some(c) = &opts.colors {
        s += &format!(" --colors {}", q(c));
    }
    for (l, c) in &opts.color {
        s += &format!(" --color {}", shell_quote(&format!("{l}={:02x}{:02x}{:02x}", c[0], c[1], c[2])));
    }
    for (l, a) in &opts.opacity {
        s += &format!(" --opacity {}={a}", shell_quote(&l.to_string()));
    }
    if !hidden.is_empty() {
        s += &format!(" --hide {}", hidden.iter().map(|l| l.to_string()).collect::<Vec<_>>().join(","));
    }
    if opts.ignore_spacing {
        s += " --ignore-spacing";
    }
    if opts.surface.mode != SurfaceMode::Smooth {
        s += &format!(" --surface {}", opts.surface.mode);
    } else if opts.surface.smooth_mm != DEFAULT_SMOOTH_MM {
        s += &format!(" --smooth {}", opts.surface.smooth_mm);
    }
    let d = RenderParams::default();
    let sh = &params.shading;
    s += &format!(" --tilt {} --spin {}", params.tilt_deg, params.spin_deg);
    if let Some(size) = params.size {
        s += &format!(" --size {size}");
    }
    if params.zoom != d.zoom {
        s += &format!(" --zoom {}", params.zoom);
    }
    for (name, v, dv) in [
        ("ka", sh.ka, d.shading.ka),
        ("kd", sh.kd, d.shading.kd),
        ("ks", sh.ks, d.shading.ks),
        ("ns", sh.ns, d.shading.ns),
    ] {
        if v != dv {
            s += &format!(" --{name} {}", v);
        }
    }
    if !sh.depth {
        s += " --no-depth";
    }
    if params.normalize {
        s += " --normalize";
    }
    s += &cuts_arguments(&params.cuts);
    s + &format!(" -o {}", shell_quote(output))
}

/// `--crop` and `--clip` for `cuts` (nothing when nothing is cut).
fn cuts_arguments(cuts: &crate::cuts::Cuts) -> String {
    let mut s = String::new();
    if cuts.crop.iter().flatten().any(|b| b.is_some()) {
        let bound = |b: Option<i32>| b.map(|v| v.to_string()).unwrap_or_default();
        let axes: Vec<String> = cuts.crop.iter().map(|[lo, hi]| format!("{}:{}", bound(*lo), bound(*hi))).collect();
        s += &format!(" --crop {}", axes.join(","));
    }
    for [nx, ny, nz, d] in cuts.clips.iter().flatten() {
        s += &format!(" --clip {nx},{ny},{nz},{d}");
    }
    s
}

fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}
