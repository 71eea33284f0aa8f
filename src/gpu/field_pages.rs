//! The smooth field as the GPU holds it: in pages of 8 x 8 x 8 cells.
//! Away from its surfaces a label map's field is exactly plus or minus one
//! half (see `surface::blur`), so most pages hold one value: those share
//! one page of it at the start of the pool, and only the others take a
//! page of their own. A whole-body field is a fifth of its dense size and
//! fits one storage binding, and the cell marks that the march reads at
//! every step are a bit each. A lookup is the same loads wherever it falls.
//! Lossless: every lookup gives the dense field's bits, so the CPU
//! reference (`trace.rs`, which reads [`SurfaceField`] as it is) and the
//! shader draw the same.
//!
//! Page `p` holds the voxels `8 p - 1` to `8 p + 7` along each axis (9, an
//! apron of one), so that all 8 corners of any cell of the page (cells
//! `8 p` to `8 p + 7`, corners `c - 1` and `c`) lie in it: the shader finds
//! a cell's page once and its corners at fixed offsets. Voxels beyond the
//! volume repeat the nearest face's (no cell inside reads them).
//!
//! The smooth normals take the same pages, in an atlas of 9 x 9 x 9 texel
//! pages (a 3D texture, as the normals were), where any is not zero; the
//! others share the atlas's first page, of zeros.

use crate::surface::{BandNormals, SurfaceField};
use rayon::prelude::*;

/// Cells a page a side, and its log2.
pub const PAGE: usize = 8;
pub const PAGE_SHIFT: u32 = 3;
/// Voxels a page a side (the cells' corners).
pub const SIDE: usize = PAGE + 1;
/// Values a page takes in the pool: `SIDE`^3, even, so that pages start on
/// a word.
pub const PAGE_VALUES: usize = (SIDE * SIDE * SIDE).next_multiple_of(2);
/// The values whose pages are shared: the field's plus and minus one half
/// (see `surface::mask_values`), whose pages start the pool.
const SHARED: [u16; 2] = [0x3800, 0xb800];
/// Bits per atlas coordinate in a normal entry.
const ATLAS_BITS: u32 = 10;

/// A smooth field in pages, as uploaded (see the module doc).
#[derive(Debug, Default)]
pub struct FieldPages {
    /// Pages per axis: `dims / 8 + 1`.
    pub pages: [usize; 3],
    /// In order: the cell marks of every layer (`mark_words` words a
    /// layer, one bit a voxel, rows of `row_words` words, x fastest: the
    /// mark of the cell whose lowest corner is that voxel), the page entries of every layer
    /// (where the page starts in the pool, in values), and one normal entry
    /// a page (its atlas page, `x | y << 10 | z << 20`).
    pub table: Vec<u32>,
    pub mark_words: usize,
    pub row_words: usize,
    /// The shared pages, then those of the other pages, [`PAGE_VALUES`]
    /// each (16-bit floats as bits, x fastest).
    pub pool: Vec<u16>,
    /// Pages per axis in the normal atlas, and its texels (x fastest).
    pub atlas_pages: [usize; 3],
    pub atlas: Vec<[i8; 2]>,
}

/// The voxels along one axis of page `p` (`8 p - 1` to `8 p + 7`), clamped
/// to the volume's `n`.
fn page_voxels(p: usize, n: usize) -> [usize; SIDE] {
    std::array::from_fn(|l| (PAGE * p + l).saturating_sub(1).min(n - 1))
}

/// Calls `f(offset, voxel index)` for each value of page `p`.
#[inline]
fn for_page(dims: [usize; 3], p: [usize; 3], mut f: impl FnMut(usize, usize)) {
    let [xs, ys, zs] = [0, 1, 2].map(|a| page_voxels(p[a], dims[a]));
    for (lz, &z) in zs.iter().enumerate() {
        for (ly, &y) in ys.iter().enumerate() {
            let row = dims[0] * (y + dims[1] * z);
            for (lx, &x) in xs.iter().enumerate() {
                f(lx + SIDE * (ly + SIDE * lz), row + x);
            }
        }
    }
}

