//! One Markov chain of path-space MLT (Veach 1997 §11.3–11.5): the state is an [`MltPath`];
//! each step is a large step with probability `p_large` ([`super::large_step`], T = p_L(y))
//! or else a mutation i chosen with probability q_i(x) = w_i·s_i(x) / Σ_j w_j·s_j(x)
//! (weight × suitability), and is accepted with
//!
//! a = min(1, f*(y)·q_i(y)·T_i(y→x) / (f*(x)·q_i(x)·T_i(x→y))),
//!
//! f* = luminance of W·H·f (zero off the crop window), divided by the two-stage map's P at
//! the path's film position when `two_stage` is on. Every step splats both states by
//! expected value ([`crate::integrators::markov::chain::splat_expected`]). A proposal with T or
//! f zero, negative or not finite is rejected and counted per mutation
//! ([`crate::integrators::markov::MutationStats`]); one whose contribution f is NaN,
//! infinite or negative (or hit by the fault-injection hook, `Kernel::fault`) is also kept in
//! `PathChain::invalid` for the driver's quarantine records
//! ([`crate::integrators::markov::quarantine`]).
//!
//! Behind the `verify` feature every accepted proposal is re-evaluated from scratch
//! (f_j from [`crate::path::measure::contribution`], T recomputed) and the vertices outside the
//! move's [`MutationRecord`] range are checked to be the current path's.

use super::camera_walks::{camera_walk, WalkRegion};
use super::large_step::{state_value, LargeStep};
use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::markov::chain::{splat_expected, ChainStats, SplatSink};
use crate::integrators::markov::quarantine::{path_fault, path_proposal, InvalidProposal};
use crate::integrators::markov::MutationStats;
use crate::integrators::path::tracer::PathCounters;
use crate::mutations::subpaths::only_camera_walks_build;
use crate::mutations::{ChainSampler, MltPath, Mutation, MutationContext};
use crate::path::walk::WalkScratch;
use crate::samplers::Sampler;

/// The chain's state with its cached figures (saved whole by [`super::saved`]).
#[derive(Clone)]
pub struct State {
    pub path: MltPath,
    /// f* (0 for an invalid start: the first valid proposal is then accepted).
    pub f_star: f64,
    /// The state's splat divided by f* (unit luminance); None when f* = 0.
    pub(super) splats: Option<Splat>,
    /// p_L(path), computed when a large step first needs it.
    pub(super) p_large: Option<f64>,
}

impl State {
    pub fn new(ctx: &MutationContext, path: Option<MltPath>) -> State {
        let (path, value) = match path {
            Some(p) => {
                // Paths left to the camera walks, or to the direct pass (too short), are no
                // states of the chain (f* = 0).
                let apart = p.vertices.len() < ctx.min_segments + 1
                    || ctx.camera_walk_paths_apart
                        && only_camera_walks_build(ctx.scene, &p.vertices);
                let v = if apart {
                    None
                } else {
                    state_value(ctx.scene, &p)
                };
                (p, v)
            }
            None => (MltPath::unevaluated(Vec::new()), None),
        };
        // An invalid contribution (a negative channel may still have positive luminance)
        // is no state to be in.
        let value = value.filter(|&v| crate::math::is_valid_f64(v));
        let f_star = value.map_or(0.0, crate::math::luminance_f64);
        // Two-stage: the target is f*/P; the splat below, value/(f*/P), carries P back.
        let f_star = match ctx.importance {
            Some(m) => f_star / m.brightness(path.raster) as f64,
            None => f_star,
        };
        let f_star = if f_star.is_finite() && f_star > 0.0 {
            f_star
        } else {
            0.0
        };
        // Stored divided by f* (computed in f64): f* of a long path in a dense medium can be
        // so small that a/f* overflows f32 and 0·∞ = NaN would reach the film.
        let splats = match value {
            Some(v) if f_star > 0.0 => {
                let k = |c: f64| (c / f_star) as f32;
                Some(Splat {
                    raster: path.raster,
                    value: crate::math::Rgb::new(k(v.x), k(v.y), k(v.z)),
                })
            }
            _ => None,
        };
        State {
            path,
            f_star,
            splats,
            p_large: None,
        }
    }
}

