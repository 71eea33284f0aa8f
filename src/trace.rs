//! The per-pixel algorithm on the CPU, step for step what `shaders/render.wgsl`
//! does: box intersection, the cuts' interval (see `cuts`), exact voxel
//! traversal (Amanatides and Woo) from surface to surface, optionally
//! skipping empty blocks, Phong with a headlight and depth shading of each,
//! composited front to back by opacity ([`render_ray`]). One march
//! ([`March`]) serves both surface modes: it walks voxels and probes each
//! for a visible label other than the one it comes from (voxel mode), or
//! walks the trilinear cells between voxel centres and probes each for a
//! zero crossing into a layer of the field (smooth mode, see `surface`).
//! Where the ray enters through a cut face inside an object, the hit is a
//! cap, lit with the plane's normal.
//!
//! Skipping is exact: the traversal processes plane crossings in the order
//! (t, axis), and a jump over an empty block lands in precisely the voxel the
//! plain traversal would reach at the block's exit crossing, because both use
//! the same crossing times `(k - o) * inv_dir`.

use crate::labels::LabelData;
use crate::normals::{decode_octahedral, sign};
use crate::occupancy::{Occupancy, BLOCK_SHIFT};
use crate::surface::{crossing_bracket, cubic_at, reentry_bracket, refine, Cell, SurfaceField, SurfaceMode};
use crate::view::{Shading, ViewGeometry, AMBIENT_LIGHT, DEPTH_MIN};
use glam::Vec3;

/// What a ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The stored value hit (the label, or its code: see `labels::Codebook`).
    pub label: u16,
    pub voxel: [i32; 3],
    /// Distance (mm) from the viewing plane to the hit: where the ray
    /// enters the voxel, or meets the smooth surface.
    pub t: f32,
    /// Voxel surfaces: the axis of the face the ray entered the voxel by.
    pub axis: usize,
    /// Smooth surfaces and caps: the outward unit normal (mm space) at the
    /// hit.
    pub normal: Option<Vec3>,
    /// On a cut face (lit with the plane's normal).
    pub cap: bool,
    /// Smooth surfaces: the layer of the field crossed.
    pub layer: Option<usize>,
}

/// The per-volume data the traversal reads.
pub struct TraceData<'a> {
    pub labels: &'a LabelData,
    pub normals: &'a [[i8; 2]],
    pub occupancy: &'a Occupancy,
    /// Packed object words, two per stored value (see `ObjectTable::packed`), as
    /// in the GPU buffer.
    pub objects: &'a [u32],
    /// The smooth surface's field: present in smooth mode.
    pub field: Option<&'a SurfaceField>,
    /// Voxel surfaces lit by their entry faces, with no normals yet (a
    /// preview: see `Scene::preview`); the shader's `FACE_LIT`.
    pub face_lit: bool,
    pub dims: [i32; 3],
}

impl TraceData<'_> {
    #[inline]
    fn visible(&self, label: u16) -> bool {
        self.objects.get(2 * label as usize).is_some_and(|w| w & (1 << 24) != 0)
    }

    /// The opacity of `label`'s object.
    #[inline]
    pub fn opacity(&self, label: u16) -> f32 {
        f32::from_bits(self.objects[2 * label as usize + 1])
    }

    #[inline]
    fn index(&self, v: [i32; 3]) -> usize {
        let n = self.dims;
        v[0] as usize + n[0] as usize * (v[1] as usize + n[1] as usize * v[2] as usize)
    }

    /// The stored label of voxel `v` (its code in a coded map, as the GPU
    /// texture holds it and `objects` is indexed), 0 outside the volume.
    #[inline]
    fn label_at(&self, v: [i32; 3]) -> u16 {
        if (0..3).any(|a| v[a] < 0 || v[a] >= self.dims[a]) {
            return 0;
        }
        self.labels.stored(self.index(v))
    }
}

struct Ray<'g> {
    o: [f32; 3],
    g: &'g ViewGeometry,
}

