//! The smooth field as it is held, on the CPU and on the GPU alike: in
//! pages of 8 x 8 x 8 cells. Away from its surfaces a label map's field is
//! exactly plus or minus one half (see `blur`), so most pages hold one
//! value: those share one page of it at the start of the pool, and only
//! the others take a page of their own. A whole-body field is a fifth of
//! its dense size, and the cell marks that the march reads at every step
//! are a bit each. A lookup is the same loads wherever it falls.
//!
//! Page `p` holds the voxels `8 p - 1` to `8 p + 7` along each axis (9, an
//! apron of one), so that all 8 corners of any cell of the page (cells
//! `8 p` to `8 p + 7`, corners `c - 1` and `c`) lie in it: the shader finds
//! a cell's page once and its corners at fixed offsets. Voxels beyond the
//! volume repeat the nearest face's (no cell inside reads them).
//!
//! A label map's field is made slab by slab of slices and never whole:
//! [`PageWriter`] takes each slab's values as they come and keeps its
//! pages, so the dense field (2 bytes a voxel) is never held. A field
//! made whole (from a scan) goes in through [`FieldPages::from_dense`], the
//! same writer. Either way every lookup gives the dense field's bits.
//! The GPU's copy adds the normals' pages (`gpu::field_pages`).

use crate::volume::Slices;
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
pub const SHARED: [u16; 2] = [0x3800, 0xb800];
/// The 8 corners' offsets from a cell's lowest corner in its page, corner
/// `i` at `(i & 1, i >> 1 & 1, i >> 2 & 1)`.
pub const CORNER_OFFSETS: [usize; 8] =
    [0, 1, SIDE, SIDE + 1, SIDE * SIDE, SIDE * SIDE + 1, SIDE * SIDE + SIDE, SIDE * SIDE + SIDE + 1];

/// A smooth field in pages (see the module doc).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FieldPages {
    /// Pages per axis: `dims / 8 + 1`.
    pub pages: [usize; 3],
    pub layers: usize,
    /// In order: the cell marks of every layer (`mark_words` words a
    /// layer, one bit a voxel, rows of `row_words` words, x fastest: the
    /// mark of the cell whose lowest corner is that voxel), then the page
    /// entries of every layer (where the page starts in the pool, in
    /// values).
    pub table: Vec<u32>,
    pub mark_words: usize,
    pub row_words: usize,
    /// The shared pages, then those of the other pages, [`PAGE_VALUES`]
    /// each (16-bit floats as bits, x fastest).
    pub pool: Vec<u16>,
}

impl FieldPages {
    /// The pages of `layers` layers of dense values (bits, layer after
    /// layer, marks in their lowest bits as `surface::mark_cells` sets
    /// them) of a `dims` volume.
    pub fn from_dense(values: &[u16], dims: [usize; 3], layers: usize) -> Self {
        let n: usize = dims.iter().product();
        let parts = (0..layers).map(|k| {
            let mut writer = PageWriter::new(dims);
            writer.write(&values[k * n..(k + 1) * n], 0);
            writer.finish()
        });
        Self::layered(parts.collect())
    }

    /// One field of the layers of `parts` (one layer each), in order.
    pub fn layered(mut parts: Vec<FieldPages>) -> Self {
        if parts.len() == 1 {
            return parts.pop().expect("one part");
        }
        assert!(parts.iter().all(|p| p.layers == 1), "layers of one layer each");
        let first = parts.first().expect("at least one layer");
        let (pages, mark_words, row_words) = (first.pages, first.mark_words, first.row_words);
        let per_layer: usize = pages.iter().product();
        let shared = SHARED.len() * PAGE_VALUES;
        let mut table = Vec::with_capacity(parts.len() * (mark_words + per_layer));
        for p in &parts {
            table.extend_from_slice(&p.table[..mark_words]);
        }
        let mut pool = first.pool[..shared].to_vec();
        for p in &parts {
            // Its own pages move up past those of the layers before.
            let by = (pool.len() - shared) as u32;
            let moved = |e: u32| if (e as usize) < shared { e } else { e + by };
            table.extend(p.table[mark_words..].iter().map(|&e| moved(e)));
            pool.extend_from_slice(&p.pool[shared..]);
        }
        Self { pages, layers: parts.len(), table, mark_words, row_words, pool }
    }

