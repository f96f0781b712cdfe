//! Limits that protect the machine from a scene asking for more than it can give: the film's
//! pixel count, the longest path, and an estimate of the memory the scene will need (film,
//! meshes with their BVH, volume grids, and for the MLT integrators the bootstrap, the chains
//! and the chains' films), all checked while loading, before the big allocations (the BVH is
//! built and the film allocated only after every check passed). An integrator chosen after
//! loading (`--integrator`) is checked against the same estimate by
//! [`check_integrator_memory`] before it renders.
//!
//! Defaults ([`Limits::default`]): 2²⁶ pixels (8192 × 8192), path depth 10 000 (the integrators
//! themselves accept at most 100 000), memory 8 GiB.
//! Each can be raised from the command line (`--max-pixels`, `--max-path-depth`,
//! `--max-memory`) or the environment (`PATHSPACE_MAX_PIXELS`, `PATHSPACE_MAX_PATH_DEPTH`,
//! `PATHSPACE_MAX_MEMORY`); the error for an exceeded limit names both.
//!
//! The memory estimate is deliberately simple (bytes per pixel, per vertex, per triangle and per
//! voxel, see the constants below); it is meant to refuse the absurd, not to predict the
//! resident size to the byte. Textures are not counted: the image decoder enforces its own
//! allocation limit.

use crate::integrators::markov::GROUP;
use crate::integrators::pssmlt::settings::{MltKind, MltSettings, MAX_DEFAULT_CHAINS};
use crate::integrators::Integrator;
use crate::loader::{LoadError, Location};

// The per-item sizes below are calibrated against the peak resident size of renders that make
// one kind of allocation large (`benches/memory.sh`, 2026-12-24; measured bytes per item in
// each comment). They are rounded up: the estimate should not fall below what a render uses.

/// Estimated bytes per film pixel: the accumulation film (Σ L, Σ L² in f64, a u32 count), the
/// output image and variance image (f32 RGB each), and the EXR and PNG encoders' copies and
/// buffers (measured: 104 B per pixel at 2048², path tracer, EXR + PNG written).
pub const FILM_BYTES_PER_PIXEL: u64 = 24 + 24 + 4 + 12 + 12 + 32;
/// Estimated bytes per mesh vertex: position, normal, uv (f32).
pub const MESH_BYTES_PER_VERTEX: u64 = 12 + 12 + 8;
/// Estimated bytes per triangle: the index triple plus the BVH at its peak (the binary build
/// with its temporaries, then the collapsed 4-wide tree and its triangle records), measured
/// with the vertices: 433 B per triangle at 2 × 10⁶ triangles, 498 B at 5 × 10⁵.
pub const MESH_BYTES_PER_TRIANGLE: u64 = 12 + 436;
/// Estimated bytes per volume value (f32), including the majorant grid and the copy made while
/// reading (measured: 7.8 B per value at 256³).
pub const GRID_BYTES_PER_VALUE: u64 = 4 + 4 + 1;
/// Estimated bytes per MLT bootstrap sample (`integrators::markov::bootstrap`): its
/// contribution f* (f64) in the evaluation chunks, its running sum in the start-state CDF, and
/// its index, alive together (measured: 23.8 B per sample at 4 × 10⁶). `mmlt` draws
/// `luminance_samples` per path length.
pub const MLT_BOOTSTRAP_BYTES_PER_SAMPLE: u64 = 8 + 8 + 8;
/// Estimated fixed bytes per MLT chain: its state's fixed part (streams or path header,
/// counters), its stuck-chain monitor and the copy of both a checkpoint keeps (measured with
/// the segments below: 3.3 kB per chain of `mlt` on short paths, 65 536 chains).
pub const MLT_CHAIN_BYTES: u64 = 3072;
/// Estimated bytes per path segment of `max_depth` of one MLT chain's state: path vertices or
/// primary-sample coordinates, current and proposed, and the checkpoint's copy. Charged at
/// `max_depth` although chains' paths are mostly shorter (measured on a ρ = 0.98 furnace,
/// 65 536 chains: 3.3 kB per chain at max_depth 8, 6.4 kB at 32, 10.4 kB at 128).
pub const MLT_CHAIN_BYTES_PER_SEGMENT: u64 = 160;
/// The path length (segments) assumed for chains of an unbounded `max_depth` (Russian
/// roulette or the large step's length distribution keep paths short on average).
pub const MLT_NOMINAL_DEPTH: u64 = 64;
/// Estimated bytes per film pixel of the MLT driver: the splat sums of one film per chain
/// running at once ([`GROUP`] films of 24 B; their Σ L, Σ L² and count are allocated zeroed and
/// never written, so the system does not back them), the driver's splat sums (24 B), the
/// batch-means group sums (up to 8 groups × 24 B), and the copies of the last two a checkpoint
/// keeps (measured without a checkpoint: 388 B per pixel at 1024²).
pub const MLT_FILM_BYTES_PER_PIXEL: u64 = GROUP as u64 * 24 + (24 + 8 * 24) * 2;