/// A path-space chain. Cloned for a cancelled round's checkpoint and saved bit for bit by
/// [`super::saved`].
#[derive(Clone)]
pub struct PathChain {
    pub state: State,
    pub sampler: ChainSampler,
    pub stats: ChainStats,
    /// Index 0: the large step; then the enabled mutations in registry order.
    pub per_mutation: Vec<MutationStats>,
    /// The last proposal quarantined for an invalid contribution, until the driver takes it.
    pub invalid: Option<InvalidProposal>,
}

/// What the chain runs: the context, the large step and the enabled mutations with weights.
pub struct Kernel<'a> {
    pub ctx: MutationContext<'a>,
    pub large: LargeStep,
    pub p_large: f64,
    pub mutations: &'a [(Box<dyn Mutation>, f32)],
    /// Fault-injection threshold ([`crate::integrators::markov::quarantine::path_fault`]).
    pub fault: Option<f32>,
    /// `camera_walks`: Some(1/b) runs one camera walk per step ([`super::camera_walks`]; its
    /// counters are the last of `PathChain::per_mutation`); 0 before b is known.
    pub walk_scale: Option<f64>,
    /// Where the walks can find a path ([`super::camera_walks::WalkRegion`]; None: anywhere).
    pub walk_region: Option<WalkRegion>,
}

/// w_i·s_i(x) of every mutation (non-finite or negative values count as 0) and their sum:
/// mutation i is selected with probability q_i(x) = w_i·s_i(x) / Σ.
pub fn selection_weights(ws: impl Iterator<Item = f64>) -> (Weights, f64) {
    let mut w = Weights {
        w: [0.0; MAX_MUTATIONS],
        n: 0,
    };
    for s in ws {
        debug_assert!(w.n < MAX_MUTATIONS, "more than {MAX_MUTATIONS} mutations");
        w.w[w.n] = if s.is_finite() && s > 0.0 { s } else { 0.0 };
        w.n += 1;
    }
    let total = w.iter().sum();
    (w, total)
}

/// Most mutations a chain selects among (the registry has
/// [`crate::integrators::pssmlt::settings::PATH_MUTATION_NAMES`]'s 6).
pub const MAX_MUTATIONS: usize = 8;
const _: () =
    assert!(crate::integrators::pssmlt::settings::PATH_MUTATION_NAMES.len() <= MAX_MUTATIONS);

/// Selection weights of a state, held without allocating (one set per proposal and state).
#[derive(Clone, Copy, Debug)]
pub struct Weights {
    w: [f64; MAX_MUTATIONS],
    n: usize,
}

impl std::ops::Deref for Weights {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.w[..self.n]
    }
}

/// The mutation selected by uniform `u` ∈ [0, 1) from weights `q` with sum `total` > 0.
pub fn select(q: &[f64], total: f64, u: f64) -> usize {
    let mut x = u * total;
    let mut last = 0;
    for (k, &w) in q.iter().enumerate() {
        if w > 0.0 {
            last = k;
            x -= w;
            if x < 0.0 {
                return k;
            }
        }
    }
    last
}

/// The Metropolis–Hastings ratio f*(y)·T(y→x) / (f*(x)·T(x→y)), T including the selection
/// probabilities, or why the proposal is rejected.
///
/// The ratio is formed in log space: on paths of hundreds of vertices f* and T are each far
/// outside f64's range of products (a large step of 1000 segments in the ρ = 0.98 furnace has
/// T ≈ 2^−992 · Π p ≈ 10⁻³⁰⁰), so f*(x)·T(x→y) can underflow to 0 while the ratio is ordinary.
pub fn classify(f_x: f64, f_y: f64, t_xy: f64, t_yx: f64) -> Outcome {
    if !t_xy.is_finite() || !t_yx.is_finite() || !f_y.is_finite() {
        return Outcome::NonFinite;
    }
    if t_xy < 0.0 || t_yx < 0.0 {
        return Outcome::NegativeT;
    }
    if f_y <= 0.0 {
        return Outcome::ZeroF;
    }
    if t_xy == 0.0 || (t_yx == 0.0 && f_x > 0.0) {
        return Outcome::ZeroT;
    }
    if f_x <= 0.0 {
        return Outcome::Ratio(1.0);
    }
    // All four are positive and finite here, so their logarithms are finite.
    let r = (f_y.ln() + t_yx.ln() - f_x.ln() - t_xy.ln()).exp();
    if r.is_finite() {
        Outcome::Ratio(r)
    } else {
        Outcome::NonFinite
    }
}

