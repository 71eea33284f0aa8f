//! Empty-space skipping: which blocks of the volume hold a visible object.
//!
//! Per fine block (2^FINE_SHIFT voxels a side) the set of labels it holds is
//! recorded once per volume; when visibility changes, the two occupancy
//! levels (fine, and coarse blocks of 2^COARSE_SHIFT voxels) and the bounding
//! box of the visible objects are rebuilt from those sets, which is cheap.

use crate::labels::{LabelStats, LabelVolume};
use rayon::prelude::*;

pub const FINE_SHIFT: u32 = 2;
pub const COARSE_SHIFT: u32 = 4;

/// Occupancy grids and the visible bounding box.
#[derive(Clone, Debug)]
pub struct Occupancy {
    pub fine_dims: [usize; 3],
    pub coarse_dims: [usize; 3],
    /// Labels held by each fine block: `block_labels[block_start[b]..block_start[b + 1]]`.
    block_start: Vec<u32>,
    block_labels: Vec<u16>,
    /// Per label, its bounding box (inclusive), if present.
    label_boxes: Vec<Option<([i32; 3], [i32; 3])>>,
    /// 1 where a fine block holds a visible object.
    pub fine: Vec<u8>,
    /// 1 where a coarse block holds a visible object.
    pub coarse: Vec<u8>,
    /// Bounding box of the visible objects: min inclusive, max exclusive.
    pub visible_box: Option<([i32; 3], [i32; 3])>,
}

fn blocks(n: usize, shift: u32) -> usize {
    (n + (1 << shift) - 1) >> shift
}

impl Occupancy {
    pub fn build(lv: &LabelVolume, stats: &[LabelStats], visible: &[bool]) -> Self {
        let d = lv.dims;
        let b = 1usize << FINE_SHIFT;
        let fine_dims = [
            blocks(d.nx, FINE_SHIFT),
            blocks(d.ny, FINE_SHIFT),
            blocks(d.nz, FINE_SHIFT),
        ];
        let coarse_dims = [
            blocks(d.nx, COARSE_SHIFT),
            blocks(d.ny, COARSE_SHIFT),
            blocks(d.nz, COARSE_SHIFT),
        ];
        // One slab of fine blocks per task; each block's label set is tiny.
        let per_slab: Vec<Vec<Vec<u16>>> = (0..fine_dims[2])
            .into_par_iter()
            .map(|bz| {
                let mut sets = vec![Vec::<u16>::new(); fine_dims[0] * fine_dims[1]];
                for z in bz * b..((bz + 1) * b).min(d.nz) {
                    for y in 0..d.ny {
                        let row = &lv.labels[d.index(0, y, z)..d.index(0, y, z) + d.nx];
                        let set_row = (y >> FINE_SHIFT) * fine_dims[0];
                        let mut prev = (usize::MAX, u16::MAX);
                        for (x, &l) in row.iter().enumerate() {
                            let bi = set_row + (x >> FINE_SHIFT);
                            if l == 0 || prev == (bi, l) {
                                continue;
                            }
                            prev = (bi, l);
                            let set = &mut sets[bi];
                            if !set.contains(&l) {
                                set.push(l);
                            }
                        }
                    }
                }
                sets
            })
            .collect();
        let mut block_start = Vec::with_capacity(fine_dims.iter().product::<usize>() + 1);
        let mut block_labels = Vec::new();
        for sets in per_slab {
            for set in sets {
                block_start.push(block_labels.len() as u32);
                block_labels.extend(set);
            }
        }
        block_start.push(block_labels.len() as u32);
        let label_boxes = stats
            .iter()
            .map(|s| (s.count > 0).then(|| (s.min.map(|v| v as i32), s.max.map(|v| v as i32))))
            .collect();
        let mut occ = Self {
            fine_dims,
            coarse_dims,
            block_start,
            block_labels,
            label_boxes,
            fine: Vec::new(),
            coarse: Vec::new(),
            visible_box: None,
        };
        occ.update(visible);
        occ
    }

    /// Rebuilds the occupancy levels and visible box for new visibility
    /// (`visible[label]`).
    pub fn update(&mut self, visible: &[bool]) {
        let is_vis = |l: u16| visible.get(l as usize).copied().unwrap_or(false);
        let n_fine = self.fine_dims.iter().product::<usize>();
        self.fine = (0..n_fine)
            .into_par_iter()
            .map(|b| {
                let set = &self.block_labels
                    [self.block_start[b] as usize..self.block_start[b + 1] as usize];
                set.iter().any(|&l| is_vis(l)) as u8
            })
            .collect();
        let [cx, cy, cz] = self.coarse_dims;
        let [fx, fy, _] = self.fine_dims;
        let ratio = COARSE_SHIFT - FINE_SHIFT;
        let mut coarse = vec![0u8; cx * cy * cz];
        for (b, &o) in self.fine.iter().enumerate() {
            if o != 0 {
                let (x, y, z) = (b % fx, (b / fx) % fy, b / (fx * fy));
                coarse[(x >> ratio) + cx * ((y >> ratio) + cy * (z >> ratio))] = 1;
            }
        }
        self.coarse = coarse;
        let mut bbox: Option<([i32; 3], [i32; 3])> = None;
        for (l, b) in self.label_boxes.iter().enumerate() {
            if let (Some((lo, hi)), true) = (b, l > 0 && is_vis(l as u16)) {
                let hi_ex = hi.map(|v| v + 1);
                bbox = Some(match bbox {
                    None => (*lo, hi_ex),
                    Some((a, c)) => (
                        [0, 1, 2].map(|i| a[i].min(lo[i])),
                        [0, 1, 2].map(|i| c[i].max(hi_ex[i])),
                    ),
                });
            }
        }
        self.visible_box = bbox;
    }

    #[inline]
    pub fn fine_at(&self, b: [i32; 3]) -> bool {
        self.fine[b[0] as usize
            + self.fine_dims[0] * (b[1] as usize + self.fine_dims[1] * b[2] as usize)]
            != 0
    }

    #[inline]
    pub fn coarse_at(&self, b: [i32; 3]) -> bool {
        self.coarse[b[0] as usize
            + self.coarse_dims[0] * (b[1] as usize + self.coarse_dims[1] * b[2] as usize)]
            != 0
    }
}
