//! The command line: `render`, `info`, `bench` and `view`, sharing one set of
//! input options and one set of view options that map onto
//! [`InputOptions`] and [`RenderParams`]; `completions` and `man` describe
//! it to shells and to `man`.

use crate::figures::{FrameMode, Grid, NamedView};
use crate::frame::Background;
use crate::objects::LabelRef;
use crate::scene::InputOptions;
use crate::surface::{Placement, SurfaceMode, SurfaceOptions, DEFAULT_SMOOTH_MM};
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
    /// Render a turn around the volume: an animated GIF or numbered PNGs.
    Turntable(TurntableArgs),
    /// Render a list of volumes with one GPU device (resumable, shardable).
    Batch(BatchArgs),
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
    /// Label volume (.scn, .nii, .hdr/.img, .nrrd, .seg.nrrd, .nhdr, .mgz, .mgh, .mha, .mhd; .gz where the format allows; a DICOM SEG or RT structure set), or an intensity volume with --threshold (those, a DICOM series: its folder, one of its files, or a multi-frame file; or an RT dose grid, thresholds in Gy).
    pub input: PathBuf,
    /// Intensity scene of the same size, for --normals scene and --place scene.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Make labels from the input's intensities: label k for values in [Tk, Tk+1).
    #[arg(long, value_name = "T1[,T2,...]", value_parser = parse_thresholds, allow_hyphen_values = true)]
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
    #[arg(long, value_name = "MIB", default_value_t = crate::volume::DEFAULT_MAX_VOXEL_BYTES >> 20,
        value_parser = clap::value_parser!(u64).range(1..))]
    pub max_memory: u64,
    /// Surfaces: smooth (sub-voxel, from the filtered label map or the thresholded scan) or voxel (exact voxel faces).
    #[arg(long, default_value = "smooth", value_name = "smooth|voxel")]
    pub surface: SurfaceMode,
    /// Smoothing of label maps: the Gaussian's width in mm (at least 0.75 voxel along each axis).
    #[arg(long, value_name = "MM", default_value_t = DEFAULT_SMOOTH_MM, value_parser = parse_smooth)]
    pub smooth: f32,
    /// Where a label map's smooth surfaces lie: labels (its filtered masks) or scene (the --scene scan's iso-surfaces at the intensities found to separate the labels: for labels made by thresholding that scan).
    #[arg(long, default_value = "labels", value_name = "labels|scene", requires = "scene")]
    pub place: Placement,
    /// An RT dose grid whose isodose surfaces (--isodose) are added to the labels, placed by where both lie in the patient.
    #[arg(long, value_name = "FILE", requires = "isodose")]
    pub dose: Option<PathBuf>,
    /// Isodose levels of --dose in Gy, increasing: each a label of its own, named by its dose ("30 Gy").
    #[arg(long, value_name = "GY[,GY,...]", value_parser = parse_thresholds, requires = "dose")]
    pub isodose: Option<List<f64>>,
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
            tile_z: 1,
            surface: SurfaceOptions { mode: self.surface, smooth_mm: self.smooth, place: self.place },
            isodose: self
                .dose
                .clone()
                .zip(self.isodose.clone())
                .map(|(dose, levels)| crate::scene::Isodose { dose, levels: levels.0 }),
        }
    }
}

