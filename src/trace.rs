//! The per-pixel algorithm on the CPU, step for step what `shaders/render.wgsl`
//! does: box intersection, exact voxel traversal (Amanatides and Woo) to the
//! first visible object, optionally skipping empty blocks, then Phong with a
//! headlight and depth shading.
//!
//! Skipping is exact: the traversal processes plane crossings in the order
//! (t, axis), and a jump over an empty block lands in precisely the voxel the
//! plain traversal would reach at the block's exit crossing, because both use
//! the same crossing times `(k - o) * inv_dir`.

use crate::normals::decode_octahedral;
use crate::occupancy::{Occupancy, BLOCK_SHIFT};
use crate::view::{Shading, ViewGeometry, AMBIENT_LIGHT, DEPTH_MIN};
use glam::Vec3;

/// What a ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub label: u16,
    pub voxel: [i32; 3],
    /// Distance (mm) from the viewing plane to where the ray enters the voxel.
    pub t: f32,
}

/// The per-volume data the traversal reads.
pub struct TraceData<'a> {
    pub labels: &'a [u16],
    pub normals: &'a [[i8; 2]],
    pub occupancy: &'a Occupancy,
    /// Packed object words (bit 24 = visible), as in the GPU buffer.
    pub objects: &'a [u32],
}

impl TraceData<'_> {
    #[inline]
    fn visible(&self, label: u16) -> bool {
        self.objects.get(label as usize).is_some_and(|w| w & (1 << 24) != 0)
    }
}

struct Ray<'g> {
    o: [f32; 3],
    g: &'g ViewGeometry,
}