impl Ray<'_> {
    /// Time at which the ray crosses plane `k` of axis `a`.
    #[inline]
    fn cross(&self, a: usize, k: i32) -> f32 {
        (k as f32 - self.o[a]) * self.g.inv_dir[a]
    }

    /// Next crossing time of axis `a` from voxel coordinate `v`.
    #[inline]
    fn next_cross(&self, a: usize, v: i32) -> f32 {
        if self.g.step[a] == 0 {
            crate::view::FAR
        } else {
            self.cross(a, v + (self.g.step[a] > 0) as i32)
        }
    }

    /// Entry and exit of the box `[lo, hi)` and the axis of the entry.
    fn slab(&self, lo: [i32; 3], hi: [i32; 3]) -> Option<(f32, f32, usize)> {
        self.slab_between(lo.map(|k| k as f32), hi.map(|k| k as f32))
    }

    /// [`Ray::slab`] of a box whose faces need not be planes of the grid.
    fn slab_between(&self, lo: [f32; 3], hi: [f32; 3]) -> Option<(f32, f32, usize)> {
        let (mut t0, mut t1, mut axis) = (0.0f32, crate::view::FAR, 0usize);
        for a in 0..3 {
            if self.g.step[a] == 0 {
                if self.o[a] < lo[a] || self.o[a] >= hi[a] {
                    return None;
                }
                continue;
            }
            let crossing = |k: f32| (k - self.o[a]) * self.g.inv_dir[a];
            let (ta, tb) = (crossing(lo[a]), crossing(hi[a]));
            let (near, far) = if ta < tb { (ta, tb) } else { (tb, ta) };
            if near > t0 {
                t0 = near;
                axis = a;
            }
            t1 = t1.min(far);
        }
        (t0 <= t1).then_some((t0, t1, axis))
    }

    /// Moves `v` to the voxel the plain traversal is in right after the
    /// crossing of plane `k` of axis `a` at time `te`: a guess from the ray
    /// position, corrected by one step either way against the exact
    /// crossing times (the guess is off by at most one voxel, and only
    /// within rounding of a plane).
    fn advance(&self, v: &mut [i32; 3], te: f32, a: usize, k: i32) {
        let step = self.g.step;
        for b in 0..3 {
            if b == a || step[b] == 0 {
                continue;
            }
            // Crossings of axis b come first when earlier, or at the same
            // time on a lower axis.
            let before = |t: f32| t < te || (t == te && b < a);
            let up = step[b] > 0;
            let guess = (self.o[b] + self.g.dir[b] * te).floor() as i32;
            let mut g = if up { guess.max(v[b]) } else { guess.min(v[b]) };
            if before(self.cross(b, g + up as i32)) {
                g += step[b];
            }
            if g != v[b] && !before(self.cross(b, g + !up as i32)) {
                g -= step[b];
            }
            v[b] = g;
        }
        // a = 3: a point on no plane of the grid (a cut face), past every
        // plane crossed at te.
        if a < 3 {
            v[a] = if step[a] > 0 { k } else { k - 1 };
        }
    }

    /// When the plain traversal enters voxel or cell `v` from another: its
    /// last crossing of one of `v`'s entry planes.
    fn entry_time(&self, v: &[i32; 3]) -> f32 {
        (0..3)
            .filter(|&a| self.g.step[a] != 0)
            .map(|a| self.cross(a, v[a] + (self.g.step[a] < 0) as i32))
            .fold(-crate::view::FAR, f32::max)
    }

    /// The exit crossing (time, axis, plane) of the cube of blocks of
    /// `2^shift` voxels that starts at the block holding `v` and extends
    /// `radius` more blocks ahead of the ray on each axis (the ray can only
    /// leave it through a face ahead).
    #[inline]
    fn cube_exit(&self, v: &[i32; 3], shift: u32, radius: i32) -> (f32, usize, i32) {
        let mut best = (crate::view::FAR, 0usize, 0i32);
        for a in 0..3 {
            if self.g.step[a] == 0 {
                continue;
            }
            let block = v[a] >> shift;
            let k = if self.g.step[a] > 0 { (block + radius + 1) << shift } else { (block - radius) << shift };
            let t = self.cross(a, k);
            if t < best.0 {
                best = (t, a, k);
            }
        }
        best
    }
}

