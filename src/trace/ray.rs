//! The ray's geometry in the grid: crossing times, slabs, where a plane
//! crossing lands the plain traversal, and the exits of empty cubes of
//! blocks (the shader's `ray.wgsl`).

use crate::view::ViewGeometry;

/// A ray from `o` (in the grid's coordinates) along the view's direction.
pub(super) struct Ray<'g> {
    pub(super) o: [f32; 3],
    pub(super) g: &'g ViewGeometry,
}

impl Ray<'_> {
    /// Time at which the ray crosses plane `k` of axis `a`.
    #[inline]
    pub(super) fn cross(&self, a: usize, k: i32) -> f32 {
        (k as f32 - self.o[a]) * self.g.inv_dir[a]
    }

    /// Next crossing time of axis `a` from voxel coordinate `v`.
    #[inline]
    pub(super) fn next_cross(&self, a: usize, v: i32) -> f32 {
        if self.g.step[a] == 0 {
            crate::view::FAR
        } else {
            self.cross(a, v + (self.g.step[a] > 0) as i32)
        }
    }

    /// Entry and exit of the box `[lo, hi)` and the axis of the entry.
    pub(super) fn slab(&self, lo: [i32; 3], hi: [i32; 3]) -> Option<(f32, f32, usize)> {
        self.slab_between(lo.map(|k| k as f32), hi.map(|k| k as f32))
    }

    /// [`Ray::slab`] of a box whose faces need not be planes of the grid.
    pub(super) fn slab_between(&self, lo: [f32; 3], hi: [f32; 3]) -> Option<(f32, f32, usize)> {
        let (mut t0, mut t1, mut axis) = (0.0f32, crate::view::FAR, 0usize);
        for a in 0..3 {
            if self.g.step[a] == 0 {
                if self.o[a] < lo[a] || self.o[a] >= hi[a] {
                    return None;
                }
                continue;
            }
            let crossing = |k: f32| (k - self.o[a]) * self.g.inv_dir[a];
            let (ta, tb) = (crossing(lo[a]), crossing(hi[a]));
            let (near, far) = if ta < tb { (ta, tb) } else { (tb, ta) };
            if near > t0 {
                t0 = near;
                axis = a;
            }
            t1 = t1.min(far);
        }
        (t0 <= t1).then_some((t0, t1, axis))
    }

    /// Moves `v` to the voxel the plain traversal is in right after the
    /// crossing of plane `k` of axis `a` at time `te`: a guess from the ray
    /// position, corrected by one step either way against the exact
    /// crossing times (the guess is off by at most one voxel, and only
    /// within rounding of a plane).
    pub(super) fn advance(&self, v: &mut [i32; 3], te: f32, a: usize, k: i32) {
        let step = self.g.step;
        for b in 0..3 {
            if b == a || step[b] == 0 {
                continue;
            }
            // Crossings of axis b come first when earlier, or at the same
            // time on a lower axis.
            let before = |t: f32| t < te || (t == te && b < a);
            let up = step[b] > 0;
            let guess = (self.o[b] + self.g.dir[b] * te).floor() as i32;
            let mut g = if up { guess.max(v[b]) } else { guess.min(v[b]) };
            if before(self.cross(b, g + up as i32)) {
                g += step[b];
            }
            if g != v[b] && !before(self.cross(b, g + !up as i32)) {
                g -= step[b];
            }
            v[b] = g;
        }
        // a = 3: a point on no plane of the grid (a cut face), past every
        // plane crossed at te.
        if a < 3 {
            v[a] = if step[a] > 0 { k } else { k - 1 };
        }
    }

    /// When the plain traversal enters voxel or cell `v` from another: its
    /// last crossing of one of `v`'s entry planes.
    pub(super) fn entry_time(&self, v: &[i32; 3]) -> f32 {
        (0..3)
            .filter(|&a| self.g.step[a] != 0)
            .map(|a| self.cross(a, v[a] + (self.g.step[a] < 0) as i32))
            .fold(-crate::view::FAR, f32::max)
    }

    /// The exit crossing (time, axis, plane) of the cube of blocks of
    /// `2^shift` voxels that starts at the block holding `v` and extends
    /// `radius` more blocks ahead of the ray on each axis (the ray can only
    /// leave it through a face ahead).
    #[inline]
    pub(super) fn cube_exit(&self, v: &[i32; 3], shift: u32, radius: i32) -> (f32, usize, i32) {
        let mut best = (crate::view::FAR, 0usize, 0i32);
        for a in 0..3 {
            if self.g.step[a] == 0 {
                continue;
            }
            let block = v[a] >> shift;
            let k = if self.g.step[a] > 0 { (block + radius + 1) << shift } else { (block - radius) << shift };
            let t = self.cross(a, k);
            if t < best.0 {
                best = (t, a, k);
            }
        }
        best
    }
}
