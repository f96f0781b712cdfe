//! NaN quarantine of the MLT chains and its replay. A proposal whose contribution is NaN,
//! infinite or negative (in any channel of any splat) is rejected with acceptance 0, so it is
//! neither accepted nor splatted; it is counted (`non_finite_proposals`, `invalid_samples`)
//! and the first [`MAX_RECORDS`] (by iteration, then chain: independent of the thread count)
//! are kept as [`MltInvalidRecord`]s with what replays them:
//!
//! - primary-sample chains (`pssmlt`, `mmlt`): the proposal's primary sample as the estimator
//!   read it (every coordinate of the three streams, as f32 bits) and the chain class (the
//!   path length of `mmlt`); [`replay_record`] evaluates the same target on exactly those
//!   numbers.
//! - path-space chains (`mlt`): the chain index, the bootstrap sample it started from and the
//!   iteration; the chain is deterministic given the seed, so [`replay_record`] restarts it
//!   and runs it to that iteration, and the proposal is rebuilt by the same mutation code. The
//!   record also lists the proposed path (vertices, film position, mutation) for reading. A
//!   camera walk of that step (`mlt::camera_walks`) with an invalid value is recorded the same
//!   way, as mutation `camera_walks`, when the step's proposal was valid.
//!
//! Fault injection (tests of this machinery only), with `PATHSPACE_INJECT_FAULT=p` as for
//! the pixel integrators ([`crate::replay`]): a primary sample whose first camera-stream
//! number is below p evaluates to NaN ([`FaultyTarget`]: `pssmlt` and `mmlt`, their bootstrap
//! included), and a path-space proposal (`mlt`, after the bootstrap) whose film position has
//! a fractional x below p gets f = NaN. Both
//! depend on the recorded state only, so a replay reproduces the fault iff the state is right.

use super::chain::{evaluate, MltTarget};
use super::monitor::VertexSummary;
use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::path::tracer::PathCounters;
use crate::math::Rgb;
use crate::mutations::MltPath;
use crate::path::vertex::VertexKind;
use crate::replay::is_valid;
use crate::samplers::primary_sample::PrimarySample;
use glam::Vec2;
use serde::{Deserialize, Serialize};

/// Quarantined proposals kept per render (all are counted).
pub const MAX_RECORDS: usize = 16;

/// What replays a quarantined proposal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ProposalState {
    /// A primary-sample proposal: the coordinates it read, per stream (camera, light,
    /// connection), as f32 bit patterns.
    PrimarySample {
        class: u32,
        large: bool,
        streams: [Vec<u32>; 3],
    },
    /// A path-space proposal, made by `mutation` (`large_step` or a mutation's name), replayed
    /// by re-running its chain; the path is listed for reading.
    Path {
        mutation: String,
        raster: [f32; 2],
        vertices: Vec<VertexSummary>,
    },
}

/// A quarantined proposal as a chain reports it: the offending value and the state.
#[derive(Clone, Debug, PartialEq)]
pub struct InvalidProposal {
    pub value: Rgb,
    pub state: ProposalState,
}

/// One quarantined proposal of a render.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MltInvalidRecord {
    /// Chain index over the whole render.
    pub chain: u64,
    /// The proposal's index in its chain (0-based).
    pub iteration: u64,
    /// The bootstrap sample the chain started from: class and global index.
    pub start: Option<(u32, u64)>,
    /// The offending value (bit patterns: JSON has no NaN).
    pub value_bits: [u32; 3],
    pub state: ProposalState,
}

impl MltInvalidRecord {
    pub fn value(&self) -> Rgb {
        Rgb::new(
            f32::from_bits(self.value_bits[0]),
            f32::from_bits(self.value_bits[1]),
            f32::from_bits(self.value_bits[2]),
        )
    }
}

