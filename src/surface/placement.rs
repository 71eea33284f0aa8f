//! Smooth surfaces of a label map placed by its scan (`--place scene`).
//!
//! Label maps are often made by thresholding the scan they come with
//! (InVesalius' and ITK-SNAP's threshold masks, the shipped cranium's skin
//! and bone). Each boundary between two labels then lies across one
//! intensity: every voxel face between them has one side below it and the
//! other at or above it. [`Boundaries::estimate`] finds that intensity for
//! each pair of labels that touch, from the labels and the scan alone: the
//! one that the most of their faces straddle. [`placed_field`] then makes
//! the field as `--threshold` does: the scan's signed distance to the
//! thresholds of the boundaries a voxel's label has with the labels on the
//! other side of the surface, constrained to the labels' sign. The surface
//! is the scan's iso-surface where the labels agree with it, and it never
//! leaves the voxels the labels give, so skipping stays exact.
//!
//! Where labels were drawn by hand the faces straddle no one intensity,
//! and such a surface follows the scan's noise: [`Boundaries::agreement`]
//! says how many faces the thresholds separate, so that the caller can warn.

use super::field::{scan_field, scan_value};
use super::SurfaceField;
use crate::labels::{Label, LabelVolume};
use crate::with_labels;
use rayon::prelude::*;
use std::collections::HashMap;

/// The candidate thresholds per boundary: this many steps across the
/// scan's range (a CT's 4096 values, one a step).
const STEPS: usize = 4096;

/// The intensity that separates two labels that touch.
#[derive(Clone, Debug, PartialEq)]
pub struct Boundary {
    /// The two labels, the lower first.
    pub labels: (u16, u16),
    /// The intensity: one side's voxels below it, the other's at or above.
    pub threshold: f32,
    /// The least and the greatest intensities (of the candidates) that
    /// separate as many faces: the labels do not tell where in between the
    /// boundary lies (bone on air, with soft tissue's band between).
    pub separating: (f32, f32),
    /// The voxel faces between the two labels.
    pub faces: u64,
    /// Those whose two voxels lie on either side of `threshold`.
    pub separated: u64,
}

/// The boundaries between the labels of a label map, with their
/// intensities in a scan (see the module doc).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Boundaries {
    /// Ordered by labels.
    pub pairs: Vec<Boundary>,
}

/// One boundary's faces as they are counted: per face, the candidate
/// thresholds it straddles (first and last; a face a few bytes, where a
/// count per candidate would be 32 kB a boundary and a thread, and an
/// atlas has hundreds of boundaries), and the sum of the faces' middle
/// intensities.
#[derive(Clone, Default)]
struct Tally {
    straddled: Vec<(u16, u16)>,
    faces: u64,
    /// The faces whose two intensities are finite, and their middles' sum.
    finite: u64,
    middles: f64,
}

impl Tally {
    fn merge(&mut self, mut other: Tally) {
        self.straddled.append(&mut other.straddled);
        self.faces += other.faces;
        self.finite += other.finite;
        self.middles += other.middles;
    }

    /// How many faces straddle each candidate.
    fn straddling(&self) -> Vec<i64> {
        let mut changes = vec![0i64; STEPS + 2];
        for &(first, last) in &self.straddled {
            changes[first as usize] += 1;
            changes[last as usize + 1] -= 1;
        }
        let mut count = 0;
        changes[..=STEPS]
            .iter()
            .map(|c| {
                count += c;
                count
            })
            .collect()
    }
}

/// The candidate thresholds: `STEPS + 1` intensities from the scan's least
/// to its greatest.
#[derive(Clone, Copy)]
struct Steps {
    lo: f64,
    step: f64,
}

impl Steps {
    /// Candidate `j`, a 32-bit float as the intensities are, so that what
    /// it separates here is what it separates in the field.
    fn at(&self, j: usize) -> f64 {
        (self.lo + j as f64 * self.step) as f32 as f64
    }

    /// The candidates `j` with `a < at(j) <= b` (`a < b`), as a range.
    fn straddled(&self, a: f64, b: f64) -> std::ops::RangeInclusive<usize> {
        let guess = |v: f64| ((v - self.lo) / self.step).floor().clamp(0.0, STEPS as f64) as usize;
        // The first above a, and the last at or below b, from a guess
        // that rounding may put one off.
        let mut first = guess(a);
        while first <= STEPS && self.at(first) <= a {
            first += 1;
        }
        while first > 0 && self.at(first - 1) > a {
            first -= 1;
        }
        let mut last = guess(b);
        while last > 0 && self.at(last) > b {
            last -= 1;
        }
        while last < STEPS && self.at(last + 1) <= b {
            last += 1;
        }
        first..=last
    }
}

