//! Checkpoints and partial films: the state of an unfinished render (`<output>.ckpt`) or of one
//! shard of a render (`<output>.part`), in one versioned binary format, written atomically.
//!
//! Layout (all integers and floats little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `PSSTATE\0` |
//! | 4 | format version ([`VERSION`]; versions [`OLDEST_VERSION`]..=[`VERSION`] are read) |
//! | 8 | header length H |
//! | H | header: JSON of [`Header`] (kind, settings hash, shard, estimator state) |
//! | 4 + 4 | film width, height |
//! | 1 | 1 if the film has light-tracing/MLT splat sums, else 0 |
//! | per pixel | Σ L (3 × f64), Σ L² (3 × f64), sample count (u32), splat sums (3 × f64, if present) |
//! | 8 | FNV-1a 64 of every byte before it (detects truncated or damaged files) |
//!
//! The film is stored as raw f64 sums, never through EXR, so a resumed render continues from
//! exactly the numbers it stopped with. The estimator's state is a closed set
//! ([`EstimatorState`]): the pixel driver's next sample index, or an MLT driver's chains.
//!
//! Versions. 1: pixel, `pssmlt` and `mmlt` states. 2: also path-space `mlt` chains
//! (`integrators::mlt::saved`, floats as bit patterns). 3 (this build): a state may stop
//! inside a pass or round — the pixel driver's [`PartialPass`] (the tiles of the interrupted
//! pass already in the film) and the MLT driver's `next_group`/`round_steps` (the chain groups
//! of the interrupted round already run). The byte layout is the same, so version-1 and -2
//! files are read as before (their states are at pass or round boundaries); a file of a later
//! version (or version 0) is refused with both numbers named, and a build that reads only
//! versions up to 2 refuses a version-3 file rather than ignoring the partial pass and
//! counting its tiles' samples twice.
//!
//! Writes go to `<path>.tmp-<pid>`, are flushed to disk, then renamed over `path`: a process
//! killed during a write leaves the previous file intact. For testing that, the environment
//! variable `PATHSPACE_TEST_ABORT_CHECKPOINT=k` aborts the process half-way through the k-th
//! write (1-based) it makes.
//!
//! The settings hash ([`settings_hash`]) covers the scene file's bytes, the `-D` defines and
//! every setting that changes the samples taken (integrator and its parameters, budget, seed):
//! a checkpoint or shard from anything else is refused.

use crate::film::Film;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// File magic.
pub const MAGIC: &[u8; 8] = b"PSSTATE\0";
/// Format version written (see the module documentation).
pub const VERSION: u32 = 3;
/// Oldest format version read; versions outside `OLDEST_VERSION..=VERSION` are refused.
pub const OLDEST_VERSION: u32 = 1;

/// Errors reading or writing a checkpoint or partial film.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("{path}: not a pathspace checkpoint or partial film (bad magic)")]
    BadMagic { path: String },
    #[error("{path}: format version {found}, this build reads versions {oldest} to {newest} (written by another pathspace build?)")]
    Version {
        path: String,
        found: u32,
        oldest: u32,
        newest: u32,
    },
    #[error("{path}: damaged or truncated (at byte {offset}: {message})")]
    Damaged {
        path: String,
        offset: u64,
        message: String,
    },
    #[error("{path}: made with different settings (settings hash {found}, this render {expected}): {detail}; refusing to continue from it")]
    Mismatch {
        path: String,
        found: String,
        expected: String,
        detail: String,
    },
}

/// What a file is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FileKind {
    /// An unfinished render, to be continued with `--resume`.
    Checkpoint,
    /// One finished shard of a render, to be combined with `pathspace merge`.
    Partial,
}

/// State of the pixel driver (`path`, `volpath`, `volpathmis`, `bdpt`): samples
/// `first_sample..next_sample` of every pixel of the crop window are in the film.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PixelState {
    pub first_sample: u32,
    pub next_sample: u32,
    /// Seconds of rendering so far (continued by a time budget).
    pub seconds: f64,
    pub rays: u64,
    pub shadow_rays: u64,
    pub media_loop_paths: u64,
    pub invalid: u64,
    /// The pass `next_sample..partial_pass.end` was interrupted with some of its tiles done:
    /// those are in the film too (format version 3; `None` in older files and at pass
    /// boundaries).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partial_pass: Option<PartialPass>,
}

/// The tiles of an interrupted pass that are in the film. Tiles are the pixel driver's 32×32
/// tiles of the crop window, numbered row-major (`render::TILE`).
///
/// A tile's pixel sums belong to it alone, so any set of done tiles can be in the film. Its
/// light-tracing splats (`bdpt`) land anywhere, and a render that runs through adds them tile
/// after tile in index order; to keep that order, only the splats of the leading done tiles
/// (`splats_through`) are in the film's splat sums and those of later done tiles wait in
/// `pending` until the tiles before them are done.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PartialPass {
    /// End (exclusive) of the pass's sample indices.
    pub end: u32,
    /// The done tiles, ascending.
    pub done: Vec<u32>,
    /// Tiles `0..splats_through` are all done and their splats are in the film.
    pub splats_through: u32,
    /// The splats of done tiles from `splats_through` on, by tile (ascending), in sample order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pending: Vec<PendingSplats>,
}