/// Options that say how to look at it.
#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Rotation about x, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = parse_angle)]
    pub tilt: f32,
    /// Rotation about y, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = parse_angle)]
    pub spin: f32,
    /// Look from this side of the patient (anterior, posterior, left, right, superior, inferior); --tilt and --spin turn on from there.
    #[arg(long, value_name = "SIDE")]
    pub view: Option<NamedView>,
    /// Image side in pixels, a square (default: the volume's diagonal in voxels).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384), conflicts_with_all = ["width", "height"])]
    pub size: Option<u32>,
    /// Image width in pixels (pixels are square; the shorter side fits the frame; alone: a square).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: Option<u32>,
    /// Image height in pixels (alone: a square).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: Option<u32>,
    /// What the shorter side fits: the whole volume, or the visible objects' bounding sphere with a 5 % margin.
    #[arg(long, default_value = "volume", value_name = "volume|objects")]
    pub frame: FrameMode,
    /// Magnification (1 = the frame fits).
    #[arg(long, default_value_t = 1.0, value_parser = parse_zoom)]
    pub zoom: f32,
    /// Ambient coefficient.
    #[arg(long, default_value_t = Shading::default().ka, value_parser = parse_shading_constant)]
    pub ka: f32,
    /// Diffuse coefficient.
    #[arg(long, default_value_t = Shading::default().kd, value_parser = parse_shading_constant)]
    pub kd: f32,
    /// Specular coefficient.
    #[arg(long, default_value_t = Shading::default().ks, value_parser = parse_shading_constant)]
    pub ks: f32,
    /// Specular exponent.
    #[arg(long, default_value_t = Shading::default().ns, value_parser = parse_shading_constant)]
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

/// Numbers the view is made of are parsed here, so that a NaN, an
/// infinity or a zero zoom is refused on the command line instead of
/// drawing a blank or silently different picture.
fn parse_finite(s: &str, what: &str, ok: impl Fn(f32) -> bool) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && ok(v) => Ok(v),
        _ => Err(format!("{s:?} is not {what}")),
    }
}

fn parse_angle(s: &str) -> Result<f32, String> {
    parse_finite(s, "an angle in degrees (a finite number)", |_| true)
}

fn parse_zoom(s: &str) -> Result<f32, String> {
    parse_finite(s, "a magnification from 0.001 to 1000 (1 = the frame fits)", |v| (1e-3..=1e3).contains(&v))
}

fn parse_shading_constant(s: &str) -> Result<f32, String> {
    parse_finite(s, "a shading constant from 0 to 1000", |v| (0.0..=1e3).contains(&v))
}

fn parse_crop(s: &str) -> Result<[[Option<i32>; 2]; 3], String> {
    crate::cuts::parse_crop(s).map_err(|e| e.to_string())
}

fn parse_clip(s: &str) -> Result<[f32; 4], String> {
    crate::cuts::parse_clip(s).map_err(|e| e.to_string())
}

impl ViewArgs {
    /// The view, with the named view's angles added to --tilt and --spin,
    /// and the cuts; `--frame objects` needs the scene:
    /// [`crate::figures::apply_frame`].
    pub fn params(&self) -> anyhow::Result<RenderParams> {
        let mut cuts = crate::cuts::Cuts { crop: self.crop.unwrap_or_default(), ..Default::default() };
        for &plane in &self.clip {
            cuts.add_clip(plane)?;
        }
        let (tilt, spin) = self.view.map_or((0.0, 0.0), |v| v.angles());
        let (width, height) = match (self.size, self.width, self.height) {
            (Some(s), _, _) => (Some(s), None),
            (None, Some(w), h) => (Some(w), h),
            (None, None, Some(h)) => (Some(h), None),
            (None, None, None) => (None, None),
        };
        Ok(RenderParams {
            tilt_deg: tilt + self.tilt,
            spin_deg: spin + self.spin,
            size: width,
            height,
            zoom: self.zoom,
            shading: Shading { ka: self.ka, kd: self.kd, ks: self.ks, ns: self.ns, depth: !self.no_depth },
            normalize: self.normalize,
            cuts,
            ..Default::default()
        })
    }
}

/// How the finished picture looks, apart from the view.
#[derive(Args, Debug, Clone)]
pub struct PictureArgs {
    /// Background: a colour RRGGBB (hex) under the image, or none (an RGBA PNG with the coverage as alpha).
    #[arg(long, default_value = "000000", value_name = "RRGGBB|none")]
    pub background: Background,
    /// Write the patient directions (A/P, L/R, S/I) at the image's edges.
    #[arg(long)]
    pub orientation_labels: bool,
    /// Draw a scale bar at the bottom-left corner: a round length in mm (1, 2 or 5 times a power of ten), at most a quarter of the width.
    #[arg(long)]
    pub scale_bar: bool,
    /// List the objects seen (their colours and names) at the top-left corner.
    #[arg(long)]
    pub legend: bool,
    /// Darken each object's outline: its silhouette, and where it meets another object.
    #[arg(long)]
    pub outlines: bool,
    /// Anti-aliasing: trace K x K rays a pixel and average them (1 to 4; the render takes K^2 times as long).
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub supersample: u32,
}

