//! Stuck-chain monitoring: every chain's runs of consecutive rejected proposals (rejection
//! streaks). A chain that rejects more than N proposals in a row (N =
//! [`crate::integrators::pssmlt::settings::MltSettings::stuck_rejections`], default
//! [`DEFAULT_STUCK_REJECTIONS`]) is reported with its chain index, the iteration range of the
//! streak and the state it is stuck in ([`ChainStateSummary`]: path vertices or a
//! primary-sample summary, and its contribution). It is only reported: force-accepting a
//! proposal after N rejections (as LuxCore does) would change the chain's transition kernel
//! and bias the image.
//!
//! Iterations are counted per chain from 0 (the chain's k-th proposal is iteration k), so
//! streaks depend only on the chain's own deterministic sequence, never on the thread count.
//! During a streak the chain's state does not change, so the state is summarised once per
//! streak, when the streak first becomes the chain's longest or first exceeds N (a record
//! length: about ln(mutations) summaries per chain).
//!
//! The render's statistics ([`StreakReport`]) list the longest streak of the [`TOP_STREAKS`]
//! chains with the longest ones (ties: lower chain index first) and the first
//! [`MAX_STUCK_LISTED`] streaks over N in (chain, iteration) order, with counts.

use serde::{Deserialize, Serialize};

/// Default N: a chain rejecting more than this many consecutive proposals is reported as stuck.
/// At an acceptance probability of 10⁻³ per step a chain stays put this long with probability
/// e⁻¹⁰, so a report means a state that (almost) no mutation can leave.
pub const DEFAULT_STUCK_REJECTIONS: u64 = 10_000;

/// Chains listed in `longest_rejection_streaks`.
pub const TOP_STREAKS: usize = 8;

/// Streaks over N listed in `stuck` (all are counted).
pub const MAX_STUCK_LISTED: usize = 16;

/// Streaks over N kept per chain (the rest are counted).
const MAX_STUCK_PER_CHAIN: usize = 4;

/// Vertices listed in a path summary (the count is always given).
pub const MAX_SUMMARY_VERTICES: usize = 32;

/// Coordinates listed per primary-sample stream in a summary.
pub const MAX_SUMMARY_COORDS: usize = 8;

/// One vertex of a summarised path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VertexSummary {
    /// `camera`, `light`, `surface` or `medium`.
    pub kind: String,
    /// World-space position.
    pub p: [f32; 3],
    /// Shape index (surface and area-light vertices).
    pub shape: Option<u32>,
    /// Medium index (medium vertices: the one it is in).
    pub medium: Option<u32>,
    /// Scattered through a Dirac lobe, or a light delta in position.
    pub delta: bool,
}

/// A film splat of a summarised state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplatSummary {
    /// Film position (pixels of the full film).
    pub raster: [f32; 2],
    /// RGB value as the chain splats it (contribution over its sampling density).
    pub value: [f32; 3],
}

/// The state a chain is in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ChainStateSummary {
    /// A primary-sample chain (`pssmlt`, `mmlt`).
    PrimarySample {
        /// Chain class label (path length in segments for `mmlt`, 0 for `pssmlt`).
        class: u32,
        /// f* (luminance of the state's splats).
        f_star: f64,
        /// Coordinates per stream (camera, light, connection).
        dimensions: [usize; 3],
        /// The first [`MAX_SUMMARY_COORDS`] coordinates of each stream, as last set.
        first: [Vec<f32>; 3],
        /// The state's splats (at most [`MAX_SUMMARY_VERTICES`]).
        splats: Vec<SplatSummary>,
    },
    /// A path-space chain (`mlt`).
    Path {
        /// f* (luminance of W·H·f).
        f_star: f64,
        /// Path segments.
        segments: usize,
        /// Film position (pixels of the full film).
        raster: [f32; 2],
        /// f_j of the path (RGB, full-film importance), in f64 as the chain holds it (f* is
        /// the luminance of W·H·f computed from it).
        f: [f64; 3],
        /// Light end first (at most [`MAX_SUMMARY_VERTICES`]).
        vertices: Vec<VertexSummary>,
    },
    /// A family without a summary.
    None,
}

/// A run of consecutive rejected proposals of one chain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RejectionStreak {
    /// Chain index (over the whole render).
    pub chain: u64,
    /// First and last rejected iteration (the chain's proposal indices, inclusive).
    pub first_iteration: u64,
    pub last_iteration: u64,
    /// Rejections in the streak (last − first + 1).
    pub length: u64,
    /// True if the chain was still rejecting when the render stopped.
    pub ongoing: bool,
    /// The state the chain stayed in.
    pub state: Option<ChainStateSummary>,
}