/// Limits checked while loading a scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Largest film, in pixels (width · height).
    pub max_pixels: u64,
    /// Largest finite `max_depth` (and `rr_depth`) an integrator may ask for, in path segments.
    /// `max_depth = -1` (unbounded, ended by Russian roulette) stays allowed.
    pub max_path_depth: u64,
    /// Largest memory estimate of the scene, in bytes.
    pub max_memory: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_pixels: 1 << 26,
            max_path_depth: 10_000,
            max_memory: 8 << 30,
        }
    }
}

/// Which limit an error is about, with the flag and environment variable that raise it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    Pixels,
    PathDepth,
    Memory,
}

impl Limit {
    /// The command-line flag that raises this limit.
    pub fn flag(self) -> &'static str {
        match self {
            Limit::Pixels => "--max-pixels",
            Limit::PathDepth => "--max-path-depth",
            Limit::Memory => "--max-memory",
        }
    }

    /// The environment variable that raises this limit.
    pub fn env_var(self) -> &'static str {
        match self {
            Limit::Pixels => "PATHSPACE_MAX_PIXELS",
            Limit::PathDepth => "PATHSPACE_MAX_PATH_DEPTH",
            Limit::Memory => "PATHSPACE_MAX_MEMORY",
        }
    }

    /// "raise it with --flag or the ENV environment variable".
    pub fn how_to_raise(self) -> String {
        format!(
            "raise the limit with {} or the {} environment variable",
            self.flag(),
            self.env_var()
        )
    }
}

/// Parses a memory size: a whole number of bytes with an optional binary suffix `K`, `M`, `G`,
/// `T` (optionally followed by `B` or `iB`), e.g. `512M`, `16GiB`, `1073741824`.
pub fn parse_memory_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let upper = t.to_ascii_uppercase();
    let digits_end = upper
        .find(|c: char| !c.is_ascii_digit())
        .unwrap_or(upper.len());
    let (num, suffix) = upper.split_at(digits_end);
    let shift = match suffix.trim() {
        "" | "B" => 0,
        "K" | "KB" | "KIB" => 10,
        "M" | "MB" | "MIB" => 20,
        "G" | "GB" | "GIB" => 30,
        "T" | "TB" | "TIB" => 40,
        _ => return Err(format!("cannot parse memory size '{t}' (e.g. 512M, 16G)")),
    };
    let n: u64 = num
        .parse()
        .map_err(|_| format!("cannot parse memory size '{t}' (e.g. 512M, 16G)"))?;
    n.checked_mul(1u64 << shift)
        .ok_or_else(|| format!("memory size '{t}' is too large"))
}

/// Formats a byte count for messages (`1.5 GiB`).
pub fn format_bytes(b: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// The memory estimate of a scene, by kind, in bytes; kept in [`crate::scene::Scene::memory`]
/// with the limit it was checked against.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MemoryEstimate {
    pub film: u64,
    pub meshes: u64,
    pub grids: u64,
    /// The MLT driver's bootstrap, chains and films ([`MltMemory`]); 0 for other integrators.
    pub mlt: u64,
    /// The memory limit the estimate was checked against (`Limits::max_memory`).
    pub limit: u64,
}

/// What a [`MemoryEstimate::charge`] is for.
#[derive(Clone, Copy, Debug)]
pub(super) enum Charge {
    Film,
    Mesh,
    Grid,
    Mlt,
}

/// The estimated memory of one MLT render's driver (`integrators::markov`), in bytes, by part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MltMemory {
    /// Bootstrap samples in all (`luminance_samples` × classes; classes = `max_depth` for
    /// `mmlt`, else 1).
    pub bootstrap_samples: u64,
    /// Chains: the `chains` parameter, or the most the default picks ([`MAX_DEFAULT_CHAINS`]).
    pub chains: u64,
    /// Bytes of the bootstrap ([`MLT_BOOTSTRAP_BYTES_PER_SAMPLE`] each).
    pub bootstrap: u64,
    /// Bytes of the chains' states ([`MLT_CHAIN_BYTES`] + [`MLT_CHAIN_BYTES_PER_SEGMENT`] per
    /// segment of `max_depth`, or of [`MLT_NOMINAL_DEPTH`] when unbounded).
    pub chain_states: u64,
    /// Bytes of the per-chain films and splat sums ([`MLT_FILM_BYTES_PER_PIXEL`]).
    pub films: u64,
}