impl Ray<'_> {
    /// Time at which the ray crosses plane `k` of axis `a`.
    #[inline]
    fn cross(&self, a: usize, k: i32) -> f32 {
        (k as f32 - self.o[a]) * self.g.inv_dir[a]
    }

    /// Next crossing time of axis `a` from voxel coordinate `v`.
    #[inline]
    fn next_cross(&self, a: usize, v: i32) -> f32 {
        if self.g.step[a] == 0 {
            crate::view::FAR
        } else {
            self.cross(a, v + (self.g.step[a] > 0) as i32)
        }
    }

    /// Entry and exit of the box `[lo, hi)` and the axis of the entry.
    fn slab(&self, lo: [i32; 3], hi: [i32; 3]) -> Option<(f32, f32, usize)> {
        let (mut t0, mut t1, mut axis) = (0.0f32, crate::view::FAR, 0usize);
        for a in 0..3 {
            if self.g.step[a] == 0 {
                if self.o[a] < lo[a] as f32 || self.o[a] >= hi[a] as f32 {
                    return None;
                }
                continue;
            }
            let (ta, tb) = (self.cross(a, lo[a]), self.cross(a, hi[a]));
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
    fn advance(&self, v: &mut [i32; 3], te: f32, a: usize, k: i32) {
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
        v[a] = if step[a] > 0 { k } else { k - 1 };
    }

    /// The exit crossing (time, axis, plane) of the cube of blocks of
    /// `2^shift` voxels that starts at the block holding `v` and extends
    /// `radius` more blocks ahead of the ray on each axis (the ray can only
    /// leave it through a face ahead).
    #[inline]
    fn cube_exit(&self, v: &[i32; 3], shift: u32, radius: i32) -> (f32, usize, i32) {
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

/// Traces one ray from `origin` (voxel coordinates). With `skip`, empty
/// blocks and space outside the visible objects' box are jumped over.
pub fn trace(g: &ViewGeometry, origin: Vec3, data: &TraceData, skip: bool) -> Option<Hit> {
    let ray = Ray { o: origin.to_array(), g };
    let n = g.dims;
    let (t0, _, entry_axis) = ray.slab([0; 3], n)?;
    let mut v = [0i32; 3];
    for a in 0..3 {
        v[a] = ((ray.o[a] + g.dir[a] * t0).floor() as i32).clamp(0, n[a] - 1);
    }
    if t0 > 0.0 {
        v[entry_axis] = if g.step[entry_axis] > 0 { 0 } else { n[entry_axis] - 1 };
    }
    let mut t = t0;
    let mut t_end = crate::view::FAR;
    if skip {
        let (lo, hi) = data.occupancy.visible_box?;
        let (tb0, tb1, axis) = ray.slab(lo, hi)?;
        t_end = tb1;
        if tb0 > t {
            let k = if g.step[axis] > 0 { lo[axis] } else { hi[axis] };
            ray.advance(&mut v, tb0, axis, k);
            t = tb0;
        }
    }
    let mut tmax = [0.0f32; 3];
    for a in 0..3 {
        tmax[a] = ray.next_cross(a, v[a]);
    }
    // The last block found to hold a visible object: no need to look again
    // while the ray stays in it.
    let mut occupied = [-1i32; 3];
    let octant = crate::occupancy::octant(g.step);
    let max_steps = (n[0] + n[1] + n[2]) as usize + 8;
    for _ in 0..max_steps {
        if (0..3).any(|a| v[a] < 0 || v[a] >= n[a]) || t > t_end {
            return None;
        }
        if skip {
            let block = v.map(|c| c >> BLOCK_SHIFT);
            if block != occupied {
                let d = data.occupancy.forward_at(octant, block);
                if d == 0 {
                    occupied = block;
                } else {
                    let (te, a, k) = ray.cube_exit(&v, BLOCK_SHIFT, d as i32 - 1);
                    ray.advance(&mut v, te, a, k);
                    t = te;
                    for b in 0..3 {
                        tmax[b] = ray.next_cross(b, v[b]);
                    }
                    continue;
                }
            }
        }
        let i = v[0] as usize + n[0] as usize * (v[1] as usize + n[1] as usize * v[2] as usize);
        let label = data.labels[i];
        if label != 0 && data.visible(label) {
            return Some(Hit { label, voxel: v, t });
        }
        let a = if tmax[0] <= tmax[1] && tmax[0] <= tmax[2] {
            0
        } else if tmax[1] <= tmax[2] {
            1
        } else {
            2
        };
        v[a] += g.step[a];
        t = tmax[a];
        tmax[a] = ray.next_cross(a, v[a]);
    }
    None
}

/// Phong with a headlight and depth shading; returns RGB in 0..=255.
///
/// Lighting is two-sided: the hit voxel is seen from the viewer's side, so a
/// normal facing away (possible only on structures one voxel thin, whose
/// both sides are "out") is turned towards the viewer.
pub fn shade(g: &ViewGeometry, hit: &Hit, data: &TraceData, shading: &Shading) -> [u8; 3] {
    let v = hit.voxel;
    let n = g.dims;
    let i = v[0] as usize + n[0] as usize * (v[1] as usize + n[1] as usize * v[2] as usize);
    let normal = decode_octahedral(data.normals[i]);
    let word = data.objects[hit.label as usize];
    let color = Vec3::new((word & 255) as f32, ((word >> 8) & 255) as f32, ((word >> 16) & 255) as f32) / 255.0;
    let light = phong(normal.dot(g.to_viewer).abs(), hit.t * g.depth_scale, shading);
    let c = (color * light).clamp(Vec3::ZERO, Vec3::ONE) * 255.0;
    [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8]
}

/// `ka La + D (kd cos + ks cos(2 theta)^ns)` for `cos = cos(theta)` and depth
/// fraction `depth` (0 at the viewing plane, 1 a diagonal away).
#[inline]
pub fn phong(cos: f32, depth: f32, s: &Shading) -> f32 {
    let d = if s.depth { DEPTH_MIN + (1.0 - DEPTH_MIN) * (1.0 - depth) } else { 1.0 };
    let diffuse = cos.max(0.0);
    let cos2 = 2.0 * cos * cos - 1.0;
    let specular = if cos2 > 0.0 { cos2.powf(s.ns) } else { 0.0 };
    s.ka * AMBIENT_LIGHT + d * (s.kd * diffuse + s.ks * specular)
}