/// The driver's record of one chain: where it started (for replays) and its streaks.
/// Serialisable so that a checkpoint carries it.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ChainMonitor {
    /// Chain index over the whole render.
    pub chain: u64,
    /// The bootstrap sample it started from: (class, global index); None if unknown (a
    /// chain resumed from a checkpoint that did not record it).
    pub start: Option<(u32, u64)>,
    run_first: u64,
    run_length: u64,
    run_state: Option<ChainStateSummary>,
    longest: Option<RejectionStreak>,
    stuck: Vec<RejectionStreak>,
    stuck_count: u64,
}

impl ChainMonitor {
    pub fn new(chain: u64, start: Option<(u32, u64)>) -> ChainMonitor {
        ChainMonitor {
            chain,
            start,
            ..Default::default()
        }
    }

    fn longest_length(&self) -> u64 {
        self.longest.as_ref().map_or(0, |s| s.length)
    }

    /// Records the outcome of the chain's proposal `iteration`; `describe` summarises the
    /// chain's current state (called only when a rejection streak needs it).
    pub fn observe(
        &mut self,
        iteration: u64,
        accepted: bool,
        threshold: u64,
        describe: impl FnOnce() -> ChainStateSummary,
    ) {
        if accepted {
            self.close(threshold);
            return;
        }
        if self.run_length == 0 {
            self.run_first = iteration;
        }
        self.run_length += 1;
        if self.run_state.is_none()
            && (self.run_length > self.longest_length() || self.run_length > threshold)
        {
            self.run_state = Some(describe());
        }
    }

    fn current(&self, ongoing: bool) -> RejectionStreak {
        RejectionStreak {
            chain: self.chain,
            first_iteration: self.run_first,
            last_iteration: self.run_first + self.run_length - 1,
            length: self.run_length,
            ongoing,
            state: self.run_state.clone(),
        }
    }

    /// Ends the current streak (the chain accepted).
    fn close(&mut self, threshold: u64) {
        if self.run_length == 0 {
            return;
        }
        let streak = self.current(false);
        if streak.length > threshold {
            self.stuck_count += 1;
            if self.stuck.len() < MAX_STUCK_PER_CHAIN {
                self.stuck.push(streak.clone());
            }
        }
        if streak.length > self.longest_length() {
            self.longest = Some(streak);
        }
        self.run_length = 0;
        self.run_state = None;
    }

    /// The chain's longest streak and its streaks over `threshold` (the first few, and how
    /// many), counting a streak still running as `ongoing`. Leaves the monitor as it is.
    pub fn streaks(&self, threshold: u64) -> (Option<RejectionStreak>, Vec<RejectionStreak>, u64) {
        let mut longest = self.longest.clone();
        let mut stuck = self.stuck.clone();
        let mut count = self.stuck_count;
        if self.run_length > 0 {
            let run = self.current(true);
            if run.length > threshold {
                count += 1;
                if stuck.len() < MAX_STUCK_PER_CHAIN {
                    stuck.push(run.clone());
                }
            }
            if run.length > self.longest_length() {
                longest = Some(run);
            }
        }
        (longest, stuck, count)
    }
}

/// What the statistics say about rejection streaks over all chains.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StreakReport {
    /// Chains with a streak over N.
    pub stuck_chains: u64,
    /// Streaks over N (all chains).
    pub stuck_streaks: u64,
    /// The first [`MAX_STUCK_LISTED`] of them, by chain then iteration.
    pub stuck: Vec<RejectionStreak>,
    /// The longest streak of each of the [`TOP_STREAKS`] chains with the longest ones, longest
    /// first (ties: lower chain index first).
    pub longest_rejection_streaks: Vec<RejectionStreak>,
}

