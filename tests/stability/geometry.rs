//! Geometry cases: degenerate triangles, a scene far from the origin.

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

#[test]
fn degenerate_triangles_in_a_mesh_and_in_an_emitter() {
    let dir = std::env::temp_dir().join(format!("pathspace-stability-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut est = Vec::new();
    for degenerate in [false, true] {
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
        est.push(pt);
    }
    // Zero-area triangles are never hit and never sampled: the image is unchanged.
    assert_agree("with vs without degenerate triangles", est[0], est[1], 0.02);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scene_1e5_units_from_the_origin_renders_the_same() {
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
    for integ in ["path", "bdpt"] {
        let a = estimate(&near, integ, &d, SPP);
        let b = estimate(&far_xml, integ, &d, SPP);
        assert_agree(&format!("{integ}: at the origin vs 1e5 away"), a, b, 0.02);
    }
}