/// One done tile's light-tracing splats that are not yet in the film.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PendingSplats {
    pub tile: u32,
    /// (raster x, raster y, r, g, b) as `f32` bit patterns, in sample order.
    pub splats: Vec<[u32; 5]>,
}

/// The estimator's state: a closed set, one variant per driver.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorState {
    Pixel(PixelState),
    /// The Markov-chain driver's state (bootstrap constant, chains, statistics) as it
    /// serialises it (`integrators::markov::MltSnapshot`): `pssmlt`, `mmlt` and path-space
    /// `mlt` (format version 2 on; the name stays for the file format).
    Pssmlt(serde_json::Value),
}

/// The header of a checkpoint or partial film.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    pub kind: FileKind,
    /// [`settings_hash`] as 16 hex digits.
    pub settings_hash: String,
    /// What the hash covered, readable (for the refusal message).
    pub settings: String,
    /// Shard (index, count) of a sharded render; (0, 1) otherwise.
    pub shard: (u32, u32),
    pub seed: u64,
    pub integrator: String,
    /// The crop window (x, y, width, height) written to the image.
    pub crop: (u32, u32, u32, u32),
    pub estimator: EstimatorState,
}

/// A checkpoint or partial film in memory.
#[derive(Clone, Debug)]
pub struct StateFile {
    pub header: Header,
    pub film: Film,
}

/// FNV-1a, 64 bit: a stable hash for change detection (not for security).
#[derive(Clone, Copy, Debug)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// The settings hash: scene file bytes, then each define and the settings text, each
/// length-prefixed so that no two different inputs concatenate alike.
pub fn settings_hash(scene_bytes: &[u8], defines: &[(String, String)], settings: &str) -> u64 {
    let mut h = Fnv64::default();
    let mut field = |b: &[u8]| {
        h.update(&(b.len() as u64).to_le_bytes());
        h.update(b);
    };
    field(scene_bytes);
    for (k, v) in defines {
        field(k.as_bytes());
        field(v.as_bytes());
    }
    field(settings.as_bytes());
    h.finish()
}

/// `path` with `suffix` appended to its file name (`out.exr` → `out.exr.ckpt`).
pub fn beside(path: &Path, suffix: &str) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(suffix);
    PathBuf::from(s)
}