/// Calls `f(page, offset)` for each place voxel `v` takes in the pages
/// (as their voxels are clamped: a voxel on a page's edge is in the next
/// page's apron too, and those on the volume's faces fill the places
/// beyond it).
fn for_places(dims: [usize; 3], pages: [usize; 3], v: [usize; 3], mut f: impl FnMut(usize, [usize; 3])) {
    let mut visit = |xs: &[(usize, usize)], ys: &[(usize, usize)], zs: &[(usize, usize)]| {
        for &(qz, lz) in zs {
            for &(qy, ly) in ys {
                for &(qx, lx) in xs {
                    f(qx + pages[0] * (qy + pages[1] * qz), [lx, ly, lz]);
                }
            }
        }
    };
    if (0..3).all(|a| v[a] > 0 && v[a] + 1 < dims[a]) {
        // Inside the volume: its place, and the apron of the page below.
        let axis = |a: usize| {
            let (page, offset) = ((v[a] + 1) >> PAGE_SHIFT, (v[a] + 1) & (PAGE - 1));
            if offset > 0 {
                ([(page, offset), (0, 0)], 1)
            } else {
                ([(page, 0), (page - 1, PAGE)], 2)
            }
        };
        let [(xs, nx), (ys, ny), (zs, nz)] = [0, 1, 2].map(axis);
        return visit(&xs[..nx], &ys[..ny], &zs[..nz]);
    }
    // On a face: the places of every page that clamps a voxel to it.
    let axis = |a: usize| {
        let (n, v) = (dims[a], v[a]);
        let first = ((v + 1) >> PAGE_SHIFT).saturating_sub(1);
        let last = if v + 1 == n { pages[a] - 1 } else { ((v + 1) >> PAGE_SHIFT).min(pages[a] - 1) };
        let mut places = Vec::new();
        for q in first..=last {
            for l in 0..SIDE {
                if (PAGE * q + l).saturating_sub(1).min(n - 1) == v {
                    places.push((q, l));
                }
            }
        }
        places
    };
    let [xs, ys, zs] = [0, 1, 2].map(axis);
    visit(&xs, &ys, &zs);
}

/// The index of the first voxel of page `p` (its voxels clamped).
fn page_start(dims: [usize; 3], p: [usize; 3]) -> usize {
    let [x, y, z] = [0, 1, 2].map(|a| page_span(p[a], dims[a]).start);
    x + dims[0] * (y + dims[1] * z)
}

/// The voxels of page `p` along an axis of `n`, clamped: a page's clamped
/// voxels repeat those of the volume's face, so its distinct voxels are
/// these along each axis.
fn page_span(p: usize, n: usize) -> std::ops::Range<usize> {
    (PAGE * p).saturating_sub(1)..(PAGE * p + PAGE).min(n)
}

/// Whether page `px`'s segment of `row` (see [`page_span`]) holds `value`
/// alone: interior pages' 8 voxels from `8 px` on read as two words of 4.
#[inline]
fn segment_is(row: &[u16], px: usize, value: u16) -> bool {
    let x = PAGE * px;
    if px == 0 || x + PAGE > row.len() {
        return row[page_span(px, row.len())].iter().fold(true, |all, &v| all & (v == value));
    }
    let four = |at: usize| {
        let s = &row[at..at + 4];
        s[0] as u64 | (s[1] as u64) << 16 | (s[2] as u64) << 32 | (s[3] as u64) << 48
    };
    let all = value as u64 * 0x0001_0001_0001_0001;
    (row[x - 1] == value) & (four(x) == all) & (four(x + 4) == all)
}

/// Calls `f` with the index of the first voxel of each voxel row of the
/// pages of page row `row` (y, then z).
fn page_rows(dims: [usize; 3], pages: [usize; 3], row: usize, mut f: impl FnMut(usize)) {
    let (py, pz) = (row % pages[1], row / pages[1]);
    for z in page_span(pz, dims[2]) {
        for y in page_span(py, dims[1]) {
            f(dims[0] * (y + dims[1] * z));
        }
    }
}

impl FieldPages {
    /// The pages of `field` for a volume of `dims`, its normal atlas no
    /// longer than `texture_limit` a side; `None` when it would be.
    pub fn build(field: &SurfaceField, dims: [usize; 3], texture_limit: usize) -> Option<Self> {
        let n: usize = dims.iter().product();
        let pages = dims.map(|d| d / PAGE + 1);
        let per_layer: usize = pages.iter().product();
        let layers = field.layers;
        let row_words = dims[0].div_ceil(32);
        let mark_words = row_words * dims[1] * dims[2];
        let values: &[u16] = bytemuck::cast_slice(&field.values);
        let mut table = vec![0u32; Self::table_bytes(dims, layers) as usize / 4];
        let (marks, entries) = table.split_at_mut(layers * mark_words);
        let (entries, normal_entries) = entries.split_at_mut(layers * per_layer);
        let layer = |k: usize| &values[k * n..(k + 1) * n];
        for (k, entries) in entries.chunks_mut(per_layer).enumerate() {
            shared_pages(layer(k), dims, pages, entries);
            marks_of(layer(k), dims, pages, entries, &mut marks[k * mark_words..(k + 1) * mark_words]);
        }
        let pool = pool_of(values, dims, pages, entries);
        let (atlas_pages, atlas) = normal_atlas(&field.normals, dims, pages, normal_entries, texture_limit)?;
        Some(Self { pages, table, mark_words, row_words, pool, atlas_pages, atlas })
    }