/// How a proposal ended (for the per-mutation counters).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// The mutation built no proposal.
    Failed,
    /// T(x→y) or T(y→x) is 0.
    ZeroT,
    NegativeT,
    /// T, f or the ratio is NaN or infinite.
    NonFinite,
    /// f*(y) = 0 (off the crop window).
    ZeroF,
    /// The ratio; the acceptance is min(1, ratio).
    Ratio(f64),
}

impl Kernel<'_> {
    /// w_i·s_i(x) for every mutation, and their sum.
    fn selection(&self, path: &MltPath) -> (Weights, f64) {
        selection_weights(
            self.mutations
                .iter()
                .map(|(m, w)| m.suitability(&self.ctx, path) as f64 * *w as f64),
        )
    }

    /// The quarantine of proposal `y` made by `mutation`: applies the fault hook, and if f is
    /// NaN, infinite or negative keeps the proposal in `chain.invalid` and returns true.
    fn quarantine(&self, chain: &mut PathChain, y: &mut MltPath, mutation: &str) -> bool {
        if path_fault(self.fault, y.raster) {
            y.f = glam::DVec3::splat(f64::NAN);
        }
        let bad = !crate::math::is_valid_f64(y.f);
        if bad {
            chain.invalid = Some(path_proposal(mutation, y));
        }
        bad
    }

    /// One step of `chain`.
    pub fn step<S: SplatSink>(
        &self,
        chain: &mut PathChain,
        counters: &mut PathCounters,
        sink: &mut S,
    ) {
        let large = (chain.sampler.next_1d() as f64) < self.p_large || self.mutations.is_empty();
        let (index, outcome, proposal) = if large {
            chain.stats.large_proposed += 1;
            let mut scratch = WalkScratch::default();
            match self.large.sample_for(
                self.ctx.media,
                self.ctx.scene,
                &mut chain.sampler,
                counters,
                &mut scratch,
            ) {
                None => (0, Outcome::Failed, None),
                Some(mut y) => {
                    let bad = self.quarantine(chain, &mut y, "large_step");
                    let mut s_y = State::new(&self.ctx, Some(y));
                    let t_xy = self
                        .large
                        .pdf_for(self.ctx.media, self.ctx.scene, &s_y.path);
                    s_y.p_large = Some(t_xy);
                    let t_yx = if chain.state.f_star > 0.0 {
                        *chain.state.p_large.get_or_insert_with(|| {
                            let media = self.ctx.media;
                            self.large.pdf_for(media, self.ctx.scene, &chain.state.path)
                        })
                    } else {
                        0.0
                    };
                    let o = match bad {
                        true => Outcome::NonFinite,
                        false => classify(chain.state.f_star, s_y.f_star, t_xy, t_yx),
                    };
                    (0, o, Some(s_y))
                }
            }
        } else {
            chain.stats.small_proposed += 1;
            let (q_x, total_x) = self.selection(&chain.state.path);
            if total_x <= 0.0 {
                // No mutation applies to this state: it stays (a rejection of the large step's
                // complement, counted as a failed proposal of no mutation).
                (0, Outcome::Failed, None)
            } else {
                let i = select(&q_x, total_x, chain.sampler.next_1d() as f64);
                let (m, _) = &self.mutations[i];
                match m.propose(&self.ctx, &chain.state.path, &mut chain.sampler) {
                    None => (i + 1, Outcome::Failed, None),
                    Some((mut y, rec)) => {
                        let bad = self.quarantine(chain, &mut y, m.name());
                        let rev = m.reverse_record(&chain.state.path, &y, &rec);
                        let t_xy = q_x[i] / total_x
                            * m.pdf_transition(&self.ctx, &chain.state.path, &y, &rec);
                        let (q_y, total_y) = self.selection(&y);
                        let t_yx = if total_y > 0.0 {
                            q_y[i] / total_y
                                * m.pdf_transition(&self.ctx, &y, &chain.state.path, &rev)
                        } else {
                            0.0
                        };
                        // A quarantined proposal's f is not the path's (NaN, or injected).
                        #[cfg(feature = "verify")]
                        if !bad {
                            verify_proposal(&self.ctx, &chain.state.path, &y, &rec);
                        }
                        let s_y = State::new(&self.ctx, Some(y));
                        let o = match bad {
                            true => Outcome::NonFinite,
                            false => classify(chain.state.f_star, s_y.f_star, t_xy, t_yx),
                        };
                        (i + 1, o, Some(s_y))
                    }
                }
            }
        };
        let st = &mut chain.per_mutation[index];
        st.proposals += 1;
        let a = match outcome {
            Outcome::Ratio(r) => r.min(1.0),
            Outcome::Failed => {
                st.failed += 1;
                0.0
            }
            Outcome::ZeroT => {
                st.zero_t += 1;
                0.0
            }
            Outcome::NegativeT => {
                st.negative_t += 1;
                0.0
            }
            Outcome::NonFinite => {
                st.non_finite += 1;
                chain.stats.non_finite += 1;
                0.0
            }
            Outcome::ZeroF => {
                st.zero_f += 1;
                0.0
            }
        };
        // Splats are stored divided by f*, so the f* passed here are 1 (or 0: no state).
        let y_splats: &[Splat] = match &proposal {
            Some(s) if a > 0.0 => s.splats.as_slice(),
            _ => &[],
        };
        let unit = |f: f64| if f > 0.0 { 1.0 } else { 0.0 };
        splat_expected(
            sink,
            a,
            y_splats,
            1.0,
            chain.state.splats.as_slice(),
            unit(chain.state.f_star),
        );
        if a > 0.0 && (a >= 1.0 || (chain.sampler.next_1d() as f64) < a) {
            st.acceptances += 1;
            if large {
                chain.stats.large_accepted += 1;
            } else {
                chain.stats.small_accepted += 1;
            }
            if let Some(s) = proposal {
                chain.state = s;
            }
        }
        if let Some(scale) = self.walk_scale {
            let mut splats = Vec::new();
            let o = camera_walk(
                &self.ctx,
                self.walk_region,
                &mut chain.sampler,
                counters,
                scale,
                self.fault,
                &mut splats,
            );
            for s in &splats {
                sink.add(s.raster, s.value);
            }
            if let Some(st) = chain.per_mutation.last_mut() {
                st.proposals += 1;
                st.acceptances += o.hits;
                st.non_finite += o.non_finite;
            }
            // A walk with an invalid value counts as one quarantined proposal of this step,
            // recorded (unless the step's proposal already was) for `pathspace replay`.
            if o.non_finite > 0 {
                chain.stats.non_finite += 1;
                if chain.invalid.is_none() {
                    chain.invalid = o.invalid;
                }
            }
        }
    }
}

