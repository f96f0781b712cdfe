//! Settings of `bdpt`, with Mitsuba 0.6's names and meanings (`bdpt` plugin):
//! - `max_depth` (default −1 = unbounded): the longest path, in segments (1 = emitters seen
//!   directly, 2 = direct illumination), medium vertices included, as for `volpath`.
//! - `rr_depth` (default 5): subpath vertices after which Russian roulette applies.
//! - `light_image` (default true): run the light-tracing techniques (t = 1), splatted to the film.
//! - `sample_direct` (default true): the s = 1 techniques sample the emitter from the camera
//!   vertex (next-event estimation); false connects to the light subpath's first vertex instead.
//!   Mitsuba 0.6's camelCase spellings (`maxDepth`, `rrDepth`, `lightImage`, `sampleDirect`)
//!   are upgraded by the loader.
//! - `force_media_code` (pathspace's own, default false; as for `volpath`): run the general
//!   walks and connections even on a scene without media (otherwise
//!   [`crate::analysis::decisions`] picks the surface-only instance there). Speed only: the
//!   image is the same to the byte.

use crate::integrators::path::settings::depth_from_mitsuba;
use crate::integrators::volpath::settings::MediaLoop;
use crate::integrators::{spec_check_known, spec_param, IntegratorSpec};
use crate::loader::LoadError;

#[derive(Clone, Debug, PartialEq)]
pub struct BdptSettings {
    /// Maximum number of path segments; `u32::MAX` when unbounded.
    pub max_depth: u32,
    pub rr_depth: u32,
    pub light_image: bool,
    pub sample_direct: bool,
    /// Loop instance (surface-only or general); `Auto` until the analysis decides.
    pub media_loop: MediaLoop,
    /// Leave out the s = 0 contributions of paths no other technique builds
    /// ([`crate::mutations::subpaths::only_camera_walks_build`]): set only for `mlt`'s
    /// normalisation, whose chains leave those paths to separate camera walks. Default false.
    pub skip_camera_walk_only: bool,
    /// Shortest path (segments) whose contributions count; 0 or 1 counts every path. The
    /// Metropolis integrators set 3 when `direct_samples` renders the paths of one and two
    /// segments apart ([`crate::integrators::markov::direct`]). Skipping whole path lengths
    /// keeps the MIS weights of the rest exact: all techniques of a path have its length.
    pub min_depth: u32,
}

impl Default for BdptSettings {
    fn default() -> Self {
        BdptSettings {
            max_depth: u32::MAX,
            rr_depth: 5,
            light_image: true,
            sample_direct: true,
            media_loop: MediaLoop::Auto,
            skip_camera_walk_only: false,
            min_depth: 0,
        }
    }
}

/// Subpath length bound when `max_depth` is unbounded: Russian roulette ends paths long before.
pub const UNBOUNDED_VERTICES: usize = 4096;

impl BdptSettings {
    pub fn from_spec(spec: &IntegratorSpec) -> Result<Self, LoadError> {
        spec_check_known(
            spec,
            &[
                "max_depth",
                "rr_depth",
                "light_image",
                "sample_direct",
                "force_media_code",
            ],
        )?;
        let max_depth =
            depth_from_mitsuba(spec_param(spec, "max_depth", -1i64)?, "max_depth", spec)?;
        let rr = spec_param(spec, "rr_depth", 5i64)?;
        if rr < 0 {
            return Err(LoadError::at(
                &spec.location,
                "integrator 'bdpt': rr_depth must be ≥ 0",
            ));
        }
        Ok(BdptSettings {
            max_depth,
            rr_depth: rr.min(u32::MAX as i64) as u32,
            light_image: spec_param(spec, "light_image", true)?,
            sample_direct: spec_param(spec, "sample_direct", true)?,
            media_loop: MediaLoop::from_force(spec_param(spec, "force_media_code", false)?),
            skip_camera_walk_only: false,
            min_depth: 0,
        })
    }

    /// Most vertices of a camera subpath (the camera vertex included).
    pub fn max_camera_vertices(&self) -> usize {
        if self.max_depth == u32::MAX {
            UNBOUNDED_VERTICES
        } else {
            (self.max_depth as usize + 1).min(UNBOUNDED_VERTICES)
        }
    }

    /// Most vertices of a light subpath (the light vertex included).
    pub fn max_light_vertices(&self) -> usize {
        if self.max_depth == u32::MAX {
            UNBOUNDED_VERTICES
        } else {
            (self.max_depth as usize).min(UNBOUNDED_VERTICES)
        }
    }
}
