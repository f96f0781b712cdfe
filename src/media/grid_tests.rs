//! Tests of the `.vol` reader and of volume lookups (reference values from Mitsuba 3.9.1).

use super::*;

/// The 3×2×2 single-channel grid of the Mitsuba reference script: v_i = (i² mod 7) + i/2.
fn small_grid() -> VolumeGridData {
    VolumeGridData {
        res: [3, 2, 2],
        channels: 1,
        bbox_min: Vec3::new(-1.0, 0.0, 0.0),
        bbox_max: Vec3::new(1.0, 2.0, 4.0),
        data: (0..12)
            .map(|i| ((i * i) % 7) as f32 + 0.5 * i as f32)
            .collect(),
    }
}

fn write_tmp(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).expect("write temp file");
    p
}

#[test]
fn vol_round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    let g = small_grid();
    let p = dir.path().join("a.vol");
    g.write(&p).expect("write");
    assert_eq!(std::fs::metadata(&p).expect("meta").len(), 48 + 12 * 4);
    let r = VolumeGridData::read(&p).expect("read back");
    assert_eq!(r, g);
    // Three channels.
    let g3 = VolumeGridData {
        res: [2, 1, 3],
        channels: 3,
        bbox_min: Vec3::ZERO,
        bbox_max: Vec3::ONE,
        data: (0..18).map(|i| i as f32 * 0.25).collect(),
    };
    g3.write(&p).expect("write");
    assert_eq!(VolumeGridData::read(&p).expect("read back"), g3);
}

#[test]
fn vol_reader_refuses_malformed_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let good = small_grid().to_bytes();
    let patch = |off: usize, bytes: &[u8]| {
        let mut b = good.clone();
        b[off..off + bytes.len()].copy_from_slice(bytes);
        b
    };
    let read = |name: &str, bytes: &[u8]| VolumeGridData::read(&write_tmp(&dir, name, bytes));

    let e = read("magic.vol", &patch(0, b"VOX")).unwrap_err();
    assert!(
        matches!(e, VolumeError::BadMagic { found, .. } if &found == b"VOX"),
        "{e}"
    );
    assert!(e.to_string().contains("magic.vol"), "{e}");

    let e = read("version.vol", &patch(3, &[2])).unwrap_err();
    assert!(
        matches!(e, VolumeError::BadVersion { version: 2, .. }),
        "{e}"
    );

    let e = read("encoding.vol", &patch(4, &2i32.to_le_bytes())).unwrap_err();
    assert!(
        matches!(e, VolumeError::BadEncoding { encoding: 2, .. }),
        "{e}"
    );

    let e = read("negdim.vol", &patch(12, &(-2i32).to_le_bytes())).unwrap_err();
    assert!(
        matches!(
            e,
            VolumeError::BadDimensions {
                res: [3, -2, 2],
                ..
            }
        ),
        "{e}"
    );
    let e = read("zerodim.vol", &patch(8, &0i32.to_le_bytes())).unwrap_err();
    assert!(matches!(e, VolumeError::BadDimensions { .. }), "{e}");

    let e = read("channels.vol", &patch(20, &6i32.to_le_bytes())).unwrap_err();
    assert!(
        matches!(e, VolumeError::BadChannels { channels: 6, .. }),
        "{e}"
    );

    // Truncated data.
    let e = read("truncated.vol", &good[..good.len() - 3]).unwrap_err();
    assert!(
        matches!(
            e,
            VolumeError::SizeMismatch {
                expected: 48,
                actual: 45,
                ..
            }
        ),
        "{e}"
    );
    // Trailing garbage.
    let mut long = good.clone();
    long.extend_from_slice(&[0; 4]);
    assert!(matches!(
        read("long.vol", &long).unwrap_err(),
        VolumeError::SizeMismatch { .. }
    ));
    // Dimensions × channels far beyond the file (would be 2³¹·2³¹·3·4 bytes): refused from the
    // header alone, without allocating.
    let mut huge = patch(8, &i32::MAX.to_le_bytes());
    huge[12..16].copy_from_slice(&i32::MAX.to_le_bytes());
    huge[20..24].copy_from_slice(&3i32.to_le_bytes());
    let e = read("huge.vol", &huge).unwrap_err();
    assert!(matches!(e, VolumeError::SizeMismatch { .. }), "{e}");
    // Header shorter than 48 bytes, and an empty file.
    assert!(matches!(
        read("short.vol", &good[..20]).unwrap_err(),
        VolumeError::ShortHeader { len: 20, .. }
    ));
    assert!(matches!(
        read("empty.vol", &[]).unwrap_err(),
        VolumeError::ShortHeader { len: 0, .. }
    ));
    // Missing file.
    let e = VolumeGridData::read(&dir.path().join("missing.vol")).unwrap_err();
    assert!(matches!(e, VolumeError::Io { .. }) && e.to_string().contains("missing.vol"));

    // NaN and infinity in the data.
    let off = 48 + 4 * 7; // voxel (1, 0, 1): index 7 = (z·2 + y)·3 + x with z = 1, y = 0, x = 1
    let e = read("nan.vol", &patch(off, &f32::NAN.to_le_bytes())).unwrap_err();
    assert!(
        matches!(
            e,
            VolumeError::NonFiniteValue {
                voxel: [1, 0, 1],
                channel: 0,
                ..
            }
        ),
        "{e}"
    );
    let e = read("inf.vol", &patch(off, &f32::INFINITY.to_le_bytes())).unwrap_err();
    assert!(matches!(e, VolumeError::NonFiniteValue { .. }), "{e}");
    // Negative values are the medium's business, not the reader's.
    assert!(read("neg.vol", &patch(off, &(-1.0f32).to_le_bytes())).is_ok());
}

