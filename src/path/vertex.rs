//! Path vertices of the volumetric path integral (Veach 1997 ch. 8; Pauly et al. 2000 for
//! medium vertices) and the per-vertex functions every path-space estimator shares: the
//! scattering factor, the directional densities and their conversion to the area / volume
//! measure, the geometry factor D, and the emitter and sensor densities at path ends.
//!
//! Measures. A surface vertex has density per unit area (m⁻²), a medium vertex per unit
//! volume (m⁻³); a vertex "at infinity" (a ray that escaped towards an environment emitter)
//! has density per unit solid angle (sr⁻¹). Converting a solid-angle density at `x` to the
//! measure of the next vertex `y`: p_A(y) = p_ω · D_y / |x − y|² · P_dist, where D_y = |cos θ_y|
//! (geometric normal) on a surface and 1 in a medium, and P_dist is the free-flight factor of
//! the segment (the probability density of stopping at y, or of passing to the surface y; see
//! [`super::segment`]). Towards a vertex at infinity no conversion applies.
//!
//! Conventions shared with pbrt-v3's BDPT (`bdpt.h`), whose structure this follows:
//! * [`Vertex::f`] is the scattering factor without the cosine: f_s at a surface (with the
//!   shading-normal correction of Veach §5.3 for importance transport), the phase function at
//!   a medium vertex (σ_s is part of the throughput `beta`, from free-flight sampling).
//! * Geometry factors in connections use shading-normal cosines at surface vertices
//!   ([`Vertex::cos_towards`]), geometric cosines in densities.
//! * The camera vertex is not on a surface (D = 1); its direction density is
//!   `PerspectiveCamera::pdf_we`, uniform over the full film. Area-light vertices carry the
//!   emitter's geometric normal in `ng` (for cosines and area densities) and its shading
//!   normal in `frame.n` (for emission and the emitted-direction density, as Mitsuba 3).

use crate::bsdfs::TransportMode;
use crate::math::frame::Frame;
use crate::math::Rgb;
use crate::scene::Scene;
use glam::{Vec2, Vec3};

/// What a vertex is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VertexKind {
    /// The sensor end (lens point).
    Camera,
    /// The emitter end: a point on an area light, a point/spot light, or a point "at
    /// infinity" standing for environment / directional emitters.
    Light,
    /// A scattering point on a surface.
    Surface,
    /// A scattering point inside a participating medium.
    Medium,
}

/// One vertex of a path, with the densities of generating it from either end.
#[derive(Clone, Copy, Debug)]
pub struct Vertex {
    pub kind: VertexKind,
    /// Position (world space). For a vertex at infinity: a point on the disk it was emitted
    /// from (light subpaths) or a point one unit along the escaped ray (camera subpaths).
    pub p: Vec3,
    /// Geometric normal at a surface or area-light vertex; for a vertex at infinity the
    /// direction light travels; zero for camera, medium, point and spot vertices.
    pub ng: Vec3,
    /// Shading frame (surface vertices; `frame.n` the shading normal).
    pub frame: Frame,
    pub uv: Vec2,
    /// Shape index (surface vertices and area-light vertices).
    pub shape: u32,
    /// Emitter index: the light of a light vertex (`None` at infinity after an escaped camera
    /// ray: all infinite emitters at once), or the area emitter on a surface vertex's shape.
    pub emitter: Option<u32>,
    /// Medium: of a medium vertex, the one it is in; of a surface vertex, the medium the path
    /// arrived through (also the medium on both sides unless the shape is a medium transition);
    /// of a light or camera vertex, the medium around it.
    pub medium: Option<u32>,
    /// The vertex scattered through a Dirac lobe (surface), or the light is a delta in position
    /// (point, spot): no connection can be made at it.
    pub delta: bool,
    /// The vertex stands for an emitter at infinity.
    pub infinite: bool,
    /// Throughput of the subpath up to this vertex: the product of f·cos/p and of free-flight
    /// weights; at a light vertex the emitted quantity over its density; 1 at the camera.
    pub beta: Rgb,
    /// Density of this vertex when generated from its subpath's end (area, volume or
    /// solid-angle measure, see the module docs).
    pub pdf_fwd: f32,
    /// Density of this vertex when generated from the other end of the path.
    pub pdf_rev: f32,
    /// Product of the Russian-roulette factors 1/q applied to `beta` before this vertex.
    pub rr_weight: f32,
    /// Free-flight factor of the segment from the previous vertex of the subpath to this one,
    /// for travel in generation order (stopping here).
    pub seg_fwd: f32,
    /// The same for travel in the opposite direction (stopping at the previous vertex).
    pub seg_rev: f32,
}

