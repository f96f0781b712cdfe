//! Sensor (`perspective`, `thinlens`), film (`hdrfilm`, rfilters) and sampler.

use super::*;

impl<'a> Builder<'a> {
    // ---------------------------------------------------------------- sensor, film, sampler

    pub(super) fn sensor(
        &mut self,
        node: &Node,
    ) -> Result<(PerspectiveCamera, FilmSettings, u32, Option<u32>), LoadError> {
        if node.plugin != "perspective" {
            return Err(node.error(format!(
                "unknown sensor plugin '{}' (supported: perspective)",
                node.plugin
            )));
        }
        let to_world = node.transform("to_world")?;
        // Mitsuba's projective cameras refuse scale (and shear) in to_world: the camera frame
        // must be orthonormal (a mirror flip is allowed), else the film mapping and W_e, which
        // assume unit axes, would silently be wrong. Same tolerance as Mitsuba's `has_scale`.
        let axes = [
            to_world.x_axis.truncate(),
            to_world.y_axis.truncate(),
            to_world.z_axis.truncate(),
        ];
        for i in 0..3 {
            for j in i..3 {
                let dot = axes[i].dot(axes[j]);
                let want = if i == j { 1.0 } else { 0.0 };
                if !((dot - want).abs() <= 1e-3) {
                    return Err(LoadError::at(
                        node.prop_loc("to_world"),
                        "scale factors in the camera-to-world transformation are not allowed \
                         (as in Mitsuba 3): the sensor's to_world must be a rotation and \
                         translation, optionally with a mirror flip",
                    ));
                }
            }
        }
        // Mitsuba's `parse_fov`: either `fov` (with `fov_axis`, default x) or `focal_length`
        // (35 mm-equivalent, "<x>mm", default "50mm"), which means a diagonal field of view of
        // 2·atan(√(36² + 24²) / (2·f)).
        if node.has("fov") && node.has("focal_length") {
            return Err(node.error(
                "give either a field of view ('fov') or a focal length ('focal_length'), not both",
            ));
        }
        let (fov, default_axis) = if node.has("fov") {
            (node.float("fov", 90.0)?, "x")
        } else {
            let f = node.string("focal_length", "50mm")?;
            let v: f32 = f.strip_suffix("mm").unwrap_or(&f).parse().map_err(|_| {
                LoadError::at(
                    node.prop_loc("focal_length"),
                    format!("focal_length must be of the form <x>mm, got '{f}'"),
                )
            })?;
            if !(v > 0.0 && v.is_finite()) {
                return Err(LoadError::at(
                    node.prop_loc("focal_length"),
                    format!("focal_length must be positive, got '{f}'"),
                ));
            }
            let diag = (36.0f32 * 36.0 + 24.0 * 24.0).sqrt();
            (2.0 * (diag / (2.0 * v)).atan().to_degrees(), "diagonal")
        };
        if !(fov > 0.0 && fov < 180.0) {
            return Err(LoadError::at(
                node.prop_loc("fov"),
                format!("fov must be in (0, 180) degrees, got {fov}"),
            ));
        }
        let axis_name = if node.has("fov") {
            node.string("fov_axis", default_axis)?
        } else {
            // Mitsuba does not read `fov_axis` with a focal length (diagonal is implied).
            let _ = node.string_opt("fov_axis")?;
            default_axis.to_string()
        };
        let axis = match axis_name.as_str() {
            "x" => FovAxis::X,
            "y" => FovAxis::Y,
            "diagonal" => FovAxis::Diagonal,
            "smaller" => FovAxis::Smaller,
            "larger" => FovAxis::Larger,
            other => {
                return Err(LoadError::at(
                    node.prop_loc("fov_axis"),
                    format!("fov_axis must be x, y, diagonal, smaller or larger, got '{other}'"),
                ))
            }
        };
        let near_clip = finite_positive(node, "near_clip", node.float("near_clip", 0.01)?)?;
        let far_clip = finite_positive(node, "far_clip", node.float("far_clip", 1e4)?)?;
        if far_clip <= near_clip {
            return Err(LoadError::at(
                node.prop_loc("far_clip"),
                "far_clip must exceed near_clip",
            ));
        }
        // Mitsuba's projective cameras all accept focus_distance; only the thin lens uses it.
        let focus_distance = node.float("focus_distance", far_clip)?;
        let aperture_radius = if node.plugin == "thinlens" {
            let a = node.float("aperture_radius", 0.0)?;
            if !(a >= 0.0 && a.is_finite()) {
                return Err(LoadError::at(
                    node.prop_loc("aperture_radius"),
                    format!("aperture_radius must be ≥ 0, got {a}"),
                ));
            }
            if a > 0.0 && !(focus_distance > 0.0 && focus_distance.is_finite()) {
                return Err(LoadError::at(
                    node.prop_loc("focus_distance"),
                    format!("focus_distance must be positive, got {focus_distance}"),
                ));
            }
            a
        } else {
            0.0
        };
        let mut film = None;
        let mut spp = 4u32;
        let mut medium = None;
        for child in node.children() {
            match child.tag {
                Tag::Film => film = Some(self.film(child)?),
                Tag::Medium => {
                    if medium.is_some() {
                        return Err(child.error("a sensor takes at most one medium"));
                    }
                    medium = Some(self.medium_index(child)?);
                }
                Tag::Sampler => spp = self.sampler(child)?,
                other => {
                    return Err(child.error(format!("a {other:?} cannot be nested in a sensor")))
                }
            }
        }
        let film = match film {
            Some(f) => f,
            None => {
                self.charge_film(768, 576, &node.loc)?;
                FilmSettings {
                    width: 768,
                    height: 576,
                    crop: (0, 0, 768, 576),
                    filter: Filter::new(FilterKind::Gaussian { stddev: 0.5 }),
                }
            }
        };
        node.finish()?;
        let mut camera = PerspectiveCamera::new(
            to_world,
            fov,
            axis,
            film.width,
            film.height,
            near_clip,
            far_clip,
        );
        camera.aperture_radius = aperture_radius;
        camera.focus_distance = focus_distance;
        Ok((camera, film, spp, medium))
    }

