//! Cuts: a crop box and clip planes that remove part of the volume for one
//! view. What they remove is empty space for every object, and where they
//! cut through a drawn object the cut face is capped: drawn solid in the
//! object's colour and lit with the plane's normal.
//!
//! The kept region is convex (a box intersected with half-spaces), so each
//! ray keeps one interval of its parameter. The traversal starts where that
//! interval starts and stops where it ends; skipping jumps only within it,
//! so no jump passes a cut face. A ray whose interval starts on a cut face
//! inside a drawn object meets the cap there.
//!
//! Crop bounds are voxel indices (voxel `i` covers `[i, i + 1)`), so in
//! voxel mode a crop keeps whole voxels and is exact. Clip planes are in
//! millimetres on the LPS axes, measured from the volume's centre; a clip
//! plane normal to an axis is applied as a crop bound at its (fractional)
//! position, so it gives exactly the crop it matches.

use anyhow::{bail, Result};
use glam::Vec3;

/// The most clip planes at once.
pub const MAX_CLIPS: usize = 6;

/// The cuts as the user gives them (part of `RenderParams`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Cuts {
    /// Per axis, the voxels kept: `lo <= i < hi`; `None` is the volume's edge.
    pub crop: [[Option<i32>; 2]; 3],
    /// Kept half-spaces `n . p <= d`, as `[nx, ny, nz, d]`.
    pub clips: [Option<[f32; 4]>; MAX_CLIPS],
}

impl Cuts {
    pub fn is_empty(&self) -> bool {
        self.crop.iter().flatten().all(|b| b.is_none()) && self.clips.iter().all(|c| c.is_none())
    }

    /// Adds a clip plane; fails past [`MAX_CLIPS`].
    pub fn add_clip(&mut self, plane: [f32; 4]) -> Result<()> {
        match self.clips.iter_mut().find(|c| c.is_none()) {
            Some(slot) => {
                *slot = Some(plane);
                Ok(())
            }
            None => bail!("--clip: at most {MAX_CLIPS} planes"),
        }
    }

    /// Checks the cuts against the volume, of `dims` voxels of `spacing`
    /// mm: each crop bound within `0..=n` and something left on each axis,
    /// and no clip plane past the volume's box (which would leave nothing).
    pub fn check(&self, dims: [usize; 3], spacing: [f32; 3]) -> Result<()> {
        let half = Vec3::from_array(std::array::from_fn(|a| dims[a] as f32 * spacing[a] * 0.5));
        for &[nx, ny, nz, d] in self.clips.iter().flatten() {
            let n = Vec3::new(nx, ny, nz);
            // The box's nearest point along n is at -|n| . half from its centre.
            let nearest = -n.abs().dot(half);
            if d < nearest {
                bail!(
                    "--clip {nx},{ny},{nz},{d} keeps nothing: the volume's box reaches only {nearest:.1} along that \
                     normal (offsets are in mm from the volume's centre)"
                );
            }
        }
        for (a, name) in ["X", "Y", "Z"].iter().enumerate() {
            let n = dims[a] as i32;
            let lo = self.crop[a][0].unwrap_or(0);
            let hi = self.crop[a][1].unwrap_or(n);
            let [nx, ny, nz] = dims;
            if lo < 0 || hi > n {
                bail!("--crop {name} {lo}:{hi} reaches past 0:{n}: bounds are voxel indices from 0 to {n} (the volume is {nx} x {ny} x {nz})");
            }
            if lo >= hi {
                bail!("--crop {name} {lo}:{hi} leaves nothing of 0:{n} (the volume is {nx} x {ny} x {nz})");
            }
        }
        Ok(())
    }
}

