//! Veach's bidirectional mutation (Veach 1997 §11.4.2; Veach and Guibas 1997; Mitsuba 0.6
//! `mut_bidir.cpp` for the structure, own distributions below): delete a subpath of the current
//! path x̄ = x_0 … x_{n−1} and regenerate a new one by sampling from both kept ends.
//!
//! Indices l < m of the extended path (positions −1 and n are virtual ends beyond the light and
//! the camera) keep x_0 … x_l and x_m … x_{n−1}; the de = m − l edges between them and the
//! kd = de − 1 vertices x_{l+1} … x_{m−1} are deleted. Then:
//!
//! 1. de ∈ 1 ..= n + 1 with weights w(1) = 1/4, w(2) = 1/2, w(k) = 2^{−k} for k ≥ 3 (Veach's
//!    p_d: short deletions likely), normalised over that range.
//! 2. l uniform among its valid values: 0 ..= n − 2 for de = 1 (an edge between two real
//!    vertices: insertion only), −1 ..= n − de otherwise.
//! 3. ka, the number of added vertices, with weights 2^{−|ka − kd|} for |ka − kd| ≤
//!    [`MAX_EXTRA`] (symmetric, so the reverse move exists) such that the new path has 2 ..= max vertices, ka ≥ 1 when
//!    nothing was deleted, and at least one split (4.) is possible for this move and for
//!    its reverse.
//! 4. s' (light-side vertices) uniform among the valid splits; t' = ka − s'. Splits: t' ≥ 1
//!    when the camera vertex was deleted (m = n: a fresh lens point and a film position uniform
//!    over the full film); s' = 0 when l = 0 (no direction is resampled at a kept light end) and
//!    t' = 0 when m = n − 1 (none at a kept camera vertex). With l = −1, s' ≥ 1 samples a fresh
//!    emitter point, and s' = 0 lets the camera side end on an emitter (x_0 of the new path).
//! 5. The s' vertices are sampled from x_l by the BSDF / phase function and free-flight
//!    sampling (`walk::extend_subpath`, importance mode), the t' from x_m (radiance mode), each
//!    exactly, without Russian roulette, and the two ends are connected (visibility and
//!    transmittance are part of f). A vertex may move between surface and medium and the path
//!    may change length.
//!
//! T(x→y) = P(de) · P(l | de) · P(ka | …) · Σ_{valid s'} (1/#splits) · Π_{new light-side k} a_k
//! · Π_{new camera-side k} b_k, with a_k, b_k the densities of y's vertices from either end
//! ([`crate::path::measure::densities`]: area, volume or solid-angle measure; Dirac vertices by
//! their lobe probabilities, a_k converted to f's measure by the lobe's Jacobian,
//! `PathDensities::light_in_path_measure`). The sum runs over every split that could have produced y; a split
//! whose connection would end at a Dirac vertex is impossible (term 0). A proposal whose own
//! split has a zero recomputed term (a Dirac lobe not recognised from positions, see
//! `Vertex::dirac_tolerance`: only grazing configurations) or whose reverse move has T = 0 is not made, so
//! the proposal density is the formula and T(x→y) > 0 ⇔ T(y→x) > 0. Unchanged vertices
//! cancel and are left out. In heterogeneous media the free-flight densities are the
//! surrogate of [`crate::path::segment`], so T is not exact there.

use super::path::MltPath;
use super::subpaths::{
    canonical_light_end, exact, fresh_camera_subpath, fresh_light_subpath, split_possible,
};
use super::{ChainSampler, Mutation, MutationContext, MutationRecord};
use crate::bsdfs::TransportMode;
use crate::integrators::path::tracer::PathCounters;
use crate::path::vertex::Vertex;
use crate::path::walk::{extend_subpath, WalkScratch};
use crate::samplers::Sampler;
use crate::scene::Scene;

/// Most vertices a bidirectional mutation adds beyond (or removes below) the number it deleted.
pub const MAX_EXTRA: usize = 3;

/// The bidirectional mutation (no parameters beyond the chain's path-length limit).
#[derive(Clone, Copy, Debug, Default)]
pub struct BidirectionalMutation;

/// A deletion: kept light-side index l (−1 = x_0 deleted) and camera-side index m (n = the
/// camera vertex deleted) of a path of n vertices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Deletion {
    pub l: isize,
    pub m: usize,
}