impl Boundaries {
    /// Each pair of labels that touch across a voxel face, and the
    /// intensity of `intensity` (the labels' voxels) that separates the
    /// most of their faces: the middle of the widest range of intensities
    /// that does. Where none separates any, the faces' mean middle
    /// intensity.
    pub fn estimate(lv: &LabelVolume, intensity: &[f32]) -> Boundaries {
        let finite = |v: &f32| v.is_finite();
        let lo = intensity.par_iter().copied().filter(finite).reduce(|| f32::INFINITY, f32::min);
        let hi = intensity.par_iter().copied().filter(finite).reduce(|| f32::NEG_INFINITY, f32::max);
        if lo > hi {
            return Boundaries::default();
        }
        let steps = Steps { lo: lo as f64, step: ((hi - lo) as f64 / STEPS as f64).max(f64::MIN_POSITIVE) };
        let tallies = tally_faces(lv, intensity, steps);
        let mut pairs: Vec<Boundary> =
            tallies.into_iter().map(|(labels, tally)| Self::boundary(labels, &tally, steps)).collect();
        pairs.sort_by_key(|b| b.labels);
        Boundaries { pairs }
    }

    /// The threshold of one boundary from its tally.
    fn boundary(labels: (u16, u16), tally: &Tally, steps: Steps) -> Boundary {
        let straddling = tally.straddling();
        let most = straddling.iter().copied().max().unwrap_or(0);
        if most == 0 {
            let threshold = (tally.middles / tally.finite.max(1) as f64) as f32;
            return Boundary {
                labels,
                threshold,
                separating: (threshold, threshold),
                faces: tally.faces,
                separated: 0,
            };
        }
        // The widest run of candidates that separate the most.
        let (mut best, mut run_start) = ((0, 0), None);
        for (j, &c) in straddling.iter().enumerate().chain([(STEPS + 1, &-1)]) {
            match (c == most, run_start) {
                (true, None) => run_start = Some(j),
                (false, Some(s)) => {
                    if j - s > best.1 - best.0 {
                        best = (s, j);
                    }
                    run_start = None;
                }
                _ => {}
            }
        }
        let threshold = steps.at((best.0 + best.1 - 1) / 2) as f32;
        let separating = (steps.at(best.0) as f32, steps.at(best.1 - 1) as f32);
        Boundary { labels, threshold, separating, faces: tally.faces, separated: most as u64 }
    }

    /// The faces the thresholds separate, of all faces between labels.
    pub fn agreement(&self) -> (u64, u64) {
        self.pairs.iter().fold((0, 0), |(s, f), b| (s + b.separated, f + b.faces))
    }

    /// What the estimate found, for a line on stderr: how many faces the
    /// thresholds separate, and the first few boundaries.
    pub fn summary(&self) -> String {
        let (separated, faces) = self.agreement();
        let percent = 100.0 * separated as f64 / faces.max(1) as f64;
        let listed: Vec<String> = self
            .pairs
            .iter()
            .take(4)
            .map(|b| format!("{}|{} at {}", b.labels.0, b.labels.1, significant(b.threshold)))
            .collect();
        let more = match self.pairs.len().saturating_sub(4) {
            0 => String::new(),
            n => format!(" and {n} more"),
        };
        let n = self.pairs.len();
        format!(
            "{n} {} between labels, whose thresholds separate {percent:.2} % of their {faces} voxel faces: {}{more}",
            if n == 1 { "boundary" } else { "boundaries" },
            listed.join(", ")
        )
    }
}

/// `v` to 5 significant digits (a CT's 881.1, an MR's 0.41234).
pub fn significant(v: f32) -> f32 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(4 - (v.abs() as f64).log10().floor() as i32);
    ((v as f64 * scale).round() / scale) as f32
}

