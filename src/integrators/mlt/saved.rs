//! Saving and restoring path-space MLT chains for checkpoints, `--resume` and shards: the
//! [`ChainSaver`] of [`super::PathFamily`]. A chain is its current path (every
//! [`Vertex`] field, the path's f_j and film position), the cached f*, unit splat and large-step
//! density p_L of that state, its PCG32 stream (state and increment), and its counters.
//!
//! Exactness. A restored chain must continue bit for bit, so every float is stored as its
//! IEEE-754 bit pattern (`u32` for f32, `u64` for f64), never as a decimal: JSON numbers cannot
//! hold NaN or ±∞ (a vertex density may be infinite), and a decimal round trip is only as exact
//! as the parser. The cached figures are stored rather than recomputed: recomputing them is
//! deterministic today, but storing them keeps a resume exact whatever the evaluation does.
//!
//! Layout: one JSON object per chain ([`FORMAT`] names it; unknown fields are refused), inside
//! the driver's snapshot ([`crate::integrators::markov::MltSnapshot::chains`]). Restoring
//! checks the path against the scene before any code indexes with it (shape, emitter and medium
//! indices in range, the light end first and the camera last, the length within `max_depth`,
//! the per-mutation counters those of this render's mutations), so a damaged or foreign chain
//! is a typed error, never a panic.

use super::chain::{PathChain, State};
use super::PathFamily;
use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::markov::chain::ChainStats;
use crate::integrators::markov::{ChainSaver, MutationStats};
use crate::math::frame::Frame;
use crate::mutations::MltPath;
use crate::path::vertex::{Vertex, VertexKind};
use crate::samplers::IndependentSampler;
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// Name of the saved-chain layout; a chain saved under another name is refused.
pub const FORMAT: &str = "mlt-path-chain-1";

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedChain {
    format: String,
    /// The current path, light end first.
    vertices: Vec<SavedVertex>,
    /// f_j of the path (RGB, f32 bits) and its film position (pixels, f32 bits).
    f: [u32; 3],
    raster: [u32; 2],
    /// f* (f64 bits), the state's unit splats and p_L (f64 bits) if computed.
    f_star: u64,
    splats: Vec<([u32; 2], [u32; 3])>,
    p_large: Option<u64>,
    sampler: IndependentSampler,
    stats: ChainStats,
    per_mutation: Vec<SavedCounts>,
}

