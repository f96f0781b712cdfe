//! The state of a path-space Markov chain: a complete path x̄ = x_0 … x_{n−1} (light end first,
//! camera last, as in [`crate::path`]) with its measurement contribution f_j(x̄) and the film
//! position it lands on (Veach 1997 §11.2: the chain runs over all pixels at once, and each
//! state is splatted at its own film position).
//!
//! `f` is [`crate::path::measure::contribution`]: full-film importance W_e, geometric cosines in
//! G, shading-normal corrections in the scattering factors, Dirac vertices by their
//! coefficients. It is deterministic except through heterogeneous media, where the
//! transmittance is a ratio-tracking estimate drawn from the sampler (a pseudo-marginal chain:
//! the estimate is kept with the state, not recomputed).
//!
//! The path's technique densities ([`MltPath::densities`]) are computed once per path and
//! kept with it: the bidirectional mutation and the large step need them for both T(x→y) and
//! T(y→x), and the current state is the `from` of every proposal made from it. Evaluating the
//! path ([`MltPath::evaluate_for`]) clears them, so code that edits `vertices` must evaluate.

use crate::path::measure::{contribution_for, densities_for, PathDensities};
use crate::path::vertex::{Vertex, VertexKind};
use crate::samplers::{IndependentSampler, Sampler};
use crate::scene::Scene;
use glam::Vec2;

/// A complete path with its contribution.
#[derive(Clone, Debug)]
pub struct MltPath {
    /// x_0 = the light end (a `Light` vertex, or the emitting surface / infinity vertex an
    /// `s = 0` path hit) … x_{n−1} = the `Camera` vertex.
    pub vertices: Vec<Vertex>,
    /// f_j(x̄) with full-film importance (RGB), in f64: f of a path with several vertices
    /// close together in a dense medium (1/r² and σ_s ~ 10⁴ each) exceeds f32's range, and
    /// underflows it along long paths, while the ratios the chain uses are ordinary.
    pub f: glam::DVec3,
    /// Film position (pixels of the full film) of the camera ray x_{n−1} → x_{n−2}.
    pub raster: Vec2,
    /// The vertices' densities from both ends, once computed ([`MltPath::densities`]).
    densities: std::sync::OnceLock<PathDensities>,
}

impl MltPath {
    /// The path through `vertices` with f = 0 and the film position unset, to be evaluated
    /// ([`MltPath::evaluate_for`]) or given its saved f and position.
    pub fn unevaluated(vertices: Vec<Vertex>) -> MltPath {
        MltPath {
            vertices,
            f: glam::DVec3::ZERO,
            raster: Vec2::ZERO,
            densities: std::sync::OnceLock::new(),
        }
    }

    /// The path with its film position set to `raster` (pixels of the full film).
    pub fn at(mut self, raster: Vec2) -> MltPath {
        self.raster = raster;
        self
    }

    /// The path with f set to `f` (a saved chain's, restored without re-evaluation).
    pub fn with_f(mut self, f: glam::DVec3) -> MltPath {
        self.f = f;
        self
    }

    /// Every vertex's density from both ends ([`densities_for`] in the instance `media`
    /// names; deterministic, as the free-flight factors draw no random numbers), computed on
    /// first use and kept.
    /// A chain runs one instance throughout, and both give the same numbers on scenes
    /// without media, so the instance is not part of the key.
    pub fn densities(&self, media: bool, scene: &Scene) -> &PathDensities {
        let d = self.densities.get_or_init(|| {
            densities_for(
                media,
                scene,
                &self.vertices,
                &mut IndependentSampler::new(0),
            )
        });
        #[cfg(feature = "verify")]
        {
            let fresh = densities_for(
                media,
                scene,
                &self.vertices,
                &mut IndependentSampler::new(0),
            );
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert!(
                bits(&fresh.from_light) == bits(&d.from_light)
                    && bits(&fresh.from_camera) == bits(&d.from_camera)
                    && bits(&fresh.light_jacobian) == bits(&d.light_jacobian),
                "verify: the densities kept with a path are stale (its vertices changed \
                 without an evaluation)"
            );
        }
        d
    }

