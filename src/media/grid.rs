//! Volume data sources for media: Mitsuba's `gridvolume` (voxel grids read from `.vol` files)
//! and `constvolume`, with the texture lookup (filtering and wrapping) of Dr.Jit's `Texture3f`.
//!
//! Follows Mitsuba 3's `src/volumes/grid.cpp`, `src/volumes/const.cpp`,
//! `src/render/volumegrid.cpp` and Dr.Jit's `texture_impl.h`:
//!
//! * `.vol` format (little endian): bytes 'V','O','L'; version byte 3; i32 encoding (1 =
//!   float32, the only one supported); i32 xres, yres, zres; i32 channels; 6 × f32 bounding box
//!   (xmin, ymin, zmin, xmax, ymax, zmax); then xres·yres·zres·channels f32 values indexed
//!   `((z·yres + y)·xres + x)·channels + c` (x fastest).
//! * A lookup maps the world point through `to_local` (the inverse of `to_world`, preceded when
//!   `use_grid_bbox` is set by the map of the file's bounding box onto [0, 1]³) to texture
//!   coordinates p ∈ [0, 1]³. Voxel centres sit at (i + ½)/res. `trilinear`: pos = p·res − ½,
//!   interpolate the 8 voxels around floor(pos); `nearest`: voxel floor(p·res). Integer voxel
//!   indices outside [0, res) are wrapped by `wrap_mode`: `clamp` (to the edge voxel),
//!   `repeat` (modulo res), `mirror` (period 2·res reflection, edge voxel repeated).
//! * The volume's bounding box (what a heterogeneous medium clips rays to) is the world-space
//!   AABB of `to_world` applied to the texture-space unit cube, as Mitsuba's
//!   `Volume::update_bbox`.
//!
//! What the reader refuses (typed [`VolumeError`]s naming the file): a short or unreadable
//! header, bad magic, version ≠ 3, encoding ≠ 1, non-positive dimensions, channel counts other
//! than 1 or 3 (Mitsuba's 6-channel grids serve only microflake media, which we lack), and a
//! file whose length is not exactly 48 + 4·xres·yres·zres·channels bytes: this is checked
//! against the file's length *before* the data are allocated. NaN and ±∞ voxels are refused
//! (Mitsuba loads them silently, after which its majorant is NaN). Negative values are allowed
//! by the reader and refused by the media that use a volume as σ_t or albedo
//! (see [`super::MediumError`]); with `use_grid_bbox` a degenerate or non-finite bounding box is
//! refused.
//!
//! Parameters (Mitsuba 3 defaults): `filename`; `filter_type` "trilinear" | "nearest"
//! (default "trilinear"); `wrap_mode` "clamp" | "repeat" | "mirror" (default "clamp");
//! `use_grid_bbox` (default false); `to_world` (default identity); `constvolume`: `value`
//! (default 1).

use crate::math::Rgb;
use glam::{Mat4, Vec3};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Size of the `.vol` header in bytes.
pub const VOL_HEADER_BYTES: u64 = 48;

