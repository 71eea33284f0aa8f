//! How a volume's arrays get to the GPU: its 3D textures (labels,
//! normals) under the adapter's limit per side, and every upload a slab at
//! a time, each slab's staging freed before the next and, for a scene
//! that gives its arrays up once on the GPU (`render` of a whole-body
//! volume), each slab's memory given back as soon as it is there: on
//! lavapipe the GPU's copies live in host memory too, and a volume held
//! twice would double the peak.
//!
//! A volume longer than the limit along one axis (a whole-body scan of
//! 6000 slices, where the limit is 4096 or 2048) is cut along that axis
//! into equal bricks laid side by side along the shortest other axis:
//! 256 x 256 x 6000 under 4096 becomes one 512 x 256 x 3000 texture. One
//! texture keeps one binding, one pipeline layout and one load per voxel;
//! the shader's `texel()` maps a voxel to its texel as [`Bricks::texel`]
//! does, and only pipelines made for bricks pay for it.

use super::GpuContext;
use std::borrow::Cow;
use std::ops::Range;

/// Where a volume's voxels lie in its texture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Bricks {
    /// The volume's size in voxels.
    pub dims: [usize; 3],
    /// The texture's size in texels.
    pub texture_dims: [usize; 3],
    /// How the volume is folded; `None` when it fits as it is.
    pub fold: Option<Fold>,
}

/// A volume cut along `long` into `count` bricks of `depth` voxels, brick
/// `b` placed at `b * dims[across]` along `across`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fold {
    pub long: usize,
    pub across: usize,
    pub depth: usize,
    pub count: usize,
}

/// One brick: the voxels `lo..hi` of the volume, at `origin` in the texture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Brick {
    pub lo: [usize; 3],
    pub hi: [usize; 3],
    pub origin: [usize; 3],
}

impl Bricks {
    /// The layout of a `dims` volume under `limit` texels a side, or `None`
    /// where it cannot fit: more than one axis over the limit, or bricks
    /// that would make the other axes too long.
    pub fn plan(dims: [usize; 3], limit: usize) -> Option<Self> {
        let over: Vec<usize> = (0..3).filter(|&a| dims[a] > limit).collect();
        match over[..] {
            [] => Some(Self { dims, texture_dims: dims, fold: None }),
            [long] => {
                let count = dims[long].div_ceil(limit);
                let depth = dims[long].div_ceil(count);
                let across = (0..3).filter(|&a| a != long).min_by_key(|&a| (dims[a], a))?;
                if dims[across] * count > limit {
                    return None;
                }
                let mut texture_dims = dims;
                texture_dims[long] = depth;
                texture_dims[across] = dims[across] * count;
                Some(Self { dims, texture_dims, fold: Some(Fold { long, across, depth, count }) })
            }
            _ => None,
        }
    }

    /// The bricks, in order along the long axis (one when not folded).
    pub fn bricks(&self) -> Vec<Brick> {
        let Some(f) = self.fold else {
            return vec![Brick { lo: [0; 3], hi: self.dims, origin: [0; 3] }];
        };
        (0..f.count)
            .map(|b| {
                let (mut lo, mut hi, mut origin) = ([0; 3], self.dims, [0; 3]);
                lo[f.long] = b * f.depth;
                hi[f.long] = ((b + 1) * f.depth).min(self.dims[f.long]);
                origin[f.across] = b * self.dims[f.across];
                Brick { lo, hi, origin }
            })
            .filter(|b| b.lo[f.long] < b.hi[f.long])
            .collect()
    }

    /// The texel of voxel `v` (what the shader's `texel()` computes).
    pub fn texel(&self, v: [usize; 3]) -> [usize; 3] {
        let Some(f) = self.fold else { return v };
        let b = v[f.long] / f.depth;
        let mut t = v;
        t[f.long] -= b * f.depth;
        t[f.across] += b * self.dims[f.across];
        t
    }

    /// The shader's `bricks` uniforms: the long axis as a mask with the
    /// depth in w, and what each brick adds to a texel's coordinates
    /// beyond the long axis' `-depth`.
    pub fn uniforms(&self) -> [[i32; 4]; 2] {
        let Some(f) = self.fold else { return [[0, 0, 0, 1], [0; 4]] };
        let (mut long, mut step) = ([0; 4], [0; 4]);
        long[f.long] = 1;
        long[3] = f.depth as i32;
        step[f.across] = self.dims[f.across] as i32;
        step[f.long] = -(f.depth as i32);
        [long, step]
    }

    /// The texture's size.
    pub fn extent(&self) -> wgpu::Extent3d {
        let [width, height, depth_or_array_layers] = self.texture_dims.map(|n| n as u32);
        wgpu::Extent3d { width, height, depth_or_array_layers }
    }

    pub fn is_folded(&self) -> bool {
        self.fold.is_some()
    }
}

