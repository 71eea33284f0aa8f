//! Per-voxel surface normals, computed once per volume (multi-threaded) and
//! stored octahedrally in two signed bytes, as the GPU's `rg8snorm` normal
//! texture reads them.
//!
//! Only border voxels (an object voxel with a 6-neighbour of another label;
//! outside the volume counts as background) get a normal; the first voxel a
//! ray hits is always one. Two estimators, both over the ball of radius 3:
//! - `Object`: gradient of the exact Euclidean distance transform of each
//!   object (computed separably and truncated where it can no longer matter),
//!   signed: voxels outside the object count minus their distance to it, so
//!   the field is smooth across the surface instead of clamped at zero;
//! - `Scene`: gradient of the intensity, turned to point out of the object.
//!
//! Both work in millimetres: offsets are scaled by the voxel size and the sum
//! is corrected by the ball's (diagonal) second-moment matrix, so anisotropic
//! voxels do not tilt the normals. Where an estimate vanishes or points into
//! the object, fallbacks guarantee a unit normal that points out.
//!
//! The distance transform is `distance`'s, the two-byte code
//! `octahedral`'s; this module holds the estimators.

mod distance;
mod octahedral;

pub use distance::distance_to_other_label;
pub use octahedral::{decode_octahedral, encode_octahedral, sign};

use crate::labels::{Label, LabelVolume};
use crate::volume::Slab;
use crate::with_labels;
use glam::Vec3;
use rayon::prelude::*;

/// Radius of the gradient ball, in voxels.
pub const RADIUS: i32 = 3;

/// Which estimator to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NormalMethod {
    #[default]
    Object,
    Scene,
}

impl std::str::FromStr for NormalMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        // Any case, as the named views take it.
        match s.trim().to_ascii_lowercase().as_str() {
            "object" => Ok(NormalMethod::Object),
            "scene" => Ok(NormalMethod::Scene),
            _ => Err(format!("unknown normal method {s:?} (object or scene)")),
        }
    }
}

impl std::fmt::Display for NormalMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            NormalMethod::Object => "object",
            NormalMethod::Scene => "scene",
        })
    }
}

/// The per-volume normal field.
pub struct Normals {
    /// Octahedral code per voxel (zero for voxels that are not on a border).
    pub encoded: Vec<[i8; 2]>,
    pub method: NormalMethod,
    /// How many border voxels took each path: the estimate, the label
    /// gradient, the thin-structure direction or empty-neighbour sum, a
    /// single face direction.
    pub fallbacks: [u64; 4],
}

impl Normals {
    /// No normals yet: a scene in smooth mode, whose field brings its own,
    /// computes these only if voxel mode is asked for.
    pub fn pending(method: NormalMethod) -> Self {
        Self { encoded: Vec::new(), method, fallbacks: [0; 4] }
    }

    pub fn is_pending(&self) -> bool {
        self.encoded.is_empty()
    }
}

/// One offset of the gradient ball.
struct BallOffset {
    d: [i32; 3],
    /// Unit vector of the offset in mm.
    unit: Vec3,
}

fn ball(spacing: [f32; 3]) -> (Vec<BallOffset>, Vec3) {
    let s = Vec3::from(spacing);
    let mut out = Vec::new();
    let mut moment = Vec3::ZERO;
    for dz in -RADIUS..=RADIUS {
        for dy in -RADIUS..=RADIUS {
            for dx in -RADIUS..=RADIUS {
                let r2 = dx * dx + dy * dy + dz * dz;
                if r2 == 0 || r2 > RADIUS * RADIUS {
                    continue;
                }
                let mm = Vec3::new(dx as f32, dy as f32, dz as f32) * s;
                let len = mm.length();
                // Diagonal of sum(mm mm^T / |mm|): a linear field's gradient g
                // sums to moment * g, so dividing by it recovers g.
                moment += mm * mm / len;
                out.push(BallOffset { d: [dx, dy, dz], unit: mm / len });
            }
        }
    }
    (out, moment)
}

/// Computes the normals of every border voxel.
///
/// `scene` is the intensity volume (same voxel order) for `Scene`; `spacing`
/// is the voxel size to work in (all ones to ignore it).
pub fn compute(lv: &LabelVolume, method: NormalMethod, scene: Option<&[f32]>, spacing: [f32; 3]) -> Normals {
    compute_with_progress(lv, method, scene, spacing, &crate::progress::Silent)
}