/// The grid a ray marches over: voxels (voxel mode), or the trilinear
/// cells between voxel centres (smooth mode), whose coordinates are those
/// of voxels shifted by half a voxel, with one more cell per axis.
#[inline]
fn grid_of(g: &ViewGeometry, surface: SurfaceMode) -> (f32, [i32; 3]) {
    match surface {
        SurfaceMode::Voxel => (0.0, g.dims),
        SurfaceMode::Smooth => (0.5, g.dims.map(|n| n + 1)),
    }
}

/// Compositing stops once this much is covered (the rest shows nothing).
pub const OPAQUE_ENOUGH: f32 = 0.99;

/// What a pixel shows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pixel {
    /// The surfaces' colour composited front to back over black.
    pub rgb: [u8; 3],
    /// Coverage: 0 where nothing is hit, 255 behind an opaque surface.
    pub alpha: u8,
    /// The stored value of the first surface, whatever its opacity.
    pub label: u16,
}

/// The pixel of the ray from `origin`: every surface it crosses, front to
/// back, each adding its shaded colour by the "over" rule, until an
/// opaque one or until [`OPAQUE_ENOUGH`] is covered.
pub fn render_ray(g: &ViewGeometry, origin: Vec3, data: &TraceData, skip: bool, shading: &Shading) -> Pixel {
    let Some(mut march) = March::start(g, origin, data, skip) else {
        return Pixel::default();
    };
    let (mut color, mut alpha, mut label) = (Vec3::ZERO, 0.0f32, 0u16);
    while let Some(hit) = march.next_surface() {
        if label == 0 {
            label = hit.label;
        }
        let opacity = data.opacity(hit.label);
        color += (1.0 - alpha) * opacity * shade_linear(g, &hit, data, shading);
        alpha += (1.0 - alpha) * opacity;
        if opacity >= 1.0 || alpha >= OPAQUE_ENOUGH {
            break;
        }
        march.pass(&hit);
    }
    let c = color * 255.0;
    Pixel {
        rgb: [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8],
        alpha: (alpha * 255.0).round() as u8,
        label,
    }
}

/// Traces one ray from `origin` (voxel coordinates) to the first visible
/// surface of the scene's mode. With `skip`, empty blocks and space
/// outside the visible objects' box are jumped over.
pub fn trace(g: &ViewGeometry, origin: Vec3, data: &TraceData, skip: bool) -> Option<Hit> {
    March::start(g, origin, data, skip)?.next_surface()
}

/// A ray on its way through the scene, from one surface to the next.
pub struct March<'a, 'g> {
    ray: Ray<'g>,
    data: &'a TraceData<'a>,
    skip: bool,
    /// The grid's size (voxels, or cells).
    n: [i32; 3],
    /// The voxel or cell the ray is in, entered at `t` through a face of
    /// `axis`.
    v: [i32; 3],
    t: f32,
    axis: usize,
    tmax: [f32; 3],
    /// Where the march ends: the visible objects' box or the cuts.
    t_end: f32,
    /// Where the cuts end the ray (FAR without cuts).
    t_cut_end: f32,
    /// Where the ray enters through a cut face (-1 if it does not), and
    /// the face's normal.
    cap_t: f32,
    cap_normal: Vec3,
    /// The last block found to hold a visible object: no need to look
    /// again while the ray stays in it.
    occupied: [i32; 3],
    octant: u32,
    steps_left: usize,
    /// Voxel mode: the label of the voxel the ray was in before (0 where
    /// that was outside or empty space).
    prev_label: u16,
    /// Smooth mode: the layers the ray is inside, one bit each.
    inside: u32,
    /// Smooth mode, after passing a surface in the middle of a cell: its
    /// layer, for the next probe of that cell.
    entered: Option<usize>,
}

