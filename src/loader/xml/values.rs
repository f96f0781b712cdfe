//! Value elements of Mitsuba 3 XML: `float`, `integer`, `boolean`, `string`, `point`,
//! `vector`, `rgb`, `spectrum` and `transform`, parsed into [`Value`]s.
//!
//! Follows Mitsuba 3: numbers must be finite; `point`/`vector` take `x`/`y`/`z` (default 0) or a
//! `value` of 1 (broadcast) or 3 numbers; `rgb` takes 1 or 3 numbers; `spectrum` takes a
//! constant, `λ:v` pairs (increasing wavelengths) or a `.spd` file and is converted to linear
//! sRGB as in Mitsuba's `*_rgb` variants, depending on whether its parent is an `<emitter>` and
//! whether its name is an unbounded quantity (see [`crate::spectrum`]); `transform` composes
//! its operations as documented in [`super::transform`].

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat4, DVec3};

use super::node::{resolve_in, Value};
use super::parser::{loc_of, parse_f64, parse_list, tokens, El, Parser};
use super::transform;
use crate::loader::error::{LoadError, Location};
use crate::math::Rgb;
use crate::spectrum;

impl Parser {
    /// Parses a value element into a [`Value`].
    /// Parses a value element into a [`Value`].
    pub(super) fn value(
        &self,
        el: &El,
        tag: &str,
        name: &str,
        within_emitter: bool,
        file: &Arc<PathBuf>,
    ) -> Result<Value, LoadError> {
        let loc = &el.loc;
        if tag == "transform" {
            self.check_attrs(el, &["name"])?;
            return self
                .transform(el, file)
                .map(|m| Value::Transform(m.as_mat4()));
        }
        self.no_children(el)?;
        match tag {
            "float" | "integer" | "boolean" | "string" => {
                self.check_attrs(el, &["name", "value"])?;
                let v = self.req_attr(el, "value")?;
                Ok(match tag {
                    "float" => Value::Float(parse_f64(&v, loc)?),
                    "integer" => Value::Integer(v.trim().parse::<i64>().map_err(|_| {
                        LoadError::at(loc, format!("could not parse integer '{}'", v.trim()))
                    })?),
                    "boolean" => match v.trim().to_ascii_lowercase().as_str() {
                        "true" => Value::Boolean(true),
                        "false" => Value::Boolean(false),
                        _ => {
                            return Err(LoadError::at(
                                loc,
                                format!("expected 'true' or 'false', found '{v}'"),
                            ))
                        }
                    },
                    _ => Value::String(v),
                })
            }
            "point" | "vector" => {
                self.check_attrs(el, &["name", "value", "x", "y", "z"])?;
                let v = self.xyz(el, 0.0)?;
                Ok(if tag == "point" {
                    Value::Point(v)
                } else {
                    Value::Vector(v)
                })
            }
            "rgb" => {
                self.check_attrs(el, &["name", "value"])?;
                let v = parse_list(&self.req_attr(el, "value")?, loc)?;
                match v[..] {
                    [g] => Ok(Value::Color(Rgb::splat(g as f32))),
                    [r, g, b] => Ok(Value::Color(Rgb::new(r as f32, g as f32, b as f32))),
                    _ => Err(LoadError::at(
                        loc,
                        format!("<rgb> needs one or three values, found {}", v.len()),
                    )),
                }
            }
            "spectrum" => {
                self.check_attrs(el, &["name", "value", "filename"])?;
                self.spectrum(el, name, within_emitter).map(Value::Color)
            }
            _ => Err(LoadError::at(loc, format!("unknown tag <{tag}>"))),
        }
    }

    fn spectrum(&self, el: &El, name: &str, within_emitter: bool) -> Result<Rgb, LoadError> {
        let loc = &el.loc;
        let (w, v) = match (self.attr(el, "value")?, self.attr(el, "filename")?) {
            (Some(value), None) => {
                let toks: Vec<&str> = tokens(&value).collect();
                if let [single] = toks[..] {
                    if !single.contains(':') {
                        let c = parse_f64(single, loc)?;
                        let emitter_white =
                            within_emitter && !spectrum::is_unbounded_spectrum(name);
                        return Ok(spectrum::constant_spectrum_to_rgb(c, emitter_white));
                    }
                }
                let mut w = Vec::with_capacity(toks.len());
                let mut v = Vec::with_capacity(toks.len());
                for t in toks {
                    let (a, b) = t.split_once(':').ok_or_else(|| {
                        LoadError::at(loc, format!("expected wavelength:value pairs, found '{t}'"))
                    })?;
                    w.push(parse_f64(a, loc)?);
                    v.push(parse_f64(b, loc)?);
                }
                (w, v)
            }
            (None, Some(filename)) => {
                let path = resolve_in(&filename, loc, &self.search_paths)?;
                read_spd(&path)?
            }
            _ => {
                return Err(LoadError::at(
                    loc,
                    "<spectrum> needs exactly one of 'value' or 'filename'",
                ))
            }
        };
        if w.len() < 2 {
            return Err(LoadError::at(
                loc,
                "a sampled spectrum needs at least two wavelength:value pairs",
            ));
        }
        if w.windows(2).any(|p| p[1] < p[0]) {
            return Err(LoadError::at(
                loc,
                "spectrum wavelengths must be given in increasing order",
            ));
        }
        Ok(if within_emitter {
            spectrum::spectrum_to_rgb(&w, &v, true)
        } else if spectrum::is_unbounded_spectrum(name) {
            spectrum::spectrum_list_to_srgb(&w, &v, false, true)
        } else {
            spectrum::spectrum_to_rgb(&w, &v, false)
        })
    }

