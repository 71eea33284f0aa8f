//! The smooth field as the GPU holds it: its pages as the CPU holds them
//! (`surface::pages`: the pool, the cell marks and the page entries),
//! and one more entry a page for the smooth normals, which take the same
//! pages in an atlas of 9 x 9 x 9 texel pages (a 3D texture, as the voxel
//! normals are), where any is not zero; the others share the atlas's first
//! page, of zeros. The CPU reference (`trace.rs`) reads the same pages and
//! the band's normals, so the shader and it draw the same.

use crate::surface::pages::{for_places, FieldPages, PAGE, SIDE};
use crate::surface::{BandNormals, SurfaceField};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Bits per atlas coordinate in a normal entry.
const ATLAS_BITS: u32 = 10;

/// The smooth normals in pages (see the module doc).
#[derive(Debug, Default)]
pub struct NormalAtlas {
    /// Per page, its atlas page, `x | y << 10 | z << 20`.
    pub entries: Vec<u32>,
    /// Pages per axis in the atlas, and its texels (x fastest).
    pub pages: [usize; 3],
    pub texels: Vec<[i8; 2]>,
}

impl NormalAtlas {
    /// The atlas of `field`'s normals for a volume of `dims`, no longer
    /// than `texture_limit` a side; `None` when it would be.
    pub fn build(field: &SurfaceField, dims: [usize; 3], texture_limit: usize) -> Option<Self> {
        let pages = field.pages.pages;
        let mut entries = vec![0u32; pages.iter().product()];
        let (atlas_pages, texels) = normal_atlas(&field.normals, dims, pages, &mut entries, texture_limit)?;
        Some(Self { entries, pages: atlas_pages, texels })
    }

    /// The atlas texture's size in texels (at least one page).
    pub fn texels_per_axis(&self) -> [usize; 3] {
        self.pages.map(|a| a * SIDE)
    }

    /// The normal at corner `offset` from the lowest of cell `c`'s page
    /// (`pages`: the field's), as the shader's `normal_texel` reads it.
    pub fn normal(&self, pages: &FieldPages, c: [usize; 3], offset: usize) -> [i8; 2] {
        let (page, lowest) = pages.page_of(c);
        let entry = self.entries[page];
        let mask = (1 << ATLAS_BITS) - 1;
        let at = [entry & mask, entry >> ATLAS_BITS & mask, entry >> (2 * ATLAS_BITS)].map(|a| a as usize * SIDE);
        let l = lowest + offset;
        let t = [at[0] + l % SIDE, at[1] + (l / SIDE) % SIDE, at[2] + l / (SIDE * SIDE)];
        let [w, h, _] = self.texels_per_axis();
        self.texels[t[0] + w * (t[1] + h * t[2])]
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

/// The normals' atlas (its pages per axis and texels) and each page's
/// `entries`: atlas page 0 is the zeros that pages without normals share;
/// `None` when it would be longer than `texture_limit` a side. In parallel
/// by layers of atlas pages (along z): a layer's pages are a run of the
/// field's pages, whose voxels are a run of the band's.
fn normal_atlas(
    normals: &BandNormals,
    dims: [usize; 3],
    pages: [usize; 3],
    entries: &mut [u32],
    texture_limit: usize,
) -> Option<([usize; 3], Vec<[i8; 2]>)> {
    let voxel_at = |i: usize| [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])];
    let has_normals: Vec<AtomicBool> = (0..entries.len()).map(|_| AtomicBool::new(false)).collect();
    normals.voxels.par_iter().for_each(|&i| {
        for_places(dims, pages, voxel_at(i), |page, _| has_normals[page].store(true, Ordering::Relaxed));
    });
    let with: Vec<usize> = (0..entries.len()).filter(|&e| has_normals[e].load(Ordering::Relaxed)).collect();
    let atlas_pages = atlas_shape(with.len() + 1, texture_limit)?;
    let [ax, ay, _] = atlas_pages;
    for (slot, &e) in (1..).zip(&with) {
        let at = [slot % ax, (slot / ax) % ay, slot / (ax * ay)];
        entries[e] = (at[0] | at[1] << ATLAS_BITS | at[2] << (2 * ATLAS_BITS)) as u32;
    }
    let entries = &*entries;
    let [w, h, d] = atlas_pages.map(|a| a * SIDE);
    let mut atlas = vec![[0i8; 2]; w * h * d];
    let plane = dims[0] * dims[1];
    atlas.par_chunks_mut(w * h * SIDE).enumerate().for_each(|(layer, texels)| {
        // The field's pages with slots in this layer (slot 0 is the zeros).
        let slots = (layer * ax * ay).max(1)..((layer + 1) * ax * ay).min(with.len() + 1);
        if slots.is_empty() {
            return;
        }
        let (first, last) = (with[slots.start - 1], with[slots.end - 2]);
        // Their voxels' slices (each page's and its apron's).
        let z0 = (PAGE * (first / (pages[0] * pages[1]))).saturating_sub(1);
        let z1 = PAGE * (last / (pages[0] * pages[1]) + 1);
        let from = normals.voxels.partition_point(|&i| i < z0 * plane);
        let to = normals.voxels.partition_point(|&i| i < z1 * plane);
        for (&i, &code) in normals.voxels[from..to].iter().zip(&normals.codes[from..to]) {
            for_places(dims, pages, voxel_at(i), |page, l| {
                let e = entries[page] as usize;
                let mask = (1 << ATLAS_BITS) - 1;
                let at = [e & mask, e >> ATLAS_BITS & mask, e >> (2 * ATLAS_BITS)];
                if at[2] == layer {
                    let t = [SIDE * at[0] + l[0], SIDE * at[1] + l[1], l[2]];
                    texels[t[0] + w * (t[1] + h * t[2])] = code;
                }
            });
        }
    });
    Some((atlas_pages, atlas))
}