/// Weight of deleting `de` edges.
fn w_delete(de: usize) -> f64 {
    match de {
        1 => 0.25,
        2 => 0.5,
        k => 0.5f64.powi(k as i32),
    }
}

/// P(de) for a path of n vertices.
pub fn pdf_delete_edges(n: usize, de: usize) -> f64 {
    if de == 0 || de > n + 1 {
        return 0.0;
    }
    let total: f64 = (1..=n + 1).map(w_delete).sum();
    w_delete(de) / total
}

/// The valid l for de deleted edges, inclusive.
fn l_range(n: usize, de: usize) -> (isize, isize) {
    if de == 1 {
        (0, n as isize - 2)
    } else {
        (-1, n as isize - de as isize)
    }
}

/// Valid light-side vertex counts s' (inclusive range) when `ka` vertices replace the deleted
/// ones of `del` in a path of `n` vertices, or None.
pub fn split_range(n: usize, del: Deletion, ka: usize) -> Option<(usize, usize)> {
    let mut lo = 0usize;
    let mut hi = ka;
    if del.m == n {
        hi = hi.checked_sub(1)?;
    }
    if del.l == 0 {
        hi = 0;
    }
    if del.m + 1 == n {
        lo = ka;
    }
    (lo <= hi).then_some((lo, hi))
}

/// The (ka, weight) pairs of step 3 for deletion `del` of a path of `n` vertices.
fn ka_weights(n: usize, del: Deletion, max_vertices: usize) -> Vec<(usize, f64)> {
    let kd = (del.m as isize - del.l - 1) as usize;
    let kept = n - kd;
    // |ka − kd| ≤ MAX_EXTRA both ways, so the reverse move (kd' = ka, ka' = kd) exists.
    let lo = usize::from(kd == 0).max(kd.saturating_sub(MAX_EXTRA));
    (lo..=kd + MAX_EXTRA)
        .filter(|&ka| {
            let n2 = kept + ka;
            // The reverse move (the same l, kd' = ka, ka' = kd) must be possible too.
            let back = Deletion {
                l: del.l,
                m: (del.l + 1) as usize + ka,
            };
            (2..=max_vertices).contains(&n2)
                && split_range(n, del, ka).is_some()
                && split_range(n2, back, kd).is_some()
        })
        .map(|ka| {
            (
                ka,
                0.5f64.powi((ka as isize - kd as isize).unsigned_abs() as i32),
            )
        })
        .collect()
}

/// P(del, ka) of steps 1–3 for a path of n vertices.
pub fn pdf_deletion(n: usize, del: Deletion, ka: usize, max_vertices: usize) -> f64 {
    let de = (del.m as isize - del.l) as usize;
    let (lo, hi) = l_range(n, de);
    if del.l < lo || del.l > hi {
        return 0.0;
    }
    let p_l = 1.0 / (hi - lo + 1) as f64;
    let w = ka_weights(n, del, max_vertices);
    let total: f64 = w.iter().map(|&(_, w)| w).sum();
    let Some(&(_, wk)) = w.iter().find(|&&(k, _)| k == ka) else {
        return 0.0;
    };
    pdf_delete_edges(n, de) * p_l * wk / total
}

impl BidirectionalMutation {
    /// Draws a deletion and ka for a path of n vertices (None when no ka is possible); its
    /// probability is [`pdf_deletion`].
    pub fn sample_deletion(
        n: usize,
        max_vertices: usize,
        sampler: &mut ChainSampler,
    ) -> Option<(Deletion, usize)> {
        let total: f64 = (1..=n + 1).map(w_delete).sum();
        let mut u = sampler.next_1d() as f64 * total;
        let mut de = n + 1;
        for k in 1..=n + 1 {
            u -= w_delete(k);
            if u < 0.0 {
                de = k;
                break;
            }
        }
        let (lo, hi) = l_range(n, de);
        let count = (hi - lo + 1) as usize;
        let l = lo + ((sampler.next_1d() * count as f32) as usize).min(count - 1) as isize;
        let del = Deletion {
            l,
            m: (l + de as isize) as usize,
        };
        let w = ka_weights(n, del, max_vertices);
        let total: f64 = w.iter().map(|&(_, w)| w).sum();
        if w.is_empty() {
            return None;
        }
        let mut u = sampler.next_1d() as f64 * total;
        let mut ka = w[w.len() - 1].0;
        for &(k, wk) in &w {
            u -= wk;
            if u < 0.0 {
                ka = k;
                break;
            }
        }
        Some((del, ka))
    }

