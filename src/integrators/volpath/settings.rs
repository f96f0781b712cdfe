//! Settings of `volpath` / `volpathmis`, with Mitsuba 3's meanings:
//! - `max_depth` (default −1 = unbounded): the longest path in *real* interactions (surface
//!   scattering and medium scattering both count; crossing a null/index-matched boundary or a
//!   thin dielectric's straight transmission does not, as in Mitsuba's volpath), so 1 =
//!   directly visible emission only.
//! - `rr_depth` (default 5): Russian roulette once more than `rr_depth` interactions happened.
//! - `hide_emitters` (default false): emitters seen before any real interaction are black.
//! - `force_media_code` (pathspace's own, default false): run the general loop even on a scene
//!   without media (otherwise [`crate::analysis::decisions`] picks the surface-only instance
//!   there). Not a Mitsuba parameter; it changes speed only, never the expectation.

use crate::integrators::path::settings::depth_from_mitsuba;
use crate::integrators::{spec_check_known, spec_param, IntegratorSpec};
use crate::loader::LoadError;

/// Which of Mitsuba's two volumetric path tracers was asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VolPathVariant {
    /// `volpath`: MIS weights from the direction densities only.
    VolPath,
    /// `volpathmis`: MIS weights also include the free-flight pass probabilities of the
    /// homogeneous segments between the scattering event and the emitter (see
    /// [`super::tracer`]).
    VolPathMis,
}

/// Which instance of the loop runs (see [`super::tracer`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MediaLoop {
    /// Not decided yet: the render driver asks [`crate::analysis::specialise`]; a tracer
    /// called with it runs the general loop.
    #[default]
    Auto,
    /// Free-flight sampling and transmittance compiled out; chosen by the analysis only for
    /// scenes without media (the tracer falls back to the general loop otherwise).
    SurfaceOnly,
    /// The loop with medium code.
    General,
}

impl MediaLoop {
    /// The undecided loop, or the general one when `force_media_code` asks for it.
    pub fn from_force(force_media_code: bool) -> MediaLoop {
        if force_media_code {
            MediaLoop::General
        } else {
            MediaLoop::Auto
        }
    }

    /// Whether the instance with medium code runs on `scene`: always, except `SurfaceOnly`
    /// on a scene without media. The media check guards against a hand-made `SurfaceOnly`
    /// on a scene with media, which would silently drop them.
    #[inline]
    pub fn runs_media_code(self, scene: &crate::scene::Scene) -> bool {
        self != MediaLoop::SurfaceOnly || scene.has_media()
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct VolPathSettings {
    /// Maximum number of real interactions + 1; `u32::MAX` when unbounded.
    pub max_depth: u32,
    pub rr_depth: u32,
    pub hide_emitters: bool,
    pub variant: VolPathVariant,
    pub media_loop: MediaLoop,
    /// Shortest path (segments) whose contributions count; 0 or 1 counts every path. Set to
    /// 3 by `pssmlt` (`bidirectional` false) when `direct_samples` renders the paths of one
    /// and two segments apart ([`crate::integrators::markov::direct`]).
    pub min_depth: u32,
}

impl Default for VolPathSettings {
    fn default() -> Self {
        VolPathSettings {
            max_depth: u32::MAX,
            rr_depth: 5,
            hide_emitters: false,
            variant: VolPathVariant::VolPath,
            media_loop: MediaLoop::Auto,
            min_depth: 0,
        }
    }
}

impl VolPathSettings {
    pub fn from_spec(spec: &IntegratorSpec, variant: VolPathVariant) -> Result<Self, LoadError> {
        spec_check_known(
            spec,
            &["max_depth", "rr_depth", "hide_emitters", "force_media_code"],
        )?;
        let max_depth =
            depth_from_mitsuba(spec_param(spec, "max_depth", -1i64)?, "max_depth", spec)?;
        let rr = spec_param(spec, "rr_depth", 5i64)?;
        if rr < 0 {
            return Err(LoadError::at(
                &spec.location,
                format!("integrator '{}': rr_depth must be ≥ 0", spec.name),
            ));
        }
        Ok(VolPathSettings {
            max_depth,
            rr_depth: rr.min(u32::MAX as i64) as u32,
            hide_emitters: spec_param(spec, "hide_emitters", false)?,
            variant,
            media_loop: MediaLoop::from_force(spec_param(spec, "force_media_code", false)?),
            min_depth: 0,
        })
    }
}
