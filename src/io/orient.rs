//! Voxel orientation shared by every reader whose header carries a
//! voxel-to-world transform (NIfTI-1/2, NRRD, MetaImage, MGH): the rule that
//! picks, for each file axis, the LPS+ axis it is closest to (nibabel's
//! `io_orientation`, greedy by magnitude), and the reordering of the samples
//! into LPS+ voxel order, x fastest.

use super::Raw;
use crate::volume::{check_spacing, Dims, Samples};
use anyhow::{bail, Result};
use rayon::prelude::*;

/// How voxel axis `i` of the file maps to the LPS+ output: output axis
/// `axis[i]`, reversed when `flip[i]`, and its length in mm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation {
    pub axis: [usize; 3],
    pub flip: [bool; 3],
    pub spacing: [f32; 3],
}

/// A 3x4 voxel-to-world matrix in LPS+ terms (x left, y posterior), from
/// one in RAS+ terms, or back: the x and y rows change sign.
pub fn ras_to_lps(m: &[[f64; 4]; 3]) -> [[f64; 4]; 3] {
    [m[0].map(|v| -v), m[1].map(|v| -v), m[2]]
}

/// Finds the permutation and flips that bring the file's axes closest to
/// LPS+; `affine` maps voxel (i, j, k) to RAS+ world (mm), rows of a 3x4
/// matrix.
pub fn orientation(affine: &[[f64; 4]; 3]) -> Result<Orientation> {
    let col = |i: usize| [affine[0][i], affine[1][i], affine[2][i]];
    let mut spacing = [0f32; 3];
    let mut unit = [[0f64; 3]; 3];
    for i in 0..3 {
        let c = col(i);
        let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        if !(n.is_finite() && n > 0.0) {
            bail!("voxel axis {i} has zero length in the voxel-to-world transform");
        }
        spacing[i] = n as f32;
        unit[i] = c.map(|v| v / n);
    }
    check_spacing(spacing)?;
    let mut axis = [usize::MAX; 3];
    let mut flip = [false; 3];
    let mut used_world = [false; 3];
    for _ in 0..3 {
        let mut best = (0usize, 0usize, -1.0f64);
        for (i, u) in unit.iter().enumerate() {
            if axis[i] != usize::MAX {
                continue;
            }
            for (j, &uj) in u.iter().enumerate() {
                if !used_world[j] && uj.abs() > best.2 {
                    best = (i, j, uj.abs());
                }
            }
        }
        let (i, j, _) = best;
        axis[i] = j;
        used_world[j] = true;
        // RAS+ world to LPS+: x and y change sign.
        let lps_sign = if j < 2 { -unit[i][j] } else { unit[i][j] };
        flip[i] = lps_sign < 0.0;
    }
    Ok(Orientation { axis, flip, spacing })
}

/// A volume turned into LPS+ order by [`reorient`].
pub struct Reoriented {
    pub dims: Dims,
    pub spacing: [f32; 3],
    pub samples: Samples,
    /// Where its first voxel's centre lies, LPS+ mm, by the transform's
    /// translation: the volume's place in the patient, for the readers
    /// whose files place it (`VolumeMeta::origin`).
    pub first_voxel: [f64; 3],
}

/// Reorders `samples` (file order, `sides` voxels per axis, first axis
/// fastest) into LPS+ order by the transform `affine_ras` (voxel to RAS+
/// mm).
pub fn reorient(samples: Samples, sides: [usize; 3], affine_ras: &[[f64; 4]; 3]) -> Result<Reoriented> {
    if affine_ras.iter().flatten().any(|v| !v.is_finite()) {
        bail!("the voxel-to-world transform is not finite");
    }
    let o = orientation(affine_ras)?;
    let mut out = [0usize; 3];
    let mut spacing = [0f32; 3];
    for i in 0..3 {
        out[o.axis[i]] = sides[i];
        spacing[o.axis[i]] = o.spacing[i];
    }
    let dims = Dims::new(out[0], out[1], out[2]);
    debug_assert_eq!(dims.len(), samples.len());
    let samples = if o.axis == [0, 1, 2] {
        // Flips alone (RAS+ files turned to LPS+, most of them): in place.
        let mut samples = samples;
        samples.flip(dims, o.flip);
        samples
    } else {
        samples.gather(dims, reorder(sides, &o))
    };
    // The first voxel's index in the file: the last along each flipped axis.
    let at: [f64; 3] = std::array::from_fn(|i| if o.flip[i] { sides[i] as f64 - 1.0 } else { 0.0 });
    let ras: [f64; 3] =
        std::array::from_fn(|r| (0..3).map(|i| affine_ras[r][i] * at[i]).sum::<f64>() + affine_ras[r][3]);
    Ok(Reoriented { dims, spacing, samples, first_voxel: [-ras[0], -ras[1], ras[2]] })
}

