//! Pictures for papers and for quality control: named views, framing on the
//! visible objects, outlines, orientation letters, a scale bar and a
//! legend, montages of several views, and the rendering session that
//! `render`, `turntable` and `batch` share (one GPU device for many frames
//! and many volumes).

#[cfg(feature = "gpu")]
pub mod batch;
pub mod batch_list;
#[cfg(feature = "gpu")]
pub mod contact_sheet;
#[cfg(feature = "gpu")]
pub mod session;
pub mod text;
#[cfg(feature = "gpu")]
pub mod turntable;

use crate::frame::{Background, Frame};
use crate::scene::Scene;
use crate::view::{view_rotation, RenderParams, ViewGeometry};
use anyhow::{bail, Result};
use glam::{DVec3, Vec3};

/// What the image fits: the whole volume (its box diagonal spans the
/// shorter side) or the visible objects.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FrameMode {
    #[default]
    Volume,
    /// The visible objects' bounding sphere with a 5 % margin.
    Objects,
}

impl std::str::FromStr for FrameMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        // Any case, as the named views take it.
        match s.trim().to_ascii_lowercase().as_str() {
            "volume" => Ok(Self::Volume),
            "objects" => Ok(Self::Objects),
            _ => Err(format!("{s:?} is not a frame: volume or objects")),
        }
    }
}

/// The margin of `--frame objects`: the sphere's radius grows by 5 %.
pub const FIT_MARGIN: f32 = 1.05;

/// The side the viewer looks from, for an LPS+ volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NamedView {
    Anterior,
    Posterior,
    Left,
    Right,
    Superior,
    Inferior,
}

impl NamedView {
    pub const ALL: [NamedView; 6] = [
        NamedView::Anterior,
        NamedView::Posterior,
        NamedView::Left,
        NamedView::Right,
        NamedView::Superior,
        NamedView::Inferior,
    ];

    /// `(tilt, spin)` in degrees. From `view_rotation`, the viewing
    /// direction is `(-sin s, cos s sin t, cos s cos t)` in LPS+, image right
    /// `(cos s, sin s sin t, sin s cos t)` and image down `(0, cos t, -sin t)`:
    /// the four side views have the head up, the superior and inferior views
    /// the face up.
    pub fn angles(self) -> (f32, f32) {
        match self {
            NamedView::Anterior => (90.0, 0.0),
            NamedView::Posterior => (90.0, 180.0),
            NamedView::Left => (90.0, 90.0),
            NamedView::Right => (90.0, -90.0),
            NamedView::Superior => (0.0, 180.0),
            NamedView::Inferior => (0.0, 0.0),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            NamedView::Anterior => "anterior",
            NamedView::Posterior => "posterior",
            NamedView::Left => "left",
            NamedView::Right => "right",
            NamedView::Superior => "superior",
            NamedView::Inferior => "inferior",
        }
    }

    /// The view with `params`' tilt and spin added as offsets.
    pub fn apply(self, params: &RenderParams) -> RenderParams {
        let (t, s) = self.angles();
        RenderParams { tilt_deg: t + params.tilt_deg, spin_deg: s + params.spin_deg, ..*params }
    }
}

impl std::str::FromStr for NamedView {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let lower = s.trim().to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|v| v.name() == lower)
            .ok_or_else(|| format!("{s:?} is not a view: anterior, posterior, left, right, superior or inferior"))
    }
}

impl std::fmt::Display for NamedView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A montage grid, `COLSxROWS`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    pub cols: u32,
    pub rows: u32,
}

impl std::str::FromStr for Grid {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("{s:?} is not a grid: COLSxROWS, e.g. 2x2");
        let (c, r) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        let (cols, rows) = (c.trim().parse::<u32>().map_err(|_| bad())?, r.trim().parse::<u32>().map_err(|_| bad())?);
        if cols == 0 || rows == 0 || cols > 64 || rows > 64 {
            return Err(bad());
        }
        Ok(Grid { cols, rows })
    }
}

/// A sphere in the scene's mm space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub centre: DVec3,
    pub radius: f64,
}