impl PictureArgs {
    pub fn marks(&self) -> crate::figures::Marks {
        crate::figures::Marks {
            orientation_labels: self.orientation_labels,
            scale_bar: self.scale_bar,
            legend: self.legend,
            outlines: self.outlines,
        }
    }
}

/// Several views in one picture.
#[derive(Args, Debug, Clone)]
pub struct MontageArgs {
    /// A montage of these views in one PNG, all at the same scale (--tilt and --spin turn each).
    #[arg(long, value_name = "SIDE,...", value_parser = parse_views, conflicts_with = "view")]
    pub views: Option<List<NamedView>>,
    /// The montage's grid, COLSxROWS (default: one row).
    #[arg(long, value_name = "COLSxROWS", requires = "views")]
    pub grid: Option<Grid>,
}

fn parse_views(s: &str) -> Result<List<NamedView>, String> {
    let views = s.split(',').filter(|v| !v.trim().is_empty()).map(str::parse).collect::<Result<Vec<_>, _>>()?;
    if views.is_empty() {
        return Err("no views given".into());
    }
    Ok(List(views))
}

impl PictureArgs {
    /// Whether `--supersample` fits the largest render, before anything is
    /// read, where the size is given (else the volume's diagonal sets it,
    /// and the view checks it).
    pub fn check_size(&self, params: &RenderParams) -> anyhow::Result<()> {
        match params.size {
            Some(width) => crate::figures::check_supersampled(width, params.height.unwrap_or(width), self.supersample),
            None => Ok(()),
        }
    }
}

impl MontageArgs {
    pub fn views(&self) -> Vec<NamedView> {
        self.views.clone().map(|l| l.0).unwrap_or_default()
    }
}

/// The picture options of `render` and `batch`.
pub fn picture_options(
    view: &ViewArgs,
    picture: &PictureArgs,
    montage: &MontageArgs,
) -> anyhow::Result<crate::figures::PictureOptions> {
    let views = montage.views();
    let mut params = view.params()?;
    picture.check_size(&params)?;
    if !views.is_empty() {
        // The named views bring their own angles; --tilt and --spin are offsets.
        params.tilt_deg = view.tilt;
        params.spin_deg = view.spin;
    }
    Ok(crate::figures::PictureOptions {
        params,
        frame: view.frame,
        background: picture.background,
        marks: picture.marks(),
        views,
        grid: montage.grid,
        supersample: picture.supersample,
    })
}