    /// Whether it holds nothing (released once on the GPU).
    pub fn is_empty(&self) -> bool {
        self.pool.is_empty()
    }

    /// Where the page entries start in [`FieldPages::table`].
    pub fn entries_at(&self) -> usize {
        self.layers * self.mark_words
    }

    /// Pages a layer.
    pub fn per_layer(&self) -> usize {
        self.pages.iter().product()
    }

    /// The page of cell `c` (0 to dims per axis), as the shader's
    /// `page_of`, and the offset of the cell's lowest corner in it.
    #[inline]
    pub fn page_of(&self, c: [usize; 3]) -> (usize, usize) {
        let p = c.map(|v| v >> PAGE_SHIFT);
        let l = c.map(|v| v & (PAGE - 1));
        (p[0] + self.pages[0] * (p[1] + self.pages[1] * p[2]), l[0] + SIDE * (l[1] + SIDE * l[2]))
    }

    /// The bits of the field of `layer` at corner `offset` from the
    /// lowest of cell `c`'s page (as the shader's `page_bits`).
    #[inline]
    pub fn bits(&self, layer: usize, c: [usize; 3], offset: usize) -> u16 {
        let (page, lowest) = self.page_of(c);
        let entry = self.table[self.entries_at() + layer * self.per_layer() + page];
        self.pool[entry as usize + lowest + offset]
    }

    /// The bits of the field of `layer` at voxel `v` (in the volume): the
    /// lowest corner of cell `v + 1`.
    #[inline]
    pub fn value(&self, layer: usize, v: [usize; 3]) -> u16 {
        self.bits(layer, v.map(|x| x + 1), 0)
    }

    /// The mark of the cell whose lowest corner is voxel `v` (as the
    /// shader's `cell_may_hold_surface`), in a volume `ny` rows high.
    #[inline]
    pub fn marked(&self, layer: usize, v: [usize; 3], ny: usize) -> bool {
        let word = (v[1] + ny * v[2]) * self.row_words + v[0] / 32;
        self.table[layer * self.mark_words + word] >> (v[0] % 32) & 1 == 1
    }

    /// The mark words of `layer`'s voxel row (y, z) of a volume `ny`
    /// rows high.
    #[inline]
    pub fn mark_row(&self, layer: usize, y: usize, z: usize, ny: usize) -> &[u32] {
        let at = layer * self.mark_words + (y + ny * z) * self.row_words;
        &self.table[at..at + self.row_words]
    }
}

/// Makes one layer's [`FieldPages`] from its values as they come, slab by
/// slab of slices (with their marks in the lowest bits): each page row
/// (the pages of one `p` along z) once its slices are all given.
pub struct PageWriter {
    dims: [usize; 3],
    pages: FieldPages,
    /// The page rows (along z) written.
    done: usize,
}

impl PageWriter {
    pub fn new(dims: [usize; 3]) -> Self {
        let pages = dims.map(|d| d / PAGE + 1);
        let row_words = dims[0].div_ceil(32);
        let mark_words = row_words * dims[1] * dims[2];
        let per_layer: usize = pages.iter().product();
        let mut pool = vec![0u16; SHARED.len() * PAGE_VALUES];
        for (page, value) in pool.chunks_mut(PAGE_VALUES).zip(SHARED) {
            page.fill(value);
        }
        let table = vec![0u32; mark_words + per_layer];
        Self { dims, pages: FieldPages { pages, layers: 1, table, mark_words, row_words, pool }, done: 0 }
    }