impl<'a, 'g> March<'a, 'g> {
    /// The ray's entry into the volume, the cuts and (with `skip`) the
    /// visible objects' box; `None` if it meets none of them.
    pub fn start(g: &'g ViewGeometry, origin: Vec3, data: &'a TraceData<'a>, skip: bool) -> Option<Self> {
        let surface = if data.field.is_some() { SurfaceMode::Smooth } else { SurfaceMode::Voxel };
        let (shift, n) = grid_of(g, surface);
        let ray = Ray { o: (origin + Vec3::splat(shift)).to_array(), g };
        let (t0, _, mut axis) = ray.slab([0; 3], n)?;
        let mut v = [0i32; 3];
        for a in 0..3 {
            v[a] = ((ray.o[a] + g.dir[a] * t0).floor() as i32).clamp(0, n[a] - 1);
        }
        if t0 > 0.0 {
            v[axis] = if g.step[axis] > 0 { 0 } else { n[axis] - 1 };
        }
        let mut t = t0;
        let (mut cap_t, mut cap_normal, mut t_cut_end) = (-1.0f32, Vec3::ZERO, crate::view::FAR);
        if !g.cuts.is_empty() {
            let cuts = g.cuts.shifted(shift);
            let kept = crate::cuts::kept_interval(&cuts, Vec3::from(ray.o), g.dir, g.inv_dir, g.step)?;
            t_cut_end = kept.t1;
            if kept.t0 > t {
                // Into the voxel or cell just past the cut face.
                ray.advance(&mut v, kept.t0, 3, 0);
                (t, cap_t, cap_normal, axis) = (kept.t0, kept.t0, kept.normal, g.facing_axis);
            }
        }
        let mut t_end = t_cut_end;
        if skip {
            let (lo, hi) = data.occupancy.grid_box()?;
            // No smooth surface lies in the shell that the field's face
            // insets leave along the grid's faces.
            let [lo_f, hi_f] = crate::surface::march_box(data.field, lo, hi, n);
            let (tb0, tb1, box_axis) = ray.slab_between(lo_f, hi_f)?;
            t_end = t_end.min(tb1);
            let (k, face) = match g.step[box_axis] > 0 {
                true => (lo[box_axis], lo_f[box_axis]),
                false => (hi[box_axis], hi_f[box_axis]),
            };
            if tb0 > t && k as f32 != face {
                // Through a face of the shell, on no plane of the grid:
                // into the cell the plain march is in there, at the time
                // it entered it.
                ray.advance(&mut v, tb0, 3, 0);
                t = t.max(ray.entry_time(&v));
            } else if tb0 > t {
                ray.advance(&mut v, tb0, box_axis, k);
                t = tb0;
                axis = box_axis;
            }
        }
        let tmax = std::array::from_fn(|a| ray.next_cross(a, v[a]));
        // Through a cut face the ray may start inside an object, where
        // blocks without surface are jumped: it looks at its first block.
        let occupied = if cap_t == t { v.map(|c| c >> BLOCK_SHIFT) } else { [-1; 3] };
        Some(Self {
            ray,
            data,
            skip,
            n,
            v,
            t,
            axis,
            tmax,
            t_end,
            t_cut_end,
            cap_t,
            cap_normal,
            occupied,
            octant: crate::occupancy::octant(g.step),
            steps_left: (n[0] + n[1] + n[2]) as usize + 8,
            prev_label: 0,
            inside: 0,
            entered: None,
        })
    }

    /// Marches on to the next surface: where the ray enters a visible
    /// object from anything else (voxel mode), or crosses into a layer of
    /// the field (smooth mode); a cut face inside an object is one too.
    pub fn next_surface(&mut self) -> Option<Hit> {
        loop {
            let mut hit = match self.next_candidate()? {
                Candidate::Voxel(hit) => hit,
                Candidate::Cell(field, layers) => {
                    // The cell's exit: where the probe ends, and where the
                    // march goes on if it finds nothing.
                    let exit = self.next_axis();
                    match self.probe_cell(field, layers, exit) {
                        Some(hit) => hit,
                        None => {
                            self.step(exit);
                            continue;
                        }
                    }
                }
            };
            if hit.t == self.cap_t {
                hit.cap = true;
                hit.normal = Some(self.cap_normal);
            }
            return Some(hit);
        }
    }

