//! Label volumes: integer object labels per voxel (0 = background), made
//! from a label file or by thresholding an intensity volume, and their
//! per-label statistics (voxel counts, bounding boxes).

use crate::volume::{Dims, Samples, Volume};
use anyhow::{bail, Result};
use rayon::prelude::*;
use std::sync::Arc;

/// A label map in LPS+ order; `label(dims.index(x, y, z))`.
#[derive(Clone, Debug)]
pub struct LabelVolume {
    pub dims: Dims,
    pub spacing: [f32; 3],
    /// The stored values: the labels, or their codes (see [`Codebook`]).
    pub labels: LabelData,
    /// Largest label present (0 for an empty map).
    pub max_label: u16,
    /// What the stored values mean; kept when the values are released
    /// (the GPU's ids are stored values too).
    pub codebook: Codebook,
}

/// The labels a map's stored values stand for: themselves, or, where the
/// labels run past 255 but at most 255 of them are present (a whole-body
/// map numbered as its atlas numbers it), a byte a voxel indexing the list
/// of those present. Such a map then takes a byte a voxel, on the CPU and
/// in the GPU's texture, rather than two. The list is ascending and starts
/// with the background, so that stored 0 is label 0 and stored values
/// sort as their labels do.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Codebook(Option<Arc<[u16]>>);

impl Codebook {
    /// The label of stored value `stored`.
    #[inline]
    pub fn label(&self, stored: u16) -> u16 {
        match &self.0 {
            Some(list) => list.get(stored as usize).copied().unwrap_or(0),
            None => stored,
        }
    }

    /// The labels coded, if the map is coded.
    pub fn coded(&self) -> Option<&[u16]> {
        self.0.as_deref()
    }

    /// The codebook of `labels` (whose largest is `max`): a list where a
    /// byte cannot hold them all but the labels present are few enough.
    fn of(labels: &[u16], max: u16) -> Self {
        if max <= u8::MAX as u16 {
            return Self(None);
        }
        let present = labels
            .par_chunks(1 << 16)
            .fold(
                || vec![false; 1 << 16],
                |mut seen, chunk| {
                    for_each_block(chunk, |b, one| match one {
                        Some(l) => seen[l as usize] = true,
                        None => b.iter().for_each(|&l| seen[l as usize] = true),
                    });
                    seen
                },
            )
            .reduce(|| vec![false; 1 << 16], |a, b| a.iter().zip(b).map(|(&a, b)| a | b).collect());
        let list: Vec<u16> = std::iter::once(0).chain((1..=u16::MAX).filter(|&l| present[l as usize])).collect();
        Self((list.len() <= 256).then(|| list.into()))
    }
}

/// A set of label values: per value the type holds, whether it is in; and
/// the range of those in, where they are one run of values (every object
/// shown, most often).
#[derive(Clone, Debug)]
pub struct Members {
    pub table: Vec<bool>,
    pub range: Option<(u16, u16)>,
}

impl Members {
    pub fn new(table: Vec<bool>) -> Self {
        let first = table.iter().position(|&m| m);
        let last = table.iter().rposition(|&m| m);
        let range = match (first, last) {
            (Some(lo), Some(hi)) if table[lo..=hi].iter().all(|&m| m) => Some((lo as u16, hi as u16)),
            _ => None,
        };
        Self { table, range }
    }
}

/// The stored values, x fastest: a byte each where the largest label is at
/// most 255 or the labels are coded (a whole-body map of up to 255
/// structures takes half the memory, and the GPU's texture takes the bytes
/// as they are), else two.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LabelData {
    U8(Vec<u8>),
    U16(Vec<u16>),
}

/// Runs `$body` with `$lab` bound to the stored values as a slice of their
/// own type (`u8` or `u16`, see [`Label`]): loops over every
/// voxel are compiled once per type, not matched per voxel. A loop that
/// needs the labels themselves decodes by the volume's [`Codebook`].
#[macro_export]
macro_rules! with_labels {
    ($data:expr, $lab:ident => $body:expr) => {
        match $data {
            $crate::labels::LabelData::U8(v) => {
                let $lab: &[u8] = v;
                $body
            }
            $crate::labels::LabelData::U16(v) => {
                let $lab: &[u16] = v;
                $body
            }
        }
    };
}