/// Parses `X0:X1,Y0:Y1,Z0:Z1`, any bound left out (`:,:,54:`).
pub fn parse_crop(text: &str) -> Result<[[Option<i32>; 2]; 3]> {
    let bad = || anyhow::anyhow!("{text:?} is not X0:X1,Y0:Y1,Z0:Z1 (voxel indices, any may be left out)");
    let axes: Vec<&str> = text.split(',').collect();
    if axes.len() != 3 {
        return Err(bad());
    }
    let mut crop = [[None; 2]; 3];
    for (a, range) in axes.iter().enumerate() {
        let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
        for (b, s) in [lo, hi].iter().enumerate() {
            let s = s.trim();
            if !s.is_empty() {
                crop[a][b] = Some(s.parse::<i32>().map_err(|_| bad())?);
            }
        }
        if let [Some(lo), Some(hi)] = crop[a] {
            if lo >= hi {
                bail!("{text:?}: {lo}:{hi} keeps nothing");
            }
        }
    }
    Ok(crop)
}

/// Parses `NX,NY,NZ,D`; the normal must not be zero.
pub fn parse_clip(text: &str) -> Result<[f32; 4]> {
    let bad = || anyhow::anyhow!("{text:?} is not NX,NY,NZ,D (a plane normal and an offset in mm)");
    let v: Vec<f32> = text.split(',').map(|s| s.trim().parse::<f32>().map_err(|_| bad())).collect::<Result<_>>()?;
    let [nx, ny, nz, d] = v.as_slice().try_into().map_err(|_| bad())?;
    if ![nx, ny, nz, d].iter().all(|x| x.is_finite()) || (nx == 0.0 && ny == 0.0 && nz == 0.0) {
        return Err(bad());
    }
    Ok([nx, ny, nz, d])
}

/// Stands in for "no bound" (as `view::FAR`).
const NO_BOUND: f32 = crate::view::FAR;

/// The cuts of one frame in voxel coordinates, as both renderers read them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CutGeometry {
    /// The kept box; `-NO_BOUND` / `NO_BOUND` where no cut bounds it (the
    /// volume's own faces are not cuts: objects there keep their surface).
    pub lo: Vec3,
    pub hi: Vec3,
    /// Oblique planes `w . x <= d` (x in voxel coordinates) and their unit
    /// normals in mm (for lighting the cap).
    pub planes: [(Vec3, f32, Vec3); MAX_CLIPS],
    pub n_planes: usize,
}

impl CutGeometry {
    /// The cuts for a volume of `dims` voxels of `spacing` mm.
    pub fn new(cuts: &Cuts, dims: [usize; 3], spacing: Vec3) -> Self {
        let mut lo = Vec3::splat(-NO_BOUND);
        let mut hi = Vec3::splat(NO_BOUND);
        for a in 0..3 {
            let n = dims[a] as i32;
            if let Some(l) = cuts.crop[a][0].filter(|&l| l > 0) {
                lo[a] = l.min(n) as f32;
            }
            if let Some(h) = cuts.crop[a][1].filter(|&h| h < n) {
                hi[a] = h.max(0) as f32;
            }
        }
        let centre = Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) * 0.5;
        let mut planes = [(Vec3::ZERO, 0.0, Vec3::ZERO); MAX_CLIPS];
        let mut n_planes = 0;
        for &[nx, ny, nz, d] in cuts.clips.iter().flatten() {
            let n = Vec3::new(nx, ny, nz);
            let len = n.length();
            let (unit, d) = (n / len, d / len);
            // n . ((x - c) * s) <= d, that is (n * s) . x <= d + (n * s) . c.
            let w = unit * spacing;
            let offset = d + w.dot(centre);
            let axes: Vec<usize> = (0..3).filter(|&a| unit[a] != 0.0).collect();
            if let [a] = axes.as_slice() {
                // Normal to axis a: a crop bound at x_a <= offset / w_a (or >=).
                let bound = offset / w[*a];
                if w[*a] > 0.0 {
                    hi[*a] = hi[*a].min(bound);
                } else {
                    lo[*a] = lo[*a].max(bound);
                }
                continue;
            }
            planes[n_planes] = (w, offset, unit);
            n_planes += 1;
        }
        Self { lo, hi, planes, n_planes }
    }

    /// Whether the cuts keep point `p` (voxel coordinates; a voxel's
    /// centre is its index plus one half).
    pub fn keeps(&self, p: Vec3) -> bool {
        p.cmpge(self.lo).all()
            && p.cmple(self.hi).all()
            && self.planes[..self.n_planes].iter().all(|(w, d, _)| w.dot(p) <= *d)
    }

    /// Whether anything is cut.
    pub fn is_empty(&self) -> bool {
        self.n_planes == 0 && self.lo.max_element() <= -NO_BOUND && self.hi.min_element() >= NO_BOUND
    }

    /// The same cuts in the coordinates of a grid shifted by `shift`
    /// (smooth mode's cells: voxel coordinates plus one half).
    pub fn shifted(&self, shift: f32) -> Self {
        let mut c = *self;
        for a in 0..3 {
            if c.lo[a] > -NO_BOUND {
                c.lo[a] += shift;
            }
            if c.hi[a] < NO_BOUND {
                c.hi[a] += shift;
            }
        }
        for p in &mut c.planes[..c.n_planes] {
            p.1 += shift * (p.0.x + p.0.y + p.0.z);
        }
        c
    }
}