fn io(path: &Path, e: impl std::fmt::Display) -> CheckpointError {
    CheckpointError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Serialises `file` to bytes (see the module documentation).
pub fn encode(file: &StateFile) -> Vec<u8> {
    let header = serde_json::to_vec(&file.header).unwrap_or_default();
    let f = &file.film;
    let n = f.sum.len();
    let has_splat = !f.splat.is_empty();
    let mut out = Vec::with_capacity(64 + header.len() + n * (52 + 24 * has_splat as usize));
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(&f.width.to_le_bytes());
    out.extend_from_slice(&f.height.to_le_bytes());
    out.push(has_splat as u8);
    for i in 0..n {
        for c in 0..3 {
            out.extend_from_slice(&f.sum[i][c].to_le_bytes());
        }
        for c in 0..3 {
            out.extend_from_slice(&f.sum_sq[i][c].to_le_bytes());
        }
        out.extend_from_slice(&f.count[i].to_le_bytes());
        if has_splat {
            for c in 0..3 {
                out.extend_from_slice(&f.splat[i][c].to_le_bytes());
            }
        }
    }
    let mut h = Fnv64::default();
    h.update(&out);
    out.extend_from_slice(&h.finish().to_le_bytes());
    out
}

/// A bounds-checked little-endian reader.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], CheckpointError> {
        if self.bytes.len() - self.pos < n {
            return Err(CheckpointError::Damaged {
                path: self.path.display().to_string(),
                offset: self.pos as u64,
                message: format!("needs {n} more bytes, the file ends"),
            });
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, CheckpointError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Result<u64, CheckpointError> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn f64x3(&mut self) -> Result<[f64; 3], CheckpointError> {
        Ok([
            f64::from_bits(self.u64()?),
            f64::from_bits(self.u64()?),
            f64::from_bits(self.u64()?),
        ])
    }
}

/// Parses a file's bytes; `path` names it in errors.
pub fn decode(bytes: &[u8], path: &Path) -> Result<StateFile, CheckpointError> {
    let damaged = |offset: usize, message: String| CheckpointError::Damaged {
        path: path.display().to_string(),
        offset: offset as u64,
        message,
    };
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(CheckpointError::BadMagic {
            path: path.display().to_string(),
        });
    }
    let mut r = Reader {
        bytes,
        pos: 8,
        path,
    };
    let version = r.u32()?;
    if !(OLDEST_VERSION..=VERSION).contains(&version) {
        return Err(CheckpointError::Version {
            path: path.display().to_string(),
            found: version,
            oldest: OLDEST_VERSION,
            newest: VERSION,
        });
    }
    if bytes.len() < 8 + 4 + 8 + 8 {
        return Err(damaged(bytes.len(), "too short".into()));
    }
    let body = bytes.len() - 8;
    let mut h = Fnv64::default();
    h.update(&bytes[..body]);
    let mut stored = [0u8; 8];
    stored.copy_from_slice(&bytes[body..]);
    if u64::from_le_bytes(stored) != h.finish() {
        return Err(damaged(body, "checksum does not match".into()));
    }
    let header_len = r.u64()?;
    let header_len = usize::try_from(header_len)
        .map_err(|_| damaged(r.pos, format!("header length {header_len}")))?;
    let header_bytes = r.take(header_len)?;
    let header: Header =
        serde_json::from_slice(header_bytes).map_err(|e| damaged(20, format!("header: {e}")))?;
    let width = r.u32()?;
    let height = r.u32()?;
    let has_splat = r.take(1)?[0] != 0;
    let n = width as u64 * height as u64;
    let per_pixel = 52 + if has_splat { 24 } else { 0 };
    if n.checked_mul(per_pixel) != Some((body - r.pos) as u64) {
        return Err(damaged(
            r.pos,
            format!("a {width}×{height} film does not fit the remaining bytes"),
        ));
    }
    let mut film = Film::new(width, height);
    if has_splat {
        film.splat = vec![[0.0; 3]; n as usize];
    }
    for i in 0..n as usize {
        film.sum[i] = r.f64x3()?;
        film.sum_sq[i] = r.f64x3()?;
        film.count[i] = r.u32()?;
        if has_splat {
            film.splat[i] = r.f64x3()?;
        }
    }
    Ok(StateFile { header, film })
}

/// Reads a checkpoint or partial film.
pub fn read(path: &Path) -> Result<StateFile, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
    decode(&bytes, path)
}

/// Writes made by this process (for the abort test hook).
static WRITES: AtomicU64 = AtomicU64::new(0);

/// Writes `file` to `path` atomically: a temporary file beside it, flushed to disk, renamed.
pub fn write_atomic(path: &Path, file: &StateFile) -> Result<(), CheckpointError> {
    let bytes = encode(file);
    let tmp = beside(path, &format!(".tmp-{}", std::process::id()));
    let nth = WRITES.fetch_add(1, Ordering::SeqCst) + 1;
    let abort_at = std::env::var("PATHSPACE_TEST_ABORT_CHECKPOINT")
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok());
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        if abort_at == Some(nth) {
            // Test hook: die with half the file written, as a crash or kill would.
            f.write_all(&bytes[..bytes.len() / 2])?;
            f.sync_all()?;
            std::process::abort();
        }
        f.write_all(&bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(path, e)
    })
}