    /// The bytes of the page table of a field of `layers` layers for a
    /// `dims` volume.
    pub fn table_bytes(dims: [usize; 3], layers: usize) -> u64 {
        let mark_words = dims[0].div_ceil(32) * dims[1] * dims[2];
        let per_layer: usize = dims.map(|d| d / PAGE + 1).iter().product();
        4 * (layers * (mark_words + per_layer) + per_layer) as u64
    }

    /// Where the page entries start in [`FieldPages::table`], and the
    /// normal entries.
    pub fn entries_at(&self, layers: usize) -> (usize, usize) {
        let per_layer: usize = self.pages.iter().product();
        let at = layers * self.mark_words;
        (at, at + layers * per_layer)
    }

    /// The shader's `u.pages` and `u.page_table`.
    pub fn uniforms(&self, layers: usize) -> [[u32; 4]; 2] {
        let (entries, normals) = self.entries_at(layers);
        let per_layer = self.pages.iter().product::<usize>() as u32;
        [
            [self.pages[0] as u32, self.pages[1] as u32, per_layer, self.mark_words as u32],
            [entries as u32, normals as u32, self.row_words as u32, 0],
        ]
    }

    /// The page of cell `c` (0 to dims per axis), as the shader's
    /// `page_of`, and the offset of the cell's lowest corner in it.
    pub fn page_of(&self, c: [usize; 3]) -> (usize, usize) {
        let p = c.map(|v| v >> PAGE_SHIFT);
        let l = c.map(|v| v & (PAGE - 1));
        (p[0] + self.pages[0] * (p[1] + self.pages[1] * p[2]), l[0] + SIDE * (l[1] + SIDE * l[2]))
    }

    /// The bits of the field of `layer` at corner `offset` from the
    /// lowest of cell `c`'s page (as the shader's `page_bits`).
    pub fn bits(&self, layers: usize, layer: usize, c: [usize; 3], offset: usize) -> u16 {
        let (page, lowest) = self.page_of(c);
        let per_layer: usize = self.pages.iter().product();
        let entry = self.table[self.entries_at(layers).0 + layer * per_layer + page];
        self.pool[entry as usize + lowest + offset]
    }

    /// The mark of the cell whose lowest corner is voxel `v` (as the
    /// shader's `cell_may_hold_surface`), in a volume `ny` rows high.
    pub fn marked(&self, layer: usize, v: [usize; 3], ny: usize) -> bool {
        let word = (v[1] + ny * v[2]) * self.row_words + v[0] / 32;
        self.table[layer * self.mark_words + word] >> (v[0] % 32) & 1 == 1
    }

    /// The normal at corner `offset` from the lowest of cell `c`'s page.
    pub fn normal(&self, layers: usize, c: [usize; 3], offset: usize) -> [i8; 2] {
        let (page, lowest) = self.page_of(c);
        let entry = self.table[self.entries_at(layers).1 + page];
        let mask = (1 << ATLAS_BITS) - 1;
        let at = [entry & mask, entry >> ATLAS_BITS & mask, entry >> (2 * ATLAS_BITS)].map(|a| a as usize * SIDE);
        let l = lowest + offset;
        let t = [at[0] + l % SIDE, at[1] + (l / SIDE) % SIDE, at[2] + l / (SIDE * SIDE)];
        let [w, h, _] = self.atlas_pages.map(|a| a * SIDE);
        self.atlas[t[0] + w * (t[1] + h * t[2])]
    }

    /// The atlas texture's size in texels (at least one page).
    pub fn atlas_texels(&self) -> [usize; 3] {
        self.atlas_pages.map(|a| a * SIDE)
    }
}

/// A page table entry still to be given its own place in the pool.
const VARIES: u32 = u32::MAX;