/// Each pair of labels' faces, tallied against the candidate thresholds
/// `steps`, in parallel over slices.
fn tally_faces(lv: &LabelVolume, intensity: &[f32], steps: Steps) -> HashMap<(u16, u16), Tally> {
    let [nx, ny, nz] = lv.dims.as_array();
    let plane = nx * ny;
    with_labels!(&lv.labels, lab => (0..nz)
    .into_par_iter()
    .fold(HashMap::new, |mut tallies: HashMap<(u16, u16), Tally>, z| {
        let mut face = |i: usize, j: usize| {
            let (a, b) = (lab[i].value(), lab[j].value());
            if a == b {
                return;
            }
            let (la, lb) = (lv.codebook.label(a), lv.codebook.label(b));
            let (va, vb) = (intensity[i] as f64, intensity[j] as f64);
            let tally = tallies.entry((la.min(lb), la.max(lb))).or_default();
            tally.faces += 1;
            if !(va.is_finite() && vb.is_finite()) {
                return;
            }
            tally.finite += 1;
            tally.middles += 0.5 * (va + vb);
            let (low, high) = (va.min(vb), va.max(vb));
            if low < high {
                let r = steps.straddled(low, high);
                if r.start() <= r.end() {
                    tally.straddled.push((*r.start() as u16, *r.end() as u16));
                }
            }
        };
        // Along x, y and z: each row against itself shifted, the next
        // row and the row above, passing over runs of one label fast.
        for y in 0..ny {
            let row = plane * z + nx * y;
            let changes = |i: usize, j: usize, n: usize| {
                lab[i..i + n].iter().zip(&lab[j..j + n]).enumerate().filter(|(_, (a, b))| a != b).map(|(k, _)| k)
            };
            for k in changes(row, row + 1, nx.saturating_sub(1)) {
                face(row + k, row + k + 1);
            }
            if y + 1 < ny {
                for k in changes(row, row + nx, nx) {
                    face(row + k, row + k + nx);
                }
            }
            if z + 1 < nz {
                for k in changes(row, row + plane, nx) {
                    face(row + k, row + k + plane);
                }
            }
        }
        tallies
    })
    .reduce(HashMap::new, |mut a, b| {
        for (pair, t) in b {
            match a.get_mut(&pair) {
                Some(mine) => mine.merge(t),
                None => {
                    a.insert(pair, t);
                }
            }
        }
        a
    }))
}

