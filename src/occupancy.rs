//! Empty-space skipping: how far a ray may jump from each block of the
//! volume without passing a visible object.
//!
//! Per block (2^BLOCK_SHIFT voxels a side) the set of labels it holds is
//! recorded once per volume, when voxel mode first needs it. From those sets and the current visibility we
//! derive, cheaply, for each of the 8 ray octants and each block, the side
//! (in blocks) of the largest empty cube that starts at the block and
//! extends in the octant's directions (0 for a block holding a visible
//! object), and the bounding box of the visible objects. A ray moving in
//! that octant from a block with value d > 0 may jump to where it leaves
//! that cube: it cannot meet anything visible before.
//!
//! The smooth surface lives on the dual grid of trilinear cells, whose
//! corners are voxel centres (see `surface`): cell `c` (0..=n per axis) has
//! the voxels `c - 1` and `c` as corners, so a block of cells may hold the
//! surface when one of its cells has a visible corner, which the smooth
//! field marks: [`Occupancy::update_cells`] builds the jump cubes over those
//! blocks of cells instead.
//!
//! Compositing in voxel mode goes on past translucent surfaces, through
//! the objects' insides: [`Occupancy::update_through_objects`] lets rays
//! jump blocks where no drawn object meets another label. Such a cube
//! holds one label throughout (a box is 6-connected), so the ray leaves it
//! in the label it entered with.

use crate::labels::{Label, LabelStats, LabelVolume};
use crate::surface::SurfaceMode;
use crate::with_labels;
use rayon::prelude::*;

pub const BLOCK_SHIFT: u32 = 1;
/// Jump lengths are stored in a byte and capped here (blocks).
pub const MAX_BLOCK_DISTANCE: u8 = 255;

/// Jump cubes per octant and the visible bounding box.
#[derive(Clone, Debug)]
pub struct Occupancy {
    pub block_dims: [usize; 3],
    /// The labels of each block, made when voxel mode first needs them
    /// (smooth mode's jump cubes come from the field).
    lists: Option<BlockLists>,
    /// The jump cubes pass through the insides of objects (compositing,
    /// voxel mode): after a jump the ray is in the label of the voxel it
    /// jumped from, if drawn, rather than in empty space.
    pub through_objects: bool,
    /// Per label, its bounding box (inclusive), if present.
    label_boxes: Vec<Option<([i32; 3], [i32; 3])>>,
    /// The grid the jump cubes are built over: voxels, or trilinear cells.
    pub surface: SurfaceMode,
    /// Blocks per axis of that grid.
    pub grid_block_dims: [usize; 3],
    /// Per octant (planes of `grid_block_dims` blocks, x fastest), the
    /// side of the empty cube ahead of each block; 0 for a block that may
    /// hold a visible surface. Octant bits: 1 = moving to lower x, 2 =
    /// lower y, 4 = lower z. The planes of the octants in `octants`, in
    /// octant order.
    pub forward: Vec<u8>,
    /// The ray octants whose planes `forward` holds, one bit each: all 8,
    /// unless a scene that renders only known views keeps theirs
    /// ([`Occupancy::keep_octants`]; a whole-body volume's 8 planes are a
    /// byte a voxel).
    pub octants: u8,
    /// Bounding box of the visible objects: min inclusive, max exclusive.
    pub visible_box: Option<([i32; 3], [i32; 3])>,
    /// Whether updates keep, instead of `forward`, the blocks that may
    /// hold a surface (`holds`), from which [`Occupancy::plane_into`]
    /// makes each plane as it is uploaded: a whole-body viewer's, whose
    /// jump cubes live on the GPU alone (see `Scene::jump_cubes_on_gpu`),
    /// so that an update does not hold all 8 planes (a byte a voxel) at
    /// once.
    pub planes_on_demand: bool,
    holds: Vec<bool>,
}

fn blocks(n: usize, shift: u32) -> usize {
    (n + (1 << shift) - 1) >> shift
}

