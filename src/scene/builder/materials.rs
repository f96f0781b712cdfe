//! BSDFs and textures (Mitsuba 3 semantics and defaults).

use super::*;

impl<'a> Builder<'a> {
    // ---------------------------------------------------------------- BSDFs

    pub(super) fn bsdf_index(&mut self, node: &Node) -> Result<u32, LoadError> {
        let key = node as *const Node as usize;
        if let Some(&i) = self.bsdf_ids.get(&key) {
            return Ok(i);
        }
        let b = self.bsdf(node)?;
        self.bsdfs.push(b);
        let i = (self.bsdfs.len() - 1) as u32;
        self.bsdf_ids.insert(key, i);
        Ok(i)
    }

    pub(super) fn ior(&self, node: &Node, name: &str, default: f32) -> Result<f32, LoadError> {
        if !node.has(name) {
            return Ok(default);
        }
        if let Ok(Some(v)) = node.float_opt(name) {
            return finite_positive(node, name, v);
        }
        let s = node.string(name, "")?;
        bsdfs::ior::lookup_ior(&s).map_err(|e| LoadError::at(node.prop_loc(name), e.to_string()))
    }

    /// A reflectance-like parameter: a value (rgb, spectrum, float) or a nested/referenced
    /// `<texture name="…">` (Mitsuba 3 accepts a texture for any such parameter).
    pub(super) fn texture(
        &mut self,
        node: &Node,
        name: &str,
        default: Rgb,
    ) -> Result<Texture, LoadError> {
        if let Some(child) = node.named_child(name) {
            if child.tag != Tag::Texture {
                return Err(child.error(format!("'{name}' must be a value or a texture")));
            }
            return self.texture_node(child);
        }
        Ok(Texture::Constant(self.color(node, name, default)?))
    }

    pub(super) fn texture_node(&mut self, node: &Node) -> Result<Texture, LoadError> {
        let key = node as *const Node as usize;
        if let Some(t) = self.textures.get(&key) {
            return Ok(t.clone());
        }
        let to_uv = crate::textures::uv_transform_from_mat4(node.transform("to_uv")?);
        let t = match node.plugin.as_str() {
            "bitmap" => {
                let filename = node.string("filename", "")?;
                if filename.is_empty() {
                    return Err(node.error("bitmap: missing 'filename'"));
                }
                let path = self
                    .root
                    .resolve_path(&filename, node.prop_loc("filename"))?;
                let ft = node.string("filter_type", "bilinear")?;
                let filter_type = FilterType::from_mitsuba_name(&ft).ok_or_else(|| {
                    LoadError::at(
                        node.prop_loc("filter_type"),
                        format!("filter_type must be bilinear or nearest, got '{ft}'"),
                    )
                })?;
                let wm = node.string("wrap_mode", "repeat")?;
                let wrap_mode = WrapMode::from_mitsuba_name(&wm).ok_or_else(|| {
                    LoadError::at(
                        node.prop_loc("wrap_mode"),
                        format!("wrap_mode must be repeat, mirror or clamp, got '{wm}'"),
                    )
                })?;
                let raw = node.bool("raw", false)?;
                let opts = BitmapOptions {
                    filter_type,
                    wrap_mode,
                    raw,
                    to_uv,
                };
                let b = BitmapTexture::load(&path, opts)
                    .map_err(|e| LoadError::at(node.prop_loc("filename"), e.to_string()))?;
                Texture::Bitmap(std::sync::Arc::new(b))
            }
            "checkerboard" => {
                let c0 = self.color(node, "color0", Rgb::splat(0.4))?;
                let c1 = self.color(node, "color1", Rgb::splat(0.2))?;
                Texture::Checkerboard(Checkerboard::new(c0, c1, to_uv))
            }
            other => {
                return Err(node.error(format!(
                    "unknown texture plugin '{other}' (supported: bitmap, checkerboard)"
                )))
            }
        };
        node.finish()?;
        self.textures.insert(key, t.clone());
        Ok(t)
    }

    /// A non-negative colour parameter with a default.
    pub(super) fn color(&self, node: &Node, name: &str, default: Rgb) -> Result<Rgb, LoadError> {
        nonneg_color(node, name, node.color_opt(name)?.unwrap_or(default))
    }

    /// Microfacet parameters (Mitsuba 3: `distribution` "beckmann" (default) or "ggx", `alpha`
    /// 0.1 or `alpha_u`/`alpha_v`, `sample_visible` true).
    pub(super) fn microfacet(
        &self,
        node: &Node,
        anisotropic_ok: bool,
    ) -> Result<MicrofacetDistribution, LoadError> {
        let dist = node.string("distribution", "beckmann")?;
        let kind = MicrofacetKind::from_name(&dist).ok_or_else(|| {
            LoadError::at(
                node.prop_loc("distribution"),
                format!("unknown microfacet distribution '{dist}' (beckmann, ggx)"),
            )
        })?;
        let (au, av) = if node.has("alpha_u") || node.has("alpha_v") {
            if !anisotropic_ok {
                return Err(node.error(format!(
                    "{}: anisotropic roughness (alpha_u/alpha_v) is not supported",
                    node.plugin
                )));
            }
            if node.has("alpha") {
                return Err(node.error("give either 'alpha' or 'alpha_u' and 'alpha_v'"));
            }
            (node.float("alpha_u", 0.1)?, node.float("alpha_v", 0.1)?)
        } else {
            let a = node.float("alpha", 0.1)?;
            (a, a)
        };
        for (name, a) in [("alpha", au), ("alpha_v", av)] {
            if !(a >= 0.0 && a.is_finite()) {
                return Err(LoadError::at(
                    node.prop_loc(name),
                    format!("roughness must be a non-negative number, got {a}"),
                ));
            }
        }
        let sample_visible = node.bool("sample_visible", true)?;
        Ok(MicrofacetDistribution::new(kind, au, av, sample_visible))
    }