/// The entries of one layer's pages (`layer`, its values): the shared
/// page of a page's one value, or [`VARIES`].
fn shared_pages(layer: &[u16], dims: [usize; 3], pages: [usize; 3], entries: &mut [u32]) {
    let nx = dims[0];
    entries.par_chunks_mut(pages[0]).enumerate().for_each(|(row, entries)| {
        // The value each page may hold alone.
        for (px, entry) in entries.iter_mut().enumerate() {
            *entry = layer[page_start(dims, [px, row % pages[1], row / pages[1]])] as u32;
        }
        page_rows(dims, pages, row, |at| {
            let row = &layer[at..at + nx];
            for (px, entry) in entries.iter_mut().enumerate() {
                if *entry != VARIES && !segment_is(row, px, *entry as u16) {
                    *entry = VARIES;
                }
            }
        });
        for entry in entries.iter_mut() {
            *entry = match SHARED.iter().position(|&v| v as u32 == *entry) {
                Some(k) => (k * PAGE_VALUES) as u32,
                None => VARIES,
            };
        }
    });
}

/// One layer's cell marks (`marks`, rows of words), given its page
/// `entries` from [`shared_pages`]: none in a shared page (its values' low
/// bits are clear), so only the voxels of the others are read, each in the
/// page whose cells it is the lowest corner of.
fn marks_of(layer: &[u16], dims: [usize; 3], pages: [usize; 3], entries: &[u32], marks: &mut [u32]) {
    let nx = dims[0];
    let is_shared = |entry: u32| (entry as usize) < SHARED.len() * PAGE_VALUES;
    marks.par_chunks_mut(nx.div_ceil(32).max(1)).enumerate().for_each(|(row, words)| {
        let (y, z) = (row % dims[1], row / dims[1]);
        let page_row = pages[0] * ((y + 1) / PAGE + pages[1] * ((z + 1) / PAGE));
        let voxels = &layer[nx * row..nx * (row + 1)];
        for px in (0..pages[0]).filter(|&px| !is_shared(entries[page_row + px])) {
            for x in (PAGE * px).saturating_sub(1)..(PAGE * px + PAGE - 1).min(nx) {
                words[x / 32] |= ((voxels[x] & 1) as u32) << (x % 32);
            }
        }
    });
}

/// The pool: the shared pages, then a place for each page of `entries`
/// (every layer's, from [`shared_pages`]) that [`VARIES`], which its entry
/// is given.
fn pool_of(values: &[u16], dims: [usize; 3], pages: [usize; 3], entries: &mut [u32]) -> Vec<u16> {
    let n: usize = dims.iter().product();
    let per_layer: usize = pages.iter().product();
    let varying: Vec<usize> = (0..entries.len()).filter(|&e| entries[e] == VARIES).collect();
    let shared = SHARED.len() * PAGE_VALUES;
    for (slot, &e) in varying.iter().enumerate() {
        entries[e] = (shared + slot * PAGE_VALUES) as u32;
    }
    let mut pool = vec![0u16; shared + varying.len() * PAGE_VALUES];
    let (shared_pages, own) = pool.split_at_mut(shared);
    for (page, value) in shared_pages.chunks_mut(PAGE_VALUES).zip(SHARED) {
        page.fill(value);
    }
    let page_of = |i: usize| [i % pages[0], (i / pages[0]) % pages[1], i / (pages[0] * pages[1])];
    own.par_chunks_mut(PAGE_VALUES).zip(&varying).for_each(|(out, &e)| {
        let layer = &values[(e / per_layer) * n..];
        for_page(dims, page_of(e % per_layer), |o, i| out[o] = layer[i]);
    });
    pool
}

