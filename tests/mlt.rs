//! Primary-sample-space MLT (`pssmlt`, `mmlt`) on scenes, against `bdpt`/`volpath`.
//!
//! * Determinism: 1 and 2 threads give identical EXR bytes (chains in fixed groups, films added
//!   in chain order); another seed changes the image.
//! * Agreement on cbox (32², crop = film): R = 8 independent MLT runs (seeds 100…107, 64
//!   mutations per pixel, 20 000 bootstrap samples per class) against one `bdpt` render of
//!   1024 spp.
//!   - Image mean (luminance): |mean_MLT − mean_bdpt| < 3σ, σ² = σ_b²/(A²·R) (the bootstrap's
//!     reported standard error of b, averaged over the R runs; the MLT image's luminance sums to
//!     b exactly up to filter truncation) + the bdpt mean's variance (from its variance image).
//!   - 16×16 block means per channel: |run-average − bdpt| < k·σ with k = 6, σ² = s²/R (s the
//!     sample standard deviation of the R runs' block means; MLT's pixel errors are correlated
//!     between neighbours, so blocks and runs, never pixels) + the bdpt block's variance. With
//!     R − 1 = 7 degrees of freedom P(|t₇| > 6) ≈ 5·10⁻⁴, ≈ 0.7 % over the 12 comparisons.
//!   - No proposal or bootstrap sample was NaN, infinite or negative.
//! * A scene without light is the typed "no light" error.
//! * `#[ignore]`: the same comparisons on veach-bidir, cornell-vol and volumetric-caustic (see
//!   that test for what is asserted and what is only printed).

mod common;

use common::agreement::{agreement, mlt, reference, runs};
use common::{load, shared_dir};
use pathspace::film::output::write_exr;
use pathspace::integrators::pssmlt::MltError;

#[test]
fn mlt_is_identical_for_one_and_two_threads() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let tmp = tempfile::tempdir().unwrap();
    for name in ["pssmlt", "mmlt"] {
        // 20 chains: three groups of 8, 8 and 4.
        let params = [("chains", "20"), ("luminance_samples", "5000")];
        let mut files = Vec::new();
        for threads in [1usize, 2] {
            let (film, _) = mlt(&scene, name, &params, 8, 42, threads).unwrap();
            let p = tmp.path().join(format!("{name}{threads}.exr"));
            write_exr(&p, film.width, film.height, &film.image()).unwrap();
            files.push(std::fs::read(&p).unwrap());
        }
        assert!(files[0].len() > 1000);
        assert!(
            files[0] == files[1],
            "{name}: 1-thread and 2-thread renders differ"
        );
        let a = mlt(&scene, name, &params, 8, 42, 2).unwrap().0.image();
        let b = mlt(&scene, name, &params, 8, 43, 2).unwrap().0.image();
        assert!(a != b, "{name}: the seed changes nothing");
    }
}

#[test]
fn pssmlt_and_mmlt_agree_with_bdpt_on_cbox() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let bdpt = reference(&scene, "bdpt", &[], 1024);
    let params = [("luminance_samples", "20000")];
    for name in ["pssmlt", "mmlt"] {
        let rs = runs(&scene, name, &params, 64, 8);
        for (_, s) in &rs {
            assert_eq!(s.non_finite_proposals, 0, "{name}: non-finite proposals");
            assert_eq!(
                s.bootstrap_non_finite, 0,
                "{name}: non-finite bootstrap samples"
            );
            assert!(
                s.acceptance > 0.05 && s.acceptance < 0.99,
                "{name}: acceptance"
            );
            assert_eq!(s.mutations, 64 * 32 * 32);
        }
        let a = agreement(&format!("cbox {name} vs bdpt"), &scene, &rs, &bdpt, 16);
        assert!(a.mean_z < 3.0, "{name}: image mean {} σ off", a.mean_z);
        assert!(
            a.worst_block_z < 6.0,
            "{name}: a block is {} σ off",
            a.worst_block_z
        );
    }
}

#[test]
fn scene_without_light_is_a_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let xml = r#"<scene version="3.0.0">
    <sensor type="perspective"><float name="fov" value="40"/>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    </sensor>
    <shape type="sphere"><point name="center" x="0" y="0" z="5"/><bsdf type="diffuse"/></shape>
</scene>"#;
    let p = dir.path().join("dark.xml");
    std::fs::write(&p, xml).unwrap();
    let scene = load(&p, &[]);
    for name in ["pssmlt", "mmlt"] {
        let e = mlt(&scene, name, &[("luminance_samples", "1000")], 4, 1, 1).unwrap_err();
        assert!(
            matches!(e, MltError::NoLight { .. }),
            "{name}: expected NoLight, got {e}"
        );
        assert!(e.to_string().contains("bootstrap found no light"), "{e}");
    }
}

/// The caustic and fog scenes at 64² (crop = film), R = 4 runs of 64 mutations per pixel
/// against 512-spp `bdpt` and 1024-spp `volpath` renders; 32 px blocks. Took 26 min on the
/// 2 shared cores (with a build running beside it).
/// Asserted (k = 6 as on cbox; with R − 1 = 3 degrees of freedom this is loose, P(|t₃| > 6) ≈
/// 1 %): veach-bidir `pssmlt`/`mmlt` against `bdpt`, and on the fog scenes `pssmlt` with
/// bidirectional = false against `volpath`. Printed only: the fog scenes' bidirectional MLT
/// against `bdpt` and `volpath` (bdpt's known glass-in-fog defect makes either a moving
/// target).
#[test]
#[ignore]
fn mlt_agrees_on_caustic_and_fog_scenes() {
    let Some(dir) = shared_dir() else { return };
    let params = [("luminance_samples", "20000")];
    let uni = [("luminance_samples", "20000"), ("bidirectional", "false")];
    let res = [("resx", "64"), ("resy", "64"), ("res", "64")];
    let scene = load(&dir.join("scenes/veach-bidir/scene.xml"), &res);
    let bdpt = reference(&scene, "bdpt", &[], 512);
    for name in ["pssmlt", "mmlt"] {
        let rs = runs(&scene, name, &params, 64, 4);
        let a = agreement(
            &format!("veach-bidir {name} vs bdpt"),
            &scene,
            &rs,
            &bdpt,
            32,
        );
        assert!(a.mean_z < 3.0 && a.worst_block_z < 6.0);
        assert!(rs.iter().all(|(_, s)| s.non_finite_proposals == 0));
    }
    for file in [
        "scenes/cornell-vol/cornell-vol.xml",
        "scenes/volumetric-caustic/scene.xml",
    ] {
        let scene = load(&dir.join(file), &res);
        let volpath = reference(&scene, "volpath", &[], 1024);
        let bdpt = reference(&scene, "bdpt", &[], 512);
        let rs = runs(&scene, "pssmlt", &uni, 64, 4);
        let a = agreement(
            &format!("{file} pssmlt(uni) vs volpath"),
            &scene,
            &rs,
            &volpath,
            32,
        );
        for name in ["pssmlt", "mmlt"] {
            let rb = runs(&scene, name, &params, 64, 4);
            agreement(&format!("{file} {name} vs bdpt"), &scene, &rb, &bdpt, 32);
            agreement(
                &format!("{file} {name} vs volpath"),
                &scene,
                &rb,
                &volpath,
                32,
            );
        }
        assert!(a.mean_z < 3.0 && a.worst_block_z < 6.0, "{file}");
    }
}
