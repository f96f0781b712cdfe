//! The measurement contribution f_j(x̄) and the technique densities p_{s,t}(x̄) of a complete
//! path, recomputed from the vertices' positions and local geometry alone (no stored density),
//! as the reference against which the sampler's stored values are checked (Veach 1997 §8.2,
//! §10.2).
//!
//! Conventions (the module docs of [`super`] give f_j):
//! * The camera's importance is normalised over the full film (`PerspectiveCamera::we`) and the
//!   camera end is a surface whose normal is the optical axis (D = cos θ); its direction density
//!   is `pdf_we` (uniform over the film). With this normalisation a camera-subpath technique's
//!   f/p carries the factor W_e·cos θ/pdf_we = 1, the value the pixel estimator uses.
//! * Surface scattering uses radiance-mode f_s(wo = camera side, wi = light side) times the
//!   shading-normal factor |wi·n_s|/|wi·n_g|, with geometric cosines in G; this equals the
//!   path tracer's and the bidirectional estimators' products (Veach §5.3).
//! * A Dirac vertex contributes the coefficients of its Dirac: `Bsdf::eval_delta` gives f and
//!   the lobe probability, which take the place of f_s and the solid-angle density. Its lobe
//!   is recognised in directions from positions to within [`Vertex::dirac_tolerance`] (ray
//!   offsets and rounding), and a lobe sampled from the light side is converted to f_j's
//!   measure by its Jacobian ([`PathDensities::light_in_path_measure`]).
//! * Transmittance and free-flight factors come from [`super::segment::connect`]: exact in
//!   homogeneous media; a ratio-tracking estimate (and a surrogate density) in heterogeneous
//!   ones, where these functions are therefore not deterministic references.
//! * Media policy: [`contribution_in`] and [`densities_in`] are monomorphised on
//!   `const MEDIA: bool` like the walks and connections they use (`false` only for scenes
//!   without media, where both instances give the same numbers); [`contribution`] and
//!   [`densities`] are the general instances, [`contribution_for`] and [`densities_for`]
//!   dispatch once per path on a loop decision.

use super::segment::{connect, SubSegments};
use super::vertex::{Vertex, VertexKind};
use crate::bsdfs::TransportMode;
use crate::integrators::path::tracer::PathCounters;
use crate::math::Rgb;
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::DVec3;

/// Densities of every vertex of a path from both ends, in path order (x_0 = light end).
#[derive(Clone, Debug)]
pub struct PathDensities {
    /// a_k: density of x_k generated from the light side (a_0: the light-origin density), as
    /// the light subpath's walk stores it (a Dirac lobe by its probability).
    pub from_light: Vec<f32>,
    /// b_k: density of x_k generated from the camera side (b_{n−1}: the lens density).
    pub from_camera: Vec<f32>,
    /// J_k: for x_k generated from the light side through a Dirac vertex x_{k−1}, the ratio
    /// |dω_l/dω_c| of that vertex's lobe (1 elsewhere); see [`PathDensities::light_in_path_measure`].
    pub light_jacobian: Vec<f32>,
}

impl PathDensities {
    /// a_k·J_k: the light-side density of x_k in the measure of f_j. A Dirac lobe's
    /// probability is a density with respect to a Dirac in the direction it samples: the
    /// light side samples the camera-side direction ω_c, while f_j (radiance mode, see
    /// [`contribution`]) holds the Dirac in the light-side direction ω_l. The two differ by
    /// |dω_l/dω_c| of the lobe's map (1 for a mirror; η_c²|cos θ_c| / (η_l²|cos θ_l|) for a
    /// refraction about the shading normal, the étendue of Snell's law), which is the ratio
    /// f_rad(ω_c, ω_l) / f_imp(ω_l, ω_c) of the lobe's coefficients in the two modes. Without
    /// it, techniques that sample a refraction from the light side would be given a density in
    /// another measure than f_j's, and p_{s,t} of different techniques could not be added
    /// (BDPT's MIS weights do not care: any weights that sum to one will do).
    #[inline]
    pub fn light_in_path_measure(&self, k: usize) -> f64 {
        self.from_light[k] as f64 * self.light_jacobian[k] as f64
    }

    /// p_{s,t} for t = n − s: Π_{k<s} a_k J_k · Π_{k≥s} b_k in the measure of f_j, in f64
    /// (long paths underflow f32).
    pub fn technique(&self, s: usize) -> f64 {
        let a: f64 = (0..s).map(|k| self.light_in_path_measure(k)).product();
        let b: f64 = self.from_camera[s..].iter().map(|&x| x as f64).product();
        a * b
    }
}

