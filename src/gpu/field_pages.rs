//! The smooth field as the GPU holds it: its pages as the CPU holds them
//! (`surface::pages`: the pool, the cell marks and the page entries),
//! and one more entry a page for the smooth normals, which take the same
//! pages, 16 bits a normal (the octahedral code's bytes), where any is not
//! zero; the others share one page of zeros. The normals' pool is a
//! storage buffer of its own, or, where it is over the binding limit, goes
//! on after the field's pool (whose parts then split it): a field split
//! across bindings costs its frames 30 % more, which a whole-body field
//! would pay for its normals alone. A corner's normal is then the
//! same buffer loads as its value, which on a software implementation
//! cost half of a 3D texture's. The CPU reference (`trace`) reads the
//! same pages and the band's normals, so the shader and it draw the same.

use crate::surface::pages::{for_places, FieldPages, PAGE, PAGE_VALUES, SIDE};
use crate::surface::{BandNormals, SurfaceField};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// The smooth normals in pages (see the module doc).
#[derive(Debug, Default)]
pub struct NormalPages {
    /// Per page of the field, where its normals' page starts in the buffer
    /// that holds them, in values (from `base` on).
    pub entries: Vec<u32>,
    /// The normals' pages: the zeros, then one a page with any normal,
    /// [`PAGE_VALUES`] codes each (`x` in the low byte, `y` in the high).
    pub pool: Vec<u16>,
    /// Where the pool starts in its buffer (in values): 0 in a buffer of
    /// its own, the field pool's length after it.
    pub base: usize,
}

impl NormalPages {
    /// The pages of `field`'s normals for a volume of `dims`, in a buffer
    /// of their own.
    pub fn build(field: &SurfaceField, dims: [usize; 3]) -> Self {
        let pages = field.pages.pages;
        let mut entries = vec![0u32; pages.iter().product()];
        let pool = normal_pool(&field.normals, dims, pages, &mut entries);
        Self { entries, pool, base: 0 }
    }

    /// Whether the pages are in a buffer of their own.
    pub fn apart(&self) -> bool {
        self.base == 0
    }

    /// The same pages, to go on after `values` values (the field's pool,
    /// which is never empty).
    pub fn after(mut self, values: usize) -> Self {
        let by = values - self.base;
        self.entries.iter_mut().for_each(|e| *e += by as u32);
        self.base = values;
        self
    }

    /// The normal at corner `offset` from the lowest of cell `c`'s page
    /// (`pages`: the field's), as the shader's `normal_bits` reads it.
    pub fn normal(&self, pages: &FieldPages, c: [usize; 3], offset: usize) -> [i8; 2] {
        let (page, lowest) = pages.page_of(c);
        let at = self.entries[page] as usize - self.base;
        let code = self.pool[at + lowest + offset];
        [code as u8 as i8, (code >> 8) as u8 as i8]
    }
}

/// The bytes of the GPU's page table of a field of `layers` layers for a
/// `dims` volume: the field's table, then the normal entries.
pub fn table_bytes(dims: [usize; 3], layers: usize) -> u64 {
    let mark_words = dims[0].div_ceil(32) * dims[1] * dims[2];
    let per_layer: usize = dims.map(|d| d / PAGE + 1).iter().product();
    4 * (layers * (mark_words + per_layer) + per_layer) as u64
}

/// The shader's `u.pages` and `u.table_at` for `pages`, whose table the
/// normal entries follow.
pub fn uniforms(pages: &FieldPages) -> [[u32; 4]; 2] {
    let entries = pages.entries_at();
    let per_layer = pages.per_layer();
    [
        [pages.pages[0] as u32, pages.pages[1] as u32, per_layer as u32, pages.mark_words as u32],
        [entries as u32, (entries + pages.layers * per_layer) as u32, pages.row_words as u32, 0],
    ]
}