/// The field of the labels `members` (per label; never the background) of
/// a label map whose surfaces the scan `intensity` places, at the
/// thresholds `boundaries` found: at each voxel, the intensity's distance
/// to the nearest threshold of a boundary between its label and one on the
/// other side of the surface (members and the rest), signed and
/// constrained by whether it is a member. A label with no such boundary
/// takes the nearest of all those thresholds, which only shapes normals.
///
/// A boundary that separates over a range of intensities takes, from
/// there, the threshold of another boundary of one of its labels across
/// the surface: with the skin hidden, bone on air lies at bone's threshold
/// on soft tissue; with the skin shown, at the skin's on air (as
/// `--threshold` draws them).
pub fn placed_field(
    lv: &LabelVolume,
    intensity: &[f32],
    boundaries: &Boundaries,
    members: &[bool],
    spacing: [f32; 3],
    smooth_mm: f32,
) -> SurfaceField {
    let member = |l: u16| l != 0 && members.get(l as usize).copied().unwrap_or(false);
    let labels = lv.max_label as usize + 1;
    let crossed: Vec<&Boundary> =
        boundaries.pairs.iter().filter(|b| member(b.labels.0) != member(b.labels.1)).collect();
    let shares = |a: (u16, u16), b: (u16, u16)| a != b && (a.0 == b.0 || a.0 == b.1 || a.1 == b.0 || a.1 == b.1);
    let placed = |b: &Boundary| {
        let middle = 0.5 * (b.separating.0 + b.separating.1);
        crossed
            .iter()
            .filter(|o| shares(o.labels, b.labels) && (b.separating.0..=b.separating.1).contains(&o.threshold))
            .map(|o| o.threshold)
            .min_by(|x, y| (x - middle).abs().total_cmp(&(y - middle).abs()))
            .unwrap_or(b.threshold)
    };
    let mut across: Vec<Vec<f32>> = vec![Vec::new(); labels];
    for b in &crossed {
        let t = placed(b);
        for l in [b.labels.0, b.labels.1] {
            if let Some(list) = across.get_mut(l as usize) {
                list.push(t);
            }
        }
    }
    let every: Vec<f32> = across.iter().flatten().copied().collect();
    for list in across.iter_mut().filter(|l| l.is_empty()) {
        list.clone_from(&every);
    }
    let distance = |v: f32, list: &[f32]| list.iter().map(|&t| (v - t).abs()).fold(f32::INFINITY, f32::min);
    let value = |v: f32, l: u16| scan_value(distance(v, &across[l as usize]), member(l));
    let exact: Vec<f32> = with_labels!(&lv.labels, lab => intensity
        .par_iter()
        .zip(lab.par_iter())
        .map(|(&v, &s)| value(v, lv.codebook.label(s.value())))
        .collect());
    // Outside the volume reads as the background at the darkest intensity.
    let lowest = intensity.par_iter().copied().filter(|v| v.is_finite()).reduce(|| f32::INFINITY, f32::min);
    let outside = if lowest.is_finite() { scan_value(distance(lowest, &across[0]), false) } else { -1.0 };
    scan_field(lv.dims.as_array(), exact, outside, spacing, smooth_mm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Dims;

    /// A smooth scan of `dims` voxels, whole numbers as a CT's, with a
    /// `step` up from x = 23 on; and its labels by `thresholds` (as
    /// `--threshold` makes them).
    fn thresholded(dims: [usize; 3], thresholds: &[f32], step: f32) -> (LabelVolume, Vec<f32>) {
        let [nx, ny, _] = dims;
        let intensity: Vec<f32> = (0..dims.iter().product::<usize>())
            .map(|i| {
                let (x, y, z) = ((i % nx) as f32, ((i / nx) % ny) as f32, (i / (nx * ny)) as f32);
                let up = if x >= 23.0 { step } else { 0.0 };
                (1000.0 + 400.0 * (0.21 * x).sin() * (0.17 * y + 0.5).cos() + 37.0 * z + up).round()
            })
            .collect();
        let labels = intensity.iter().map(|&v| thresholds.iter().take_while(|&&t| v >= t).count() as u16).collect();
        (LabelVolume::new(Dims::new(dims[0], dims[1], dims[2]), [1.0; 3], labels), intensity)
    }

    /// Each pair's faces by brute force: (low, high) intensities.
    fn faces_of(lv: &LabelVolume, intensity: &[f32], pair: (u16, u16)) -> Vec<(f32, f32)> {
        let [nx, ny, nz] = lv.dims.as_array();
        let mut out = Vec::new();
        for i in 0..nx * ny * nz {
            let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
            for (ok, j) in [(x + 1 < nx, i + 1), (y + 1 < ny, i + nx), (z + 1 < nz, i + nx * ny)] {
                if !ok {
                    continue;
                }
                let (a, b) = (lv.label(i), lv.label(j));
                if (a.min(b), a.max(b)) == pair && a != b {
                    let (va, vb) = (intensity[i], intensity[j]);
                    out.push((va.min(vb), va.max(vb)));
                }
            }
        }
        out
    }

    #[test]
    fn thresholded_labels_give_thresholds_that_separate_every_face() {
        // The step makes labels 0 and 2 touch too.
        let (lv, intensity) = thresholded([41, 37, 23], &[900.0, 1250.0], 800.0);
        let found = Boundaries::estimate(&lv, &intensity);
        let pairs: Vec<(u16, u16)> = found.pairs.iter().map(|b| b.labels).collect();
        assert_eq!(pairs, [(0, 1), (0, 2), (1, 2)]);
        for b in &found.pairs {
            let faces = faces_of(&lv, &intensity, b.labels);
            assert_eq!(b.faces, faces.len() as u64, "{:?}", b.labels);
            assert_eq!(b.separated, b.faces, "{:?}: the labels' own threshold separates them all", b.labels);
            // Within the range that separates them all, near its middle.
            let above = faces.iter().map(|f| f.0).fold(f32::MIN, f32::max);
            let below = faces.iter().map(|f| f.1).fold(f32::MAX, f32::min);
            assert!(
                above < b.threshold && b.threshold <= below,
                "{:?}: {} not in ({above}, {below}]",
                b.labels,
                b.threshold
            );
            let middle = 0.5 * (above + below);
            assert!(
                (b.threshold - middle).abs() <= 0.01 * (below - above) + 1.0,
                "{:?}: {} far from {middle}",
                b.labels,
                b.threshold
            );
        }
        assert_eq!(found.agreement().0, found.agreement().1);
    }

    #[test]
    fn labels_drawn_apart_from_the_scan_separate_fewer_faces() {
        let (by_threshold, intensity) = thresholded([41, 37, 23], &[1100.0], 0.0);
        let mut labels = by_threshold.to_vec();
        // A block labelled at random, whatever the scan says there.
        let mut state = 7u64;
        for z in 5..15 {
            for y in 5..20 {
                for x in 5..25 {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    labels[x + 41 * (y + 37 * z)] = (state >> 62 == 0) as u16;
                }
            }
        }
        let lv = LabelVolume::new(by_threshold.dims, [1.0; 3], labels);
        let found = Boundaries::estimate(&lv, &intensity);
        let (separated, faces) = found.agreement();
        assert!(separated < faces * 9 / 10, "{separated} of {faces} separated");
        // What is separated is what the threshold separates, face by face.
        let b = &found.pairs[0];
        let by_hand =
            faces_of(&lv, &intensity, (0, 1)).iter().filter(|f| f.0 < b.threshold && b.threshold <= f.1).count();
        assert_eq!(b.separated, by_hand as u64);
    }

    #[test]
    fn any_labels_and_scan_give_counts_that_add_up() {
        // Random labels on random scans, with NaN, infinities, one value
        // throughout, and volumes one voxel thin: no panic, and each
        // boundary's faces and separated faces as counted by hand.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        for (k, dims) in [[1, 1, 1], [5, 1, 1], [1, 4, 3], [7, 6, 5], [3, 9, 2]].into_iter().enumerate() {
            for scan in 0..4 {
                let n = dims.iter().product::<usize>();
                let labels: Vec<u16> = (0..n).map(|_| (next() % 4) as u16 * 100).collect();
                let intensity: Vec<f32> = (0..n)
                    .map(|_| match (scan, next() % 10) {
                        (0, _) => 7.0,
                        (1, 0) => f32::NAN,
                        (1, 1) => f32::INFINITY,
                        (2, _) => (next() % 5) as f32,
                        _ => (next() % 1000) as f32 * 1e-3 - 0.5,
                    })
                    .collect();
                let lv = LabelVolume::new(Dims::new(dims[0], dims[1], dims[2]), [1.0; 3], labels);
                let found = Boundaries::estimate(&lv, &intensity);
                for b in &found.pairs {
                    let faces = faces_of(&lv, &intensity, b.labels);
                    assert_eq!(b.faces, faces.len() as u64, "{dims:?} scan {scan}: {:?}", b.labels);
                    // A face with an intensity not finite separates nothing.
                    let finite = |f: &&(f32, f32)| f.0.is_finite() && f.1.is_finite();
                    let by_hand =
                        faces.iter().filter(finite).filter(|f| f.0 < b.threshold && b.threshold <= f.1).count() as u64;
                    assert_eq!(b.separated, by_hand, "{dims:?} scan {scan} ({k}): {b:?}");
                    assert!(b.threshold.is_finite(), "{b:?}");
                }
                let field = placed_field(&lv, &intensity, &found, &[false, true], [1.0; 3], 1.0);
                assert!(field.outside < 0.0);
            }
        }
    }

    #[test]
    fn the_placed_field_of_thresholded_labels_is_the_thresholds_field() {
        // With one visible label the boundaries' thresholds are the
        // labels' own, to within their step: the two fields then agree to
        // within that, at every voxel.
        // Labels 0 and 2 touch too, where any intensity between theirs
        // separates them.
        let (lv, intensity) = thresholded([41, 37, 23], &[900.0, 1250.0], 800.0);
        let found = Boundaries::estimate(&lv, &intensity);
        assert_eq!(found.pairs.len(), 3);
        let (s0, s1) = found.pairs[1].separating;
        assert!(s0 < 900.0 && s1 >= 1250.0, "bone on air separates from {s0} to {s1}");
        let off =
            [0, 2].map(|k| (found.pairs[k].threshold - [900.0, 1250.0][k / 2]).abs()).into_iter().fold(0.0, f32::max);
        let dims = lv.dims.as_array();
        let n = dims.map(|d| d as i32);
        for visible in [[false, false, true], [false, true, false], [false, true, true], [true, true, false]] {
            let placed = placed_field(&lv, &intensity, &found, &visible, [1.0; 3], 1.0);
            let exact = super::super::intensity_field(&lv, &intensity, &[900.0, 1250.0], &visible, [1.0; 3], 1.0);
            let mut worst = 0.0f32;
            for i in 0..intensity.len() {
                let v = [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])].map(|c| c as i32);
                let (a, b) = (placed.at(n, v, 0), exact.at(n, v, 0));
                assert_eq!(a > 0.0, b > 0.0, "{visible:?} voxel {v:?}: the sign differs");
                // As far as the thresholds are apart, and 16 bits' rounding
                // and marks (an ulp each).
                let beyond = (a - b).abs() - off - a.abs().max(b.abs()) / 256.0;
                worst = worst.max(beyond);
            }
            assert!(worst <= 1e-3, "{visible:?}: the fields differ by {worst} more than the thresholds ({off})");
            assert!(placed.outside < 0.0);
        }
    }
}
