//! `path`: unidirectional path tracing with next-event estimation, MIS (power heuristic) between
//! BSDF sampling and emitter sampling, and Russian roulette (Mitsuba 3 semantics and defaults).

pub mod settings;
pub mod tracer;