#[test]
fn filter_and_wrap_parse() {
    let p = Path::new("x.vol");
    assert_eq!(
        FilterType::parse("nearest", p).ok(),
        Some(FilterType::Nearest)
    );
    assert_eq!(WrapMode::parse("mirror", p).ok(), Some(WrapMode::Mirror));
    let e = WrapMode::parse("border", p).unwrap_err();
    assert!(e.to_string().contains("x.vol") && e.to_string().contains("wrap_mode"));
    assert!(FilterType::parse("cubic", p).is_err());
    assert_eq!(FilterType::default(), FilterType::Trilinear);
    assert_eq!(WrapMode::default(), WrapMode::Clamp);
}

/// Mitsuba 3.9.1 `gridvolume` `eval_1` of [`small_grid`] at five points, for every wrap mode and
/// filter: the file written by [`small_grid`] loaded with
/// `mi.load_dict({'type': 'gridvolume', 'filename': …, 'wrap_mode': …, 'filter_type': …})` in
/// `scalar_rgb` and evaluated with `eval_1` at `Interaction3f.p` = each point.
#[test]
fn lookups_match_mitsuba() {
    let pts = [
        Vec3::new(0.1, 0.2, 0.3),
        Vec3::new(0.5, 0.5, 0.5),
        Vec3::new(-0.3, 0.9, 1.4),
        Vec3::new(1.7, -0.2, 0.6),
        Vec3::new(2.3, 1.1, -0.8),
    ];
    let refs: [(WrapMode, FilterType, [f32; 5]); 6] = [
        (
            WrapMode::Clamp,
            FilterType::Trilinear,
            [0.4, 4.0, 8.5, 5.0, 6.5],
        ),
        (
            WrapMode::Clamp,
            FilterType::Nearest,
            [0.0, 7.0, 8.5, 5.0, 6.5],
        ),
        (
            WrapMode::Repeat,
            FilterType::Trilinear,
            [1.64, 4.0, 5.38, 6.5, 1.88],
        ),
        (
            WrapMode::Repeat,
            FilterType::Nearest,
            [0.0, 7.0, 6.5, 7.5, 0.0],
        ),
        (
            WrapMode::Mirror,
            FilterType::Trilinear,
            [0.4, 4.0, 6.64, 2.84, 7.9],
        ),
        (
            WrapMode::Mirror,
            FilterType::Nearest,
            [0.0, 7.0, 8.5, 4.0, 8.5],
        ),
    ];
    for (wrap, filter, expect) in refs {
        let v = Volume::Grid(
            GridVolume::new(
                "a.vol".into(),
                small_grid(),
                filter,
                wrap,
                false,
                Mat4::IDENTITY,
            )
            .expect("grid"),
        );
        for (p, e) in pts.iter().zip(expect) {
            let got = v.eval(*p);
            assert_eq!(got.x, got.y);
            assert!(
                (got.x - e).abs() < 1e-5,
                "{wrap:?} {filter:?} at {p}: {got} vs {e}"
            );
        }
    }
}