#[derive(Clone, Copy, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum SavedKind {
    Camera,
    Light,
    Surface,
    Medium,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedVertex {
    kind: SavedKind,
    p: [u32; 3],
    ng: [u32; 3],
    /// Shading frame s, t, n.
    frame: [[u32; 3]; 3],
    uv: [u32; 2],
    shape: u32,
    emitter: Option<u32>,
    medium: Option<u32>,
    delta: bool,
    infinite: bool,
    beta: [u32; 3],
    pdf_fwd: u32,
    pdf_rev: u32,
    rr_weight: u32,
    seg_fwd: u32,
    seg_rev: u32,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedCounts {
    name: String,
    proposals: u64,
    acceptances: u64,
    /// f64 bits.
    acceptance: u64,
    failed: u64,
    zero_t: u64,
    negative_t: u64,
    non_finite: u64,
    zero_f: u64,
}

fn b3(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

fn v3(a: [u32; 3]) -> Vec3 {
    Vec3::from_array(a.map(f32::from_bits))
}

fn b2(v: Vec2) -> [u32; 2] {
    v.to_array().map(f32::to_bits)
}

fn v2(a: [u32; 2]) -> Vec2 {
    Vec2::from_array(a.map(f32::from_bits))
}

impl SavedVertex {
    fn of(v: &Vertex) -> SavedVertex {
        // Destructured in full: a field added to `Vertex` fails to compile here until it is
        // saved too.
        let Vertex {
            kind,
            p,
            ng,
            frame,
            uv,
            shape,
            emitter,
            medium,
            delta,
            infinite,
            beta,
            pdf_fwd,
            pdf_rev,
            rr_weight,
            seg_fwd,
            seg_rev,
        } = *v;
        SavedVertex {
            kind: match kind {
                VertexKind::Camera => SavedKind::Camera,
                VertexKind::Light => SavedKind::Light,
                VertexKind::Surface => SavedKind::Surface,
                VertexKind::Medium => SavedKind::Medium,
            },
            p: b3(p),
            ng: b3(ng),
            frame: [b3(frame.s), b3(frame.t), b3(frame.n)],
            uv: b2(uv),
            shape,
            emitter,
            medium,
            delta,
            infinite,
            beta: b3(beta),
            pdf_fwd: pdf_fwd.to_bits(),
            pdf_rev: pdf_rev.to_bits(),
            rr_weight: rr_weight.to_bits(),
            seg_fwd: seg_fwd.to_bits(),
            seg_rev: seg_rev.to_bits(),
        }
    }

    fn vertex(&self) -> Vertex {
        Vertex {
            kind: match self.kind {
                SavedKind::Camera => VertexKind::Camera,
                SavedKind::Light => VertexKind::Light,
                SavedKind::Surface => VertexKind::Surface,
                SavedKind::Medium => VertexKind::Medium,
            },
            p: v3(self.p),
            ng: v3(self.ng),
            frame: Frame {
                s: v3(self.frame[0]),
                t: v3(self.frame[1]),
                n: v3(self.frame[2]),
            },
            uv: v2(self.uv),
            shape: self.shape,
            emitter: self.emitter,
            medium: self.medium,
            delta: self.delta,
            infinite: self.infinite,
            beta: v3(self.beta),
            pdf_fwd: f32::from_bits(self.pdf_fwd),
            pdf_rev: f32::from_bits(self.pdf_rev),
            rr_weight: f32::from_bits(self.rr_weight),
            seg_fwd: f32::from_bits(self.seg_fwd),
            seg_rev: f32::from_bits(self.seg_rev),
        }
    }
}

impl SavedCounts {
    fn of(m: &MutationStats) -> SavedCounts {
        let MutationStats {
            name,
            proposals,
            acceptances,
            acceptance,
            failed,
            zero_t,
            negative_t,
            non_finite,
            zero_f,
        } = m;
        SavedCounts {
            name: name.clone(),
            proposals: *proposals,
            acceptances: *acceptances,
            acceptance: acceptance.to_bits(),
            failed: *failed,
            zero_t: *zero_t,
            negative_t: *negative_t,
            non_finite: *non_finite,
            zero_f: *zero_f,
        }
    }

    fn stats(&self) -> MutationStats {
        MutationStats {
            name: self.name.clone(),
            proposals: self.proposals,
            acceptances: self.acceptances,
            acceptance: f64::from_bits(self.acceptance),
            failed: self.failed,
            zero_t: self.zero_t,
            negative_t: self.negative_t,
            non_finite: self.non_finite,
            zero_f: self.zero_f,
        }
    }
}

fn invalid(message: String) -> serde_json::Error {
    <serde_json::Error as serde::de::Error>::custom(message)
}

impl PathFamily<'_> {
    /// Refuses vertex `k` of an `n`-vertex saved path unless its kind fits its place and its
    /// indices name objects of this scene (what the chain's code indexes with).
    fn check_vertex(&self, k: usize, n: usize, v: &Vertex) -> Result<(), String> {
        let scene = self.scene;
        let place_ok = match v.kind {
            VertexKind::Light => k == 0,
            VertexKind::Camera => k + 1 == n,
            VertexKind::Surface | VertexKind::Medium => k > 0 && k + 1 < n,
        };
        if !place_ok {
            return Err(format!(
                "vertex {k} of {n} is a {:?} vertex (the light end comes first, the camera last)",
                v.kind
            ));
        }
        let shape_ok = match v.kind {
            VertexKind::Surface => (v.shape as usize) < scene.shapes.len(),
            _ => v.shape == u32::MAX || (v.shape as usize) < scene.shapes.len(),
        };
        let emitter_ok = v
            .emitter
            .is_none_or(|e| (e as usize) < scene.emitters.len());
        let medium_ok = match (v.kind, v.medium) {
            (VertexKind::Medium, None) => false,
            (_, m) => m.is_none_or(|m| (m as usize) < scene.media.len()),
        };
        if !(shape_ok && emitter_ok && medium_ok) {
            return Err(format!(
                "vertex {k} names shape {}, emitter {:?}, medium {:?}; the scene has {} shapes, {} emitters, {} media",
                v.shape,
                v.emitter,
                v.medium,
                scene.shapes.len(),
                scene.emitters.len(),
                scene.media.len()
            ));
        }
        Ok(())
    }

    fn restore_chain(&self, s: SavedChain) -> Result<PathChain, String> {
        if s.format != FORMAT {
            return Err(format!(
                "chain format '{}', this build reads '{FORMAT}'",
                s.format
            ));
        }
        let vertices: Vec<Vertex> = s.vertices.iter().map(SavedVertex::vertex).collect();
        let n = vertices.len();
        if n == 1 || n > self.limits.max_vertices {
            return Err(format!(
                "a path of {n} vertices (this render allows 2 to {})",
                self.limits.max_vertices
            ));
        }
        for (k, v) in vertices.iter().enumerate() {
            self.check_vertex(k, n, v)?;
        }
        let f_star = f64::from_bits(s.f_star);
        if !(f_star.is_finite() && f_star >= 0.0) || (n == 0 && f_star != 0.0) {
            return Err(format!("f* = {f_star} for a path of {n} vertices"));
        }
        if s.splats.len() > 1 {
            return Err(format!(
                "{} splats for one path (a path has one)",
                s.splats.len()
            ));
        }
        let saved: Vec<&str> = s.per_mutation.iter().map(|c| c.name.as_str()).collect();
        // A chain saved without walk counters by a render whose walks are configured was
        // saved in the fallback (its bootstrap found only the walks' paths, so its chains
        // render every path): the resumed render keeps that choice, as it has no bootstrap to
        // make it again. Every chain of a checkpoint carries the same counters.
        if self.walks_on() && saved.last() != Some(&"camera_walks") {
            self.set_walks_fallback();
        }
        let names = self.counter_names();
        if saved != names {
            return Err(format!(
                "counters of the mutations {saved:?}, this render runs {names:?}"
            ));
        }
        Ok(PathChain {
            invalid: None,
            state: State {
                path: MltPath::unevaluated(vertices)
                    .with_f(v3(s.f).as_dvec3())
                    .at(v2(s.raster)),
                f_star,
                splats: s.splats.first().map(|&(raster, value)| Splat {
                    raster: v2(raster),
                    value: v3(value),
                }),
                p_large: s.p_large.map(f64::from_bits),
            },
            sampler: s.sampler,
            stats: s.stats,
            per_mutation: s.per_mutation.iter().map(SavedCounts::stats).collect(),
        })
    }
}

impl ChainSaver<PathChain> for PathFamily<'_> {
    fn copy(&self, chain: &PathChain) -> PathChain {
        chain.clone()
    }

    fn save(&self, chain: &PathChain) -> Result<serde_json::Value, serde_json::Error> {
        let st = &chain.state;
        serde_json::to_value(SavedChain {
            format: FORMAT.to_string(),
            vertices: st.path.vertices.iter().map(SavedVertex::of).collect(),
            f: b3(st.path.f.as_vec3()),
            raster: b2(st.path.raster),
            f_star: st.f_star.to_bits(),
            splats: st
                .splats
                .iter()
                .map(|s| (b2(s.raster), b3(s.value)))
                .collect(),
            p_large: st.p_large.map(f64::to_bits),
            sampler: chain.sampler.clone(),
            stats: chain.stats,
            per_mutation: chain.per_mutation.iter().map(SavedCounts::of).collect(),
        })
    }

    fn restore(&self, saved: serde_json::Value) -> Result<PathChain, serde_json::Error> {
        let s: SavedChain = serde_json::from_value(saved)?;
        self.restore_chain(s).map_err(invalid)
    }
}
