//! Markov-chain mutation strategies for path-space Metropolis light transport (Veach 1997, ch. 11;
//! Pauly, Kollig and Keller 2000 for media). Mutations are an open set, so they sit behind one
//! trait; each strategy will live in its own file here (`bidirectional.rs`,
//! `lens_perturbation.rs`, `caustic_perturbation.rs`, `multi_chain_perturbation.rs`,
//! `medium_perturbation.rs`, `lens_subpath.rs`).
//!
//! Rule of dependency: this folder sees paths, samplers and the scene's query interface; it never
//! sees the XML loader or the film.
//!
//! Nothing is implemented yet: the trait below is the contract the path-space MLT issue builds on.

/// What a proposal changed, so the chain can verify (behind the `verify` feature) that vertices
/// outside the range are untouched and can splat only what is new.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChangedRange {
    /// First changed vertex index (camera end = 0).
    pub first: usize,
    /// One past the last changed vertex index.
    pub end: usize,
}

/// A mutation strategy over paths `P` drawing random numbers from samplers `S`.
///
/// The chain accepts a proposal y from x with probability
/// `min(1, f(y)·T(y→x) / (f(x)·T(x→y)))`, so a mutation reports both transition densities in
/// the path-space measure (products of area and volume measures), or their ratio.
pub trait Mutation<P, S> {
    /// Short name used in statistics and logs.
    fn name(&self) -> &'static str;
    /// Whether (and how strongly, 0 = never) this mutation applies to `path`.
    fn suitability(&self, path: &P) -> f32;
    /// Builds a proposal from `current`, or `None` if the mutation cannot be applied.
    fn propose(&mut self, current: &P, sampler: &mut S) -> Option<(P, ChangedRange)>;
    /// T(y→x) / T(x→y) for the proposal `proposed` made from `current`.
    fn transition_ratio(&self, current: &P, proposed: &P) -> f32;
}
