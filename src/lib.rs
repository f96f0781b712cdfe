//! pathspace: a CPU renderer for light transport through surfaces and participating media.
//!
//! The data path runs scene file → [`loader`] (Mitsuba 3 XML) → [`scene::Scene`] (geometry, BSDFs,
//! emitters, camera) → an integrator from [`integrators`] → [`film::Film`] → EXR/PNG. See
//! ARCHITECTURE.md for the module map and the rules of dependency between modules.

// `!(x > 0.0)` is used on purpose throughout: unlike `x <= 0.0` it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod bsdfs;
pub mod camera;
pub mod checkpoint;
pub mod converge;
pub mod emitters;
pub mod film;
pub mod geometry;
pub mod integrators;
pub mod loader;
pub mod math;
pub mod media;
#[path = "../mutations/mod.rs"]
pub mod mutations;
pub mod path;
pub mod phase;
pub mod render;
pub mod replay;
pub mod samplers;
pub mod scene;
pub mod spectrum;
pub mod textures;
