//! Bidirectional scattering distribution functions: the closed set of surface scattering
//! models, dispatched through [`Bsdf`].
//!
//! Follows Mitsuba 3's BSDF plugins (`diffuse`, `dielectric`, `thindielectric`,
//! `roughdielectric`, `conductor`, `roughconductor`, `plastic`, `roughplastic`, `twosided`, `null`)
//! for the meaning of every parameter and default, with pbrt-v4's calling conventions:
//! directions are in the local shading frame (normal = +z), both `wo` and `wi` point away from
//! the surface, `wo` is the direction the path arrived from (towards the camera in
//! [`TransportMode::Radiance`]), `f` excludes the cosine foreshortening, and delta lobes return
//! `f = F/|cos θ_i|` with `pdf` = the discrete probability of the lobe, so that
//! `f·|cos θ_i|/pdf` is the sample weight. Every BSDF takes its random numbers as arguments.
//!
//! Parameters and Mitsuba 3 defaults are listed on each model: [`Diffuse`] (`reflectance` 0.5),
//! [`Dielectric`] (`int_ior` "bk7", `ext_ior` "air", `specular_reflectance`/`_transmittance`
//! 1), [`ThinDielectric`] (same IOR defaults), [`RoughDielectric`] (plus `distribution`
//! "beckmann", `alpha` 0.1, `sample_visible` true), [`Conductor`] (`material` "none",
//! `specular_reflectance` 1; named materials in [`conductor_materials`]), [`RoughConductor`],
//! [`Plastic`] (`diffuse_reflectance` 0.5, `int_ior` "polypropylene", `nonlinear` false),
//! [`RoughPlastic`], `twosided` (one or two nested BSDFs), `null`. Rough models share
//! [`MicrofacetDistribution`].

pub mod conductor;
pub mod conductor_materials;
pub mod dielectric;
pub mod diffuse;
pub mod fresnel;
pub mod ior;
pub mod microfacet;
pub mod null;
pub mod plastic;
pub mod roughconductor;
pub mod roughdielectric;
pub mod roughplastic;
pub mod thindielectric;
pub mod twosided;

#[cfg(test)]
mod delta_tests;
#[cfg(test)]
mod mitsuba_refs;
#[cfg(test)]
mod test_util;

pub use conductor::Conductor;
pub use dielectric::Dielectric;
pub use diffuse::Diffuse;
pub use microfacet::{MicrofacetDistribution, MicrofacetKind};
pub use plastic::Plastic;
pub use roughconductor::RoughConductor;
pub use roughdielectric::RoughDielectric;
pub use roughplastic::RoughPlastic;
pub use thindielectric::ThinDielectric;

use crate::math::Rgb;
use glam::{Vec2, Vec3};

/// Which quantity a path carries: radiance (traced from the camera) or importance (traced from
/// the lights). Only non-symmetric BSDFs (refraction) distinguish the two.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    Radiance,
    Importance,
}

/// What kind of scattering a sample came from, or (as a union) which lobes a BSDF has.
///
/// `NULL` is Mitsuba's null lobe: straight pass-through of an index-matched boundary. It counts
/// as a delta transmission for [`is_delta`](Self::is_delta) and
/// [`is_transmission`](Self::is_transmission), as in Mitsuba (`Delta`, `Transmission` include
/// `Null`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct LobeFlags(u32);

