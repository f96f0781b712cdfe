//! Coarse majorant grid of a heterogeneous medium and its 3D-DDA traversal.
//!
//! The medium's world-space bounding box is cut into `res` axis-aligned cells; each cell stores
//! μ̄ = scale · (maximum over channels of σ_t over every voxel that a lookup at any point of the
//! cell can touch: the trilinear footprint, wrapped, widened by one voxel against rounding, see
//! [`Volume::max_over_world_box`]). Trilinear values are convex combinations of voxel values,
//! so μ̄ ≥ σ_t(x) for every channel and every x in the cell. Empty regions get μ̄ = 0 and are
//! skipped by the trackers without drawing a random number, so a thin wisp in a large empty
//! grid costs only the DDA steps. This is the grid majorant of pbrt-v4's `GridMedium`
//! (`MajorantGrid`, 16³ there) and of Novák et al. 2018 ("Monte Carlo methods for volumetric
//! light transport simulation", §3.3, piecewise-constant majorants).
//!
//! The DDA is Amanatides & Woo 1987 ("A fast voxel traversal algorithm for ray tracing"): it
//! yields the ray's overlap with each cell in order as (t_start, t_end, μ̄), with t measured
//! along the unit ray direction.
//!
//! Resolution: [`MajorantGrid::default_resolution`] picks ⌈voxels/8⌉ cells per axis, clamped to
//! [1, 64] (a single cell for a constant volume).

use super::grid::Volume;
use glam::Vec3;

/// Piecewise-constant upper bound of σ_t over the medium's world-space bounding box.
#[derive(Clone, Debug, PartialEq)]
pub struct MajorantGrid {
    /// World-space box covered (the σ_t volume's bounding box).
    pub bbox_min: Vec3,
    pub bbox_max: Vec3,
    /// Cells along x, y, z.
    pub res: [usize; 3],
    /// μ̄ per cell (scene units⁻¹), x fastest.
    pub values: Vec<f32>,
}

impl MajorantGrid {
    /// ⌈voxels/8⌉ cells per axis clamped to [1, 64]; one cell for a constant volume.
    pub fn default_resolution(volume: &Volume) -> [usize; 3] {
        match volume {
            Volume::Const(_) => [1, 1, 1],
            Volume::Grid(g) => g.grid.res.map(|r| (r as usize).div_ceil(8).clamp(1, 64)),
        }
    }

    /// Builds the majorant of `scale · sigma_t` with `res` cells per axis over the volume's
    /// bounding box.
    pub fn build(sigma_t: &Volume, scale: f32, res: [usize; 3]) -> Self {
        let res = res.map(|r| r.max(1));
        let (lo, hi) = sigma_t.bbox();
        let size = (hi - lo) / Vec3::new(res[0] as f32, res[1] as f32, res[2] as f32);
        let mut values = Vec::with_capacity(res[0] * res[1] * res[2]);
        for z in 0..res[2] {
            for y in 0..res[1] {
                for x in 0..res[0] {
                    let i = Vec3::new(x as f32, y as f32, z as f32);
                    let a = lo + size * i;
                    let b = if x + 1 == res[0] && y + 1 == res[1] && z + 1 == res[2] {
                        hi
                    } else {
                        (lo + size * (i + 1.0)).min(hi)
                    };
                    let m = sigma_t.max_over_world_box(a, b).max(0.0) * scale;
                    values.push(m);
                }
            }
        }
        MajorantGrid {
            bbox_min: lo,
            bbox_max: hi,
            res,
            values,
        }
    }

    /// μ̄ of cell (x, y, z).
    #[inline]
    pub fn cell(&self, x: usize, y: usize, z: usize) -> f32 {
        self.values[(z * self.res[1] + y) * self.res[0] + x]
    }

    /// Index of the cell containing world point `p` (clamped to the grid).
    #[inline]
    pub fn cell_of(&self, p: Vec3) -> [usize; 3] {
        let ext = self.bbox_max - self.bbox_min;
        let mut out = [0usize; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let f = if ext[k] > 0.0 {
                (p[k] - self.bbox_min[k]) / ext[k] * self.res[k] as f32
            } else {
                0.0
            };
            *o = (f.floor().max(0.0) as usize).min(self.res[k] - 1);
        }
        out
    }

