//! The integrator request and Mitsuba's `moment` wrapper.

use super::*;

impl<'a> Builder<'a> {
    /// Refuses a finite `max_depth` or `rr_depth` beyond `limits.max_path_depth`: with an
    /// albedo-1 scene (and Russian roulette starting that late) one path could run that long.
    pub(super) fn check_path_depth(&self, spec: &IntegratorSpec) -> Result<(), LoadError> {
        let limit = self.limits.max_path_depth;
        for name in ["max_depth", "rr_depth"] {
            let Some(v) = spec.params.get(name).and_then(|t| t.parse::<i64>().ok()) else {
                continue; // absent, or not an integer: `Integrator::from_spec` reports it
            };
            if v > 0 && v as u64 > limit {
                return Err(LoadError::at(
                    &spec.location,
                    format!(
                        "{name} = {v} is over the path depth limit of {limit}; {}",
                        Limit::PathDepth.how_to_raise()
                    ),
                ));
            }
        }
        Ok(())
    }

    // ---------------------------------------------------------------- integrator

    /// The integrator request: its name and parameters as strings, interpreted (and checked for
    /// unknown names and bad values) by `Integrator::from_spec`. Mitsuba's `moment` wrapper
    /// (which only adds second-moment channels) is unwrapped to the integrator it nests.
    pub(super) fn integrator(&mut self, node: &Node) -> Result<IntegratorSpec, LoadError> {
        if node.plugin == "moment" {
            let kids = node.children_with_tag(Tag::Integrator);
            let inner = match kids.as_slice() {
                [one] => self.integrator(one)?,
                _ => return Err(node.error("moment: expected exactly one nested integrator")),
            };
            node.finish()?;
            return Ok(inner);
        }
        let mut spec = IntegratorSpec {
            name: node.plugin.clone(),
            location: node.loc.clone(),
            params: Default::default(),
        };
        let names: Vec<String> = node.property_names().map(str::to_string).collect();
        for name in names {
            let text = match node.value(&name) {
                Some(Value::Integer(i)) => i.to_string(),
                Some(Value::Float(f)) => f.to_string(),
                Some(Value::Boolean(b)) => b.to_string(),
                Some(Value::String(s)) => s.clone(),
                Some(other) => {
                    return Err(LoadError::at(
                        node.prop_loc(&name),
                        format!(
                            "integrator parameter '{name}': unexpected {} value",
                            other.kind()
                        ),
                    ))
                }
                None => continue,
            };
            spec.params.insert(name, text);
        }
        if let Some(child) = node.children().next() {
            return Err(child.error(format!(
                "integrator '{}' takes no nested objects",
                node.plugin
            )));
        }
        node.finish()?;
        Ok(spec)
    }
}