impl LobeFlags {
    /// No lobe.
    pub const EMPTY: LobeFlags = LobeFlags(0);
    pub const DIFFUSE_REFLECTION: LobeFlags = LobeFlags(1 << 0);
    pub const GLOSSY_REFLECTION: LobeFlags = LobeFlags(1 << 1);
    pub const DELTA_REFLECTION: LobeFlags = LobeFlags(1 << 2);
    pub const DIFFUSE_TRANSMISSION: LobeFlags = LobeFlags(1 << 3);
    pub const GLOSSY_TRANSMISSION: LobeFlags = LobeFlags(1 << 4);
    pub const DELTA_TRANSMISSION: LobeFlags = LobeFlags(1 << 5);
    /// Straight pass-through (index-matched boundary).
    pub const NULL: LobeFlags = LobeFlags(1 << 6);
    /// All reflection lobes.
    pub const REFLECTION: LobeFlags = LobeFlags(0b000_0111);
    /// All transmission lobes, including `NULL`.
    pub const TRANSMISSION: LobeFlags = LobeFlags(0b111_1000);
    /// All delta (Dirac) lobes, including `NULL`.
    pub const DELTA: LobeFlags = LobeFlags(0b110_0100);
    /// All lobes with a density (diffuse or glossy).
    pub const NON_DELTA: LobeFlags = LobeFlags(0b001_1011);

    /// Raw bits.
    #[inline]
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// True when no lobe is set.
    #[inline]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// True when any delta lobe (incl. `NULL`) is set (pbrt's `IsSpecular`).
    #[inline]
    pub const fn is_delta(self) -> bool {
        self.0 & Self::DELTA.0 != 0
    }

    /// True when lobes are set and all of them are delta.
    #[inline]
    pub const fn is_pure_delta(self) -> bool {
        self.is_delta() && !self.has_non_delta()
    }

    /// True when any transmission lobe (incl. `NULL`) is set.
    #[inline]
    pub const fn is_transmission(self) -> bool {
        self.0 & Self::TRANSMISSION.0 != 0
    }

    /// True when any reflection lobe is set.
    #[inline]
    pub const fn is_reflection(self) -> bool {
        self.0 & Self::REFLECTION.0 != 0
    }

    /// True when any diffuse or glossy lobe is set (something `eval`/`pdf` can see).
    #[inline]
    pub const fn has_non_delta(self) -> bool {
        self.0 & Self::NON_DELTA.0 != 0
    }

    /// True when every lobe of `other` is set in `self`.
    #[inline]
    pub const fn contains(self, other: LobeFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// True when `self` and `other` share a lobe.
    #[inline]
    pub const fn intersects(self, other: LobeFlags) -> bool {
        self.0 & other.0 != 0
    }

    /// Lobes of either.
    #[inline]
    pub const fn union(self, other: LobeFlags) -> LobeFlags {
        LobeFlags(self.0 | other.0)
    }
}

impl std::ops::BitOr for LobeFlags {
    type Output = LobeFlags;
    #[inline]
    fn bitor(self, rhs: LobeFlags) -> LobeFlags {
        self.union(rhs)
    }
}

impl std::ops::BitAnd for LobeFlags {
    type Output = LobeFlags;
    #[inline]
    fn bitand(self, rhs: LobeFlags) -> LobeFlags {
        LobeFlags(self.0 & rhs.0)
    }
}

/// A sampled scattering direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// Sampled direction, local frame, unit length, pointing away from the surface.
    pub wi: Vec3,
    /// f_s(wo, wi) WITHOUT the cosine (sr⁻¹); for delta lobes F/|cos θ_i| times the scale.
    pub f: Rgb,
    /// Solid-angle density of `wi` (sr⁻¹); for delta lobes the discrete probability of having
    /// picked that lobe. Always > 0.
    pub pdf: f32,
    /// The lobe that produced the sample (a single flag).
    pub lobe: LobeFlags,
    /// Relative IOR η_t/η_i across the interface in the direction of travel from the `wo` side
    /// into the `wi` side for a transmission; 1 otherwise (Mitsuba's `bs.eta`).
    pub eta: f32,
}

impl BsdfSample {
    /// Sample weight f·|cos θ_i|/pdf.
    #[inline]
    pub fn weight(&self) -> Rgb {
        self.f * (self.wi.z.abs() / self.pdf)
    }
}

