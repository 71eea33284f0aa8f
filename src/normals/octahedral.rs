//! The normals' storage: a unit vector in two signed bytes, octahedrally,
//! as the GPU's `rg8snorm` normal texture and the smooth normals' pages
//! hold it; the encoding picks the rounding that decodes closest, and the
//! decoding is bit for bit the shader's.

use glam::Vec3;

/// Encodes a unit vector octahedrally into two snorm bytes, choosing the
/// rounding of each component that decodes closest to `n`.
pub fn encode_octahedral(n: Vec3) -> [i8; 2] {
    let n = n / (n.x.abs() + n.y.abs() + n.z.abs());
    let (mut x, mut y) = (n.x, n.y);
    if n.z < 0.0 {
        let (ox, oy) = (x, y);
        x = (1.0 - oy.abs()) * sign(ox);
        y = (1.0 - ox.abs()) * sign(oy);
    }
    let target = decode_octahedral_f(x, y);
    let (fx, fy) = (floor_within_127(x * 127.0), floor_within_127(y * 127.0));
    let mut best = ([0i8; 2], -2.0f32);
    for cx in [fx, fx + 1.0] {
        for cy in [fy, fy + 1.0] {
            let c = [cx.clamp(-127.0, 127.0) as i8, cy.clamp(-127.0, 127.0) as i8];
            let d = decode_octahedral(c).dot(target);
            if d > best.1 {
                best = (c, d);
            }
        }
    }
    best.0
}

/// `v.floor()` for `v` within ±127 (and NaN to 0, which encodes the same:
/// every candidate's closeness is then NaN), without a call to `floorf`,
/// which the x86-64 baseline makes: truncation is exact there.
#[inline]
fn floor_within_127(v: f32) -> f32 {
    let t = v as i32 as f32;
    t - (t > v) as u32 as f32
}

/// 1 or -1, as the shader's `sgn` (zero counts as positive).
#[inline]
pub fn sign(v: f32) -> f32 {
    if v >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

fn decode_octahedral_f(x: f32, y: f32) -> Vec3 {
    let z = 1.0 - x.abs() - y.abs();
    let (mut x, mut y) = (x, y);
    if z < 0.0 {
        let (ox, oy) = (x, y);
        x = (1.0 - oy.abs()) * sign(ox);
        y = (1.0 - ox.abs()) * sign(oy);
    }
    Vec3::new(x, y, z).normalize()
}

/// Decodes two snorm bytes exactly as the shader does (`rg8snorm` gives
/// `max(c / 127, -1)`).
#[inline]
pub fn decode_octahedral(c: [i8; 2]) -> Vec3 {
    decode_octahedral_f(snorm(c[0]), snorm(c[1]))
}

/// `max(c / 127, -1)` for every byte `c`, at `c + 128`: looked up rather
/// than divided, as encoding a smooth field's band decodes 4 codes a voxel
/// and the CPU reference one a hit. (Const evaluation divides as IEEE 754
/// does at run time: the same bits.)
const SNORM: [f32; 256] = {
    let mut table = [0.0; 256];
    let mut i = 0;
    while i < 256 {
        let v = (i as i32 - 128) as f32 / 127.0;
        table[i] = if v < -1.0 { -1.0 } else { v };
        i += 1;
    }
    table
};

#[inline]
fn snorm(c: i8) -> f32 {
    SNORM[(c as u8 ^ 0x80) as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_encoding_is_the_closest_rounding_computed_plainly() {
        // Plainly: `floor`, and the snorm decoding divided out.
        let decode = |c: [i8; 2]| decode_octahedral_f((c[0] as f32 / 127.0).max(-1.0), (c[1] as f32 / 127.0).max(-1.0));
        let encode = |n: Vec3| {
            let n = n / (n.x.abs() + n.y.abs() + n.z.abs());
            let (mut x, mut y) = (n.x, n.y);
            if n.z < 0.0 {
                (x, y) = ((1.0 - n.y.abs()) * sign(n.x), (1.0 - n.x.abs()) * sign(n.y));
            }
            let target = decode_octahedral_f(x, y);
            let mut best = ([0i8; 2], -2.0f32);
            for cx in [(x * 127.0).floor(), (x * 127.0).floor() + 1.0] {
                for cy in [(y * 127.0).floor(), (y * 127.0).floor() + 1.0] {
                    let c = [cx.clamp(-127.0, 127.0) as i8, cy.clamp(-127.0, 127.0) as i8];
                    let d = decode(c).dot(target);
                    if d > best.1 {
                        best = (c, d);
                    }
                }
            }
            best.0
        };
        for c in i8::MIN..=i8::MAX {
            assert_eq!(
                decode_octahedral([c, -c / 2]).to_array().map(f32::to_bits),
                decode([c, -c / 2]).to_array().map(f32::to_bits),
                "code {c}"
            );
        }
        // Directions over the whole sphere, and on the octahedron's folds
        // and poles, where components are 0, ±1 or whole multiples of 1/127.
        let mut directions = vec![Vec3::ZERO];
        for i in 0..20_000u32 {
            let t = (i as f32 + 0.5) / 20_000.0;
            let (z, phi) = (1.0 - 2.0 * t, i as f32 * 2.399_963);
            let r = (1.0 - z * z).max(0.0).sqrt();
            directions.push(Vec3::new(r * phi.cos(), r * phi.sin(), z));
        }
        for a in [-1.0f32, -0.5, -1.0 / 127.0, -0.0, 0.0, 3.0 / 127.0, 1.0] {
            for b in [-1.0f32, -1e-3, 0.0, 1e-3, 1.0] {
                directions.extend([
                    Vec3::new(a, b, 0.0),
                    Vec3::new(a, 0.0, b),
                    Vec3::new(0.0, a, b),
                    Vec3::new(a, b, -0.5),
                ]);
            }
        }
        for n in directions {
            assert_eq!(encode_octahedral(n), encode(n), "{n}");
        }
    }
}