    /// Takes the values (bits) of the slices from `z0` on, which must
    /// start no later than the first slice of the next page row not yet
    /// written (`8 p - 1`), and writes every page row they complete.
    pub fn write(&mut self, values: &[u16], z0: usize) {
        let dims = self.dims;
        let [nx, ny, nz] = dims;
        let z1 = z0 + values.len() / (nx * ny).max(1);
        let FieldPages { pages, table, mark_words, row_words, pool, .. } = &mut self.pages;
        let pages = *pages;
        let first = self.done;
        let mut last = first;
        while last < pages[2] && page_span(last, nz).end <= z1 {
            last += 1;
        }
        if last == first {
            return;
        }
        assert!(page_span(first, nz).start >= z0, "page row {first} needs the slices before {z0}");
        let slices = Slices { values, base: z0 * nx * ny };
        let rows = pages[0] * pages[1];
        let (marks, entries) = table.split_at_mut(*mark_words);
        let entries = &mut entries[first * rows..last * rows];
        shared_pages(slices, dims, pages, first, entries);
        // Each voxel's mark goes with the page row of the cell it is the
        // lowest corner of: slices 8 p - 1 to 8 p + 6.
        let marked = (PAGE * first).saturating_sub(1)..if last == pages[2] { nz } else { PAGE * last - 1 };
        let words = &mut marks[marked.start * ny * *row_words..marked.end * ny * *row_words];
        marks_of(slices, dims, pages, first, entries, marked.start, words);
        append_pool(slices, dims, pages, first, entries, pool);
        self.done = last;
    }

