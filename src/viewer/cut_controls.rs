//! The viewer's cuts as plain state: a crop box (six bounds) and one cut
//! plane, an anatomical plane or the plane facing the viewer, at a
//! position with a flip. They become the `Cuts` of the render parameters,
//! so "Save PNG" and the equivalent command line carry them.

use crate::cuts::Cuts;
use crate::view::view_rotation;
use glam::Vec3;

/// Which plane cuts the volume open.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CutPlane {
    Off,
    /// Normal left-right (x).
    Sagittal,
    /// Normal anterior-posterior (y).
    Coronal,
    /// Normal superior-inferior (z).
    Axial,
    /// Normal along the view, turning with it: cuts away the near side.
    Facing,
}

impl CutPlane {
    pub const ALL: [CutPlane; 5] =
        [CutPlane::Off, CutPlane::Sagittal, CutPlane::Coronal, CutPlane::Axial, CutPlane::Facing];

    pub fn name(self) -> &'static str {
        match self {
            CutPlane::Off => "none",
            CutPlane::Sagittal => "sagittal",
            CutPlane::Coronal => "coronal",
            CutPlane::Axial => "axial",
            CutPlane::Facing => "facing the viewer",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct CutControls {
    pub plane: CutPlane,
    /// The plane's signed distance from the volume's centre, mm.
    pub offset_mm: f32,
    /// Keep the other side of the plane.
    pub flip: bool,
    /// Kept voxels per axis, `[lo, hi)`.
    pub crop: [[i32; 2]; 3],
    /// The volume's size in voxels, and half its diagonal in mm (the
    /// position slider's range).
    pub dims: [i32; 3],
    pub reach_mm: f32,
    /// Clip planes given on the command line, kept as they are.
    pub given_clips: Vec<[f32; 4]>,
    /// A crop bound is being dragged: the viewer outlines the box.
    pub dragging: bool,
}

impl CutControls {
    /// Controls for a volume, starting from the cuts the viewer opened with.
    pub fn new(dims: [usize; 3], spacing: [f32; 3], initial: &Cuts) -> Self {
        let dims = dims.map(|d| d as i32);
        let crop = std::array::from_fn(|a| {
            [initial.crop[a][0].unwrap_or(0).clamp(0, dims[a]), initial.crop[a][1].unwrap_or(dims[a]).clamp(0, dims[a])]
        });
        let reach_mm = 0.5 * (0..3).map(|a| (dims[a] as f32 * spacing[a]).powi(2)).sum::<f32>().sqrt();
        Self {
            plane: CutPlane::Off,
            offset_mm: 0.0,
            flip: false,
            crop,
            dims,
            reach_mm,
            given_clips: initial.clips.iter().flatten().copied().collect(),
            dragging: false,
        }
    }

    /// The cut plane as `[nx, ny, nz, d]` for a view at `tilt`, `spin`.
    pub fn plane(&self, tilt_deg: f32, spin_deg: f32) -> Option<[f32; 4]> {
        let n = match self.plane {
            CutPlane::Off => return None,
            CutPlane::Sagittal => Vec3::X,
            CutPlane::Coronal => Vec3::Y,
            CutPlane::Axial => Vec3::Z,
            // Towards the viewer: n . p <= d keeps what lies beyond.
            CutPlane::Facing => -(view_rotation(tilt_deg, spin_deg) * Vec3::Z),
        };
        let sign = if self.flip { -1.0 } else { 1.0 };
        let n = n * sign;
        Some([n.x, n.y, n.z, self.offset_mm * sign])
    }

    /// The cuts for a view at `tilt`, `spin`.
    pub fn cuts(&self, tilt_deg: f32, spin_deg: f32) -> Cuts {
        let mut cuts = Cuts::default();
        for a in 0..3 {
            let [lo, hi] = self.crop[a];
            cuts.crop[a] = [(lo > 0).then_some(lo), (hi < self.dims[a]).then_some(hi)];
        }
        for &c in self.given_clips.iter().chain(self.plane(tilt_deg, spin_deg).iter()) {
            // More than the renderer takes cannot be given (the command
            // line checks); drop any excess quietly.
            let _ = cuts.add_clip(c);
        }
        cuts
    }

    /// Opens the crop to the whole volume and turns the plane off.
    pub fn clear(&mut self) {
        self.crop = std::array::from_fn(|a| [0, self.dims[a]]);
        self.plane = CutPlane::Off;
        self.offset_mm = 0.0;
        self.flip = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_controls_make_the_cuts_the_command_line_would() {
        let mut c = CutControls::new([10, 20, 30], [1.0; 3], &Cuts::default());
        assert!(c.cuts(0.0, 0.0).is_empty(), "untouched controls cut nothing");
        c.crop[2] = [5, 30];
        c.plane = CutPlane::Sagittal;
        c.offset_mm = 4.0;
        c.flip = true;
        let cuts = c.cuts(0.0, 0.0);
        assert_eq!(cuts.crop, [[None, None], [None, None], [Some(5), None]]);
        assert_eq!(cuts.clips[0], Some([-1.0, -0.0, -0.0, -4.0]));
        // The facing plane turns with the view: at tilt 90 (a front view,
        // looking along +y) it faces -y, the viewer's side.
        c.plane = CutPlane::Facing;
        c.flip = false;
        let [nx, ny, nz, _] = c.plane(90.0, 0.0).unwrap();
        assert!(nx.abs() < 1e-6 && (ny + 1.0).abs() < 1e-6 && nz.abs() < 1e-6, "{nx} {ny} {nz}");
        c.clear();
        assert!(c.cuts(10.0, 20.0).is_empty());
    }
}