/// Per block of voxels, the labels it holds:
/// `labels[start[b]..start[b + 1]]`.
#[derive(Clone, Debug)]
struct BlockLists {
    start: Vec<u32>,
    labels: Vec<u16>,
    /// Per entry of `labels`: whether that label has a voxel in the block
    /// with a 6-neighbour of another label (outside the volume counts as
    /// background). Made when compositing first needs it.
    borders: Option<Vec<bool>>,
}

impl BlockLists {
    fn build(lv: &LabelVolume, block_dims: [usize; 3]) -> Self {
        let d = lv.dims;
        let b = 1usize << BLOCK_SHIFT;
        // One row of blocks per task: per block, its distinct labels (a
        // handful) appended to a flat list, with the count per block.
        let (bx, by, bz) = (block_dims[0], block_dims[1], block_dims[2]);
        let rows: Vec<(Vec<u32>, Vec<u16>)> = (0..by * bz)
            .into_par_iter()
            .map(|row| {
                let (y0, z0) = ((row % by) * b, (row / by) * b);
                let (y1, z1) = ((y0 + b).min(d.ny), (z0 + b).min(d.nz));
                let mut counts = Vec::with_capacity(bx);
                let mut labels = Vec::new();
                for x0 in (0..d.nx).step_by(b) {
                    let start = labels.len();
                    let x1 = (x0 + b).min(d.nx);
                    for z in z0..z1 {
                        for y in y0..y1 {
                            let at = d.index(0, y, z);
                            with_labels!(&lv.labels, lab => {
                                for l in lab[at + x0..at + x1].iter().map(|l| l.value()) {
                                    if l != 0 && !labels[start..].contains(&l) {
                                        labels.push(l);
                                    }
                                }
                            });
                        }
                    }
                    // Stored values compared, labels kept.
                    labels[start..].iter_mut().for_each(|l| *l = lv.codebook.label(*l));
                    counts.push((labels.len() - start) as u32);
                }
                (counts, labels)
            })
            .collect();
        let mut start = Vec::with_capacity(bx * by * bz + 1);
        let mut all = Vec::new();
        let mut total = 0u32;
        for (counts, labels) in rows {
            for c in counts {
                start.push(total);
                total += c;
            }
            all.extend(labels);
        }
        start.push(total);
        Self { start, labels: all, borders: None }
    }

    fn range(&self, b: usize) -> std::ops::Range<usize> {
        self.start[b] as usize..self.start[b + 1] as usize
    }

    /// The labels of block `b`.
    fn of(&self, b: usize) -> &[u16] {
        &self.labels[self.range(b)]
    }

    /// [`BlockLists::borders`], block row by block row (the order of
    /// `labels`).
    fn border_flags(&self, lv: &LabelVolume, block_dims: [usize; 3]) -> Vec<bool> {
        let d = lv.dims;
        let b = 1usize << BLOCK_SHIFT;
        let [bx, by, bz] = block_dims;
        let rows: Vec<Vec<bool>> = (0..by * bz)
            .into_par_iter()
            .map(|row| {
                let (y0, z0) = ((row % by) * b, (row / by) * b);
                let (y1, z1) = ((y0 + b).min(d.ny), (z0 + b).min(d.nz));
                let first = self.start[row * bx] as usize;
                let mut flags = vec![false; self.start[(row + 1) * bx] as usize - first];
                for block_x in 0..bx {
                    let block = block_x + row * bx;
                    let start = self.start[block] as usize;
                    let set = &self.labels[start..self.start[block + 1] as usize];
                    let (x0, x1) = (block_x * b, ((block_x + 1) * b).min(d.nx));
                    for z in z0..z1 {
                        for y in y0..y1 {
                            for x in x0..x1 {
                                let l = lv.label(d.index(x, y, z));
                                if l == 0 || !crate::normals::is_border(lv, [x, y, z]) {
                                    continue;
                                }
                                if let Some(k) = set.iter().position(|&s| s == l) {
                                    flags[start - first + k] = true;
                                }
                            }
                        }
                    }
                }
                flags
            })
            .collect();
        rows.concat()
    }
}

