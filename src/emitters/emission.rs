//! Emission sampling for light tracing (pbrt-v3 `Light::Sample_Le` / `Pdf_Le`; Mitsuba 3
//! `Emitter::sample_ray`): an emitted ray (origin and direction) with its densities in the
//! product of the position and direction measures.
//!
//! * `area`: the origin uniform by area on the shape, the direction cosine-weighted about the
//!   shading normal n_s (Mitsuba 3 `area::sample_ray`: cosine hemisphere in `si.sh_frame`, the
//!   interpolated vertex normal on meshes), i.e. over exactly the directions
//!   `AreaEmitter::eval` emits into: p_pos = 1/A, p_dir = (n_s·ω)/π. The flux weight
//!   L·|n_g·ω|/(p_pos·p_dir) keeps the geometric cosine (flux through dA), so the emitted power
//!   is L·A·∫_{n_s·ω>0} |n_g·ω| dω = πLA whatever the angle between n_s and n_g, as Mitsuba's.
//! * `point`: uniform direction (1/(4π)); `spot`: uniform in the cutoff cone; both delta in
//!   position (p_pos = 1).
//! * `directional`: delta in direction; the origin uniform on the disk of radius R (the scene's
//!   bounding sphere) perpendicular to the direction, on the side the light comes from:
//!   p_pos = 1/(πR²).
//! * `constant`, `envmap`: the direction from the emitter's own `sample_li` distribution (so
//!   that p_dir equals the density with which next-event estimation picks the sky direction),
//!   the origin on the disk as for `directional`.

use super::{Emitter, SceneSphere};
use crate::geometry::shape::Shape;
use crate::math::frame::Frame;
use crate::math::warp::{
    pdf_uniform_cone, pdf_uniform_sphere, sample_cosine_hemisphere, sample_uniform_cone,
    sample_uniform_disk_concentric, sample_uniform_sphere,
};
use crate::math::Rgb;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

/// A sampled emitted ray.
#[derive(Clone, Copy, Debug)]
pub struct EmissionSample {
    /// Ray origin: on the emitter, or on the disk outside the scene for emitters at infinity.
    pub p: Vec3,
    /// Geometric normal on the emitting side (area lights: turned to the shading normal's
    /// side); the direction for emitters at infinity; zero for point and spot lights.
    pub ng: Vec3,
    /// Unit shading normal (area lights; zero otherwise): directions are sampled about it.
    pub ns: Vec3,
    pub uv: Vec2,
    /// Unit direction of travel.
    pub d: Vec3,
    /// Area: radiance (W/(m² sr)); point/spot: intensity (W/sr); directional: irradiance
    /// (W/m²); constant/envmap: radiance arriving from −d.
    pub le: Rgb,
    /// Density of `p` (m⁻² on the emitter or the disk; 1 for a delta position).
    pub pdf_pos: f32,
    /// Density of `d` (sr⁻¹; 1 for a delta direction).
    pub pdf_dir: f32,
}

/// A point on the disk of radius R perpendicular to the travel direction `d`, tangent to the
/// scene's bounding sphere on the side light comes from.
fn disk_origin(sphere: SceneSphere, d: Vec3, u: Vec2) -> Vec3 {
    let f = Frame::from_normal(d);
    let c = sample_uniform_disk_concentric(u) * sphere.radius;
    sphere.center - d * sphere.radius + f.s * c.x + f.t * c.y
}

impl Emitter {
    /// True for point and spot lights.
    pub fn is_delta_position(&self) -> bool {
        matches!(self, Emitter::Point(_) | Emitter::Spot(_))
    }

    /// True for directional lights.
    pub fn is_delta_direction(&self) -> bool {
        matches!(self, Emitter::Directional(_))
    }

    /// Radiant intensity (W/sr) of a point or spot light towards unit direction `d` (spot
    /// falloff included); zero for other emitters.
    pub fn intensity(&self, d: Vec3) -> Rgb {
        match self {
            Emitter::Point(p) => p.intensity,
            Emitter::Spot(s) => s.intensity * s.falloff(s.to_local.transform_vector3(d)),
            _ => Rgb::ZERO,
        }
    }