impl Vertex {
    /// A vertex of the given kind at `p` with everything else empty.
    pub fn new(kind: VertexKind, p: Vec3) -> Vertex {
        Vertex {
            kind,
            p,
            ng: Vec3::ZERO,
            frame: Frame {
                s: Vec3::X,
                t: Vec3::Y,
                n: Vec3::Z,
            },
            uv: Vec2::ZERO,
            shape: u32::MAX,
            emitter: None,
            medium: None,
            delta: false,
            infinite: false,
            beta: Rgb::ONE,
            pdf_fwd: 0.0,
            pdf_rev: 0.0,
            rr_weight: 1.0,
            seg_fwd: 1.0,
            seg_rev: 1.0,
        }
    }

    /// True for vertices with a surface normal (surfaces and area lights): D = |cos|.
    #[inline]
    pub fn is_on_surface(&self) -> bool {
        self.ng != Vec3::ZERO && !self.infinite
    }

    /// True if a connection may be made at this vertex (pbrt's `IsConnectible`): surfaces with a
    /// non-delta lobe, medium vertices, the camera, and lights without a delta direction.
    pub fn is_connectible(&self, scene: &Scene) -> bool {
        match self.kind {
            VertexKind::Camera | VertexKind::Medium => true,
            VertexKind::Light => match self.emitter {
                Some(e) => !scene.emitters[e as usize].is_delta_direction(),
                None => true,
            },
            VertexKind::Surface => scene.bsdfs[scene.shapes[self.shape as usize].bsdf as usize]
                .flags()
                .has_non_delta(),
        }
    }

    /// True for a light-end vertex on a finite emitter that is not a delta light: an area
    /// light's point (a light vertex) or an emitting surface hit by the camera subpath (s = 0).
    /// Such a point can be connected to the lens (technique (1, 1)).
    pub fn is_area_light(&self, scene: &Scene) -> bool {
        if self.infinite {
            return false;
        }
        match self.kind {
            VertexKind::Light => self.emitter.is_some_and(|e| {
                let em = &scene.emitters[e as usize];
                !(em.is_delta_position() || em.is_delta_direction())
            }),
            VertexKind::Surface => self.emitter.is_some(),
            _ => false,
        }
    }

    /// True for a light vertex whose emitter is a delta in position or direction.
    pub fn is_delta_light(&self, scene: &Scene) -> bool {
        self.kind == VertexKind::Light
            && self.emitter.is_some_and(|e| {
                let em = &scene.emitters[e as usize];
                em.is_delta_position() || em.is_delta_direction()
            })
    }

    /// |cos| between the unit direction `w` and the normal used in geometry factors: the
    /// shading normal at a surface vertex, the geometric normal at an area light, 1 elsewhere.
    #[inline]
    pub fn cos_towards(&self, w: Vec3) -> f32 {
        match self.kind {
            VertexKind::Surface => self.frame.n.dot(w).abs(),
            VertexKind::Light if self.is_on_surface() => self.ng.dot(w).abs(),
            _ => 1.0,
        }
    }

    /// The medium a segment leaving this vertex in unit direction `d` travels through.
    #[inline]
    pub fn medium_towards(&self, scene: &Scene, d: Vec3) -> Option<u32> {
        // Only surface and area-light vertices carry a shape.
        if self.shape != u32::MAX {
            let shape = &scene.shapes[self.shape as usize];
            if shape.is_medium_transition() {
                return shape.target_medium(d, self.ng);
            }
        }
        self.medium
    }

    /// Scattering factor at this vertex for light arriving from `prev` and leaving towards
    /// `next` when the path is traced in `mode` (Radiance: `prev` is the camera side). Surface:
    /// f_s(wo = towards prev, wi = towards next) with the shading-normal correction in
    /// importance mode; medium: the phase function value. No cosine. Zero for camera/light.
    pub fn f(&self, scene: &Scene, prev: &Vertex, next: &Vertex, mode: TransportMode) -> Rgb {
        let (Some(wo), Some(wi)) = (self.direction_to(prev), self.direction_to(next)) else {
            return Rgb::ZERO;
        };
        match self.kind {
            VertexKind::Surface => {
                let bsdf = &scene.bsdfs[scene.shapes[self.shape as usize].bsdf as usize];
                let wo_l = self.frame.to_local(wo);
                let wi_l = self.frame.to_local(wi);
                let f = bsdf.eval(wo_l, wi_l, self.uv, mode);
                match mode {
                    TransportMode::Radiance => f,
                    TransportMode::Importance => f * self.shading_correction(wo, wi),
                }
            }
            VertexKind::Medium => {
                let phase = scene.media[self.medium.unwrap_or(0) as usize].phase();
                Rgb::splat(phase.eval(wo, wi))
            }
            _ => Rgb::ZERO,
        }
    }