/// Errors raised when building BSDFs from scene parameters.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BsdfError {
    #[error("unknown conductor material '{0}'")]
    UnknownConductorMaterial(String),
    #[error("unknown index of refraction '{0}'; valid names are: {names}", names = ior::ior_names())]
    UnknownIor(String),
    #[error("invalid indices of refraction int_ior = {int_ior}, ext_ior = {ext_ior}: both must be positive and finite")]
    InvalidIor { int_ior: f32, ext_ior: f32 },
    #[error("roughplastic: anisotropic microfacet distributions are not supported")]
    AnisotropicRoughPlastic,
    #[error("twosided: only materials without a transmission component can be nested")]
    TwoSidedTransmission,
}

/// Largest distance |wi − w_lobe| between unit vectors (≈ the angle in radians) at which
/// [`Bsdf::eval_delta`] still attributes `wi` to the delta lobe direction `w_lobe`.
pub const DELTA_LOBE_TOLERANCE: f32 = 1e-4;

/// True when unit `wi` lies within `tol` (normally [`DELTA_LOBE_TOLERANCE`]) of the delta
/// lobe direction `w_lobe` (unit).
#[inline]
pub(crate) fn on_delta_lobe(wi: Vec3, w_lobe: Vec3, tol: f32) -> bool {
    (wi - w_lobe).length_squared() <= tol * tol
}

/// The closed set of BSDFs.
#[derive(Clone, Debug, PartialEq)]
pub enum Bsdf {
    Diffuse(Diffuse),
    Dielectric(Dielectric),
    Conductor(Conductor),
    RoughConductor(RoughConductor),
    RoughDielectric(RoughDielectric),
    ThinDielectric(ThinDielectric),
    Plastic(Plastic),
    RoughPlastic(RoughPlastic),
    /// Front (used for wo.z ≥ 0) and back (wo.z < 0, evaluated in the mirrored frame).
    TwoSided(Box<Bsdf>, Box<Bsdf>),
    /// Index-matched boundary: light passes straight through.
    Null,
}

impl Bsdf {
    /// Mitsuba's `twosided` adapter: one nested BSDF is used on both sides, two give front and
    /// back. Errors if a nested BSDF transmits, as Mitsuba does.
    pub fn two_sided(front: Bsdf, back: Option<Bsdf>) -> Result<Bsdf, BsdfError> {
        let back = back.unwrap_or_else(|| front.clone());
        if front.flags().is_transmission() || back.flags().is_transmission() {
            return Err(BsdfError::TwoSidedTransmission);
        }
        Ok(Bsdf::TwoSided(Box::new(front), Box::new(back)))
    }

    /// f_s(wo, wi) in sr⁻¹, without cosine, local frame (n = +z). Zero for delta lobes.
    pub fn eval(&self, wo: Vec3, wi: Vec3, uv: Vec2, mode: TransportMode) -> Rgb {
        match self {
            Bsdf::Diffuse(b) => b.eval(wo, wi, uv, mode),
            Bsdf::Dielectric(b) => b.eval(wo, wi, uv, mode),
            Bsdf::Conductor(b) => b.eval(wo, wi, uv, mode),
            Bsdf::RoughConductor(b) => b.eval(wo, wi, uv, mode),
            Bsdf::RoughDielectric(b) => b.eval(wo, wi, uv, mode),
            Bsdf::ThinDielectric(b) => b.eval(wo, wi, uv, mode),
            Bsdf::Plastic(b) => b.eval(wo, wi, uv, mode),
            Bsdf::RoughPlastic(b) => b.eval(wo, wi, uv, mode),
            Bsdf::TwoSided(front, back) => twosided::eval(front, back, wo, wi, uv, mode),
            Bsdf::Null => null::eval(wo, wi, uv, mode),
        }
    }

