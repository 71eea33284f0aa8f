//! The march from surface to surface: its start through the volume, the
//! cuts and the visible objects' box, its steps and exact jumps over empty
//! blocks, and its probes of voxels and cells (the shader's `march.wgsl`).

use super::ray::Ray;
use super::smooth::{cell_hit, find_crossing, nearer, Crossing};
use super::{Hit, TraceData};
use crate::occupancy::BLOCK_SHIFT;
use crate::surface::{cubic_at, SurfaceField, SurfaceMode};
use crate::view::ViewGeometry;
use glam::Vec3;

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
            if tb0 > t {
                // Through a face of the shell on no plane of the grid, into
                // the cell the plain march is in there, at the time it
                // entered it; else onto the face's plane (one advance for
                // both, as the shader's).
                let on_grid = k as f32 == face;
                ray.advance(&mut v, tb0, if on_grid { box_axis } else { 3 }, k);
                if on_grid {
                    (t, axis) = (tb0, box_axis);
                } else {
                    t = t.max(ray.entry_time(&v));
                }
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