/// Errors of loading or configuring a volume; each names the file (or the plugin) concerned.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    #[error("{}: cannot read volume file: {source}", .path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a Mitsuba volume file: the header is {len} bytes long, expected at least 48", .path.display())]
    ShortHeader { path: PathBuf, len: u64 },
    #[error("{}: not a Mitsuba volume file: expected the magic bytes 'VOL', found {found:?}", .path.display())]
    BadMagic { path: PathBuf, found: [u8; 3] },
    #[error("{}: unsupported volume file version {version}: only version 3 is supported", .path.display())]
    BadVersion { path: PathBuf, version: u8 },
    #[error("{}: unsupported volume encoding {encoding}: only encoding 1 (float32) is supported", .path.display())]
    BadEncoding { path: PathBuf, encoding: i32 },
    #[error("{}: invalid grid dimensions {res:?}: every dimension must be positive", .path.display())]
    BadDimensions { path: PathBuf, res: [i32; 3] },
    #[error("{}: unsupported channel count {channels}: only 1 or 3 channels are supported", .path.display())]
    BadChannels { path: PathBuf, channels: i32 },
    #[error("{}: the header claims {res:?} voxels × {channels} channels = {expected} bytes of data, but the file holds {actual} bytes after the header", .path.display())]
    SizeMismatch {
        path: PathBuf,
        res: [u32; 3],
        channels: u32,
        expected: u64,
        actual: u64,
    },
    #[error("{}: voxel ({}, {}, {}) channel {channel} holds {value}: NaN and infinite values are not allowed", .path.display(), .voxel[0], .voxel[1], .voxel[2])]
    NonFiniteValue {
        path: PathBuf,
        voxel: [u32; 3],
        channel: u32,
        value: f32,
    },
    #[error("{}: use_grid_bbox is set but the file's bounding box [{min}, {max}] is degenerate or not finite", .path.display())]
    BadBoundingBox { path: PathBuf, min: Vec3, max: Vec3 },
    #[error("{}: invalid {name} \"{value}\", must be one of: {allowed}", .path.display())]
    BadParameter {
        path: PathBuf,
        name: &'static str,
        value: String,
        allowed: &'static str,
    },
}

/// Interpolation of a grid (Mitsuba `filter_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FilterType {
    /// Trilinear interpolation between voxel centres (default).
    #[default]
    Trilinear,
    /// The value of the voxel containing the point.
    Nearest,
}

/// Treatment of voxel indices outside the grid (Mitsuba `wrap_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WrapMode {
    /// Extend the edge voxels (default).
    #[default]
    Clamp,
    /// Tile the grid.
    Repeat,
    /// Tile the grid with every other copy mirrored.
    Mirror,
}

impl FilterType {
    /// Parses Mitsuba's `filter_type` string; `path` names the file for the error.
    pub fn parse(s: &str, path: &Path) -> Result<Self, VolumeError> {
        match s {
            "trilinear" => Ok(FilterType::Trilinear),
            "nearest" => Ok(FilterType::Nearest),
            _ => Err(VolumeError::BadParameter {
                path: path.to_path_buf(),
                name: "filter_type",
                value: s.to_string(),
                allowed: "\"nearest\" or \"trilinear\"",
            }),
        }
    }
}

impl WrapMode {
    /// Parses Mitsuba's `wrap_mode` string; `path` names the file for the error.
    pub fn parse(s: &str, path: &Path) -> Result<Self, VolumeError> {
        match s {
            "clamp" => Ok(WrapMode::Clamp),
            "repeat" => Ok(WrapMode::Repeat),
            "mirror" => Ok(WrapMode::Mirror),
            _ => Err(VolumeError::BadParameter {
                path: path.to_path_buf(),
                name: "wrap_mode",
                value: s.to_string(),
                allowed: "\"repeat\", \"mirror\", or \"clamp\"",
            }),
        }
    }

    /// Wraps an integer voxel index into [0, res) as Dr.Jit's `tex_wrap`.
    #[inline]
    pub fn wrap(self, i: i64, res: i64) -> i64 {
        match self {
            WrapMode::Clamp => i.clamp(0, res - 1),
            WrapMode::Repeat => i.rem_euclid(res),
            WrapMode::Mirror => {
                let m = i.rem_euclid(2 * res);
                if m < res {
                    m
                } else {
                    2 * res - 1 - m
                }
            }
        }
    }
}

/// The contents of a `.vol` file: resolution, channels, bounding box and voxel values.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeGridData {
    /// Voxels along x, y, z.
    pub res: [u32; 3],
    /// 1 or 3.
    pub channels: u32,
    /// Bounding box stored in the file (used only with `use_grid_bbox`), scene units.
    pub bbox_min: Vec3,
    pub bbox_max: Vec3,
    /// `res[0]·res[1]·res[2]·channels` values, x fastest, channels interleaved.
    pub data: Vec<f32>,
}