/// The normals' atlas (its pages per axis and texels) and each page's
/// `entries`: atlas page 0 is the zeros that pages without normals share;
/// `None` when it would be longer than `texture_limit` a side.
fn normal_atlas(
    normals: &BandNormals,
    dims: [usize; 3],
    pages: [usize; 3],
    entries: &mut [u32],
    texture_limit: usize,
) -> Option<([usize; 3], Vec<[i8; 2]>)> {
    let voxel_at = |i: usize| [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])];
    let mut has_normals = vec![false; entries.len()];
    for (i, _) in normals.iter() {
        for_places(dims, pages, voxel_at(i), |page, _| has_normals[page] = true);
    }
    let with: Vec<usize> = (0..entries.len()).filter(|&e| has_normals[e]).collect();
    let atlas_pages = atlas_shape(with.len() + 1, texture_limit)?;
    let [ax, ay, _] = atlas_pages;
    for (slot, &e) in (1..).zip(&with) {
        let at = [slot % ax, (slot / ax) % ay, slot / (ax * ay)];
        entries[e] = (at[0] | at[1] << ATLAS_BITS | at[2] << (2 * ATLAS_BITS)) as u32;
    }
    let [w, h, d] = atlas_pages.map(|a| a * SIDE);
    let mut atlas = vec![[0i8; 2]; w * h * d];
    for (i, code) in normals.iter() {
        for_places(dims, pages, voxel_at(i), |page, l| {
            let e = entries[page] as usize;
            let mask = (1 << ATLAS_BITS) - 1;
            let at = [e & mask, e >> ATLAS_BITS & mask, e >> (2 * ATLAS_BITS)];
            let t = [0, 1, 2].map(|a| SIDE * at[a] + l[a]);
            atlas[t[0] + w * (t[1] + h * t[2])] = code;
        });
    }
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

/// The 8 corners' offsets from a cell's lowest corner in its page, corner
/// `i` at `(i & 1, i >> 1 & 1, i >> 2 & 1)`.
pub const CORNER_OFFSETS: [usize; 8] =
    [0, 1, SIDE, SIDE + 1, SIDE * SIDE, SIDE * SIDE + 1, SIDE * SIDE + SIDE, SIDE * SIDE + SIDE + 1];

/// A word of zeros: the page table of a scene without a smooth field.
pub fn no_pages() -> FieldPages {
    FieldPages { table: vec![0], atlas_pages: [1; 3], atlas: vec![[0; 2]; SIDE * SIDE * SIDE], ..Default::default() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::labels::LabelVolume;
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

    /// Every cell's corners, marks and normals read through the pages
    /// equal the dense field's, in one layer and in two.
    #[test]
    fn the_pages_give_every_cell_the_dense_fields_corners_marks_and_normals() {
        let lv = labels();
        let dims = lv.dims.as_array();
        let spacing = [0.8, 0.8, 2.0];
        let one = label_field(&lv, &[false, true, true], spacing, 1.0);
        let two = layered_field(&lv, &[0, 0, 1], 2, |members| label_field(&lv, members, spacing, 1.0));
        for field in [one, two] {
            let layers = field.layers;
            let pages = FieldPages::build(&field, dims, 64).unwrap();
            let n: usize = dims.iter().product();
            let mut shared = 0;
            for k in 0..layers {
                for i in 0..n {
                    let marked = field.values[k * n + i].to_bits() & 1 == 1;
                    let v = [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])];
                    assert_eq!(pages.marked(k, v, dims[1]), marked, "layer {k}: the mark of voxel {v:?}");
                }
                for cz in 1..dims[2] {
                    for cy in 1..dims[1] {
                        for cx in 1..dims[0] {
                            for (corner, &offset) in CORNER_OFFSETS.iter().enumerate() {
                                let v = [cx - 1 + (corner & 1), cy - 1 + (corner >> 1 & 1), cz - 1 + (corner >> 2)];
                                let i = v[0] + dims[0] * (v[1] + dims[1] * v[2]);
                                let c = [cx, cy, cz];
                                assert_eq!(
                                    pages.bits(layers, k, c, offset),
                                    field.values[k * n + i].to_bits(),
                                    "layer {k}, cell {c:?}, corner {corner}"
                                );
                                assert_eq!(
                                    pages.normal(layers, c, offset),
                                    field.normals.get(i),
                                    "cell {c:?}, corner {corner}"
                                );
                            }
                        }
                    }
                }
                let (at, _) = pages.entries_at(layers);
                let per_layer: usize = pages.pages.iter().product();
                shared += pages.table[at + k * per_layer..at + (k + 1) * per_layer]
                    .iter()
                    .filter(|&&e| (e as usize) < SHARED.len() * PAGE_VALUES)
                    .count();
            }
            // Voxels at the low faces are the corners of cell 0's page
            // too (cell 0 reads them as field_at does: clamped).
            for k in 0..layers {
                for v in [[0usize, 0, 0], [40, 17, 10], [0, 17, 3], [40, 0, 10]] {
                    let c = v.map(|x| x + 1);
                    let i = v[0] + dims[0] * (v[1] + dims[1] * v[2]);
                    assert_eq!(pages.bits(layers, k, c, 0), field.values[k * n + i].to_bits(), "voxel {v:?}");
                }
            }
            assert!(shared > 0, "{layers} layers: some pages must be shared");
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
