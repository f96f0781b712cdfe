//! Estimators of the measurement integral I_j = ∫ f_j dµ. Closed set: each integrator is a
//! variant of [`Integrator`], split into driver (in [`crate::render`]), per-path tracer and
//! settings, in a folder named after it.

pub mod bdpt;
pub mod markov;
pub mod mlt;
pub mod path;
pub mod pssmlt;
pub mod volpath;

use crate::loader::{LoadError, Location};
use std::collections::BTreeMap;

/// The integrator a scene file asks for: plugin name and its raw parameters, interpreted when
/// the integrator is constructed (so the CLI can override the name and parameters).
#[derive(Clone, Debug)]
pub struct IntegratorSpec {
    pub name: String,
    /// Parameters as strings (numbers printed in full precision).
    pub params: BTreeMap<String, String>,
    /// Where the `<integrator>` was declared (or the scene's root when absent), for errors.
    pub location: Location,
}

/// A configured estimator.
#[derive(Clone, Debug)]
pub enum Integrator {
    Path(path::settings::PathSettings),
    /// Mitsuba's `volpath` and `volpathmis` (the variant is in the settings).
    VolPath(volpath::settings::VolPathSettings),
    /// Mitsuba 0.6's `bdpt`.
    Bdpt(bdpt::settings::BdptSettings),
    /// Metropolis light transport: primary-sample `pssmlt` (Mitsuba 0.6) and `mmlt`, and
    /// path-space `mlt` (Mitsuba 0.6; the kind is in the settings); rendered by the shared
    /// Markov-chain driver, [`markov::render_mlt`].
    Mlt(pssmlt::settings::MltSettings),
}

impl Integrator {
    /// Builds the integrator named `name` from parameters, rejecting unknown parameters.
    pub fn from_spec(spec: &IntegratorSpec) -> Result<Integrator, LoadError> {
        match spec.name.as_str() {
            "path" => Ok(Integrator::Path(path::settings::PathSettings::from_spec(
                spec,
            )?)),
            "volpath" => Ok(Integrator::VolPath(
                volpath::settings::VolPathSettings::from_spec(
                    spec,
                    volpath::settings::VolPathVariant::VolPath,
                )?,
            )),
            "volpathmis" => Ok(Integrator::VolPath(
                volpath::settings::VolPathSettings::from_spec(
                    spec,
                    volpath::settings::VolPathVariant::VolPathMis,
                )?,
            )),
            "bdpt" => Ok(Integrator::Bdpt(bdpt::settings::BdptSettings::from_spec(
                spec,
            )?)),
            "pssmlt" => Ok(Integrator::Mlt(pssmlt::settings::MltSettings::from_spec(
                spec, false,
            )?)),
            "mmlt" => Ok(Integrator::Mlt(pssmlt::settings::MltSettings::from_spec(
                spec, true,
            )?)),
            "mlt" => Ok(Integrator::Mlt(
                pssmlt::settings::MltSettings::from_spec_path_space(spec)?,
            )),
            other => Err(LoadError::at(
                &spec.location,
                format!(
                    "unknown integrator '{other}' (supported: path, volpath, volpathmis, bdpt, pssmlt, mmlt, mlt)"
                ),
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Integrator::Path(_) => "path",
            Integrator::Bdpt(_) => "bdpt",
            Integrator::Mlt(s) => s.name(),
            Integrator::VolPath(s) => match s.variant {
                volpath::settings::VolPathVariant::VolPath => "volpath",
                volpath::settings::VolPathVariant::VolPathMis => "volpathmis",
            },
        }
    }
}

/// Reads a parameter from a spec, failing with the spec's location on a malformed value.
pub(crate) fn spec_param<T: std::str::FromStr>(
    spec: &IntegratorSpec,
    name: &str,
    default: T,
) -> Result<T, LoadError> {
    match spec.params.get(name) {
        None => Ok(default),
        Some(v) => v.parse::<T>().map_err(|_| {
            LoadError::at(
                &spec.location,
                format!("integrator '{}': bad value '{v}' for '{name}'", spec.name),
            )
        }),
    }
}

/// Fails on any parameter not in `known`.
pub(crate) fn spec_check_known(spec: &IntegratorSpec, known: &[&str]) -> Result<(), LoadError> {
    for k in spec.params.keys() {
        if !known.contains(&k.as_str()) {
            return Err(LoadError::at(
                &spec.location,
                format!(
                    "unknown parameter '{k}' for integrator '{}' (known: {})",
                    spec.name,
                    known.join(", ")
                ),
            ));
        }
    }
    Ok(())
}
