//! Checkerboard texture (Mitsuba 3 `checkerboard`, `src/textures/checkerboard.cpp`).
//!
//! Parameters (Mitsuba defaults): `color0` (0.4), `color1` (0.2), `to_uv` (identity).
//!
//! Pattern, exactly as Mitsuba's RGB `eval`: with uv' = to_uv(uv) and the flags
//! m = (frac(u') > ½, frac(v') > ½) where frac(x) = x − ⌊x⌋, the value is `color0` when both
//! flags agree and `color1` otherwise, so the square [0, ½]² is `color0` and the board repeats
//! with period 1. (Mitsuba's scalar `eval_1` swaps the two; pathspace has only the RGB lookup.)
//! The colours are constants here (Mitsuba allows nested textures).

use crate::math::Rgb;
use glam::{Affine2, Vec2};

/// Two colours alternating on the quarters of every unit square of uv space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkerboard {
    /// Colour where both frac(u') and frac(v') are on the same side of ½.
    pub color0: Rgb,
    /// Colour elsewhere.
    pub color1: Rgb,
    /// Affine map applied to the surface uv before the pattern.
    pub to_uv: Affine2,
}

impl Default for Checkerboard {
    fn default() -> Self {
        Checkerboard {
            color0: Rgb::splat(0.4),
            color1: Rgb::splat(0.2),
            to_uv: Affine2::IDENTITY,
        }
    }
}

impl Checkerboard {
    /// Checkerboard of `color0` and `color1` with the uv map `to_uv`.
    pub fn new(color0: Rgb, color1: Rgb, to_uv: Affine2) -> Self {
        Checkerboard {
            color0,
            color1,
            to_uv,
        }
    }

    /// Value at surface coordinates `uv`.
    #[inline]
    pub fn eval(&self, uv: Vec2) -> Rgb {
        let p = self.to_uv.transform_point2(uv);
        let f = p - p.floor();
        if (f.x > 0.5) == (f.y > 0.5) {
            self.color0
        } else {
            self.color1
        }
    }

    /// Mean over a period: the average of the two colours.
    pub fn mean(&self) -> Rgb {
        0.5 * (self.color0 + self.color1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Mat2;

    /// Pattern printed by Mitsuba 3.9.1 (`scalar_rgb`, `mi.load_dict({'type': 'checkerboard',
    /// ...})`, `eval` at uv = (vals[j], vals[i])); '0' = color0, '1' = color1. Rows are v.
    const VALS: [f32; 9] = [-0.75, -0.25, 0.1, 0.5, 0.5001, 0.75, 1.0, 1.3, 1.6];
    const MI_DEFAULT: [&str; 9] = [
        "010011001",
        "101100110",
        "010011001",
        "010011001",
        "101100110",
        "101100110",
        "010011001",
        "010011001",
        "101100110",
    ];
    /// to_uv = scale(3, 2) · translate(0.1, 0.2), i.e. uv' = (3(u + 0.1), 2(v + 0.2)).
    const MI_TRANSFORMED: [&str; 9] = [
        "100000111",
        "100000111",
        "100000111",
        "011111000",
        "011111000",
        "100000111",
        "011111000",
        "011111000",
        "100000111",
    ];

    fn pattern(t: &Checkerboard) -> Vec<String> {
        VALS.iter()
            .map(|&v| {
                VALS.iter()
                    .map(|&u| {
                        let c = t.eval(Vec2::new(u, v));
                        if c == t.color0 {
                            '0'
                        } else {
                            assert_eq!(c, t.color1);
                            '1'
                        }
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn matches_mitsuba_default() {
        let t = Checkerboard::default();
        assert_eq!(pattern(&t), MI_DEFAULT);
        assert_eq!(t.eval(Vec2::new(0.25, 0.25)), Rgb::splat(0.4));
        assert!((t.mean() - Rgb::splat(0.3)).abs().max_element() < 1e-7);
    }

    #[test]
    fn matches_mitsuba_with_to_uv() {
        let to_uv = Affine2::from_mat2(Mat2::from_diagonal(Vec2::new(3.0, 2.0)))
            * Affine2::from_translation(Vec2::new(0.1, 0.2));
        let t = Checkerboard::new(Rgb::new(1.0, 0.0, 0.0), Rgb::new(0.0, 0.0, 1.0), to_uv);
        assert_eq!(pattern(&t), MI_TRANSFORMED);
        // Same map given as Mitsuba's 4×4 `to_uv` matrix.
        let m4 = glam::Mat4::from_scale(glam::Vec3::new(3.0, 2.0, 1.0))
            * glam::Mat4::from_translation(glam::Vec3::new(0.1, 0.2, 0.0));
        let t4 = Checkerboard::new(
            t.color0,
            t.color1,
            crate::textures::uv_transform_from_mat4(m4),
        );
        assert_eq!(pattern(&t4), MI_TRANSFORMED);
    }
}