/// A stored value, `u8` or `u16`: a label, or its code in a
/// [`Codebook`]. Either way 0 is the background and two voxels hold one
/// label where they hold one value, which is all most loops ask.
pub trait Label: Copy + Eq + Send + Sync + 'static {
    /// The stored value as a u16 (named apart from std's coming
    /// `widen`, which would shadow a trait method of that name).
    fn value(self) -> u16;
}

impl Label for u8 {
    #[inline(always)]
    fn value(self) -> u16 {
        self as u16
    }
}

impl Label for u16 {
    #[inline(always)]
    fn value(self) -> u16 {
        self
    }
}

impl Default for LabelData {
    fn default() -> Self {
        LabelData::U8(Vec::new())
    }
}

impl LabelData {
    /// `labels` as bytes where `max` allows, or coded by `codebook`.
    fn narrowed(labels: Vec<u16>, max: u16, codebook: &Codebook) -> Self {
        if let Some(list) = codebook.coded() {
            let mut code = vec![0u8; 1 << 16];
            list.iter().enumerate().for_each(|(c, &l)| code[l as usize] = c as u8);
            let mut codes: Vec<u8> = bytemuck::zeroed_vec(labels.len());
            codes.par_chunks_mut(1 << 16).zip(labels.par_chunks(1 << 16)).for_each(|(out, labels)| {
                let mut at = 0;
                for_each_block(labels, |b, one| {
                    let out = &mut out[at..at + b.len()];
                    match one {
                        Some(l) => out.fill(code[l as usize]),
                        None => out.iter_mut().zip(b).for_each(|(o, &l)| *o = code[l as usize]),
                    }
                    at += b.len();
                })
            });
            LabelData::U8(codes)
        } else if max <= u8::MAX as u16 {
            LabelData::U8(labels.par_iter().map(|&l| l as u8).collect())
        } else {
            LabelData::U16(labels)
        }
    }

    pub fn len(&self) -> usize {
        with_labels!(self, lab => lab.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The stored value of voxel `i`: its label, or its code.
    #[inline]
    pub fn stored(&self, i: usize) -> u16 {
        match self {
            LabelData::U8(v) => v[i] as u16,
            LabelData::U16(v) => v[i],
        }
    }

    /// Per voxel, whether its stored value is one `member` says (see
    /// [`LabelData::mask_into`]).
    #[cfg(test)]
    pub fn mask(&self, member: impl Fn(u16) -> bool) -> Vec<bool> {
        let mut out = vec![false; self.len()];
        self.mask_into(&self.members_stored(member), 0, &mut out);
        out
    }

    /// The stored values (of those the type holds) that `member` says are
    /// in (see [`LabelVolume::members`] for labels).
    pub fn members_stored(&self, member: impl Fn(u16) -> bool) -> Members {
        let top = match self {
            LabelData::U8(_) => u8::MAX as u16,
            LabelData::U16(_) => u16::MAX,
        };
        Members::new((0..=top).map(member).collect())
    }

    /// Whether each voxel from index `from` on is a member, by `members`
    /// (from [`LabelVolume::members`]), into `out`, in parallel, in chunks: a
    /// range compare where the members are one run of values, which
    /// vectorises, else a table lookup a voxel.
    pub fn mask_into(&self, members: &Members, from: usize, out: &mut [bool]) {
        const CHUNK: usize = 1 << 16;
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(k, out)| self.mask_run(members, from + k * CHUNK, out));
    }

    /// [`LabelData::mask_into`] on one thread, for short runs.
    #[inline]
    pub fn mask_run(&self, members: &Members, from: usize, out: &mut [bool]) {
        fn masked<L: Label>(labels: &[L], members: &Members, out: &mut [bool]) {
            match members.range {
                // Two compares, which vectorise, where a lookup does not.
                Some((lo, hi)) => out.iter_mut().zip(labels).for_each(|(o, &l)| *o = (lo..=hi).contains(&l.value())),
                None => out.iter_mut().zip(labels).for_each(|(o, &l)| *o = members.table[l.value() as usize]),
            }
        }
        let to = from + out.len();
        match self {
            LabelData::U8(v) => masked(&v[from..to], members, out),
            LabelData::U16(v) => masked(&v[from..to], members, out),
        }
    }

    /// Every stored value, widened.
    fn to_vec(&self) -> Vec<u16> {
        with_labels!(self, lab => lab.iter().map(|&l| l.value()).collect())
    }

    /// The labels' bytes as the GPU's texture takes them, and the bytes a
    /// label.
    pub fn bytes(&self) -> (&[u8], u32) {
        match self {
            LabelData::U8(v) => (v, 1),
            LabelData::U16(v) => (bytemuck::cast_slice(v), 2),
        }
    }

    /// [`LabelData::bytes`], to give back slab by slab once uploaded.
    pub fn bytes_mut(&mut self) -> (&mut [u8], u32) {
        match self {
            LabelData::U8(v) => (v, 1),
            LabelData::U16(v) => (bytemuck::cast_slice_mut(v), 2),
        }
    }
}

/// Voxel count and bounding box of one label.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LabelStats {
    pub count: u64,
    pub min: [u32; 3],
    pub max: [u32; 3],
}