/// The normals' pages (page 0: the zeros that pages without normals
/// share) and each field page's `entries` in them (zeros on the way in,
/// which the pages without normals keep). In parallel by rows of
/// pages (along z): a row's pages are a run of the normals' pages, whose
/// voxels are a run of the band's.
fn normal_pool(normals: &BandNormals, dims: [usize; 3], pages: [usize; 3], entries: &mut [u32]) -> Vec<u16> {
    let voxel_at = |i: usize| [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])];
    let has_normals: Vec<AtomicBool> = (0..entries.len()).map(|_| AtomicBool::new(false)).collect();
    normals.voxels.par_iter().for_each(|&i| {
        for_places(dims, pages, voxel_at(i), |page, _| has_normals[page].store(true, Ordering::Relaxed));
    });
    let with: Vec<usize> = (0..entries.len()).filter(|&e| has_normals[e].load(Ordering::Relaxed)).collect();
    for (slot, &e) in (1..).zip(&with) {
        entries[e] = (slot * PAGE_VALUES) as u32;
    }
    let mut pool = vec![0u16; (with.len() + 1) * PAGE_VALUES];
    // The pool's pages per row of pages (the zeros' page first).
    let per_row = pages[0] * pages[1];
    let mut rows: Vec<(usize, &mut [u16])> = Vec::new();
    let mut rest = &mut pool[PAGE_VALUES..];
    let mut first = 0;
    while first < with.len() {
        let row = with[first] / per_row;
        let end = first + with[first..].partition_point(|&e| e / per_row == row);
        let (here, next) = rest.split_at_mut((end - first) * PAGE_VALUES);
        rows.push((row, here));
        rest = next;
        first = end;
    }
    let entries = &*entries;
    let plane = dims[0] * dims[1];
    rows.into_par_iter().for_each(|(row, codes)| {
        let base = entries[with[with.partition_point(|&e| e < row * per_row)]] as usize;
        // The row's voxels' slices (each page's and its apron's).
        let z0 = (PAGE * row).saturating_sub(1);
        let z1 = PAGE * (row + 1);
        let from = normals.voxels.partition_point(|&i| i < z0 * plane);
        let to = normals.voxels.partition_point(|&i| i < z1 * plane);
        for (&i, &code) in normals.voxels[from..to].iter().zip(&normals.codes[from..to]) {
            for_places(dims, pages, voxel_at(i), |page, l| {
                let e = entries[page] as usize;
                if page / per_row == row && e != 0 {
                    let bits = code[0] as u8 as u16 | (code[1] as u8 as u16) << 8;
                    codes[e - base + l[0] + SIDE * (l[1] + SIDE * l[2])] = bits;
                }
            });
        }
    });
    pool
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::labels::LabelVolume;
    use crate::surface::pages::CORNER_OFFSETS;
    use crate::surface::{label_field, layered_field};
    use crate::volume::Dims;

    /// A 41 x 18 x 11 map (sides not whole pages) with a ball cut by the
    /// volume's face, a plate one voxel thin and a second label touching
    /// the ball, and room beyond them for pages of one value.
    fn labels() -> LabelVolume {
        let dims = [41usize, 18, 11];
        let mut labels = vec![0u8; dims.iter().product()];
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let i = x + dims[0] * (y + dims[1] * z);
                    let d2 = (x as f32 - 5.0).powi(2) + (y as f32 - 8.0).powi(2) + (z as f32 - 1.0).powi(2);
                    if d2 < 20.0 {
                        labels[i] = 1;
                    } else if (x == 14 && y > 2 && y < 15) || (x > 9 && x < 13 && y < 6) {
                        labels[i] = 2;
                    }
                }
            }
        }
        LabelVolume::from_bytes(Dims::new(dims[0], dims[1], dims[2]), [0.8, 0.8, 2.0], labels)
    }

    /// Every cell's corners' normals read through the pages are the band's,
    /// in one layer and in two, and pages without normals share the zeros.
    #[test]
    fn the_pages_give_every_cell_the_bands_normals() {
        let lv = labels();
        let dims = lv.dims.as_array();
        let spacing = [0.8, 0.8, 2.0];
        let one = label_field(&lv, &[false, true, true], spacing, 1.0);
        let two = layered_field(&lv, &[0, 0, 1], 2, |members| label_field(&lv, members, spacing, 1.0));
        for field in [one, two] {
            assert!(!field.normals.is_empty());
            let apart = NormalPages::build(&field, dims);
            let after = NormalPages::build(&field, dims).after(field.pages.pool.len());
            assert_eq!(after.pool, apart.pool);
            assert!(after
                .entries
                .iter()
                .zip(&apart.entries)
                .all(|(&a, &b)| a as usize == b as usize + field.pages.pool.len()));
            let normals = after;
            for cz in 1..dims[2] {
                for cy in 1..dims[1] {
                    for cx in 1..dims[0] {
                        for (corner, &offset) in CORNER_OFFSETS.iter().enumerate() {
                            let v = [cx - 1 + (corner & 1), cy - 1 + (corner >> 1 & 1), cz - 1 + (corner >> 2)];
                            let i = v[0] + dims[0] * (v[1] + dims[1] * v[2]);
                            let c = [cx, cy, cz];
                            assert_eq!(
                                normals.normal(&field.pages, c, offset),
                                field.normals.get(i),
                                "cell {c:?}, corner {corner}"
                            );
                        }
                    }
                }
            }
            let zeros = normals.entries.iter().filter(|&&e| e as usize == field.pages.pool.len()).count();
            assert!(zeros > 0 && zeros < normals.entries.len(), "{zeros} pages without normals");
            assert_eq!(normals.pool.len(), (normals.entries.len() - zeros + 1) * PAGE_VALUES);
        }
    }
}
