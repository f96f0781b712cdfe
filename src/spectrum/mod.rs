//! Spectrum → linear sRGB conversion, reproducing what Mitsuba 3's RGB variants do when a scene
//! file gives a `<spectrum>`.
//!
//! Follows Mitsuba 3 (`spectrum_list_to_srgb` in `src/core/spectrum.cpp` and the texture
//! creation in `Properties::get_texture_impl` / the former `xml.cpp`):
//!
//! * A sampled spectrum `λ₀:v₀, λ₁:v₁, …` (wavelengths in nm, non-decreasing) is evaluated at
//!   1000 evenly spaced wavelengths covering [360, 830] nm *including both ends*. Wavelengths
//!   outside `[λ₀, λₙ]` contribute nothing (the spectrum is zero there); inside it is linearly
//!   interpolated. Each sample is weighted by the CIE 1931 2° matching functions (5 nm table,
//!   linearly interpolated, see [`cie`]) and, when `d65` is set, by the D65 illuminant
//!   normalised to unit luminance. The sum is scaled by `(830 − 360) / 1000 / 106.75…` (the
//!   CIE ȳ normalisation, so that a unit spectrum has luminance 1), then XYZ → linear sRGB.
//! * Reflectance-like (bounded) results are clamped to [0, 1]; unbounded ones (emitters, `eta`,
//!   `k`, `int_ior`, `ext_ior`, `sigma_t`) are only clamped below at 0.
//! * Whether D65 weighting applies: reflectances (outside an emitter) are weighted by D65 so that
//!   a flat spectrum maps to gray; emitted radiance is not (a flat radiance spectrum thus maps to
//!   the slightly purple `xyz_to_srgb(1, 1, 1)`).
//! * A constant `<spectrum value="c">` becomes gray `c`, except directly inside an `<emitter>`
//!   where it becomes `c · xyz_to_srgb(1, 1, 1)` (Mitsuba: "a uniform spectrum does not produce a
//!   uniform RGB response in sRGB").
//!
//! Computation is in f64; Mitsuba computes in f32, so results agree to ~1e-6 relative.

pub mod cie;

use crate::math::Rgb;
use glam::DVec3;

/// Number of evenly spaced wavelengths used to integrate a sampled spectrum (Mitsuba 3: 1000).
pub const INTEGRATION_STEPS: usize = 1000;

/// Normalisation of the CIE ȳ curve so that a unit spectrum integrates to luminance 1
/// (Mitsuba 3's `MI_CIE_Y_NORMALIZATION`).
pub const CIE_Y_NORMALIZATION: f64 = 1.0 / 106.750_259_399_414_06;

/// Normalisation of the tabulated D65 illuminant so that it integrates to luminance 1
/// (Mitsuba 3's `MI_CIE_D65_NORMALIZATION`).
pub const CIE_D65_NORMALIZATION: f64 = 1.0 / 98.997_417_518_762_55;

/// Property names whose spectra are not reflectances and therefore are not clamped to [0, 1]
/// (Mitsuba 3's `is_unbounded_spectrum`).
pub fn is_unbounded_spectrum(name: &str) -> bool {
    matches!(name, "eta" | "k" | "int_ior" | "ext_ior" | "sigma_t")
}

/// Linear interpolation in a 95-sample table on the CIE grid; zero outside [360, 830] nm.
fn lerp_table(table: &[f32; cie::CIE_SAMPLES], wavelength: f64) -> f64 {
    if !(cie::CIE_MIN..=cie::CIE_MAX).contains(&wavelength) {
        return 0.0;
    }
    let t = (wavelength - cie::CIE_MIN)
        * ((cie::CIE_SAMPLES - 1) as f64 / (cie::CIE_MAX - cie::CIE_MIN));
    // t >= 0 here; truncation is floor.
    let i0 = (t as usize).min(cie::CIE_SAMPLES - 2);
    let w1 = t - i0 as f64;
    let w0 = 1.0 - w1;
    w0 * f64::from(table[i0]) + w1 * f64::from(table[i0 + 1])
}

/// CIE 1931 2° colour matching functions (x̄, ȳ, z̄) at `wavelength` nm, linearly interpolated
/// from the 5 nm table; zero outside [360, 830] nm.
pub fn cie1931_xyz(wavelength: f64) -> DVec3 {
    DVec3::new(
        lerp_table(&cie::CIE_X, wavelength),
        lerp_table(&cie::CIE_Y, wavelength),
        lerp_table(&cie::CIE_Z, wavelength),
    )
}