/// A close approximation of the smallest sphere enclosing `points`:
/// Ritter's sphere, then Larsson's refinement (shrink a little, grow back
/// over the points, keep the smallest), then the radius that encloses every
/// point exactly from the final centre. Typically within 1 to 2 % of the
/// optimum.
pub fn enclosing_sphere(points: &[DVec3]) -> Option<Sphere> {
    let first = *points.first()?;
    let farthest = |from: DVec3| {
        points.iter().copied().max_by(|a, b| a.distance_squared(from).total_cmp(&b.distance_squared(from))).unwrap()
    };
    let a = farthest(first);
    let b = farthest(a);
    let grow = |mut s: Sphere, order: &mut dyn Iterator<Item = usize>| {
        for i in order {
            let p = points[i];
            let d = p.distance(s.centre);
            if d > s.radius {
                let r = 0.5 * (s.radius + d);
                s.centre += (p - s.centre) * ((d - r) / d);
                s.radius = r;
            }
        }
        s
    };
    let n = points.len();
    let mut best = grow(Sphere { centre: 0.5 * (a + b), radius: 0.5 * a.distance(b) }, &mut (0..n));
    // Larsson's iterations, visiting the points in a different order each
    // time (a fixed stride, so the result does not depend on a random seed).
    let mut s = best;
    for k in 0..24usize {
        let shrink = if k < 12 { 0.95 } else { 0.995 };
        s.radius *= shrink;
        let stride = [1usize, 7919, 104_729, 15_485_863][k % 4] % n.max(1);
        let stride = if stride == 0 || gcd(stride, n) != 1 { 1 } else { stride };
        let start = (k * 2_654_435_761) % n;
        s = grow(s, &mut (0..n).map(|i| (start + i * stride) % n));
        if s.radius < best.radius {
            best = s;
        } else {
            s = best;
        }
    }
    let radius = points.iter().map(|p| p.distance(best.centre)).fold(0.0, f64::max);
    Some(Sphere { centre: best.centre, radius })
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// The smallest sphere (approximately, see [`enclosing_sphere`]) around
/// the scene's visible voxels, in mm. Only the first and the last visible
/// voxel of each line along x, y or z can be extreme, so the points are the
/// centres of their outer faces along that line: for a voxelised ball the
/// sphere is the ball's, where the cubes' corners would add half a voxel.
pub fn visible_sphere(scene: &Scene) -> Option<Sphere> {
    let (lo, hi) = scene.occupancy.visible_box?;
    let lv = &scene.labels;
    let d = lv.dims;
    let drawn = scene.objects.visibility();
    let is_drawn = |l: u16| drawn.get(l as usize).copied().unwrap_or(false);
    let lo = lo.map(|v| v.max(0) as usize);
    let hi = [(hi[0] as usize).min(d.nx), (hi[1] as usize).min(d.ny), (hi[2] as usize).min(d.nz)];
    if (0..3).any(|a| lo[a] >= hi[a]) {
        return None;
    }
    let n = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    // Per line along y (indexed by x, z) and along z (by x, y): the first
    // and last visible voxel.
    let mut y_ext = vec![(usize::MAX, 0usize); n[0] * n[2]];
    let mut z_ext = vec![(usize::MAX, 0usize); n[0] * n[1]];
    let s = DVec3::from(scene.spacing.map(|v| v as f64));
    let mut points = Vec::new();
    let face = |x: f64, y: f64, z: f64| DVec3::new(x, y, z) * s;
    for z in lo[2]..hi[2] {
        for y in lo[1]..hi[1] {
            let row = d.index(0, y, z);
            let mut first = None;
            let mut last = 0;
            for x in lo[0]..hi[0] {
                if is_drawn(lv.label(row + x)) {
                    first.get_or_insert(x);
                    last = x;
                    let ye = &mut y_ext[(z - lo[2]) * n[0] + x - lo[0]];
                    *ye = (ye.0.min(y), ye.1.max(y));
                    let ze = &mut z_ext[(y - lo[1]) * n[0] + x - lo[0]];
                    *ze = (ze.0.min(z), ze.1.max(z));
                }
            }
            if let Some(first) = first {
                let (cy, cz) = (y as f64 + 0.5, z as f64 + 0.5);
                points.push(face(first as f64, cy, cz));
                points.push(face(last as f64 + 1.0, cy, cz));
            }
        }
    }
    for (i, &(a, b)) in y_ext.iter().enumerate().filter(|(_, e)| e.0 != usize::MAX) {
        let (x, z) = ((i % n[0] + lo[0]) as f64 + 0.5, (i / n[0] + lo[2]) as f64 + 0.5);
        points.push(face(x, a as f64, z));
        points.push(face(x, b as f64 + 1.0, z));
    }
    for (i, &(a, b)) in z_ext.iter().enumerate().filter(|(_, e)| e.0 != usize::MAX) {
        let (x, y) = ((i % n[0] + lo[0]) as f64 + 0.5, (i / n[0] + lo[1]) as f64 + 0.5);
        points.push(face(x, y, a as f64));
        points.push(face(x, y, b as f64 + 1.0));
    }
    enclosing_sphere(&points)
}

/// Sets the view's centre and scale for `mode`: the volume (the default
/// geometry) or the visible objects' sphere with the 5 % margin. With
/// nothing visible, objects frames the volume.
pub fn apply_frame(scene: &Scene, params: &mut RenderParams, mode: FrameMode) {
    params.centre = None;
    params.fit_mm = None;
    if mode == FrameMode::Objects {
        if let Some(sphere) = visible_sphere(scene) {
            let s = DVec3::from(scene.spacing.map(|v| v as f64));
            params.centre = Some((sphere.centre / s).as_vec3().to_array());
            params.fit_mm = Some(sphere.radius as f32 * FIT_MARGIN);
        }
    }
}

/// Letters of the patient directions an image direction points to, in
/// LPS+ (x to the left, y posterior, z superior): the largest component
/// first, and any other more than 22.5 degrees off the image axis.
pub fn direction_letters(v: Vec3) -> String {
    let letters = [('R', 'L'), ('A', 'P'), ('I', 'S')];
    let mut parts: Vec<(f32, char)> = (0..3)
        .filter(|&a| v[a].abs() > 0.383)
        .map(|a| (v[a].abs(), if v[a] > 0.0 { letters[a].1 } else { letters[a].0 }))
        .collect();
    parts.sort_by(|a, b| b.0.total_cmp(&a.0));
    parts.into_iter().map(|(_, c)| c).collect()
}

/// The orientation letters at the image's edges: top, bottom, left, right.
pub fn edge_letters(params: &RenderParams) -> [String; 4] {
    let r = view_rotation(params.tilt_deg, params.spin_deg);
    let (right, down) = (r * Vec3::X, r * Vec3::Y);
    [direction_letters(-down), direction_letters(down), direction_letters(-right), direction_letters(right)]
}

/// A finished picture: RGBA rows, either opaque or (background `none`)
/// with the coverage as alpha.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Picture {
    /// A frame on its background, with orientation letters if asked.
    pub fn of_frame(frame: &Frame, background: Background, letters: Option<&[String; 4]>) -> Self {
        let mut p = Picture { width: frame.width, height: frame.height, rgba: frame.on_background(background) };
        if let Some(l) = letters {
            text::draw_edge_letters(&mut p, l, background);
        }
        p
    }

    /// Tiles of the same size in a grid of `cols` columns, row by row;
    /// empty cells are the background.
    pub fn montage(tiles: &[Picture], cols: u32, rows: u32, background: Background) -> Result<Picture> {
        let Some(first) = tiles.first() else { bail!("a montage needs at least one view") };
        if tiles.len() > (cols * rows) as usize {
            bail!("{} views do not fit a grid of {cols} x {rows}", tiles.len());
        }
        let (tw, th) = (first.width as usize, first.height as usize);
        let (w, h) = (tw * cols as usize, th * rows as usize);
        let fill = match background {
            Background::Color(c) => [c[0], c[1], c[2], 255],
            Background::None => [0; 4],
        };
        let mut rgba: Vec<u8> = fill.iter().copied().cycle().take(w * h * 4).collect();
        for (i, t) in tiles.iter().enumerate() {
            assert_eq!((t.width as usize, t.height as usize), (tw, th), "montage tiles differ in size");
            place_tile(&mut rgba, w, &t.rgba, [tw, th, 4], i, cols as usize);
        }
        Ok(Picture { width: w as u32, height: h as u32, rgba })
    }

    /// Writes the PNG (atomically: a temporary file renamed into place).
    pub fn write_png(&self, path: &std::path::Path) -> Result<()> {
        crate::io::png::write_rgba(path, self.width, self.height, &self.rgba)
    }
}

