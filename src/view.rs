//! The view: render parameters (one struct for the shader, the CPU reference,
//! the command line and the viewer) and the camera maths that turns them into
//! per-frame ray geometry in voxel space.
//!
//! Orientation (for an LPS+ volume, image rows going down): tilt 0, spin 0
//! looks along +z from below with the face up; tilt 90 is a front view with
//! the head up; tilt 90, spin 90 a side view with the face on the left.

use glam::{Mat3, Vec3};

/// Phong and depth-shading constants (defaults from SPEC.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    pub ka: f32,
    pub kd: f32,
    pub ks: f32,
    pub ns: f32,
    /// Depth shading on or off.
    pub depth: bool,
}

impl Default for Shading {
    fn default() -> Self {
        Self { ka: 0.1, kd: 0.7, ks: 0.2, ns: 5.0, depth: true }
    }
}

/// Ambient light intensity `La`.
pub const AMBIENT_LIGHT: f32 = 1.0;
/// Depth shading at the far end of the ramp.
pub const DEPTH_MIN: f32 = 0.2;

/// Everything that can change from one frame to the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderParams {
    pub tilt_deg: f32,
    pub spin_deg: f32,
    /// Image width in pixels (the side of a square image unless `height` is
    /// set); `None` is the volume's diagonal.
    pub size: Option<u32>,
    /// Image height in pixels; `None` is the width. Pixels are square, and
    /// the shorter side spans the fitted sphere.
    pub height: Option<u32>,
    /// Magnification about the view centre (1 = the fitted sphere fits).
    pub zoom: f32,
    /// The view centre in voxel coordinates (voxel `i` covering
    /// `[i, i + 1)`); `None` is the volume's centre.
    pub centre: Option<[f32; 3]>,
    /// Radius in mm of the sphere that the shorter image side spans at zoom
    /// 1; `None` is half the volume's diagonal (the whole volume fits).
    pub fit_mm: Option<f32>,
    pub shading: Shading,
    /// Stretch the finished image to the full 0..255 range.
    pub normalize: bool,
    /// Crop box and clip planes.
    pub cuts: crate::cuts::Cuts,
}

impl Default for RenderParams {
    fn default() -> Self {
        Self {
            tilt_deg: 0.0,
            spin_deg: 0.0,
            size: None,
            height: None,
            zoom: 1.0,
            centre: None,
            fit_mm: None,
            shading: Shading::default(),
            normalize: false,
            cuts: crate::cuts::Cuts::default(),
        }
    }
}

/// The default image side: the box diagonal in units of the smallest voxel
/// side (for cubic voxels, ceil(sqrt(nx^2 + ny^2 + nz^2))).
pub fn default_size(dims: [usize; 3], spacing: [f32; 3]) -> u32 {
    let s_min = spacing.iter().cloned().fold(f32::INFINITY, f32::min) as f64;
    let diag2: f64 = (0..3).map(|a| (dims[a] as f64 * spacing[a] as f64 / s_min).powi(2)).sum();
    // Guard against 0.999999 above an integer diagonal.
    (diag2.sqrt() - 1e-9).ceil().max(1.0) as u32
}

/// Rotation from view space (x right, y down, z into the screen) to the
/// volume's LPS+ axes.
pub fn view_rotation(tilt_deg: f32, spin_deg: f32) -> Mat3 {
    Mat3::from_rotation_x(-tilt_deg.to_radians()) * Mat3::from_rotation_y(-spin_deg.to_radians())
}

/// Per-frame ray geometry. Rays are parallel: pixel `(u, v)` starts at
/// `origin + (u + 0.5) * du + (v + 0.5) * dv` (voxel coordinates, voxel `i`
/// covering `[i, i + 1)`) and moves by `dir` voxels per mm; the ray
/// parameter `t` is the distance in mm from the viewing plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewGeometry {
    pub width: u32,
    pub height: u32,
    pub dims: [i32; 3],
    pub origin: Vec3,
    pub du: Vec3,
    pub dv: Vec3,
    pub dir: Vec3,
    /// `1 / dir` per axis, or a huge value where the axis is not crossed.
    pub inv_dir: Vec3,
    /// Sign of `dir` per axis (0 where the ray never crosses that axis).
    pub step: [i32; 3],
    /// Unit vector from the surface to the observer, in mm space.
    pub to_viewer: Vec3,
    /// The axis whose faces are most turned to the viewer.
    pub facing_axis: usize,
    /// Depth-shading scale: depth fraction = t * depth_scale.
    pub depth_scale: f32,
    /// Voxel size (mm) the geometry was built for.
    pub spacing: Vec3,
    /// The cuts, in voxel coordinates.
    pub cuts: crate::cuts::CutGeometry,
}

/// The axis along which `v` is largest in magnitude (ties to the lower).
fn facing_axis(v: Vec3) -> usize {
    let v = v.abs();
    if v.x >= v.y && v.x >= v.z {
        0
    } else if v.y >= v.z {
        1
    } else {
        2
    }
}

/// Below this a direction component is treated as zero (the ray never
/// crosses planes of that axis).
const PARALLEL_EPS: f32 = 1e-7;
/// Stands in for infinity, which WGSL does not promise to handle.
pub const FAR: f32 = 1e30;