/// CIE D65 illuminant at `wavelength` nm, normalised to unit luminance
/// ([`CIE_D65_NORMALIZATION`]); zero outside [360, 830] nm.
pub fn cie_d65(wavelength: f64) -> f64 {
    lerp_table(&cie::CIE_D65, wavelength) * CIE_D65_NORMALIZATION
}

/// CIE XYZ → linear sRGB (Rec. 709 primaries, D65 white), the matrix Mitsuba 3 uses.
pub fn xyz_to_srgb(xyz: DVec3) -> DVec3 {
    DVec3::new(
        3.240479 * xyz.x - 1.537150 * xyz.y - 0.498535 * xyz.z,
        -0.969256 * xyz.x + 1.875991 * xyz.y + 0.041556 * xyz.z,
        0.055648 * xyz.x - 0.204043 * xyz.y + 1.057311 * xyz.z,
    )
}

/// Converts a sampled spectrum to linear sRGB like Mitsuba 3's `spectrum_list_to_srgb`.
///
/// * `wavelengths` — nm, non-decreasing; `values` — one value per wavelength.
/// * `bounded` — clamp the result to [0, 1] (reflectances); otherwise only clamp negatives to 0.
/// * `d65` — weight by the D65 illuminant (reflectances) or not (emission).
///
/// Returns black if the lists are empty, of different lengths, or have fewer than two samples
/// (the XML parser rejects these cases before calling). Non-finite results are mapped to 0.
pub fn spectrum_list_to_srgb(wavelengths: &[f64], values: &[f64], bounded: bool, d65: bool) -> Rgb {
    let n = wavelengths.len();
    if n < 2 || values.len() != n {
        return Rgb::ZERO;
    }
    let (first, last) = (wavelengths[0], wavelengths[n - 1]);
    let mut xyz = DVec3::ZERO;
    for i in 0..INTEGRATION_STEPS {
        let w = cie::CIE_MIN
            + (i as f64 / (INTEGRATION_STEPS - 1) as f64) * (cie::CIE_MAX - cie::CIE_MIN);
        if w < first || w > last {
            continue;
        }
        // Largest index in [0, n-2] with wavelengths[index] <= w.
        let index = wavelengths[..n - 1]
            .partition_point(|&x| x <= w)
            .saturating_sub(1);
        let (w0, w1) = (wavelengths[index], wavelengths[index + 1]);
        let (v0, v1) = (values[index], values[index + 1]);
        let v = if w1 == w0 {
            v1
        } else {
            ((w - w1) * v0 + (w0 - w) * v1) / (w0 - w1)
        };
        let weight = if d65 { cie_d65(w) } else { 1.0 };
        xyz += cie1931_xyz(w) * (v * weight);
    }
    xyz *= (cie::CIE_MAX - cie::CIE_MIN) * CIE_Y_NORMALIZATION / INTEGRATION_STEPS as f64;
    let mut rgb = xyz_to_srgb(xyz);
    rgb = if bounded {
        rgb.clamp(DVec3::ZERO, DVec3::ONE)
    } else {
        rgb.max(DVec3::ZERO)
    };
    if !rgb.is_finite() {
        rgb = DVec3::ZERO;
    }
    rgb.as_vec3()
}

/// The RGB colour Mitsuba 3's `*_rgb` variants use for a sampled `<spectrum>` property.
///
/// `within_emitter` is true when the `<spectrum>` tag is a direct child of an `<emitter>`
/// (emitted radiance: no D65 weighting, not clamped above); otherwise it is treated as a
/// reflectance (D65-weighted, clamped to [0, 1]). For the unbounded property names
/// ([`is_unbounded_spectrum`]) outside emitters use [`spectrum_list_to_srgb`] with
/// `bounded = false, d65 = true`.
pub fn spectrum_to_rgb(wavelengths: &[f64], values: &[f64], within_emitter: bool) -> Rgb {
    spectrum_list_to_srgb(wavelengths, values, !within_emitter, !within_emitter)
}

