//! Multiple importance sampling over the bidirectional techniques (Veach 1997 §10.2–10.3),
//! with the power heuristic (β = 2), computed from the densities stored on the subpaths by
//! pbrt-v3's incremental ratio scheme (`MISWeight` in `bdpt.cpp`), here over an explicit table.
//!
//! For a path x_0 … x_{n−1} (x_0 the light end, x_{n−1} the camera), let a_k be the density of
//! x_k when generated from the light side (from x_{k−1}; for k = 0 the light-origin density)
//! and b_k its density when generated from the camera side (from x_{k+1}). Technique s (s light
//! vertices, t = n − s camera vertices) has density p_s = Π_{k<s} a_k · Π_{k≥s} b_k, so
//! p_{s+1}/p_s = a_s/b_s and p_{s−1}/p_s = b_{s−1}/a_{s−1}. The weight is p_s² / Σ_i p_i² over the
//! techniques that can produce the path: technique i connects x_{i−1} with x_i and is impossible
//! when either is a Dirac vertex, when i = 0 and the light is a delta, when t = 0 (no camera
//! vertex), when i = n − 1 and light tracing is off, and (1, 1) — a point on the emitter connected to
//! the lens, as Mitsuba 0.6's `bdpt` does with `light_image` — unless the emitter is an area
//! emitter (a delta light seen by the lens is a Dirac on the film, which Mitsuba 3 does not
//! render; an infinite one has no point to connect). Densities equal to 0 at Dirac vertices map
//! to 1 (`remap0`).

use super::vertex::remap0;

/// Per-vertex inputs of the MIS weight, in path order from the light end.
#[derive(Clone, Copy, Debug, Default)]
pub struct MisVertex {
    /// Density from the light side (a_k).
    pub from_light: f32,
    /// Density from the camera side (b_k).
    pub from_camera: f32,
    /// Dirac vertex: no connection can end here.
    pub delta: bool,
}

/// Which techniques the estimator runs.
#[derive(Clone, Copy, Debug)]
pub struct Techniques {
    /// Light tracing (t = 1) is used.
    pub light_image: bool,
    /// The light end x_0 is a delta light (point, spot, directional): s = 0 cannot reach it.
    pub delta_light: bool,
    /// The light end x_0 is a point of a finite emitter that is not a delta light, so technique
    /// (1, 1) (that point connected to the lens) exists when `light_image` is on.
    pub area_light: bool,
}

impl Techniques {
    /// Whether technique `s` of a path of `n` vertices is run at all (before the Dirac-vertex
    /// rules): t = n − s ≥ 1, t = 1 only with light tracing, (1, 1) only from an area light.
    pub fn runs(&self, s: usize, n: usize) -> bool {
        let t = n.saturating_sub(s);
        t >= 1 && (t > 1 || (self.light_image && (s != 1 || self.area_light)))
    }
}

/// Power-heuristic weight of technique `s` for the path described by `v` (length n = v.len()).
pub fn mis_weight(v: &[MisVertex], s: usize, tech: Techniques) -> f32 {
    let n = v.len();
    let mut sum = 0.0f32;
    // Camera vertices moved to the light side: techniques s+1 … n−1.
    let mut ri = 1.0f32;
    for k in s..n - 1 {
        ri *= remap0(v[k].from_light) / remap0(v[k].from_camera);
        let tech_s = k + 1;
        if !v[k].delta && !v[k + 1].delta && tech.runs(tech_s, n) {
            sum += ri * ri;
        }
    }
    // Light vertices moved to the camera side: techniques s−1 … 0.
    let mut ri = 1.0f32;
    for k in (0..s).rev() {
        ri *= remap0(v[k].from_camera) / remap0(v[k].from_light);
        let light_side_delta = if k > 0 {
            v[k - 1].delta
        } else {
            tech.delta_light
        };
        if !v[k].delta && !light_side_delta && tech.runs(k, n) {
            sum += ri * ri;
        }
    }
    let w = 1.0 / (1.0 + sum);
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For random densities, the weights of all techniques sum to one.
    #[test]
    fn weights_partition_unity() {
        use crate::samplers::{IndependentSampler, Sampler};
        let mut rng = IndependentSampler::new(3);
        for trial in 0..3000 {
            let n = 2 + (trial % 7);
            let mut v: Vec<MisVertex> = (0..n)
                .map(|_| MisVertex {
                    from_light: 0.01 + 10.0 * rng.next_1d(),
                    from_camera: 0.01 + 10.0 * rng.next_1d(),
                    delta: rng.next_1d() < 0.2,
                })
                .collect();
            v[n - 1].delta = false;
            let delta_light = trial % 5 == 0;
            let tech = Techniques {
                light_image: trial % 3 != 0,
                delta_light,
                area_light: !delta_light && trial % 7 != 0,
            };
            let possible = |s: usize| {
                let t = n - s;
                if t == 0 || (t == 1 && !tech.light_image) {
                    return false;
                }
                if s == 1 && t == 1 && !tech.area_light {
                    return false;
                }
                if s == 0 {
                    return !tech.delta_light && !v[0].delta;
                }
                !v[s - 1].delta && !v[s].delta
            };
            let total: f32 = (0..n)
                .filter(|&s| possible(s))
                .map(|s| mis_weight(&v, s, tech))
                .sum();
            let any = (0..n).any(possible);
            if any {
                assert!((total - 1.0).abs() < 1e-4, "n {n}: Σw = {total}");
            }
        }
    }
}