/// |dω_l/dω_c| of the Dirac lobe at `v` between its light-side neighbour `light_side` and
/// camera-side neighbour `camera_side` (see [`PathDensities::light_in_path_measure`]): the
/// ratio of the radiance-mode coefficient f(ω_c → ω_l) to the importance-mode f(ω_l → ω_c).
/// 1 where either is zero (the path's f or density is zero then anyway).
pub fn dirac_jacobian(scene: &Scene, v: &Vertex, light_side: &Vertex, camera_side: &Vertex) -> f32 {
    let (Some(wc), Some(wl)) = (v.direction_to(camera_side), v.direction_to(light_side)) else {
        return 1.0;
    };
    let bsdf = &scene.bsdfs[scene.shapes[v.shape as usize].bsdf as usize];
    let (wc_l, wl_l) = (v.frame.to_local(wc), v.frame.to_local(wl));
    let tol = v.dirac_tolerance(Some(light_side), camera_side);
    let rad = bsdf.eval_delta_within(wc_l, wl_l, v.uv, TransportMode::Radiance, tol);
    let imp = bsdf.eval_delta_within(wl_l, wc_l, v.uv, TransportMode::Importance, tol);
    match (rad, imp) {
        (Some((fr, _, _)), Some((fi, _, _))) => {
            let (r, i) = (fr.x + fr.y + fr.z, fi.x + fi.y + fi.z);
            if r > 0.0 && i > 0.0 && (r / i).is_finite() {
                r / i
            } else {
                1.0
            }
        }
        _ => 1.0,
    }
}

/// Segment transport (τ, free-flight factor towards `b`, towards `a`) between path vertices.
fn segment<const MEDIA: bool>(
    scene: &Scene,
    a: &Vertex,
    b: &Vertex,
    sampler: &mut impl Sampler,
) -> (Rgb, f32, f32) {
    let mut segs = SubSegments::default();
    let mut pc = PathCounters::default();
    let c = connect::<MEDIA>(scene, a, b, &mut segs, sampler, &mut pc);
    (c.tr, c.fwd, c.rev)
}

/// D at a vertex towards unit direction `w`: |cos| with the geometric normal on surfaces and
/// area lights, with the optical axis at the camera, 1 elsewhere.
fn d_factor(scene: &Scene, v: &Vertex, w: glam::Vec3) -> f32 {
    match v.kind {
        VertexKind::Camera => scene.camera.forward().dot(w).abs(),
        _ if v.is_on_surface() => v.ng.dot(w).abs(),
        _ => 1.0,
    }
}

/// f_j(x̄) for `path` (x_0 = light end … x_{n−1} = camera), full-film importance, in f64
/// (products along long paths underflow f32). The general instance of [`contribution_in`].
pub fn contribution(scene: &Scene, path: &[Vertex], sampler: &mut impl Sampler) -> DVec3 {
    contribution_in::<true>(scene, path, sampler)
}

/// [`contribution_in`] in the instance `media` names (true: the general one).
pub fn contribution_for(
    media: bool,
    scene: &Scene,
    path: &[Vertex],
    sampler: &mut impl Sampler,
) -> DVec3 {
    if media {
        contribution_in::<true>(scene, path, sampler)
    } else {
        contribution_in::<false>(scene, path, sampler)
    }
}

