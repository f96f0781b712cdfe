//! `volpath` (and `volpathmis`): unidirectional volumetric path tracing with next-event
//! estimation through index-matched (null) boundaries, MIS (power heuristic) between
//! phase/BSDF sampling and emitter sampling, and Russian roulette — Mitsuba 3's `volpath`
//! semantics (`src/integrators/volpath.cpp`). See [`tracer`] for the estimator and how it
//! differs from Mitsuba's in variance (never in expectation).

pub mod settings;
pub mod tracer;
