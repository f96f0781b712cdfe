//! `bdpt`: bidirectional path tracing over the volumetric path integral (Veach 1997 ch. 10),
//! with all (s, t) techniques combined by the power heuristic. Split into `settings` (Mitsuba
//! 0.6 parameters) and `tracer` (one sample: subpaths, connections, weights); the driver is
//! [`crate::render`], which routes light-tracing splats to the film.

pub mod settings;
pub mod techniques;
pub mod tracer;
pub mod verify;