/// Copies tile `i` of a grid, `cols` tiles a row, into the grid's image
/// `w` pixels wide: the tile is `[width, height, values a pixel]`.
fn place_tile<T: Copy>(grid: &mut [T], w: usize, tile: &[T], [tw, th, n]: [usize; 3], i: usize, cols: usize) {
    let (cx, cy) = (i % cols, i / cols);
    for y in 0..th {
        let dst = ((cy * th + y) * w + cx * tw) * n;
        grid[dst..dst + tw * n].copy_from_slice(&tile[y * tw * n..(y + 1) * tw * n]);
    }
}

/// The frames of a montage's views (all of one size) in the picture's
/// grid: what `--ids` writes for a montage, pixel for pixel under the
/// picture, 0 (and no coverage) in empty cells.
#[cfg(feature = "gpu")]
fn montage_frame(frames: &[Frame], cols: u32, rows: u32) -> Frame {
    let (tw, th) = (frames[0].width as usize, frames[0].height as usize);
    let mut grid = Frame::new(tw as u32 * cols, th as u32 * rows);
    let w = grid.width as usize;
    for (i, f) in frames.iter().enumerate() {
        place_tile(&mut grid.rgba, w, &f.rgba, [tw, th, 4], i, cols as usize);
        place_tile(&mut grid.ids, w, &f.ids, [tw, th, 1], i, cols as usize);
    }
    grid
}