impl VolumeGridData {
    /// Reads a `.vol` file. See the module docs for what is refused.
    pub fn read(path: &Path) -> Result<Self, VolumeError> {
        let io = |source| VolumeError::Io {
            path: path.to_path_buf(),
            source,
        };
        // Only regular files: `/dev/zero` or a FIFO would read forever (or block on open).
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "not a regular file",
            )));
        }
        let mut file = std::fs::File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        Self::read_from(&mut file, len, path)
    }

    /// Reads `.vol` data of total length `len` bytes from `reader`; `path` names it in errors.
    pub fn read_from(reader: &mut impl Read, len: u64, path: &Path) -> Result<Self, VolumeError> {
        let p = || path.to_path_buf();
        if len < VOL_HEADER_BYTES {
            return Err(VolumeError::ShortHeader { path: p(), len });
        }
        let mut h = [0u8; VOL_HEADER_BYTES as usize];
        reader
            .read_exact(&mut h)
            .map_err(|source| VolumeError::Io { path: p(), source })?;
        let i32_at = |o: usize| i32::from_le_bytes([h[o], h[o + 1], h[o + 2], h[o + 3]]);
        let f32_at = |o: usize| f32::from_le_bytes([h[o], h[o + 1], h[o + 2], h[o + 3]]);
        if &h[0..3] != b"VOL" {
            return Err(VolumeError::BadMagic {
                path: p(),
                found: [h[0], h[1], h[2]],
            });
        }
        if h[3] != 3 {
            return Err(VolumeError::BadVersion {
                path: p(),
                version: h[3],
            });
        }
        let encoding = i32_at(4);
        if encoding != 1 {
            return Err(VolumeError::BadEncoding {
                path: p(),
                encoding,
            });
        }
        let res_i = [i32_at(8), i32_at(12), i32_at(16)];
        if res_i.iter().any(|&r| r <= 0) {
            return Err(VolumeError::BadDimensions {
                path: p(),
                res: res_i,
            });
        }
        let channels = i32_at(20);
        if channels != 1 && channels != 3 {
            return Err(VolumeError::BadChannels {
                path: p(),
                channels,
            });
        }
        let res = res_i.map(|r| r as u32);
        let channels = channels as u32;
        // At most 3 · (2³¹)³ · 4 < 2⁹⁶: computed in u128, compared before any allocation.
        let expected = res.iter().map(|&r| r as u128).product::<u128>() * channels as u128 * 4;
        let actual = len - VOL_HEADER_BYTES;
        if expected != actual as u128 {
            return Err(VolumeError::SizeMismatch {
                path: p(),
                res,
                channels,
                expected: u64::try_from(expected).unwrap_or(u64::MAX),
                actual,
            });
        }
        let bbox_min = Vec3::new(f32_at(24), f32_at(28), f32_at(32));
        let bbox_max = Vec3::new(f32_at(36), f32_at(40), f32_at(44));
        let mut bytes = vec![0u8; actual as usize];
        reader
            .read_exact(&mut bytes)
            .map_err(|source| VolumeError::Io { path: p(), source })?;
        let data: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let grid = VolumeGridData {
            res,
            channels,
            bbox_min,
            bbox_max,
            data,
        };
        grid.check_finite(path)?;
        Ok(grid)
    }

    /// Refuses NaN and ±∞ voxel values, naming the first offending voxel.
    pub fn check_finite(&self, path: &Path) -> Result<(), VolumeError> {
        if let Some(k) = self.data.iter().position(|v| !v.is_finite()) {
            let c = self.channels as usize;
            let (vox, channel) = (k / c, (k % c) as u32);
            let (nx, ny) = (self.res[0] as usize, self.res[1] as usize);
            return Err(VolumeError::NonFiniteValue {
                path: path.to_path_buf(),
                voxel: [
                    (vox % nx) as u32,
                    (vox / nx % ny) as u32,
                    (vox / (nx * ny)) as u32,
                ],
                channel,
                value: self.data[k],
            });
        }
        Ok(())
    }

    /// Encodes as a `.vol` file (version 3, float32), byte for byte as Mitsuba's
    /// `VolumeGrid::write`.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(48 + 4 * self.data.len());
        out.extend_from_slice(b"VOL");
        out.push(3);
        out.extend_from_slice(&1i32.to_le_bytes());
        for r in self.res {
            out.extend_from_slice(&(r as i32).to_le_bytes());
        }
        out.extend_from_slice(&(self.channels as i32).to_le_bytes());
        for v in [self.bbox_min.to_array(), self.bbox_max.to_array()].concat() {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in &self.data {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Writes [`to_bytes`](Self::to_bytes) to `path`.
    pub fn write(&self, path: &Path) -> Result<(), VolumeError> {
        std::fs::write(path, self.to_bytes()).map_err(|source| VolumeError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Value of voxel (x, y, z) (in range), channel c.
    #[inline]
    fn at(&self, x: usize, y: usize, z: usize, c: usize) -> f32 {
        let (nx, ny) = (self.res[0] as usize, self.res[1] as usize);
        self.data[((z * ny + y) * nx + x) * self.channels as usize + c]
    }

    /// Voxel (x, y, z) as a colour (1 channel broadcast to grey).
    #[inline]
    fn rgb(&self, x: usize, y: usize, z: usize) -> Rgb {
        if self.channels == 1 {
            Rgb::splat(self.at(x, y, z, 0))
        } else {
            Rgb::new(
                self.at(x, y, z, 0),
                self.at(x, y, z, 1),
                self.at(x, y, z, 2),
            )
        }
    }
}

/// World-space axis-aligned box of `to_world` applied to the unit cube.
fn unit_cube_bbox(to_world: &Mat4) -> (Vec3, Vec3) {
    let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for k in 0..8 {
        let c = Vec3::new((k & 1) as f32, ((k >> 1) & 1) as f32, ((k >> 2) & 1) as f32);
        let w = to_world.transform_point3(c);
        lo = lo.min(w);
        hi = hi.max(w);
    }
    (lo, hi)
}

/// Mitsuba `gridvolume`: a voxel grid with a filter, a wrap mode and a placement.
#[derive(Clone, Debug, PartialEq)]
pub struct GridVolume {
    /// File the grid came from (for messages), or a description.
    pub source: PathBuf,
    pub grid: VolumeGridData,
    pub filter: FilterType,
    pub wrap: WrapMode,
    /// World → texture coordinates ([0, 1]³ spans the grid).
    to_local: Mat4,
    bbox: (Vec3, Vec3),
    max: f32,
    min: f32,
}

impl GridVolume {
    /// Loads `path` and places it: `to_world` maps texture space (or, with `use_grid_bbox`, the
    /// file's bounding box) to the world.
    pub fn open(
        path: &Path,
        filter: FilterType,
        wrap: WrapMode,
        use_grid_bbox: bool,
        to_world: Mat4,
    ) -> Result<Self, VolumeError> {
        let grid = VolumeGridData::read(path)?;
        Self::new(
            path.to_path_buf(),
            grid,
            filter,
            wrap,
            use_grid_bbox,
            to_world,
        )
    }

    /// Places in-memory grid data; `source` names it in messages.
    pub fn new(
        source: PathBuf,
        grid: VolumeGridData,
        filter: FilterType,
        wrap: WrapMode,
        use_grid_bbox: bool,
        to_world: Mat4,
    ) -> Result<Self, VolumeError> {
        grid.check_finite(&source)?;
        let mut to_world = to_world;
        if use_grid_bbox {
            let ext = grid.bbox_max - grid.bbox_min;
            if !(grid.bbox_min.is_finite() && grid.bbox_max.is_finite() && ext.min_element() > 0.0)
            {
                return Err(VolumeError::BadBoundingBox {
                    path: source,
                    min: grid.bbox_min,
                    max: grid.bbox_max,
                });
            }
            // Mitsuba: to_local = scale(1/extents)·translate(−min)·to_world⁻¹.
            to_world = to_world * Mat4::from_translation(grid.bbox_min) * Mat4::from_scale(ext);
        }
        let max = grid.data.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let min = grid.data.iter().copied().fold(f32::INFINITY, f32::min);
        Ok(GridVolume {
            source,
            filter,
            wrap,
            to_local: to_world.inverse(),
            bbox: unit_cube_bbox(&to_world),
            max,
            min,
            grid,
        })
    }

    /// World → texture-space transform.
    #[inline]
    pub fn to_local(&self) -> &Mat4 {
        &self.to_local
    }

    /// Value at texture coordinates `p` (filtered and wrapped as configured).
    #[inline]
    pub fn eval_local(&self, p: Vec3) -> Rgb {
        let res = self.grid.res.map(|r| r as i64);
        let wrap = |i: i64, k: usize| self.wrap.wrap(i, res[k]) as usize;
        match self.filter {
            FilterType::Nearest => {
                let q = p * Vec3::new(res[0] as f32, res[1] as f32, res[2] as f32);
                let i = [q.x, q.y, q.z].map(|v| v.floor() as i64);
                self.grid.rgb(wrap(i[0], 0), wrap(i[1], 1), wrap(i[2], 2))
            }
            FilterType::Trilinear => {
                let q = p * Vec3::new(res[0] as f32, res[1] as f32, res[2] as f32) - 0.5;
                let f = q.floor();
                let w1 = q - f;
                let i0 = [f.x as i64, f.y as i64, f.z as i64];
                let xs = [wrap(i0[0], 0), wrap(i0[0] + 1, 0)];
                let ys = [wrap(i0[1], 1), wrap(i0[1] + 1, 1)];
                let zs = [wrap(i0[2], 2), wrap(i0[2] + 1, 2)];
                let wx = [1.0 - w1.x, w1.x];
                let wy = [1.0 - w1.y, w1.y];
                let wz = [1.0 - w1.z, w1.z];
                let mut acc = Rgb::ZERO;
                for (c, &z) in zs.iter().enumerate() {
                    for (b, &y) in ys.iter().enumerate() {
                        for (a, &x) in xs.iter().enumerate() {
                            acc += self.grid.rgb(x, y, z) * (wx[a] * wy[b] * wz[c]);
                        }
                    }
                }
                acc
            }
        }
    }

    /// Upper bound (over channels) of every lookup at texture coordinates in the box
    /// [`lo`, `hi`]: the maximum over all voxels the filter can touch there, after wrapping,
    /// widened by one voxel on each side against rounding. Trilinear values are convex
    /// combinations of voxels, so this is a true bound.
    pub fn max_over_local_box(&self, lo: Vec3, hi: Vec3) -> f32 {
        let mut axes: [Vec<usize>; 3] = Default::default();
        for (k, axis) in axes.iter_mut().enumerate() {
            let r = self.grid.res[k] as i64;
            let (a, b) = (lo[k] * r as f32, hi[k] * r as f32);
            let (a, b) = match self.filter {
                FilterType::Nearest => (a, b),
                FilterType::Trilinear => (a - 0.5, b + 0.5),
            };
            // Saturating float → int casts; NaN bounds give the whole axis.
            let (i0, i1) = if a.is_nan() || b.is_nan() {
                (i64::MIN / 4, i64::MAX / 4)
            } else {
                (
                    (a.floor() as i64).max(i64::MIN / 4) - 1,
                    (b.floor() as i64).min(i64::MAX / 4) + 1,
                )
            };
            let span_all = match self.wrap {
                WrapMode::Clamp => false,
                WrapMode::Repeat => i1 - i0 + 1 >= r,
                WrapMode::Mirror => i1 - i0 + 1 >= 2 * r,
            };
            if span_all {
                axis.extend(0..r as usize);
            } else if self.wrap == WrapMode::Clamp {
                axis.extend(i0.clamp(0, r - 1) as usize..=i1.clamp(0, r - 1) as usize);
            } else {
                axis.extend((i0..=i1).map(|i| self.wrap.wrap(i, r) as usize));
                axis.sort_unstable();
                axis.dedup();
            }
        }
        let mut m = f32::NEG_INFINITY;
        for &z in &axes[2] {
            for &y in &axes[1] {
                for &x in &axes[0] {
                    for c in 0..self.grid.channels as usize {
                        m = m.max(self.grid.at(x, y, z, c));
                    }
                }
            }
        }
        m
    }
}

/// Mitsuba `constvolume`: the same value everywhere; `to_world` only places its bounding box.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstVolume {
    /// The value (per channel; Mitsuba default 1).
    pub value: Rgb,
    bbox: (Vec3, Vec3),
}

impl ConstVolume {
    /// Constant `value`, bounding box = `to_world`(unit cube).
    pub fn new(value: Rgb, to_world: Mat4) -> Self {
        ConstVolume {
            value,
            bbox: unit_cube_bbox(&to_world),
        }
    }
}

/// The closed set of volume data sources.
#[derive(Clone, Debug, PartialEq)]
pub enum Volume {
    Const(ConstVolume),
    Grid(GridVolume),
}

impl Volume {
    /// A constant volume over the unit cube (Mitsuba's implicit volume for a plain value).
    pub fn constant(value: Rgb) -> Self {
        Volume::Const(ConstVolume::new(value, Mat4::IDENTITY))
    }

    /// Value at world point `p` (per channel).
    #[inline]
    pub fn eval(&self, p: Vec3) -> Rgb {
        match self {
            Volume::Const(c) => c.value,
            Volume::Grid(g) => g.eval_local(g.to_local.transform_point3(p)),
        }
    }

    /// Largest value over all voxels and channels (Mitsuba's `Volume::max`).
    pub fn max(&self) -> f32 {
        match self {
            Volume::Const(c) => c.value.max_element(),
            Volume::Grid(g) => g.max,
        }
    }

    /// Smallest value over all voxels and channels.
    pub fn min(&self) -> f32 {
        match self {
            Volume::Const(c) => c.value.min_element(),
            Volume::Grid(g) => g.min,
        }
    }

    /// True when the volume can differ between channels (a 3-channel grid or a non-grey
    /// constant).
    pub fn is_chromatic(&self) -> bool {
        match self {
            Volume::Const(c) => c.value.x != c.value.y || c.value.y != c.value.z,
            Volume::Grid(g) => g.grid.channels == 3,
        }
    }

    /// World-space bounding box (min, max) as Mitsuba's `Volume::bbox`.
    pub fn bbox(&self) -> (Vec3, Vec3) {
        match self {
            Volume::Const(c) => c.bbox,
            Volume::Grid(g) => g.bbox,
        }
    }

    /// Upper bound over channels of `eval` on the world-space box [`lo`, `hi`].
    pub fn max_over_world_box(&self, lo: Vec3, hi: Vec3) -> f32 {
        match self {
            Volume::Const(c) => c.value.max_element(),
            Volume::Grid(g) => {
                let (mut a, mut b) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
                for k in 0..8 {
                    let c = Vec3::new(
                        if k & 1 == 0 { lo.x } else { hi.x },
                        if k & 2 == 0 { lo.y } else { hi.y },
                        if k & 4 == 0 { lo.z } else { hi.z },
                    );
                    let l = g.to_local.transform_point3(c);
                    a = a.min(l);
                    b = b.max(l);
                }
                g.max_over_local_box(a, b)
            }
        }
    }

    /// Name of the volume's source for messages (file path or "constvolume").
    pub fn source(&self) -> String {
        match self {
            Volume::Const(_) => "constvolume".to_string(),
            Volume::Grid(g) => g.source.display().to_string(),
        }
    }
}

#[cfg(test)]
#[path = "grid_tests.rs"]
mod tests;
