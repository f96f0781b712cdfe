//! Area emitter (Mitsuba 3 `area`): uniform `radiance` (W/(m²·sr)) over a shape, emitted on the
//! side the shading normal faces (Mitsuba's `eval` tests cos θ in the shading frame
//! `si.sh_frame`; on a mesh with vertex normals that is the interpolated normal, which may lean
//! off the face, so some emitted directions lie geometrically behind the face). Next-event sampling picks a point uniformly by area and converts
//! the density to solid angle at the reference point: p_ω = p_A · d² / |cos θ_light|.

// Negated comparisons (`!(x > 0.0)`) are deliberate: NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::LightSample;
use crate::geometry::shape::Shape;
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};

#[derive(Clone, Debug)]
pub struct AreaEmitter {
    /// Index of the shape that carries this emitter.
    pub shape: u32,
    pub radiance: Texture,
}

impl AreaEmitter {
    pub fn eval(&self, ns: Vec3, uv: Vec2, wo: Vec3) -> Rgb {
        if ns.dot(wo) > 0.0 {
            self.radiance.eval(uv)
        } else {
            Rgb::ZERO
        }
    }

    #[inline]
    pub fn sample_li(&self, shape: &Shape, p_ref: Vec3, u1: f32, u: Vec2) -> Option<LightSample> {
        let s = shape.sample_area(u1, u);
        let d = s.p - p_ref;
        let dist2 = d.length_squared();
        if !(dist2 > 0.0) {
            return None;
        }
        let dist = dist2.sqrt();
        let wi = d / dist;
        let cos_l = s.ng.dot(-wi).abs();
        if cos_l == 0.0 {
            return None;
        }
        let li = self.eval(s.ns, s.uv, -wi);
        Some(LightSample {
            p: s.p,
            ng: s.ng,
            ns: s.ns.normalize_or_zero(),
            wi,
            dist,
            li,
            pdf: s.pdf_area * dist2 / cos_l,
            is_delta: false,
            infinite: false,
        })
    }

    pub fn pdf_li_solid_angle(&self, shape: &Shape, p_ref: Vec3, p: Vec3, ng: Vec3) -> f32 {
        let d = p - p_ref;
        let dist2 = d.length_squared();
        let cos_l = ng.dot(d).abs() / dist2.sqrt();
        if cos_l == 0.0 || dist2 == 0.0 {
            return 0.0;
        }
        dist2 / (cos_l * shape.area())
    }
}
