//! The scene analysis (`pathspace::analysis`) on the shipped scenes, on `../shared` scenes
//! (skipped with a printed reason when absent) and on small synthetic scenes written here, and
//! the decisions it drives: the surface-only loops of volpath and of the bdpt family (bdpt,
//! pssmlt, mmlt, mlt) on media-free scenes (the same bytes as the forced general loop), the
//! reported choice, and `render --integrator auto`.

mod common;

use common::{block_stats, load, mean, repo_path, shared_dir};
use glam::Vec3;
use pathspace::analysis::decisions::{self, BDPT_TRUSTED_WITH_MEDIA};
use pathspace::analysis::effects::MediaKind;
use pathspace::analysis::Effects;
use pathspace::film::Film;
use pathspace::geometry::shape::Geometry;
use pathspace::integrators::volpath::settings::MediaLoop;
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::render::{render, Budget, RenderOptions, RenderStats};
use pathspace::scene::Scene;
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn analyse(path: &Path, defines: &[(&str, &str)]) -> (Scene, Effects) {
    let scene = load(path, defines);
    let e = Effects::of(&scene);
    println!("{}: {}", path.display(), e.summary());
    (scene, e)
}

fn is_sphere(scene: &Scene, shape: u32) -> bool {
    matches!(scene.shapes[shape as usize].geometry, Geometry::Sphere(_))
}

#[test]
fn shipped_cornell_fog_homogeneous_fog_glass_and_mirror() {
    let (scene, e) = analyse(&repo_path("scenes/cornell-fog.xml"), &[("res", "32")]);
    assert_eq!(e.media.kind, MediaKind::Homogeneous);
    assert!(!e.media.chromatic);
    assert_eq!(e.media.media.len(), 1);
    assert!(!e.media.media[0].bounded_by.is_empty());
    assert_eq!(e.surfaces.specular_refractive.len(), 1);
    assert!(is_sphere(&scene, e.surfaces.specular_refractive[0]));
    // The glass sphere and the mirror block reflect specularly.
    assert_eq!(e.surfaces.specular_reflective.len(), 2);
    assert!(e.surfaces.glossy.is_empty());
    assert_eq!(e.emitters.area, 1);
    assert!(e.camera.emitters_visible(), "the ceiling light is in view");
    assert!(e.caustics.through_refraction);
    // Light inside glass meets the glass again: no finite bound.
    assert_eq!(e.specular_chain.max_vertices, None);
    let auto = decisions::choose_integrator(&e);
    let expect = if BDPT_TRUSTED_WITH_MEDIA {
        "bdpt"
    } else {
        "volpath"
    };
    assert_eq!(auto.name, expect, "{}", auto.reason);
}

#[test]
fn shipped_cornell_glass_no_media_glass_caustic_picks_bdpt() {
    let (scene, e) = analyse(&repo_path("scenes/cornell-glass.xml"), &[("res", "32")]);
    assert_eq!(e.media.kind, MediaKind::None);
    assert!(!e.media.present());
    assert_eq!(e.surfaces.specular_refractive.len(), 1);
    assert!(is_sphere(&scene, e.surfaces.specular_refractive[0]));
    assert!(e.caustics.through_refraction);
    assert!(e.delta_lights_only_through_specular.is_empty());
    let auto = decisions::choose_integrator(&e);
    assert_eq!(auto.name, "bdpt", "{}", auto.reason);
    assert!(auto.reason.contains("mlt"), "{}", auto.reason);
}