/// Bit patterns of `v`.
pub fn bits(v: Rgb) -> [u32; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

/// The first invalid splat value of `splats` (what made [`evaluate`] return None), or NaN
/// if only a film position was not finite.
pub fn offending_value(splats: &[Splat]) -> Rgb {
    splats
        .iter()
        .find(|s| !is_valid(s.value))
        .map_or(Rgb::splat(f32::NAN), |s| s.value)
}

/// The record of a primary-sample proposal that evaluated to an invalid contribution, taken
/// from `ps` after the evaluation (before the rejection restores it).
pub fn primary_sample_proposal(
    class: u32,
    large: bool,
    ps: &PrimarySample,
    splats: &[Splat],
) -> InvalidProposal {
    let v = ps.read_values();
    InvalidProposal {
        value: offending_value(splats),
        state: ProposalState::PrimarySample {
            class,
            large,
            streams: std::array::from_fn(|k| v[k].iter().map(|x| x.to_bits()).collect()),
        },
    }
}

/// The primary sample of a recorded proposal.
pub fn recorded_primary_sample(streams: &[Vec<u32>; 3]) -> PrimarySample {
    let values: [Vec<f32>; 3] =
        std::array::from_fn(|k| streams[k].iter().map(|&b| f32::from_bits(b)).collect());
    PrimarySample::from_values(&values, Default::default())
}

/// Summary of one path vertex.
pub fn vertex_summary(v: &crate::path::vertex::Vertex) -> VertexSummary {
    VertexSummary {
        kind: match v.kind {
            VertexKind::Camera => "camera",
            VertexKind::Light => "light",
            VertexKind::Surface => "surface",
            VertexKind::Medium => "medium",
        }
        .to_string(),
        p: v.p.to_array(),
        shape: (v.kind == VertexKind::Surface).then_some(v.shape),
        medium: (v.kind == VertexKind::Medium).then_some(v.medium).flatten(),
        delta: v.delta,
    }
}

/// The record of a path-space proposal `y` made by `mutation`.
pub fn path_proposal(mutation: &str, y: &MltPath) -> InvalidProposal {
    InvalidProposal {
        value: y.f.as_vec3(),
        state: ProposalState::Path {
            mutation: mutation.to_string(),
            raster: y.raster.to_array(),
            vertices: y.vertices.iter().map(vertex_summary).collect(),
        },
    }
}

/// The injected path-space fault: true if the fractional part of the film position's x is
/// below `p`.
#[inline]
pub fn path_fault(p: Option<f32>, raster: Vec2) -> bool {
    p.is_some_and(|p| raster.x.is_finite() && raster.x - raster.x.floor() < p)
}

/// A target with the fault-injection hook: with `fault` = Some(p), a primary sample whose
/// first camera-stream number is below p evaluates to one NaN splat (and nothing else).
pub struct FaultyTarget<'a, T: MltTarget> {
    pub inner: &'a T,
    pub fault: Option<f32>,
}

impl<T: MltTarget> MltTarget for FaultyTarget<'_, T> {
    type Scratch = T::Scratch;
    fn classes(&self) -> u32 {
        self.inner.classes()
    }
    fn class_label(&self, class: u32) -> u32 {
        self.inner.class_label(class)
    }
    fn eval(
        &self,
        class: u32,
        ps: &mut PrimarySample,
        scratch: &mut T::Scratch,
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        self.inner.eval(class, ps, scratch, counters, out);
        if let Some(p) = self.fault {
            // The first number the estimator read from the camera stream (read, so set in
            // this iteration).
            let first = ps.streams[0].read_values().first().copied();
            if first.is_some_and(|u| u < p) {
                out.clear();
                out.push(Splat {
                    raster: Vec2::ZERO,
                    value: Rgb::splat(f32::NAN),
                });
            }
        }
    }
    fn proposal_length(&self, scratch: &T::Scratch) -> Option<u32> {
        self.inner.proposal_length(scratch)
    }
}

/// What replaying a primary-sample record produced.
#[derive(Clone, Debug)]
pub struct PrimarySampleReplay {
    /// The splats of the evaluation, unfiltered.
    pub splats: Vec<Splat>,
    /// f* (None: invalid, as recorded).
    pub f_star: Option<f64>,
    /// Coordinates read per stream, against the recorded counts.
    pub reads: [usize; 3],
}