impl Occupancy {
    /// The block grid and the labels' boxes; no jump cubes yet (see
    /// [`Occupancy::update`] and the other `update_` functions).
    pub fn build(lv: &LabelVolume, stats: &[LabelStats]) -> Self {
        let d = lv.dims;
        let block_dims = [blocks(d.nx, BLOCK_SHIFT), blocks(d.ny, BLOCK_SHIFT), blocks(d.nz, BLOCK_SHIFT)];
        let label_boxes =
            stats.iter().map(|s| (s.count > 0).then(|| (s.min.map(|v| v as i32), s.max.map(|v| v as i32)))).collect();
        Self {
            block_dims,
            lists: None,
            through_objects: false,
            label_boxes,
            surface: SurfaceMode::Voxel,
            grid_block_dims: block_dims,
            forward: Vec::new(),
            octants: ALL_OCTANTS,
            visible_box: None,
            planes_on_demand: false,
            holds: Vec::new(),
        }
    }

    /// The blocks' label lists, made when first asked for.
    fn lists(&mut self, lv: &LabelVolume) -> &mut BlockLists {
        let block_dims = self.block_dims;
        self.lists.get_or_insert_with(|| BlockLists::build(lv, block_dims))
    }

    /// Blocks per axis of the trilinear cell grid (one cell more per axis
    /// than voxels).
    pub fn cell_block_dims(&self) -> [usize; 3] {
        self.block_dims.map(|b| b + 1)
    }

    /// Rebuilds the voxel grid's jump cubes and the visible box for new
    /// visibility (`visible[label]`).
    pub fn update(&mut self, lv: &LabelVolume, visible: &[bool]) {
        let is_vis = |l: u16| visible.get(l as usize).copied().unwrap_or(false);
        let n_blocks = self.block_dims.iter().product::<usize>();
        let lists = self.lists(lv);
        let holds_visible: Vec<bool> =
            (0..n_blocks).into_par_iter().map(|b| lists.of(b).iter().any(|&l| is_vis(l))).collect();
        self.set_jump_cubes(holds_visible, self.block_dims, SurfaceMode::Voxel, visible);
        self.through_objects = false;
    }

    /// Voxel mode with compositing: jump cubes over the blocks where no
    /// drawn (`visible`) object meets another label, so rays pass the
    /// insides of translucent objects too.
    pub fn update_through_objects(&mut self, lv: &LabelVolume, visible: &[bool]) {
        let block_dims = self.block_dims;
        let lists = self.lists(lv);
        if lists.borders.is_none() {
            lists.borders = Some(lists.border_flags(lv, block_dims));
        }
        let lists = &*lists;
        let borders = lists.borders.as_deref().unwrap_or_default();
        let is_vis = |l: u16| visible.get(l as usize).copied().unwrap_or(false);
        let n_blocks = block_dims.iter().product::<usize>();
        let holds: Vec<bool> = (0..n_blocks)
            .into_par_iter()
            .map(|b| {
                let range = lists.range(b);
                lists.labels[range.clone()].iter().zip(&borders[range]).any(|(&l, &border)| border && is_vis(l))
            })
            .collect();
        self.set_jump_cubes(holds, self.block_dims, SurfaceMode::Voxel, visible);
        self.through_objects = true;
    }

    /// Smooth mode, exactly: the jump cubes over blocks of cells from
    /// whether each block of cells (`cell_block_dims`) holds a cell with a
    /// visible corner, which the smooth field records (see
    /// `surface::SurfaceField::marked_blocks`). Tighter than
    /// [`Occupancy::update`]'s blocks of voxels, so rays walk fewer cells
    /// near surfaces.
    pub fn update_cells(&mut self, visible: &[bool], holds: Vec<bool>) {
        self.set_jump_cubes(holds, self.cell_block_dims(), SurfaceMode::Smooth, visible);
        self.through_objects = false;
    }

