//! Upgrading scene files written for older Mitsuba versions (file `version` < 2.0.0, i.e.
//! Mitsuba 0.5/0.6 syntax) to Mitsuba 3 conventions, as Mitsuba 3's `upgrade_tree` does:
//!
//! * every `name` attribute (except on `<default>`) goes from camelCase to snake_case
//!   ([`camel_to_snake`]: `intIOR` → `int_ior`, `toWorld` → `to_world`);
//! * the `<lookAt>` tag becomes `<lookat>`;
//! * `diffuse_reflectance` of a `diffuse` BSDF becomes `reflectance`;
//! * float properties `uoffset`, `voffset`, `uscale`, `vscale` become a `to_uv` transform
//!   (translate, then scale — see [`upgrade_uv`]).

use glam::{DMat4, DVec3};

use super::node::{Node, Prop, Tag, Value};

/// A parsed `major.minor.patch` file version.
pub type Version = (u32, u32, u32);

/// The first version using Mitsuba 2/3 syntax; older files are upgraded.
pub const SNAKE_CASE_VERSION: Version = (2, 0, 0);

/// Parses `"0.6.0"`, `"3.0"` or `"2"` (missing components are 0). `None` if malformed.
pub fn parse_version(s: &str) -> Option<Version> {
    let mut parts = s.trim().split('.');
    let mut next = |required: bool| -> Option<u32> {
        match parts.next() {
            Some(p) => p.trim().parse().ok(),
            None if required => None,
            None => Some(0),
        }
    };
    let v = (next(true)?, next(false)?, next(false)?);
    if parts.next().is_some() {
        return None;
    }
    Some(v)
}

/// Mitsuba 3's camelCase → snake_case conversion: wherever a lowercase ASCII letter is followed
/// by an uppercase one, insert `_` and lowercase the run of uppercase letters that follows.
pub fn camel_to_snake(name: &str) -> String {
    let mut out = String::with_capacity(name.len() + 4);
    let chars: Vec<char> = name.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        out.push(c);
        i += 1;
        if c.is_ascii_lowercase() && i < chars.len() && chars[i].is_ascii_uppercase() {
            out.push('_');
            while i < chars.len() && chars[i].is_ascii_uppercase() {
                out.push(chars[i].to_ascii_lowercase());
                i += 1;
            }
        }
    }
    out
}

/// Property renames of old files that depend on the owning plugin.
pub fn rename_property(tag: Tag, plugin: &str, name: String) -> String {
    if tag == Tag::Bsdf && plugin == "diffuse" && name == "diffuse_reflectance" {
        return "reflectance".to_string();
    }
    name
}

/// Replaces old-style `uoffset`/`voffset`/`uscale`/`vscale` float properties of `node` by a
/// `to_uv` transform, `M = scale · translate`. Like Mitsuba 3's upgrade, the translation is
/// only applied when both offsets are non-zero and the scale only when both scales differ
/// from 1 (a quirk kept for identical results).
pub fn upgrade_uv(node: &mut Node) {
    let keys = ["uoffset", "voffset", "uscale", "vscale"];
    let is_uv = |p: &Prop| {
        keys.contains(&p.name.as_str()) && matches!(p.value, Value::Float(_) | Value::Integer(_))
    };
    let Some(first) = node.props.iter().find(|p| is_uv(p)).map(|p| p.loc.clone()) else {
        return;
    };
    let (mut offset, mut scale) = ([0.0f64; 2], [1.0f64; 2]);
    for p in node.props.iter().filter(|p| is_uv(p)) {
        let v = match p.value {
            Value::Float(v) => v,
            Value::Integer(v) => v as f64,
            _ => continue,
        };
        match p.name.as_str() {
            "uoffset" => offset[0] = v,
            "voffset" => offset[1] = v,
            "uscale" => scale[0] = v,
            _ => scale[1] = v,
        }
    }
    node.props.retain(|p| !is_uv(p));
    let mut m = DMat4::IDENTITY;
    if offset[0] != 0.0 && offset[1] != 0.0 {
        m = DMat4::from_translation(DVec3::new(offset[0], offset[1], 0.0)) * m;
    }
    if scale[0] != 1.0 && scale[1] != 1.0 {
        m = DMat4::from_scale(DVec3::new(scale[0], scale[1], 1.0)) * m;
    }
    if !node.props.iter().any(|p| p.name == "to_uv") {
        node.props.push(Prop::new(
            "to_uv".to_string(),
            Value::Transform(m.as_mat4()),
            first,
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camel_case_conversion() {
        for (a, b) in [
            ("intIOR", "int_ior"),
            ("extIOR", "ext_ior"),
            ("maxDepth", "max_depth"),
            ("toWorld", "to_world"),
            ("sampleCount", "sample_count"),
            ("fovAxis", "fov_axis"),
            ("specularReflectance", "specular_reflectance"),
            ("diffuseReflectance", "diffuse_reflectance"),
            ("rrDepth", "rr_depth"),
            ("already_snake", "already_snake"),
            ("Upper", "Upper"),
            ("x", "x"),
            ("", ""),
            ("aBCdE", "a_bcd_e"),
            ("héLlo", "héLlo"),
        ] {
            assert_eq!(camel_to_snake(a), b, "{a}");
        }
    }

    #[test]
    fn versions() {
        assert_eq!(parse_version("0.6.0"), Some((0, 6, 0)));
        assert_eq!(parse_version("3.0"), Some((3, 0, 0)));
        assert_eq!(parse_version("2"), Some((2, 0, 0)));
        assert_eq!(parse_version("x.1"), None);
        assert_eq!(parse_version("1.2.3.4"), None);
        assert!(parse_version("0.5.0").is_some_and(|v| v < SNAKE_CASE_VERSION));
    }
}