/// Which renderer draws: the GPU with a fallback to the CPU reference, the
/// CPU alone, or the GPU alone.
#[derive(Args, Debug, Clone, Copy)]
pub struct DeviceArgs {
    /// Use the CPU reference renderer.
    #[arg(long, conflicts_with = "gpu")]
    pub cpu: bool,
    /// Require the GPU (no fallback to the CPU renderer).
    #[arg(long)]
    pub gpu: bool,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub picture: PictureArgs,
    #[command(flatten)]
    pub montage: MontageArgs,
    /// Output PNG.
    #[arg(short, long, default_value = "render.png")]
    pub output: PathBuf,
    /// Also write a 16-bit PNG of the label under each pixel.
    #[arg(long, value_name = "IDS.png")]
    pub ids: Option<PathBuf>,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Print nothing on success (errors still go to stderr).
    #[arg(short, long, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Print the time of each stage on stderr.
    #[arg(short, long)]
    pub verbose: bool,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Volume file (.scn, .nii, .hdr/.img, .nrrd, .seg.nrrd, .nhdr, .mgz, .mgh, .mha, .mhd; .gz where the format allows), a DICOM series (its folder, one of its files, or a multi-frame file), a DICOM SEG, an RT structure set or an RT dose grid.
    pub input: PathBuf,
    /// Names from a colour table (as render's --colors), listed beside the labels.
    #[arg(long, value_name = "FILE")]
    pub colors: Option<PathBuf>,
    /// List the labels these thresholds make of an intensity volume (as render's --threshold): each one's values and voxels.
    #[arg(long, value_name = "T1[,T2,...]", value_parser = parse_thresholds, allow_hyphen_values = true)]
    pub threshold: Option<List<f64>>,
    /// The scan of a label map (the same size): list the intensity that separates each two labels that touch, by which render --place scene places their surfaces.
    #[arg(long, value_name = "FILE", conflicts_with = "threshold")]
    pub scene: Option<PathBuf>,
    /// Largest volume a reader accepts, in MiB of voxel data.
    #[arg(long, value_name = "MIB", default_value_t = crate::volume::DEFAULT_MAX_VOXEL_BYTES >> 20,
        value_parser = clap::value_parser!(u64).range(1..))]
    pub max_memory: u64,
    /// Print one JSON object on one line (for pipelines): the same facts, each label's box as first and last voxels.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Image side.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub size: u32,
    /// Frames to render (the spin turns 360/frames degrees a frame).
    #[arg(long, default_value_t = 36, value_parser = clap::value_parser!(u32).range(1..=3600))]
    pub frames: u32,
    /// Frames for the CPU renderer (it is slower).
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u32).range(1..=3600))]
    pub cpu_frames: u32,
    /// Upsample the volume by this factor on every axis first.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub upsample: u32,
    /// Then stack this many copies along z (a whole-body-sized volume from the shipped head: --upsample 2 --tile-z 4 is 512 x 512 x 864 from the cranium).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub tile_z: u32,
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
    #[arg(long, value_name = "SIDE", value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub also_size: Option<u32>,
    /// Also time frames of the render shader read from this folder (its files as in shaders/render/), in turn with the built-in shader's, and say whether their images match: a shader change measured side by side.
    #[arg(long, value_name = "DIR")]
    pub against_shader: Option<std::path::PathBuf>,
    /// Print one JSON object on one line.
    #[arg(long)]
    pub json: bool,
}

/// The axis a turntable turns about.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum TurnAxis {
    /// The spin (about the image's vertical axis at tilt 0).
    #[default]
    Spin,
    /// The tilt.
    Tilt,
}

#[derive(Args, Debug)]
pub struct TurntableArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub picture: PictureArgs,
    /// Frames in one turn: frame k adds k * 360 / N degrees.
    #[arg(long, default_value_t = 36, value_parser = clap::value_parser!(u32).range(1..=3600))]
    pub frames: u32,
    /// What turns.
    #[arg(long, value_enum, default_value_t = TurnAxis::Spin)]
    pub axis: TurnAxis,
    /// Time a frame stays on screen in the GIF, in milliseconds (GIFs count in 10 ms steps).
    #[arg(long, default_value_t = 80, value_name = "MS")]
    pub delay: u32,
    /// Output: OUT.gif (looping), or a directory of numbered PNGs (frame_0000.png, ...): a name without an extension, or a folder that exists.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Print nothing on success (errors still go to stderr).
    #[arg(short, long)]
    pub quiet: bool,
}