    /// Reads `x`/`y`/`z` attributes (missing ones = `default`) or a `value` of 1 or 3 numbers.
    fn xyz(&self, el: &El, default: f64) -> Result<DVec3, LoadError> {
        let loc = &el.loc;
        let (x, y, z) = (
            self.attr(el, "x")?,
            self.attr(el, "y")?,
            self.attr(el, "z")?,
        );
        if let Some(value) = self.attr(el, "value")? {
            if x.is_some() || y.is_some() || z.is_some() {
                return Err(LoadError::at(
                    loc,
                    "cannot mix 'value' and 'x'/'y'/'z' attributes",
                ));
            }
            let v = parse_list(&value, loc)?;
            return match v[..] {
                [a] => Ok(DVec3::splat(a)),
                [a, b, c] => Ok(DVec3::new(a, b, c)),
                _ => Err(LoadError::at(
                    loc,
                    format!("'value' needs one or three numbers, found {}", v.len()),
                )),
            };
        }
        let get = |s: Option<String>| {
            s.map(|s| parse_f64(&s, loc))
                .transpose()
                .map(|o| o.unwrap_or(default))
        };
        Ok(DVec3::new(get(x)?, get(y)?, get(z)?))
    }

    fn vec3_attr(&self, el: &El, name: &str) -> Result<DVec3, LoadError> {
        let v = parse_list(&self.req_attr(el, name)?, &el.loc)?;
        match v[..] {
            [a, b, c] => Ok(DVec3::new(a, b, c)),
            _ => Err(LoadError::at(
                &el.loc,
                format!("'{name}' needs three numbers, found {}", v.len()),
            )),
        }
    }

    /// Composes the operations inside a `<transform>` (each left-multiplied).
    fn transform(&self, el: &El, file: &Arc<PathBuf>) -> Result<DMat4, LoadError> {
        let mut m = DMat4::IDENTITY;
        for c in el.node.children().filter(|c| c.is_element()) {
            let op = El {
                node: c,
                loc: loc_of(file, c),
                old: el.old,
            };
            let tag = op.tag();
            self.no_children(&op)?;
            let loc = &op.loc;
            let t = match tag.as_str() {
                "translate" => {
                    self.check_attrs(&op, &["x", "y", "z", "value"])?;
                    transform::translate(self.xyz(&op, 0.0)?)
                }
                "scale" => {
                    self.check_attrs(&op, &["x", "y", "z", "value"])?;
                    transform::scale(self.xyz(&op, 1.0)?)
                }
                "rotate" => {
                    self.check_attrs(&op, &["x", "y", "z", "value", "angle"])?;
                    let axis = self.xyz(&op, 0.0)?;
                    let angle = parse_f64(&self.req_attr(&op, "angle")?, loc)?;
                    transform::rotate(axis, angle)
                        .ok_or_else(|| LoadError::at(loc, "rotation axis must be non-zero"))?
                }
                "lookat" => {
                    self.check_attrs(&op, &["origin", "target", "up"])?;
                    let origin = self.vec3_attr(&op, "origin")?;
                    let target = self.vec3_attr(&op, "target")?;
                    let up = match op.node.attribute("up") {
                        Some(_) => self.vec3_attr(&op, "up")?,
                        None => DVec3::Y,
                    };
                    transform::look_at(origin, target, up).ok_or_else(|| {
                        LoadError::at(loc, "degenerate lookat (origin equals target, or up is parallel to the view direction)")
                    })?
                }
                "matrix" => {
                    self.check_attrs(&op, &["value"])?;
                    let v = parse_list(&self.req_attr(&op, "value")?, loc)?;
                    transform::matrix_from_row_major(&v, loc)?
                }
                _ => {
                    return Err(LoadError::at(
                        loc,
                        format!("unknown transform operation <{tag}>"),
                    ))
                }
            };
            m = t * m;
        }
        if !m.as_mat4().is_finite() {
            return Err(LoadError::at(&el.loc, "transform is not finite"));
        }
        Ok(m)
    }
}

/// Reads a `.spd` file: one `wavelength value` pair per line, `#` starts a comment.
fn read_spd(path: &Path) -> Result<(Vec<f64>, Vec<f64>), LoadError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext != "spd" {
        return Err(LoadError::in_file(
            path,
            "spectrum files must have the extension .spd",
        ));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| LoadError::in_file(path, format!("cannot read: {e}")))?;
    let (mut w, mut v) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        let nums: Vec<&str> = line.split_whitespace().collect();
        let loc = Location::new(Arc::new(path.to_path_buf()), i as u32 + 1, 1);
        match nums[..] {
            [] => {}
            [a, b] => {
                w.push(parse_f64(a, &loc)?);
                v.push(parse_f64(b, &loc)?);
            }
            _ => {
                return Err(LoadError::at(
                    &loc,
                    "expected 'wavelength value' on each line",
                ))
            }
        }
    }
    Ok((w, v))
}