    /// Parametric overlap [t0, t1] of the ray `o + t·d` with the box, intersected with
    /// [tmin, tmax]; `None` when empty.
    #[inline]
    pub fn clip(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let (mut t0, mut t1) = (tmin, tmax);
        for k in 0..3 {
            let inv = 1.0 / d[k];
            let (mut a, mut b) = (
                (self.bbox_min[k] - o[k]) * inv,
                (self.bbox_max[k] - o[k]) * inv,
            );
            if a > b {
                std::mem::swap(&mut a, &mut b);
            }
            // NaN (d = 0 with o on a slab plane) leaves the interval unchanged.
            if a > t0 {
                t0 = a;
            }
            if b < t1 {
                t1 = b;
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }

    /// The cells along the ray segment `o + t·d`, t ∈ [tmin, tmax] (`d` unit), in order.
    pub fn segments(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> Segments<'_> {
        let Some((t0, t1)) = self.clip(o, d, tmin, tmax) else {
            return Segments::empty(self);
        };
        // A hair of misclassification at the entry face is harmless: every cell's μ̄ also bounds
        // σ_t one voxel beyond the cell.
        let cell = self.cell_of(o + d * t0);
        let ext = self.bbox_max - self.bbox_min;
        let mut step = [0i32; 3];
        let mut t_next = [f32::INFINITY; 3];
        let mut dt = [f32::INFINITY; 3];
        for k in 0..3 {
            let size = ext[k] / self.res[k] as f32;
            if d[k] > 0.0 {
                step[k] = 1;
                let plane = self.bbox_min[k] + size * (cell[k] + 1) as f32;
                t_next[k] = (plane - o[k]) / d[k];
                dt[k] = size / d[k];
            } else if d[k] < 0.0 {
                step[k] = -1;
                let plane = self.bbox_min[k] + size * cell[k] as f32;
                t_next[k] = (plane - o[k]) / d[k];
                dt[k] = -size / d[k];
            }
        }
        Segments {
            grid: self,
            cell: cell.map(|c| c as i32),
            step,
            t_next,
            dt,
            t: t0,
            t_end: t1,
            done: false,
        }
    }
}

/// Iterator over (t_start, t_end, μ̄) of the cells a ray segment crosses.
#[derive(Clone, Debug)]
pub struct Segments<'a> {
    grid: &'a MajorantGrid,
    cell: [i32; 3],
    step: [i32; 3],
    t_next: [f32; 3],
    dt: [f32; 3],
    t: f32,
    t_end: f32,
    done: bool,
}

impl<'a> Segments<'a> {
    fn empty(grid: &'a MajorantGrid) -> Self {
        Segments {
            grid,
            cell: [0; 3],
            step: [0; 3],
            t_next: [f32::INFINITY; 3],
            dt: [f32::INFINITY; 3],
            t: 0.0,
            t_end: 0.0,
            done: true,
        }
    }
}

impl Iterator for Segments<'_> {
    type Item = (f32, f32, f32);

    #[inline]
    fn next(&mut self) -> Option<(f32, f32, f32)> {
        if self.done {
            return None;
        }
        let k = if self.t_next[0] <= self.t_next[1] && self.t_next[0] <= self.t_next[2] {
            0
        } else if self.t_next[1] <= self.t_next[2] {
            1
        } else {
            2
        };
        let t_exit = self.t_next[k].min(self.t_end).max(self.t);
        let c = self.cell.map(|c| c as usize);
        let out = (self.t, t_exit, self.grid.cell(c[0], c[1], c[2]));
        self.t = t_exit;
        if t_exit >= self.t_end {
            self.done = true;
        } else {
            self.cell[k] += self.step[k];
            self.t_next[k] += self.dt[k];
            if self.cell[k] < 0 || self.cell[k] >= self.grid.res[k] as i32 {
                // Rounding left the box a hair before t_end: nothing more to cover.
                self.done = true;
            }
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::media::grid::ConstVolume;
    use glam::Mat4;

    #[test]
    fn dda_segments_tile_the_clipped_ray() {
        let v = Volume::Const(ConstVolume::new(
            Vec3::ONE,
            Mat4::from_translation(Vec3::splat(-1.0)) * Mat4::from_scale(Vec3::splat(2.0)),
        ));
        let mut g = MajorantGrid::build(&v, 1.0, [4, 5, 3]);
        for (i, m) in g.values.iter_mut().enumerate() {
            *m = i as f32;
        }
        let mut s = crate::samplers::IndependentSampler::new(3);
        use crate::samplers::Sampler;
        for _ in 0..2000 {
            let o = Vec3::new(s.next_1d(), s.next_1d(), s.next_1d()) * 6.0 - 3.0;
            let d = crate::math::warp::sample_uniform_sphere(s.next_2d());
            let (tmin, tmax) = (0.0, 4.0 * s.next_1d() + 0.1);
            let segs: Vec<_> = g.segments(o, d, tmin, tmax).collect();
            match g.clip(o, d, tmin, tmax) {
                None => assert!(segs.is_empty()),
                Some((t0, t1)) => {
                    assert!((segs[0].0 - t0).abs() < 1e-5);
                    assert!((segs.last().expect("segment").1 - t1).abs() < 1e-4);
                    for w in segs.windows(2) {
                        assert_eq!(w[0].1, w[1].0);
                    }
                    for &(a, b, m) in &segs {
                        assert!(b >= a);
                        if b - a > 1e-4 {
                            // The midpoint lies in the cell whose value was reported.
                            let c = g.cell_of(o + d * (0.5 * (a + b)));
                            assert_eq!(g.cell(c[0], c[1], c[2]), m);
                        }
                    }
                }
            }
        }
    }
}
