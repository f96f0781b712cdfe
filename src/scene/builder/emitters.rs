//! Scene-level emitters: `point`, `spot`, `directional`, `constant`, `envmap`.

use super::*;

impl<'a> Builder<'a> {
    // ---------------------------------------------------------------- emitters

    pub(super) fn scene_emitter(&mut self, node: &Node) -> Result<(), LoadError> {
        match node.plugin.as_str() {
            "point" => {
                if node.has("position") && node.has("to_world") {
                    return Err(node.error("point: give either 'position' or 'to_world', not both"));
                }
                let to_world = node.transform("to_world")?;
                let local = node.point("position", Vec3::ZERO)?;
                let position = to_world.transform_point3(local);
                let intensity = nonneg_color(
                    node,
                    "intensity",
                    node.color_opt("intensity")?.unwrap_or(Rgb::ONE),
                )?;
                node.finish()?;
                self.emitters.push(Emitter::Point(PointEmitter {
                    position,
                    intensity,
                }));
                Ok(())
            }
            "spot" => {
                let to_world = node.transform("to_world")?;
                let intensity = self.color(node, "intensity", Rgb::ONE)?;
                let cutoff = node.float("cutoff_angle", 20.0)?;
                let beam = node.float_opt("beam_width")?;
                if node.named_child("texture").is_some() {
                    return Err(node.error("spot: projected textures are not supported"));
                }
                let e = SpotEmitter::new(intensity, cutoff, beam, to_world, None).map_err(|e| node.error(e.to_string()))?;
                node.finish()?;
                self.emitters.push(Emitter::Spot(e));
                Ok(())
            }
            "directional" => {
                let irradiance = self.color(node, "irradiance", Rgb::ONE)?;
                let e = if node.has("direction") {
                    if node.has("to_world") {
                        return Err(node.error("directional: give either 'direction' or 'to_world', not both"));
                    }
                    DirectionalEmitter::new(irradiance, node.point("direction", Vec3::Z)?)
                } else {
                    DirectionalEmitter::from_to_world(irradiance, node.transform("to_world")?)
                }
                .map_err(|e| node.error(e.to_string()))?;
                node.finish()?;
                self.emitters.push(Emitter::Directional(e));
                Ok(())
            }
            "constant" => {
                let radiance = self.color(node, "radiance", Rgb::ONE)?;
                node.finish()?;
                self.emitters.push(Emitter::Constant(ConstantEmitter::new(radiance)));
                Ok(())
            }
            "envmap" => {
                let filename = node.string("filename", "")?;
                if filename.is_empty() {
                    return Err(node.error("envmap: missing 'filename'"));
                }
                let path = self.root.resolve_path(&filename, node.prop_loc("filename"))?;
                let scale = node.float("scale", 1.0)?;
                if !(scale >= 0.0 && scale.is_finite()) {
                    return Err(LoadError::at(node.prop_loc("scale"), format!("scale must be ≥ 0, got {scale}")));
                }
                let opts = EnvmapOptions { scale, to_world: node.transform("to_world")?, mis_compensation: node.bool("mis_compensation", false)? };
                let e = EnvmapEmitter::load(&path, opts).map_err(|e| LoadError::at(node.prop_loc("filename"), e.to_string()))?;
                node.finish()?;
                self.emitters.push(Emitter::Envmap(e));
                Ok(())
            }
            "area" => Err(node.error("an area emitter must be nested in a shape")),
            other => Err(node.error(format!("unknown emitter plugin '{other}' (supported: area, point, spot, directional, constant, envmap)"))),
        }
    }
}
