//! Smooth plastic: a diffuse base under a smooth dielectric coating (delta specular reflection
//! plus a Fresnel-weighted diffuse lobe with internal scattering).
//!
//! Follows Mitsuba 3's `plastic` plugin (`src/bsdfs/plastic.cpp`), after Weidlich & Wilkie 2007,
//! "Arbitrarily Layered Micro-Facet Surfaces". One-sided (wo.z > 0, wi.z > 0). With
//! F_o = F(cos θ_o, η), F_i = F(cos θ_i, η) and F_dr the diffuse Fresnel reflectance of the
//! inside of the coating ([`fresnel_diffuse_reflectance`]`(1/η)`, Mitsuba's fit):
//! - specular: delta reflection of weight F_o·`specular_reflectance`;
//! - diffuse: f = ρ/(1 − F_dr)·(1 − F_o)(1 − F_i)/(η² π) (`nonlinear`: ρ/(1 − ρ F_dr)).
//!
//! Lobe selection (Mitsuba's): with w = s̄/(d̄ + s̄) (`m_specular_sampling_weight`, s̄ and d̄
//! the channel means of `specular_reflectance` and `diffuse_reflectance`), the specular lobe
//! is chosen with P_s = F_o w/(F_o w + (1 − F_o)(1 − w)), the diffuse one (cosine-weighted)
//! otherwise; `pdf_solid_angle` = (1 − P_s) cos θ_i/π.
//!
//! Parameters (Mitsuba 3 defaults): `diffuse_reflectance` (0.5), `specular_reflectance` (1),
//! `int_ior` ("polypropylene" = 1.49), `ext_ior` ("air"), `nonlinear` (false).

use super::fresnel::{fresnel_dielectric, reflect};
use super::ior::lookup_ior;
use super::{on_delta_lobe, BsdfError, BsdfSample, LobeFlags, TransportMode};
use crate::math::warp::{pdf_cosine_hemisphere, sample_cosine_hemisphere};
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// Smooth plastic.
#[derive(Clone, Debug, PartialEq)]
pub struct Plastic {
    /// Relative IOR η = int_ior/ext_ior of the coating.
    pub eta: f32,
    /// Albedo of the diffuse base (default 0.5).
    pub diffuse_reflectance: Texture,
    /// Scale of the specular reflection (default 1).
    pub specular_reflectance: Texture,
    /// Account for colour shifts from internal scattering (default false).
    pub nonlinear: bool,
    /// Diffuse Fresnel reflectance of the coating seen from inside, F_dr(1/η).
    fdr_int: f32,
    /// Specular lobe sampling weight w = s̄/(d̄ + s̄).
    specular_sampling_weight: f32,
}

impl Default for Plastic {
    /// Polypropylene in air, ρ = 0.5.
    fn default() -> Self {
        Plastic::new(
            1.49,
            1.000277,
            Texture::gray(0.5),
            Texture::gray(1.0),
            false,
        )
        .expect("default IORs are valid")
    }
}

/// Mitsuba's fit of the diffuse Fresnel reflectance ∫ F(cos θ, η) 2 cos θ d cos θ (Egan &
/// Hilgeman 1973 for η < 1, d'Eon & Irving 2011 otherwise; ≤ 0.6 % error for realistic η).
pub fn fresnel_diffuse_reflectance(eta: f32) -> f32 {
    let inv_eta = 1.0 / eta;
    if eta < 1.0 {
        0.0636 * inv_eta + (eta * (eta * -1.4399 + 0.7099) + 0.6681)
    } else {
        let c = [0.919317, -3.4793, 6.75335, -7.80989, 4.98554, -1.36881];
        c.iter().rev().fold(0.0, |acc, &k| acc * inv_eta + k)
    }
}

/// Specular lobe sampling weight s̄/(d̄ + s̄) from channel means (Mitsuba's).
pub(crate) fn specular_sampling_weight(diffuse: &Texture, specular: &Texture) -> f32 {
    let d_mean = diffuse.mean().element_sum() / 3.0;
    let s_mean = specular.mean().element_sum() / 3.0;
    s_mean / (d_mean + s_mean)
}

impl Plastic {
    /// Lobes: delta and diffuse reflection.
    pub const FLAGS: LobeFlags = LobeFlags::DELTA_REFLECTION.union(LobeFlags::DIFFUSE_REFLECTION);

    /// Plastic with coating IOR `int_ior` in a medium `ext_ior` (positive, finite).
    pub fn new(
        int_ior: f32,
        ext_ior: f32,
        diffuse_reflectance: Texture,
        specular_reflectance: Texture,
        nonlinear: bool,
    ) -> Result<Self, BsdfError> {
        if !(int_ior > 0.0 && ext_ior > 0.0 && int_ior.is_finite() && ext_ior.is_finite()) {
            return Err(BsdfError::InvalidIor { int_ior, ext_ior });
        }
        let eta = int_ior / ext_ior;
        Ok(Plastic {
            eta,
            fdr_int: fresnel_diffuse_reflectance(1.0 / eta),
            specular_sampling_weight: specular_sampling_weight(
                &diffuse_reflectance,
                &specular_reflectance,
            ),
            diffuse_reflectance,
            specular_reflectance,
            nonlinear,
        })
    }