    /// Solid-angle density (sr⁻¹) with which [`sample`](Self::sample) returns `wi`. Zero for
    /// delta lobes.
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3, uv: Vec2, mode: TransportMode) -> f32 {
        match self {
            Bsdf::Diffuse(b) => b.pdf_solid_angle(wo, wi, uv, mode),
            Bsdf::Dielectric(b) => b.pdf_solid_angle(wo, wi, uv, mode),
            Bsdf::Conductor(b) => b.pdf_solid_angle(wo, wi, uv, mode),
            Bsdf::RoughConductor(b) => b.pdf_solid_angle(wo, wi, uv, mode),
            Bsdf::RoughDielectric(b) => b.pdf_solid_angle(wo, wi, uv, mode),
            Bsdf::ThinDielectric(b) => b.pdf_solid_angle(wo, wi, uv, mode),
            Bsdf::Plastic(b) => b.pdf_solid_angle(wo, wi, uv, mode),
            Bsdf::RoughPlastic(b) => b.pdf_solid_angle(wo, wi, uv, mode),
            Bsdf::TwoSided(front, back) => twosided::pdf_solid_angle(front, back, wo, wi, uv, mode),
            Bsdf::Null => null::pdf_solid_angle(wo, wi, uv, mode),
        }
    }

    /// Samples `wi` given `wo`. `u_lobe` ∈ [0, 1) picks the lobe, `u` ∈ [0, 1)² the direction
    /// within it. `None` when nothing is scattered (e.g. from the back of a one-sided BSDF).
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        debug_assert!((wo.length() - 1.0).abs() < 1e-3, "wo not normalised: {wo}");
        let s = match self {
            Bsdf::Diffuse(b) => b.sample(wo, uv, u_lobe, u, mode),
            Bsdf::Dielectric(b) => b.sample(wo, uv, u_lobe, u, mode),
            Bsdf::Conductor(b) => b.sample(wo, uv, u_lobe, u, mode),
            Bsdf::RoughConductor(b) => b.sample(wo, uv, u_lobe, u, mode),
            Bsdf::RoughDielectric(b) => b.sample(wo, uv, u_lobe, u, mode),
            Bsdf::ThinDielectric(b) => b.sample(wo, uv, u_lobe, u, mode),
            Bsdf::Plastic(b) => b.sample(wo, uv, u_lobe, u, mode),
            Bsdf::RoughPlastic(b) => b.sample(wo, uv, u_lobe, u, mode),
            Bsdf::TwoSided(front, back) => twosided::sample(front, back, wo, uv, u_lobe, u, mode),
            Bsdf::Null => null::sample(wo, uv, u_lobe, u, mode),
        };
        if let Some(s) = &s {
            debug_assert!(s.pdf > 0.0 && s.pdf.is_finite(), "bad pdf {s:?}");
            debug_assert!(s.f.is_finite() && s.f.min_element() >= 0.0, "bad f {s:?}");
            debug_assert!(
                (s.wi.length() - 1.0).abs() < 1e-3,
                "wi not normalised {s:?}"
            );
        }
        s
    }

    /// For a (`wo`, `wi`) pair that a delta lobe of this BSDF connects (`wi` the mirror or
    /// refracted direction of `wo`, or −`wo` for a `NULL` lobe, within
    /// [`DELTA_LOBE_TOLERANCE`] of it), returns (f, prob, lobe): the Dirac coefficient f (the
    /// `f` that [`sample`](Self::sample) returns for that lobe: F/|cos θ_i| times the
    /// scale/texture, sr⁻¹ w.r.t. solid angle at `wi`), the discrete probability `sample`
    /// assigns to the lobe (its `pdf`) and the lobe flag. `None` when no delta lobe maps `wo`
    /// to `wi`, or its probability is zero.
    ///
    /// Adjoint: for reflection and `NULL` lobes f(wo, wi, Importance) = f(wi, wo, Radiance).
    /// For a refraction with η = η_wi/η_wo (the `eta` of the sample) the coefficients of the
    /// two Dirac distributions differ by the solid-angle Jacobian of refraction:
    /// f(wo, wi, Importance)·|cos θ_i| = f(wi, wo, Radiance)·|cos θ_o|/η², while the
    /// distributions themselves are adjoint (Veach 1997, §5.2; tested).
    pub fn eval_delta(
        &self,
        wo: Vec3,
        wi: Vec3,
        uv: Vec2,
        mode: TransportMode,
    ) -> Option<(Rgb, f32, LobeFlags)> {
        self.eval_delta_within(wo, wi, uv, mode, DELTA_LOBE_TOLERANCE)
    }

    /// [`Bsdf::eval_delta`] with `wi` attributed to a lobe direction within `tol` (|wi − w|,
    /// ≈ radians) instead of [`DELTA_LOBE_TOLERANCE`]: for directions recomputed from vertex
    /// positions, whose precision is limited by the positions' (see
    /// `path::vertex::Vertex::dirac_tolerance`).
    pub fn eval_delta_within(
        &self,
        wo: Vec3,
        wi: Vec3,
        uv: Vec2,
        mode: TransportMode,
        tol: f32,
    ) -> Option<(Rgb, f32, LobeFlags)> {
        match self {
            Bsdf::Dielectric(b) => b.eval_delta_within(wo, wi, uv, mode, tol),
            Bsdf::Conductor(b) => b.eval_delta_within(wo, wi, uv, mode, tol),
            Bsdf::ThinDielectric(b) => b.eval_delta_within(wo, wi, uv, mode, tol),
            Bsdf::Plastic(b) => b.eval_delta_within(wo, wi, uv, mode, tol),
            Bsdf::TwoSided(front, back) => twosided::eval_delta(front, back, wo, wi, uv, mode, tol),
            Bsdf::Null => null::eval_delta(wo, wi, uv, mode, tol),
            Bsdf::Diffuse(_)
            | Bsdf::RoughConductor(_)
            | Bsdf::RoughDielectric(_)
            | Bsdf::RoughPlastic(_) => None,
        }
    }

    /// Union of the lobes this BSDF can produce.
    pub fn flags(&self) -> LobeFlags {
        match self {
            Bsdf::Diffuse(_) => Diffuse::FLAGS,
            Bsdf::Dielectric(_) => Dielectric::FLAGS,
            Bsdf::Conductor(_) => Conductor::FLAGS,
            Bsdf::RoughConductor(_) => RoughConductor::FLAGS,
            Bsdf::RoughDielectric(_) => RoughDielectric::FLAGS,
            Bsdf::ThinDielectric(_) => ThinDielectric::FLAGS,
            Bsdf::Plastic(_) => Plastic::FLAGS,
            Bsdf::RoughPlastic(_) => RoughPlastic::FLAGS,
            Bsdf::TwoSided(front, back) => front.flags() | back.flags(),
            Bsdf::Null => null::FLAGS,
        }
    }

    /// Weight of the straight-through (`NULL`) lobe at a surface crossed along `wo` (local
    /// frame): what a shadow ray passing the surface unchanged is multiplied by (Mitsuba's
    /// `eval_null_transmission`). 1 for `null`, (1 − R')·`specular_transmittance` for
    /// `thindielectric`, 0 for every BSDF without a null lobe (the surface blocks).
    pub fn eval_null_transmission(&self, wo: Vec3, uv: Vec2) -> Rgb {
        match self {
            Bsdf::Null => Rgb::ONE,
            Bsdf::ThinDielectric(b) => {
                b.specular_transmittance.eval(uv) * (1.0 - b.reflectance(wo.z.abs()))
            }
            _ => Rgb::ZERO,
        }
    }

    /// False when [`eval_null_transmission`](Self::eval_null_transmission) is zero for every
    /// direction and uv (the surface blocks shadow rays): callers can skip building the surface
    /// interaction it would need. True for `null` and `thindielectric` (whose transmittance may
    /// still be zero).
    #[inline]
    pub fn may_transmit_null(&self) -> bool {
        matches!(self, Bsdf::Null | Bsdf::ThinDielectric(_))
    }

    /// Probability with which [`sample`](Self::sample) picks the straight-through (`NULL`) lobe
    /// at `wo`: 1 for `null`, 1 − R' for `thindielectric`, 0 without a null lobe.
    pub fn null_lobe_probability(&self, wo: Vec3) -> f32 {
        match self {
            Bsdf::Null => 1.0,
            Bsdf::ThinDielectric(b) => 1.0 - b.reflectance(wo.z.abs()),
            _ => 0.0,
        }
    }

    /// True for the `null` BSDF (integrators skip it as an index-matched boundary).
    pub fn is_null(&self) -> bool {
        matches!(self, Bsdf::Null)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lobe_flags() {
        let f = LobeFlags::DIFFUSE_REFLECTION | LobeFlags::DELTA_TRANSMISSION;
        assert!(f.is_delta() && !f.is_pure_delta() && f.has_non_delta());
        assert!(f.is_transmission() && f.is_reflection());
        assert!(
            f.contains(LobeFlags::DIFFUSE_REFLECTION) && !f.contains(LobeFlags::GLOSSY_REFLECTION)
        );
        assert!(
            LobeFlags::NULL.is_delta()
                && LobeFlags::NULL.is_transmission()
                && !LobeFlags::NULL.is_reflection()
        );
        assert!(LobeFlags::DELTA_REFLECTION.is_pure_delta());
        assert!(
            !LobeFlags::GLOSSY_TRANSMISSION.is_delta()
                && LobeFlags::GLOSSY_TRANSMISSION.has_non_delta()
        );
        assert!(LobeFlags::EMPTY.is_empty() && !LobeFlags::EMPTY.is_delta());
        assert_eq!(
            LobeFlags::REFLECTION.bits() & LobeFlags::TRANSMISSION.bits(),
            0
        );
        assert_eq!(
            LobeFlags::DELTA.bits() | LobeFlags::NON_DELTA.bits(),
            0b111_1111
        );
    }

    #[test]
    fn flags_of_each_bsdf() {
        assert_eq!(
            Bsdf::Diffuse(Diffuse::default()).flags(),
            LobeFlags::DIFFUSE_REFLECTION
        );
        assert_eq!(
            Bsdf::Dielectric(Dielectric::default()).flags(),
            LobeFlags::DELTA_REFLECTION | LobeFlags::DELTA_TRANSMISSION
        );
        assert_eq!(
            Bsdf::Conductor(Conductor::default()).flags(),
            LobeFlags::DELTA_REFLECTION
        );
        assert_eq!(Bsdf::Null.flags(), LobeFlags::NULL);
        assert_eq!(
            Bsdf::RoughConductor(RoughConductor::default()).flags(),
            LobeFlags::GLOSSY_REFLECTION
        );
        assert_eq!(
            Bsdf::RoughDielectric(RoughDielectric::default()).flags(),
            LobeFlags::GLOSSY_REFLECTION | LobeFlags::GLOSSY_TRANSMISSION
        );
        assert_eq!(
            Bsdf::ThinDielectric(ThinDielectric::default()).flags(),
            LobeFlags::DELTA_REFLECTION | LobeFlags::NULL
        );
        assert_eq!(
            Bsdf::Plastic(Plastic::default()).flags(),
            LobeFlags::DELTA_REFLECTION | LobeFlags::DIFFUSE_REFLECTION
        );
        assert_eq!(
            Bsdf::RoughPlastic(RoughPlastic::default()).flags(),
            LobeFlags::GLOSSY_REFLECTION | LobeFlags::DIFFUSE_REFLECTION
        );
        assert!(Bsdf::Null.is_null() && !Bsdf::Diffuse(Diffuse::default()).is_null());
    }
}