    /// Marches on, jumping empty blocks, to the next voxel or cell worth a
    /// probe: in voxel mode, where the ray enters a visible object from
    /// anything else (the probe itself); in smooth mode, a cell with
    /// [`probe_layers`](Self::probe_layers). `None` where the ray leaves
    /// the march first. (The shader keeps the costly smooth probe out of
    /// this loop, so that SIMD lanes run it together.)
    fn next_candidate(&mut self) -> Option<Candidate<'a>> {
        while self.steps_left > 0 {
            self.steps_left -= 1;
            if self.ended() {
                return None;
            }
            let v = self.v;
            if self.skip && self.entered.is_none() {
                let block = v.map(|c| c >> BLOCK_SHIFT);
                if block != self.occupied {
                    let d = self.data.occupancy.forward_at(self.octant, block);
                    if d == 0 {
                        self.occupied = block;
                    } else {
                        let (te, a, k) = self.ray.cube_exit(&v, BLOCK_SHIFT, d as i32 - 1);
                        self.ray.advance(&mut self.v, te, a, k);
                        // Jumped blocks hold no visible voxel (voxel mode), or
                        // no surface (smooth mode): the ray is in the same
                        // layers after them as before. Compositing in voxel
                        // mode jumps the insides of objects too: the ray is
                        // in the label it jumped from.
                        let jumped_from = if self.data.occupancy.through_objects { self.data.label_at(v) } else { 0 };
                        (self.t, self.axis) = (te, a);
                        self.prev_label = if self.data.visible(jumped_from) { jumped_from } else { 0 };
                        self.tmax = std::array::from_fn(|b| self.ray.next_cross(b, self.v[b]));
                        // The voxel or cell it lands in is looked at in
                        // the same step: the shader's lanes then spend one
                        // round fewer on each jump.
                        if self.ended() {
                            return None;
                        }
                    }
                }
            }
            let v = self.v;
            match self.data.field {
                None => {
                    if let Some(hit) = probe_voxel(v, self.t, self.axis, self.prev_label, self.data) {
                        return Some(Candidate::Voxel(hit));
                    }
                }
                Some(field) => {
                    let layers = self.probe_layers(field);
                    if layers != 0 {
                        return Some(Candidate::Cell(field, layers));
                    }
                }
            }
            self.prev_label = self.data.label_at(v);
            self.step(self.next_axis());
        }
        None
    }

    /// Whether the ray has left the grid or gone past the march's end.
    #[inline]
    fn ended(&self) -> bool {
        (0..3).any(|a| self.v[a] < 0 || self.v[a] >= self.n[a]) || self.t > self.t_end
    }

    /// Smooth mode: the layers whose surface to look for in the current
    /// cell, one bit each: those whose surface may cross it (their marks),
    /// or every layer where the ray came in through a cut face, as it may
    /// start inside any. A ray that passed a surface in this cell is marked
    /// there still. The opaque objects' layer 0 lies inside every
    /// translucent layer, which holds them too: a ray not inside them all
    /// cannot cross into it, and its marks are not read. Where the
    /// thin-plate floor lifts layer 0's field over another layer's (never
    /// across zero), its surface may lie a fraction of a voxel outside that
    /// one's, and the ray meets that one first there.
    fn probe_layers(&self, field: &SurfaceField) -> u32 {
        if self.t == self.cap_t {
            return (1 << field.layers) - 1;
        }
        let dims = self.ray.g.dims.map(|d| d as usize);
        let cell = self.v.map(|x| x as usize);
        let translucent = ((1 << field.layers) - 1) & !1;
        let opaque_too = self.inside & translucent == translucent;
        (0..field.layers)
            .filter(|&k| (k > 0 || opaque_too) && field.marked_in(dims, cell, k))
            .fold(0, |bits, k| bits | 1 << k)
    }

    /// The axis of the next plane the ray crosses (ties to the lower axis).
    #[inline]
    fn next_axis(&self) -> usize {
        let m = &self.tmax;
        if m[0] <= m[1] && m[0] <= m[2] {
            0
        } else if m[1] <= m[2] {
            1
        } else {
            2
        }
    }

    /// Moves on across the next plane, of axis `a`.
    #[inline]
    fn step(&mut self, a: usize) {
        self.v[a] += self.ray.g.step[a];
        self.t = self.tmax[a];
        self.axis = a;
        self.tmax[a] = self.ray.next_cross(a, self.v[a]);
        self.entered = None;
    }

    /// After a translucent surface: on past it.
    pub fn pass(&mut self, hit: &Hit) {
        match hit.layer {
            // Voxel mode: on to the next voxel, out of the hit one.
            None => {
                self.prev_label = hit.label;
                self.step(self.next_axis());
            }
            // Smooth mode: the same cell again, from the hit on.
            Some(layer) => {
                self.t = hit.t;
                self.inside |= 1 << layer;
                self.entered = Some(layer);
            }
        }
    }

    /// Smooth mode: the first crossing into one of `layers` (bits) in the
    /// current cell before it leaves the cell across a plane of axis
    /// `exit`; updates which layers the ray is inside where it leaves.
    fn probe_cell(&mut self, field: &SurfaceField, layers: u32, exit: usize) -> Option<Hit> {
        let (c, t) = (self.v, self.t);
        let t_out = self.tmax[exit];
        let len = (t_out.min(self.t_cut_end) - t).max(0.0);
        let mut best: Option<(usize, Crossing)> = None;
        // A layer whose surface cannot cross the cell leaves the ray as it
        // was.
        let mut inside_after = self.inside & !layers;
        for layer in (0..field.layers).filter(|&k| layers & (1 << k) != 0) {
            let Some(x) = find_crossing(&self.ray, c, t, len, field, layer, self.inside_rule(layer)) else {
                continue;
            };
            if cubic_at(&x.cubic, (t_out - t).max(0.0)) >= 0.0 {
                inside_after |= 1 << layer;
            }
            // Several layers crossing in one cell (rare): the nearest.
            if x.bracket.is_some() && best.as_ref().is_none_or(|(_, b)| nearer(&x, b)) {
                best = Some((layer, x));
            }
        }
        self.inside = inside_after;
        let (layer, x) = best?;
        Some(cell_hit(&self.ray, c, t, &x, layer, self.data))
    }

    /// Whether the ray is inside `layer` where the current probe starts:
    /// it was where it entered the cell, or it just entered the layer
    /// there; after passing a surface mid-cell, the other layers' fields
    /// tell (`None`).
    #[inline]
    fn inside_rule(&self, layer: usize) -> Option<bool> {
        match self.entered {
            Some(l) => (l == layer).then_some(true),
            None => Some(self.inside & (1 << layer) != 0),
        }
    }
}