    /// As [`new`](Self::new) with IORs given by name.
    pub fn from_names(
        int_ior: &str,
        ext_ior: &str,
        diffuse_reflectance: Texture,
        specular_reflectance: Texture,
        nonlinear: bool,
    ) -> Result<Self, BsdfError> {
        let (i, e) = (lookup_ior(int_ior)?, lookup_ior(ext_ior)?);
        Self::new(i, e, diffuse_reflectance, specular_reflectance, nonlinear)
    }

    /// Probability of choosing the specular lobe given F_o.
    #[inline]
    fn prob_specular(&self, f_o: f32) -> f32 {
        let w = self.specular_sampling_weight;
        let ps = f_o * w;
        let pd = (1.0 - f_o) * (1.0 - w);
        ps / (ps + pd)
    }

    /// Diffuse lobe f_s (sr⁻¹, no cosine); the delta lobe is invisible here.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3, uv: Vec2, _mode: TransportMode) -> Rgb {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Rgb::ZERO;
        }
        let f_o = fresnel_dielectric(wo.z, self.eta).r;
        let f_i = fresnel_dielectric(wi.z, self.eta).r;
        let rho = self.diffuse_reflectance.eval(uv);
        let denom = if self.nonlinear {
            Rgb::ONE - rho * self.fdr_int
        } else {
            Rgb::splat(1.0 - self.fdr_int)
        };
        rho / denom * ((1.0 - f_o) * (1.0 - f_i) * FRAC_1_PI / (self.eta * self.eta))
    }

    /// Specular (delta) or diffuse lobe by `u_lobe`, cosine-weighted `u` for the diffuse one.
    /// `None` from the back side.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let f_o = fresnel_dielectric(wo.z, self.eta).r;
        let ps = self.prob_specular(f_o);
        if u_lobe < ps {
            let f = self.specular_reflectance.eval(uv) * (f_o / wo.z);
            return Some(BsdfSample {
                wi: reflect(wo),
                f,
                pdf: ps,
                lobe: LobeFlags::DELTA_REFLECTION,
                eta: 1.0,
            });
        }
        let wi = sample_cosine_hemisphere(u);
        let pdf = (1.0 - ps) * pdf_cosine_hemisphere(wi);
        (pdf > 0.0 && wi.z > 0.0).then(|| BsdfSample {
            wi,
            f: self.eval(wo, wi, uv, mode),
            pdf,
            lobe: LobeFlags::DIFFUSE_REFLECTION,
            eta: 1.0,
        })
    }

    /// Density of the diffuse lobe (sr⁻¹): (1 − P_s)·cos θ_i/π.
    #[inline]
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3, _uv: Vec2, _mode: TransportMode) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let f_o = fresnel_dielectric(wo.z, self.eta).r;
        (1.0 - self.prob_specular(f_o)) * pdf_cosine_hemisphere(wi)
    }

    /// The Dirac coefficient F_o·`specular_reflectance`/cos θ_i and the probability P_s of the
    /// specular coating when `wi` is the mirror image of `wo` (see
    /// [`Bsdf::eval_delta`](super::Bsdf::eval_delta)); the diffuse lobe is not a delta.
    pub fn eval_delta_within(
        &self,
        wo: Vec3,
        wi: Vec3,
        uv: Vec2,
        _mode: TransportMode,
        tol: f32,
    ) -> Option<(Rgb, f32, LobeFlags)> {
        if wo.z <= 0.0 || !on_delta_lobe(wi, reflect(wo), tol) {
            return None;
        }
        let f_o = fresnel_dielectric(wo.z, self.eta).r;
        let ps = self.prob_specular(f_o);
        (ps > 0.0).then(|| {
            let f = self.specular_reflectance.eval(uv) * (f_o / wo.z);
            (f, ps, LobeFlags::DELTA_REFLECTION)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::Bsdf;
    use super::*;
    use crate::math::chi2::sidak_alpha;

    const RAD: TransportMode = TransportMode::Radiance;
    const THETAS: [f32; 5] = [0.0, 30.0, 60.0, 85.0, 89.9];

    fn plastic(nonlinear: bool) -> Plastic {
        let rho = Texture::Constant(Rgb::new(0.2, 0.5, 0.8));
        Plastic::new(1.49, 1.000277, rho, Texture::gray(1.0), nonlinear).unwrap()
    }

    #[test]
    fn defaults() {
        let p = Plastic::default();
        assert_eq!(
            p,
            Plastic::from_names("polypropylene", "air", 0.5.into(), 1.0.into(), false).unwrap()
        );
        assert!((p.specular_sampling_weight - 1.0 / 1.5).abs() < 1e-6);
        // Fit vs numerical integration of 2∫F cos: within 1 %.
        for eta in [1.0 / 1.49, 1.49, 1.0 / 1.33, 2.0] {
            let n = 200_000;
            let mut s = 0.0f64;
            for i in 0..n {
                let c = (i as f64 + 0.5) / n as f64;
                s += 2.0 * c * fresnel_dielectric(c as f32, eta).r as f64 / n as f64;
            }
            let fit = fresnel_diffuse_reflectance(eta) as f64;
            assert!((fit - s).abs() < 0.01 * s, "η {eta}: fit {fit} vs {s}");
        }
    }

    #[test]
    fn chi2_consistency_furnace() {
        let alpha = sidak_alpha(0.01, 2 * THETAS.len());
        for (k, nl) in [false, true].into_iter().enumerate() {
            let b = Bsdf::Plastic(plastic(nl));
            for (i, &t) in THETAS.iter().enumerate() {
                let wo = dir(t, 20.0);
                let r = chi2_bsdf(&b, wo, RAD, 60 + (k * 10 + i) as u64);
                assert!(r.passes(alpha), "θ {t}: {r:?}");
                check_consistency(&b, wo, RAD, 5000, 3);
                // Energy: ≤ 1 for a white base.
                let w = Bsdf::Plastic(Plastic::new(1.49, 1.0, 1.0.into(), 1.0.into(), nl).unwrap());
                let (mean, sigma) = furnace(&w, wo, RAD, 100_000, 70 + i as u64, |_| 1.0);
                assert!(mean <= 1.0 + 4.0 * sigma, "θ {t}: {mean} ± {sigma}");
            }
        }
        let b = Bsdf::Plastic(plastic(false));
        assert!(b
            .sample(dir(100.0, 0.0), UV, 0.5, Vec2::splat(0.5), RAD)
            .is_none());
        assert_eq!(b.eval(dir(10.0, 0.0), dir(100.0, 0.0), UV, RAD), Rgb::ZERO);
    }

    #[test]
    fn lobe_probability_matches_mitsuba_weights() {
        let p = plastic(false);
        let b = Bsdf::Plastic(p.clone());
        let w = 1.0 / (1.0 + 0.5);
        for (i, t) in [0.0f32, 70.0, 88.0].into_iter().enumerate() {
            let wo = dir(t, 0.0);
            let f = fresnel_dielectric(wo.z, 1.49 / 1.000277).r as f64;
            let ps = f * w / (f * w + (1.0 - f) * (1.0 - w));
            let n = 100_000;
            let (r, _, _) = lobe_counts_delta(&b, wo, n, 90 + i as u64);
            let sigma = (n as f64 * ps * (1.0 - ps)).sqrt();
            assert!(
                (r as f64 - n as f64 * ps).abs() <= 4.0 * sigma,
                "θ {t}: {r} vs {}",
                n as f64 * ps
            );
        }
    }

    /// Counts (delta, non-delta, none) samples.
    fn lobe_counts_delta(b: &Bsdf, wo: Vec3, n: usize, seed: u64) -> (usize, usize, usize) {
        let mut rng = rng(seed);
        let mut c = (0, 0, 0);
        for _ in 0..n {
            let (ul, u) = rand_u(&mut rng);
            match b.sample(wo, UV, ul, u, RAD) {
                Some(s) if s.lobe.is_delta() => c.0 += 1,
                Some(_) => c.1 += 1,
                None => c.2 += 1,
            }
        }
        c
    }

    /// Mitsuba 3.9.1 values (see [`crate::bsdfs::mitsuba_refs`]).
    #[test]
    fn matches_mitsuba() {
        for &(nl, wo, wi, expect, pdf) in crate::bsdfs::mitsuba_refs::PLASTIC {
            let rho = Texture::Constant(Rgb::new(0.2, 0.5, 0.8));
            let b = Plastic::from_names("polypropylene", "air", rho, 1.0.into(), nl).unwrap();
            let (wo, wi) = (
                Vec3::from_array(wo).normalize(),
                Vec3::from_array(wi).normalize(),
            );
            let v = b.eval(wo, wi, UV, RAD) * wi.z;
            for c in 0..3 {
                assert!(rel_close(v[c], expect[c], 1e-4), "{nl}: {v} vs {expect:?}");
            }
            let p = b.pdf_solid_angle(wo, wi, UV, RAD);
            assert!(rel_close(p, pdf, 1e-4), "{nl}: pdf {p} vs {pdf}");
        }
    }
}
