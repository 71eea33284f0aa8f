//! Empty-space skipping: how far each block of the volume is from a block
//! holding a visible object.
//!
//! Per block (2^BLOCK_SHIFT voxels a side) the set of labels it holds is
//! recorded once per volume. From those sets and the current visibility we
//! derive, cheaply, the Chebyshev distance in blocks from every block to the
//! nearest block with a visible label (0 for such a block, capped at
//! MAX_BLOCK_DISTANCE) and the bounding box of the visible objects. A ray in
//! a block at distance d > 0 may jump to the exit of the cube of blocks of
//! radius d - 1 around it: every voxel in that cube is empty.

use crate::labels::{LabelStats, LabelVolume};
use rayon::prelude::*;

pub const BLOCK_SHIFT: u32 = 1;
/// Distances are stored in a byte and capped here (blocks).
pub const MAX_BLOCK_DISTANCE: u8 = 16;

/// Block distances and the visible bounding box.
#[derive(Clone, Debug)]
pub struct Occupancy {
    pub block_dims: [usize; 3],
    /// Labels held by each block: `block_labels[block_start[b]..block_start[b + 1]]`.
    block_start: Vec<u32>,
    block_labels: Vec<u16>,
    /// Per label, its bounding box (inclusive), if present.
    label_boxes: Vec<Option<([i32; 3], [i32; 3])>>,
    /// Per block, Chebyshev distance (blocks) to the nearest block holding a
    /// visible object: 0 for such a block.
    pub distance: Vec<u8>,
    /// Bounding box of the visible objects: min inclusive, max exclusive.
    pub visible_box: Option<([i32; 3], [i32; 3])>,
}

fn blocks(n: usize, shift: u32) -> usize {
    (n + (1 << shift) - 1) >> shift
}

impl Occupancy {
    pub fn build(lv: &LabelVolume, stats: &[LabelStats], visible: &[bool]) -> Self {
        let d = lv.dims;
        let b = 1usize << BLOCK_SHIFT;
        let block_dims = [blocks(d.nx, BLOCK_SHIFT), blocks(d.ny, BLOCK_SHIFT), blocks(d.nz, BLOCK_SHIFT)];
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
                            for &l in &lv.labels[at + x0..at + x1] {
                                if l != 0 && !labels[start..].contains(&l) {
                                    labels.push(l);
                                }
                            }
                        }
                    }
                    counts.push((labels.len() - start) as u32);
                }
                (counts, labels)
            })
            .collect();
        let mut block_start = Vec::with_capacity(bx * by * bz + 1);
        let mut block_labels = Vec::new();
        let mut total = 0u32;
        for (counts, labels) in rows {
            for c in counts {
                block_start.push(total);
                total += c;
            }
            block_labels.extend(labels);
        }
        block_start.push(total);
        let label_boxes =
            stats.iter().map(|s| (s.count > 0).then(|| (s.min.map(|v| v as i32), s.max.map(|v| v as i32)))).collect();
        let mut occ =
            Self { block_dims, block_start, block_labels, label_boxes, distance: Vec::new(), visible_box: None };
        occ.update(visible);
        occ
    }

    /// Rebuilds the block distances and the visible box for new visibility
    /// (`visible[label]`).
    pub fn update(&mut self, visible: &[bool]) {
        let is_vis = |l: u16| visible.get(l as usize).copied().unwrap_or(false);
        let n_blocks = self.block_dims.iter().product::<usize>();
        let far = MAX_BLOCK_DISTANCE;
        let occupied: Vec<u8> = (0..n_blocks)
            .into_par_iter()
            .map(|b| {
                let set = &self.block_labels[self.block_start[b] as usize..self.block_start[b + 1] as usize];
                if set.iter().any(|&l| is_vis(l)) {
                    0
                } else {
                    far
                }
            })
            .collect();
        self.distance = chebyshev_distance(occupied, self.block_dims, far);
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

    /// Distance of block `b` (block coordinates, in range).
    #[inline]
    pub fn distance_at(&self, b: [i32; 3]) -> u8 {
        self.distance[b[0] as usize + self.block_dims[0] * (b[1] as usize + self.block_dims[1] * b[2] as usize)]
    }
}

/// Chebyshev (L-infinity) distance transform of a grid whose cells are 0
/// (occupied) or `cap`, capped at `cap`: one windowed min-of-max pass per
/// axis, which is exact because the L-infinity distance separates.
fn chebyshev_distance(mut grid: Vec<u8>, dims: [usize; 3], cap: u8) -> Vec<u8> {
    let [nx, ny, nz] = dims;
    let strides = [1, nx, nx * ny];
    for axis in 0..3 {
        let (n, stride) = (dims[axis], strides[axis]);
        let src = grid.clone();
        // Lines along `axis`: start index of each.
        let starts: Vec<usize> = (0..nz)
            .flat_map(|z| (0..ny).flat_map(move |y| (0..nx).map(move |x| (x, y, z))))
            .filter(|&(x, y, z)| [x, y, z][axis] == 0)
            .map(|(x, y, z)| x + nx * (y + ny * z))
            .collect();
        let out: Vec<(usize, Vec<u8>)> = starts
            .par_iter()
            .map(|&start| {
                let line: Vec<u8> = (0..n).map(|i| src[start + i * stride]).collect();
                let mut res = line.clone();
                for (i, r) in res.iter_mut().enumerate() {
                    for k in 1..(*r as usize).min(n) {
                        let lo = i.checked_sub(k).map(|j| line[j]);
                        let hi = line.get(i + k).copied();
                        let best = lo.into_iter().chain(hi).min();
                        if let Some(m) = best {
                            let cand = m.max(k as u8);
                            if cand < *r {
                                *r = cand;
                            }
                        }
                        if k as u8 >= *r {
                            break;
                        }
                    }
                }
                (start, res)
            })
            .collect();
        for (start, res) in out {
            for (i, v) in res.into_iter().enumerate() {
                grid[start + i * stride] = v;
            }
        }
    }
    let _ = cap;
    grid
}