/// Mitsuba: `use_grid_bbox` with to_world = translate(1, 2, 3)·scale(2) gives the world box
/// [(−1, 2, 3), (3, 6, 11)] and these values.
#[test]
fn use_grid_bbox_and_to_world_match_mitsuba() {
    let to_world =
        Mat4::from_translation(Vec3::new(1.0, 2.0, 3.0)) * Mat4::from_scale(Vec3::splat(2.0));
    let g = GridVolume::new(
        "a.vol".into(),
        small_grid(),
        FilterType::Trilinear,
        WrapMode::Clamp,
        true,
        to_world,
    )
    .expect("grid");
    let v = Volume::Grid(g);
    let (lo, hi) = v.bbox();
    assert!((lo - Vec3::new(-1.0, 2.0, 3.0)).length() < 1e-5, "{lo}");
    assert!((hi - Vec3::new(3.0, 6.0, 11.0)).length() < 1e-5, "{hi}");
    assert!((v.eval(Vec3::new(1.0, 3.0, 5.0)).x - 1.5).abs() < 1e-5);
    assert!((v.eval(Vec3::new(0.5, 2.5, 4.0)).x - 0.9375).abs() < 1e-5);
    // Without use_grid_bbox the box is to_world(unit cube).
    let g = GridVolume::new(
        "a.vol".into(),
        small_grid(),
        FilterType::Trilinear,
        WrapMode::Clamp,
        false,
        to_world,
    )
    .expect("grid");
    let (lo, hi) = Volume::Grid(g).bbox();
    assert!((lo - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-5, "{lo}");
    assert!((hi - Vec3::new(3.0, 4.0, 5.0)).length() < 1e-5, "{hi}");
    // A degenerate file box is refused with use_grid_bbox.
    let mut flat = small_grid();
    flat.bbox_max.z = flat.bbox_min.z;
    let e = GridVolume::new(
        "flat.vol".into(),
        flat,
        FilterType::Trilinear,
        WrapMode::Clamp,
        true,
        Mat4::IDENTITY,
    )
    .unwrap_err();
    assert!(matches!(e, VolumeError::BadBoundingBox { .. }) && e.to_string().contains("flat.vol"));
}

#[test]
fn trilinear_hits_voxel_centres_and_box_max_bounds_lookups() {
    use crate::samplers::{IndependentSampler, Sampler};
    let g3 = VolumeGridData {
        res: [4, 3, 5],
        channels: 3,
        bbox_min: Vec3::ZERO,
        bbox_max: Vec3::ONE,
        data: (0..180).map(|i| ((i * 37) % 11) as f32).collect(),
    };
    for wrap in [WrapMode::Clamp, WrapMode::Repeat, WrapMode::Mirror] {
        for filter in [FilterType::Trilinear, FilterType::Nearest] {
            let g = GridVolume::new(
                "g.vol".into(),
                g3.clone(),
                filter,
                wrap,
                false,
                Mat4::IDENTITY,
            )
            .expect("grid");
            // Voxel centres reproduce voxel values.
            let c = Vec3::new(2.5 / 4.0, 0.5 / 3.0, 3.5 / 5.0);
            assert!((g.eval_local(c) - g3_rgb(&g3, 2, 0, 3)).length() < 1e-5);
            // Box maxima bound every lookup inside the box, also outside [0, 1]³.
            let mut s = IndependentSampler::new(5);
            for _ in 0..200 {
                let a = Vec3::new(s.next_1d(), s.next_1d(), s.next_1d()) * 3.0 - 1.0;
                let b = a + Vec3::new(s.next_1d(), s.next_1d(), s.next_1d()) * 0.4;
                let m = g.max_over_local_box(a, b);
                for _ in 0..20 {
                    let t = Vec3::new(s.next_1d(), s.next_1d(), s.next_1d());
                    let p = a + (b - a) * t;
                    assert!(
                        g.eval_local(p).max_element() <= m + 1e-5,
                        "{wrap:?} {filter:?}"
                    );
                }
            }
        }
    }
}

fn g3_rgb(g: &VolumeGridData, x: usize, y: usize, z: usize) -> Rgb {
    g.rgb(x, y, z)
}