    /// Samples an emitted ray; the density does not include the emitter-selection probability.
    pub fn sample_le(
        &self,
        shapes: &[Shape],
        sphere: SceneSphere,
        u1: f32,
        u_pos: Vec2,
        u_dir: Vec2,
    ) -> Option<EmissionSample> {
        match self {
            Emitter::Area(a) => {
                let s = shapes[a.shape as usize].sample_area(u1, u_pos);
                let ng = s.ng.normalize_or_zero();
                let ns = s.ns.normalize_or_zero();
                let n = if ng.dot(ns) >= 0.0 { ng } else { -ng };
                let local = sample_cosine_hemisphere(u_dir);
                // On the rim of the disk the cosine (and the density) is zero: no ray.
                if !(local.z > 0.0) {
                    return None;
                }
                let d = Frame::from_normal(ns).to_world(local).normalize_or_zero();
                // The density as `pdf_le` recomputes it from the world direction (the same
                // value up to the frame round trip), so both ends of a path agree bit for bit.
                let pdf_dir = ns.dot(d) * FRAC_1_PI;
                // A direction in the plane of the face carries no flux; round-off can also put
                // a near-rim sample just behind n_s.
                if !(pdf_dir > 0.0) || ng.dot(d) == 0.0 {
                    return None;
                }
                Some(EmissionSample {
                    p: s.p,
                    ng: n,
                    ns,
                    uv: s.uv,
                    d,
                    le: a.eval(ns, s.uv, d),
                    pdf_pos: s.pdf_area,
                    pdf_dir,
                })
            }
            Emitter::Point(p) => {
                let d = sample_uniform_sphere(u_dir);
                Some(EmissionSample {
                    p: p.position,
                    ng: Vec3::ZERO,
                    ns: Vec3::ZERO,
                    uv: Vec2::ZERO,
                    d,
                    le: p.intensity,
                    pdf_pos: 1.0,
                    pdf_dir: pdf_uniform_sphere(d),
                })
            }
            Emitter::Spot(s) => {
                let local = sample_uniform_cone(u_dir, s.cos_cutoff);
                let d = s.to_world.transform_vector3(local).normalize_or_zero();
                Some(EmissionSample {
                    p: s.position,
                    ng: Vec3::ZERO,
                    ns: Vec3::ZERO,
                    uv: Vec2::ZERO,
                    d,
                    // Evaluated at the returned world direction, exactly as `intensity(d)`
                    // (what connections use): the falloff's slope near the cone's edge turns
                    // the local ↔ world round-off into a relative error of ~1e-5 otherwise.
                    le: self.intensity(d),
                    pdf_pos: 1.0,
                    pdf_dir: pdf_uniform_cone(local, s.cos_cutoff),
                })
            }
            Emitter::Directional(dl) => {
                let d = dl.direction;
                Some(EmissionSample {
                    p: disk_origin(sphere, d, u_pos),
                    ng: d,
                    ns: Vec3::ZERO,
                    uv: Vec2::ZERO,
                    d,
                    le: dl.irradiance,
                    pdf_pos: 1.0 / (PI * sphere.radius * sphere.radius),
                    pdf_dir: 1.0,
                })
            }
            Emitter::Constant(_) | Emitter::Envmap(_) => {
                let ls = self.sample_li(shapes, sphere.center, u1, u_dir)?;
                let d = -ls.wi;
                Some(EmissionSample {
                    p: disk_origin(sphere, d, u_pos),
                    ng: d,
                    ns: Vec3::ZERO,
                    uv: Vec2::ZERO,
                    d,
                    le: ls.li,
                    pdf_pos: 1.0 / (PI * sphere.radius * sphere.radius),
                    pdf_dir: ls.pdf,
                })
            }
        }
    }

    /// Densities (position, direction) with which [`sample_le`](Self::sample_le) produces the
    /// ray leaving `p` in unit direction `d`; `ns` is the unit shading normal at `p` for area
    /// lights (`EmissionSample::ns`; unused otherwise), and the direction density is zero behind
    /// it. Delta parts report 1, as `sample_le` does.
    pub fn pdf_le(
        &self,
        shapes: &[Shape],
        sphere: SceneSphere,
        _p: Vec3,
        ns: Vec3,
        d: Vec3,
    ) -> (f32, f32) {
        match self {
            Emitter::Area(a) => {
                // One-sided: `sample_le` never emits behind the shading normal, so the density
                // there is zero (two-sided, it integrated to 2 over the sphere).
                let area = shapes[a.shape as usize].area();
                (1.0 / area, ns.dot(d).max(0.0) * FRAC_1_PI)
            }
            Emitter::Point(_) => (1.0, pdf_uniform_sphere(d)),
            Emitter::Spot(s) => {
                let local = s.to_local.transform_vector3(d).normalize_or_zero();
                (1.0, pdf_uniform_cone(local, s.cos_cutoff))
            }
            Emitter::Directional(_) => (1.0 / (PI * sphere.radius * sphere.radius), 1.0),
            Emitter::Constant(_) | Emitter::Envmap(_) => (
                1.0 / (PI * sphere.radius * sphere.radius),
                self.pdf_infinite_solid_angle(-d),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emitters::point::PointEmitter;
    use crate::emitters::spot::SpotEmitter;
    use crate::math::chi2::{chi2_test_directions, sidak_alpha};
    use glam::Mat4;

    const SPHERE: SceneSphere = SceneSphere {
        center: Vec3::ZERO,
        radius: 1.0,
    };

    fn check(e: &Emitter, seed: u64) {
        let r = chi2_test_directions(
            |u, _| e.sample_le(&[], SPHERE, 0.5, Vec2::ZERO, u).map(|s| s.d),
            |d| e.pdf_le(&[], SPHERE, Vec3::ZERO, Vec3::ZERO, d).1,
            200_000,
            10,
            20,
            seed,
        );
        assert!(r.passes(sidak_alpha(0.01, 2)), "{r:?}");
        assert!((r.pdf_integral - 1.0).abs() < 2e-3, "{r:?}");
    }

    #[test]
    fn point_and_spot_emission_densities_match_their_samples() {
        check(
            &Emitter::Point(PointEmitter {
                position: Vec3::ZERO,
                intensity: Rgb::ONE,
            }),
            1,
        );
        let to_world = Mat4::from_rotation_x(0.7) * Mat4::from_rotation_y(-0.4);
        let spot = SpotEmitter::new(Rgb::ONE, 35.0, None, to_world, None).expect("valid spot");
        check(&Emitter::Spot(spot), 2);
    }
}