    fn set_jump_cubes(&mut self, holds: Vec<bool>, dims: [usize; 3], surface: SurfaceMode, visible: &[bool]) {
        let is_vis = |l: u16| visible.get(l as usize).copied().unwrap_or(false);
        self.surface = surface;
        self.grid_block_dims = dims;
        if self.planes_on_demand {
            self.forward = Vec::new();
            self.holds = holds;
        } else {
            // Into the planes of the last update, as they are: each sweep
            // writes every block before it reads it.
            let kept = self.kept_octants();
            self.forward.resize(kept.len() * holds.len(), 0);
            self.forward
                .par_chunks_mut(holds.len().max(1))
                .zip(&kept)
                .for_each(|(plane, &o)| forward_cubes_into(&holds, dims, o, plane));
        }
        let mut bbox: Option<([i32; 3], [i32; 3])> = None;
        for (l, b) in self.label_boxes.iter().enumerate() {
            if let (Some((lo, hi)), true) = (b, l > 0 && is_vis(l as u16)) {
                let hi_ex = hi.map(|v| v + 1);
                bbox = Some(match bbox {
                    None => (*lo, hi_ex),
                    Some((a, c)) => ([0, 1, 2].map(|i| a[i].min(lo[i])), [0, 1, 2].map(|i| c[i].max(hi_ex[i]))),
                });
            }
        }
        self.visible_box = bbox;
    }

    /// The octants whose planes are kept, in order.
    pub fn kept_octants(&self) -> Vec<u32> {
        (0..8).filter(|&o| self.octants & (1 << o) != 0).collect()
    }

    /// The bytes of the kept octants' planes: those `forward` holds, or
    /// (planes on demand) those [`Occupancy::plane_into`] makes.
    pub fn planes_len(&self) -> usize {
        if self.holds.is_empty() {
            self.forward.len()
        } else {
            self.kept_octants().len() * self.plane_len()
        }
    }

    /// The plane of kept slot `slot` (see [`Occupancy::plane_slot`]) into
    /// `out` (a plane long): from `forward`, or made from the blocks kept
    /// (planes on demand).
    pub fn plane_into(&self, slot: usize, out: &mut [u8]) {
        let len = self.plane_len();
        if self.holds.is_empty() {
            out.copy_from_slice(&self.forward[slot * len..(slot + 1) * len]);
        } else {
            forward_cubes_into(&self.holds, self.grid_block_dims, self.kept_octants()[slot], out);
        }
    }

    /// Whether the jump cubes are made only as uploaded (see
    /// [`Occupancy::planes_on_demand`]) and not yet.
    pub fn planes_pending(&self) -> bool {
        !self.holds.is_empty()
    }

    /// Drops the blocks kept for planes on demand, once uploaded.
    pub fn planes_uploaded(&mut self) {
        self.holds = Vec::new();
    }

    /// Drops the blocks' label lists, which only new visibility needs (a
    /// scene that renders once: see `Scene::release_labels`).
    pub fn release_label_lists(&mut self) {
        self.lists = None;
    }

    /// The visible box in the coordinates of the grid the jump cubes cover:
    /// voxels, or cells, which reach one further (cell `c` touches voxels
    /// `c - 1` and `c`).
    pub fn grid_box(&self) -> Option<([i32; 3], [i32; 3])> {
        self.visible_box.map(|(lo, hi)| match self.surface {
            SurfaceMode::Voxel => (lo, hi),
            SurfaceMode::Smooth => (lo, hi.map(|h| h + 1)),
        })
    }