    /// Veach's adjoint-BSDF correction for shading normals in importance transport:
    /// |wo·n_s||wi·n_g| / (|wo·n_g||wi·n_s|).
    #[inline]
    pub fn shading_correction(&self, wo: Vec3, wi: Vec3) -> f32 {
        let num = wo.dot(self.frame.n).abs() * wi.dot(self.ng).abs();
        let den = wo.dot(self.ng).abs() * wi.dot(self.frame.n).abs();
        if den > 0.0 {
            num / den
        } else {
            0.0
        }
    }

    /// Unit direction from this vertex to `other` (for a vertex at infinity: the direction
    /// towards it), or None when the points coincide.
    #[inline]
    pub fn direction_to(&self, other: &Vertex) -> Option<Vec3> {
        if other.infinite {
            return Some(-other.ng);
        }
        if self.infinite {
            return Some(self.ng);
        }
        let d = other.p - self.p;
        let l2 = d.length_squared();
        if l2 > 0.0 {
            Some(d / l2.sqrt())
        } else {
            None
        }
    }

    /// Angular tolerance (|w − w_lobe|, ≈ radians) for recognising this Dirac vertex's lobe in
    /// the directions to its neighbours `a` and `b` computed from positions: the BSDF's own
    /// [`crate::bsdfs::DELTA_LOBE_TOLERANCE`] plus how far positions can be off the sampled
    /// line, over the distance. A ray leaves a surface from an origin offset by up to
    /// `offset_scale` (`geometry::offset`), so the point it finds at distance r is off the line
    /// from the vertex by an angle of up to offset/r whatever the incidence (the walk puts
    /// points back on the line where it can, `offset::onto_line`, but not at grazing hits);
    /// and coordinates carry a few ULPs of rounding. Counted at both ends (the segment may have
    /// been traced from either) and twice (one null crossing on the way).
    pub fn dirac_tolerance(&self, a: Option<&Vertex>, b: &Vertex) -> f32 {
        use crate::geometry::offset::offset_scale;
        let precision = |p: Vec3| p.abs().max_element() * f32::EPSILON;
        let term = |n: &Vertex| {
            if n.infinite || self.infinite {
                return 0.0;
            }
            let dist = (n.p - self.p).length();
            if dist > 0.0 {
                let off = 2.0 * (offset_scale(self.p) + offset_scale(n.p));
                (off + 4.0 * (precision(self.p) + precision(n.p))) / dist
            } else {
                0.0
            }
        };
        crate::bsdfs::DELTA_LOBE_TOLERANCE + a.map_or(0.0, term) + term(b)
    }

    /// Converts a solid-angle density at this vertex of sampling the direction to `next` into
    /// the measure of `next`, with the segment's free-flight factor `seg`.
    #[inline]
    pub fn convert_density(&self, pdf_solid_angle: f32, next: &Vertex, seg: f32) -> f32 {
        if next.infinite {
            return pdf_solid_angle * seg;
        }
        let d = next.p - self.p;
        let l2 = d.length_squared();
        if !(l2 > 0.0) {
            return 0.0;
        }
        let mut pdf = pdf_solid_angle / l2 * seg;
        if next.is_on_surface() {
            pdf *= next.ng.dot(d).abs() / l2.sqrt();
        }
        pdf
    }

    /// Solid-angle density with which this (surface, medium or camera) vertex samples the
    /// direction towards `next`, having been reached from `prev`, when the sampling subpath is
    /// traced in `mode`. Delta lobes give their discrete lobe probability.
    pub fn pdf_solid_angle(
        &self,
        scene: &Scene,
        prev: Option<&Vertex>,
        next: &Vertex,
        mode: TransportMode,
    ) -> f32 {
        let Some(wn) = self.direction_to(next) else {
            return 0.0;
        };
        match self.kind {
            VertexKind::Camera => scene.camera.pdf_we(self.p, wn).1,
            VertexKind::Surface => {
                let Some(wp) = prev.and_then(|p| self.direction_to(p)) else {
                    return 0.0;
                };
                let bsdf = &scene.bsdfs[scene.shapes[self.shape as usize].bsdf as usize];
                let wo_l = self.frame.to_local(wp);
                let wi_l = self.frame.to_local(wn);
                if self.delta {
                    let tol = self.dirac_tolerance(prev, next);
                    bsdf.eval_delta_within(wo_l, wi_l, self.uv, mode, tol)
                        .map_or(0.0, |(_, prob, _)| prob)
                } else {
                    bsdf.pdf_solid_angle(wo_l, wi_l, self.uv, mode)
                }
            }
            VertexKind::Medium => {
                let Some(wp) = prev.and_then(|p| self.direction_to(p)) else {
                    return 0.0;
                };
                scene.media[self.medium.unwrap_or(0) as usize]
                    .phase()
                    .pdf_solid_angle(wp, wn)
            }
            VertexKind::Light => 0.0,
        }
    }

