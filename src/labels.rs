//! Label volumes: integer object labels per voxel (0 = background), made
//! from a label file or by thresholding an intensity volume, and their
//! per-label statistics (voxel counts, bounding boxes).

use crate::volume::{Dims, Samples, Volume};
use anyhow::{bail, Result};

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
        let max_label = labels.iter().copied().max().unwrap_or(0);
        Self { dims, spacing, labels, max_label }
    }

    /// Interprets a volume's samples as labels: integers in 0..=65535.
    pub fn from_volume(vol: &Volume) -> Result<Self> {
        let labels: Vec<u16> = match &vol.samples {
            Samples::U8(v) => v.iter().map(|&x| x as u16).collect(),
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
    pub fn stats(&self) -> Vec<LabelStats> {
        let d = self.dims;
        let empty = LabelStats { count: 0, min: [u32::MAX; 3], max: [0; 3] };
        let mut stats = vec![empty; self.max_label as usize + 1];
        let mut i = 0;
        for z in 0..d.nz as u32 {
            for y in 0..d.ny as u32 {
                for x in 0..d.nx as u32 {
                    let s = &mut stats[self.labels[i] as usize];
                    i += 1;
                    s.count += 1;
                    let p = [x, y, z];
                    for a in 0..3 {
                        s.min[a] = s.min[a].min(p[a]);
                        s.max[a] = s.max[a].max(p[a]);
                    }
                }
            }
        }
        stats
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
