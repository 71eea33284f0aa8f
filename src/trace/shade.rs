//! Shading a hit: the cosine of each kind of hit (a voxel's normal or
//! face, a smooth normal, a cap's plane), and Phong with a headlight and
//! depth shading (the shader's `shade.wgsl`).

use super::{Hit, TraceData};
use crate::normals::decode_octahedral;
use crate::view::{Shading, ViewGeometry, AMBIENT_LIGHT, DEPTH_MIN};
use glam::Vec3;

/// Phong with a headlight and depth shading; returns RGB in 0..=255.
pub fn shade(g: &ViewGeometry, hit: &Hit, data: &TraceData, shading: &Shading) -> [u8; 3] {
    let c = shade_linear(g, hit, data, shading) * 255.0;
    [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8]
}

/// [`shade`] in 0..=1, before rounding (what compositing adds up).
pub fn shade_linear(g: &ViewGeometry, hit: &Hit, data: &TraceData, shading: &Shading) -> Vec3 {
    let word = data.objects[2 * hit.label as usize];
    let color = Vec3::new((word & 255) as f32, ((word >> 8) & 255) as f32, ((word >> 16) & 255) as f32) / 255.0;
    let cos = match hit.normal {
        // A cap is flat: lit with the cut plane's normal alone.
        Some(normal) if hit.cap => normal.dot(g.to_viewer).abs(),
        Some(normal) => thin_cos(g, hit, data, normal.dot(g.to_viewer).abs(), g.facing_axis),
        None => voxel_cos(g, hit, data),
    };
    let light = phong(cos, hit.t * g.depth_scale, shading);
    (color * light).clamp(Vec3::ZERO, Vec3::ONE)
}

/// `cos(theta)` of a voxel hit, from the voxel's normal, turned towards
/// the viewer (lighting is two-sided: the hit voxel is seen from the
/// viewer's side, so a normal facing away, possible only on structures one
/// voxel thin whose both sides are "out", is turned round).
fn voxel_cos(g: &ViewGeometry, hit: &Hit, data: &TraceData) -> f32 {
    if data.face_lit {
        return face_cos(g, hit);
    }
    let cos = decode_octahedral(data.normals[data.index(hit.voxel)]).dot(g.to_viewer).abs();
    thin_cos(g, hit, data, cos, hit.axis)
}

/// `cos(theta)` of a voxel hit lit by the face the ray entered it by, as
/// a preview has no normals (two-sided, as [`voxel_cos`]).
fn face_cos(g: &ViewGeometry, hit: &Hit) -> f32 {
    g.to_viewer[hit.axis].abs()
}

/// A voxel one voxel thin along `axis` (the axis of the face the ray meets:
/// the entry face of a voxel hit, the face most turned to the viewer for a
/// smooth hit) is lit at least like that face: its normal, estimated across
/// the thin structure, may point along it (the rim of a one-voxel plate
/// seen face on).
fn thin_cos(g: &ViewGeometry, hit: &Hit, data: &TraceData, cos: f32, axis: usize) -> f32 {
    let (mut before, mut after) = (hit.voxel, hit.voxel);
    before[axis] -= 1;
    after[axis] += 1;
    if data.label_at(before) != hit.label && data.label_at(after) != hit.label {
        cos.max(g.to_viewer[axis].abs())
    } else {
        cos
    }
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
