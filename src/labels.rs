//! Label volumes: integer object labels per voxel (0 = background), made
//! from a label file or by thresholding an intensity volume, and their
//! per-label statistics (voxel counts, bounding boxes).

use crate::volume::{Dims, Samples, Volume};
use anyhow::{bail, Result};
use rayon::prelude::*;

/// A label map in LPS+ order; `labels.get(dims.index(x, y, z))`.
#[derive(Clone, Debug)]
pub struct LabelVolume {
    pub dims: Dims,
    pub spacing: [f32; 3],
    pub labels: LabelData,
    /// Largest label present (0 for an empty map).
    pub max_label: u16,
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

/// The labels, x fastest: a byte each where the largest is at most 255
/// (a whole-body map of up to 255 structures takes half the memory, and
/// the GPU's texture takes the bytes as they are), else two.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LabelData {
    U8(Vec<u8>),
    U16(Vec<u16>),
}

/// Runs `$body` with `$lab` bound to the labels as a slice of their own
/// type (`u8` or `u16`, see [`Label`]): loops over every
/// voxel are compiled once per type, not matched per voxel.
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

/// A label as stored: `u8` or `u16`.
pub trait Label: Copy + Eq + Send + Sync + 'static {
    fn widen(self) -> u16;
}

impl Label for u8 {
    #[inline(always)]
    fn widen(self) -> u16 {
        self as u16
    }
}

impl Label for u16 {
    #[inline(always)]
    fn widen(self) -> u16 {
        self
    }
}

impl Default for LabelData {
    fn default() -> Self {
        LabelData::U8(Vec::new())
    }
}