/// Atlas pages per axis for `count` pages, about a cube, none longer than
/// `texture_limit` texels (nor than an entry's coordinates hold); `None`
/// when they cannot fit.
fn atlas_shape(count: usize, texture_limit: usize) -> Option<[usize; 3]> {
    let cap = (texture_limit / SIDE).min(1 << ATLAS_BITS);
    if cap == 0 {
        return None;
    }
    let count = count.max(1);
    let x = ((count as f64).cbrt().ceil() as usize).clamp(1, cap);
    let y = ((count.div_ceil(x) as f64).sqrt().ceil() as usize).clamp(1, cap);
    let z = count.div_ceil(x * y);
    (z <= cap).then_some([x, y, z])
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

    /// Every cell's corners' normals read through the atlas are the band's,
    /// in one layer and in two, and pages without normals share the zeros.
    #[test]
    fn the_atlas_gives_every_cell_the_bands_normals() {
        let lv = labels();
        let dims = lv.dims.as_array();
        let spacing = [0.8, 0.8, 2.0];
        let one = label_field(&lv, &[false, true, true], spacing, 1.0);
        let two = layered_field(&lv, &[0, 0, 1], 2, |members| label_field(&lv, members, spacing, 1.0));
        for field in [one, two] {
            assert!(!field.normals.is_empty());
            let atlas = NormalAtlas::build(&field, dims, 64).unwrap();
            for cz in 1..dims[2] {
                for cy in 1..dims[1] {
                    for cx in 1..dims[0] {
                        for (corner, &offset) in CORNER_OFFSETS.iter().enumerate() {
                            let v = [cx - 1 + (corner & 1), cy - 1 + (corner >> 1 & 1), cz - 1 + (corner >> 2)];
                            let i = v[0] + dims[0] * (v[1] + dims[1] * v[2]);
                            let c = [cx, cy, cz];
                            assert_eq!(
                                atlas.normal(&field.pages, c, offset),
                                field.normals.get(i),
                                "cell {c:?}, corner {corner}"
                            );
                        }
                    }
                }
            }
            let zeros = atlas.entries.iter().filter(|&&e| e == 0).count();
            assert!(zeros > 0 && zeros < atlas.entries.len(), "{zeros} pages without normals");
        }
    }

    #[test]
    fn the_atlas_holds_its_pages_under_the_texture_limit() {
        for (count, limit) in [(0usize, 64usize), (1, 9), (7, 27), (42_000, 4096), (1000, 90)] {
            let [x, y, z] = atlas_shape(count, limit).unwrap();
            assert!(x * y * z >= count, "{count}");
            assert!([x, y, z].iter().all(|&a| a * SIDE <= limit), "{count} under {limit}: {x} {y} {z}");
        }
        assert_eq!(atlas_shape(1001, 90), None);
        assert_eq!(atlas_shape(1, 8), None);
    }
}