impl LabelVolume {
    /// Labels as given, kept as bytes where the largest allows, or coded in
    /// bytes where few enough are present (see [`Codebook`]).
    pub fn new(dims: Dims, spacing: [f32; 3], labels: Vec<u16>) -> Self {
        assert_eq!(dims.len(), labels.len());
        let max_label = labels.par_iter().copied().max().unwrap_or(0);
        let codebook = Codebook::of(&labels, max_label);
        Self { dims, spacing, labels: LabelData::narrowed(labels, max_label, &codebook), max_label, codebook }
    }

    /// Labels read as bytes, kept as they are.
    pub fn from_bytes(dims: Dims, spacing: [f32; 3], labels: Vec<u8>) -> Self {
        assert_eq!(dims.len(), labels.len());
        let max_label = labels.par_iter().copied().max().unwrap_or(0) as u16;
        Self { dims, spacing, labels: LabelData::U8(labels), max_label, codebook: Codebook::default() }
    }

    /// [`LabelVolume::from_volume`], taking the volume: 8-bit samples are
    /// kept as they are read and 16-bit ones narrowed or kept, with no copy
    /// (a whole-body 16-bit map's copy was a fresh 470 MB).
    pub fn from_volume_owned(vol: Volume) -> Result<Self> {
        match vol.samples {
            Samples::U8(v) => Ok(Self::from_bytes(vol.dims, vol.spacing, v)),
            Samples::U16(v) => Ok(Self::new(vol.dims, vol.spacing, v)),
            _ => Self::from_volume(&vol),
        }
    }

    /// Interprets a volume's samples as labels: integers in 0..=65535.
    pub fn from_volume(vol: &Volume) -> Result<Self> {
        let labels: Vec<u16> = match &vol.samples {
            Samples::U8(v) => return Ok(Self::from_bytes(vol.dims, vol.spacing, v.clone())),
            Samples::U16(v) => v.clone(),
            Samples::I16(v) => {
                if let Some(bad) = v.iter().find(|&&x| x < 0) {
                    bail!("not a label volume: it holds the negative value {bad} (use --threshold for an intensity volume)");
                }
                v.iter().map(|&x| x as u16).collect()
            }
            Samples::I32(v) => {
                if let Some(bad) = v.iter().find(|&&x| !(0..=65535).contains(&x)) {
                    bail!("not a label volume: it holds the value {bad}, outside 0..65535 (use --threshold for an intensity volume)");
                }
                v.iter().map(|&x| x as u16).collect()
            }
            Samples::F32(v) => {
                if let Some(bad) = v.iter().find(|&&x| !(x.fract() == 0.0 && (0.0..=65535.0).contains(&x))) {
                    bail!("not a label volume: it holds the value {bad}, not an integer in 0..65535 (use --threshold for an intensity volume)");
                }
                v.iter().map(|&x| x as u16).collect()
            }
        };
        Ok(Self::new(vol.dims, vol.spacing, labels))
    }

    /// Labels by intensity: label k (1-based) for values in [T_k, T_k+1).
    pub fn from_thresholds(vol: &Volume, thresholds: &[f64]) -> Result<Self> {
        if thresholds.is_empty() {
            bail!("--threshold needs at least one value");
        }
        if thresholds.len() > u16::MAX as usize {
            bail!("too many thresholds");
        }
        if let Some(w) = thresholds.windows(2).find(|w| w[0] >= w[1]) {
            bail!("thresholds must increase: {} is not below {}", w[0], w[1]);
        }
        let labels = (0..vol.samples.len())
            .map(|i| {
                let v = vol.samples.get_f32(i) as f64;
                thresholds.iter().take_while(|&&t| v >= t).count() as u16
            })
            .collect();
        Ok(Self::new(vol.dims, vol.spacing, labels))
    }