/// How `render` and `batch` draw pictures of a loaded scene.
#[derive(Clone, Debug)]
pub struct PictureOptions {
    /// Tilt, spin, size, shading; the named view (if any) already applied.
    pub params: RenderParams,
    pub frame: FrameMode,
    pub background: Background,
    /// What is written over the picture.
    pub marks: Marks,
    /// A montage of these views (`params`' tilt and spin as offsets), in a
    /// grid of `grid` (default one row).
    pub views: Vec<NamedView>,
    pub grid: Option<Grid>,
    /// Rays a pixel along each side (`--supersample`; 1: one a pixel).
    pub supersample: u32,
}

#[cfg(feature = "gpu")]
/// Renders the picture `opts` asks for: one view, or a montage of several
/// at the same scale. Returns the picture and its frame (a montage's
/// frames in its grid), whose ids `--ids` writes.
pub fn render_picture(
    session: &mut session::Session,
    scene: &Scene,
    opts: &PictureOptions,
    report: impl FnMut(&str, std::time::Duration),
) -> Result<(Picture, Frame)> {
    let views = picture_views(scene, opts);
    render_views(session, scene, opts, &views, report)
}

/// The views of a picture: one, or its montage's, framed as asked (which
/// reads the labels).
pub fn picture_views(scene: &Scene, opts: &PictureOptions) -> Vec<RenderParams> {
    let mut params = opts.params;
    apply_frame(scene, &mut params, opts.frame);
    views_of(&params, opts)
}

/// The views of a picture turned from `params`, before any framing: their
/// directions are already those of [`picture_views`].
pub fn views_of(params: &RenderParams, opts: &PictureOptions) -> Vec<RenderParams> {
    if opts.views.is_empty() {
        vec![*params]
    } else {
        opts.views.iter().map(|v| v.apply(params)).collect()
    }
}

/// The largest side of a supersampled render, in pixels.
pub const MAX_SUPERSAMPLED_SIDE: u32 = 16384;

/// The view `params` with `k` times the pixels along each side (itself for
/// `k` = 1): the shorter side spans the same sphere, so each pixel's `k` x
/// `k` rays fill it. An error past [`MAX_SUPERSAMPLED_SIDE`].
pub fn supersampled(scene: &Scene, params: &RenderParams, k: u32) -> Result<RenderParams> {
    if k <= 1 {
        return Ok(*params);
    }
    let g = scene.geometry(params);
    check_supersampled(g.width, g.height, k)?;
    Ok(RenderParams { size: Some(g.width * k), height: Some(g.height * k), ..*params })
}

/// An error where a `width` x `height` image rendered `k` times as wide and
/// high would pass [`MAX_SUPERSAMPLED_SIDE`].
pub fn check_supersampled(width: u32, height: u32, k: u32) -> Result<()> {
    let (w, h) = (u64::from(width) * u64::from(k), u64::from(height) * u64::from(k));
    if w.max(h) > u64::from(MAX_SUPERSAMPLED_SIDE) {
        anyhow::bail!(
            "--supersample {k}: the {width} x {height} image would be rendered at {w} x {h} pixels, over {MAX_SUPERSAMPLED_SIDE}; take a smaller K or size"
        );
    }
    Ok(())
}

/// One view, with `k` x `k` rays a pixel averaged into each (`--supersample`
/// K): the view [`supersampled`], then [`Frame::downsampled`].
#[cfg(feature = "gpu")]
pub fn render_view(
    session: &mut session::Session,
    scene: &Scene,
    params: &RenderParams,
    k: u32,
    mut report: impl FnMut(&str, std::time::Duration),
) -> Result<Frame> {
    if k <= 1 {
        return session.render(scene, params, report);
    }
    let big = supersampled(scene, params, k)?;
    let frame = session.render(scene, &big, &mut report)?;
    let start = std::time::Instant::now();
    let small = frame.downsampled(k);
    report("supersample", start.elapsed());
    Ok(small)
}