    /// True when the reverse move (regenerating x's deleted vertices from the proposal) has a
    /// possible split on x: otherwise T(y→x) = 0 for every y this move could make, and the
    /// move is not tried (so T(x→y) > 0 ⇔ T(y→x) > 0 for every proposal made).
    fn reversible(scene: &Scene, x: &MltPath, del: Deletion, ka: usize) -> bool {
        let n = x.len();
        let kd = (del.m as isize - del.l - 1) as usize;
        let n2 = n - kd + ka;
        let back = Deletion {
            l: del.l,
            m: (del.l + 1) as usize + ka,
        };
        let Some((lo, hi)) = split_range(n2, back, kd) else {
            return false;
        };
        (lo..=hi).any(|s| {
            let c = del.l + s as isize;
            split_possible(scene, &x.vertices, (c >= 0).then_some(c as usize))
        })
    }

    /// Builds the proposal for a chosen deletion, ka and split s'.
    #[allow(clippy::too_many_arguments)]
    fn regenerate<const MEDIA: bool>(
        scene: &Scene,
        x: &MltPath,
        del: Deletion,
        ka: usize,
        s: usize,
        sampler: &mut ChainSampler,
    ) -> Option<MltPath> {
        let n = x.len();
        let t = ka - s;
        let mut counters = PathCounters::default();
        let mut scratch = WalkScratch::default();
        let v = &x.vertices;
        // Light side: the kept prefix (with x_l's flag as resampled) and s new vertices.
        let mut light: Vec<Vertex> = Vec::new();
        if del.l < 0 {
            if s > 0 {
                light =
                    fresh_light_subpath::<MEDIA>(scene, s, sampler, &mut counters, &mut scratch)?;
            }
        } else {
            let l = del.l as usize;
            light.extend_from_slice(&v[..=l]);
            if s > 0 {
                // l ≥ 1 here (split_range forbids s > 0 at a kept light end).
                let mut walk = vec![v[l - 1], v[l]];
                extend_subpath::<MEDIA>(
                    scene,
                    TransportMode::Importance,
                    exact(2 + s),
                    &mut walk,
                    sampler,
                    &mut counters,
                    &mut scratch,
                );
                if walk.len() != 2 + s {
                    return None;
                }
                light[l].delta = walk[1].delta;
                light.extend_from_slice(&walk[2..]);
            } else {
                light[l].delta = false;
            }
        }
        // Camera side, in path order (light end first).
        let mut camera: Vec<Vertex> = Vec::new();
        if del.m == n {
            let mut cam =
                fresh_camera_subpath::<MEDIA>(scene, t, sampler, &mut counters, &mut scratch)?;
            cam.reverse();
            camera = cam;
        } else {
            let m = del.m;
            if t > 0 {
                let mut walk = vec![v[m + 1], v[m]];
                extend_subpath::<MEDIA>(
                    scene,
                    TransportMode::Radiance,
                    exact(2 + t),
                    &mut walk,
                    sampler,
                    &mut counters,
                    &mut scratch,
                );
                if walk.len() != 2 + t {
                    return None;
                }
                let mut added: Vec<Vertex> = walk[2..].to_vec();
                added.reverse();
                camera.extend(added);
                let mut xm = v[m];
                xm.delta = walk[1].delta;
                camera.push(xm);
            } else {
                let mut xm = v[m];
                xm.delta = false;
                camera.push(xm);
            }
            camera.extend_from_slice(&v[m + 1..]);
        }
        let mut vertices = light;
        let c = vertices.len().checked_sub(1);
        vertices.extend(camera);
        if vertices.len() < 2 {
            return None;
        }
        if c.is_none() && !canonical_light_end(scene, &mut vertices[0]) {
            return None;
        }
        if vertices[1..].iter().any(|v| v.infinite) {
            return None;
        }
        if !split_possible(scene, &vertices, c) {
            return None;
        }
        let mut y = MltPath::unevaluated(vertices);
        y.evaluate_for(MEDIA, scene, sampler).then_some(y)
    }
}