/// The report over `monitors` (any order) with threshold N = `threshold`.
pub fn streak_report(monitors: &[ChainMonitor], threshold: u64) -> StreakReport {
    let mut r = StreakReport::default();
    let mut longest = Vec::new();
    for m in monitors {
        let (l, stuck, count) = m.streaks(threshold);
        longest.extend(l);
        if count > 0 {
            r.stuck_chains += 1;
        }
        r.stuck_streaks += count;
        r.stuck.extend(stuck);
    }
    r.stuck.sort_by_key(|s| (s.chain, s.first_iteration));
    r.stuck.truncate(MAX_STUCK_LISTED);
    longest.sort_by(|a, b| b.length.cmp(&a.length).then(a.chain.cmp(&b.chain)));
    longest.truncate(TOP_STREAKS);
    r.longest_rejection_streaks = longest;
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tagged(i: u64) -> ChainStateSummary {
        ChainStateSummary::Path {
            f_star: i as f64,
            segments: 0,
            raster: [0.0; 2],
            f: [0.0; 3],
            vertices: Vec::new(),
        }
    }

    /// Feeds `pattern` (true = accepted) to a monitor; the state "summary" of iteration i is
    /// tagged with i, so the test sees when it was taken.
    fn run(pattern: &[bool], threshold: u64) -> ChainMonitor {
        let mut m = ChainMonitor::new(5, Some((0, 9)));
        for (i, &a) in pattern.iter().enumerate() {
            m.observe(i as u64, a, threshold, || tagged(i as u64));
        }
        m
    }

    /// Streak bounds, lengths, counts and the iteration whose state was summarised, on a
    /// hand-made sequence: A R R A R R R R A R R R (A accepted, R rejected), N = 2.
    #[test]
    fn streaks_of_a_known_sequence() {
        let p: Vec<bool> = "ARRARRRRARRR".chars().map(|c| c == 'A').collect();
        let m = run(&p, 2);
        let (longest, stuck, count) = m.streaks(2);
        let longest = longest.unwrap();
        assert_eq!(
            (
                longest.first_iteration,
                longest.last_iteration,
                longest.length
            ),
            (4, 7, 4)
        );
        assert!(!longest.ongoing);
        // Summarised when it first exceeded the previous longest (2): at iteration 4 + 2.
        assert_eq!(longest.state, Some(tagged(6)));
        assert_eq!(count, 2, "streaks over 2: 4..=7 and the ongoing 9..=11");
        assert_eq!(stuck.len(), 2);
        assert_eq!((stuck[0].first_iteration, stuck[0].length), (4, 4));
        assert_eq!(
            (
                stuck[1].first_iteration,
                stuck[1].last_iteration,
                stuck[1].length
            ),
            (9, 11, 3)
        );
        assert!(stuck[1].ongoing);
        // Over N at its third rejection, iteration 11 (not longer than 4: that is why).
        assert_eq!(stuck[1].state, Some(tagged(11)));
        assert!(stuck.iter().all(|s| s.chain == 5));
        // A streak of exactly N is not stuck.
        let (_, stuck, count) = run(&p, 4).streaks(4);
        assert_eq!((stuck.len(), count), (0, 0));
    }

    /// Only record lengths are summarised: about ln(n) summaries for n random steps, not one
    /// per rejection.
    #[test]
    fn summaries_are_rare() {
        let mut m = ChainMonitor::new(0, None);
        let mut calls = 0u32;
        let mut x = 1u64;
        for i in 0..100_000u64 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let accepted = x >> 63 == 0;
            m.observe(i, accepted, u64::MAX, || {
                calls += 1;
                ChainStateSummary::None
            });
        }
        let longest = m.streaks(u64::MAX).0.unwrap().length;
        assert!(longest >= 10, "longest streak {longest}");
        assert!(calls as u64 <= longest, "{calls} summaries");
    }

    /// The report is independent of the order of the monitors and lists the longest streaks
    /// longest first, ties by chain index.
    #[test]
    fn report_is_order_independent() {
        let ms: Vec<ChainMonitor> = (0..12u64)
            .map(|c| {
                let mut m = ChainMonitor::new(c, None);
                let len = c % 5 + 1;
                for i in 0..len {
                    m.observe(i, false, 3, || ChainStateSummary::None);
                }
                m.observe(len, true, 3, || ChainStateSummary::None);
                m
            })
            .collect();
        let a = streak_report(&ms, 3);
        let mut rev = ms.clone();
        rev.reverse();
        assert_eq!(a, streak_report(&rev, 3));
        let order: Vec<(u64, u64)> = a
            .longest_rejection_streaks
            .iter()
            .map(|s| (s.length, s.chain))
            .collect();
        assert_eq!(
            order,
            vec![
                (5, 4),
                (5, 9),
                (4, 3),
                (4, 8),
                (3, 2),
                (3, 7),
                (2, 1),
                (2, 6)
            ]
        );
        // Lengths 4 and 5 exceed 3: chains 3, 4, 8, 9.
        assert_eq!(a.stuck_chains, 4);
        let chains: Vec<u64> = a.stuck.iter().map(|s| s.chain).collect();
        assert_eq!(chains, vec![3, 4, 8, 9]);
    }
}