    /// Keeps `d`, already computed on this path's vertices (a sampler that needed them),
    /// as [`MltPath::densities`].
    pub fn keep_densities(&mut self, d: PathDensities) {
        debug_assert_eq!(d.from_light.len(), self.vertices.len());
        self.densities = std::sync::OnceLock::from(d);
    }

    /// The path of technique (s, t) on the given subpaths (`light` from the emitter,
    /// `camera` from the lens, as [`crate::path::walk`] samples them): `light[..s]` followed
    /// by `camera[..t]` reversed, evaluated with [`MltPath::evaluate`]. None when t = 0, the
    /// ends are not a light and the camera, a connection vertex is Dirac, or f is zero (the
    /// connection is occluded, or the path carries no light).
    pub fn from_subpaths(
        scene: &Scene,
        light: &[Vertex],
        camera: &[Vertex],
        s: usize,
        t: usize,
        sampler: &mut impl Sampler,
    ) -> Option<MltPath> {
        if t == 0 || t > camera.len() || s > light.len() || s + t < 2 {
            return None;
        }
        if (s > 0 && light[s - 1].delta && light[s - 1].kind != VertexKind::Light)
            || (s > 0 && camera[t - 1].delta)
        {
            return None;
        }
        let mut vertices: Vec<Vertex> = light[..s].to_vec();
        vertices.extend(camera[..t].iter().rev().copied());
        MltPath::evaluated(true, scene, vertices, sampler)
    }

    /// The path through `vertices` (light end first) with f and the film position evaluated
    /// by the loop instance `media` names ([`MltPath::evaluate_for`]); None when that fails.
    pub fn evaluated(
        media: bool,
        scene: &Scene,
        vertices: Vec<Vertex>,
        sampler: &mut impl Sampler,
    ) -> Option<MltPath> {
        let mut p = MltPath::unevaluated(vertices);
        p.evaluate_for(media, scene, sampler).then_some(p)
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// True for the empty path.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// Number of segments (Mitsuba's path "depth" counts these).
    pub fn segments(&self) -> usize {
        self.vertices.len().saturating_sub(1)
    }

    /// Recomputes `f` and `raster` from the vertices. Returns false (and sets f = 0) when the
    /// path is not a light-to-camera path, lands off the film, or f is zero; true with a NaN,
    /// infinite or negative f, which the caller must check ([`crate::replay::is_valid`]).
    pub fn evaluate(&mut self, scene: &Scene, sampler: &mut impl Sampler) -> bool {
        self.evaluate_for(true, scene, sampler)
    }

    /// [`MltPath::evaluate`] with f_j from the loop instance `media` names (true: general;
    /// false only on scenes without media, where both give the same bytes).
    pub fn evaluate_for(&mut self, media: bool, scene: &Scene, sampler: &mut impl Sampler) -> bool {
        self.f = glam::DVec3::ZERO;
        self.densities = std::sync::OnceLock::new();
        let n = self.vertices.len();
        if n < 2 || self.vertices[n - 1].kind != VertexKind::Camera {
            return false;
        }
        let cam = &self.vertices[n - 1];
        let Some(d) = cam.direction_to(&self.vertices[n - 2]) else {
            return false;
        };
        let Some(raster) = scene.camera.raster_of(cam.p, d) else {
            return false;
        };
        self.raster = raster;
        let f = contribution_for(media, scene, &self.vertices, sampler);
        if f == glam::DVec3::ZERO {
            return false;
        }
        // A NaN, infinite or negative f is kept: the chain quarantines such a proposal
        // (counted, recorded for `pathspace replay`, never accepted or splatted) instead of
        // taking it for a failed build.
        self.f = f;
        true
    }
}