/// [`render_picture`] of views made by [`picture_views`].
#[cfg(feature = "gpu")]
pub fn render_views(
    session: &mut session::Session,
    scene: &Scene,
    opts: &PictureOptions,
    views: &[RenderParams],
    mut report: impl FnMut(&str, std::time::Duration),
) -> Result<(Picture, Frame)> {
    let mut tiles = Vec::with_capacity(views.len());
    let mut frames = Vec::with_capacity(views.len());
    for p in views {
        let mut frame = render_view(session, scene, p, opts.supersample, &mut report)?;
        if p.normalize {
            frame.normalize();
        }
        tiles.push(opts.marks.view_picture(&mut frame, p, opts.background));
        frames.push(frame);
    }
    // The scale bar and the legend once, over the montage: its views share
    // one scale and one scene.
    let (mut picture, frame) = if tiles.len() == 1 {
        (tiles.pop().unwrap(), frames.pop().expect("one view"))
    } else {
        let grid = opts.grid.unwrap_or(Grid { cols: tiles.len() as u32, rows: 1 });
        let picture = Picture::montage(&tiles, grid.cols, grid.rows, opts.background)?;
        (picture, montage_frame(&frames, grid.cols, grid.rows))
    };
    opts.marks.draw(&mut picture, scene, &views[0], opts.background, &frame.ids);
    Ok((picture, frame))
}

/// What is written over a picture besides the render: the objects'
/// outlines (`--outlines`) and orientation letters at the edges of each
/// view (`--orientation-labels`), a scale bar (`--scale-bar`) and a legend
/// of the objects seen (`--legend`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Marks {
    pub orientation_labels: bool,
    pub scale_bar: bool,
    pub legend: bool,
    /// Outlines of the objects, from the id image (`--outlines`).
    pub outlines: bool,
}

impl Marks {
    /// Whether the picture's frames must have their id images: the
    /// outlines are drawn from them, and the legend lists their objects.
    pub fn need_ids(&self) -> bool {
        self.outlines || self.legend
    }

    /// One view's picture: its frame (which must have its ids for the
    /// outlines) with the outlines drawn in, on `background`, with the
    /// orientation letters of `params`. The outlines are a pixel wide up
    /// to 768 pixels, wider on larger views.
    pub fn view_picture(&self, frame: &mut Frame, params: &RenderParams, background: Background) -> Picture {
        if self.outlines {
            frame.outline((frame.width.min(frame.height) as f32 / 768.0).ceil() as u32);
        }
        let letters = self.orientation_labels.then(|| edge_letters(params));
        Picture::of_frame(frame, background, letters.as_ref())
    }

    /// The scale bar and the legend of `scene` seen by `params` (the
    /// orientation letters go on each view, by [`Picture::of_frame`]), the
    /// legend of the objects in the id image `ids` ([`legend_objects`]):
    /// worked out once for all the frames of a turntable, with no ids.
    pub fn overlay(&self, scene: &Scene, params: &RenderParams, ids: Option<&[u16]>) -> Overlay {
        let g = ViewGeometry::new(scene.labels.dims.as_array(), scene.spacing, params);
        // Spacing ignored: the scene's unit is the voxel, not the mm.
        let unit = if scene.spacing == scene.labels.spacing { "mm" } else { "voxels" };
        Overlay {
            scale_bar: self.scale_bar.then(|| ScaleBar::fit((g.du * g.spacing).length(), g.width, unit)).flatten(),
            legend: self
                .legend
                .then(|| legend_objects(scene, params, ids).into_iter().map(|o| (o.name.clone(), o.color)).collect()),
            below_letters: self.orientation_labels,
            view_size: [g.width, g.height],
        }
    }

    /// Draws the scale bar and the legend over `picture` (one view, or a
    /// montage of views of `params`' scale), whose frames' ids are `ids`.
    pub fn draw(
        &self,
        picture: &mut Picture,
        scene: &Scene,
        params: &RenderParams,
        background: Background,
        ids: &[u16],
    ) {
        if self.scale_bar || self.legend {
            self.overlay(scene, params, Some(ids)).draw(picture, background);
        }
    }
}