    pub fn finish(self) -> FieldPages {
        assert_eq!(self.done, self.pages.pages[2], "every page row is written");
        self.pages
    }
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
/// beyond it). (The GPU's normal pages use it.)
#[cfg(feature = "gpu")]
pub(crate) fn for_places(dims: [usize; 3], pages: [usize; 3], v: [usize; 3], mut f: impl FnMut(usize, [usize; 3])) {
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

/// A page table entry still to be given its own place in the pool.
const VARIES: u32 = u32::MAX;

/// Whether a page entry is one of the shared pages'.
#[inline]
fn is_shared(entry: u32) -> bool {
    (entry as usize) < SHARED.len() * PAGE_VALUES
}

/// The entries of the pages from page row `first` on (along z): the
/// shared page of a page's one value, or [`VARIES`].
fn shared_pages(slices: Slices<u16>, dims: [usize; 3], pages: [usize; 3], first: usize, entries: &mut [u32]) {
    let nx = dims[0];
    let row0 = first * pages[1];
    entries.par_chunks_mut(pages[0]).enumerate().for_each(|(row, entries)| {
        let row = row0 + row;
        // The value each page may hold alone.
        for (px, entry) in entries.iter_mut().enumerate() {
            *entry = slices.at(page_start(dims, [px, row % pages[1], row / pages[1]])) as u32;
        }
        page_rows(dims, pages, row, |at| {
            let row = slices.run(at, nx);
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

/// The cell marks (`marks`, rows of words) of the slices from `z0` on,
/// given the `entries` of the pages from page row `first` on (from
/// [`shared_pages`]), which hold those cells: none in a shared page (its
/// values' low bits are clear), so only the voxels of the others are read,
/// each in the page whose cells it is the lowest corner of.
fn marks_of(
    slices: Slices<u16>,
    dims: [usize; 3],
    pages: [usize; 3],
    first: usize,
    entries: &[u32],
    z0: usize,
    marks: &mut [u32],
) {
    let nx = dims[0];
    marks.par_chunks_mut(nx.div_ceil(32).max(1)).enumerate().for_each(|(row, words)| {
        let row = z0 * dims[1] + row;
        let (y, z) = (row % dims[1], row / dims[1]);
        let page_row = pages[0] * ((y + 1) / PAGE + pages[1] * ((z + 1) / PAGE - first));
        let voxels = slices.run(nx * row, nx);
        for px in (0..pages[0]).filter(|&px| !is_shared(entries[page_row + px])) {
            for x in (PAGE * px).saturating_sub(1)..(PAGE * px + PAGE - 1).min(nx) {
                words[x / 32] |= ((voxels[x] & 1) as u32) << (x % 32);
            }
        }
    });
}

/// A place in `pool` for each page of `entries` (from page row `first`
/// on) that [`VARIES`], which its entry is given, filled with its values.
fn append_pool(
    slices: Slices<u16>,
    dims: [usize; 3],
    pages: [usize; 3],
    first: usize,
    entries: &mut [u32],
    pool: &mut Vec<u16>,
) {
    let varying: Vec<usize> = (0..entries.len()).filter(|&e| entries[e] == VARIES).collect();
    let start = pool.len();
    for (slot, &e) in varying.iter().enumerate() {
        entries[e] = (start + slot * PAGE_VALUES) as u32;
    }
    pool.resize(start + varying.len() * PAGE_VALUES, 0);
    let page0 = first * pages[0] * pages[1];
    let page_of = |i: usize| [i % pages[0], (i / pages[0]) % pages[1], i / (pages[0] * pages[1])];
    pool[start..].par_chunks_mut(PAGE_VALUES).zip(&varying).for_each(|(out, &e)| {
        for_page(dims, page_of(page0 + e), |o, i| out[o] = slices.at(i));
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 41 x 18 x 11 field (sides not whole pages) of `layers` layers:
    /// mostly the shared values, with a ball of varying values (marks in
    /// some low bits) cut by the low x face, and one voxel of another value
    /// on the high z face.
    fn dense(dims: [usize; 3], layers: usize) -> Vec<u16> {
        let n: usize = dims.iter().product();
        (0..layers * n)
            .map(|j| {
                let (k, i) = (j / n, j % n);
                let [x, y, z] = [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])];
                let d2 =
                    (x as f32 - 3.0 - 9.0 * k as f32).powi(2) + (y as f32 - 8.0).powi(2) + (z as f32 - 4.0).powi(2);
                if d2 < 20.0 {
                    0x3000 + (i as u16 % 97) * 3
                } else if [x, y, z] == [30, 5, dims[2] - 1] {
                    0x2e01
                } else {
                    SHARED[(x + k) % 29 / 20]
                }
            })
            .collect()
    }

    /// The index of the corner `d` (0 or 1 per axis) of cell `c`, clamped
    /// to the volume as the pages hold it.
    fn corner(dims: [usize; 3], c: [usize; 3], d: [usize; 3]) -> usize {
        let v = [0, 1, 2].map(|a| (c[a] + d[a]).saturating_sub(1).min(dims[a] - 1));
        v[0] + dims[0] * (v[1] + dims[1] * v[2])
    }

    #[test]
    fn every_cells_corners_and_marks_read_through_the_pages_are_the_dense_fields() {
        let dims = [41usize, 18, 11];
        let n: usize = dims.iter().product();
        for layers in [1, 2] {
            let values = dense(dims, layers);
            let pages = FieldPages::from_dense(&values, dims, layers);
            assert_eq!(pages.layers, layers);
            for k in 0..layers {
                let layer = &values[k * n..(k + 1) * n];
                for i in 0..n {
                    let v = [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])];
                    assert_eq!(pages.marked(k, v, dims[1]), layer[i] & 1 == 1, "layer {k}: the mark of voxel {v:?}");
                    assert_eq!(pages.value(k, v), layer[i], "layer {k}: voxel {v:?}");
                }
                // Every cell, those on the faces too (their corners beyond
                // the volume clamped).
                for cz in 0..=dims[2] {
                    for cy in 0..=dims[1] {
                        for cx in 0..=dims[0] {
                            for (i, &offset) in CORNER_OFFSETS.iter().enumerate() {
                                let c = [cx, cy, cz];
                                let at = corner(dims, c, [i & 1, i >> 1 & 1, i >> 2]);
                                assert_eq!(pages.bits(k, c, offset), layer[at], "layer {k}, cell {c:?}, corner {i}");
                            }
                        }
                    }
                }
            }
            let entries = &pages.table[pages.entries_at()..];
            let shared = entries.iter().filter(|&&e| is_shared(e)).count();
            assert!(shared > 0 && shared < entries.len(), "{layers} layers: {shared} pages shared");
            assert_eq!(pages.pool.len(), (SHARED.len() + entries.len() - shared) * PAGE_VALUES);
        }
    }

    #[test]
    fn pages_written_slab_by_slab_are_those_written_at_once() {
        let dims = [41usize, 18, 27];
        let values = dense(dims, 1);
        let plane = dims[0] * dims[1];
        let whole = FieldPages::from_dense(&values, dims, 1);
        // Slabs of 8 slices from 8 p - 1 on, as `label_field` gives them,
        // and of 16 with the slice before.
        for slab in [8, 16] {
            let mut writer = PageWriter::new(dims);
            for z0 in (0..dims[2]).step_by(slab) {
                let z1 = (z0 + slab).min(dims[2]);
                let from = z0.saturating_sub(1);
                writer.write(&values[from * plane..z1 * plane], from);
            }
            assert!(writer.finish() == whole, "slabs of {slab}");
        }
    }
}