/// Where an upload's bytes come from, a slab at a time: the slabs are
/// ranges of units (a texture's slices, a buffer's bytes).
pub trait Slabs {
    /// The bytes of units `r`.
    fn slab(&self, r: Range<usize>) -> Cow<'_, [u8]>;
    /// Units `r` are on the GPU, and nothing reads them again.
    fn uploaded(&mut self, _r: Range<usize>) {}
}

/// Borrowed bytes, `unit` bytes a unit.
pub struct Borrowed<'a> {
    pub bytes: &'a [u8],
    pub unit: usize,
}

impl Slabs for Borrowed<'_> {
    fn slab(&self, r: Range<usize>) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.bytes[r.start * self.unit..r.end * self.unit])
    }
}

/// An array whose memory goes back to the system slab by slab once on the
/// GPU (it reads as zeros after): the owner drops it after the upload.
pub struct Discarding<'a> {
    pub bytes: &'a mut [u8],
    /// Bytes a unit.
    pub unit: usize,
}

impl Slabs for Discarding<'_> {
    fn slab(&self, r: Range<usize>) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.bytes[r.start * self.unit..r.end * self.unit])
    }

    fn uploaded(&mut self, r: Range<usize>) {
        discard(&mut self.bytes[r.start * self.unit..r.end * self.unit]);
    }
}

/// Gives the whole pages inside `bytes` back to the system; they read as
/// zeros after, as if written so (Linux; elsewhere nothing happens, and the
/// memory goes when its owner drops it).
fn discard(bytes: &mut [u8]) {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: sysconf has no preconditions.
        let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) }.max(1) as usize;
        let start = bytes.as_mut_ptr() as usize;
        let (lo, hi) = (start.next_multiple_of(page), (start + bytes.len()) / page * page);
        if hi > lo {
            // SAFETY: the pages lie inside `bytes`, borrowed mutably, and
            // MADV_DONTNEED on private memory only makes them read as
            // zeros: no other memory is touched.
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_DONTNEED);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = bytes;
}

/// A 3D texture laid out by `bricks`, filled from `slices`: the texels of
/// the volume's slices z0 to z1, x fastest, for each range z0..z1.
pub fn upload_3d(
    ctx: &GpuContext,
    label: &str,
    bricks: &Bricks,
    format: wgpu::TextureFormat,
    texel_bytes: u32,
    slices: &mut dyn Slabs,
) -> wgpu::Texture {
    let [w, h, d] = bricks.texture_dims.map(|n| n as u32);
    let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: d },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D3,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    write_3d(ctx, &texture, bricks, texel_bytes, slices);
    texture
}

/// About the most bytes an upload stages at once: a whole-body volume
/// queued at once would hold a second copy of itself.
const STAGING_BYTES: usize = 8 << 20;

/// Writes a texture laid out by `bricks` brick by brick, a slab of slices
/// at a time (about `STAGING_BYTES`), each slab's staging freed before
/// the next.
pub fn write_3d(ctx: &GpuContext, texture: &wgpu::Texture, bricks: &Bricks, texel_bytes: u32, slices: &mut dyn Slabs) {
    let [nx, ny, _] = bricks.dims;
    // Bricks across x or y each read part of the same slices.
    let read_once = bricks.fold.is_none_or(|f| f.long == 2);
    let slice_bytes = nx * ny * texel_bytes as usize;
    let slices_per_write = (STAGING_BYTES / slice_bytes.max(1)).max(1);
    for brick in bricks.bricks() {
        let (lo, hi) = (brick.lo, brick.hi);
        let mut z = lo[2];
        while z < hi[2] {
            let n = slices_per_write.min(hi[2] - z);
            ctx.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d {
                        x: brick.origin[0] as u32,
                        y: brick.origin[1] as u32,
                        z: (brick.origin[2] + z - lo[2]) as u32,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                &slices.slab(z..z + n),
                // The brick's rows are read out of whole slices.
                wgpu::TexelCopyBufferLayout {
                    offset: ((lo[1] * nx + lo[0]) * texel_bytes as usize) as u64,
                    bytes_per_row: Some(nx as u32 * texel_bytes),
                    rows_per_image: Some(ny as u32),
                },
                wgpu::Extent3d {
                    width: (hi[0] - lo[0]) as u32,
                    height: (hi[1] - lo[1]) as u32,
                    depth_or_array_layers: n as u32,
                },
            );
            flush_staging(ctx);
            if read_once {
                slices.uploaded(z..z + n);
            }
            z += n;
        }
    }
}

