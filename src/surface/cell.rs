//! The maths of one trilinear cell of the smooth field: its coefficients,
//! the field along a ray as a cubic, and that cubic's first crossing of
//! zero, bracketed then refined. `shaders/render/field.wgsl` has the same
//! functions, and `trace` calls these.

/// The 8 field values at the corners of a trilinear cell, corner `i` at
/// offset `(i & 1, (i >> 1) & 1, (i >> 2) & 1)`, and the cell maths the
/// smooth traversal needs; `shaders/render/field.wgsl` has the same functions.
#[derive(Clone, Copy, Debug)]
pub struct Cell {
    /// Coefficients of `phi(x, y, z) = k0 + k1 x + k2 y + k3 z + k4 xy +
    /// k5 xz + k6 yz + k7 xyz` on the unit cell.
    k: [f32; 8],
}

impl Cell {
    pub fn new(c: &[f32; 8]) -> Self {
        let k = [
            c[0],
            c[1] - c[0],
            c[2] - c[0],
            c[4] - c[0],
            c[3] - c[1] - c[2] + c[0],
            c[5] - c[1] - c[4] + c[0],
            c[6] - c[2] - c[4] + c[0],
            c[7] - c[3] - c[5] - c[6] + c[1] + c[2] + c[4] - c[0],
        ];
        Self { k }
    }

    /// The field along the ray `p + d * s` as cubic coefficients
    /// `[a3, a2, a1, a0]` in `s`.
    pub fn cubic(&self, p: [f32; 3], d: [f32; 3]) -> [f32; 4] {
        let k = &self.k;
        let [x, y, z] = p;
        let [dx, dy, dz] = d;
        let a0 = k[0] + k[1] * x + k[2] * y + k[3] * z + k[4] * x * y + k[5] * x * z + k[6] * y * z + k[7] * x * y * z;
        let a1 = k[1] * dx
            + k[2] * dy
            + k[3] * dz
            + k[4] * (x * dy + y * dx)
            + k[5] * (x * dz + z * dx)
            + k[6] * (y * dz + z * dy)
            + k[7] * (x * y * dz + x * z * dy + y * z * dx);
        let a2 = k[4] * dx * dy + k[5] * dx * dz + k[6] * dy * dz + k[7] * (x * dy * dz + y * dx * dz + z * dx * dy);
        let a3 = k[7] * dx * dy * dz;
        [a3, a2, a1, a0]
    }

    /// Gradient of the field at `p` (cell units).
    pub fn gradient(&self, p: [f32; 3]) -> [f32; 3] {
        let k = &self.k;
        let [x, y, z] = p;
        [
            k[1] + k[4] * y + k[5] * z + k[7] * y * z,
            k[2] + k[4] * x + k[6] * z + k[7] * x * z,
            k[3] + k[5] * x + k[6] * y + k[7] * x * y,
        ]
    }
}

#[inline]
fn eval_cubic(c: &[f32; 4], s: f32) -> f32 {
    ((c[0] * s + c[1]) * s + c[2]) * s + c[3]
}

/// The first `s` in `[0, len]` where the cubic `c` turns from negative to
/// non-negative, if any: [`crossing_bracket`], then [`refine`].
pub fn first_crossing(c: &[f32; 4], len: f32) -> Option<f32> {
    crossing_bracket(c, len).map(|b| refine(c, &b))
}

/// A bracket `[sa, fa, sb, fb]` of the first `s` in `[0, len]` where the
/// cubic `c` (`[a3, a2, a1, a0]`) turns from negative to non-negative: split
/// at the cubic's turning points so that each piece is monotonic, and take
/// the first piece whose end is not negative.
pub fn crossing_bracket(c: &[f32; 4], len: f32) -> Option<[f32; 4]> {
    if c[3] >= 0.0 {
        return Some([0.0, c[3], 0.0, c[3]]);
    }
    let (mut sa, mut fa) = (0.0f32, c[3]);
    for sb in piece_ends(c, len) {
        let fb = eval_cubic(c, sb);
        if fb >= 0.0 {
            return Some([sa, fa, sb, fb]);
        }
        (sa, fa) = (sb, fb);
    }
    None
}