/// [`compute`], reporting progress as it goes: one stage, "normals", a step
/// per slice (the distance transform counts for a quarter).
pub fn compute_with_progress(
    lv: &LabelVolume,
    method: NormalMethod,
    scene: Option<&[f32]>,
    spacing: [f32; 3],
    progress: &dyn crate::progress::Progress,
) -> Normals {
    compute_in_slabs(lv, method, scene, spacing, progress, SLAB_VOXELS)
}

/// [`compute_with_progress`], the distance transform done in slabs of at
/// most `slab_voxels` voxels (at least 16 slices).
fn compute_in_slabs(
    lv: &LabelVolume,
    method: NormalMethod,
    scene: Option<&[f32]>,
    spacing: [f32; 3],
    progress: &dyn crate::progress::Progress,
    slab_voxels: usize,
) -> Normals {
    with_labels!(&lv.labels, lab => compute_in_slabs_of(lv, lab, method, scene, spacing, progress, slab_voxels))
}

fn compute_in_slabs_of<L: Label>(
    lv: &LabelVolume,
    lab: &[L],
    method: NormalMethod,
    scene: Option<&[f32]>,
    spacing: [f32; 3],
    progress: &dyn crate::progress::Progress,
    slab_voxels: usize,
) -> Normals {
    let d = lv.dims;
    let (nx, ny, nz) = (d.nx as i32, d.ny as i32, d.nz as i32);
    let (ball, moment) = ball(spacing);
    let max_spacing = spacing.iter().cloned().fold(0.0, f32::max);
    let edt_share = if method == NormalMethod::Object { d.nz / 3 } else { 0 };
    progress.start("normals", (d.nz + edt_share) as u64);
    let cap = (RADIUS + 1) as f32 * max_spacing * 1.01;
    let scene_outside = scene.map(|s| s.iter().cloned().fold(f32::INFINITY, f32::min)).unwrap_or(0.0);
    let half_voxel = 0.5 * spacing.iter().cloned().fold(f32::INFINITY, f32::min);
    let plane = d.nx * d.ny;
    let linear: Vec<isize> = ball
        .iter()
        .map(|b| b.d[0] as isize + b.d[1] as isize * nx as isize + b.d[2] as isize * plane as isize)
        .collect();
    let units: Vec<[f32; 3]> = ball.iter().map(|b| b.unit.to_array()).collect();
    let axes = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];

    let mut encoded = vec![[0i8; 2]; d.len()];
    let mut fallbacks = [0u64; 4];
    // A slab of slices at a time, so the distance transform's buffers stay
    // small (a whole-body volume's would be 8 bytes a voxel).
    let slab = (slab_voxels / plane.max(1)).max(16).min(d.nz.max(1));
    // The distance transform's buffers, kept from slab to slab.
    let (mut distances, mut scratch) = (Vec::new(), Vec::new());
    for z0 in (0..d.nz).step_by(slab) {
        let z1 = (z0 + slab).min(d.nz);
        let object_field = match method {
            NormalMethod::Object => {
                let near = z0.saturating_sub(RADIUS as usize)..(z1 + RADIUS as usize).min(d.nz);
                let mut d2 = std::mem::take(&mut distances);
                distance_to_other_label(lv, spacing, cap, near.clone(), &mut d2, &mut scratch);
                d2.par_iter_mut().for_each(|v| *v = v.sqrt());
                progress.advance((z1 * edt_share / d.nz - z0 * edt_share / d.nz) as u64);
                Some(Slab { values: d2, base: near.start * plane })
            }
            NormalMethod::Scene => None,
        };
        let counts = encoded[z0 * plane..z1 * plane]
            .par_chunks_mut(plane)
            .enumerate()
            .map(|(dz, out)| {
                let z = (z0 + dz) as i32;
                let mut counts = [0u64; 4];
                for y in 0..ny {
                    for x in 0..nx {
                        let i = (x + nx * (y + ny * z)) as usize;
                        let l = lab[i];
                        if l.value() == 0 {
                            continue;
                        }
                        let label_at = |x: i32, y: i32, z: i32| -> Option<L> {
                            if x < 0 || y < 0 || z < 0 || x >= nx || y >= ny || z >= nz {
                                None
                            } else {
                                Some(lab[(x + nx * (y + ny * z)) as usize])
                            }
                        };
                        // Which 6-neighbours are of another label.
                        let nb = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)];
                        let mut open = [false; 6];
                        for (k, (dx, dy, dz)) in nb.iter().enumerate() {
                            open[k] = label_at(x + dx, y + dy, z + dz) != Some(l);
                        }
                        if !open.iter().any(|&o| o) {
                            continue;
                        }
                        // Out with a margin, so the 2-byte encoding (under a
                        // degree of error) cannot turn it inwards.
                        let points_out = |n: Vec3| {
                            let n = n.normalize_or_zero();
                            open.iter().zip(&axes).any(|(&o, a)| o && n.dot(*a) > 0.03)
                        };
                        let inside = x >= RADIUS
                            && y >= RADIUS
                            && z >= RADIUS
                            && x < nx - RADIUS
                            && y < ny - RADIUS
                            && z < nz - RADIUS;
                        // One pass over the ball: the estimate and the label gradient.
                        let field = |q: Option<usize>, same: bool, d: [i32; 3]| -> f32 {
                            match (&object_field, scene) {
                                // Signed distance: positive inside, minus the
                                // distance to the object outside it. Distances run
                                // between voxel centres; the surface lies half a
                                // voxel before the first outside one.
                                (Some(dist), _) => match q {
                                    Some(q) if same => dist.at(q) - half_voxel,
                                    Some(q) => half_voxel - dist.at(q),
                                    None => {
                                        half_voxel
                                            - outside_distance([x + d[0], y + d[1], z + d[2]], [nx, ny, nz], spacing)
                                    }
                                },
                                (None, Some(s)) => q.map_or(scene_outside, |q| s[q]),
                                (None, None) => 0.0,
                            }
                        };
                        let centre = field(Some(i), true, [0; 3]);
                        let (est, out_dir) = if inside {
                            // Fast path: the whole ball is in the volume.
                            match (&object_field, scene) {
                                (Some(dist), _) => ball_sum(&units, &linear, i, l, lab, centre, |q, same| {
                                    if same {
                                        dist.at(q) - half_voxel
                                    } else {
                                        half_voxel - dist.at(q)
                                    }
                                }),
                                (None, Some(s)) => ball_sum(&units, &linear, i, l, lab, centre, |q, _| s[q]),
                                (None, None) => (Vec3::ZERO, Vec3::ZERO),
                            }
                        } else {
                            let mut est = Vec3::ZERO;
                            let mut out_dir = Vec3::ZERO;
                            for b in &ball {
                                let (qx, qy, qz) = (x + b.d[0], y + b.d[1], z + b.d[2]);
                                let q = (qx >= 0 && qy >= 0 && qz >= 0 && qx < nx && qy < ny && qz < nz)
                                    .then(|| (qx + nx * (qy + ny * qz)) as usize);
                                let same = q.is_some_and(|q| lab[q] == l);
                                if !same {
                                    out_dir += b.unit;
                                }
                                est += (field(q, same, b.d) - centre) * b.unit;
                            }
                            (est, out_dir)
                        };
                        // Distance and brightness grow into the object: the
                        // outward normal is minus the gradient.
                        let mut n = -(est / moment);
                        if method == NormalMethod::Scene && n.dot(out_dir) < 0.0 {
                            n = -n;
                        }
                        let out_dir = out_dir / moment;
                        let open_sum: Vec3 = open.iter().zip(&axes).filter(|(o, _)| **o).map(|(_, a)| *a).sum();
                        let (normal, stage) = if n.length_squared() > 1e-12 && points_out(n) {
                            (n, 0)
                        } else if out_dir.length_squared() > 1e-12 && points_out(out_dir) {
                            (out_dir, 1)
                        } else if let Some(n) = thin_normal(
                            &ball,
                            |b| {
                                let (qx, qy, qz) = (x + b.d[0], y + b.d[1], z + b.d[2]);
                                qx >= 0
                                    && qy >= 0
                                    && qz >= 0
                                    && qx < nx
                                    && qy < ny
                                    && qz < nz
                                    && lab[(qx + nx * (qy + ny * qz)) as usize] == l
                            },
                            spacing,
                        )
                        .map(|n| if points_out(n) { n } else { -n })
                        .filter(|&n| points_out(n))
                        {
                            (n, 2)
                        } else if open_sum.length_squared() > 0.5 {
                            (open_sum, 2)
                        } else {
                            (axes[open.iter().position(|&o| o).unwrap()], 3)
                        };
                        counts[stage] += 1;
                        out[(x + nx * y) as usize] = encode_octahedral(normal.normalize());
                    }
                }
                progress.advance(1);
                counts
            })
            .reduce(|| [0u64; 4], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]);
        for (f, c) in fallbacks.iter_mut().zip(counts) {
            *f += c;
        }
        if let Some(field) = object_field {
            distances = field.values;
        }
    }
    progress.finish();
    Normals { encoded, method, fallbacks }
}

