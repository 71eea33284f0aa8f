//! Label volumes: integer object labels per voxel (0 = background), made
//! from a label file or by thresholding an intensity volume, and their
//! per-label statistics (voxel counts, bounding boxes).

use crate::volume::{Dims, Samples, Volume};
use anyhow::{bail, Result};
use rayon::prelude::*;

/// A label map in LPS+ order; `labels[dims.index(x, y, z)]`.
#[derive(Clone, Debug)]
pub struct LabelVolume {
    pub dims: Dims,
    pub spacing: [f32; 3],
    pub labels: Vec<u16>,
    /// Largest label present (0 for an empty map).
    pub max_label: u16,
}

/// Voxel count and bounding box of one label.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LabelStats {
    pub count: u64,
    pub min: [u32; 3],
    pub max: [u32; 3],
}

impl LabelVolume {
    pub fn new(dims: Dims, spacing: [f32; 3], labels: Vec<u16>) -> Self {
        assert_eq!(dims.len(), labels.len());
        let max_label = labels.par_iter().copied().max().unwrap_or(0);
        Self { dims, spacing, labels, max_label }
    }

    /// Interprets a volume's samples as labels: integers in 0..=65535.
    pub fn from_volume(vol: &Volume) -> Result<Self> {
        let labels: Vec<u16> = match &vol.samples {
            Samples::U8(v) => v.par_iter().map(|&x| x as u16).collect(),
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
        self.labels[self.dims.index(x, y, z)]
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
        self.labels
            .par_chunks(plane)
            .enumerate()
            .fold(
                || vec![empty; n],
                |mut stats, (z, slice)| {
                    for (y, row) in slice.chunks(d.nx.max(1)).enumerate() {
                        let mut x0 = 0;
                        while x0 < row.len() {
                            let l = row[x0];
                            let x1 = x0 + row[x0..].iter().position(|&m| m != l).unwrap_or(row.len() - x0);
                            let s = &mut stats[l as usize];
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
            .reduce(|| vec![empty; n], merge)
    }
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