/// Where the march stops to probe: a voxel mode hit, or a cell and the
/// layers of the field to probe there.
enum Candidate<'a> {
    Voxel(Hit),
    Cell(&'a SurfaceField, u32),
}

/// Voxel mode: the ray, entering voxel `v` at `t` through a face of
/// `axis` from a voxel of label `prev`, meets a surface there if it holds
/// a visible object other than that one.
#[inline]
fn probe_voxel(v: [i32; 3], t: f32, axis: usize, prev: u16, data: &TraceData) -> Option<Hit> {
    let label = data.label_at(v);
    (label != 0 && label != prev && data.visible(label)).then_some(Hit {
        label,
        voxel: v,
        t,
        axis,
        normal: None,
        cap: false,
        layer: None,
    })
}

/// What [`find_crossing`] found in a cell for one layer.
struct Crossing {
    corners: [f32; 8],
    cell: Cell,
    cubic: [f32; 4],
    /// The bracket of the crossing into the layer, if the ray crosses.
    bracket: Option<[f32; 4]>,
}

/// Whether crossing `x` comes before `old` in their cell (both have a
/// bracket): refined only where the brackets overlap (rare).
fn nearer(x: &Crossing, old: &Crossing) -> bool {
    let (b, b_old) = (x.bracket.expect("a crossing"), old.bracket.expect("a crossing"));
    if b[2] < b_old[0] {
        return true;
    }
    if b[0] >= b_old[2] {
        return false;
    }
    refine(&x.cubic, &b) < refine(&old.cubic, &b_old)
}