#[cfg(test)]
#[path = "toy_tests.rs"]
mod toy_tests;

/// `verify`: the proposal's f recomputed from its vertices, and the vertices outside the
/// changed range equal to the current path's (positions and kinds; the flags of the two kept
/// neighbours of the range may change).
#[cfg(feature = "verify")]
fn verify_proposal(
    ctx: &MutationContext,
    x: &MltPath,
    y: &MltPath,
    rec: &crate::mutations::MutationRecord,
) {
    use crate::path::measure::contribution;
    let mut rng = crate::samplers::IndependentSampler::new(1);
    if !ctx.scene.media.is_empty()
        && ctx
            .scene
            .media
            .iter()
            .any(|m| matches!(m, crate::media::Medium::Heterogeneous(_)))
    {
        return; // f is a ratio-tracking estimate there, not a deterministic function.
    }
    let f = contribution(ctx.scene, &y.vertices, &mut rng);
    let g = y.f;
    let err = (f - g).abs().max_element();
    assert!(
        err <= 1e-3 * g.abs().max_element().max(1e-30),
        "{}: f of the proposal {g:?} != recomputed {f:?}",
        rec.mutation
    );
    for k in 0..rec.first {
        assert_eq!(
            x.vertices[k].p, y.vertices[k].p,
            "{}: vertex {k} moved",
            rec.mutation
        );
        assert_eq!(x.vertices[k].kind, y.vertices[k].kind);
    }
    let tail = x.len() - rec.end_current;
    assert_eq!(
        y.len() - rec.end_proposed,
        tail,
        "{}: tail length",
        rec.mutation
    );
    for k in 0..tail {
        let (a, b) = (
            &x.vertices[rec.end_current + k],
            &y.vertices[rec.end_proposed + k],
        );
        assert_eq!(a.p, b.p, "{}: tail vertex {k} moved", rec.mutation);
        // A kept vertex that became the light end is relabelled `Light`.
        if rec.end_proposed + k > 0 {
            assert_eq!(a.kind, b.kind);
        }
    }
}