    /// The jump cube of grid block `b` (in range) for rays of `octant`; 0
    /// (no jump, still exact) for an octant not kept, or where the jump
    /// cubes are on the GPU alone (see `Scene::jump_cubes_on_gpu`).
    #[inline]
    pub fn forward_at(&self, octant: u32, b: [i32; 3]) -> u8 {
        let [bx, by, _] = self.grid_block_dims;
        match self.plane_slot(octant) {
            Some(slot) => {
                let i = slot * self.plane_len() + b[0] as usize + bx * (b[1] as usize + by * b[2] as usize);
                self.forward.get(i).copied().unwrap_or(0)
            }
            None => 0,
        }
    }

    /// Blocks in one octant's plane of jump cubes.
    pub fn plane_len(&self) -> usize {
        self.grid_block_dims.iter().product()
    }

    /// Where `octant`'s plane is in `forward` (in planes), if kept.
    pub fn plane_slot(&self, octant: u32) -> Option<usize> {
        (self.octants & (1 << octant) != 0).then(|| (self.octants & ((1u16 << octant) - 1) as u8).count_ones() as usize)
    }

    /// Keeps the jump cubes of these ray octants only (bits, as
    /// [`octant`]), for a scene that renders known views: the other
    /// planes' memory goes back at once, and later updates build the
    /// kept ones alone.
    pub fn keep_octants(&mut self, octants: u8) {
        let plane = self.plane_len();
        let mut slot = 0;
        for o in 0..8 {
            if let (Some(from), true) = (self.plane_slot(o), octants & (1 << o) != 0) {
                if !self.forward.is_empty() {
                    self.forward.copy_within(from * plane..(from + 1) * plane, slot * plane);
                }
                slot += 1;
            }
        }
        self.octants &= octants;
        self.forward.truncate(slot * plane);
        self.forward.shrink_to_fit();
    }
}

/// Every ray octant (see [`Occupancy::octants`]).
pub const ALL_OCTANTS: u8 = 0xff;

/// The octant of a ray direction given as steps (-1, 0, 1) per axis.
pub fn octant(step: [i32; 3]) -> u32 {
    (step[0] < 0) as u32 | ((step[1] < 0) as u32) << 1 | ((step[2] < 0) as u32) << 2
}

/// The steps (1 or -1 per axis) of an octant's rays.
fn octant_steps(octant: u32) -> [i64; 3] {
    [0, 1, 2].map(|a| if octant & (1 << a) != 0 { -1 } else { 1 })
}

/// The indices 0..n in sweep order for rays stepping `d`: the far end first.
fn order(n: usize, d: i64) -> Vec<usize> {
    if d > 0 {
        (0..n).rev().collect()
    } else {
        (0..n).collect()
    }
}

/// [`forward_cubes_into`] a new plane.
#[cfg(test)]
fn forward_cubes(holds_visible: &[bool], dims: [usize; 3], octant: u32) -> Vec<u8> {
    let mut out = vec![0u8; holds_visible.len()];
    forward_cubes_into(holds_visible, dims, octant, &mut out);
    out
}