impl LabelData {
    /// `labels` as bytes where `max` allows.
    pub fn narrowed(labels: Vec<u16>, max: u16) -> Self {
        if max <= u8::MAX as u16 {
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

    /// The label of voxel `i`.
    #[inline]
    pub fn get(&self, i: usize) -> u16 {
        match self {
            LabelData::U8(v) => v[i] as u16,
            LabelData::U16(v) => v[i],
        }
    }

    /// `f` of every label, in parallel.
    #[cfg(test)]
    pub fn par_map<T: Send>(&self, f: impl Fn(u16) -> T + Sync + Send) -> Vec<T> {
        with_labels!(self, lab => lab.par_iter().map(|&l| f(l.widen())).collect())
    }

    /// Per voxel, whether its label is one `member` says (see
    /// [`LabelData::mask_into`]).
    #[cfg(test)]
    pub fn mask(&self, member: impl Fn(u16) -> bool) -> Vec<bool> {
        let mut out = vec![false; self.len()];
        self.mask_into(&self.members(member), 0, &mut out);
        out
    }

    /// The label values (of those the type holds) that `member` says are in.
    pub fn members(&self, member: impl Fn(u16) -> bool) -> Members {
        let top = match self {
            LabelData::U8(_) => u8::MAX as u16,
            LabelData::U16(_) => u16::MAX,
        };
        Members::new((0..=top).map(member).collect())
    }

    /// Whether each voxel from index `from` on is a member, by `members`
    /// (from [`LabelData::members`]), into `out`, in parallel, in chunks: a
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
                Some((lo, hi)) => out.iter_mut().zip(labels).for_each(|(o, &l)| *o = (lo..=hi).contains(&l.widen())),
                None => out.iter_mut().zip(labels).for_each(|(o, &l)| *o = members.table[l.widen() as usize]),
            }
        }
        let to = from + out.len();
        match self {
            LabelData::U8(v) => masked(&v[from..to], members, out),
            LabelData::U16(v) => masked(&v[from..to], members, out),
        }
    }

    /// Every label, widened.
    pub fn to_vec(&self) -> Vec<u16> {
        with_labels!(self, lab => lab.iter().map(|&l| l.widen()).collect())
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
    /// Labels as given, kept as bytes where the largest allows.
    pub fn new(dims: Dims, spacing: [f32; 3], labels: Vec<u16>) -> Self {
        assert_eq!(dims.len(), labels.len());
        let max_label = labels.par_iter().copied().max().unwrap_or(0);
        Self { dims, spacing, labels: LabelData::narrowed(labels, max_label), max_label }
    }

    /// Labels read as bytes, kept as they are.
    pub fn from_bytes(dims: Dims, spacing: [f32; 3], labels: Vec<u8>) -> Self {
        assert_eq!(dims.len(), labels.len());
        let max_label = labels.par_iter().copied().max().unwrap_or(0) as u16;
        Self { dims, spacing, labels: LabelData::U8(labels), max_label }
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

    #[inline]
    pub fn get(&self, x: usize, y: usize, z: usize) -> u16 {
        self.labels.get(self.dims.index(x, y, z))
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
                            let s = &mut stats[l.widen() as usize];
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
                let members = data.members(member);
                let mut out = vec![true; data.len()];
                data.mask_into(&members, 0, &mut out);
                let want: Vec<bool> = (0..data.len()).map(|i| member(data.get(i))).collect();
                assert_eq!(out, want, "set {k}");
                let table_only = Members { range: None, ..members.clone() };
                let mut by_table = vec![true; data.len()];
                data.mask_into(&table_only, 0, &mut by_table);
                assert_eq!(by_table, want, "set {k} by the table");
            }
            // One run of values is a range; two runs are not.
            assert_eq!(data.members(|l| l != 0).range.map(|r| r.0), Some(1));
            assert!(data.members(|l| l == 3 || l == 5).range.is_none());
            assert!(data.members(|_| false).range.is_none());
        }
    }

    #[test]
    fn labels_are_bytes_up_to_255_and_read_the_same_either_way() {
        let dims = Dims::new(4, 2, 2);
        let labels: Vec<u16> = (0..16).map(|i| [0, 7, 255, 3][i % 4]).collect();
        let narrow = LabelVolume::new(dims, [1.0; 3], labels.clone());
        assert!(matches!(narrow.labels, LabelData::U8(_)));
        assert_eq!((narrow.max_label, narrow.labels.to_vec()), (255, labels.clone()));
        assert_eq!(narrow.labels.bytes().1, 1);
        let mut wide_labels = labels.clone();
        wide_labels[5] = 256;
        let wide = LabelVolume::new(dims, [1.0; 3], wide_labels.clone());
        assert!(matches!(wide.labels, LabelData::U16(_)));
        assert_eq!((wide.max_label, wide.labels.to_vec()), (256, wide_labels.clone()));
        assert_eq!(wide.labels.bytes(), (bytemuck::cast_slice::<u16, u8>(&wide_labels), 2));
        for i in 0..16 {
            assert_eq!(narrow.labels.get(i), labels[i]);
            assert_eq!(wide.labels.get(i), wide_labels[i]);
        }
        assert_eq!(narrow.labels.par_map(|l| l * 2), labels.iter().map(|l| l * 2).collect::<Vec<_>>());
        let odd = |l: u16| l % 2 == 1;
        assert_eq!(narrow.labels.mask(odd), labels.iter().map(|&l| odd(l)).collect::<Vec<_>>());
        assert_eq!(wide.labels.mask(odd), wide_labels.iter().map(|&l| odd(l)).collect::<Vec<_>>());
        assert!(wide.labels.mask(odd).contains(&true) && wide.labels.mask(odd).contains(&false));
        // 8-bit samples are kept as read.
        let vol = Volume::new(dims, [1.0; 3], Samples::U8(labels.iter().map(|&l| l as u8).collect()));
        let kept = LabelVolume::from_volume_owned(vol).unwrap();
        assert_eq!((kept.labels, kept.max_label), (narrow.labels.clone(), 255));
        // 16-bit samples taken as they are, narrowed where they fit a byte:
        // the labels that borrowing them gives.
        for values in [&labels, &wide_labels] {
            let vol = Volume::new(dims, [1.0; 3], Samples::U16(values.clone()));
            let borrowed = LabelVolume::from_volume(&vol).unwrap();
            let taken = LabelVolume::from_volume_owned(vol).unwrap();
            assert_eq!((&taken.labels, taken.max_label), (&borrowed.labels, borrowed.max_label));
            assert_eq!(taken.labels.to_vec(), *values);
        }
        assert_eq!(narrow.stats()[7].count, 4);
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
        ] {
            let stats = lv.stats();
            for (l, s) in stats.iter().enumerate() {
                let mut want = LabelStats { count: 0, min: [u32::MAX; 3], max: [0; 3] };
                for i in (0..dims.len()).filter(|&i| lv.labels.get(i) as usize == l) {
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