/// The part of a ray the cuts keep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kept {
    pub t0: f32,
    pub t1: f32,
    /// The unit normal (mm) of the face the ray enters by, if a cut.
    pub normal: Vec3,
}

/// The interval of `o + dir t`, `t >= 0`, inside the kept region (in the
/// grid coordinates the cuts were shifted to); `None` if it is empty.
/// Crossing times are `(k - o) * inv_dir`, as everywhere in the traversal.
pub fn kept_interval(c: &CutGeometry, o: Vec3, dir: Vec3, inv_dir: Vec3, step: [i32; 3]) -> Option<Kept> {
    let mut k = Kept { t0: 0.0, t1: NO_BOUND, normal: Vec3::ZERO };
    for a in 0..3 {
        if step[a] == 0 {
            if o[a] < c.lo[a] || o[a] >= c.hi[a] {
                return None;
            }
            continue;
        }
        let (ta, tb) = ((c.lo[a] - o[a]) * inv_dir[a], (c.hi[a] - o[a]) * inv_dir[a]);
        let (near, far) = if step[a] > 0 { (ta, tb) } else { (tb, ta) };
        if near > k.t0 {
            k.t0 = near;
            k.normal = Vec3::ZERO;
            k.normal[a] = 1.0;
        }
        k.t1 = k.t1.min(far);
    }
    for &(w, d, unit) in &c.planes[..c.n_planes] {
        let (wd, rhs) = (w.dot(dir), d - w.dot(o));
        if wd.abs() < 1e-12 {
            if rhs < 0.0 {
                return None;
            }
            continue;
        }
        let t = rhs / wd;
        if wd > 0.0 {
            k.t1 = k.t1.min(t);
        } else if t > k.t0 {
            k.t0 = t;
            k.normal = unit;
        }
    }
    (k.t0 <= k.t1).then_some(k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crops_parse_with_bounds_left_out() {
        assert_eq!(parse_crop(":,:,54:").unwrap(), [[None, None], [None, None], [Some(54), None]]);
        assert_eq!(parse_crop("1:5,:9,2:3").unwrap(), [[Some(1), Some(5)], [None, Some(9)], [Some(2), Some(3)]]);
        assert!(parse_crop("1:5,2:3").is_err());
        assert!(parse_crop("5:1,:,:").is_err());
        assert!(parse_clip("0,0,0,1").is_err());
        assert_eq!(parse_clip("1,0,0,-2.5").unwrap(), [1.0, 0.0, 0.0, -2.5]);
    }

    #[test]
    fn a_crop_past_the_volume_says_so_and_one_that_keeps_nothing_says_that() {
        let crop = |text: &str| Cuts { crop: parse_crop(text).unwrap(), ..Default::default() };
        let (dims, mm) = ([64, 64, 93], [1.0; 3]);
        let past = crop("-5:,:,:").check(dims, mm).unwrap_err().to_string();
        assert!(past.contains("X -5:64 reaches past 0:64"), "{past}");
        let past = crop(":,:,10:94").check(dims, mm).unwrap_err().to_string();
        assert!(past.contains("Z 10:94 reaches past 0:93"), "{past}");
        let nothing = crop(":,70:,:").check(dims, mm).unwrap_err().to_string();
        assert!(nothing.contains("Y 70:64 leaves nothing of 0:64"), "{nothing}");
        assert!(crop("0:64,1:2,92:").check(dims, mm).is_ok());
    }

    #[test]
    fn a_clip_plane_past_the_volume_keeps_nothing_and_says_so() {
        // A box of 40 x 20 x 10 mm: along (1, 1, 0) its nearest point is at
        // -(20 + 10) = -30 from the centre.
        let (dims, mm) = ([20, 10, 5], [2.0; 3]);
        let clip = |plane: [f32; 4]| {
            let mut c = Cuts::default();
            c.add_clip(plane).unwrap();
            c.check(dims, mm)
        };
        assert!(clip([1.0, 1.0, 0.0, -29.9]).is_ok());
        let e = clip([1.0, 1.0, 0.0, -30.1]).unwrap_err().to_string();
        assert!(e.contains("--clip 1,1,0,-30.1 keeps nothing") && e.contains("-30.0"), "{e}");
        assert!(clip([0.0, 0.0, -1.0, -4.9]).is_ok());
        assert!(clip([0.0, 0.0, -1.0, -5.1]).is_err());
        // Keeping all of it is no mistake.
        assert!(clip([1.0, 0.0, 0.0, 1000.0]).is_ok());
    }

    #[test]
    fn an_axis_clip_becomes_the_matching_crop_bound() {
        let dims = [20, 10, 10];
        let mut cuts = Cuts::default();
        // 2x <= 10 mm: x <= 5 mm from the centre (voxel 10), so voxels below 15.
        cuts.add_clip([2.0, 0.0, 0.0, 10.0]).unwrap();
        let g = CutGeometry::new(&cuts, dims, Vec3::ONE);
        assert_eq!((g.n_planes, g.hi.x), (0, 15.0));
        let crop = CutGeometry::new(
            &Cuts { crop: [[None, Some(15)], [None, None], [None, None]], ..Default::default() },
            dims,
            Vec3::ONE,
        );
        assert_eq!(g, crop);
        // The volume's own faces are no cuts.
        let full = Cuts { crop: [[Some(0), Some(20)], [None, None], [None, None]], ..Default::default() };
        assert!(CutGeometry::new(&full, dims, Vec3::ONE).is_empty());
    }

    #[test]
    fn the_kept_interval_of_an_oblique_plane() {
        let mut cuts = Cuts::default();
        cuts.add_clip([1.0, 1.0, 0.0, 0.0]).unwrap();
        let g = CutGeometry::new(&cuts, [10, 10, 10], Vec3::ONE);
        // From (0, 0, 5) along +x: x + y <= 10 (centre 5, 5) until x = 10.
        let dir = Vec3::X;
        let k = kept_interval(&g, Vec3::new(0.0, 0.0, 5.0), dir, Vec3::new(1.0, 1e30, 1e30), [1, 0, 0]).unwrap();
        assert_eq!(k.t0, 0.0);
        assert!((k.t1 - 10.0).abs() < 1e-5, "{k:?}");
        // Along -x from x = 20: enters at x = 10 through the plane.
        let k = kept_interval(&g, Vec3::new(20.0, 0.0, 5.0), -dir, Vec3::new(-1.0, 1e30, 1e30), [-1, 0, 0]).unwrap();
        assert!((k.t0 - 10.0).abs() < 1e-5 && (k.normal - Vec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-6);
    }
}