/// Evaluates `target` (with the fault hook `fault`) on a recorded primary sample.
pub fn replay_primary_sample<T: MltTarget>(
    target: &T,
    fault: Option<f32>,
    class: u32,
    streams: &[Vec<u32>; 3],
) -> PrimarySampleReplay {
    let target = FaultyTarget {
        inner: target,
        fault,
    };
    let mut ps = recorded_primary_sample(streams);
    let mut scratch = T::Scratch::default();
    let mut counters = PathCounters::default();
    let mut splats = Vec::new();
    let f_star = evaluate(
        &target,
        class,
        &mut ps,
        &mut scratch,
        &mut counters,
        &mut splats,
    );
    PrimarySampleReplay {
        splats,
        f_star,
        reads: std::array::from_fn(|k| ps.streams[k].reads()),
    }
}

/// A splat sink that discards everything (a replayed chain's earlier steps).
struct Discard;

impl super::chain::SplatSink for Discard {
    fn add(&mut self, _: Vec2, _: Rgb) {}
}

/// What replaying a record produced.
#[derive(Clone, Debug)]
pub enum RecordReplay {
    PrimarySample(PrimarySampleReplay),
    /// The re-run chain's proposal at the recorded iteration: the quarantined proposal it
    /// made there (None: that proposal was valid), and the chain's state before it.
    Path {
        proposal: Option<InvalidProposal>,
        current: super::monitor::ChainStateSummary,
    },
}

impl RecordReplay {
    /// True if the replay reproduced the record bit for bit: the same invalid value (among
    /// the splats of a primary sample; for a path, with the same vertices and film position).
    pub fn reproduces(&self, rec: &MltInvalidRecord) -> bool {
        match self {
            RecordReplay::PrimarySample(r) => {
                r.f_star.is_none() && r.splats.iter().any(|s| bits(s.value) == rec.value_bits)
            }
            RecordReplay::Path { proposal, .. } => proposal
                .as_ref()
                .is_some_and(|p| bits(p.value) == rec.value_bits && p.state == rec.state),
        }
    }
}