/// Which lines of a batch list this run takes: every N-th, from K.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 0-based: 0..N-1, as Slurm's `--array=0-(N-1)` numbers tasks.
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("{s:?} is not a shard: K/N with 0 <= K < N (K counts from 0)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) =
            (k.trim().parse::<usize>().map_err(|_| bad())?, n.trim().parse::<usize>().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

#[derive(Args, Debug)]
#[command(mut_arg("input", |a| a.value_name("LIST").help("Text file: one input volume per line, optionally followed by an output name (a tab or spaces between) and, after a second tab, its scan (for --place scene and --normals scene; INPUT<TAB><TAB>SCAN keeps the default name); `-` reads standard input. Blank lines and lines starting with # are skipped.")))]
// Each line names its own scan; one --scene for all is refused with a note,
// and --place scene needs the lines' scans instead.
#[command(mut_arg("scene", |a| a.hide(true)), mut_arg("place", |a| a.requires(clap::builder::Resettable::Reset)))]
pub struct BatchArgs {
    /// The list, and the input options every volume of it is read with.
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub picture: PictureArgs,
    #[command(flatten)]
    pub montage: MontageArgs,
    /// Where the PNGs go (made if missing): the output name of the line, or the input's name with .png.
    #[arg(long, value_name = "DIR")]
    pub out_dir: PathBuf,
    /// Take every N-th volume of the list starting at the K-th, K counting from 0 (e.g. --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT with --array=0-(N-1)).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Render again volumes whose output exists (by default they are skipped, so a rerun resumes).
    #[arg(long)]
    pub force: bool,
    /// Append one JSON line per volume to this file: input, scene, outputs, status, seconds, error, labels (their voxels and mL), warnings.
    #[arg(long, value_name = "FILE.jsonl")]
    pub report: Option<PathBuf>,
    /// Write an HTML page of the pictures when done, to look down for quality control: each volume's picture with its input, each failure with its error.
    #[arg(long, value_name = "FILE.html")]
    pub index: Option<PathBuf>,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Print only failures, warnings and the summary (no line per volume, no bar).
    #[arg(short, long)]
    pub quiet: bool,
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
    #[arg(long, value_name = "MS", default_value_t = DEFAULT_FRAME_BUDGET_MS, value_parser = parse_budget)]
    pub frame_budget_ms: f64,
}

fn parse_budget(s: &str) -> Result<f64, String> {
    parse_finite(s, "a time in milliseconds from 1 to 10000", |v| (1.0..=1e4).contains(&v)).map(f64::from)
}

/// The viewer's default `--frame-budget-ms`.
pub const DEFAULT_FRAME_BUDGET_MS: f64 = 33.0;

/// A switch.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnOff {
    On,
    Off,
}

/// The `surfcast render ...` command line that reproduces a view, with
/// `marks` over it and `supersample` rays a pixel along each side.
pub fn render_command_line(
    opts: &InputOptions,
    params: &RenderParams,
    (marks, supersample): (&crate::figures::Marks, u32),
    hidden: &[u16],
    output: &str,
) -> String {
    let q = |p: &std::path::Path| shell_quote(&p.display().to_string());
    let mut s = format!("surfcast render {}", q(&opts.input));
    if let Some(scene) = &opts.scene {
        s += &format!(" --scene {}", q(scene));
    }
    if let Some(t) = &opts.threshold {
        s += &format!(" --threshold {}", t.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(","));
    }
    if let Some(iso) = &opts.isodose {
        let levels: Vec<String> = iso.levels.iter().map(|v| v.to_string()).collect();
        s += &format!(" --dose {} --isodose {}", q(&iso.dose), levels.join(","));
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
    if opts.surface.place != Placement::Labels {
        s += &format!(" --place {}", opts.surface.place);
    }
    let d = RenderParams::default();
    let sh = &params.shading;
    s += &format!(" --tilt {} --spin {}", params.tilt_deg, params.spin_deg);
    match (params.size, params.height) {
        (Some(w), Some(h)) if w != h => s += &format!(" --width {w} --height {h}"),
        (Some(size), _) => s += &format!(" --size {size}"),
        (None, Some(h)) => s += &format!(" --height {h}"),
        (None, None) => {}
    }
    if params.centre.is_some() || params.fit_mm.is_some() {
        s += " --frame objects";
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
    for (on, flag) in [
        (marks.outlines, " --outlines"),
        (marks.orientation_labels, " --orientation-labels"),
        (marks.scale_bar, " --scale-bar"),
        (marks.legend, " --legend"),
    ] {
        if on {
            s += flag;
        }
    }
    if supersample > 1 {
        s += &format!(" --supersample {supersample}");
    }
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

/// `s` as a shell reads it back: quoted where it holds more than letters,
/// digits and `-_./=,:+`.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}
