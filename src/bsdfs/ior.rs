//! Named indices of refraction for dielectrics (`int_ior`/`ext_ior` given as strings).
//!
//! The table is Mitsuba 3's (`include/mitsuba/render/ior.h`, values mostly from Hecht,
//! *Optics*, 4th ed., measured at 0–20 °C and ≈589 nm). Lookup is case-insensitive, as in
//! Mitsuba (which lower-cases the name first). Defaults used by the BSDFs: `int_ior` = "bk7"
//! (1.5046), `ext_ior` = "air" (1.000277).

use super::BsdfError;

/// (name, real index of refraction at ≈589 nm), in Mitsuba 3's order.
pub const IOR_TABLE: &[(&str, f32)] = &[
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

/// Index of refraction of a named material (case-insensitive), or
/// [`BsdfError::UnknownIor`] listing the valid names.
pub fn lookup_ior(name: &str) -> Result<f32, BsdfError> {
    let lower = name.to_lowercase();
    IOR_TABLE
        .iter()
        .find(|(n, _)| *n == lower)
        .map(|&(_, v)| v)
        .ok_or_else(|| BsdfError::UnknownIor(name.to_string()))
}

/// Comma-separated list of the valid IOR names (for error messages).
pub fn ior_names() -> String {
    IOR_TABLE
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookup() {
        assert_eq!(lookup_ior("bk7").unwrap(), 1.5046);
        assert_eq!(lookup_ior("Air").unwrap(), 1.000277);
        assert_eq!(lookup_ior("carbon tetrachloride").unwrap(), 1.461);
        assert_eq!(lookup_ior("diamond").unwrap(), 2.419);
        assert_eq!(IOR_TABLE.len(), 23);
        let e = lookup_ior("unobtainium").unwrap_err().to_string();
        assert!(e.contains("unobtainium") && e.contains("bk7"), "{e}");
    }
}