    /// Checks a `width`×`height` film against the pixel limit and charges its memory.
    fn charge_film(&mut self, width: u32, height: u32, loc: &Location) -> Result<(), LoadError> {
        let pixels = width as u64 * height as u64;
        if pixels > self.limits.max_pixels {
            return Err(LoadError::at(
                loc,
                format!(
                    "a {width}×{height} film has {pixels} pixels, over the limit of {}; {}",
                    self.limits.max_pixels,
                    Limit::Pixels.how_to_raise()
                ),
            ));
        }
        self.memory.charge(
            Charge::Film,
            pixels * limits::FILM_BYTES_PER_PIXEL,
            &format!("the {width}×{height} film"),
            self.limits.max_memory,
            loc,
        )
    }

    pub(super) fn film(&mut self, node: &Node) -> Result<FilmSettings, LoadError> {
        if node.plugin != "hdrfilm" {
            return Err(node.error(format!(
                "unknown film plugin '{}' (supported: hdrfilm)",
                node.plugin
            )));
        }
        let edge = |name: &str, default: i64| -> Result<u32, LoadError> {
            let v = node.int(name, default)?;
            if v < 1 || v > MAX_FILM_EDGE as i64 {
                return Err(LoadError::at(
                    node.prop_loc(name),
                    format!("{name} must be in 1..={MAX_FILM_EDGE} pixels, got {v}"),
                ));
            }
            Ok(v as u32)
        };
        let width = edge("width", 768)?;
        let height = edge("height", 576)?;
        self.charge_film(width, height, &node.loc)?;
        let cx = node.int("crop_offset_x", 0)?;
        let cy = node.int("crop_offset_y", 0)?;
        let cw = node.int("crop_width", width as i64 - cx)?;
        let ch = node.int("crop_height", height as i64 - cy)?;
        if cx < 0 || cy < 0 || cw < 1 || ch < 1 || cx + cw > width as i64 || cy + ch > height as i64
        {
            return Err(node.error(format!(
                "crop window {cx},{cy} {cw}x{ch} does not fit in the {width}x{height} film"
            )));
        }
        for name in ["pixel_format", "component_format", "file_format"] {
            let _ = node.string_opt(name)?;
        }
        let _ = node.bool("sample_border", false)?;
        let _ = node.bool("banner", false)?;
        let _ = node.bool("high_quality_edges", false)?;
        let mut filter = Filter::new(FilterKind::Gaussian { stddev: 0.5 });
        for child in node.children() {
            match child.tag {
                Tag::RFilter => {
                    let kind = match child.plugin.as_str() {
                        "box" => FilterKind::Box,
                        "tent" => FilterKind::Tent {
                            radius: finite_positive(child, "radius", child.float("radius", 1.0)?)?,
                        },
                        "gaussian" => FilterKind::Gaussian {
                            stddev: finite_positive(child, "stddev", child.float("stddev", 0.5)?)?,
                        },
                        other => {
                            return Err(child.error(format!(
                                "unknown rfilter '{other}' (supported: box, tent, gaussian)"
                            )))
                        }
                    };
                    child.finish()?;
                    filter = Filter::new(kind);
                }
                other => return Err(child.error(format!("a {other:?} cannot be nested in a film"))),
            }
        }
        node.finish()?;
        Ok(FilmSettings {
            width,
            height,
            crop: (cx as u32, cy as u32, cw as u32, ch as u32),
            filter,
        })
    }

    pub(super) fn sampler(&mut self, node: &Node) -> Result<u32, LoadError> {
        let spp = node.int("sample_count", 4)?;
        if !(1..=(1 << 24)).contains(&spp) {
            return Err(LoadError::at(
                node.prop_loc("sample_count"),
                format!("sample_count must be in 1..=16777216, got {spp}"),
            ));
        }
        let _ = node.int("seed", 0)?;
        match node.plugin.as_str() {
            "independent" => {}
            "stratified" | "multijitter" | "orthogonal" | "ldsampler" => {
                let _ = node.bool("jitter", true)?;
                let _ = node.int("strength", 2)?;
                self.warnings.push(format!(
                    "{}: sampler '{}' is rendered with independent samples (same expected image)",
                    node.loc, node.plugin
                ));
            }
            other => return Err(node.error(format!("unknown sampler '{other}'"))),
        }
        node.finish()?;
        Ok(spp as u32)
    }
}