/// The scale bar and the legend to write over a picture.
#[derive(Clone, Debug, PartialEq)]
pub struct Overlay {
    pub scale_bar: Option<ScaleBar>,
    /// The objects listed, as (name, colour).
    pub legend: Option<Vec<(String, [u8; 3])>>,
    /// Whether the legend stops above the left orientation letter.
    pub below_letters: bool,
    /// The size of one view (a montage's tile): the text's size, and where
    /// that view's left letter lies.
    pub view_size: [u32; 2],
}

impl Overlay {
    pub fn draw(&self, picture: &mut Picture, background: Background) {
        let [w, h] = self.view_size;
        let style = text::Style::on(background, w, h);
        if let Some(bar) = &self.scale_bar {
            text::draw_scale_bar(picture, bar, &style);
        }
        if let Some(entries) = &self.legend {
            // Above the first view's left letter, or down the picture.
            let bottom =
                if self.below_letters { (h as i64 - text::label_px(w, h) as i64) / 2 } else { picture.height as i64 };
            text::draw_legend(picture, entries, &style, bottom);
        }
    }
}

/// A scale bar: `length` in `unit`, `pixels` long in the picture.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleBar {
    pub length: f64,
    pub unit: &'static str,
    pub pixels: u32,
}

impl ScaleBar {
    /// The longest round length (1, 2 or 5 times a power of ten) whose bar
    /// spans at most a quarter of a picture `width` pixels wide, at
    /// `pixel_size` units a pixel (an orthographic view has one scale
    /// everywhere); `None` under 8 pixels.
    pub fn fit(pixel_size: f32, width: u32, unit: &'static str) -> Option<ScaleBar> {
        if !(pixel_size.is_finite() && pixel_size > 0.0) {
            return None;
        }
        let most = 0.25 * width as f64 * pixel_size as f64;
        let decade = 10f64.powf(most.log10().floor());
        let length = [5.0, 2.0, 1.0].into_iter().map(|m| m * decade).find(|&l| l <= most * (1.0 + 1e-9))?;
        let pixels = (length / pixel_size as f64).round() as u32;
        (pixels >= 8).then_some(ScaleBar { length, unit, pixels })
    }

    /// What is written above the bar: `50 mm`, `0.5 mm`.
    pub fn text(&self) -> String {
        format!("{} {}", format_length(self.length), self.unit)
    }
}

/// A round length without trailing zeros (`0.2`, `5`, `200`).
fn format_length(l: f64) -> String {
    let s = format!("{l:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The objects a legend lists, in label order: those seen in a picture
/// whose id image is `ids`, the first surface of each ray. Where that is
/// a translucent object's, what lies behind it shows through, unknown to
/// the ids: then, and with no ids (a turntable's legend, made before its
/// frames), those drawn ([`drawn_objects`]).
pub fn legend_objects<'a>(
    scene: &'a Scene,
    params: &RenderParams,
    ids: Option<&[u16]>,
) -> Vec<&'a crate::objects::Object> {
    let objects = &scene.objects.objects;
    let Some(ids) = ids else { return drawn_objects(scene, params) };
    let mut seen = vec![false; objects.len()];
    for &l in ids {
        if let Some(s) = seen.get_mut(l as usize) {
            *s = true;
        }
    }
    seen[0] = false;
    let seen: Vec<_> = objects.iter().filter(|o| seen[o.label as usize]).collect();
    if seen.iter().any(|o| o.opacity < 1.0) {
        return drawn_objects(scene, params);
    }
    seen
}

/// The objects drawn (visible, opacity above 0) with a voxel whose centre
/// the view's cuts keep, in label order.
pub fn drawn_objects<'a>(scene: &'a Scene, params: &RenderParams) -> Vec<&'a crate::objects::Object> {
    let dims = scene.labels.dims;
    let cuts = crate::cuts::CutGeometry::new(&params.cuts, dims.as_array(), Vec3::from(scene.spacing));
    let mut kept = vec![false; scene.objects.objects.len()];
    if cuts.is_empty() {
        for o in scene.objects.objects.iter().filter(|o| o.voxels > 0) {
            kept[o.label as usize] = true;
        }
    } else {
        for z in 0..dims.nz {
            for y in 0..dims.ny {
                let row = dims.index(0, y, z);
                for x in 0..dims.nx {
                    let l = scene.labels.label(row + x) as usize;
                    if l < kept.len() && !kept[l] && cuts.keeps(Vec3::new(x as f32, y as f32, z as f32) + 0.5) {
                        kept[l] = true;
                    }
                }
            }
        }
    }
    scene.objects.objects.iter().skip(1).filter(|o| kept[o.label as usize] && scene.objects.is_drawn(o.label)).collect()
}