/// As [`crossing_bracket`], for a ray already inside at `s = 0` (it
/// entered there or before): the first entry after it has left, which a
/// monotonic piece ending negative shows.
pub fn reentry_bracket(c: &[f32; 4], len: f32) -> Option<[f32; 4]> {
    let (mut sa, mut fa, mut left) = (0.0f32, c[3], false);
    for sb in piece_ends(c, len) {
        let fb = eval_cubic(c, sb);
        if left && fb >= 0.0 {
            return Some([sa, fa, sb, fb]);
        }
        left |= fb < 0.0;
        (sa, fa) = (sb, fb);
    }
    None
}

/// The ends of the cubic's monotonic pieces on `[0, len]`: its turning
/// points there (else `len`), in order, then `len`.
#[inline]
fn piece_ends(c: &[f32; 4], len: f32) -> [f32; 3] {
    // Turning points: roots of 3 a3 s^2 + 2 a2 s + a1.
    let (qa, qb, qc) = (3.0 * c[0], 2.0 * c[1], c[2]);
    let (mut r0, mut r1) = (len, len);
    if qa.abs() > 1e-12 {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc > 0.0 {
            let sq = disc.sqrt();
            let (u, w) = ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa));
            (r0, r1) = (u.min(w), u.max(w));
        }
    } else if qb.abs() > 1e-12 {
        r0 = -qc / qb;
    }
    let split = |r: f32| if r > 0.0 && r < len { r } else { len };
    let (b0, b1) = (split(r0), split(r1));
    [b0.min(b1), b0.max(b1), len]
}

/// The value of the cubic `c` at `s`.
#[inline]
pub fn cubic_at(c: &[f32; 4], s: f32) -> f32 {
    eval_cubic(c, s)
}

/// The crossing inside a bracket of [`crossing_bracket`].
pub fn refine(c: &[f32; 4], b: &[f32; 4]) -> f32 {
    if b[1] >= 0.0 {
        return b[0];
    }
    false_position(c, b[0], b[1], b[2], b[3])
}

/// Refines a bracket `fa < 0 <= fb` of a monotonic piece by false
/// position with the Illinois rule (an end kept twice has its value
/// halved), which converges fast on curved pieces too.
fn false_position(c: &[f32; 4], mut sa: f32, mut fa: f32, mut sb: f32, mut fb: f32) -> f32 {
    let mut side = 0i32;
    for _ in 0..5 {
        let sm = sa - fa * (sb - sa) / (fb - fa);
        let fm = eval_cubic(c, sm);
        if fm >= 0.0 {
            (sb, fb) = (sm, fm);
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            (sa, fa) = (sm, fm);
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    (sa - fa * (sb - sa) / (fb - fa)).clamp(sa, sb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_of_a_linear_field_is_exact() {
        // phi = x - 0.3 along x from 0: crossing at 0.3.
        let c: [f32; 8] = std::array::from_fn(|i| (i & 1) as f32 - 0.3);
        let cell = Cell::new(&c);
        let cubic = cell.cubic([0.0, 0.5, 0.5], [1.0, 0.0, 0.0]);
        let s = first_crossing(&cubic, 1.0).unwrap();
        assert!((s - 0.3).abs() < 1e-5, "{s}");
        assert_eq!(cell.gradient([0.3, 0.5, 0.5]), [1.0, 0.0, 0.0]);
    }

    #[test]
    fn a_bump_inside_the_segment_is_found() {
        // Only the edge x = y = 1 is inside; a ray from (0, 0.9) to
        // (0.9, 0) is outside at both ends and inside in the middle.
        let mut c = [-0.2f32; 8];
        c[3] = 1.0;
        c[7] = 1.0;
        let cell = Cell::new(&c);
        let cubic = cell.cubic([0.0, 0.9, 0.5], [0.9, -0.9, 0.0]);
        assert!(eval_cubic(&cubic, 0.0) < 0.0 && eval_cubic(&cubic, 1.0) < 0.0);
        let s = first_crossing(&cubic, 1.0).unwrap();
        let v = eval_cubic(&cubic, s);
        assert!(v.abs() < 1e-4 && s > 0.0 && s < 0.5, "{s} {v}");
        // Farther from the edge it stays outside.
        let cubic = cell.cubic([0.0, 0.5, 0.5], [0.5, -0.5, 0.0]);
        assert_eq!(first_crossing(&cubic, 1.0), None);
    }
}
