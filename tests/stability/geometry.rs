//! Geometry cases: degenerate triangles, a scene far from the origin. The MLT integrators
//! (`pssmlt`, `mmlt`, `mlt`): a clean run each in CI on the hard variant, agreement with `path`
//! in the `#[ignore]` tests `*_mlt_agreement`.

use super::harness::*;

/// A unit quad in the xz-plane facing +y, as two triangles, optionally with a zero-area
/// triangle (collinear vertices) and a triangle with a repeated vertex.
fn quad_obj(degenerate: bool) -> String {
    let mut s = String::from("v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nv 0 0 -1\n");
    s += "f 1 3 2\nf 1 4 3\n";
    if degenerate {
        // 1, 5, 2 are collinear (zero area); 3 3 4 repeats a vertex; 2 2 2 is a point.
        s += "f 1 5 2\nf 3 3 4\nf 2 2 2\n";
    }
    s
}

fn degenerate(mlt: MltCheck) {
    let dir = std::env::temp_dir().join(format!(
        "pathspace-stability-{}-{mlt:?}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let mut est = Vec::new();
    let variants: &[bool] = match mlt {
        MltCheck::Stable => &[false, true],
        MltCheck::Agree => &[true],
    };
    for &degenerate in variants {
        let obj = dir.join(format!("quad-{degenerate}.obj"));
        std::fs::write(&obj, quad_obj(degenerate)).unwrap();
        let o = obj.display();
        // A diffuse panel on the floor and the ceiling light, both from the same mesh.
        let inner = format!(
            r#"<shape type="obj"><string name="filename" value="{o}"/>
                <transform name="to_world"><scale value="0.5"/><translate y="-0.6"/></transform>
                <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.5, 0.3"/></bsdf></shape>"#
        );
        let light = format!(
            r#"<shape type="obj"><string name="filename" value="{o}"/>
                <transform name="to_world"><scale value="0.25"/><rotate x="1" angle="180"/><translate y="0.999"/></transform>
                <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
                <emitter type="area"><rgb name="radiance" value="8, 8, 8"/></emitter></shape>"#
        );
        let xml = room(&inner, &light);
        let d = [("max_depth", "8")];
        let pt = estimate(&xml, "path", &d, SPP);
        if mlt == MltCheck::Agree {
            check_mlt_agreement("degenerate triangles", &xml, &d, pt, 0.02);
            continue;
        }
        let bd = estimate(&xml, "bdpt", &d, SPP);
        let vp = estimate(&xml, "volpath", &d, SPP);
        assert_agree(
            &format!("degenerate = {degenerate}: path vs bdpt"),
            pt,
            bd,
            0.02,
        );
        assert_agree(
            &format!("degenerate = {degenerate}: path vs volpath"),
            pt,
            vp,
            0.02,
        );
        // The MLT integrators on the hard variant (the other is its control).
        if degenerate {
            check_mlt_stable("degenerate triangles", &xml, &d);
        }
        est.push(pt);
    }
    if mlt == MltCheck::Stable {
        // Zero-area triangles are never hit and never sampled: the image is unchanged.
        assert_agree("with vs without degenerate triangles", est[0], est[1], 0.02);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn far_from_origin(mlt: MltCheck) {
    // Scaled by 100 so that f32 at 10⁵ (ULP 0.0078) still resolves the room's 200-unit
    // geometry to 4·10⁻⁵ of its size; ray offsets must scale with the coordinates.
    let (s, far) = (100.0f32, 1e5f32);
    let light = |offset: f32| {
        format!(
            r#"<shape type="rectangle"><transform name="to_world"><scale value="0.25"/><rotate x="1" angle="90"/><translate y="0.99"/>{}</transform>
               <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
               <emitter type="area"><rgb name="radiance" value="8, 8, 8"/></emitter></shape>"#,
            outer(s, offset)
        )
    };
    let sphere = |offset: f32| {
        format!(
            r#"<shape type="sphere"><float name="radius" value="0.3"/><transform name="to_world"><translate y="-0.7"/>{}</transform>
               <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf></shape>"#,
            outer(s, offset)
        )
    };
    let d = [("max_depth", "8")];
    let near = room_at(&sphere(0.0), &light(0.0), s, 0.0);
    let far_xml = room_at(&sphere(far), &light(far), s, far);
    if mlt == MltCheck::Agree {
        // The MLT integrators 10⁵ away against `path` at the origin.
        let near_path = estimate(&near, "path", &d, SPP);
        check_mlt_agreement("1e5 from the origin", &far_xml, &d, near_path, 0.02);
        return;
    }
    for integ in ["path", "bdpt"] {
        let a = estimate(&near, integ, &d, SPP);
        let b = estimate(&far_xml, integ, &d, SPP);
        assert_agree(&format!("{integ}: at the origin vs 1e5 away"), a, b, 0.02);
    }
    check_mlt_stable("1e5 from the origin", &far_xml, &d);
}

#[test]
fn degenerate_triangles_in_a_mesh_and_in_an_emitter() {
    degenerate(MltCheck::Stable);
}

#[test]
fn scene_1e5_units_from_the_origin_renders_the_same() {
    far_from_origin(MltCheck::Stable);
}

#[test]
#[ignore]
fn degenerate_triangles_mlt_agreement() {
    degenerate(MltCheck::Agree);
}

#[test]
#[ignore]
fn far_from_origin_mlt_agreement() {
    far_from_origin(MltCheck::Agree);
}