impl ViewGeometry {
    /// `spacing` is the voxel size the scene works in (all ones when
    /// spacing is ignored).
    pub fn new(dims: [usize; 3], spacing: [f32; 3], params: &RenderParams) -> Self {
        let s = Vec3::from(spacing);
        let s_min = s.min_element();
        let natural = default_size(dims, spacing);
        let width = params.size.unwrap_or(natural).max(1);
        let height = params.height.unwrap_or(width).max(1);
        let zoom = if params.zoom.is_finite() && params.zoom > 0.0 { params.zoom } else { 1.0 };
        // The sphere the shorter side spans, and the viewing plane's distance
        // from the centre: half the diagonal for the whole volume, so the
        // whole box is in front of the plane; for a fitted sphere a voxel
        // diagonal more than its radius (smooth surfaces reach a little past
        // the voxels it encloses). Depth shading ramps over twice that.
        let (radius, plane_mm) = match params.fit_mm {
            Some(r) if r.is_finite() && r > 0.0 => (r, r + s.length()),
            _ => (0.5 * natural as f32 * s_min, 0.5 * natural as f32 * s_min),
        };
        let pixel_mm = 2.0 * radius / width.min(height) as f32 / zoom;
        let r = view_rotation(params.tilt_deg, params.spin_deg);
        let centre = match params.centre {
            Some(c) if c.iter().all(|v| v.is_finite()) => Vec3::from(c),
            _ => Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) * 0.5,
        };
        let (half_w, half_h) = (0.5 * width as f32 * pixel_mm, 0.5 * height as f32 * pixel_mm);
        let to_voxels = |mm: Vec3| mm / s;
        let origin = centre + to_voxels(r * Vec3::new(-half_w, -half_h, -plane_mm));
        let du = to_voxels(r * Vec3::new(pixel_mm, 0.0, 0.0));
        let dv = to_voxels(r * Vec3::new(0.0, pixel_mm, 0.0));
        let forward = r * Vec3::Z;
        let mut dir = to_voxels(forward);
        let mut step = [0i32; 3];
        let mut inv = [FAR; 3];
        for a in 0..3 {
            if dir[a].abs() < PARALLEL_EPS {
                dir[a] = 0.0;
            } else {
                step[a] = if dir[a] > 0.0 { 1 } else { -1 };
                inv[a] = 1.0 / dir[a];
            }
        }
        Self {
            width,
            height,
            dims: dims.map(|d| d as i32),
            origin,
            du,
            dv,
            dir,
            inv_dir: Vec3::from(inv),
            step,
            to_viewer: -forward.normalize(),
            facing_axis: facing_axis(forward),
            depth_scale: 1.0 / (2.0 * plane_mm),
            spacing: s,
            cuts: crate::cuts::CutGeometry::new(&params.cuts, dims, s),
        }
    }

    /// Pixels whose rays can meet the box `[lo, hi)` (voxel coordinates):
    /// `[u0, v0, u1, v1)`, from the projection of its corners with a pixel
    /// of margin; `None` when it is off screen.
    pub fn screen_rect(&self, lo: [i32; 3], hi: [i32; 3]) -> Option<[u32; 4]> {
        let (du_mm, dv_mm) = (self.du * self.spacing, self.dv * self.spacing);
        let o_mm = self.origin * self.spacing;
        let (mut a0, mut a1, mut b0, mut b1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
        for corner in 0..8 {
            let c = Vec3::new(
                if corner & 1 == 0 { lo[0] } else { hi[0] } as f32,
                if corner & 2 == 0 { lo[1] } else { hi[1] } as f32,
                if corner & 4 == 0 { lo[2] } else { hi[2] } as f32,
            );
            let rel = c * self.spacing - o_mm;
            let (a, b) = (rel.dot(du_mm) / du_mm.length_squared() - 0.5, rel.dot(dv_mm) / dv_mm.length_squared() - 0.5);
            (a0, a1, b0, b1) = (a0.min(a), a1.max(a), b0.min(b), b1.max(b));
        }
        let clamp = |v: f32, n: u32| v.clamp(0.0, n as f32) as u32;
        let r = [
            clamp(a0.floor() - 1.0, self.width),
            clamp(b0.floor() - 1.0, self.height),
            clamp(a1.ceil() + 2.0, self.width),
            clamp(b1.ceil() + 2.0, self.height),
        ];
        (r[0] < r[2] && r[1] < r[3]).then_some(r)
    }

    /// Where the point `p` (voxel coordinates) appears on the image, in
    /// pixels from its top left corner.
    pub fn project(&self, p: Vec3) -> [f32; 2] {
        let (du_mm, dv_mm) = (self.du * self.spacing, self.dv * self.spacing);
        let rel = p * self.spacing - self.origin * self.spacing;
        [rel.dot(du_mm) / du_mm.length_squared(), rel.dot(dv_mm) / dv_mm.length_squared()]
    }

    /// Ray origin of pixel `(u, v)`; the GPU evaluates the same expression.
    #[inline]
    pub fn ray_origin(&self, u: u32, v: u32) -> Vec3 {
        let fu = u as f32 + 0.5;
        let fv = v as f32 + 0.5;
        Vec3::new(
            self.origin.x + fu * self.du.x + fv * self.dv.x,
            self.origin.y + fu * self.du.y + fv * self.dv.y,
            self.origin.z + fu * self.du.z + fv * self.dv.z,
        )
    }
}