#[test]
fn shared_cbox_no_media_no_specular_picks_path() {
    let Some(shared) = shared_dir() else { return };
    let (_, e) = analyse(&shared.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    assert_eq!(e.media.kind, MediaKind::None);
    assert!(!e.surfaces.has_specular());
    assert!(e.surfaces.glossy.is_empty());
    assert!(e.surfaces.null_interfaces.is_empty());
    assert!(!e.textures.any());
    assert_eq!((e.emitters.area, e.emitters.delta()), (1, 0));
    assert!(e.camera.emitters_visible());
    assert!(!e.caustics.through_refraction && !e.caustics.through_reflection);
    assert_eq!(e.specular_chain.max_vertices, Some(0));
    assert_eq!(decisions::choose_integrator(&e).name, "path");
    let (l, _) = decisions::choose_media_loop(&e.media, false);
    assert_eq!(l, MediaLoop::SurfaceOnly);
}

#[test]
fn shared_volumetric_caustic_homogeneous_medium_refractive_sphere() {
    let Some(shared) = shared_dir() else { return };
    let (scene, e) = analyse(
        &shared.join("scenes/volumetric-caustic/scene.xml"),
        &[("resx", "32"), ("resy", "32")],
    );
    assert_eq!(e.media.kind, MediaKind::Homogeneous);
    assert_eq!(e.surfaces.specular_refractive.len(), 1);
    assert!(is_sphere(&scene, e.surfaces.specular_refractive[0]));
    // The fog boundary is an index-matched (null) surface.
    assert!(!e.surfaces.null_interfaces.is_empty());
    assert!(e.caustics.through_refraction);
    assert!(e.emitter_reach[0].direct_in_medium > 0);
    let (l, _) = decisions::choose_media_loop(&e.media, false);
    assert_eq!(l, MediaLoop::General);
}

#[test]
fn shared_veach_bidir_glass_egg_and_glossy_picks_bdpt() {
    let Some(shared) = shared_dir() else { return };
    let (_, e) = analyse(
        &shared.join("scenes/veach-bidir/scene.xml"),
        &[("resx", "32"), ("resy", "32")],
    );
    assert_eq!(e.media.kind, MediaKind::None);
    assert_eq!(e.surfaces.specular_refractive.len(), 1);
    assert!(!e.surfaces.glossy.is_empty());
    assert_eq!(e.emitters.area, 2);
    assert!(e.caustics.through_refraction);
    assert_eq!(decisions::choose_integrator(&e).name, "bdpt");
}

#[test]
fn shared_cornell_vol_chromatic_fog_camera_inside() {
    let Some(shared) = shared_dir() else { return };
    let (_, e) = analyse(
        &shared.join("scenes/cornell-vol/cornell-vol.xml"),
        &[("res", "32")],
    );
    assert_eq!(e.media.kind, MediaKind::Homogeneous);
    assert!(e.media.chromatic, "the glass spheres absorb per channel");
    assert!(e.media.camera_medium.is_some());
    assert_eq!(e.surfaces.specular_refractive.len(), 3);
    assert!(e.surfaces.specular_reflective.len() >= 6);
    assert!(e.caustics.through_refraction);
}

/// Every Mitsuba media test: kind, chromaticity, lobes and emitters as the file names say.
#[test]
fn shared_media_tests_match_their_names() {
    let Some(shared) = shared_dir() else { return };
    let dir = shared.join("scenes/media-tests/tests/scenes/participating_media");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("media-tests folder")
        .filter_map(|f| f.ok().map(|f| f.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "xml"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 12);
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let (_, e) = analyse(f, &[]);
        let kind = if name.starts_with("test_hetero") {
            MediaKind::Heterogeneous
        } else if name.starts_with("test_homo") {
            MediaKind::Homogeneous
        } else {
            MediaKind::None
        };
        assert_eq!(e.media.kind, kind, "{name}");
        if name.contains("spectral") {
            assert!(e.media.chromatic, "{name}");
        }
        if kind != MediaKind::None {
            assert!(
                e.media.media.iter().all(|m| !m.bounded_by.is_empty()),
                "{name}"
            );
        }
        if name.contains("_dielectric") {
            assert!(!e.surfaces.specular_refractive.is_empty(), "{name}");
        }
        if name.contains("roughdielectric") {
            assert!(e.surfaces.specular_refractive.is_empty(), "{name}");
            assert!(!e.surfaces.glossy.is_empty(), "{name}");
        }
        assert_eq!(
            e.emitters.delta_position,
            name.contains("spot") as u32,
            "{name}"
        );
        if name.contains("envmap") {
            assert_eq!(e.emitters.environment, 1, "{name}");
        }
        let auto = decisions::choose_integrator(&e);
        match kind {
            MediaKind::None => assert_eq!(auto.name, "path", "{name}: {}", auto.reason),
            _ => assert_ne!(auto.name, "path", "{name}: {}", auto.reason),
        }
    }
}

/// A scene file in a temporary folder: `body` inside `<scene>`, with a camera at z = 4
/// looking at the origin and a 16² film.
fn synthetic(name: &str, body: &str) -> (Scene, Effects) {
    let dir = std::env::temp_dir().join(format!("pathspace-effects-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(format!("{name}.xml"));
    let xml = format!(
        r#"<scene version="3.0.0">
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="10"/><translate z="-2"/></transform>
        <bsdf type="diffuse"/>
    </shape>
    {body}
</scene>"#
    );
    std::fs::write(&path, xml).expect("write scene");
    analyse(&path, &[])
}

#[test]
fn point_light_inside_glass_is_reachable_only_through_specular_chains() {
    let glass_ball = r#"
    <shape type="sphere"><float name="radius" value="0.5"/><bsdf type="dielectric"/></shape>
    <emitter type="point"><point name="position" x="0" y="0" z="0"/></emitter>"#;
    let (_, e) = synthetic("point-in-glass", glass_ball);
    assert_eq!(e.emitters.delta_position, 1);
    assert_eq!(e.delta_lights_only_through_specular, vec![0]);
    assert_eq!(e.emitter_reach[0].direct, 0);
    assert_eq!(
        e.emitter_reach[0].specular_refractive,
        pathspace::analysis::reach::emitter_rays(1)
    );
    let auto = decisions::choose_integrator(&e);
    assert_eq!(auto.name, "bdpt", "{}", auto.reason);
    assert!(auto.reason.contains("unidirectional"), "{}", auto.reason);

    // The same light beside the ball reaches the wall directly.
    let beside = r#"
    <shape type="sphere"><float name="radius" value="0.5"/><bsdf type="dielectric"/></shape>
    <emitter type="point"><point name="position" x="1.5" y="0" z="0"/></emitter>"#;
    let (_, e) = synthetic("point-beside-glass", beside);
    assert!(e.delta_lights_only_through_specular.is_empty());
    assert!(e.emitter_reach[0].direct > 0);
    assert!(e.emitter_reach[0].specular_refractive > 0);
}

#[test]
fn specular_chain_bound() {
    // One one-sided mirror facing the diffuse wall: a chain has at most one vertex.
    let one = r#"
    <shape type="rectangle"><bsdf type="conductor"/></shape>
    <emitter type="point"><point name="position" x="0" y="0" z="1"/></emitter>"#;
    let (_, e) = synthetic("one-mirror", one);
    assert_eq!(e.specular_chain.max_vertices, Some(1));
    // Two mirrors facing each other (z = 0 facing +z, z = 1 facing −z): unbounded.
    let facing = r#"
    <shape type="rectangle"><bsdf type="conductor"/></shape>
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="180"/><translate z="1"/></transform>
        <bsdf type="conductor"/>
    </shape>"#;
    let (_, e) = synthetic("facing-mirrors", facing);
    assert_eq!(e.specular_chain.max_vertices, None);
    assert_eq!(e.specular_chain.cycle.len(), 2);
    // The second mirror behind the first, both facing +z: second → first is possible, first →
    // second is not (behind its plane), so at most two vertices; with the second turned
    // away (facing −z), neither sees the other: one.
    let stacked = r#"
    <shape type="rectangle"><bsdf type="conductor"/></shape>
    <shape type="rectangle">
        <transform name="to_world"><translate z="-1"/></transform>
        <bsdf type="conductor"/>
    </shape>"#;
    let (_, e) = synthetic("mirrors-stacked", stacked);
    assert_eq!(e.specular_chain.max_vertices, Some(2));
    let away = r#"
    <shape type="rectangle"><bsdf type="conductor"/></shape>
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="180"/><translate z="-1"/></transform>
        <bsdf type="conductor"/>
    </shape>"#;
    let (_, e) = synthetic("mirrors-back-to-back", away);
    assert_eq!(e.specular_chain.max_vertices, Some(1));
    // A two-sided mirror pair back to back reflects on both sides: each sees the other.
    let two_sided = r#"
    <shape type="rectangle"><bsdf type="twosided"><bsdf type="conductor"/></bsdf></shape>
    <shape type="rectangle">
        <transform name="to_world"><translate z="-1"/></transform>
        <bsdf type="twosided"><bsdf type="conductor"/></bsdf>
    </shape>"#;
    let (_, e) = synthetic("two-sided-mirrors", two_sided);
    assert_eq!(e.specular_chain.max_vertices, None);
}

fn render_stats(
    scene: &Scene,
    integrator: &Integrator,
    spp: u32,
    seed: u64,
) -> (Film, RenderStats) {
    let opts = RenderOptions {
        budget: Budget::Spp(spp),
        seed,
        threads: 0,
    };
    render(
        scene,
        integrator,
        &opts,
        &AtomicBool::new(false),
        &|_, _, _| {},
    )
}

fn volpath(scene: &Scene, force: bool) -> Integrator {
    let mut spec: IntegratorSpec = scene.integrator.clone();
    spec.name = "volpath".into();
    spec.params.retain(|k, _| k == "max_depth");
    if force {
        spec.params.insert("force_media_code".into(), "true".into());
    }
    Integrator::from_spec(&spec).expect("volpath")
}

/// A media-free scene reports the surface-only loop and runs it (no path enters the general
/// loop); forcing the general loop runs it for every path, and the two images agree.
///
/// Agreement: independent seeds, 64×64 cbox at 64 spp each; every 16×16 block mean and the
/// image mean, per channel, within k = 4 combined standard errors, σ² = σ²_a + σ²_b from each
/// render's own per-pixel variance of the mean (`Film::variance_of_mean`), averaged over the
/// block. 16 blocks × 3 channels: a correct pair fails with probability ≈ 48 · 6.3e-5 = 0.3 %.
#[test]
fn media_free_scene_runs_surface_only_loop_and_forcing_general_agrees() {
    let Some(shared) = shared_dir() else { return };
    let scene = load(&shared.join("scenes/cbox/cbox.xml"), &[("res", "64")]);
    let e = Effects::of(&scene);
    let mut auto = volpath(&scene, false);
    let choice = decisions::apply_media_loop(&mut auto, &e.media, false);
    assert_eq!(choice.media_loop, "surface_only", "{}", choice.reason);
    let (fa, sa) = render_stats(&scene, &volpath(&scene, false), 64, 1);
    assert_eq!(sa.media_loop_paths, 0, "the surface-only loop ran");
    let forced = volpath(&scene, true);
    let mut f2 = forced.clone();
    let choice = decisions::apply_media_loop(&mut f2, &e.media, false);
    assert_eq!((choice.media_loop, choice.forced), ("general", true));
    let (fb, sb) = render_stats(&scene, &forced, 64, 2);
    assert_eq!(
        sb.media_loop_paths, sb.samples,
        "the general loop ran for every path"
    );
    assert_eq!(sa.samples, sb.samples);

    let (w, h) = (fa.width, fa.height);
    let (ia, va) = (fa.image(), fa.variance_of_mean());
    let (ib, vb) = (fb.image(), fb.variance_of_mean());
    let k = 4.0f32;
    let ba = block_stats(w, h, &ia, &va, 16);
    let bb = block_stats(w, h, &ib, &vb, 16);
    let mut worst = 0.0f32;
    for ((ma, sa2), (mb, sb2)) in ba.iter().zip(&bb) {
        let z = (*ma - *mb).abs() / (*sa2 + *sb2).max(Vec3::splat(1e-20)).powf(0.5);
        worst = worst.max(z.max_element());
    }
    let n = (w * h) as f32;
    let var_mean = |v: &[Vec3]| v.iter().copied().sum::<Vec3>() / (n * n);
    let z_mean = (mean(&ia) - mean(&ib)).abs() / (var_mean(&va) + var_mean(&vb)).powf(0.5);
    println!(
        "surface-only vs forced general: worst 16 px block {worst:.2} σ, image mean {:.2} σ",
        z_mean.max_element()
    );
    assert!(worst < k, "a block differs by {worst} σ");
    assert!(z_mean.max_element() < k, "image mean differs by {z_mean} σ");
}

/// `render --integrator auto` prints its choice and writes `effects` and `decisions`.
#[test]
fn cli_auto_prints_and_records_the_choice() {
    let dir = std::env::temp_dir().join(format!("pathspace-effects-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("glass.exr");
    let stats = dir.join("glass.json");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_pathspace"))
        .args([
            "render",
            "--integrator",
            "auto",
            "--spp",
            "1",
            "-D",
            "res=16",
            "-o",
        ])
        .arg(&out)
        .arg("--stats")
        .arg(&stats)
        .arg(repo_path("scenes/cornell-glass.xml"))
        .output()
        .expect("run pathspace");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("decisions: integrator 'bdpt' (auto)"),
        "{stderr}"
    );
    assert!(stderr.contains("effects"), "{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["integrator"], "bdpt");
    assert_eq!(json["decisions"]["integrator_from"], "auto");
    assert_eq!(json["effects"]["media"]["kind"], "none");
    assert_eq!(json["effects"]["caustics"]["through_refraction"], true);

    // Forcing the general loop on a media-free scene is recorded and visible in the counters.
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_pathspace"))
        .args([
            "render",
            "--integrator",
            "volpath",
            "--force-media-code",
            "--quiet",
        ])
        .args(["--spp", "1", "-D", "res=16", "-o"])
        .arg(&out)
        .arg("--stats")
        .arg(&stats)
        .arg(repo_path("scenes/cornell-glass.xml"))
        .output()
        .expect("run pathspace");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(run.stderr.is_empty(), "--quiet prints nothing");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["decisions"]["volpath_loop"]["media_loop"], "general");
    assert_eq!(json["decisions"]["volpath_loop"]["forced"], true);
    assert_eq!(json["stats"]["media_loop_paths"], json["stats"]["samples"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `name` with the scene's `max_depth` and `extra` parameters, `force_media_code` when asked.
fn integrator(scene: &Scene, name: &str, extra: &[(&str, &str)], force: bool) -> Integrator {
    let mut spec: IntegratorSpec = scene.integrator.clone();
    spec.name = name.into();
    spec.params.retain(|k, _| k == "max_depth");
    for (k, v) in extra {
        spec.params.insert(k.to_string(), v.to_string());
    }
    if force {
        spec.params.insert("force_media_code".into(), "true".into());
    }
    Integrator::from_spec(&spec).expect("integrator spec")
}

/// The film's image as bit patterns (byte identity, not closeness).
fn image_bits(f: &Film) -> Vec<[u32; 3]> {
    f.image()
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect()
}

/// A media-free scene with a thin-dielectric panel between the light and the wall: the
/// surface-only connections cross a null lobe (no any-hit shortcut there).
fn thin_panel_scene() -> Scene {
    let body = r#"
    <shape type="sphere">
        <point name="center" x="0" y="1.2" z="0.5"/><float name="radius" value="0.3"/>
        <emitter type="area"><rgb name="radiance" value="8"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="1.5"/><translate z="-0.5"/></transform>
        <bsdf type="thindielectric"/>
    </shape>"#;
    let (scene, e) = synthetic("thin-panel", body);
    assert!(!e.media.present() && scene.has_null_interfaces);
    scene
}

/// On media-free scenes the surface-only instance of every specialised estimator gives the
/// same bytes as the forced general instance (same seed, same budget): the specialisation
/// removes work, never changes a number. The pixel estimators also show which loop ran: no
/// path entered the general loop in the first render, every one in the second. Scenes: the
/// shipped cornell-glass (dielectric, no null interface: any-hit connections), the synthetic
/// thin panel (null-lobe crossings) and, when present, ../shared cbox.
#[test]
fn media_free_scenes_give_the_same_bytes_in_both_loop_instances() {
    let mut scenes = vec![
        (
            "cornell-glass",
            load(&repo_path("scenes/cornell-glass.xml"), &[("res", "24")]),
        ),
        ("thin-panel", thin_panel_scene()),
    ];
    if let Some(shared) = shared_dir() {
        scenes.push((
            "cbox",
            load(&shared.join("scenes/cbox/cbox.xml"), &[("res", "24")]),
        ));
    }
    // MLT budgets are small (a few mutations per pixel, a short bootstrap): identity needs no
    // convergence.
    let mlt = [("luminance_samples", "2000"), ("chains", "4")];
    let pssmlt_uni = [
        ("luminance_samples", "2000"),
        ("chains", "4"),
        ("bidirectional", "false"),
    ];
    let mmlt = [
        ("luminance_samples", "2000"),
        ("chains", "4"),
        ("max_depth", "5"),
    ];
    // (integrator, extra parameters, rendered by the pixel driver: its counters are checked)
    type Case<'a> = (&'a str, &'a [(&'a str, &'a str)], bool);
    let cases: [Case; 6] = [
        ("volpath", &[], true),
        ("bdpt", &[], true),
        ("pssmlt", &mlt, false),
        ("pssmlt", &pssmlt_uni, false),
        ("mmlt", &mmlt, false),
        ("mlt", &mlt, false),
    ];
    for (label, scene) in &scenes {
        let e = Effects::of(scene);
        assert!(!e.media.present(), "{label} has media");
        for (name, extra, pixel_driver) in cases {
            let auto = integrator(scene, name, extra, false);
            let forced = integrator(scene, name, extra, true);
            let mut chosen = auto.clone();
            let choice = decisions::apply_media_loop(&mut chosen, &e.media, false);
            assert_eq!(
                (choice.media_loop, choice.forced),
                ("surface_only", false),
                "{label} {name}: {}",
                choice.reason
            );
            let mut chosen = forced.clone();
            let choice = decisions::apply_media_loop(&mut chosen, &e.media, false);
            assert_eq!((choice.media_loop, choice.forced), ("general", true));
            let (fa, sa) = render_stats(scene, &auto, 4, 7);
            let (fb, sb) = render_stats(scene, &forced, 4, 7);
            let (ia, ib) = (image_bits(&fa), image_bits(&fb));
            let lit = fa.image().iter().filter(|p| p.max_element() > 0.0).count();
            println!("{label} {name} {extra:?}: {lit} lit pixels");
            assert!(lit > 0, "{label} {name}: a black image shows nothing");
            let differ = ia.iter().zip(&ib).filter(|(a, b)| a != b).count();
            assert_eq!(
                differ, 0,
                "{label} {name} {extra:?}: {differ} pixels differ"
            );
            if pixel_driver {
                assert_eq!(sa.media_loop_paths, 0, "{label} {name}: surface-only ran");
                assert_eq!(
                    sb.media_loop_paths, sb.samples,
                    "{label} {name}: general ran"
                );
            }
        }
    }
}

/// The bdpt family's loop (`bdpt`, `pssmlt`, `mmlt`, path-space `mlt`) is decided like
/// volpath's and reported: surface-only on a media-free scene, general on a scene with media,
/// general when forced (by the parameter or by the command line's flag).
#[test]
fn bdpt_family_loop_choice_is_decided_and_recorded() {
    let glass = load(&repo_path("scenes/cornell-glass.xml"), &[("res", "16")]);
    let fog = load(&repo_path("scenes/cornell-fog.xml"), &[("res", "16")]);
    let mlt = [("luminance_samples", "100")];
    let families = [
        ("bdpt", &[][..]),
        ("pssmlt", &mlt[..]),
        ("mmlt", &mlt[..]),
        ("mlt", &mlt[..]),
    ];
    for (name, extra) in families {
        for (scene, force, expect) in [
            (&glass, false, "surface_only"),
            (&glass, true, "general"),
            (&fog, false, "general"),
            (&fog, true, "general"),
        ] {
            let e = Effects::of(scene);
            let mut integ = integrator(scene, name, extra, force);
            let choice = decisions::apply_media_loop(&mut integ, &e.media, false);
            assert_eq!(choice.family, "bdpt", "{name}");
            assert_eq!(choice.media_loop, expect, "{name}: {}", choice.reason);
            assert_eq!(choice.forced, force, "{name}");
            let d = decisions::record(&e, &integ, "flag", choice);
            assert_eq!(d.bdpt_loop.media_loop, expect, "{name}");
            // The same flag through the command line's argument instead of the parameter.
            let mut integ = integrator(scene, name, extra, false);
            let choice = decisions::apply_media_loop(&mut integ, &e.media, force);
            assert_eq!(
                (choice.media_loop, choice.forced),
                (expect, force),
                "{name}"
            );
            let specialised = pathspace::analysis::specialise(scene, &integ);
            let runs = match &specialised {
                Integrator::Bdpt(s) => s.media_loop,
                Integrator::Mlt(s) => s.media_loop,
                _ => unreachable!("{name} is not a bdpt-family integrator"),
            };
            let want = if expect == "general" {
                MediaLoop::General
            } else {
                MediaLoop::SurfaceOnly
            };
            assert_eq!(runs, want, "{name}");
        }
    }
}

/// `render --integrator bdpt` records the bdpt loop in the stats JSON and its counters show
/// it ran; `--force-media-code` flips both.
#[test]
fn cli_records_the_bdpt_loop() {
    let dir = std::env::temp_dir().join(format!("pathspace-effects-bdpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("glass.exr");
    let stats = dir.join("glass.json");
    for (force, expect) in [(false, "surface_only"), (true, "general")] {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_pathspace"));
        cmd.args(["render", "--integrator", "bdpt", "--quiet"]);
        if force {
            cmd.arg("--force-media-code");
        }
        let run = cmd
            .args(["--spp", "1", "-D", "res=16", "-o"])
            .arg(&out)
            .arg("--stats")
            .arg(&stats)
            .arg(repo_path("scenes/cornell-glass.xml"))
            .output()
            .expect("run pathspace");
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        assert_eq!(json["decisions"]["bdpt_loop"]["media_loop"], expect);
        assert_eq!(json["decisions"]["bdpt_loop"]["forced"], force);
        let general_paths = json["stats"]["media_loop_paths"].as_u64().unwrap();
        let samples = json["stats"]["samples"].as_u64().unwrap();
        assert!(samples > 0);
        assert_eq!(general_paths, if force { samples } else { 0 });
    }
    let _ = std::fs::remove_dir_all(&dir);
}