/// The RGB colour for a constant `<spectrum value="c">`: gray `c`, or, directly inside an
/// `<emitter>`, `c · xyz_to_srgb(1, 1, 1)` (Mitsuba 3 RGB variants, so that they match the
/// spectral variants' rendering of a flat emission spectrum).
pub fn constant_spectrum_to_rgb(value: f64, within_emitter: bool) -> Rgb {
    if within_emitter {
        (xyz_to_srgb(DVec3::ONE) * value).as_vec3()
    } else {
        Rgb::splat(value as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_pairs(s: &str) -> (Vec<f64>, Vec<f64>) {
        let mut w = Vec::new();
        let mut v = Vec::new();
        for tok in s.split(',') {
            let mut it = tok.trim().split(':');
            w.push(it.next().unwrap_or("0").trim().parse().unwrap_or(0.0));
            v.push(it.next().unwrap_or("0").trim().parse().unwrap_or(0.0));
        }
        (w, v)
    }

    fn assert_close(got: Rgb, want: [f64; 3]) {
        for k in 0..3 {
            let (g, w) = (f64::from(got[k]), want[k]);
            let rel = (g - w).abs() / w.abs().max(1e-6);
            assert!(
                rel < 1e-4,
                "channel {k}: got {g}, Mitsuba {w} (rel err {rel:e}); full {got:?} vs {want:?}"
            );
        }
    }

    const BOX: &str = "400:0.343, 404:0.445, 408:0.551, 412:0.624, 416:0.665, 420:0.687, 424:0.708, 428:0.723, 432:0.715, 436:0.71, 440:0.745, 444:0.758, 448:0.739, 452:0.767, 456:0.777, 460:0.765, 464:0.751, 468:0.745, 472:0.748, 476:0.729, 480:0.745, 484:0.757, 488:0.753, 492:0.75, 496:0.746, 500:0.747, 504:0.735, 508:0.732, 512:0.739, 516:0.734, 520:0.725, 524:0.721, 528:0.733, 532:0.725, 536:0.732, 540:0.743, 544:0.744, 548:0.748, 552:0.728, 556:0.716, 560:0.733, 564:0.726, 568:0.713, 572:0.74, 576:0.754, 580:0.764, 584:0.752, 588:0.736, 592:0.734, 596:0.741, 600:0.74, 604:0.732, 608:0.745, 612:0.755, 616:0.751, 620:0.744, 624:0.731, 628:0.733, 632:0.744, 636:0.731, 640:0.712, 644:0.708, 648:0.729, 652:0.73, 656:0.727, 660:0.707, 664:0.703, 668:0.729, 672:0.75, 676:0.76, 680:0.751, 684:0.739, 688:0.724, 692:0.73, 696:0.74, 700:0.737";
    const RED: &str = "400:0.04, 404:0.046, 408:0.048, 412:0.053, 416:0.049, 420:0.05, 424:0.053, 428:0.055, 432:0.057, 436:0.056, 440:0.059, 444:0.057, 448:0.061, 452:0.061, 456:0.06, 460:0.062, 464:0.062, 468:0.062, 472:0.061, 476:0.062, 480:0.06, 484:0.059, 488:0.057, 492:0.058, 496:0.058, 500:0.058, 504:0.056, 508:0.055, 512:0.056, 516:0.059, 520:0.057, 524:0.055, 528:0.059, 532:0.059, 536:0.058, 540:0.059, 544:0.061, 548:0.061, 552:0.063, 556:0.063, 560:0.067, 564:0.068, 568:0.072, 572:0.08, 576:0.09, 580:0.099, 584:0.124, 588:0.154, 592:0.192, 596:0.255, 600:0.287, 604:0.349, 608:0.402, 612:0.443, 616:0.487, 620:0.513, 624:0.558, 628:0.584, 632:0.62, 636:0.606, 640:0.609, 644:0.651, 648:0.612, 652:0.61, 656:0.65, 660:0.638, 664:0.627, 668:0.62, 672:0.63, 676:0.628, 680:0.642, 684:0.639, 688:0.657, 692:0.639, 696:0.635, 700:0.642";
    const GREEN: &str = "400:0.092, 404:0.096, 408:0.098, 412:0.097, 416:0.098, 420:0.095, 424:0.095, 428:0.097, 432:0.095, 436:0.094, 440:0.097, 444:0.098, 448:0.096, 452:0.101, 456:0.103, 460:0.104, 464:0.107, 468:0.109, 472:0.112, 476:0.115, 480:0.125, 484:0.14, 488:0.16, 492:0.187, 496:0.229, 500:0.285, 504:0.343, 508:0.39, 512:0.435, 516:0.464, 520:0.472, 524:0.476, 528:0.481, 532:0.462, 536:0.447, 540:0.441, 544:0.426, 548:0.406, 552:0.373, 556:0.347, 560:0.337, 564:0.314, 568:0.285, 572:0.277, 576:0.266, 580:0.25, 584:0.23, 588:0.207, 592:0.186, 596:0.171, 600:0.16, 604:0.148, 608:0.141, 612:0.136, 616:0.13, 620:0.126, 624:0.123, 628:0.121, 632:0.122, 636:0.119, 640:0.114, 644:0.115, 648:0.117, 652:0.117, 656:0.118, 660:0.12, 664:0.122, 668:0.128, 672:0.132, 676:0.139, 680:0.144, 684:0.146, 688:0.15, 692:0.152, 696:0.157, 700:0.159";

    /// Reference values printed by Mitsuba 3.9.1 (`scalar_rgb`) via
    /// `mi.traverse(mi.load_file("/work/shared/scenes/cbox/cbox.xml"))`.
    #[test]
    fn cbox_spectra_match_mitsuba_scalar_rgb() {
        let cases: [(&str, bool, [f64; 3]); 5] = [
            (
                BOX,
                false,
                [0.7350130081176758, 0.7356246113777161, 0.7362643480300903],
            ),
            (
                RED,
                false,
                [
                    0.49132004380226135,
                    0.04922810569405556,
                    0.05092189833521843,
                ],
            ),
            (
                GREEN,
                false,
                [0.06828253716230392, 0.39776018261909485, 0.0862908735871315],
            ),
            (
                "400:0.78, 500:0.78, 600:0.78, 700:0.78",
                false,
                [0.7763667702674866, 0.7798100113868713, 0.776029109954834],
            ),
            (
                "400:0, 500:8, 600:15.6, 700:18.4",
                true,
                [20.71083641052246, 10.854634284973145, 2.7711520195007324],
            ),
        ];
        for (s, emitter, want) in cases {
            let (w, v) = parse_pairs(s);
            assert_close(spectrum_to_rgb(&w, &v, emitter), want);
        }
    }

    /// More Mitsuba 3.9.1 `scalar_rgb` references (from `mi.load_string` of small scenes): an
    /// out-of-gamut reflectance (clamped), an emitter spectrum, and constant spectra.
    #[test]
    fn misc_spectra_match_mitsuba_scalar_rgb() {
        let (w, v) = parse_pairs("450:1.5, 550:0.9, 650:0.2");
        assert_close(
            spectrum_to_rgb(&w, &v, false),
            [0.153700590133667, 1.0, 0.7615941166877747],
        );
        let (w, v) = parse_pairs("450:1, 550:2, 650:0.5");
        assert_close(
            spectrum_to_rgb(&w, &v, true),
            [0.9865774512290955, 1.811263084411621, 0.434847354888916],
        );
        assert_close(
            constant_spectrum_to_rgb(2.5, true),
            [3.0119848251342773, 2.3707275390625, 2.2722902297973633],
        );
        assert_close(constant_spectrum_to_rgb(0.3, false), [0.3, 0.3, 0.3]);
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        assert_eq!(spectrum_to_rgb(&[], &[], false), Rgb::ZERO);
        assert_eq!(spectrum_to_rgb(&[500.0], &[1.0], false), Rgb::ZERO);
        assert_eq!(spectrum_to_rgb(&[500.0, 600.0], &[1.0], false), Rgb::ZERO);
        let c = spectrum_to_rgb(&[500.0, 500.0, 600.0], &[1.0, 2.0, 3.0], true);
        assert!(c.is_finite());
        // Entirely outside the CIE range → black.
        assert_eq!(
            spectrum_to_rgb(&[900.0, 1000.0], &[1.0, 1.0], true),
            Rgb::ZERO
        );
    }

    #[test]
    fn flat_reflectance_is_gray() {
        let c = spectrum_to_rgb(&[360.0, 830.0], &[0.5, 0.5], false);
        for k in 0..3 {
            assert!((c[k] - 0.5).abs() < 5e-3, "{c:?}");
        }
    }
}