/// Maps each output voxel (LPS+ order) to the index of its input voxel.
fn reorder(in_dims: [usize; 3], o: &Orientation) -> impl Fn(usize, usize, usize) -> usize + Sync {
    // Input stride along each output axis, and the input offset of output 0.
    let in_stride = [1, in_dims[0], in_dims[0] * in_dims[1]];
    let mut stride = [0isize; 3];
    let mut base = 0isize;
    for i in 0..3 {
        let s = in_stride[i] as isize;
        if o.flip[i] {
            stride[o.axis[i]] = -s;
            base += (in_dims[i] as isize - 1) * s;
        } else {
            stride[o.axis[i]] = s;
        }
    }
    move |x, y, z| (base + x as isize * stride[0] + y as isize * stride[1] + z as isize * stride[2]) as usize
}

/// Element types of raw voxel data, as the readers name them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Element {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F32,
    F64,
}

impl Element {
    pub fn bytes(self) -> u64 {
        match self {
            Element::U8 | Element::I8 => 1,
            Element::U16 | Element::I16 => 2,
            Element::U32 | Element::I32 | Element::F32 => 4,
            Element::U64 | Element::I64 | Element::F64 => 8,
        }
    }
}

/// Decodes raw voxel data into samples: in place where the samples are
/// kept as they are (swapped to the machine's byte order first), else
/// converted. int8 widens to int16, uint32 and the 64-bit integers narrow
/// to int32 (values outside its range are refused), float64 narrows to
/// float32.
pub fn decode(raw: Raw, ty: Element, big_endian: bool) -> Result<Samples> {
    let swap = big_endian != cfg!(target_endian = "big");
    fn swapped<T: Copy + Send + Sync>(mut v: Vec<T>, swap: bool, f: impl Fn(T) -> T + Sync + Send) -> Vec<T> {
        if swap {
            v.par_iter_mut().for_each(|x| *x = f(*x));
        }
        v
    }
    fn narrow<T: Copy + TryInto<i32> + std::fmt::Display>(v: impl Iterator<Item = T>, name: &str) -> Result<Samples> {
        let mut out = Vec::with_capacity(v.size_hint().0);
        for x in v {
            match x.try_into() {
                Ok(y) => out.push(y),
                Err(_) => bail!("{name} value {x} is outside the supported range of int32"),
            }
        }
        Ok(Samples::I32(out))
    }
    Ok(match (ty, raw) {
        (Element::U8, Raw::B1(v)) => Samples::U8(v), // as read: no copy
        (Element::I8, Raw::B1(v)) => Samples::I16(v.par_iter().map(|&b| b as i8 as i16).collect()),
        (Element::U16, Raw::B2(v)) => Samples::U16(swapped(v, swap, u16::swap_bytes)),
        (Element::I16, Raw::B2(v)) => Samples::I16(bytemuck::cast_vec(swapped(v, swap, u16::swap_bytes))),
        (Element::I32, Raw::B4(v)) => Samples::I32(bytemuck::cast_vec(swapped(v, swap, u32::swap_bytes))),
        (Element::F32, Raw::B4(v)) => Samples::F32(bytemuck::cast_vec(swapped(v, swap, u32::swap_bytes))),
        (Element::U32, Raw::B4(v)) => narrow(swapped(v, swap, u32::swap_bytes).into_iter(), "uint32")?,
        (Element::I64, Raw::B8(v)) => narrow(swapped(v, swap, u64::swap_bytes).into_iter().map(|x| x as i64), "int64")?,
        (Element::U64, Raw::B8(v)) => narrow(swapped(v, swap, u64::swap_bytes).into_iter(), "uint64")?,
        (Element::F64, Raw::B8(v)) => {
            Samples::F32(swapped(v, swap, u64::swap_bytes).par_iter().map(|&x| f64::from_bits(x) as f32).collect())
        }
        (ty, raw) => bail!("{ty:?} voxel data read as {} bytes an element", raw.unit()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flip_in_place_equals_the_gathered_flip() {
        for sides in [[5, 4, 3], [2, 3, 4], [1, 1, 2]] {
            let dims = Dims::new(sides[0], sides[1], sides[2]);
            let values: Vec<u16> = (0..dims.len() as u16).collect();
            for bits in 0..8 {
                let flip = [bits & 1 != 0, bits & 2 != 0, bits & 4 != 0];
                let o = Orientation { axis: [0, 1, 2], flip, spacing: [1.0; 3] };
                let gathered = Samples::U16(values.clone()).gather(dims, reorder(sides, &o));
                let mut flipped = Samples::U16(values.clone());
                flipped.flip(dims, flip);
                assert_eq!(flipped, gathered, "{sides:?} flipped along {flip:?}");
            }
        }
    }
}