/// Smooth mode: where the ray enters cell `c` at `t`, in cell coordinates.
#[inline]
fn cell_entry(ray: &Ray, c: [i32; 3], t: f32) -> [f32; 3] {
    std::array::from_fn(|a| ray.o[a] + ray.g.dir[a] * t - c[a] as f32)
}

/// Smooth mode: the trilinear field of `layer` in cell `c` (corners:
/// voxels `c - 1` to `c`) along the ray from `t` for `len`, and where it
/// turns non-negative: from the start, or, for a ray `inside` the layer
/// there (`None`: if the field is not negative there), after it has left.
/// `None` if no corner is inside the layer.
fn find_crossing(
    ray: &Ray,
    c: [i32; 3],
    t: f32,
    len: f32,
    field: &SurfaceField,
    layer: usize,
    inside: Option<bool>,
) -> Option<Crossing> {
    let g = ray.g;
    let corners: [f32; 8] =
        std::array::from_fn(|i| field.at(g.dims, [0, 1, 2].map(|a| c[a] - 1 + ((i >> a) & 1) as i32), layer));
    if corners.iter().all(|&x| x < 0.0) {
        return None;
    }
    let cell = Cell::new(&corners);
    let cubic = cell.cubic(cell_entry(ray, c, t), g.dir.to_array());
    let bracket =
        if inside.unwrap_or(cubic[3] >= 0.0) { reentry_bracket(&cubic, len) } else { crossing_bracket(&cubic, len) };
    Some(Crossing { corners, cell, cubic, bracket })
}

/// Smooth mode, the crossing into `layer` found in cell `c`: refined, with
/// the label of the nearest corner inside the layer and the normal of
/// [`cell_normal`]. (The shader does this once per surface, after the
/// march, so that SIMD lanes share it.)
fn cell_hit(ray: &Ray, c: [i32; 3], t: f32, x: &Crossing, layer: usize, data: &TraceData) -> Hit {
    let g = ray.g;
    let bracket = x.bracket.expect("a crossing has a bracket");
    let s = refine(&x.cubic, &bracket);
    let entry = cell_entry(ray, c, t);
    let p: [f32; 3] = std::array::from_fn(|a| (entry[a] + g.dir[a] * s).clamp(0.0, 1.0));
    // The nearest corner inside: the largest trilinear weight among them
    // (there is one, or the field would be negative).
    let mut best = (0usize, -1.0f32);
    for (i, &value) in x.corners.iter().enumerate() {
        let w: f32 = (0..3).map(|a| if (i >> a) & 1 == 1 { p[a] } else { 1.0 - p[a] }).product();
        if value > 0.0 && w > best.1 {
            best = (i, w);
        }
    }
    let voxel = [0, 1, 2].map(|a| c[a] - 1 + ((best.0 >> a) & 1) as i32);
    let label = data.label_at(voxel);
    let normal = cell_normal(g, c, &x.corners, &x.cell, p, data);
    Hit { label, voxel, t: t + s, axis: 0, normal: Some(normal), cap: false, layer: Some(layer) }
}

/// The smooth surface's normal at `p` in cell `c`: the per-voxel normals of
/// the visible corners, interpolated trilinearly (each turned towards the
/// viewer first, as lighting is two-sided), so that it turns continuously
/// from cell to cell; the field's gradient where no corner has one.
fn cell_normal(g: &ViewGeometry, c: [i32; 3], corners: &[f32; 8], cell: &Cell, p: [f32; 3], data: &TraceData) -> Vec3 {
    let mut sum = Vec3::ZERO;
    // None held (a scene that gave them to the GPU, the viewer's refined
    // whole-body field) reads as zeros: traced only to pick, which needs
    // none.
    let normals = &data.field.expect("smooth mode").normals;
    for (i, &value) in corners.iter().enumerate() {
        if value <= 0.0 {
            continue;
        }
        let code = normals.get(data.index([0, 1, 2].map(|a| c[a] - 1 + ((i >> a) & 1) as i32)));
        if code == [0, 0] {
            continue; // not a border voxel
        }
        let n = decode_octahedral(code);
        let w: f32 = (0..3).map(|a| if (i >> a) & 1 == 1 { p[a] } else { 1.0 - p[a] }).product();
        sum += n * (w * sign(n.dot(g.to_viewer)));
    }
    if sum.length_squared() > 1e-12 {
        return sum.normalize();
    }
    // Outward: against the gradient (the field grows inwards), in mm.
    let grad = Vec3::from(cell.gradient(p)) / g.spacing;
    if grad.length_squared() > 0.0 {
        -grad.normalize()
    } else {
        g.to_viewer
    }
}