/// Writes `bytes` to a buffer from `offset`, padded with zeros to a multiple
/// of four, `STAGING_BYTES` at a time.
pub fn write_buffer(ctx: &GpuContext, buffer: &wgpu::Buffer, offset: u64, bytes: &mut dyn Slabs, len: usize) {
    let whole = len / 4 * 4;
    let mut at = 0;
    while at < whole {
        let end = (at + STAGING_BYTES).min(whole);
        ctx.queue.write_buffer(buffer, offset + at as u64, &bytes.slab(at..end));
        flush_staging(ctx);
        bytes.uploaded(at..end);
        at = end;
    }
    if whole < len {
        let mut tail = [0u8; 4];
        tail[..len - whole].copy_from_slice(&bytes.slab(whole..len));
        ctx.queue.write_buffer(buffer, offset + whole as u64, &tail);
        flush_staging(ctx);
    }
}

/// Submits the writes queued so far and waits for them, which frees their
/// staging copies (in host memory on lavapipe).
pub fn flush_staging(ctx: &GpuContext) {
    ctx.queue.submit(std::iter::empty());
    let _ = ctx.device.poll(wgpu::PollType::wait_indefinitely());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_volume_within_the_limit_is_one_brick() {
        let b = Bricks::plan([300, 200, 100], 300).unwrap();
        assert_eq!(b.texture_dims, [300, 200, 100]);
        assert_eq!(b.bricks(), vec![Brick { lo: [0; 3], hi: [300, 200, 100], origin: [0; 3] }]);
    }

    #[test]
    fn a_long_axis_folds_into_the_shortest_other() {
        let b = Bricks::plan([256, 200, 6000], 4096).unwrap();
        assert_eq!(b.fold, Some(Fold { long: 2, across: 1, depth: 3000, count: 2 }));
        assert_eq!(b.texture_dims, [256, 400, 3000]);
        let b = Bricks::plan([10, 3, 1], 4).unwrap();
        assert_eq!(b.fold, Some(Fold { long: 0, across: 2, depth: 4, count: 3 }));
        assert_eq!(b.texture_dims, [4, 3, 3]);
        // Bricks of 4, 4 and 2.
        let sizes: Vec<usize> = b.bricks().iter().map(|k| k.hi[0] - k.lo[0]).collect();
        assert_eq!(sizes, [4, 4, 2]);
    }

    #[test]
    fn every_voxel_has_its_own_texel_inside_the_texture() {
        for (dims, limit) in [([5, 1, 23], 6), ([17, 3, 1], 5), ([1, 9, 3], 4)] {
            let b = Bricks::plan(dims, limit).unwrap();
            assert!(b.is_folded() && b.texture_dims.iter().all(|&n| n <= limit), "{dims:?}: {b:?}");
            let mut seen = std::collections::HashSet::new();
            for z in 0..dims[2] {
                for y in 0..dims[1] {
                    for x in 0..dims[0] {
                        let t = b.texel([x, y, z]);
                        assert!((0..3).all(|a| t[a] < b.texture_dims[a]), "{dims:?}: {t:?}");
                        assert!(seen.insert(t), "{dims:?}: two voxels on texel {t:?}");
                        // The brick holding it places it there too.
                        let k =
                            b.bricks().into_iter().find(|k| (0..3).all(|a| (k.lo[a]..k.hi[a]).contains(&[x, y, z][a])));
                        let k = k.unwrap();
                        assert_eq!(t, [0, 1, 2].map(|a| k.origin[a] + [x, y, z][a] - k.lo[a]));
                        // As the shader computes it from the uniforms.
                        let [long, step] = b.uniforms();
                        let v = [x as i32, y as i32, z as i32];
                        let along = v[0] * long[0] + v[1] * long[1] + v[2] * long[2];
                        let q = along / long[3];
                        assert_eq!([0, 1, 2].map(|a| (v[a] + step[a] * q) as usize), t);
                    }
                }
            }
        }
    }

    #[test]
    fn discarded_slabs_read_as_zeros_and_the_rest_is_kept() {
        let mut bytes = vec![7u8; 64 << 10];
        let mut slabs = Discarding { bytes: &mut bytes, unit: 1024 };
        assert!(slabs.slab(3..4).iter().all(|&b| b == 7));
        slabs.uploaded(8..40);
        // The whole pages inside bytes 8 Ki..40 Ki are given back; the
        // rest, partial pages included, keeps its bytes.
        let base = bytes.as_ptr() as usize;
        let page = 4096;
        let lo = (base + (8 << 10)).next_multiple_of(page) - base;
        let hi = (base + (40 << 10)) / page * page - base;
        assert!(hi > lo);
        if cfg!(target_os = "linux") {
            assert!(bytes[lo..hi].iter().all(|&b| b == 0));
        }
        assert!(bytes[..lo].iter().chain(&bytes[hi..]).all(|&b| b == 7));
    }

    #[test]
    fn what_cannot_fold_is_refused() {
        assert_eq!(Bricks::plan([9, 9, 2], 8), None, "two axes over the limit");
        assert_eq!(Bricks::plan([65, 1, 1], 8), None, "9 bricks of 1 along a side of 8");
        assert!(Bricks::plan([64, 1, 1], 8).is_some());
    }
}