/// Refuses `file` unless it was made with `expected_hash`.
pub fn check_hash(
    path: &Path,
    file: &StateFile,
    expected_hash: u64,
    settings: &str,
) -> Result<(), CheckpointError> {
    let expected = format!("{expected_hash:016x}");
    if file.header.settings_hash == expected {
        return Ok(());
    }
    let detail = if file.header.settings != settings {
        format!(
            "it has settings [{}], this render [{}]",
            file.header.settings, settings
        )
    } else {
        "the scene file's contents or the -D defines differ".to_string()
    };
    Err(CheckpointError::Mismatch {
        path: path.display().to_string(),
        found: file.header.settings_hash.clone(),
        expected,
        detail,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> StateFile {
        let mut film = Film::new(3, 2);
        film.add(1, 1, crate::math::Rgb::new(0.5, 1.0, 0.1f32.next_up()));
        film.splat = vec![[0.25, 1e-300, -0.0]; 6];
        StateFile {
            header: Header {
                kind: FileKind::Checkpoint,
                settings_hash: format!("{:016x}", 42u64),
                settings: "s".into(),
                shard: (0, 1),
                seed: 7,
                integrator: "path".into(),
                crop: (0, 0, 3, 2),
                estimator: EstimatorState::Pixel(PixelState {
                    next_sample: 5,
                    partial_pass: Some(PartialPass {
                        end: 7,
                        done: vec![0, 2, 3],
                        splats_through: 1,
                        pending: vec![PendingSplats {
                            tile: 2,
                            splats: vec![[0x3f80_0000, 1, u32::MAX, 0, 0x7f7f_ffff]],
                        }],
                    }),
                    ..Default::default()
                }),
            },
            film,
        }
    }

    /// Encoding then decoding gives back every bit of the film and the header.
    #[test]
    fn round_trip_is_exact() {
        let f = sample();
        let g = decode(&encode(&f), Path::new("x")).unwrap();
        assert_eq!(g.film.width, 3);
        let bits = |v: &Vec<[f64; 3]>| {
            v.iter()
                .flat_map(|a| a.map(f64::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&g.film.sum), bits(&f.film.sum));
        assert_eq!(bits(&g.film.sum_sq), bits(&f.film.sum_sq));
        assert_eq!(bits(&g.film.splat), bits(&f.film.splat));
        assert_eq!(g.film.count, f.film.count);
        match (g.header.estimator, f.header.estimator) {
            // The interrupted pass's tiles and waiting splats (bit patterns) come back whole.
            (EstimatorState::Pixel(p), EstimatorState::Pixel(q)) => assert_eq!(p, q),
            other => panic!("{other:?}"),
        }
    }

    /// Every truncation and a flipped byte anywhere are typed errors, never a panic or a
    /// silently wrong film.
    #[test]
    fn damaged_files_are_refused() {
        let bytes = encode(&sample());
        for len in 0..bytes.len() {
            assert!(decode(&bytes[..len], Path::new("x")).is_err(), "len {len}");
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(decode(&b, Path::new("x")).is_err(), "byte {i}");
        }
    }

    /// `bytes` with its format version replaced by `v` and the checksum made valid again.
    fn with_version(bytes: &[u8], v: u32) -> Vec<u8> {
        let mut b = bytes[..bytes.len() - 8].to_vec();
        b[8..12].copy_from_slice(&v.to_le_bytes());
        let mut h = Fnv64::default();
        h.update(&b);
        b.extend_from_slice(&h.finish().to_le_bytes());
        b
    }

    /// Version-1 and -2 files (same layout, written by previous builds) are read with the
    /// same film and header; versions 0 and 4 are the typed `Version` error naming what is read.
    #[test]
    fn older_versions_are_read_and_unknown_ones_refused() {
        let bytes = encode(&sample());
        assert_eq!(
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]),
            3
        );
        for v in [1, 2] {
            let old = decode(&with_version(&bytes, v), Path::new("x")).unwrap();
            assert_eq!(old.film.sum, sample().film.sum);
            assert_eq!(old.header.seed, 7);
        }
        for v in [0, VERSION + 1] {
            match decode(&with_version(&bytes, v), Path::new("x")) {
                Err(
                    e @ CheckpointError::Version {
                        found,
                        oldest: 1,
                        newest: 3,
                        ..
                    },
                ) => {
                    assert_eq!(found, v);
                    assert!(e.to_string().contains("reads versions 1 to 3"), "{e}");
                }
                other => panic!("version {v}: {:?}", other.map(|f| f.header)),
            }
        }
    }

    /// The estimator state travels as JSON in the header: f64 values go through it bit for
    /// bit. These two are values serde_json's default (not `float_roundtrip`) parser reads one
    /// ulp off; a resumed MLT render scales by b and compares f*, so one ulp changes bytes.
    #[test]
    fn header_json_keeps_every_f64_bit() {
        let vals = [
            0.47585014163422357f64,
            98301.58813094409,
            8.265938434229253e-35,
            2.3466139586036047e-42,
            f64::MIN_POSITIVE,
            f64::MAX,
            1.0f64.next_up(),
        ];
        let v = serde_json::to_value(vals).unwrap();
        let mut f = sample();
        f.header.estimator = EstimatorState::Pssmlt(v);
        let g = decode(&encode(&f), Path::new("x")).unwrap();
        let EstimatorState::Pssmlt(v) = g.header.estimator else {
            panic!("estimator kind changed");
        };
        let back: Vec<f64> = serde_json::from_value(v).unwrap();
        for (a, b) in vals.iter().zip(&back) {
            assert_eq!(a.to_bits(), b.to_bits(), "{a:e} read back as {b:e}");
        }
    }

    #[test]
    fn hash_covers_every_field() {
        let d = |k: &str, v: &str| vec![(k.to_string(), v.to_string())];
        let base = settings_hash(b"scene", &d("a", "1"), "spp=4");
        assert_ne!(base, settings_hash(b"scene ", &d("a", "1"), "spp=4"));
        assert_ne!(base, settings_hash(b"scene", &d("a", "2"), "spp=4"));
        assert_ne!(base, settings_hash(b"scene", &d("a1", ""), "spp=4"));
        assert_ne!(base, settings_hash(b"scene", &d("a", "1"), "spp=8"));
        assert_eq!(base, settings_hash(b"scene", &d("a", "1"), "spp=4"));
    }
}