/// Re-runs record `rec` of a render of `scene` with `settings` and user seed `seed`, with the
/// fault hook `fault` (see the module header). Errors name what does not fit.
pub fn replay_record(
    scene: &crate::scene::Scene,
    settings: &crate::integrators::pssmlt::settings::MltSettings,
    seed: u64,
    rec: &MltInvalidRecord,
    fault: Option<f32>,
) -> Result<RecordReplay, String> {
    use super::ChainFamily;
    use crate::integrators::pssmlt::settings::MltKind;
    use crate::integrators::pssmlt::targets::{BdptTarget, MmltTarget, VolPathTarget};
    match (&rec.state, settings.kind) {
        (ProposalState::PrimarySample { class, streams, .. }, kind) => {
            let r = match kind {
                MltKind::Pssmlt {
                    bidirectional: true,
                } => {
                    replay_primary_sample(&BdptTarget::new(scene, settings), fault, *class, streams)
                }
                MltKind::Pssmlt {
                    bidirectional: false,
                } => replay_primary_sample(
                    &VolPathTarget::new(scene, settings),
                    fault,
                    *class,
                    streams,
                ),
                MltKind::Mmlt => {
                    let target = MmltTarget::new(scene, settings);
                    if *class >= target.classes() {
                        return Err(format!(
                            "chain class {class} outside the {} path lengths of mmlt",
                            target.classes()
                        ));
                    }
                    replay_primary_sample(&target, fault, *class, streams)
                }
                MltKind::PathSpace(_) => {
                    return Err("a primary-sample record, but the integrator is mlt".into())
                }
            };
            Ok(RecordReplay::PrimarySample(r))
        }
        (ProposalState::Path { .. }, MltKind::PathSpace(_)) => {
            let Some((class, index)) = rec.start else {
                return Err("the chain's starting bootstrap sample was not recorded".into());
            };
            let family =
                crate::integrators::mlt::PathFamily::new(scene, settings).with_fault(fault);
            let mut pc = PathCounters::default();
            let mut chain = family.start(
                seed,
                rec.chain,
                class,
                super::bootstrap::start_seeds(seed, class, index),
                &mut pc,
            );
            for _ in 0..rec.iteration {
                family.step_chain(&mut chain, &mut pc, &mut Discard);
            }
            let current = family.describe(&chain);
            chain.invalid = None;
            family.step_chain(&mut chain, &mut pc, &mut Discard);
            Ok(RecordReplay::Path {
                proposal: chain.invalid.take(),
                current,
            })
        }
        (ProposalState::Path { .. }, _) => Err(format!(
            "a path-space record, but the integrator is {}",
            settings.name()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samplers::Sampler;

    /// A target reading a varying number of coordinates from every stream, NaN when the
    /// light stream's second number is below 0.2.
    struct Touchy;

    impl MltTarget for Touchy {
        type Scratch = ();
        fn classes(&self) -> u32 {
            1
        }
        fn eval(
            &self,
            _: u32,
            ps: &mut PrimarySample,
            _: &mut (),
            _: &mut PathCounters,
            out: &mut Vec<Splat>,
        ) {
            let (cam, light, conn) = ps.split();
            let p = cam.next_2d();
            let n = 1 + (p.x * 5.0) as usize;
            let l: Vec<f32> = (0..n).map(|_| light.next_1d()).collect();
            let c = conn.next_1d();
            let v = if l.len() > 1 && l[1] < 0.2 {
                f32::NAN
            } else {
                p.y + c
            };
            out.push(Splat {
                raster: p * 4.0,
                value: Rgb::splat(v),
            });
        }
    }

    /// Invalid proposals found along a chain of small and large steps, recorded before the
    /// rejection, replay to the same bits (value and coordinate counts); a changed coordinate
    /// changes the outcome.
    #[test]
    fn recorded_primary_samples_replay_bit_for_bit() {
        let mut ps = PrimarySample::new([1, 2, 3], Default::default());
        let (mut found, mut scratch, mut pc, mut out) = (0, (), PathCounters::default(), vec![]);
        for it in 0..4000u64 {
            let large = it % 7 == 0;
            ps.start_iteration(large);
            let f = evaluate(&Touchy, 0, &mut ps, &mut scratch, &mut pc, &mut out);
            if f.is_none() {
                let rec = primary_sample_proposal(0, large, &ps, &out);
                assert!(rec.value.x.is_nan());
                let ProposalState::PrimarySample { streams, .. } = &rec.state else {
                    unreachable!()
                };
                let r = replay_primary_sample(&Touchy, None, 0, streams);
                assert!(r.f_star.is_none(), "iteration {it}: replay is valid");
                assert_eq!(bits(offending_value(&r.splats)), bits(rec.value));
                assert_eq!(r.reads, std::array::from_fn(|k| streams[k].len()));
                // Lift the light stream's second number above 0.2: no fault any more.
                let mut fixed = streams.clone();
                fixed[1][1] = 0.5f32.to_bits();
                assert!(replay_primary_sample(&Touchy, None, 0, &fixed)
                    .f_star
                    .is_some());
                found += 1;
                ps.reject();
            } else if it % 2 == 0 {
                ps.accept();
            } else {
                ps.reject();
            }
        }
        assert!(found >= 10, "{found} invalid proposals");
    }

    /// The fault hook: NaN exactly when the camera stream's first number is below p.
    #[test]
    fn faulty_target_depends_on_the_first_camera_number() {
        for (u0, bad) in [(0.05f32, true), (0.2, false)] {
            let streams = [
                vec![u0.to_bits(), 0.5f32.to_bits()],
                vec![0.5f32.to_bits(); 6],
                vec![0.5f32.to_bits()],
            ];
            let r = replay_primary_sample(&Touchy, Some(0.1), 0, &streams);
            assert_eq!(r.f_star.is_none(), bad, "u0 = {u0}");
        }
        assert!(path_fault(Some(0.1), Vec2::new(7.05, 3.0)));
        assert!(!path_fault(Some(0.1), Vec2::new(7.5, 3.0)));
        assert!(!path_fault(None, Vec2::new(7.05, 3.0)));
    }
}
