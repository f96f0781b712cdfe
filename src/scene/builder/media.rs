//! Media, phase functions and volumes (`homogeneous`, `heterogeneous`, `isotropic`, `hg`,
//! `gridvolume`, `constvolume`).

use super::*;

impl<'a> Builder<'a> {
    // ---------------------------------------------------------------- media

    pub(super) fn medium_index(&mut self, node: &Node) -> Result<u32, LoadError> {
        let key = match &node.id {
            Some(id) => format!("id:{id}"),
            None => format!("@{}", node as *const Node as usize),
        };
        if let Some(&i) = self.medium_ids.get(&key) {
            return Ok(i);
        }
        let m = self.medium(node)?;
        self.media.push(m);
        let i = (self.media.len() - 1) as u32;
        self.medium_ids.insert(key, i);
        Ok(i)
    }

    /// Mitsuba 3 `homogeneous` and `heterogeneous` media. Common parameters: `scale` (1),
    /// `sample_emitters` (true), `has_spectral_extinction` (a performance hint, accepted and
    /// ignored), one nested `<phase>` (isotropic). Mitsuba's media have no `to_world` of their
    /// own: a heterogeneous medium is placed by its volumes' `to_world` (heterogeneous.cpp takes
    /// the bounding box of `sigma_t`), so a `to_world` on the medium is an unknown parameter.
    pub(super) fn medium(&mut self, node: &Node) -> Result<Medium, LoadError> {
        let scale = node.float("scale", 1.0)?;
        let sample_emitters = node.bool("sample_emitters", true)?;
        let _ = node.bool("has_spectral_extinction", true)?;
        let phases = node.children_with_tag(Tag::Phase);
        let phase = match phases.as_slice() {
            [] => PhaseFunction::Isotropic,
            [one] => self.phase(one)?,
            [_, second, ..] => {
                return Err(second.error("a medium takes at most one phase function"))
            }
        };
        let map_err = |e: MediumError| -> LoadError {
            let prop = match &e {
                MediumError::NegativeSigmaT { .. } => "sigma_t",
                MediumError::AlbedoOutOfRange { .. } => "albedo",
                MediumError::BadScale { .. } => "scale",
                MediumError::Volume(_) => "sigma_t",
            };
            LoadError::at(node.prop_loc(prop), format!("{}: {e}", node.describe()))
        };
        let m = match node.plugin.as_str() {
            "homogeneous" => {
                for name in ["sigma_t", "albedo"] {
                    if let Some(child) = node.named_child(name) {
                        return Err(child.error(format!(
                            "homogeneous: '{name}' must be a value (float, rgb or spectrum), not a {}",
                            child.describe()
                        )));
                    }
                }
                let sigma_t = node.color_opt("sigma_t")?.unwrap_or(Rgb::ONE);
                let albedo = node.color_opt("albedo")?.unwrap_or(Rgb::splat(0.75));
                Medium::Homogeneous(
                    Homogeneous::new(sigma_t, albedo, scale, phase, sample_emitters)
                        .map_err(map_err)?,
                )
            }
            "heterogeneous" => {
                let sigma_t = self.volume_param(node, "sigma_t", Rgb::ONE)?;
                let albedo = self.volume_param(node, "albedo", Rgb::splat(0.75))?;
                Medium::Heterogeneous(Box::new(
                    Heterogeneous::new(sigma_t, albedo, scale, phase, sample_emitters)
                        .map_err(map_err)?,
                ))
            }
            other => {
                return Err(node.error(format!(
                    "unknown medium plugin '{other}' (supported: homogeneous, heterogeneous)"
                )))
            }
        };
        node.finish()?;
        Ok(m)
    }

    /// `isotropic` or `hg` (`g`, default 0.8, in (−1, 1)).
    pub(super) fn phase(&mut self, node: &Node) -> Result<PhaseFunction, LoadError> {
        let p = match node.plugin.as_str() {
            "isotropic" => PhaseFunction::Isotropic,
            "hg" => {
                let g = node.float("g", PhaseFunction::DEFAULT_HG_G)?;
                PhaseFunction::henyey_greenstein(g)
                    .map_err(|e| LoadError::at(node.prop_loc("g"), e.to_string()))?
            }
            other => {
                return Err(node.error(format!(
                    "unknown phase function '{other}' (supported: isotropic, hg)"
                )))
            }
        };
        node.finish()?;
        Ok(p)
    }

    /// A heterogeneous medium's `sigma_t` or `albedo`: a nested `<volume>` (`gridvolume`,
    /// `constvolume`) or a plain value meaning a constant.
    pub(super) fn volume_param(
        &mut self,
        node: &Node,
        name: &str,
        default: Rgb,
    ) -> Result<Volume, LoadError> {
        let Some(child) = node.named_child(name) else {
            return Ok(Volume::constant(node.color_opt(name)?.unwrap_or(default)));
        };
        if child.tag != Tag::Volume {
            return Err(child.error(format!(
                "'{name}' must be a value or a volume, not a {}",
                child.describe()
            )));
        }
        let to_world = child.transform("to_world")?;
        let v = match child.plugin.as_str() {
            // Mitsuba `gridvolume`: filename, filter_type (trilinear), wrap_mode (clamp),
            // use_grid_bbox (false), to_world.
            "gridvolume" => {
                let filename = child.string("filename", "")?;
                if filename.is_empty() {
                    return Err(child.error("gridvolume: missing 'filename'"));
                }
                let path = self
                    .root
                    .resolve_path(&filename, child.prop_loc("filename"))?;
                let ft = child.string("filter_type", "trilinear")?;
                let filter = VolumeFilter::parse(&ft, &path)
                    .map_err(|e| LoadError::at(child.prop_loc("filter_type"), e.to_string()))?;
                let wm = child.string("wrap_mode", "clamp")?;
                let wrap = VolumeWrap::parse(&wm, &path)
                    .map_err(|e| LoadError::at(child.prop_loc("wrap_mode"), e.to_string()))?;
                let use_grid_bbox = child.bool("use_grid_bbox", false)?;
                // The reader refuses a file whose length does not match its header, so the
                // length tells the voxel count before anything is allocated.
                if let Ok(meta) = std::fs::metadata(&path) {
                    let values = meta.len().saturating_sub(48) / 4;
                    self.memory.charge(
                        Charge::Grid,
                        values.saturating_mul(limits::GRID_BYTES_PER_VALUE),
                        &format!("grid {} ({values} values)", path.display()),
                        self.limits.max_memory,
                        child.prop_loc("filename"),
                    )?;
                }
                let g = GridVolume::open(&path, filter, wrap, use_grid_bbox, to_world)
                    .map_err(|e| LoadError::at(child.prop_loc("filename"), e.to_string()))?;
                Volume::Grid(g)
            }
            "constvolume" => {
                let value = child.color_opt("value")?.unwrap_or(Rgb::ONE);
                Volume::Const(ConstVolume::new(value, to_world))
            }
            other => {
                return Err(child.error(format!(
                    "unknown volume plugin '{other}' (supported: gridvolume, constvolume)"
                )))
            }
        };
        child.finish()?;
        Ok(v)
    }
}