/// Phong with a headlight and depth shading; returns RGB in 0..=255.
pub fn shade(g: &ViewGeometry, hit: &Hit, data: &TraceData, shading: &Shading) -> [u8; 3] {
    let c = shade_linear(g, hit, data, shading) * 255.0;
    [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8]
}

/// [`shade`] in 0..=1, before rounding (what compositing adds up).
pub fn shade_linear(g: &ViewGeometry, hit: &Hit, data: &TraceData, shading: &Shading) -> Vec3 {
    let word = data.objects[2 * hit.label as usize];
    let color = Vec3::new((word & 255) as f32, ((word >> 8) & 255) as f32, ((word >> 16) & 255) as f32) / 255.0;
    let cos = match hit.normal {
        // A cap is flat: lit with the cut plane's normal alone.
        Some(normal) if hit.cap => normal.dot(g.to_viewer).abs(),
        Some(normal) => thin_cos(g, hit, data, normal.dot(g.to_viewer).abs(), g.facing_axis),
        None => voxel_cos(g, hit, data),
    };
    let light = phong(cos, hit.t * g.depth_scale, shading);
    (color * light).clamp(Vec3::ZERO, Vec3::ONE)
}

/// `cos(theta)` of a voxel hit, from the voxel's normal, turned towards
/// the viewer (lighting is two-sided: the hit voxel is seen from the
/// viewer's side, so a normal facing away, possible only on structures one
/// voxel thin whose both sides are "out", is turned round).
fn voxel_cos(g: &ViewGeometry, hit: &Hit, data: &TraceData) -> f32 {
    if data.face_lit {
        return face_cos(g, hit);
    }
    let cos = decode_octahedral(data.normals[data.index(hit.voxel)]).dot(g.to_viewer).abs();
    thin_cos(g, hit, data, cos, hit.axis)
}

/// `cos(theta)` of a voxel hit lit by the face the ray entered it by, as
/// a preview has no normals (two-sided, as [`voxel_cos`]).
fn face_cos(g: &ViewGeometry, hit: &Hit) -> f32 {
    g.to_viewer[hit.axis].abs()
}

/// A voxel one voxel thin along `axis` (the axis of the face the ray meets:
/// the entry face of a voxel hit, the face most turned to the viewer for a
/// smooth hit) is lit at least like that face: its normal, estimated across
/// the thin structure, may point along it (the rim of a one-voxel plate
/// seen face on).
fn thin_cos(g: &ViewGeometry, hit: &Hit, data: &TraceData, cos: f32, axis: usize) -> f32 {
    let (mut before, mut after) = (hit.voxel, hit.voxel);
    before[axis] -= 1;
    after[axis] += 1;
    if data.label_at(before) != hit.label && data.label_at(after) != hit.label {
        cos.max(g.to_viewer[axis].abs())
    } else {
        cos
    }
}

/// `ka La + D (kd cos + ks cos(2 theta)^ns)` for `cos = cos(theta)` and depth
/// fraction `depth` (0 at the viewing plane, 1 a diagonal away).
#[inline]
pub fn phong(cos: f32, depth: f32, s: &Shading) -> f32 {
    let d = if s.depth { DEPTH_MIN + (1.0 - DEPTH_MIN) * (1.0 - depth) } else { 1.0 };
    let diffuse = cos.max(0.0);
    let cos2 = 2.0 * cos * cos - 1.0;
    let specular = if cos2 > 0.0 { cos2.powf(s.ns) } else { 0.0 };
    s.ka * AMBIENT_LIGHT + d * (s.kd * diffuse + s.ks * specular)
}