    /// The label of voxel `i`.
    #[inline]
    pub fn label(&self, i: usize) -> u16 {
        self.codebook.label(self.labels.stored(i))
    }

    #[inline]
    pub fn get(&self, x: usize, y: usize, z: usize) -> u16 {
        self.label(self.dims.index(x, y, z))
    }

    /// Every label.
    pub fn to_vec(&self) -> Vec<u16> {
        match self.codebook.coded() {
            Some(_) => (0..self.labels.len()).into_par_iter().map(|i| self.label(i)).collect(),
            None => self.labels.to_vec(),
        }
    }

    /// The stored values whose labels `member` says are in, for
    /// [`LabelData::mask_into`].
    pub fn members(&self, member: impl Fn(u16) -> bool) -> Members {
        match self.codebook.coded() {
            Some(list) => self.labels.members_stored(|c| list.get(c as usize).is_some_and(|&l| member(l))),
            None => self.labels.members_stored(member),
        }
    }

    /// Count and bounding box per label, indexed by label (0..=max_label).
    /// In parallel over slices, a run of one label at a time along x.
    pub fn stats(&self) -> Vec<LabelStats> {
        let d = self.dims;
        let empty = LabelStats { count: 0, min: [u32::MAX; 3], max: [0; 3] };
        let n = self.max_label as usize + 1;
        let plane = (d.nx * d.ny).max(1);
        let merge = |mut a: Vec<LabelStats>, b: Vec<LabelStats>| {
            for (s, t) in a.iter_mut().zip(b) {
                s.count += t.count;
                for k in 0..3 {
                    s.min[k] = s.min[k].min(t.min[k]);
                    s.max[k] = s.max[k].max(t.max[k]);
                }
            }
            a
        };
        with_labels!(&self.labels, labels => labels
            .par_chunks(plane)
            .enumerate()
            .fold(
                || vec![empty; n],
                |mut stats, (z, slice)| {
                    for (y, row) in slice.chunks(d.nx.max(1)).enumerate() {
                        let mut x0 = 0;
                        while x0 < row.len() {
                            let (l, x1) = (row[x0], run_end(row, x0));
                            let s = &mut stats[self.codebook.label(l.value()) as usize];
                            s.count += (x1 - x0) as u64;
                            let (lo, hi) = ([x0 as u32, y as u32, z as u32], [x1 as u32 - 1, y as u32, z as u32]);
                            for k in 0..3 {
                                s.min[k] = s.min[k].min(lo[k]);
                                s.max[k] = s.max[k].max(hi[k]);
                            }
                            x0 = x1;
                        }
                    }
                    stats
                },
            )
            .reduce(|| vec![empty; n], merge))
    }
}

/// `f` of each block of 16 labels in order (and of the last, short one),
/// with the block's one label where it holds one throughout: compared
/// whole, which the compiler packs (label maps are mostly long runs).
fn for_each_block(labels: &[u16], mut f: impl FnMut(&[u16], Option<u16>)) {
    let mut blocks = labels.chunks_exact(16);
    for b in &mut blocks {
        let first = b[0];
        f(b, b.iter().fold(true, |all, &m| all & (m == first)).then_some(first))
    }
    f(blocks.remainder(), None)
}

/// The end of the run of `row[from]`'s label from `from` on: blocks of 16
/// compared whole (which the compiler packs; background runs are long),
/// then label by label.
fn run_end<L: Label>(row: &[L], from: usize) -> usize {
    let l = row[from];
    let mut x = from + 1;
    while let Some(block) = row.get(x..x + 16).and_then(|b| <&[L; 16]>::try_from(b).ok()) {
        if !block.iter().fold(true, |all, &m| all & (m == l)) {
            break;
        }
        x += 16;
    }
    x + row[x..].iter().position(|&m| m != l).unwrap_or(row.len() - x)
}

