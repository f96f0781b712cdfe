//! `<transform>` elements: composition of `translate`, `scale`, `rotate`, `lookat` and
//! `matrix` operations, following Mitsuba 3.
//!
//! Operations are applied in document order, each new one left-multiplied (`M = op · M`), so
//! the first listed is applied to points first. Computed in f64 (`DMat4`), handed out as f32.
//!
//! * `translate`: `x`, `y`, `z` (default 0) or `value="x y z"` (one value broadcasts).
//! * `scale`: `x`, `y`, `z` (default 1) or `value` (uniform, or three numbers).
//! * `rotate`: axis `x`, `y`, `z` (default 0, or `value`) and `angle` in degrees,
//!   counter-clockwise about the normalised axis (right-handed).
//! * `lookat`: `origin`, `target`, `up` (each three numbers); camera-to-world with
//!   z = normalize(target − origin), x = normalize(cross(up, z)), y = cross(z, x).
//! * `matrix`: `value` with 16 numbers (row-major 4×4) or 9 (row-major 3×3, linear part).

use glam::{DMat3, DMat4, DVec3};

use crate::loader::error::{LoadError, Location};

/// Translation matrix.
pub fn translate(v: DVec3) -> DMat4 {
    DMat4::from_translation(v)
}

/// Scaling matrix.
pub fn scale(v: DVec3) -> DMat4 {
    DMat4::from_scale(v)
}

/// Rotation by `angle_deg` degrees about `axis` (normalised here); `None` for a zero or
/// non-finite axis.
pub fn rotate(axis: DVec3, angle_deg: f64) -> Option<DMat4> {
    let a = axis.try_normalize()?;
    Some(DMat4::from_axis_angle(a, angle_deg.to_radians()))
}

/// Mitsuba's look-at camera-to-world matrix; `None` if `origin == target` or `up` is parallel
/// to the viewing direction.
pub fn look_at(origin: DVec3, target: DVec3, up: DVec3) -> Option<DMat4> {
    let dir = (target - origin).try_normalize()?;
    let left = up.cross(dir).try_normalize()?;
    let new_up = dir.cross(left);
    Some(DMat4::from_cols(
        left.extend(0.0),
        new_up.extend(0.0),
        dir.extend(0.0),
        origin.extend(1.0),
    ))
}

/// A matrix from 16 (row-major 4×4) or 9 (row-major 3×3) numbers.
pub fn matrix_from_row_major(values: &[f64], loc: &Location) -> Result<DMat4, LoadError> {
    match values.len() {
        16 => {
            let mut a = [0.0; 16];
            a.copy_from_slice(values);
            Ok(DMat4::from_cols_array(&a).transpose())
        }
        9 => {
            let mut a = [0.0; 9];
            a.copy_from_slice(values);
            Ok(DMat4::from_mat3(DMat3::from_cols_array(&a).transpose()))
        }
        n => Err(LoadError::at(
            loc,
            format!("'matrix' needs 16 or 9 values, found {n}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-9
    }

    #[test]
    fn lookat_convention() {
        let m = look_at(
            DVec3::new(278.0, 273.0, -800.0),
            DVec3::new(278.0, 273.0, -799.0),
            DVec3::Y,
        )
        .unwrap_or_default();
        // Camera z axis looks at +z, x = cross(up, z) = +x... for up=Y, dir=Z: cross(Y, Z) = X.
        assert!(close(m.x_axis.truncate(), DVec3::X));
        assert!(close(m.y_axis.truncate(), DVec3::Y));
        assert!(close(m.z_axis.truncate(), DVec3::Z));
        assert!(close(m.w_axis.truncate(), DVec3::new(278.0, 273.0, -800.0)));
        assert!(look_at(DVec3::ZERO, DVec3::ZERO, DVec3::Y).is_none());
        assert!(look_at(DVec3::ZERO, DVec3::Y, DVec3::Y).is_none());
    }

    #[test]
    fn rotate_is_counter_clockwise() {
        let m = rotate(DVec3::Z, 90.0).unwrap_or_default();
        assert!(close(m.transform_point3(DVec3::X), DVec3::Y));
        assert!(rotate(DVec3::ZERO, 10.0).is_none());
    }
}
