//! Settings of the `path` integrator, with Mitsuba 3's meanings:
//! - `max_depth` (default −1 = unbounded): the longest path, counted in segments from the
//!   camera; 1 = directly visible emission only, 2 = direct illumination, …
//! - `rr_depth` (default 5): the depth from which Russian roulette may end paths.
//! - `hide_emitters` (default false): directly visible emitters appear black.

use crate::integrators::{spec_check_known, spec_param, IntegratorSpec};
use crate::loader::LoadError;

#[derive(Clone, Debug, PartialEq)]
pub struct PathSettings {
    /// Maximum number of path segments; `u32::MAX` when unbounded.
    pub max_depth: u32,
    pub rr_depth: u32,
    pub hide_emitters: bool,
}

impl Default for PathSettings {
    fn default() -> Self {
        PathSettings {
            max_depth: u32::MAX,
            rr_depth: 5,
            hide_emitters: false,
        }
    }
}

/// Converts Mitsuba's depth convention (−1 = unbounded, otherwise ≥ 0) to a bound.
pub fn depth_from_mitsuba(v: i64, what: &str, spec: &IntegratorSpec) -> Result<u32, LoadError> {
    match v {
        -1 => Ok(u32::MAX),
        v if (0..=100_000).contains(&v) => Ok(v as u32),
        v => Err(LoadError::at(
            &spec.location,
            format!(
                "integrator '{}': {what} must be -1 (unbounded) or in 0..=100000, got {v}",
                spec.name
            ),
        )),
    }
}

impl PathSettings {
    pub fn from_spec(spec: &IntegratorSpec) -> Result<Self, LoadError> {
        spec_check_known(spec, &["max_depth", "rr_depth", "hide_emitters"])?;
        let max_depth =
            depth_from_mitsuba(spec_param(spec, "max_depth", -1i64)?, "max_depth", spec)?;
        let rr = spec_param(spec, "rr_depth", 5i64)?;
        if rr < 0 {
            return Err(LoadError::at(
                &spec.location,
                "integrator 'path': rr_depth must be ≥ 0",
            ));
        }
        Ok(PathSettings {
            max_depth,
            rr_depth: rr.min(u32::MAX as i64) as u32,
            hide_emitters: spec_param(spec, "hide_emitters", false)?,
        })
    }
}