impl MltMemory {
    /// The estimate for `settings` on a film of `pixels` pixels.
    pub fn of(settings: &MltSettings, pixels: u64) -> MltMemory {
        let classes = match settings.kind {
            MltKind::Mmlt => u64::from(settings.max_depth),
            _ => 1,
        };
        let bootstrap_samples = settings.luminance_samples.saturating_mul(classes);
        let chains = settings.chains.map_or(MAX_DEFAULT_CHAINS, u64::from);
        let depth = if settings.max_depth == u32::MAX {
            MLT_NOMINAL_DEPTH
        } else {
            u64::from(settings.max_depth)
        };
        let per_chain = MLT_CHAIN_BYTES.saturating_add(depth * MLT_CHAIN_BYTES_PER_SEGMENT);
        MltMemory {
            bootstrap_samples,
            chains,
            bootstrap: bootstrap_samples.saturating_mul(MLT_BOOTSTRAP_BYTES_PER_SAMPLE),
            chain_states: chains.saturating_mul(per_chain),
            films: pixels.saturating_mul(MLT_FILM_BYTES_PER_PIXEL),
        }
    }

    pub fn total(&self) -> u64 {
        self.bootstrap
            .saturating_add(self.chain_states)
            .saturating_add(self.films)
    }
}

/// Checks `integrator` (the one about to render `scene`, perhaps not the scene file's) against
/// the scene's memory estimate and limit: for MLT, the scene's film, meshes and grids plus
/// [`MltMemory`] must stay within the limit. Returns the render's estimate (the scene's with
/// this integrator's part). The error names the integrator's line (the scene file's
/// `<integrator>`, or the scene when it has none), the parts and how to raise the limit.
pub fn check_integrator_memory(
    scene: &crate::scene::Scene,
    integrator: &Integrator,
) -> Result<MemoryEstimate, LoadError> {
    let mut memory = scene.memory.clone();
    memory.mlt = 0;
    memory.charge_integrator(integrator, scene.film.width, scene.film.height)?;
    Ok(memory)
}

/// The process's peak resident set size so far, in bytes (Linux: `VmHWM` of
/// `/proc/self/status`), to set beside the [`MemoryEstimate`] in the statistics; `None` where
/// the system does not report it.
pub fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line
        .trim_start_matches("VmHWM:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    kib.checked_mul(1024)
}

impl MemoryEstimate {
    /// The whole estimate, in bytes.
    pub fn total(&self) -> u64 {
        self.film
            .saturating_add(self.meshes)
            .saturating_add(self.grids)
            .saturating_add(self.mlt)
    }

    /// Charges what `integrator` allocates beyond the film on a `width`×`height` film (only the
    /// MLT driver allocates by its parameters) and refuses it if the total passes the limit.
    pub(super) fn charge_integrator(
        &mut self,
        integrator: &Integrator,
        width: u32,
        height: u32,
    ) -> Result<(), LoadError> {
        let Integrator::Mlt(s) = integrator else {
            return Ok(());
        };
        let m = MltMemory::of(s, u64::from(width) * u64::from(height));
        let what = format!(
            "integrator '{}' (bootstrap of {} samples: {}; {} chains: {}; chain films: {})",
            s.name(),
            m.bootstrap_samples,
            format_bytes(m.bootstrap),
            m.chains,
            format_bytes(m.chain_states),
            format_bytes(m.films)
        );
        let limit = self.limit;
        self.charge(Charge::Mlt, m.total(), &what, limit, &s.location)
    }

    /// Adds `bytes` for `what` (described in the message) and refuses the scene at `loc` if the
    /// total passes `limit`.
    pub(super) fn charge(
        &mut self,
        kind: Charge,
        bytes: u64,
        what: &str,
        limit: u64,
        loc: &Location,
    ) -> Result<(), LoadError> {
        let slot = match kind {
            Charge::Film => &mut self.film,
            Charge::Mesh => &mut self.meshes,
            Charge::Grid => &mut self.grids,
            Charge::Mlt => &mut self.mlt,
        };
        *slot = slot.saturating_add(bytes);
        if self.total() <= limit {
            return Ok(());
        }
        Err(LoadError::at(
            loc,
            format!(
                "{what} needs an estimated {}, bringing the scene to {} (film {}, meshes {}, \
                 grids {}, MLT {}), over the memory limit of {}; {}",
                format_bytes(bytes),
                format_bytes(self.total()),
                format_bytes(self.film),
                format_bytes(self.meshes),
                format_bytes(self.grids),
                format_bytes(self.mlt),
                format_bytes(limit),
                Limit::Memory.how_to_raise()
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_sizes() {
        assert_eq!(parse_memory_size("1024"), Ok(1024));
        assert_eq!(parse_memory_size("512M"), Ok(512 << 20));
        assert_eq!(parse_memory_size("16GiB"), Ok(16 << 30));
        assert_eq!(parse_memory_size("2 tb"), Ok(2 << 40));
        assert!(parse_memory_size("lots").is_err());
        assert!(parse_memory_size("1.5G").is_err());
        assert!(parse_memory_size("").is_err());
        assert!(parse_memory_size("99999999999T").is_err());
        assert_eq!(format_bytes(1536 << 20), "1.5 GiB");
        assert_eq!(format_bytes(12), "12 B");
    }
}