    pub(super) fn bsdf(&mut self, node: &Node) -> Result<Bsdf, LoadError> {
        let b = match node.plugin.as_str() {
            "diffuse" => {
                Bsdf::Diffuse(bsdfs::diffuse::Diffuse { reflectance: self.texture(node, "reflectance", Rgb::splat(0.5))? })
            }
            "dielectric" => {
                let int_ior = self.ior(node, "int_ior", 1.5046)?;
                let ext_ior = self.ior(node, "ext_ior", 1.000277)?;
                let sr = self.texture(node, "specular_reflectance", Rgb::ONE)?;
                let st = self.texture(node, "specular_transmittance", Rgb::ONE)?;
                let mut d = bsdfs::dielectric::Dielectric::new(int_ior, ext_ior).map_err(|e| node.error(e.to_string()))?;
                d.specular_reflectance = sr.clone();
                d.specular_transmittance = st.clone();
                Bsdf::Dielectric(d)
            }
            "conductor" | "roughconductor" => {
                let sr = self.texture(node, "specular_reflectance", Rgb::ONE)?;
                let eta = node.color_opt("eta")?;
                let k = node.color_opt("k")?;
                let material = node.string_opt("material")?;
                let (eta, k) = match (eta, k, material) {
                    (Some(eta), Some(k), None) => (Texture::Constant(eta), Texture::Constant(k)),
                    (None, None, m) => {
                        let m = m.unwrap_or_else(|| "none".into());
                        let c = bsdfs::conductor::Conductor::from_material(&m).map_err(|e| LoadError::at(node.prop_loc("material"), e.to_string()))?;
                        (c.eta, c.k)
                    }
                    _ => return Err(node.error(format!("{}: give either 'material' or both 'eta' and 'k'", node.plugin))),
                };
                if node.plugin == "conductor" {
                    let mut c = bsdfs::conductor::Conductor::new(eta, k);
                    c.specular_reflectance = sr.clone();
                    Bsdf::Conductor(c)
                } else {
                    let md = self.microfacet(node, true)?;
                    let mut c = bsdfs::roughconductor::RoughConductor::new(md, eta, k);
                    c.specular_reflectance = sr.clone();
                    Bsdf::RoughConductor(c)
                }
            }
            "roughdielectric" | "thindielectric" => {
                let int_ior = self.ior(node, "int_ior", 1.5046)?;
                let ext_ior = self.ior(node, "ext_ior", 1.000277)?;
                let sr = self.texture(node, "specular_reflectance", Rgb::ONE)?;
                let st = self.texture(node, "specular_transmittance", Rgb::ONE)?;
                if node.plugin == "thindielectric" {
                    let mut d = bsdfs::thindielectric::ThinDielectric::new(int_ior, ext_ior).map_err(|e| node.error(e.to_string()))?;
                    d.specular_reflectance = sr.clone();
                    d.specular_transmittance = st.clone();
                    Bsdf::ThinDielectric(d)
                } else {
                    let md = self.microfacet(node, true)?;
                    let mut d = bsdfs::roughdielectric::RoughDielectric::new(md, int_ior, ext_ior).map_err(|e| node.error(e.to_string()))?;
                    d.specular_reflectance = sr.clone();
                    d.specular_transmittance = st.clone();
                    Bsdf::RoughDielectric(d)
                }
            }
            "plastic" | "roughplastic" => {
                let int_ior = self.ior(node, "int_ior", 1.49)?;
                let ext_ior = self.ior(node, "ext_ior", 1.000277)?;
                let dr = self.texture(node, "diffuse_reflectance", Rgb::splat(0.5))?;
                let sr = self.texture(node, "specular_reflectance", Rgb::ONE)?;
                let nonlinear = node.bool("nonlinear", false)?;
                if node.plugin == "plastic" {
                    Bsdf::Plastic(bsdfs::plastic::Plastic::new(int_ior, ext_ior, dr, sr, nonlinear).map_err(|e| node.error(e.to_string()))?)
                } else {
                    let md = self.microfacet(node, false)?;
                    Bsdf::RoughPlastic(bsdfs::roughplastic::RoughPlastic::new(md, int_ior, ext_ior, dr, sr, nonlinear).map_err(|e| node.error(e.to_string()))?)
                }
            }
            "twosided" => {
                let kids = node.children_with_tag(Tag::Bsdf);
                let built: Vec<Bsdf> = kids.iter().map(|k| self.bsdf(k)).collect::<Result<_, _>>()?;
                if built.is_empty() || built.len() > 2 {
                    return Err(node.error(format!("twosided: expected one or two nested bsdfs, found {}", built.len())));
                }
                let mut it = built.into_iter();
                match it.next() {
                    Some(front) => Bsdf::two_sided(front, it.next()).map_err(|e| node.error(e.to_string()))?,
                    None => return Err(node.error("twosided: missing nested bsdf")),
                }
            }
            "null" => Bsdf::Null,
            other => return Err(node.error(format!("unknown bsdf plugin '{other}' (supported: diffuse, dielectric, thindielectric, roughdielectric, conductor, roughconductor, plastic, roughplastic, twosided, null)"))),
        };
        node.finish()?;
        Ok(b)
    }
}
