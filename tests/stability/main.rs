//! The stability suite: small scenes written to break renderers, each rendered with every
//! integrator that applies at a short budget (issue "Hard cases stay numerically stable").
//!
//! Each case asserts (1) no non-finite or negative estimate reached the film
//! (`invalid_samples == 0`, every pixel finite) for every integrator, and (2) agreement with a
//! closed-form value or between integrators (or with an equivalent, tamer scene), within
//! K = 6 standard errors estimated from 16 independent runs (see `harness.rs`). The cases:
//!
//! - `media`: dense fog (σ_t = 10⁴, albedo 0.999), near-vacuum fog (σ_t = 10⁻⁶), one channel of
//!   σ_t exactly 0, HG g = ±0.999, a medium boundary 10⁻⁷ from a wall.
//! - `surfaces`: two surfaces 10⁻⁶ apart, a light touching a wall, index-matched glass
//!   (η = 1, must vanish), η = 4 glass, grazing incidence on a dielectric plane through the
//!   camera, total internal reflection (camera inside glass).
//! - `lights`: a 10⁻⁸-area light of radiance 10⁸, a point light inside a glass sphere.
//! - `geometry`: degenerate triangles (zero area, repeated vertices) in a mesh and in an
//!   emitting mesh, the whole scene 10⁵ units from the origin.
//! - `long_paths`: a furnace at max_depth 1000 matches Le/(1−ρ).

#[path = "../common/mod.rs"]
mod common;

mod harness;

mod geometry;
mod lights;
mod long_paths;
mod media;
mod surfaces;
