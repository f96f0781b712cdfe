//! Markov-chain mutation strategies for path-space Metropolis light transport (Veach 1997, ch. 11;
//! Pauly, Kollig and Keller 2000 for media; Jakob 2013 and Mitsuba 0.6's `mlt` mutators for the
//! interface). Mutations are an open set, so they sit behind one trait, [`Mutation`]; each
//! strategy lives in its own file here (`bidirectional.rs`, `lens_perturbation.rs`,
//! `caustic_perturbation.rs`, `multi_chain_perturbation.rs`, `medium_perturbation.rs`,
//! `lens_subpath.rs`). The chain that selects among them, accepts and splats is the `mlt`
//! integrator's, not this folder's.
//!
//! The state of the chain is an [`MltPath`] ([`path`]): the complete path x̄ = x_0 … x_{n−1}
//! (light end first, as in [`crate::path`]) with its measurement contribution f_j(x̄) and its
//! film position. A mutation proposes y from x and states the transition density T(x→y) in the
//! path-space measure of the vertices it changed (products of area, volume and, for vertices at
//! infinity, solid-angle measures); unchanged vertices cancel in T(y→x)/T(x→y) and are left out
//! of both. The chain accepts with a = min(1, f*(y)·T(y→x) / (f*(x)·T(x→y))).
//!
//! Rule of dependency: this folder sees paths, samplers and the scene's query interface; it never
//! sees the XML loader or the film.

pub mod bidirectional;
pub mod caustic_perturbation;
pub mod lens_perturbation;
pub mod lens_subpath;
pub mod medium_perturbation;
pub mod multi_chain_perturbation;
pub mod path;
pub mod perturb_common;
pub mod subpaths;

pub use path::MltPath;

use crate::path::walk::WalkLimits;
use crate::samplers::IndependentSampler;
use crate::scene::Scene;

/// The random numbers of a chain: one PCG stream per chain, seeded from (user seed, chain
/// index). Mutations draw from it and never own one.
pub type ChainSampler = IndependentSampler;

/// What a proposal changed, so the chain can verify (behind the `verify` feature) that vertices
/// outside the range are untouched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChangedRange {
    /// First changed vertex index of the proposed path (light end = 0).
    pub first: usize,
    /// One past the last changed vertex index of the proposed path.
    pub end: usize,
}

/// Everything a mutation needs to know of a proposal it made, so that T(x→y) and the reverse
/// T(y→x) can be evaluated for this move (Mitsuba 0.6's `MutationRecord`). The move replaced
/// the current path's vertices `first .. end_current` by the proposed path's vertices
/// `first .. end_proposed` (a perturbation keeps the count; a bidirectional mutation may change
/// it); vertices before `first` are identical, and the current path's vertices from
/// `end_current` on are the proposed path's from `end_proposed` on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MutationRecord {
    /// The mutation's [`Mutation::name`].
    pub mutation: &'static str,
    /// First replaced vertex (light end = 0).
    pub first: usize,
    /// One past the last replaced vertex of the current path.
    pub end_current: usize,
    /// One past the last new vertex of the proposed path.
    pub end_proposed: usize,
    /// Mutation-specific detail of the move that T needs and the vertices do not show (for
    /// example the number of vertices sampled from the light side); 0 where unused.
    pub detail: u32,
}

impl MutationRecord {
    /// The changed vertices of the proposed path.
    pub fn changed(&self) -> ChangedRange {
        ChangedRange {
            first: self.first,
            end: self.end_proposed,
        }
    }

    /// The record of the reverse move (from the proposal back to the current path), with the
    /// same `detail`; a mutation whose detail is not symmetric overrides
    /// [`Mutation::reverse_record`].
    pub fn reversed(&self) -> MutationRecord {
        MutationRecord {
            end_current: self.end_proposed,
            end_proposed: self.end_current,
            ..*self
        }
    }
}

/// What every mutation may read: the scene, the chain's path-length limits and the loop
/// instance.
#[derive(Clone, Copy)]
pub struct MutationContext<'a> {
    pub scene: &'a Scene,
    /// Longest path the chain may hold (Mitsuba's `max_depth`; −1 = unbounded) as vertex limits.
    pub limits: WalkLimits,
    /// The loop instance decided at load time (issue 10): true runs the general walks,
    /// connections and f_j; false (only on a scene without media) their surface-only
    /// instances, dispatched once per proposal (the bidirectional mutation's regeneration,
    /// every evaluation of f_j and of the densities). Both give the same bytes there.
    pub media: bool,
    /// The chain's target leaves out the paths only a camera walk builds (f* = 0 there):
    /// `mlt`'s `camera_walks` ([`crate::integrators::mlt::camera_walks`]).
    pub camera_walk_paths_apart: bool,
    /// Two-stage MLT's map: the chain's target is f*/P at the path's film position
    /// ([`crate::integrators::markov::importance`]); None: f*.
    pub importance: Option<&'a crate::integrators::markov::importance::ImportanceMap>,
    /// The shortest path (segments) that is a state of the chain: 3 when `direct_samples`
    /// renders the paths of one and two segments apart
    /// ([`crate::integrators::markov::direct`]; f* = 0 below it), else 1.
    pub min_segments: usize,
}

/// A mutation strategy over paths (Veach 1997 §11.4; Mitsuba 0.6 `MutatorBase`).
///
/// Contract, which the chain and the tests rely on:
/// * `propose` draws only from `sampler` and returns a proposed path whose `f` and `raster`
///   are evaluated ([`MltPath::evaluate`]); `None` when the mutation produced nothing (counted
///   by the chain as a rejection with T = 0).
/// * `pdf_transition(x, y, rec)` is T(x→y) for the move `rec` that made y from x, in the
///   measure of the vertices `rec` changed; `pdf_transition(y, x, &rec.reversed(..))` is the
///   reverse move's. Both are finite and ≥ 0; 0 means the move is impossible.
pub trait Mutation: Send + Sync {
    /// Short name used in statistics, logs and the integrator's parameters.
    fn name(&self) -> &'static str;
    /// Whether (and how strongly, 0 = never) this mutation applies to `path`; the chain selects
    /// among mutations in proportion to weight × suitability and includes the selection
    /// probabilities of both states in the acceptance ratio.
    fn suitability(&self, ctx: &MutationContext, path: &MltPath) -> f32;
    /// Builds a proposal from `current`.
    fn propose(
        &self,
        ctx: &MutationContext,
        current: &MltPath,
        sampler: &mut ChainSampler,
    ) -> Option<(MltPath, MutationRecord)>;
    /// T(from→to) for the move described by `rec` (see the trait's contract).
    fn pdf_transition(
        &self,
        ctx: &MutationContext,
        from: &MltPath,
        to: &MltPath,
        rec: &MutationRecord,
    ) -> f64;
    /// The record of the reverse move (from `proposed` back to `current`).
    fn reverse_record(
        &self,
        current: &MltPath,
        proposed: &MltPath,
        rec: &MutationRecord,
    ) -> MutationRecord {
        let _ = (current, proposed);
        rec.reversed()
    }
}