/// Voxels a slab of the normals' distance transform holds, at most.
const SLAB_VOXELS: usize = 16 << 20;

/// Sums `(value(q) - centre) * unit` and the units towards voxels of another
/// label over a ball lying wholly inside the volume (`linear` offsets).
#[inline(always)]
fn ball_sum<L: Label>(
    units: &[[f32; 3]],
    linear: &[isize],
    i: usize,
    l: L,
    lab: &[L],
    centre: f32,
    value: impl Fn(usize, bool) -> f32,
) -> (Vec3, Vec3) {
    let (mut e, mut o) = ([0f32; 3], [0f32; 3]);
    for (u, &off) in units.iter().zip(linear) {
        let q = (i as isize + off) as usize;
        let same = lab[q] == l;
        let w = value(q, same) - centre;
        let other = if same { 0.0 } else { 1.0 };
        for a in 0..3 {
            e[a] += w * u[a];
            o[a] += other * u[a];
        }
    }
    (Vec3::from(e), Vec3::from(o))
}

/// For thin structures, whose gradients cancel: the direction in which the
/// object's voxels in the ball spread least (the smallest eigenvector of
/// their scatter matrix, found by power iteration on its complement).
fn thin_normal(ball: &[BallOffset], same: impl Fn(&BallOffset) -> bool, spacing: [f32; 3]) -> Option<Vec3> {
    let s = Vec3::from(spacing);
    let mut c = glam::Mat3::ZERO;
    for b in ball.iter().filter(|b| same(b)) {
        let d = Vec3::new(b.d[0] as f32, b.d[1] as f32, b.d[2] as f32) * s;
        c += glam::Mat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let trace = c.x_axis.x + c.y_axis.y + c.z_axis.z;
    if trace <= 0.0 {
        return None;
    }
    let m = glam::Mat3::from_diagonal(Vec3::splat(trace)) - c;
    let mut v = Vec3::new(0.577, 0.578, 0.579);
    for _ in 0..32 {
        v = (m * v).normalize_or_zero();
        if v == Vec3::ZERO {
            return None;
        }
    }
    Some(v)
}

/// Distance (mm) from a point outside the volume to the volume's voxels:
/// the object it borders reaches the face, so this is its distance to it.
fn outside_distance(q: [i32; 3], n: [i32; 3], spacing: [f32; 3]) -> f32 {
    let mut d2 = 0.0;
    for a in 0..3 {
        let excess = if q[a] < 0 { -q[a] } else { (q[a] - (n[a] - 1)).max(0) };
        d2 += (excess as f32 * spacing[a]).powi(2);
    }
    d2.sqrt()
}

/// True when `p` (in bounds) is a border voxel: an object voxel with a
/// 6-neighbour of another label or outside the volume.
pub fn is_border(lv: &LabelVolume, p: [usize; 3]) -> bool {
    let d = lv.dims;
    let l = lv.get(p[0], p[1], p[2]);
    if l == 0 {
        return false;
    }
    let n = [d.nx, d.ny, d.nz];
    (0..3).any(|a| {
        let mut lo = p;
        let mut hi = p;
        (p[a] == 0 || {
            lo[a] -= 1;
            lv.get(lo[0], lo[1], lo[2]) != l
        }) || (p[a] + 1 == n[a] || {
            hi[a] += 1;
            lv.get(hi[0], hi[1], hi[2]) != l
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Dims;

    #[test]
    fn normals_in_slabs_equal_normals_in_one_piece() {
        // Balls of several labels, touching and cut by the volume's faces,
        // over 70 slices: slabs of 16 slices split them everywhere.
        let (nx, ny, nz) = (23, 19, 70);
        let centres = [[5.0, 6.0, 3.0, 6.0], [14.0, 9.0, 20.0, 8.0], [11.0, 12.0, 33.0, 5.0], [17.0, 4.0, 52.0, 9.0]];
        let mut labels = Vec::new();
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let p = [x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5];
                    let inside = centres.iter().position(|c| {
                        (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2) < c[3] * c[3]
                    });
                    labels.push(inside.map_or(0, |k| k as u16 + 1));
                }
            }
        }
        let lv = LabelVolume::new(Dims::new(nx, ny, nz), [0.8, 0.9, 1.7], labels);
        let silent = &crate::progress::Silent;
        let whole = compute_in_slabs(&lv, NormalMethod::Object, None, lv.spacing, silent, usize::MAX);
        let slabs = compute_in_slabs(&lv, NormalMethod::Object, None, lv.spacing, silent, 16 * nx * ny);
        assert!(whole.encoded.iter().filter(|e| **e != [0, 0]).count() > 1000, "many border voxels");
        assert_eq!(whole.encoded, slabs.encoded);
        assert_eq!(whole.fallbacks, slabs.fallbacks);
    }
}