/// The terms of T(from→to) for the move `rec`: P(deletion, ka) and, per split s' that could
/// have produced `to`, (s', Π a_k · Π b_k / #splits) (see the module header); None when the
/// move is impossible. T is P · Σ terms.
pub fn split_terms(
    ctx: &MutationContext,
    from: &MltPath,
    to: &MltPath,
    rec: &MutationRecord,
) -> Option<(f64, Vec<(usize, f64)>)> {
    let n = from.len();
    let n2 = to.len();
    let del = Deletion {
        l: rec.first as isize - 1,
        m: rec.end_current,
    };
    if del.m > n || (del.m as isize) <= del.l {
        return None;
    }
    let kd = (del.m as isize - del.l - 1) as usize;
    let ka = (n2 + kd).checked_sub(n)?;
    if rec.end_proposed != rec.first + ka {
        return None;
    }
    let p_sel = pdf_deletion(n, del, ka, ctx.limits.max_vertices);
    if p_sel == 0.0 {
        return None;
    }
    let (lo, hi) = split_range(n, del, ka)?;
    let d = to.densities(ctx.media, ctx.scene);
    let first = rec.first;
    let end = rec.end_proposed;
    let count = (hi - lo + 1) as f64;
    let terms = (lo..=hi)
        .filter(|&s| split_possible(ctx.scene, &to.vertices, (first + s).checked_sub(1)))
        .map(|s| {
            let a: f64 = (first..first + s)
                .map(|k| d.light_in_path_measure(k))
                .product();
            let b: f64 = d.from_camera[first + s..end]
                .iter()
                .map(|&x| x as f64)
                .product();
            (s, a * b / count)
        })
        .collect();
    Some((p_sel, terms))
}

/// T(from→to) of the move `rec` (see the module header).
pub fn pdf_bidirectional(
    ctx: &MutationContext,
    from: &MltPath,
    to: &MltPath,
    rec: &MutationRecord,
) -> f64 {
    split_terms(ctx, from, to, rec).map_or(0.0, |(p, terms)| {
        p * terms.iter().map(|&(_, t)| t).sum::<f64>()
    })
}

impl Mutation for BidirectionalMutation {
    fn name(&self) -> &'static str {
        "bidirectional_mutation"
    }

    fn suitability(&self, _: &MutationContext, path: &MltPath) -> f32 {
        if path.len() >= 2 {
            1.0
        } else {
            0.0
        }
    }

    fn propose(
        &self,
        ctx: &MutationContext,
        current: &MltPath,
        sampler: &mut ChainSampler,
    ) -> Option<(MltPath, MutationRecord)> {
        let n = current.len();
        let (del, ka) = Self::sample_deletion(n, ctx.limits.max_vertices, sampler)?;
        if !Self::reversible(ctx.scene, current, del, ka) {
            return None;
        }
        let (lo, hi) = split_range(n, del, ka)?;
        let count = hi - lo + 1;
        let s = lo + ((sampler.next_1d() * count as f32) as usize).min(count - 1);
        // One dispatch per proposal on the loop decision (see `MutationContext::media`).
        let y = if ctx.media {
            Self::regenerate::<true>(ctx.scene, current, del, ka, s, sampler)?
        } else {
            Self::regenerate::<false>(ctx.scene, current, del, ka, s, sampler)?
        };
        let first = (del.l + 1) as usize;
        let rec = MutationRecord {
            mutation: self.name(),
            first,
            end_current: del.m,
            end_proposed: first + ka,
            detail: s as u32,
        };
        // T is recomputed from positions: a Dirac lobe may not be recognised there (a grazing
        // configuration, see `Vertex::dirac_tolerance`), and that split's term is then 0.
        // Making exactly such moves impossible keeps the proposal
        // density equal to the formula (each split contributes its term iff the term is > 0),
        // and refusing moves whose reverse has T = 0 keeps T(x→y) > 0 ⇔ T(y→x) > 0.
        let (_, terms) = split_terms(ctx, current, &y, &rec)?;
        if !terms.iter().any(|&(k, t)| k == s && t > 0.0) {
            return None;
        }
        if !(self.pdf_transition(ctx, &y, current, &self.reverse_record(current, &y, &rec)) > 0.0) {
            return None;
        }
        Some((y, rec))
    }

    fn pdf_transition(
        &self,
        ctx: &MutationContext,
        from: &MltPath,
        to: &MltPath,
        rec: &MutationRecord,
    ) -> f64 {
        pdf_bidirectional(ctx, from, to, rec)
    }
}