/// [`contribution`] in one loop instance (`MEDIA = false` only without media).
pub fn contribution_in<const MEDIA: bool>(
    scene: &Scene,
    path: &[Vertex],
    sampler: &mut impl Sampler,
) -> DVec3 {
    let n = path.len();
    if n < 2 {
        return DVec3::ZERO;
    }
    let mut f = path[0].emission(scene, &path[1]).as_dvec3();
    for k in 0..n - 1 {
        let (a, b) = (&path[k], &path[k + 1]);
        let Some(w) = a.direction_to(b) else {
            return DVec3::ZERO;
        };
        let (tr, _, _) = segment::<MEDIA>(scene, a, b, sampler);
        let g = if a.infinite {
            d_factor(scene, b, w)
        } else {
            d_factor(scene, a, w) * d_factor(scene, b, w) / (b.p - a.p).length_squared()
        };
        f *= (tr * g).as_dvec3();
    }
    for k in 1..n - 1 {
        let v = &path[k];
        let (light_side, camera_side) = (&path[k - 1], &path[k + 1]);
        let (Some(wo), Some(wi)) = (v.direction_to(camera_side), v.direction_to(light_side)) else {
            return DVec3::ZERO;
        };
        let rho = match v.kind {
            VertexKind::Surface => {
                let bsdf = &scene.bsdfs[scene.shapes[v.shape as usize].bsdf as usize];
                let (wo_l, wi_l) = (v.frame.to_local(wo), v.frame.to_local(wi));
                let fs = if v.delta {
                    let tol = v.dirac_tolerance(Some(light_side), camera_side);
                    bsdf.eval_delta_within(wo_l, wi_l, v.uv, TransportMode::Radiance, tol)
                        .map_or(Rgb::ZERO, |(f, _, _)| f)
                } else {
                    bsdf.eval(wo_l, wi_l, v.uv, TransportMode::Radiance)
                };
                let cg = wi.dot(v.ng).abs();
                if cg == 0.0 {
                    return DVec3::ZERO;
                }
                fs * (wi.dot(v.frame.n).abs() / cg)
            }
            VertexKind::Medium => {
                let m = &scene.media[v.medium.unwrap_or(0) as usize];
                m.sigma_s_at(v.p) * m.phase().eval(wo, wi)
            }
            _ => return DVec3::ZERO,
        };
        f *= rho.as_dvec3();
    }
    let cam = &path[n - 1];
    let prev = &path[n - 2];
    let Some(d) = cam.direction_to(prev) else {
        return DVec3::ZERO;
    };
    let we = scene.camera.we(cam.p, d).map_or(0.0, |(we, _)| we);
    f * we as f64
}

/// Every vertex's density from both ends, recomputed from the geometry. The general instance
/// of [`densities_in`].
pub fn densities(scene: &Scene, path: &[Vertex], sampler: &mut impl Sampler) -> PathDensities {
    densities_in::<true>(scene, path, sampler)
}

/// [`densities_in`] in the instance `media` names (true: the general one).
pub fn densities_for(
    media: bool,
    scene: &Scene,
    path: &[Vertex],
    sampler: &mut impl Sampler,
) -> PathDensities {
    if media {
        densities_in::<true>(scene, path, sampler)
    } else {
        densities_in::<false>(scene, path, sampler)
    }
}

/// [`densities`] in one loop instance (`MEDIA = false` only without media).
pub fn densities_in<const MEDIA: bool>(
    scene: &Scene,
    path: &[Vertex],
    sampler: &mut impl Sampler,
) -> PathDensities {
    let n = path.len();
    let mut a = vec![0.0f32; n];
    let mut b = vec![0.0f32; n];
    let mut j = vec![1.0f32; n];
    if n < 2 {
        return PathDensities {
            from_light: a,
            from_camera: b,
            light_jacobian: j,
        };
    }
    a[0] = path[0].pdf_light_origin(scene, &path[1]);
    // One trace per edge gives both directions' free-flight factors; rev[k] is the edge
    // x_k – x_{k+1}'s factor for travel towards x_k.
    let mut rev = vec![0.0f32; n - 1];
    for k in 1..n {
        let (_, fwd, r) = segment::<MEDIA>(scene, &path[k - 1], &path[k], sampler);
        rev[k - 1] = r;
        a[k] = if k == 1 {
            path[0].pdf_light(scene, &path[1], fwd)
        } else {
            let pdf = path[k - 1].pdf_solid_angle(
                scene,
                Some(&path[k - 2]),
                &path[k],
                TransportMode::Importance,
            );
            if path[k - 1].delta && path[k - 1].kind == VertexKind::Surface {
                j[k] = dirac_jacobian(scene, &path[k - 1], &path[k - 2], &path[k]);
            }
            path[k - 1].convert_density(pdf, &path[k], fwd)
        };
    }
    let lens = scene.camera.lens_area();
    b[n - 1] = if lens > 0.0 { 1.0 / lens } else { 1.0 };
    for k in (0..n - 1).rev() {
        let prev = if k + 2 < n { Some(&path[k + 2]) } else { None };
        let pdf = path[k + 1].pdf_solid_angle(scene, prev, &path[k], TransportMode::Radiance);
        b[k] = path[k + 1].convert_density(pdf, &path[k], rev[k]);
    }
    PathDensities {
        from_light: a,
        from_camera: b,
        light_jacobian: j,
    }
}