    /// What the emitter at this vertex sends towards `towards` (the camera side): radiance of
    /// an area emitter or of an emitter at infinity (the sum of all of them for an escaped
    /// camera ray), the radiant intensity of a point or spot light, the irradiance of a
    /// directional light. Zero where no emitter is.
    pub fn emission(&self, scene: &Scene, towards: &Vertex) -> Rgb {
        if !self.infinite && self.kind == VertexKind::Light {
            if let Some(e) = self.emitter {
                let em = &scene.emitters[e as usize];
                if em.is_delta_position() {
                    return self
                        .direction_to(towards)
                        .map_or(Rgb::ZERO, |w| em.intensity(w));
                }
            }
        }
        self.le(scene, towards)
    }

    /// Emitted radiance leaving this vertex towards `towards` (the camera side): area emission
    /// of a surface or area-light vertex, or the sum of all infinite emitters for a vertex at
    /// infinity. Zero for delta lights (reached only by sampling them).
    pub fn le(&self, scene: &Scene, towards: &Vertex) -> Rgb {
        if self.infinite {
            // Light arrives travelling along self.ng; the escaped ray looked along −ng.
            let d = -self.ng;
            return match self.emitter {
                Some(e) => scene.emitters[e as usize].eval_infinite(d),
                None => scene
                    .infinite_emitters
                    .iter()
                    .map(|&e| scene.emitters[e as usize].eval_infinite(d))
                    .fold(Rgb::ZERO, |a, b| a + b),
            };
        }
        let Some(e) = self.emitter else {
            return Rgb::ZERO;
        };
        let Some(w) = self.direction_to(towards) else {
            return Rgb::ZERO;
        };
        scene.emitters[e as usize].eval_area(self.emitter_normal(), self.uv, w)
    }

    /// The normal that decides where an area emitter at this vertex emits and about which its
    /// directions are sampled: the shading normal (`frame.n`) of a surface vertex or of an
    /// area-light vertex (whose frame is set from the sampled shading normal), as Mitsuba 3's
    /// `area` emitter uses `si.sh_frame` in `eval` and `sample_ray`.
    #[inline]
    pub fn emitter_normal(&self) -> Vec3 {
        self.frame.n
    }

    /// Density (in the light subpath's measure of this vertex: area, or solid angle at
    /// infinity) with which light sampling would choose this point as the light end of a path
    /// whose next vertex is `next`: selection probability times position density (pbrt's
    /// `PdfLightOrigin`). For a vertex at infinity: Σ over infinite emitters of selection ×
    /// direction density.
    pub fn pdf_light_origin(&self, scene: &Scene, next: &Vertex) -> f32 {
        let select = scene.emitter_select_pdf();
        if self.infinite {
            let d = -self.ng;
            return match self.emitter {
                Some(e) if scene.emitters[e as usize].is_delta_direction() => select,
                _ => {
                    scene
                        .infinite_emitters
                        .iter()
                        .map(|&e| scene.emitters[e as usize].pdf_infinite_solid_angle(d))
                        .sum::<f32>()
                        * select
                }
            };
        }
        let Some(e) = self.emitter else {
            return 0.0;
        };
        let Some(w) = self.direction_to(next) else {
            return 0.0;
        };
        let (pdf_pos, _) = scene.emitters[e as usize].pdf_le(
            &scene.shapes,
            scene.sphere,
            self.p,
            self.emitter_normal(),
            w,
        );
        select * pdf_pos
    }

    /// Density in `next`'s measure with which this light vertex emits towards `next` (pbrt's
    /// `PdfLight`), with the segment's free-flight factor `seg`. At infinity: the disk density
    /// 1/(πR²) times the cosine at `next`.
    pub fn pdf_light(&self, scene: &Scene, next: &Vertex, seg: f32) -> f32 {
        if self.infinite {
            let r = scene.sphere.radius;
            let mut pdf = seg / (std::f32::consts::PI * r * r);
            if next.is_on_surface() {
                pdf *= next.ng.dot(self.ng).abs();
            }
            return pdf;
        }
        let Some(e) = self.emitter else {
            return 0.0;
        };
        let Some(w) = self.direction_to(next) else {
            return 0.0;
        };
        let (_, pdf_dir) = scene.emitters[e as usize].pdf_le(
            &scene.shapes,
            scene.sphere,
            self.p,
            self.emitter_normal(),
            w,
        );
        self.convert_density(pdf_dir, next, seg)
    }
}

/// Power heuristic weight denominator helper: maps 0 to 1 (pbrt's `remap0`), for density
/// ratios at Dirac vertices.
#[inline]
pub fn remap0(x: f32) -> f32 {
    if x != 0.0 {
        x
    } else {
        1.0
    }
}