/// For one octant, into `out` (whose old contents do not matter): the side
/// of the largest empty cube starting at each block and extending in the
/// octant's directions. A cube of side k + 1 at b is b with the cubes of
/// side k at its 7 neighbours ahead, so one sweep from the far corner gives
/// it: 1 + the least of those 7 (0 where occupied).
fn forward_cubes_into(holds_visible: &[bool], dims: [usize; 3], octant: u32, out: &mut [u8]) {
    let [nx, ny, nz] = dims;
    let cap = MAX_BLOCK_DISTANCE;
    let dir = octant_steps(octant);
    let (ys, zs) = (order(ny, dir[1]), order(nz, dir[2]));
    let xs = order(nx, dir[0]);
    // The neighbour ahead along an axis, if inside the grid.
    let ahead = |v: usize, a: usize, n: usize| -> Option<usize> {
        let w = v as i64 + dir[a];
        (w >= 0 && (w as usize) < n).then_some(w as usize)
    };
    // Per row: the least over the three rows ahead (y, z, both) of the block
    // and its neighbour ahead in x (6 of the 7 neighbours, vectorised);
    // then, along the row in sweep order, the 7th (the next block in x).
    let mut least_ahead = vec![cap; nx];
    for &z in &zs {
        for &y in &ys {
            least_ahead.fill(cap);
            let rows = [
                ahead(y, 1, ny).map(|y1| (y1, z)),
                ahead(z, 2, nz).map(|z1| (y, z1)),
                ahead(y, 1, ny).zip(ahead(z, 2, nz)),
            ];
            for (ry, rz) in rows.into_iter().flatten() {
                let row = &out[nx * (ry + ny * rz)..nx * (ry + ny * rz + 1)];
                least_ahead.iter_mut().zip(row).for_each(|(m, &v)| *m = (*m).min(v));
                // And the row's blocks one ahead in x.
                if dir[0] > 0 {
                    least_ahead[..nx - 1].iter_mut().zip(&row[1..]).for_each(|(m, &v)| *m = (*m).min(v));
                } else {
                    least_ahead[1..].iter_mut().zip(&row[..nx - 1]).for_each(|(m, &v)| *m = (*m).min(v));
                }
            }
            let at = nx * (y + ny * z);
            let (holds, row) = (&holds_visible[at..at + nx], &mut out[at..at + nx]);
            let mut next = cap; // the block ahead in x (none: no limit)
            for &x in &xs {
                next = if holds[x] { 0 } else { least_ahead[x].min(next).saturating_add(1).min(cap) };
                row[x] = next;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sweep, one block at a time over its 7 neighbours ahead: the
    /// definition the row-wise sweep must equal.
    fn forward_cubes_by_neighbours(holds_visible: &[bool], dims: [usize; 3], octant: u32) -> Vec<u8> {
        let [nx, ny, nz] = dims;
        let cap = MAX_BLOCK_DISTANCE;
        let mut out = vec![0u8; holds_visible.len()];
        let dir = octant_steps(octant);
        let (xs, ys, zs) = (order(nx, dir[0]), order(ny, dir[1]), order(nz, dir[2]));
        let at = |x: i64, y: i64, z: i64| -> Option<usize> {
            (x >= 0 && y >= 0 && z >= 0 && (x as usize) < nx && (y as usize) < ny && (z as usize) < nz)
                .then(|| x as usize + nx * (y as usize + ny * z as usize))
        };
        for &z in &zs {
            for &y in &ys {
                for &x in &xs {
                    let i = x + nx * (y + ny * z);
                    if holds_visible[i] {
                        continue; // out[i] stays 0
                    }
                    let mut least = cap;
                    for d in 1..8u32 {
                        let (dx, dy, dz) = ((d & 1) as i64, ((d >> 1) & 1) as i64, ((d >> 2) & 1) as i64);
                        if let Some(j) = at(x as i64 + dx * dir[0], y as i64 + dy * dir[1], z as i64 + dz * dir[2]) {
                            least = least.min(out[j]);
                        }
                    }
                    out[i] = least.saturating_add(1).min(cap);
                }
            }
        }
        out
    }

    #[test]
    fn the_row_sweep_equals_the_block_by_block_sweep() {
        // A pseudo-random grid with runs of empty blocks, odd sizes.
        let dims = [13, 7, 9];
        let mut seed = 12345u32;
        let holds: Vec<bool> = (0..dims.iter().product::<usize>())
            .map(|_| {
                seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                (seed >> 24) < 20
            })
            .collect();
        for octant in 0..8 {
            let fast = forward_cubes(&holds, dims, octant);
            assert_eq!(fast, forward_cubes_by_neighbours(&holds, dims, octant), "octant {octant}");
            assert!(fast.iter().any(|&d| d > 2), "octant {octant}: some cubes must be large");
        }
    }
}