/// Parses `T1[,T2,...]`.
pub fn parse_thresholds(text: &str) -> Result<Vec<f64>> {
    text.split(',')
        .map(|t| match t.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(anyhow::anyhow!("--threshold: {t:?} is not a finite number")),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mask_by_a_range_of_members_is_the_mask_by_their_table() {
        let bytes: Vec<u8> = (0..5000u32).map(|i| (i * 37 % 251) as u8).collect();
        let wide: Vec<u16> = bytes.iter().map(|&b| b as u16 * 300).collect();
        for data in [LabelData::U8(bytes), LabelData::U16(wide)] {
            let sets: [&dyn Fn(u16) -> bool; 5] = [
                &|l| l != 0,
                &|l| (3..=200).contains(&l) || (600..=30000).contains(&l),
                &|l| (1200..=9000).contains(&l) || (5..=90).contains(&l),
                &|l| l == 7 || l == 2100,
                &|_| false,
            ];
            for (k, member) in sets.iter().enumerate() {
                let members = data.members_stored(member);
                let mut out = vec![true; data.len()];
                data.mask_into(&members, 0, &mut out);
                let want: Vec<bool> = (0..data.len()).map(|i| member(data.stored(i))).collect();
                assert_eq!(out, want, "set {k}");
                let table_only = Members { range: None, ..members.clone() };
                let mut by_table = vec![true; data.len()];
                data.mask_into(&table_only, 0, &mut by_table);
                assert_eq!(by_table, want, "set {k} by the table");
            }
            // One run of values is a range; two runs are not.
            assert_eq!(data.members_stored(|l| l != 0).range.map(|r| r.0), Some(1));
            assert!(data.members_stored(|l| l == 3 || l == 5).range.is_none());
            assert!(data.members_stored(|_| false).range.is_none());
        }
    }

    #[test]
    fn labels_are_bytes_up_to_255_and_read_the_same_either_way() {
        let dims = Dims::new(4, 2, 2);
        let labels: Vec<u16> = (0..16).map(|i| [0, 7, 255, 3][i % 4]).collect();
        let narrow = LabelVolume::new(dims, [1.0; 3], labels.clone());
        assert!(matches!(narrow.labels, LabelData::U8(_)) && narrow.codebook.coded().is_none());
        assert_eq!((narrow.max_label, narrow.to_vec()), (255, labels.clone()));
        assert_eq!(narrow.labels.bytes().1, 1);
        // 257 labels besides the background: two bytes a voxel.
        let dims_wide = Dims::new(16, 4, 5);
        let wide_labels: Vec<u16> = (0..dims_wide.len() as u16).map(|i| i % 258 * 3).collect();
        let wide = LabelVolume::new(dims_wide, [1.0; 3], wide_labels.clone());
        assert!(matches!(wide.labels, LabelData::U16(_)) && wide.codebook.coded().is_none());
        assert_eq!((wide.max_label, wide.to_vec()), (771, wide_labels.clone()));
        assert_eq!(wide.labels.bytes(), (bytemuck::cast_slice::<u16, u8>(&wide_labels), 2));
        for i in 0..16 {
            assert_eq!(narrow.label(i), labels[i]);
            assert_eq!(wide.label(i), wide_labels[i]);
        }
        let odd = |l: u16| l % 2 == 1;
        assert_eq!(narrow.labels.mask(odd), labels.iter().map(|&l| odd(l)).collect::<Vec<_>>());
        assert_eq!(wide.labels.mask(odd), wide_labels.iter().map(|&l| odd(l)).collect::<Vec<_>>());
        assert!(wide.labels.mask(odd).contains(&true) && wide.labels.mask(odd).contains(&false));
        // 8-bit samples are kept as read.
        let vol = Volume::new(dims, [1.0; 3], Samples::U8(labels.iter().map(|&l| l as u8).collect()));
        let kept = LabelVolume::from_volume_owned(vol).unwrap();
        assert_eq!((kept.labels, kept.max_label), (narrow.labels.clone(), 255));
        // 16-bit samples taken as they are, narrowed or coded where they fit
        // a byte: the labels that borrowing them gives.
        let few_wide: Vec<u16> = labels.iter().map(|&l| if l == 7 { 4000 } else { l }).collect();
        for (dims, values) in [(dims, &labels), (dims_wide, &wide_labels), (dims, &few_wide)] {
            let vol = Volume::new(dims, [1.0; 3], Samples::U16(values.clone()));
            let borrowed = LabelVolume::from_volume(&vol).unwrap();
            let taken = LabelVolume::from_volume_owned(vol).unwrap();
            assert_eq!((&taken.labels, taken.max_label), (&borrowed.labels, borrowed.max_label));
            assert_eq!(taken.codebook, borrowed.codebook);
            assert_eq!(taken.to_vec(), *values);
        }
        assert_eq!(narrow.stats()[7].count, 4);
    }

    #[test]
    fn few_labels_past_255_are_coded_in_a_byte_and_read_as_labels() {
        let dims = Dims::new(8, 4, 3);
        let values = [0u16, 300, 7, 65535, 4000, 300];
        let labels: Vec<u16> = (0..dims.len()).map(|i| values[i * 7 % 6]).collect();
        let lv = LabelVolume::new(dims, [1.0; 3], labels.clone());
        // The list is ascending from the background: codes sort as labels do.
        assert_eq!(lv.codebook.coded(), Some(&[0u16, 7, 300, 4000, 65535][..]));
        let LabelData::U8(codes) = &lv.labels else { panic!("a coded map is a byte a voxel") };
        assert_eq!(lv.labels.bytes(), (&codes[..], 1));
        assert_eq!(lv.max_label, 65535);
        assert_eq!(lv.to_vec(), labels);
        for (i, &l) in labels.iter().enumerate() {
            assert_eq!(lv.label(i), l);
            assert_eq!(lv.codebook.coded().unwrap()[codes[i] as usize], l);
        }
        // Members by label, masks by code.
        for member in [|l: u16| l >= 300, |l: u16| l == 7 || l == 65535, |l: u16| l != 0] {
            let mut out = vec![false; labels.len()];
            lv.labels.mask_into(&lv.members(member), 0, &mut out);
            assert_eq!(out, labels.iter().map(|&l| member(l)).collect::<Vec<_>>());
        }
        // Stats by label.
        let stats = lv.stats();
        assert_eq!(stats.len(), 65536);
        for l in values {
            assert_eq!(stats[l as usize].count, labels.iter().filter(|&&m| m == l).count() as u64, "label {l}");
        }
        // 255 labels and the background fit a byte; one more does not.
        for (n, coded) in [(255u16, true), (256, false)] {
            let many: Vec<u16> = (0..=n).map(|l| if l == 0 { 0 } else { 1000 + l }).collect();
            let lv = LabelVolume::new(Dims::new(many.len(), 1, 1), [1.0; 3], many.clone());
            assert_eq!(lv.codebook.coded().is_some(), coded, "{n} labels");
            assert_eq!(lv.to_vec(), many);
        }
        // No background present: code 0 is still the background's.
        let lv = LabelVolume::new(Dims::new(3, 1, 1), [1.0; 3], vec![300, 301, 300]);
        assert_eq!(lv.codebook.coded(), Some(&[0u16, 300, 301][..]));
        assert_eq!(lv.labels, LabelData::U8(vec![1, 2, 1]));
    }

    #[test]
    fn the_stats_by_runs_are_the_stats_voxel_by_voxel() {
        // Runs of 1 to 40 labels, so that blocks of 16 end inside runs, at
        // their ends and at the rows' ends (rows of 53, not a multiple).
        let dims = Dims { nx: 53, ny: 7, nz: 5 };
        let (mut labels, mut state) = (Vec::with_capacity(dims.len()), 12345u32);
        while labels.len() < dims.len() {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            let (label, run) = ((state >> 16) % 4, 1 + (state >> 8) % 40);
            labels.extend(std::iter::repeat_n(label as u16 * 100, run as usize));
        }
        labels.truncate(dims.len());
        for lv in [
            LabelVolume::new(dims, [1.0; 3], labels.iter().map(|&l| l / 100).collect()),
            LabelVolume::new(dims, [1.0; 3], labels.clone()),
            // Two bytes a voxel, as a map of more labels would be.
            LabelVolume {
                dims,
                spacing: [1.0; 3],
                labels: LabelData::U16(labels.clone()),
                max_label: 300,
                codebook: Codebook::default(),
            },
        ] {
            let stats = lv.stats();
            for (l, s) in stats.iter().enumerate() {
                let mut want = LabelStats { count: 0, min: [u32::MAX; 3], max: [0; 3] };
                for i in (0..dims.len()).filter(|&i| lv.label(i) as usize == l) {
                    let v = [i % dims.nx, i / dims.nx % dims.ny, i / (dims.nx * dims.ny)].map(|c| c as u32);
                    want.count += 1;
                    for k in 0..3 {
                        (want.min[k], want.max[k]) = (want.min[k].min(v[k]), want.max[k].max(v[k]));
                    }
                }
                assert_eq!((s.count, s.min, s.max), (want.count, want.min, want.max), "label {l}");
            }
            assert_eq!(stats.iter().filter(|s| s.count > 0).count(), 4);
        }
    }
}
